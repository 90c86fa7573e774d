"""An interactive 3D view of one trajectory, for notebooks (`view`) and as a self-contained HTML page
to share (`write_html`, `segdrop view RUN_FILE -o droplet.html`).

Built on plotly: it renders in JupyterLab, VS Code and a plain browser without a running kernel or a
GPU, and writes one HTML file holding its own JavaScript — which is also why it was chosen over
pyvista (needs an OpenGL context, awkward headless) and k3d (needs the kernel's widget manager, so
no stand-alone page). The view is the droplet's co-moving frame, as in `segdrop movie`: positions
minus the droplet centre (`analysis.droplet_centre`), the droplet sphere (effective diameter
`analysis.EFFECTIVE_DIAMETER`) drawn translucent, particles sized by diameter and coloured by kind (one
legend entry per kind, named and in its colour) or by density (a colour bar), a time slider and play button. Marker sizes are screen pixels proportional to each
particle's diameter (plotly draws 3D markers in pixels, not in data units).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io.atomic import replaced_atomically
from .observables import EFFECTIVE_DIAMETER
from ..errors import SegdropError

KIND_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
                "#bcbd22", "#17becf")
MAX_FRAMES = 400  # beyond this the page gets heavy; pass frames= to choose
COLOURS = ("kind", "density")


def _snapshot(source):
    from .export import Snapshot
    from ..io.trajectory import read_trajectory

    if isinstance(source, Snapshot):
        return source
    if isinstance(source, (str, Path)):
        with read_trajectory(source) as ds:
            return Snapshot(ds.load())
    return Snapshot(source)


def _sphere(radius: float, resolution: int = 24) -> tuple[np.ndarray, ...]:
    """Vertices (x, y, z) and triangles (i, j, k) of a UV sphere of ``radius`` at the origin."""
    theta = np.linspace(0.0, np.pi, resolution)
    phi = np.linspace(0.0, 2.0 * np.pi, 2 * resolution, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    x, y, z = (radius * np.sin(t) * np.cos(p)).ravel(), (radius * np.cos(t)).ravel(), (radius * np.sin(t) * np.sin(p)).ravel()
    rows, cols = t.shape
    i, j, k = [], [], []
    for a in range(rows - 1):
        for b in range(cols):
            v0, v1 = a * cols + b, a * cols + (b + 1) % cols
            v2, v3 = (a + 1) * cols + b, (a + 1) * cols + (b + 1) % cols
            i += [v0, v1]
            j += [v2, v2]
            k += [v1, v3]
    return x, y, z, np.array(i), np.array(j), np.array(k)


def frame_positions(snap, k: int) -> np.ndarray:
    """(N, 3) positions of frame ``k`` in the co-moving frame: minus the droplet centre, in the
    snapshot's length unit."""
    return snap.positions[k] - snap.centres[k]


def figure(source, frames=None, colour: str = "kind", units: str = "scaled", width_L: float = 3.0,
           marker_px: float = 9.0):
    """A plotly Figure of a trajectory (a file path, an xarray Dataset or an `export.Snapshot`) with a
    time slider. ``frames``: 'all', 'start:stop[:step]', indices (`export.parse_frames`); by default
    at most MAX_FRAMES evenly spaced. ``colour``: 'kind' or 'density'. ``units``: 'scaled' (L, t*) or
    'physical' (mm, s; cases given as an experiment). ``width_L``: the box shown, in droplet diameters."""
    import plotly.graph_objects as go

    from .export import parse_frames

    if colour not in COLOURS:
        raise SegdropError(f"--colour: must be one of {', '.join(COLOURS)}, got {colour!r}")
    snap = _snapshot(source)
    if units == "physical":
        snap.to_physical("the trajectory")
    elif units != "scaled":
        raise SegdropError(f"--units: must be scaled or physical, got {units!r}")
    n_frames = len(snap.time)
    if frames is None:
        indices = np.unique(np.linspace(0, n_frames - 1, min(n_frames, MAX_FRAMES)).round().astype(int))
    else:
        indices = parse_frames(frames, n_frames)
    length = snap.units["length"]
    scale = 1.0 if length == "L" else 1e3 * float(snap.attrs["physical_length_m"])
    half = 0.5 * width_L * scale
    size = marker_px * snap.diameter / snap.diameter.max()
    hover = np.array([f"{snap.kind_labels[int(k)] if int(k) < len(snap.kind_labels) else k}, d = {d:.3g} {length}"
                      for k, d in zip(snap.kind, snap.diameter)])
    # one trace (and legend entry) per kind, in its colour; by density one trace with a colour bar. Each trace
    # carries its particles' indices (customdata), so that the frames can be read back in particle order.
    if colour == "kind":
        groups = []
        for k in np.unique(snap.kind):
            members = np.flatnonzero(snap.kind == k)
            label = snap.kind_labels[int(k)] if int(k) < len(snap.kind_labels) else f"kind {int(k)}"
            groups.append((label, members, dict(size=size[members], color=KIND_COLOURS[int(k) % len(KIND_COLOURS)],
                                                opacity=0.9, line=dict(width=0))))
    else:
        members = np.arange(len(snap.kind))
        groups = [("particles (colour: ρ*)", members, dict(size=size, color=snap.density, colorscale="Viridis",
                                                          opacity=0.9, line=dict(width=0), colorbar=dict(title="ρ*")))]
    sx, sy, sz, si, sj, sk = _sphere(0.5 * EFFECTIVE_DIAMETER * scale)
    sphere = go.Mesh3d(x=sx, y=sy, z=sz, i=si, j=sj, k=sk, color="lightgrey", opacity=0.12, hoverinfo="skip",
                       name=f"droplet (diameter {EFFECTIVE_DIAMETER:g} L)", showlegend=True)

    def particles(k: int) -> list:
        x = frame_positions(snap, k)
        return [go.Scatter3d(x=x[members, 0], y=x[members, 1], z=x[members, 2], mode="markers", marker=marker,
                             text=hover[members], customdata=members, hoverinfo="text", name=label, showlegend=True)
                for label, members, marker in groups]

    from .export import cylinder_mesh, wall_patch

    cylinder = None if snap.cylinder is None else cylinder_mesh(*snap.cylinder)
    if cylinder is not None:  # the side's quads as two triangles each, then the floor's and lid's
        points, side, ends = cylinder
        faces = np.concatenate([side[:, [0, 1, 2]], side[:, [0, 2, 3]], ends])

    def walls(k: int) -> list:
        """Each wall as a square patch, and a cylinder vessel whole, in the co-moving frame of frame k (the liquid's
        walls move past the droplet)."""
        out = []
        for w, (point, normal) in enumerate(snap.walls):
            corners = wall_patch(point, normal, snap.centres[k], 2.0 * half) - snap.centres[k]
            out.append(go.Mesh3d(x=corners[:, 0], y=corners[:, 1], z=corners[:, 2], i=[0, 0], j=[1, 2], k=[2, 3],
                                 color="#a0785a", opacity=0.35, hoverinfo="skip", name=f"wall {w}", showlegend=True))
        if cylinder is not None:
            at = points - snap.centres[k]
            out.append(go.Mesh3d(x=at[:, 0], y=at[:, 1], z=at[:, 2], i=faces[:, 0], j=faces[:, 1], k=faces[:, 2],
                                 color="#a0785a", opacity=0.2, hoverinfo="skip", name="vessel", showlegend=True))
        return out

    time_unit = snap.units["time"]

    def title(k: int) -> str:
        return (f"t = {snap.time[k]:.4g} {time_unit if time_unit != 'L/U' else '(t*)'}, P = {snap.P[k]:.1f}% in the "
                f"droplet, centre at y = {snap.centres[k][1]:.4g} {length}")

    first = int(indices[0])
    # particles and walls move; the sphere, after them, does not
    traces = list(range(len(groups) + len(snap.walls) + (cylinder is not None)))
    fig = go.Figure(data=[*particles(first), *walls(first), sphere],
                    frames=[go.Frame(data=[*particles(int(k)), *walls(int(k))], traces=traces, name=str(int(k)),
                                     layout=go.Layout(title_text=title(int(k)))) for k in indices])
    axis = dict(range=[-half, half], autorange=False)
    fig.update_layout(
        title_text=title(first),
        scene=dict(xaxis=dict(title=f"x [{length}]", **axis), yaxis=dict(title=f"y − y_c [{length}] (gravity −y)", **axis),
                   zaxis=dict(title=f"z [{length}]", **axis), aspectmode="cube", camera=dict(up=dict(x=0, y=1, z=0))),
        updatemenus=[dict(type="buttons", showactive=False, x=0.05, y=0.05, buttons=[
            dict(label="▶", method="animate", args=[None, dict(frame=dict(duration=80, redraw=True), fromcurrent=True)]),
            dict(label="❚❚", method="animate", args=[[None], dict(mode="immediate", frame=dict(duration=0, redraw=False))])])],
        sliders=[dict(active=0, x=0.15, len=0.8, y=0.02, currentvalue=dict(prefix="frame "), steps=[
            dict(method="animate", label=str(int(k)),
                 args=[[str(int(k))], dict(mode="immediate", frame=dict(duration=0, redraw=True))]) for k in indices])],
        margin=dict(l=0, r=0, t=40, b=0), legend=dict(x=0.0, y=1.0))
    return fig


def view(source, **options):
    """The interactive 3D view of a trajectory in a notebook (Jupyter displays the returned figure).

    Parameters
    ----------
    source : path, xarray.Dataset or export.Snapshot
        A trajectory file, an in-memory trajectory, or a loaded snapshot.
    **options
        As `figure`: frames, colour (``kind`` or ``density``), units.

    Returns
    -------
    plotly.graph_objects.Figure
        Particles at their size, coloured by kind, the droplet sphere, a time slider and play button.
    """
    return figure(source, **options)


def write_html(run_file: Path, out: Path, **options) -> Path:
    """A self-contained HTML page (plotly's JavaScript included, no network needed) of `figure`,
    written atomically."""
    if not Path(run_file).is_file():
        raise SegdropError(f"run_file: {run_file} does not exist")
    fig = figure(Path(run_file), **options)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with replaced_atomically(out) as tmp:
        fig.write_html(str(tmp), include_plotlyjs=True, full_html=True, auto_play=False)
    return out

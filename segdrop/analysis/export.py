"""Trajectory files → particle files for ParaView and OVITO (writers only; no physics, no plotting).

Formats, each through the maintained writer the visualisation tools read (not hand-formatted text):

* ``xyz``  — one extended-XYZ file with every selected frame (ASE's writer; OVITO, ASE, VMD);
* ``vtu``  — one VTU file per frame, ``<stem>_<k>.vtu`` (meshio), and ``<stem>.vtu.series``, ParaView's
  JSON file-series index that gives each file its time t* (open that one in ParaView). XDMF is not
  offered: meshio's XDMF time series holds one fixed geometry, and the particles move.

Per particle: position (units of L), velocity (units of U), ``diameter`` and ``radius`` (units of L,
so that the glyphs have the particles' real size), ``density`` ρ*, ``kind`` (0, 1, …: see the
trajectory's ``kind`` flag_meanings), ``in_droplet`` (1 inside the 1.25 L effective droplet, the
mean-shift centre of `segdrop.analysis.observables`). Per frame: time t*, P (% in the droplet), droplet centre.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import xarray as xr

from ..io.atomic import replaced_atomically
from .observables import droplet_centre, eps_of
from ..errors import SegdropError
from ..io.trajectory import read_trajectory

FORMATS = ("xyz", "vtu")
FORMAT_ALIASES = {"vtk": "vtu", "extxyz": "xyz"}


def parse_frames(spec: str | None, n_frames: int) -> np.ndarray:
    """Frame indices from 'all', 'start:stop[:step]' (Python slice) or '0,5,-1'. Raises SegdropError."""
    if spec is None or spec.strip() in ("", "all"):
        return np.arange(n_frames)
    text = spec.strip()
    try:
        if ":" in text:
            if not re.fullmatch(r"-?\d*:-?\d*(:-?\d*)?", text):
                raise ValueError
            parts = [int(p) if p else None for p in text.split(":")]
            indices = np.arange(n_frames)[slice(*parts)]
        else:
            indices = np.array([int(p) for p in text.split(",")])
            if np.any(indices >= n_frames) or np.any(indices < -n_frames):
                raise SegdropError(f"--frames: index out of range for {n_frames} frames in {spec!r}")
            indices = np.where(indices < 0, indices + n_frames, indices)
    except ValueError:
        raise SegdropError(f"--frames: expected 'all', 'start:stop[:step]' or comma-separated indices, got {spec!r}") from None
    if len(indices) == 0:
        raise SegdropError(f"--frames: {spec!r} selects no frame of {n_frames}")
    return indices


class Snapshot:
    """What every writer needs of one trajectory, loaded once: positions (T, N, 3), velocities,
    per-particle columns, droplet membership (T, N) and centre (T, 3)."""

    def __init__(self, trajectory: xr.Dataset):
        self.time = trajectory["time"].values
        self.positions = np.stack([trajectory[k].values for k in ("x", "y", "z")], axis=-1)
        self.velocities = np.stack([trajectory[k].values for k in ("vx", "vy", "vz")], axis=-1)
        self.diameter = trajectory["diameter"].values * eps_of(trajectory)  # units of L
        self.density = trajectory["density"].values
        self.kind = trajectory["kind"].values.astype(np.int32)
        self.kind_labels = str(trajectory["kind"].attrs.get("flag_meanings", "all")).split()
        self.centres, self.inside = droplet_centre(self.positions)
        self.attrs = dict(trajectory.attrs)
        self.walls = walls_of(self.attrs)  # [(point (3,), unit normal (3,))], in the length unit
        self.cylinder = cylinder_of(self.attrs)  # a cylinder vessel (centre (3,), radius, height) or None

        self.units = {"length": "L", "velocity": "U", "time": "L/U"}

    def to_physical(self, path) -> None:
        """Lengths in mm, velocities in mm/s, times in s (from the trajectory's ``physical_*`` scales)."""
        if "physical_length_m" not in self.attrs:
            raise SegdropError(f"--units physical: {path} has no physical scales (its case was not given as an "
                               "experiment)")
        length_mm = 1e3 * float(self.attrs["physical_length_m"])
        speed_mm_s = 1e3 * float(self.attrs["physical_velocity_m_s"])
        self.positions = self.positions * length_mm
        self.centres = self.centres * length_mm
        self.walls = [(point * length_mm, normal) for point, normal in self.walls]
        if self.cylinder is not None:
            centre, radius, height = self.cylinder
            self.cylinder = (centre * length_mm, radius * length_mm, height * length_mm)
        self.diameter = self.diameter * length_mm
        self.velocities = self.velocities * speed_mm_s
        self.time = self.time * float(self.attrs["physical_time_s"])
        self.units = {"length": "mm", "velocity": "mm/s", "time": "s"}

    @property
    def P(self) -> np.ndarray:
        return 100.0 * self.inside.mean(axis=1)

    def point_data(self, k: int) -> dict[str, np.ndarray]:
        return {"velocity": self.velocities[k], "diameter": self.diameter, "radius": 0.5 * self.diameter,
                "density": self.density, "kind": self.kind, "in_droplet": self.inside[k].astype(np.int32)}


UNITS = ("scaled", "physical")


def _recorded_case(attrs: dict) -> dict:
    """The ``case`` mapping of a run's recorded config ({} where it cannot be read)."""
    import yaml

    try:
        case = (yaml.safe_load(attrs.get("config", "")) or {}).get("case", {})
    except (yaml.YAMLError, AttributeError):
        return {}
    return case if isinstance(case, dict) else {}


def _recorded_vessel(case: dict):
    """The recorded case's `inputs.schema.Vessel`, or None (none, or not readable)."""
    from ..inputs.schema import Vessel

    try:
        return Vessel.model_validate(case["vessel"]) if case.get("vessel") else None
    except ValueError:
        return None


def walls_of(attrs: dict) -> list[tuple[np.ndarray, np.ndarray]]:
    """The run's plane walls from its recorded config (``case.walls`` and a box vessel's faces, ``case.vessel``):
    [(point (3,), unit normal (3,))] in L. A cylinder vessel is `cylinder_of`'s."""
    case = _recorded_case(attrs)
    try:
        walls = list(case.get("walls") or [])
    except TypeError:
        return []
    vessel = _recorded_vessel(case)
    if vessel is not None:
        walls += [w.model_dump() for w in vessel.planes()]
    out = []
    for wall in walls:
        normal = np.asarray(wall["normal"], dtype=float)
        out.append((np.asarray(wall["point"], dtype=float), normal / np.linalg.norm(normal)))
    return out


def cylinder_of(attrs: dict) -> tuple[np.ndarray, float, float] | None:
    """The run's cylinder vessel from its recorded config: (centre (3,), radius, height) in L, or None."""
    vessel = _recorded_vessel(_recorded_case(attrs))
    if vessel is None or vessel.shape != "cylinder":
        return None
    return np.asarray(vessel.centre, dtype=float), float(vessel.radius), float(vessel.height)


CYLINDER_SEGMENTS = 48  # a drawn cylinder's facets around its axis


def cylinder_mesh(centre: np.ndarray, radius: float, height: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A vertical cylinder for drawing: (points (2S + 2, 3), side quads (S, 4), floor and lid triangles (2S, 3)),
    S = CYLINDER_SEGMENTS; the rings' points first (bottom, then top), then the floor's and the lid's centres."""
    angle = 2.0 * np.pi * np.arange(CYLINDER_SEGMENTS) / CYLINDER_SEGMENTS
    ring = np.stack([radius * np.cos(angle), np.zeros_like(angle), radius * np.sin(angle)], axis=1)
    lift = np.array([0.0, 0.5 * height, 0.0])
    points = np.concatenate([centre + ring - lift, centre + ring + lift, [centre - lift, centre + lift]])
    s = CYLINDER_SEGMENTS
    k = np.arange(s)
    side = np.stack([k, (k + 1) % s, s + (k + 1) % s, s + k], axis=1)
    floor = np.stack([np.full(s, 2 * s), (k + 1) % s, k], axis=1)
    lid = np.stack([np.full(s, 2 * s + 1), s + k, s + (k + 1) % s], axis=1)
    return points, side, np.concatenate([floor, lid])


def wall_patch(point: np.ndarray, normal: np.ndarray, centre: np.ndarray, half: float) -> np.ndarray:
    """The corners (4, 3), in order round the square, of a square of side 2 × half of the plane (point, unit
    normal), centred where ``centre`` projects onto it."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    first = np.cross(normal, helper)
    first /= np.linalg.norm(first)
    second = np.cross(normal, first)
    foot = centre - float((centre - point) @ normal) * normal
    return np.array([foot + half * (a * first + b * second) for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))])


def export(path: Path, fmt: str, out_dir: Path, frames: str | None = None, units: str = "scaled") -> list[Path]:
    """Write the selected frames of a trajectory file in one format, for OVITO or ParaView.

    Parameters
    ----------
    path : Path
        A trajectory file.
    fmt : str
        ``xyz`` (extended XYZ, one file) or ``vtu`` (one VTU a frame and a ``.vtu.series``).
    out_dir : Path
    frames : str, optional
        A frame selection ``start:stop:step`` (default: every frame).
    units : str
        ``scaled`` (lengths / L, time t*) or ``physical`` (mm, mm/s, s; only for a case made from an
        experiment, whose trajectory carries ``physical_*`` scales).

    Returns
    -------
    list of Path
        The files written (each written whole or not at all).
    """
    fmt = FORMAT_ALIASES.get(fmt, fmt)
    if fmt not in FORMATS:
        raise SegdropError(f"--format: must be one of {', '.join(FORMATS)} (or vtk, extxyz), got {fmt!r}")
    if units not in UNITS:
        raise SegdropError(f"--units: must be one of {', '.join(UNITS)}, got {units!r}")
    try:
        trajectory = read_trajectory(path)
    except (OSError, ValueError) as exc:
        raise SegdropError(f"{path}: cannot read trajectory ({exc.__class__.__name__})") from None
    snap = Snapshot(trajectory)
    if units == "physical":
        snap.to_physical(path)
    indices = parse_frames(frames, len(snap.time))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = Path(path).stem
    writer = {"xyz": _write_xyz, "vtu": _write_vtu}[fmt]
    return writer(snap, indices, out_dir, stem)


def _write_xyz(snap: Snapshot, indices, out_dir: Path, stem: str) -> list[Path]:
    from ase import Atoms
    from ase.io import write

    images = []
    for k in indices:
        atoms = Atoms(symbols=["X"] * len(snap.diameter), positions=snap.positions[k], pbc=False)
        for name, values in snap.point_data(k).items():
            atoms.new_array(name, np.ascontiguousarray(values))
        atoms.info.update(time=float(snap.time[k]), P=float(snap.P[k]), frame=int(k),
                          droplet_centre=snap.centres[k].tolist(), kinds=" ".join(snap.kind_labels),
                          length_unit=snap.units["length"], velocity_unit=snap.units["velocity"],
                          time_unit=snap.units["time"])
        images.append(atoms)
    target = out_dir / f"{stem}.extxyz"
    _atomic(target, lambda tmp: write(tmp, images, format="extxyz"))
    return [target]


def _write_vtu(snap: Snapshot, indices, out_dir: Path, stem: str) -> list[Path]:
    import meshio

    written = []
    cells = [("vertex", np.arange(len(snap.diameter)).reshape(-1, 1))]
    width = max(4, len(str(int(indices.max()))))
    for k in indices:
        mesh = meshio.Mesh(snap.positions[k], cells, point_data=snap.point_data(k),
                           field_data={"time": np.array([snap.time[k]]), "P": np.array([snap.P[k]])})
        # VTU field data holds numbers only: the units are the ones asked for (--units), not stored
        target = out_dir / f"{stem}_{int(k):0{width}d}.vtu"
        _atomic(target, lambda tmp: meshio.write(tmp, mesh, file_format="vtu"))
        written.append(target)
    if snap.walls or snap.cylinder is not None:  # the walls, fixed in the liquid's frame: a plane as one quad as
        # wide as the run's extent, a cylinder vessel as its side's quads and its floor's and lid's triangles
        low, high = snap.positions.reshape(-1, 3).min(axis=0), snap.positions.reshape(-1, 3).max(axis=0)
        half = 0.5 * float(np.max(high - low)) + float(snap.diameter.max()) * 10
        corners = [wall_patch(point, normal, 0.5 * (low + high), half) for point, normal in snap.walls]
        points = list(corners)
        quads = np.arange(4 * len(corners)).reshape(-1, 4)
        wall_ids = [np.arange(len(corners), dtype=np.int32)]
        blocks = [("quad", quads)]
        if snap.cylinder is not None:
            at, side, ends = cylinder_mesh(*snap.cylinder)
            offset = 4 * len(corners)
            points.append(at)
            blocks = [("quad", np.concatenate([quads, side + offset])), ("triangle", ends + offset)]
            wall_ids = [np.concatenate([wall_ids[0], np.full(len(side), len(corners), np.int32)]),
                        np.full(len(ends), len(corners), np.int32)]
        mesh = meshio.Mesh(np.concatenate(points), blocks, cell_data={"wall": wall_ids})
        target = out_dir / f"{stem}_walls.vtu"
        _atomic(target, lambda tmp: meshio.write(tmp, mesh, file_format="vtu"))
        walls_file = target
    else:
        walls_file = None
    series = out_dir / f"{stem}.vtu.series"
    record = {"file-series-version": "1.0",
              "files": [{"name": p.name, "time": float(snap.time[k])} for p, k in zip(written, indices)]}
    _atomic(series, lambda tmp: Path(tmp).write_text(json.dumps(record, indent=1)))
    return written + [series] + ([walls_file] if walls_file is not None else [])


def _atomic(target: Path, write) -> None:
    with replaced_atomically(target) as tmp:
        write(str(tmp))

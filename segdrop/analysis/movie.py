"""Movies and stills of one trajectory (`segdrop movie`): the droplet in its co-moving frame, side and
top views, particles at their size, coloured by kind or bin. matplotlib and imageio only; reads an
`export.Snapshot`, writes the file it is asked for.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io.atomic import replaced_atomically
from .figures import pyplot, save_figure

MOVIE_COLOURS = ("tab:blue", "tab:red", "tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:pink",
                "tab:gray", "tab:olive", "tab:cyan")


def droplet_movie(snap, out: Path, fps: int = 12, frames=None, progress: bool = True,
                  width_L: float = 3.0) -> tuple[Path, str | None]:
    """Render a trajectory (`export.Snapshot`) as a movie: side view (x, y) and top view (x, z) in the
    droplet's co-moving frame, particles drawn at their size and coloured by kind/bin, t* and P in
    the corner. ``out``: .mp4 (needs imageio-ffmpeg) or .gif. Without ffmpeg an .mp4 request is
    written as .gif instead; the returned note says so. Returns (path written, note or None)."""
    import imageio.v2 as imageio

    out = Path(out)
    note = None
    if out.suffix.lower() == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            out = out.with_suffix(".gif")
            note = f"no ffmpeg (pip install imageio-ffmpeg) -> wrote a GIF instead: {out}"
    elif out.suffix.lower() != ".gif":
        raise ValueError(f"movie: the output must end in .mp4 or .gif, got {out.name!r}")
    plt = pyplot()
    indices = np.arange(len(snap.time)) if frames is None else frames
    fig, (side, top) = plt.subplots(1, 2, figsize=(9, 4.8), dpi=100)
    half = 0.5 * width_L
    # marker area in points² for a diameter in L: axis width in points / axis width in L
    points_per_L = fig.get_size_inches()[0] * 72 * 0.42 / width_L
    sizes = (snap.diameter * points_per_L) ** 2
    colours = np.array([MOVIE_COLOURS[k % len(MOVIE_COLOURS)] for k in snap.kind])
    legend = [plt.Line2D([], [], ls="", marker="o", color=MOVIE_COLOURS[k % len(MOVIE_COLOURS)], label=label)
              for k, label in enumerate(snap.kind_labels)] if len(snap.kind_labels) > 1 else []
    with replaced_atomically(out) as tmp:  # a killed render leaves no half movie
        timing = {"duration": 1000.0 / fps, "loop": 0} if out.suffix == ".gif" else {"fps": fps, "macro_block_size": 1}
        writer = imageio.get_writer(tmp, **timing)
        bar = None
        if progress:
            from rich.progress import Progress as RichProgress

            bar = RichProgress(transient=True)
            task = bar.add_task(f"rendering {out.name}", total=len(indices))
            bar.start()
        try:
            for k in indices:
                rel = snap.positions[k] - snap.centres[k]
                for ax, (a, b), title in ((side, (0, 1), "side view (x, y)"), (top, (0, 2), "top view (x, z)")):
                    ax.clear()
                    ax.scatter(rel[:, a], rel[:, b], s=sizes, c=colours, linewidths=0, alpha=0.8)
                    circle = plt.Circle((0, 0), 0.625, fill=False, color="grey", lw=0.6, ls="--")
                    ax.add_patch(circle)
                    ax.set_xlim(-half, half)
                    ax.set_ylim(-half, half)
                    ax.set_aspect("equal")
                    ax.set_title(title, fontsize=9)
                    ax.set_xlabel("x − x_c [L]")
                    ax.set_ylabel(("y − y_c" if b == 1 else "z − z_c") + " [L]")
                side.text(0.02, 0.97, f"t* = {snap.time[k]:.2f}\nP = {snap.P[k]:.0f}%", transform=side.transAxes,
                          va="top", fontsize=9, family="monospace", bbox=dict(facecolor="white", alpha=0.8, lw=0))
                if legend:
                    top.legend(handles=legend, loc="upper right", fontsize=8)
                fig.canvas.draw()
                image = np.asarray(fig.canvas.buffer_rgba())[..., :3]
                writer.append_data(image)
                if bar is not None:
                    bar.advance(task)
        finally:
            writer.close()
            plt.close(fig)
            if bar is not None:
                bar.stop()
    return out, note


def droplet_still(snap, out: Path, frames, width_L: float = 3.0) -> Path:
    """Side views (x, y) in the droplet's co-moving frame at the given frame indices, side by side,
    as one PNG: particles at their size (at least a visible dot: large droplets hold tiny spheres),
    coloured by kind, t* and P in each panel."""
    plt = pyplot()
    frames = list(frames)
    fig, axes = plt.subplots(1, len(frames), figsize=(3.2 * len(frames), 3.6), dpi=110, squeeze=False)
    half = 0.5 * width_L
    points_per_L = 3.2 * 72 * 0.8 / width_L
    sizes = np.maximum((snap.diameter * points_per_L) ** 2, 0.02)
    colours = np.array([MOVIE_COLOURS[k % len(MOVIE_COLOURS)] for k in snap.kind])
    for ax, k in zip(axes[0], frames):
        rel = snap.positions[k] - snap.centres[k]
        ax.scatter(rel[:, 0], rel[:, 1], s=sizes, c=colours, linewidths=0, alpha=0.5, rasterized=True)
        ax.add_patch(plt.Circle((0, 0), 0.625, fill=False, color="grey", lw=0.6, ls="--"))
        ax.set_xlim(-half, half)
        ax.set_ylim(-half, half)
        ax.set_aspect("equal")
        ax.set_title(f"t* = {snap.time[k]:.2f}, P = {snap.P[k]:.1f}%", fontsize=9)
        ax.set_xlabel("x − x_c [L]")
    axes[0, 0].set_ylabel("y − y_c [L]")
    if len(snap.kind_labels) > 1:
        axes[0, -1].legend(handles=[plt.Line2D([], [], ls="", marker="o", color=MOVIE_COLOURS[k % len(MOVIE_COLOURS)],
                                               label=label) for k, label in enumerate(snap.kind_labels)],
                           loc="upper right", fontsize=7)
    fig.suptitle(f"{len(snap.diameter)} particles, droplet frame (dashed: 1.25 x initial radius)", fontsize=9)
    return save_figure(fig, Path(out))

"""NetCDF trajectory layout: frames journalled as they come, consolidated and renamed atomically, read, check.

One file per (case, seed): ``<runs>/<sweep>/<case_id>/seed-<k>.nc``. While running, its frames go to the
append-only journal ``seed-<k>.partial.journal`` and its state to ``seed-<k>.checkpoint.npz`` after every
frame (`TrajectoryWriter`: a SIGKILL at any instant costs at most the frames since the last checkpoint); on
success the journal is written out as the NetCDF file under ``seed-<k>.partial.nc``, the global attribute
``complete = 1`` set, and the file renamed into place with ``os.replace`` (atomic on one filesystem), so a
file under the final name is always complete. A failed job leaves ``seed-<k>.failed.json`` with the error
instead.

Layout (CF-style, every variable has ``long_name`` and ``units = "1"``; lengths in units of the
droplet diameter L, velocities in units of U, time in L/U)::

    dims      time (unlimited), particle
    coords    time (t*), particle (index)
    (time, particle)  x, y, z, vx, vy, vz        float64, zlib-compressed
    (particle)        diameter (d*), density (ρ*), settling_speed (U_n*), kind (int32, flag_values/flag_meanings)
    (time)            steps, rejected_steps, kernel_evaluations, solver_iterations, solver_residual, min_gap
    global attrs      Conventions, title, source, history, segdrop_version, git_commit, config (resolved
                      YAML), config_hash, case_id, seed, dynamics, derived parameters, wall_time, pair_sum_time (seconds in
                      pair sums, whole run), resumed_from (t* of each resume after an interruption), complete
"""
from __future__ import annotations

import datetime as _dt
import errno
import itertools
import json
import os
import struct
import zipfile
import zlib
from pathlib import Path
from typing import Any

import netCDF4
import numpy as np
import xarray as xr
import yaml

from .atomic import replaced_atomically, write_text_atomically
from .faults import fault_point
from .._version import __version__
from .provenance import git_commit, software_versions
from ..inputs.sweep import ResolvedCase, canonical_json
from ..errors import DiskError, StoreError
from ..model.frame import DIAGNOSTICS, Frame
from ..model.scene import Scene

# `numerics.wall_every` other than 1: refreshes, held evaluations and the largest measured interval error (relative)
WALL_CLOCK_TOTALS = ("wall_refreshes", "wall_held_evaluations", "wall_clock_error")
POSITION_VARS = {"x": "x position", "y": "y position (gravity along -y)", "z": "z position"}
VELOCITY_VARS = {"vx": "x velocity", "vy": "y velocity", "vz": "z velocity"}
TIME_ATTRS = {"long_name": "time t*", "units": "1", "standard_name": "time", "scaling": "t / (L/U)"}
PARTICLE_ATTRS = {"long_name": "particle index", "units": "1"}


def frame_var_attrs(name: str) -> dict[str, str]:
    """Attributes of a (time, particle) position or velocity variable."""
    if name in POSITION_VARS:
        return {"long_name": POSITION_VARS[name], "units": "1", "scaling": "length / L"}
    return {"long_name": VELOCITY_VARS[name], "units": "1", "scaling": "velocity / U"}


def particle_vars(pop) -> dict[str, tuple[np.ndarray, dict]]:
    """The per-particle variables (values (N,), attributes) of a population, in file order."""
    return {
        "diameter": (pop.diameter, {"long_name": "particle diameter d*", "units": "1"}),
        "density": (pop.density, {"long_name": "particle density rho*", "units": "1"}),
        "settling_speed": (pop.settling_speed, {"long_name": "isolated settling speed U_n*", "units": "1"}),
        "kind": (pop.kind.astype(np.int32), {"long_name": "particle kind (species index or bin number)", "units": "1",
                                             "flag_values": np.asarray(pop.kind_values, dtype=np.int32),
                                             "flag_meanings": " ".join(pop.kind_labels)}),
    }


SCALING = "dimensionless: lengths / L (droplet diameter), velocities / U (isolated nominal settling speed), time / (L/U)"


def resolved_config(case: ResolvedCase, seed: int) -> dict[str, Any]:
    return {**case.resolved, "seed": int(seed)}


def config_yaml(config: dict[str, Any]) -> str:
    return yaml.safe_dump(config, sort_keys=True, default_flow_style=None, width=1_000_000)


def config_hash(case: ResolvedCase) -> str:
    """Full SHA-256 of the canonical resolved case + numerics (its first 12 digits are the case_id)."""
    import hashlib

    from ..inputs.sweep import hash_view

    return hashlib.sha256(canonical_json(hash_view(case.resolved)).encode()).hexdigest()


def global_attrs(case: ResolvedCase, seed: int, scene: Scene) -> dict[str, Any]:
    params = scene.params.as_dict()
    return {
        "Conventions": "CF-1.8",
        "title": f"segdrop suspension-droplet trajectory, case {case.case_id} seed {seed}",
        "source": f"segdrop {__version__}",
        "history": f"{_dt.datetime.now(_dt.timezone.utc).isoformat(timespec='seconds')} created by segdrop {__version__}",
        "segdrop_version": __version__,
        "git_commit": git_commit(),
        **software_versions(),
        "config": config_yaml(resolved_config(case, seed)),
        "config_hash": config_hash(case),
        "case_id": case.case_id,
        "seed": int(seed),
        "dynamics": scene.dynamics,
        "pair_sum": scene.summation,
        "scaling": SCALING,
        "kind_labels": " ".join(scene.population.kind_labels),
        **{f"param_{k}": float(v) for k, v in params.items()},
        **physical_attrs(case.case),
    }


def physical_attrs(case) -> dict[str, float]:
    """The physical scales of a case made from an experiment (README "experiment"): L in m, U in m/s and
    the time unit L/U in s, for figures and exports in mm and s; empty for a dimensionless case."""
    if case.physical is None:
        return {}
    scale = case.physical
    return {"physical_length_m": float(scale.length_m), "physical_velocity_m_s": float(scale.velocity_m_s),
            "physical_time_s": float(scale.length_m / scale.velocity_m_s)}


class TrajectoryWriter:
    """Journals frames as they come; `finalize` consolidates them into the one NetCDF trajectory, atomically.

    Why a journal and not the NetCDF file itself while running: HDF5 is not crash-consistent — a SIGKILL inside
    a flush can leave its metadata unreadable (measured: 2 of 16 kills of a write-heavy job, "NetCDF: HDF
    error"), and the job then lost every checkpointed frame. The journal ``<final>.partial.journal`` is
    append-only: each frame one record (a header with its index, length and CRC-32, then t, x, v and the
    diagnostics as float64). A kill can leave at most a torn last record, which its CRC or length gives away;
    nothing before it is ever rewritten. After every frame the integrator's full state is checkpointed to
    ``<final>.checkpoint.npz`` (the journal fsynced first, then the state written under a temporary name,
    fsynced and renamed), so a killed run resumes after its last checkpoint (`open_resume`) with every frame
    up to it, and produces the same trajectory, bit for bit, as an uninterrupted run. `finalize` writes the
    NetCDF file from the journal under ``<final>.partial.nc``, marks it complete and renames it into place; a
    kill during that leaves the journal and checkpoint, and the resumed job consolidates again.
    """

    def __init__(self, final_path: Path, case: ResolvedCase, seed: int, scene: Scene, keep_checkpoint: bool = False,
                 frames: int = 0):
        """Start a journal (``frames = 0``), or go on appending to a resumed one holding ``frames`` frames."""
        self.final_path = Path(final_path)
        self.partial_path = partial_path(self.final_path)
        self.journal_path = journal_path(self.final_path)
        self.checkpoint_path = checkpoint_path(self.final_path)
        self.case, self.seed, self.scene = case, seed, scene
        self.elapsed_before = 0.0
        self.resumed_from: list[str] = []  # t* of every resume of this job (provenance)
        self.n_frames = frames
        self.record_values = 1 + 6 * scene.population.size + len(DIAGNOSTICS)
        self.final_path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self.partial_path.unlink(missing_ok=True)
            if frames == 0:
                if not keep_checkpoint:
                    self.checkpoint_path.unlink(missing_ok=True)
                header = json.dumps({"format": JOURNAL_FORMAT, "config_hash": config_hash(case), "seed": int(seed),
                                     "particles": int(scene.population.size), "diagnostics": list(DIAGNOSTICS)})
                with replaced_atomically(self.journal_path, durable=True) as tmp:
                    tmp.write_bytes(JOURNAL_MAGIC + struct.pack("<I", len(header)) + header.encode())
            self.journal = open(self.journal_path, "ab")
        except OSError as exc:
            raise StoreError(f"cannot write {self.journal_path}: {exc.strerror or exc}") from None

    def write(self, frame: Frame) -> None:
        """Append a frame to the journal, then checkpoint its state. A failed write raises DiskError naming
        the file; the journal and the previous checkpoint are left as they were for a resume."""
        try:
            self._write(frame)
        except OSError as exc:
            raise _disk_error(self.journal_path, exc) from None
        if frame.state is not None:
            try:
                self.journal.flush()
                os.fsync(self.journal.fileno())  # the frames a checkpoint counts are on disk before it is
                self._checkpoint(frame.state)
            except OSError as exc:
                raise _disk_error(self.checkpoint_path, exc) from None

    def _write(self, frame: Frame) -> None:
        values = np.concatenate([[frame.t], frame.x[:, 0], frame.x[:, 1], frame.x[:, 2], frame.v[:, 0],
                                 frame.v[:, 1], frame.v[:, 2],
                                 [frame.diagnostics.get(name, np.nan) for name in DIAGNOSTICS]]).astype("<f8")
        payload = values.tobytes()
        record = RECORD_HEADER.pack(RECORD_MAGIC, self.n_frames, len(payload), zlib.crc32(payload)) + payload
        half = len(record) // 2
        self.journal.write(record[:half])
        fault_point("journal-append", lambda: self.journal.flush())  # a kill here tears the record
        self.journal.write(record[half:])
        self.journal.flush()
        self.n_frames += 1

    def _checkpoint(self, state: dict) -> None:
        """Write the state to a temporary file and rename it over the checkpoint: a failure at any
        point leaves the previous checkpoint whole."""
        with replaced_atomically(self.checkpoint_path, durable=True) as tmp:
            with open(tmp, "wb") as handle:
                np.savez(handle, **state, **checkpoint_identity(), resumed_from=np.str_(" ".join(self.resumed_from)))
            fault_point("checkpoint-rename")  # written, not yet renamed over the old one
        fault_point("checkpoint-done")

    def frames(self):
        """The journal's frames in order: (t, x (N, 3), v (N, 3), diagnostics (D,)) per frame."""
        n = self.scene.population.size
        for values in read_journal(self.journal_path, self.n_frames, self.record_values):
            t = values[0]
            xv = values[1:1 + 6 * n].reshape(6, n)
            yield t, xv[:3].T, xv[3:].T, values[1 + 6 * n:]

    def consolidate(self, totals: dict[str, float]) -> None:
        """Write every journalled frame into ``<final>.partial.nc`` (today's layout), marked complete."""
        scene, n = self.scene, self.scene.population.size
        with netCDF4.Dataset(self.partial_path, "w", format="NETCDF4") as ds:
            ds.setncatts(global_attrs(self.case, self.seed, scene))
            ds.setncattr("complete", 0)
            ds.createDimension("time", None)
            ds.createDimension("particle", n)
            chunk = (min(16, max(1, 65536 // max(n, 1))), n)
            t = ds.createVariable("time", "f8", ("time",))
            t.setncatts(TIME_ATTRS)
            p = ds.createVariable("particle", "i4", ("particle",))
            p.setncatts(PARTICLE_ATTRS)
            p[:] = np.arange(n, dtype=np.int32)
            for name in {**POSITION_VARS, **VELOCITY_VARS}:
                var = ds.createVariable(name, "f8", ("time", "particle"), zlib=True, complevel=4, shuffle=True,
                                        chunksizes=chunk)
                var.setncatts(frame_var_attrs(name))
            for name, (values, attrs) in particle_vars(scene.population).items():
                var = ds.createVariable(name, "i4" if name == "kind" else "f8", ("particle",))
                var.setncatts(attrs)
                var[:] = values
            for name, long_name in DIAGNOSTICS.items():
                var = ds.createVariable(name, "f8", ("time",))
                var.setncatts({"long_name": long_name, "units": "1"})
            for k, (time_k, x, v, diagnostics) in enumerate(self.frames()):
                ds["time"][k] = time_k
                for axis, name in enumerate(POSITION_VARS):
                    ds[name][k, :] = x[:, axis]
                for axis, name in enumerate(VELOCITY_VARS):
                    ds[name][k, :] = v[:, axis]
                for j, name in enumerate(DIAGNOSTICS):
                    ds[name][k] = diagnostics[j]
                if k == self.n_frames // 2:
                    fault_point("consolidate", ds.sync)  # a kill here leaves a half-written partial file
            ds.setncattr("wall_time", float(totals["wall_time"]) + self.elapsed_before)
            ds.setncattr("pair_sum_time", float(totals.get("pair_sum_time", 0.0)))
            for name in WALL_CLOCK_TOTALS:  # the walls on their own clock only (`model.wall_clock`)
                if name in totals:
                    ds.setncattr(name, float(totals[name]))
            ds.setncattr("resumed_from", " ".join(self.resumed_from))  # t* of each resume ("" if none)
            ds.setncattr("complete", 1)

    def finalize(self, totals: dict[str, float]) -> Path:
        """Consolidate, rename into place (atomic), then remove the journal and the checkpoint."""
        self.journal.close()
        try:
            self.consolidate(totals)
            with open(self.partial_path, "rb+") as handle:
                os.fsync(handle.fileno())
            os.replace(self.partial_path, self.final_path)
        except (OSError, RuntimeError) as exc:
            raise _disk_error(self.partial_path, exc) from None
        fault_point("finalize-rename")  # the trajectory is in place; the journal not yet removed
        self.journal_path.unlink(missing_ok=True)
        self.checkpoint_path.unlink(missing_ok=True)
        return self.final_path

    def abort(self) -> None:
        """Close and remove the journal (the job failed; nothing half-written remains)."""
        try:
            self.journal.close()
        finally:
            for path in (self.journal_path, self.partial_path, self.checkpoint_path):
                path.unlink(missing_ok=True)

    def close(self) -> None:
        """Close without finishing (interrupted): journal and checkpoint stay for a resume."""
        self.journal.close()


JOURNAL_FORMAT = 1
JOURNAL_MAGIC = b"SEGDROP-JOURNAL\n"
RECORD_MAGIC = b"FRM1"
RECORD_HEADER = struct.Struct("<4sIQI")  # magic, frame index, payload bytes, CRC-32 of the payload


def journal_header(path: Path) -> tuple[dict, int]:
    """(the journal's header, the offset of its first record); ValueError when it is not a journal."""
    with open(path, "rb") as handle:
        magic = handle.read(len(JOURNAL_MAGIC))
        size = handle.read(4)
        if magic != JOURNAL_MAGIC or len(size) != 4:
            raise ValueError("not a segdrop journal")
        (length,) = struct.unpack("<I", size)
        header = json.loads(handle.read(length).decode())
    return header, len(JOURNAL_MAGIC) + 4 + length


def _records(path: Path):
    """(payload bytes, byte offset after the record) of each whole record in order; stops at the first torn
    or foreign one (a short read, another magic, an index out of order, a CRC that does not match)."""
    _, offset = journal_header(path)
    with open(path, "rb") as handle:
        handle.seek(offset)
        k = 0
        while True:
            head = handle.read(RECORD_HEADER.size)
            if len(head) < RECORD_HEADER.size:
                return
            magic, index, length, crc = RECORD_HEADER.unpack(head)
            payload = handle.read(length)
            if magic != RECORD_MAGIC or index != k or len(payload) != length or zlib.crc32(payload) != crc:
                return
            offset += RECORD_HEADER.size + length
            yield payload, offset
            k += 1


def read_journal(path: Path, frames: int, values: int):
    """The first ``frames`` records of a journal, as float64 arrays of ``values`` each (ValueError if fewer)."""
    count = 0
    for payload, _ in itertools.islice(_records(path), frames):
        record = np.frombuffer(payload, dtype="<f8")
        if record.size != values:
            raise ValueError(f"{path.name}: record {count} holds {record.size} values, not {values}")
        yield record
        count += 1
    if count < frames:
        raise ValueError(f"{path.name}: {count} whole frames, {frames} expected")


def whole_records(path: Path, upto: int | None = None) -> tuple[int, int]:
    """(whole records in the journal, at most ``upto``; the byte offset after the last of them)."""
    count, end = 0, journal_header(path)[1]
    for _, end in itertools.islice(_records(path), upto):
        count += 1
    return count, end


def checkpoint_identity() -> dict[str, np.ndarray]:
    """What a checkpoint must share with the code that resumes it: the checkpoint layout, segdrop's
    version and commit (another version may step differently: its state is not this one's)."""
    return {"checkpoint_format": np.int64(CHECKPOINT_FORMAT), "segdrop_version": np.str_(__version__),
            "segdrop_commit": np.str_(git_commit())}


CHECKPOINT_FORMAT = 2  # 2: the frames are in a journal beside it (1: in the partial NetCDF file)


def _disk_error(path: Path, exc: Exception) -> DiskError:
    reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
    if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
        reason += " (the journal and the last checkpoint are kept: `segdrop run` resumes once there is room)"
    return DiskError(f"cannot write {path}: {reason}")


def open_resume(final_path: Path, case: ResolvedCase, seed: int, scene: Scene,
                note=None) -> tuple[TrajectoryWriter, dict] | None:
    """(writer appending after the checkpointed frame, integrator state) for an interrupted job, or
    None when there is nothing usable to resume (no checkpoint, another config, an unreadable journal or
    one that lacks a checkpointed frame, a checkpoint of another segdrop version): the job then starts from
    t* = 0, and ``note(text)`` (if given) is told why."""
    final_path = Path(final_path)
    journal, checkpoint = journal_path(final_path), checkpoint_path(final_path)
    if not (journal.is_file() and checkpoint.is_file()):
        return None
    say = note or (lambda text: None)
    try:
        with np.load(checkpoint, allow_pickle=False) as data:
            state = {k: data[k] for k in data.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:  # truncated, not a checkpoint
        say(f"checkpoint {checkpoint.name} unreadable ({exc.__class__.__name__}): rerun from t* = 0")
        return None
    identity = checkpoint_identity()
    found = {k: state.pop(k).item() if k in state else None for k in identity}
    expected = {k: v.item() for k, v in identity.items()}
    if found != expected:
        say(f"checkpoint {checkpoint.name} is from segdrop {found['segdrop_version']} ({found['segdrop_commit']}), "
            f"not {expected['segdrop_version']} ({expected['segdrop_commit']}): rerun from t* = 0")
        return None
    frames = int(state["frame_index"]) + 1
    try:
        header, _ = journal_header(journal)
        if header.get("config_hash") != config_hash(case) or header.get("seed") != int(seed) \
                or header.get("particles") != scene.population.size or header.get("diagnostics") != list(DIAGNOSTICS):
            return None
        whole, end = whole_records(journal, frames)
        if whole < frames:
            say(f"journal {journal.name} holds {whole} whole frames, the checkpoint {frames}: rerun from t* = 0")
            return None
        # drop what follows the checkpointed frame (a torn record, or frames whose checkpoint never landed:
        # the resumed run computes them again, to the same bits)
        with open(journal, "rb+") as handle:
            handle.truncate(end)
            os.fsync(handle.fileno())
    except (OSError, ValueError, KeyError, UnicodeDecodeError):
        say(f"journal {journal.name} unreadable: rerun from t* = 0")
        return None
    writer = TrajectoryWriter(final_path, case, seed, scene, keep_checkpoint=True, frames=frames)
    writer.elapsed_before = float(state.get("wall_time", 0.0))
    writer.resumed_from = str(state.pop("resumed_from", np.str_(""))).split() + [f"{float(state['t']):.6g}"]
    return writer, state


def remove_leftovers(final_path: Path) -> list[Path]:
    """Remove a finished trajectory's journal, checkpoint and partial file, which a kill between its rename into
    place and their removal (`TrajectoryWriter.finalize`) leaves behind; returns what was removed."""
    removed = []
    for path in (journal_path(final_path), checkpoint_path(final_path), partial_path(final_path)):
        if path.exists():
            path.unlink(missing_ok=True)
            removed.append(path)
    return removed


def journal_path(final_path: Path) -> Path:
    return final_path.with_name(final_path.stem + ".partial.journal")


def partial_path(final_path: Path) -> Path:
    return final_path.with_name(final_path.stem + ".partial.nc")


def checkpoint_path(final_path: Path) -> Path:
    return final_path.with_name(final_path.stem + ".checkpoint.npz")


def failure_path(final_path: Path) -> Path:
    return final_path.with_name(final_path.stem + ".failed.json")


def dataset_from_frames(frames: list[Frame], case: ResolvedCase, seed: int, scene: Scene,
                        totals: dict[str, float]) -> xr.Dataset:
    """The in-memory Dataset with the same variables and attributes as a finished file."""
    pop = scene.population
    n = pop.size
    times = np.array([f.t for f in frames])
    data_vars: dict[str, Any] = {}
    for axis, name in enumerate(POSITION_VARS):
        data_vars[name] = (("time", "particle"), np.stack([f.x[:, axis] for f in frames]), frame_var_attrs(name))
    for axis, name in enumerate(VELOCITY_VARS):
        data_vars[name] = (("time", "particle"), np.stack([f.v[:, axis] for f in frames]), frame_var_attrs(name))
    for name, (values, attrs) in particle_vars(pop).items():
        data_vars[name] = ("particle", values, attrs)
    for name, long_name in DIAGNOSTICS.items():
        data_vars[name] = ("time", np.array([f.diagnostics.get(name, np.nan) for f in frames], dtype=float),
                           {"long_name": long_name, "units": "1"})
    coords = {"time": ("time", times, TIME_ATTRS), "particle": ("particle", np.arange(n, dtype=np.int32), PARTICLE_ATTRS)}
    attrs = global_attrs(case, seed, scene)
    attrs.update(complete=1, wall_time=float(totals["wall_time"]), pair_sum_time=float(totals.get("pair_sum_time", 0.0)),
                 resumed_from="", **{name: float(totals[name]) for name in WALL_CLOCK_TOTALS if name in totals})
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)


def read_trajectory(path: str | Path) -> xr.Dataset:
    """Open a finished trajectory, loaded into memory (the file is closed).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    xarray.Dataset
        The layout `simulate` returns.
    """
    with xr.open_dataset(path, engine="netcdf4") as ds:
        return ds.load()


def finished_hash(path: Path) -> str | None:
    """The stored config_hash of a complete, readable trajectory file, else None (missing/partial/corrupt)."""
    if not path.is_file():
        return None
    try:
        with netCDF4.Dataset(path) as ds:
            if int(getattr(ds, "complete", 0)) != 1:
                return None
            n_time = len(ds.dimensions["time"])
            if n_time == 0 or ds["x"].shape != (n_time, len(ds.dimensions["particle"])):
                return None
            ds["x"][-1, :]  # force a read of the last frame: a truncated file fails here
            return str(ds.getncattr("config_hash"))
    except (OSError, RuntimeError, KeyError, AttributeError, IndexError, ValueError):
        return None


def write_failure(final_path: Path, message: str) -> None:
    write_text_atomically(failure_path(final_path), json.dumps({"error": message}, indent=1))


def read_failure(final_path: Path) -> str | None:
    path = failure_path(final_path)
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text()).get("error", "failed")
    except (OSError, ValueError):
        return "failed"

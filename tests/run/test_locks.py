"""Job locks on a shared filesystem (segdrop/run/locks.py), with the faults a cluster produces simulated on
one machine: a lock "from another host" (``SEGDROP_HOST`` sets the identity a process writes), old
heartbeats (file modification times set back), many processes racing for one stale lock, a requeued
task meeting its first incarnation, a full disk, and broken or foreign checkpoints. Each ends with
the finished trajectory bitwise equal to a clean run's and nothing half-written taken for finished."""
import errno
import json
import multiprocessing
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import yaml

from segdrop.inputs.sweep import load_sweep
from segdrop.errors import JobLocked
from segdrop.run.locks import HOST_ENV, JobLock, LockLost, lock_path, read_lock, release
from segdrop.run.runner import run_sweep
from segdrop.io.trajectory import TrajectoryWriter, checkpoint_path, journal_path

SWEEP = {"name": "locks", "case": {"N0": 40, "Re_d": 10.0, "beta": 0.5, "population": "two_kinds"},
         "numerics": {"t_end": 0.3, "output_every": 0.05}, "seeds": [0]}


def foreign_lock(path: Path, host: str = "node-b", pid: int = 4242, age: float = 0.0) -> dict:
    """A lock written by another host, its heartbeat ``age`` seconds old."""
    data = {"host": host, "pid": pid, "start": "123", "token": f"{host}-token", "taken": time.time() - age}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data) + "\n")
    stamp = time.time() - age
    os.utime(path, (stamp, stamp))
    return data


def test_lock_from_another_host_is_kept_while_its_heartbeat_is_fresh_and_taken_once_after(tmp_path):
    final = tmp_path / "case" / "seed-0.nc"
    foreign_lock(lock_path(final), age=5.0)
    with pytest.raises(JobLocked, match="node-b pid 4242"):
        JobLock(final, timeout=60.0).__enter__()
    assert read_lock(lock_path(final)).host == "node-b"  # untouched
    foreign_lock(lock_path(final), age=120.0)  # its owner stopped beating two timeouts ago
    with JobLock(final, timeout=60.0) as mine:
        info = read_lock(lock_path(final))
        assert info.token == mine.token and info.pid == os.getpid()
        with pytest.raises(JobLocked):  # a second runner, even in this process, does not take it again
            JobLock(final, timeout=60.0).__enter__()
    assert not lock_path(final).exists()  # released
    assert not list(final.parent.glob("*.claim.*")) and not list(final.parent.glob("*.takeover"))


def test_heartbeat_keeps_a_lock_alive_and_an_owner_notices_a_takeover(tmp_path):
    final = tmp_path / "seed-0.nc"
    with JobLock(final, timeout=60.0, heartbeat=0.05) as mine:
        old = time.time() - 3600
        os.utime(lock_path(final), (old, old))
        time.sleep(0.3)  # the heartbeat thread refreshes the modification time
        assert read_lock(lock_path(final)).age < 60.0
        mine.verify()
        release(lock_path(final))  # a user's `segdrop unlock --force`, or a takeover
        foreign_lock(lock_path(final))
        time.sleep(0.3)
        assert mine.lost
        with pytest.raises(LockLost):
            mine.verify()
    assert read_lock(lock_path(final)).host == "node-b"  # a lost lock is not released by its former owner


def _race(final: str, start, done, results) -> None:
    os.environ[HOST_ENV] = f"racer-{os.getpid()}"
    start.wait()
    try:
        with JobLock(Path(final), timeout=30.0):
            results.put("won")
            done.wait()  # hold it until every racer has tried
    except JobLocked:
        results.put("locked")
        done.wait()


def test_many_processes_racing_for_one_stale_lock_exactly_one_wins(tmp_path):
    racers, rounds = 8, 30
    context = multiprocessing.get_context("fork")
    for r in range(rounds):
        final = tmp_path / f"round-{r}" / "seed-0.nc"
        foreign_lock(lock_path(final), age=3600.0)
        start, done, results = context.Barrier(racers), context.Barrier(racers), context.Queue()
        processes = [context.Process(target=_race, args=(str(final), start, done, results)) for _ in range(racers)]
        for p in processes:
            p.start()
        outcomes = sorted(results.get(timeout=60) for _ in range(racers))
        for p in processes:
            p.join(timeout=60)
        assert outcomes.count("won") == 1, (r, outcomes)
        assert not lock_path(final).exists() and not list(final.parent.glob("seed-0.lock.*"))


def write_sweep(tmp_path, **numerics) -> Path:
    sweep = json.loads(json.dumps(SWEEP))
    sweep["numerics"].update(numerics)
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(sweep))
    return path


def only_trajectory(runs: Path) -> Path:
    (path,) = runs.glob("locks/*/seed-0.nc")
    return path


def same_data(a: Path, b: Path) -> bool:
    with xr.open_dataset(a) as x, xr.open_dataset(b) as y:
        return all(np.array_equal(x[k].values, y[k].values) for k in ("x", "y", "z", "vx", "vy", "vz"))


@pytest.fixture(scope="module")
def clean_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("clean")
    run_sweep(load_sweep(write_sweep(tmp)), tmp / "runs", n_jobs=1)
    return only_trajectory(tmp / "runs")


@pytest.mark.parametrize("second_host", [None, "node-b"])
def test_requeued_task_meets_its_first_incarnation_and_writes_nothing(tmp_path, second_host):
    """A SLURM array task requeued while its first incarnation still writes: the second finds the live
    lock (same host: the process; another host: its fresh heartbeat), says so and exits 0 without
    writing; the first finishes to the clean run's data."""
    config = write_sweep(tmp_path, t_end=3.0)
    runs = tmp_path / "runs"
    env = dict(os.environ, SEGDROP_KERNEL_WARMUP="1")
    first = subprocess.Popen([sys.executable, "-m", "segdrop", "run-case", str(config), "--index", "0",
                              "--runs-dir", str(runs)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    try:
        deadline = time.time() + 120
        while not list(runs.glob("locks/*/seed-0.checkpoint.npz")) and time.time() < deadline:
            time.sleep(0.1)
        (checkpoint,) = runs.glob("locks/*/seed-0.checkpoint.npz")
        before = checkpoint.stat().st_mtime_ns
        second_env = dict(env, **({HOST_ENV: second_host} if second_host else {}))
        second = subprocess.run([sys.executable, "-m", "segdrop", "run-case", str(config), "--index", "0",
                                 "--runs-dir", str(runs)], env=second_env, capture_output=True, text=True, timeout=120)
        assert second.returncode == 0, second.stderr
        assert "running elsewhere, skipped" in second.stdout
        assert first.poll() is None  # the first is still writing, undisturbed
        assert checkpoint.stat().st_mtime_ns >= before
    finally:
        out, err = first.communicate(timeout=600)
    assert first.returncode == 0, err
    clean = tmp_path / "clean"
    run_sweep(load_sweep(config), clean, n_jobs=1)
    assert same_data(only_trajectory(runs), only_trajectory(clean))
    assert not list(runs.glob("locks/*/*.lock*"))


def test_disk_full_in_the_writer_and_the_checkpoint_keeps_the_last_checkpoint_and_resumes(tmp_path, clean_run,
                                                                                        monkeypatch):
    config = write_sweep(tmp_path)
    runs = tmp_path / "runs"
    for target in ("_write", "savez"):
        calls = {"n": 0}
        if target == "_write":  # the netCDF append of the 4th frame fails
            original = TrajectoryWriter._write

            def full_disk(self, frame, calls=calls, original=original):
                calls["n"] += 1
                if calls["n"] == 4:
                    raise OSError(errno.ENOSPC, "No space left on device")
                return original(self, frame)

            owner = TrajectoryWriter
        else:  # the 4th checkpoint fails half-way through its temporary file
            original = np.savez

            def full_disk(handle, *args, calls=calls, original=original, **kwargs):
                calls["n"] += 1
                if calls["n"] == 4:
                    handle.write(b"PK\x03\x04 half a checkpoint")
                    raise OSError(errno.ENOSPC, "No space left on device")
                return original(handle, *args, **kwargs)

            owner = np
        monkeypatch.setattr(owner, target, full_disk)
        summary = run_sweep(load_sweep(config), runs, n_jobs=1)
        monkeypatch.setattr(owner, target, original)
        assert len(summary.failed) == 1
        message = summary.failed[0][1]
        expected_file = "checkpoint.npz" if target == "savez" else "partial.journal"
        assert message.startswith("cannot write ") and expected_file in message and "No space left" in message
        final = next(p for p in runs.glob("locks/*") if p.is_dir()) / "seed-0.nc"  # the case folder, not sweep.yaml
        assert not final.exists() and journal_path(final).exists() and checkpoint_path(final).exists()
        assert not list(final.parent.glob("*.failed.json"))  # not a failure of the job: it resumes
        assert not list(final.parent.glob("*.tmp.npz"))
        with np.load(checkpoint_path(final)) as state:
            assert int(state["frame_index"]) == 2  # the last whole checkpoint, before the failed write
        resumed = run_sweep(load_sweep(config), runs, n_jobs=1)
        assert len(resumed.done) == 1 and same_data(final, clean_run)
        final.unlink()


@pytest.mark.parametrize("damage", ["truncated", "another version"])
def test_broken_or_foreign_checkpoint_reruns_from_the_start(tmp_path, clean_run, monkeypatch, damage):
    config = write_sweep(tmp_path)
    runs = tmp_path / "runs"
    calls = {"n": 0}
    original = TrajectoryWriter.write

    def interrupted(self, frame):
        calls["n"] += 1
        if calls["n"] == 4:
            raise KeyboardInterrupt  # the job stops like a killed run: journal and checkpoint stay
        return original(self, frame)

    monkeypatch.setattr(TrajectoryWriter, "write", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(load_sweep(config), runs, n_jobs=1)
    monkeypatch.setattr(TrajectoryWriter, "write", original)
    final = next(p for p in runs.glob("locks/*") if p.is_dir()) / "seed-0.nc"  # the case folder, not sweep.yaml
    checkpoint = checkpoint_path(final)
    if damage == "truncated":
        checkpoint.write_bytes(checkpoint.read_bytes()[:200])
    else:
        with np.load(checkpoint) as data:
            state = {k: data[k] for k in data.files}
        state["segdrop_version"] = np.str_("0.0.1")
        with open(checkpoint, "wb") as handle:
            np.savez(handle, **state)
    notes = []
    summary = run_sweep(load_sweep(config), runs, n_jobs=1, stream=_Lines(notes))
    assert len(summary.done) == 1
    assert any("rerun from t* = 0" in line for line in notes), notes
    assert same_data(final, clean_run)


class _Lines:
    """A text stream that keeps what is written, line by line."""

    def __init__(self, lines):
        self.lines = lines

    def write(self, text):
        self.lines.extend(text.splitlines())

    def flush(self):
        pass

    def isatty(self):
        return False


def read_only(folder: Path, command: list[str]) -> list[str]:
    """``command`` run with ``folder`` bind-mounted read-only, in a user and mount namespace of its own
    (unshare -rm: no privileges needed, and even root cannot write there)."""
    script = f'mount --bind "{folder}" "{folder}" && mount -o remount,bind,ro "{folder}" && exec "$0" "$@"'
    return ["unshare", "-rm", "sh", "-c", script, *command]


def test_read_only_runs_directory_is_refused_with_a_clear_message(tmp_path):
    config = write_sweep(tmp_path)
    runs = tmp_path / "runs"
    runs.mkdir()
    probe = subprocess.run(read_only(runs, ["touch", str(runs / "probe")]), capture_output=True, text=True)
    if "Read-only file system" not in probe.stderr:
        pytest.skip(f"no user/mount namespaces here to make a read-only directory: {probe.stderr.strip()[:200]}")
    env = dict(os.environ, SEGDROP_KERNEL_WARMUP="1")
    out = subprocess.run(read_only(runs, [sys.executable, "-m", "segdrop", "run", str(config), "--runs-dir", str(runs)]),
                         env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 2, (out.returncode, out.stderr)
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "Read-only file system" in lines[0] and str(runs) in lines[0], out.stderr
    assert "Traceback" not in out.stderr
    assert not any(runs.rglob("*"))  # nothing written


def test_status_names_owners_and_unlock_removes_stale_locks_only_unless_forced(tmp_path):
    from typer.testing import CliRunner

    from segdrop.cli.app import app

    runner = CliRunner()
    config = write_sweep(tmp_path)
    sweep = load_sweep(config)
    runs = tmp_path / "runs"
    run_sweep(sweep, runs, n_jobs=1)
    folder = next(p for p in runs.glob("locks/*") if p.is_dir())  # the case folder, not sweep.yaml
    only_trajectory(runs).unlink()  # the job is pending again
    foreign_lock(folder / "seed-0.lock", age=2.0)  # live (fresh heartbeat from node-b)
    status = runner.invoke(app, ["status", str(runs)])
    assert "running=1" in status.stdout and "node-b pid 4242, heartbeat" in status.stdout
    out = runner.invoke(app, ["unlock", str(runs)])
    assert out.exit_code == 0 and "kept" in out.stdout and (folder / "seed-0.lock").exists()
    foreign_lock(folder / "seed-0.lock", age=3600.0)  # its owner stopped an hour ago
    assert "stale lock: node-b pid 4242" in runner.invoke(app, ["status", str(runs)]).stdout
    out = runner.invoke(app, ["unlock", str(runs)])
    assert "1 lock(s) removed" in out.stdout and not (folder / "seed-0.lock").exists()
    foreign_lock(folder / "seed-0.lock", age=2.0)
    out = runner.invoke(app, ["unlock", str(runs), "--force"])
    assert "1 lock(s) removed" in out.stdout and not (folder / "seed-0.lock").exists()

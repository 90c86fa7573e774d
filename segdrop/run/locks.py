"""Job locks that hold on a filesystem shared by many hosts (NFS, Lustre, GPFS): one writer per job.

``seed-<k>.lock`` holds its owner as JSON — host, pid, the process's start time (so a reused pid is
not mistaken for the owner), a random token, the time it was taken — and the owner proves it is
alive by a heartbeat: it refreshes the file's modification time every HEARTBEAT_S seconds (a daemon
thread) and at every checkpoint. A lock is stale when

* its host is this host and its process is gone (or is another process with the same pid), or
* its heartbeat is older than the timeout (``SEGDROP_LOCK_TIMEOUT`` seconds, default
  DEFAULT_TIMEOUT_S) — the only test a lock from another host can be given: its pid means nothing
  here. The age is measured on the filesystem's clock (the modification time of a file this
  process touches beside the lock), so the hosts' clocks need not agree.

Taking a lock never unlinks and re-creates by name. A free lock is created by ``link(2)`` of a
fully written temporary file (atomic, exclusive, and reliable on NFS v3+ where O_EXCL has not always
been). A stale lock is taken over by one claimant at a time: the claimant first takes
``<lock>.takeover`` the same way, checks that the lock still is the one it judged stale (same
token), moves it aside by ``rename(2)`` to a name of its own, releases the takeover lock, and then
links its own lock in like a free one — so of any number of racers exactly one ends up owning the
job. An owner checks at each heartbeat and before it publishes the finished trajectory that the lock
still holds its token (`JobLock.verify`): an owner that lost its lock (a partition outlasting the
timeout) stops without touching the job's files.

What is guaranteed, and what is not, on NFS: docs/cluster.md.
"""
from __future__ import annotations

import json
import os
import secrets
import socket
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from ..errors import JobLocked, SegdropError

HEARTBEAT_S = 30.0
DEFAULT_TIMEOUT_S = 600.0
TIMEOUT_ENV = "SEGDROP_LOCK_TIMEOUT"
HOST_ENV = "SEGDROP_HOST"  # the host identity written into locks (default: the host name)


_HELD: set[str] = set()  # tokens of the locks this process holds now


class LockLost(JobLocked):
    """This process's job lock was taken over (its heartbeat was judged stale): it must stop writing;
    the job is another runner's now (so it is reported like a job found locked)."""


def host_name() -> str:
    return os.environ.get(HOST_ENV) or socket.gethostname()


def lock_timeout() -> float:
    """The heartbeat age (s) beyond which a lock from another host is stale (SEGDROP_LOCK_TIMEOUT)."""
    value = os.environ.get(TIMEOUT_ENV)
    if value is None:
        return DEFAULT_TIMEOUT_S
    try:
        timeout = float(value)
    except ValueError:
        raise SegdropError(f"{TIMEOUT_ENV}={value!r}: must be a number of seconds") from None
    if not timeout > 0:
        raise SegdropError(f"{TIMEOUT_ENV}={value!r}: must be positive")
    return timeout


def process_start(pid: int) -> str | None:
    """A token for the start time of process pid (field 22 of /proc/<pid>/stat; None if unknown)."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text.rsplit(")", 1)[1].split()[19]


def lock_path(final_path: Path) -> Path:
    return Path(final_path).with_name(Path(final_path).stem + ".lock")


@dataclass(frozen=True)
class LockInfo:
    """A lock's owner as read from its file, with its heartbeat age (s) on the filesystem's clock."""

    host: str
    pid: int
    start: str | None
    token: str
    taken: float
    age: float

    def is_live(self, timeout: float) -> bool:
        """Whether the owner is alive: on this host by its process, elsewhere by its heartbeat."""
        if self.host == host_name():
            if self.pid == os.getpid():
                return self.token in _HELD  # this process: live while one of its JobLocks holds it
            try:
                os.kill(self.pid, 0)
            except ProcessLookupError:
                return False
            except PermissionError:
                pass
            return self.start is None or process_start(self.pid) in (None, self.start)
        return self.age <= timeout

    def describe(self) -> str:
        return f"{self.host} pid {self.pid}, heartbeat {self.age:.0f} s ago"


def filesystem_now(folder: Path) -> float:
    """The current time on the filesystem that holds ``folder`` (a touched probe file's mtime), so
    that heartbeat ages do not depend on this host's clock; this host's clock if it cannot be written."""
    probe = folder / f".segdrop-clock-{host_name()}-{os.getpid()}"
    try:
        probe.touch()
        now = probe.stat().st_mtime
        probe.unlink(missing_ok=True)
        return now
    except OSError:
        return time.time()


def read_lock(path: Path, now: float | None = None) -> LockInfo | None:
    """The lock at ``path`` (None if absent). A lock of an older segdrop (its pid only) counts as this
    host's; an unreadable file as an owner of unknown host, stale by its age only."""
    try:  # content and modification time of one file: a lock replaced in between must not mix them
        with open(path, "rb") as handle:
            stat = os.fstat(handle.fileno())
            text = handle.read().decode("utf-8", "replace")
    except OSError:
        return None
    now = filesystem_now(path.parent) if now is None else now
    age = max(0.0, now - stat.st_mtime)
    try:
        data = json.loads(text)
        return LockInfo(str(data["host"]), int(data["pid"]), data.get("start"), str(data["token"]),
                        float(data.get("taken", stat.st_mtime)), age)
    except (ValueError, KeyError, TypeError):
        # a lock of an older segdrop ("<pid>", written on this host: it ran on one host only), or an
        # unreadable file (judged by its age alone)
        parts = text.split()
        legacy = len(parts) == 1 and parts[0].isdigit()
        return LockInfo(host_name() if legacy else "?", int(parts[0]) if legacy else -1, None,
                        f"legacy:{stat.st_ino}:{stat.st_mtime_ns}", stat.st_mtime, age)


class JobLock:
    """``seed-<k>.lock`` for one job (module docstring): a context manager that takes the lock or
    raises JobLocked, keeps its heartbeat while held and releases it on exit."""

    def __init__(self, final_path: Path, timeout: float | None = None, heartbeat: float = HEARTBEAT_S):
        self.path = lock_path(final_path)
        self.timeout = lock_timeout() if timeout is None else float(timeout)
        self.heartbeat_s = float(heartbeat)
        self.token = secrets.token_hex(8)
        self.held = False
        self.lost = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # ----------------------------------------------------------------------------- taking

    def _content(self) -> str:
        return json.dumps({"host": host_name(), "pid": os.getpid(), "start": process_start(os.getpid()),
                           "token": self.token, "taken": time.time()}) + "\n"

    def _link_in(self, path: Path) -> bool:
        """Create ``path`` from a fully written private file by link(2): True if it is now ours."""
        tmp = path.with_name(f"{path.name}.new.{self.token}")
        tmp.write_text(self._content())
        try:
            os.link(tmp, path)
            return True
        except FileExistsError:
            return False
        except OSError:  # NFS: a lost reply can report failure for a link that was made
            info = read_lock(path, now=0.0)
            return info is not None and info.token == self.token
        finally:
            tmp.unlink(missing_ok=True)

    def _owned_by_me(self) -> bool:
        info = read_lock(self.path, now=0.0)
        return info is not None and info.token == self.token

    def _take_over(self, stale: LockInfo, retry: bool = True) -> bool:
        """Remove the stale lock, one claimant at a time: the claimant holds ``<lock>.takeover`` (taken
        like the lock itself) and removes the lock only if it still is the one judged stale. False when
        another runner is taking over (its takeover lock is live)."""
        mutex = self.path.with_name(self.path.name + ".takeover")
        if not self._link_in(mutex):
            other = read_lock(mutex)
            if other is not None and not other.is_live(self.timeout) and retry:
                release(mutex, other.token)  # a claimant that died mid-takeover
                return self._take_over(stale, retry=False)
            return False
        try:
            current = read_lock(self.path, now=0.0)
            if current is not None and current.token == stale.token:
                release(self.path, stale.token)
            return True
        finally:
            release(mutex, self.token)

    def __enter__(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(8):
            if self._link_in(self.path):
                self._start_heartbeat()
                return self
            info = read_lock(self.path)
            if info is None:
                continue  # released meanwhile: try again
            if info.is_live(self.timeout):
                raise JobLocked(f"{self.path.parent.name}/{self.path.stem}: running on {info.describe()}", info.pid)
            if not self._take_over(info):
                raise JobLocked(f"{self.path.parent.name}/{self.path.stem}: another runner is taking over its stale lock")
        raise JobLocked(f"{self.path}: could not take the lock (contended)")

    # ----------------------------------------------------------------------------- holding

    def _start_heartbeat(self) -> None:
        self.held = True
        _HELD.add(self.token)
        self._stop.clear()
        self._thread = threading.Thread(target=self._beat, name=f"segdrop-lock-{self.path.name}", daemon=True)
        self._thread.start()

    def _beat(self) -> None:
        while not self._stop.wait(self.heartbeat_s):
            self.touch()

    def touch(self) -> None:
        """Refresh the heartbeat (every HEARTBEAT_S s and at every checkpoint); marks the lock lost
        when the file no longer holds this owner's token."""
        if not self.held or self.lost:
            return
        if not self._owned_by_me():
            self.lost = True
            return
        try:
            os.utime(self.path)
        except OSError:
            pass

    def verify(self) -> None:
        """Raise LockLost unless the lock still holds this owner's token."""
        if self.lost or not self._owned_by_me():
            self.lost = True
            raise LockLost(f"{self.path}: the job lock was taken over by another runner (this one's heartbeat was "
                           f"judged stale); stopping without writing")

    # ----------------------------------------------------------------------------- releasing

    def __exit__(self, *exc):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        if self.held and not self.lost:
            release(self.path, self.token)
        self.held = False
        _HELD.discard(self.token)
        return False


def release(path: Path, token: str | None = None) -> bool:
    """Remove the lock at ``path`` — only if it holds ``token`` (None: whoever holds it). The file is
    renamed away first, so a lock someone else took in between is put back, not deleted. True if a
    lock was removed."""
    aside = path.with_name(f"{path.name}.release.{secrets.token_hex(8)}")
    try:
        os.rename(path, aside)
    except FileNotFoundError:
        return False
    moved = read_lock(aside, now=0.0)
    if token is None or (moved is not None and moved.token == token):
        aside.unlink(missing_ok=True)
        return True
    try:
        os.link(aside, path)
    except FileExistsError:
        pass
    aside.unlink(missing_ok=True)
    return False

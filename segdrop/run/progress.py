"""The progress display of a sweep (`Progress`): rich bars on a terminal, log lines elsewhere. The
runner reports to it; it knows nothing of how the jobs run.
"""
from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """Progress of a sweep: on a TTY a rich bar per running job (% of its t_end, ETA) under an overall
    bar (jobs, counting running jobs by their fraction done); otherwise a log line every 10 s with
    the same numbers. Notes (e.g. "resumed from t* = …") are printed as they come."""

    def __init__(self, t_ends: dict[str, float], stream=None, force_bar: bool = False):
        self.t_ends = dict(t_ends)
        self.total = len(self.t_ends)
        self.finished = 0
        self.stream = stream or sys.stderr
        self.running: dict[str, float] = {}
        self.started = time.monotonic()
        self.last_log = 0.0
        self.bar = None
        self.tasks: dict[str, int] = {}
        if (force_bar or getattr(self.stream, "isatty", lambda: False)()) and self.total:
            from rich.console import Console
            from rich.progress import (BarColumn, Progress as RichProgress, TaskProgressColumn, TextColumn,
                                       TimeElapsedColumn, TimeRemainingColumn)

            self.bar = RichProgress(TextColumn("{task.description:<28}"), BarColumn(), TaskProgressColumn(),
                                    TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                                    console=Console(file=self.stream), transient=False)
            self.overall = (self.bar.add_task(f"sweep ({self.total} jobs)", total=float(self.total))
                            if self.total > 1 else None)
            self.bar.start()

    def fraction(self) -> float:
        """Jobs done, counting each running job by its fraction of t_end."""
        return self.finished + sum(min(1.0, t / self.t_ends.get(k, 1.0)) for k, t in self.running.items())

    def update(self, key: str, t: float, note: str | None = None) -> None:
        self.running[key] = t
        if note:
            self._print(f"{key}: {note}")
        now = time.monotonic()
        t_end = self.t_ends.get(key, 1.0)
        if self.bar is not None:
            if key not in self.tasks:
                self.tasks[key] = self.bar.add_task(key, total=t_end)
            self.bar.update(self.tasks[key], completed=min(t, t_end))
            if self.overall is not None:
                self.bar.update(self.overall, completed=self.fraction())
        elif now - self.last_log > 10.0:
            self.last_log = now
            done = self.fraction()
            elapsed = now - self.started
            eta = f", ETA {elapsed * (self.total - done) / done:.0f} s" if done > 0 else ""
            jobs = ", ".join(f"{k} {100 * v / self.t_ends.get(k, 1.0):.0f}%" for k, v in list(self.running.items())[:3])
            print(f"[{elapsed:7.1f}s] {100 * done / max(self.total, 1):.0f}% of {self.total} jobs{eta}; running: {jobs}",
                  file=self.stream)

    def _print(self, text: str) -> None:
        if self.bar is not None:
            self.bar.console.print(text)
        else:
            print(text, file=self.stream)

    def job_done(self, key: str, ok: bool) -> None:
        self.running.pop(key, None)
        self.finished += 1
        if self.bar is not None:
            if key in self.tasks:
                self.bar.remove_task(self.tasks.pop(key))
            if self.overall is not None:
                self.bar.update(self.overall, completed=self.fraction())
            if not ok:
                self.bar.console.print(f"{key} FAILED")
        else:
            state = "done" if ok else "FAILED"
            print(f"[{time.monotonic() - self.started:7.1f}s] {self.finished}/{self.total} {key} {state}", file=self.stream)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()

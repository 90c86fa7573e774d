"""The one family of user-facing errors. The CLI maps ``SegdropError`` to a one-line message and exit 2."""


class SegdropError(Exception):
    """An error the user can cause or fix; its message is one line."""


class ConfigError(SegdropError):
    """A bad configuration value, file or option: names the field, the value and the rule."""


class PlacementError(ConfigError):
    """The initial particles cannot be placed without overlap (concentration too high)."""


class SolverError(SegdropError):
    """The implicit fluid solve did not converge (or the system is ill-posed)."""


class StoreError(SegdropError):
    """An output file or runs directory is unusable (unwritable, corrupt, foreign config)."""


class DiskError(StoreError):
    """Writing a trajectory or checkpoint failed for want of room or by an I/O error (ENOSPC, EDQUOT,
    EIO): the job keeps its partial file and last checkpoint and resumes once the disk is usable."""


class JobLocked(SegdropError):
    """Another live segdrop process is running this job."""

    def __init__(self, message: str, pid: int | None = None):
        super().__init__(message)
        self.pid = pid

"""I/O: what a run leaves on disk, written so that a reader never sees a part.

* `trajectory` — the NetCDF trajectory layout: frames written as they come, checkpoints, atomic
  finalisation, reading back (`TrajectoryWriter`, `read_trajectory`);
* `provenance` — the commit, versions and CPU every output records;
* `atomic` — write beside, then rename over (`replaced_atomically`).

Imports `model` (the frames it writes) and `inputs`.
"""
from .atomic import replaced_atomically, write_text_atomically
from .provenance import git_commit, machine_description, software_versions
from .trajectory import TrajectoryWriter, dataset_from_frames, read_trajectory

__all__ = ["TrajectoryWriter", "dataset_from_frames", "git_commit", "machine_description", "read_trajectory",
           "replaced_atomically", "software_versions", "write_text_atomically"]

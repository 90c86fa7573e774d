"""Studies: the commands that run the model to answer a question and print or write what they found.

* `validation`, `validation_dense` — against physics that does not depend on the thesis;
* `laboratory`, `laboratory_report`, `laboratory_vessel` — the thesis's experiments (unbounded and inside their
  vessel) and Pignatel et al.'s clouds;
* `stress_scenes` — extreme scenes with a pass/fail table; `fault_injection` — workers killed at random;
* `benchmarks`, `benchmark_tree`, `benchmark_asm`, `benchmark_multirate` — numbers, never assertions.

Each is imported by the CLI when its command runs (nothing is imported here).
"""
__all__ = ["benchmark_asm", "benchmark_multirate", "benchmark_tree", "benchmarks", "fault_injection", "laboratory", "laboratory_report",
           "laboratory_vessel",
           "stress_scenes", "validation", "validation_dense"]

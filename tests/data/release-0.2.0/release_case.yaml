# A tiny sweep run by segdrop 0.2.0 as released (commit 056420c): its trajectory must still read as done.
name: release_case
case:
  N0: 20
  eps: 0.04
  Re_d: 10
  beta: 0.5
  population: two_kinds
numerics:
  t_end: 0.1
  output_every: 0.05
seeds: 1

# Thesis Figs. 16-20: uniform droplet, N0 = 300; Re_d = 10 for the Fig. 16 snapshots, 58/144/360 for Figs. 17-20.
name: uniform_re
case:
  N0: 300
  eps: 0.04
  chi: 0.3333333333333333
  Re_d: 58
numerics:
  t_end: 10
  output_every: 0.05
  # Re_d >= 58 gives St >= 1.07e-3, so `dynamics: auto` runs the inertial model; its implicit fluid
  # solve to a relative residual of 1e-6 (the thesis used 1e-5)
  solver_tol: 1.0e-6
sweep:
  Re_d: [10, 58, 144, 360]
seeds: 5

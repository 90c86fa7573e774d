# Thesis Figs. 26-29: two sizes, N0 = 300, Re_d = 10, beta = 0, alpha sweep.
name: alpha_sweep
case:
  N0: 300
  eps: 0.04
  chi: 0.3333333333333333
  Re_d: 10
  population: two_kinds
numerics:
  t_end: 10
  output_every: 0.05
sweep:
  alpha: [0, 0.14, 0.22, 0.41, 0.57]
seeds: 5

# Thesis Figs. 21-22 and 33: two densities beta = 0.5, Re_d = 10, N0 = 50 (splits) vs 300 (holds together).
name: n0_contrast
case:
  N0: 300
  eps: 0.04
  chi: 0.3333333333333333
  Re_d: 10
  beta: 0.5
  population: two_kinds
numerics:
  t_end: 10
  output_every: 0.05
sweep:
  N0: [50, 300]
seeds: 5

# Thesis Figs. 23-25: two densities, N0 = 300, Re_d = 10, beta sweep (beta = 0 keeps two labelled kinds).
name: beta_sweep
case:
  N0: 300
  eps: 0.04
  chi: 0.3333333333333333
  Re_d: 10
  beta: 0.0
  population: two_kinds
  buoyancy: nominal
  dynamics: auto
  interaction: oseen
numerics:
  t_end: 10
  output_every: 0.05
sweep:
  beta: [0, 0.05, 0.1, 0.25, 0.5, 0.65, 0.75]
seeds: 5

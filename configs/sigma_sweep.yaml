# Thesis Table 1 and Figs. 30-32: Gaussian size and density distributions, 5 bins by U_n*.
name: sigma_sweep
case:
  N0: 300
  eps: 0.04
  chi: 0.3333333333333333
  Re_d: 10
  sigma: 0.1
  bins: 5
numerics:
  t_end: 10
  output_every: 0.05
sweep:
  sigma: [0.1, 0.2, 0.3, 0.4]
seeds: 5

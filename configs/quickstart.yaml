# Small and quick: the thesis two-density droplet (N0 = 300, beta = 0.5, Re_d = 10) for t* = 3, three seeds.
name: quickstart
case:
  N0: 300
  eps: 0.04
  chi: 0.3333333333333333
  Re_d: 10
  beta: 0.5
  population: two_kinds
numerics:
  t_end: 3
  output_every: 0.05
seeds: 3

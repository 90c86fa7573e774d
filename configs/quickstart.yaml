# Small and quick: a 100-particle two-density droplet (beta = 0.5) for t* = 2, two seeds.
name: quickstart
case:
  N0: 100
  eps: 0.04
  chi: 0.3333333333333333
  Re_d: 10
  beta: 0.5
  population: two_kinds
numerics:
  t_end: 2
  output_every: 0.05
seeds: 2

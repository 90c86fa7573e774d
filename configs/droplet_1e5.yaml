# A 10^5-particle droplet with the thesis parameters otherwise (Re_d = 10, beta = 0.5, two kinds),
# to t* = 1 with the treecode (docs/performance.md). eps = 1.2e-4 keeps the thesis case's droplet
# speed U_d,HR = 1.2 N0 eps = 14.4 U, so the default dt resolves it as it resolves the thesis case
# (at eps = 0.005 the droplet would fall 600 L per unit t* and need 8333 steps).
name: droplet_1e5
case:
  N0: 100000
  eps: 0.00012
  Re_d: 10
  beta: 0.5
  population: two_kinds
numerics:
  t_end: 1
  output_every: 0.1
  integrator: heun
  pair_sum: tree
  tree_tol: 1.0e-4
seeds: 1

# A 10^4-particle two-kind droplet with contacts (thesis Re_d = 10, beta = 0.5) to t* = 1 in ~10 min on a
# 2-core Xeon (AVX-512), 13.7 min on a 2-core Zen 3 (docs/performance.md, "Large droplets").
# eps = 0.02: the droplet falls at U_d,HR = 1.2 N0 eps = 240 U, so dt = 3e-4 resolves it as the default
# dt resolves the thesis case (`segdrop bench large` picks the same). ab2 contact steps (one pair sum per
# step) and mixed-precision pair sums (float32 terms, float64 totals; relative error ~1e-7) are what make
# it fast; elasticity 2e5 keeps the largest overlap below 1% of a diameter at this droplet's contact
# forces (0.83%; 1.27% at the default 1e5).
name: droplet_1e4
case:
  N0: 10000
  eps: 0.02
  Re_d: 10
  beta: 0.5
  population: two_kinds
  contact:
    elasticity: 200000
numerics:
  t_end: 1
  output_every: 0.1
  dt: 0.0003
  contact_steps: ab2
  precision: mixed
seeds: 1

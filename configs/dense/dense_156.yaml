# A dense droplet (phi = 0.5, N0 = 156: the size of the thesis's experimental set 1, Table 2) to t* = 10
# in both hydrodynamic models: the far-field model as a documented extrapolation (dense_far_field) and
# Stokesian dynamics, FT and FTS (stresslets). docs/validation-dense.md shows P(t) and the shape of each.
name: dense_156
seeds: [0]
case:
  N0: 156
  eps: 0.14736      # phi = N0 eps^3 = 0.499
  chi: 0.4
  Re_d: 0.69        # set 1's droplet Reynolds number (Table 3)
  hydrodynamics: stokesian
numerics:
  t_end: 10.0
  output_every: 0.1
sweep:
  hydrodynamics: [stokesian, far_field, stokesian]
  dense_far_field: [false, true, false]
  stresslets: [false, false, true]
zip: [[hydrodynamics, dense_far_field, stresslets]]

# A 10^5-particle uniform droplet (thesis Re_d = 10, one kind) to t* = 1 with the treecode
# (docs/performance.md). eps = 1.2e-4 keeps the thesis case's droplet speed U_d,HR = 1.2 N0 eps = 14.4 U,
# so the default dt resolves it as it resolves the thesis case (at eps = 0.005 the droplet would fall
# 600 L per unit t* and need 8333 steps). One kind: every slip is the same, the treecode's fastest case
# (two kinds cost about 3x per evaluation here: docs/performance.md). `integrator: ab3` takes one pair sum a
# step instead of Heun's two at 0.65-1.3x Heun's deterministic error in this droplet's family (`segdrop bench
# integrators`; docs/performance.md, "A 10^5-particle droplet"): about half the wall, a user's choice.
name: droplet_1e5
case:
  N0: 100000
  eps: 0.00012
  Re_d: 10
numerics:
  t_end: 1
  output_every: 0.1
  integrator: heun
  pair_sum: tree
  tree_tol: 1.0e-3  # measured RMS error at this setting: 5e-5 to 7e-5 (docs/performance.md); recorded per frame (tree_error)
seeds: 1

# Pignatel, Nicolas & Guazzelli (2011, J. Fluid Mech. 671, 34-51), the macro-scale-inertia cloud:
# Re_c = 0.7, N0 = 16000, l/R0 = 179, Re_p = 8e-5, R0/a = 66, phi = 6%.
# eps = a/R0 = 1/66; segdrop's diameter-based Re_p = 2 x 8e-5 = 1.6e-4, Re_d = 6 N0 Re_p / 5 = 3.072
# (l/R0 = (a/R0)/Re_p(radius) = 189, against their 179: Re_p = 8e-5 is rounded); chi from their
# St = 2e-5 = (2/9)(rho_p/rho_f) 8e-5: rho_p/rho_f = 1.125.
# Observed: the cloud flattens, becomes a torus and breaks into droplets without significant leakage.
# Followed until it has fallen 40 R0 (20 L) at (6/5) N0 eps U.
name: pignatel_macro
case:
  N0: 16000
  eps: 0.0151515151515152
  Re_d: 3.072
  chi: 0.889   # from their Stokes number: St = (2/9)(rho_p/rho_f) Re_p (radius-based) = 2e-5
numerics:
  t_end: 0.0688
  output_every: 0.00172
  dt: 0.000172    # the cloud moves 0.05 L per step at (6/5) N0 eps U = 291 U
  pair_sum: tree
  tree_tol: 1.0e-3
seeds: 1

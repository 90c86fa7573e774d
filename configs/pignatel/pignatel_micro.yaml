# Pignatel, Nicolas & Guazzelli (2011, J. Fluid Mech. 671, 34-51), the micro-scale-inertia cloud:
# Re_c = 15, N0 = 600, l/R0 = 0.65, Re_p = 0.14, R0/a = 11, phi = 50%.
# Their lengths are radius-based and segdrop's diameter-based: eps = d/L = a/R0 = 1/11, and segdrop's
# Re_p = d U/nu = 2 x 0.14 = 0.28, hence Re_d = 6 N0 Re_p / 5 = 201.6 (SPEC §2); Oseen length
# l = nu/U_s: l/R0 = (a/R0)/Re_p(radius) = 0.649, as they give;
# chi from their St = 0.077 = (2/9)(rho_p/rho_f) 0.14: rho_p/rho_f = 2.475.
# The cloud is followed until it has fallen 20 R0 (10 L) at its Hadamard-Rybczynski speed (6/5) N0 eps U.
name: pignatel_micro
case:
  N0: 600
  eps: 0.0909090909090909
  Re_d: 201.6
  chi: 0.404   # from their Stokes number: St = (2/9)(rho_p/rho_f) Re_p (radius-based) = 0.077
  dense_far_field: true   # phi = 0.45: beyond the far-field model's limit, as a documented comparison
numerics:
  t_end: 0.1528
  output_every: 0.0038
  dt: 0.00076     # the cloud moves 0.05 L per step at (6/5) N0 eps U = 65.5 U
seeds: 4

# Thesis experiment set 1 (Faletra 2014, Chapter 5): particles A (gold glass) and B (red glass) in
# equal numbers — Table 2 for the particles, Table 3 for the droplet (L = 4.1 mm, N0 = 156 ± 18),
# §5.1 for the liquid (174 cSt) and the vessel (9 × 9 cm). The photos cover 4.3 s (Fig. 36).
# The thesis gives no fluid density: 1.05 g/cm^3 is assumed (a UCON oil-water mixture), and
# docs/experiments.md shows how much the results move over 1.00-1.10 g/cm^3.
name: faletra_set1
experiment:
  fluid: {kinematic_viscosity: 174 cSt, density: 1.05 g/cm^3}
  droplet_diameter: 4.1 mm
  count: 156 ± 18
  particles:
    - {label: A_small, diameter: 0.36 ± 0.03 mm, density: 2.44 ± 0.1 g/cm^3, settling_speed: 0.39 mm/s, fraction: 0.5}
    - {label: B_large, diameter: 0.78 ± 0.05 mm, density: 2.55 ± 0.16 g/cm^3, settling_speed: 1.7 mm/s, fraction: 0.5}
  duration: 4.3 s
  frame_interval: 0.05 s
  vessel: {width: 9 cm}
case:
  dense_far_field: true   # phi ~ 0.5: the far-field model beyond its limit, as a documented comparison
seeds: 8

# Thesis experiment set 2 (Faletra 2014, Chapter 5): particles B (red glass) and C (silver aluminium),
# nearly equal sizes, different densities, in equal numbers — Table 2 (particles), Table 3 (L = 4.2 mm,
# N0 = 85 ± 10), §5.1 (174 cSt; vessel 9 × 9 cm). The photos cover 4.2 s (Fig. 37).
# Fluid density not given in the thesis: 1.05 g/cm^3 assumed (docs/experiments.md: 1.00-1.10).
name: faletra_set2
experiment:
  fluid: {kinematic_viscosity: 174 cSt, density: 1.05 g/cm^3}
  droplet_diameter: 4.2 mm
  count: 85 ± 10
  particles:
    - {label: B_light, diameter: 0.78 ± 0.05 mm, density: 2.55 ± 0.16 g/cm^3, settling_speed: 1.7 mm/s, fraction: 0.5}
    - {label: C_heavy, diameter: 0.77 ± 0.01 mm, density: 2.86 ± 0.35 g/cm^3, settling_speed: 2.1 mm/s, fraction: 0.5}
  duration: 4.2 s
  frame_interval: 0.05 s
  vessel: {width: 9 cm}
case:
  dense_far_field: true   # phi ~ 0.5: the far-field model beyond its limit, as a documented comparison
seeds: 8

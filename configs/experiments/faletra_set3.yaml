# Thesis experiment set 3 (Faletra 2014, Chapter 5): particles B (red glass) and D (silver chrome
# steel), smaller/lighter and larger/heavier, in equal numbers — Table 2 (particles), Table 3
# (L = 3.7 mm, N0 = 44 ± 9), §5.1 (174 cSt; vessel 9 × 9 cm). The photos cover 1.74 s (Fig. 38).
# Fluid density not given in the thesis: 1.05 g/cm^3 assumed (docs/experiments.md: 1.00-1.10).
name: faletra_set3
experiment:
  fluid: {kinematic_viscosity: 174 cSt, density: 1.05 g/cm^3}
  droplet_diameter: 3.7 mm
  count: 44 ± 9
  particles:
    - {label: B_light_small, diameter: 0.78 ± 0.05 mm, density: 2.55 ± 0.16 g/cm^3, settling_speed: 1.7 mm/s, fraction: 0.5}
    - {label: D_heavy_large, diameter: 0.96 ± 0.01 mm, density: 8.94 ± 1.9 g/cm^3, settling_speed: 13.0 mm/s, fraction: 0.5}
  duration: 1.74 s
  frame_interval: 0.02 s
  vessel: {width: 9 cm}
case:
  dense_far_field: true   # phi ~ 0.5: the far-field model beyond its limit, as a documented comparison
seeds: 8

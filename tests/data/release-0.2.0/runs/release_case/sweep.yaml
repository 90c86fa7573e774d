cases:
  9810c49db173:
    case:
      N0: 20
      N0_sd: 0.0
      Re_d: 10.0
      alpha: 0.0
      beta: 0.5
      bins: 1
      buoyancy: nominal
      chi: 0.3333333333333333
      contact: {cluster_margin: 0.1, damping_ratio: 1.0, elasticity: 100000.0, enabled: true, friction: 0.3, integrator: clustered, max_substeps: 200000, poisson: 0.25, skin: 0.5, substep_safety: 0.5, twisting: true}
      dense_far_field: false
      dynamics: auto
      eps: 0.04
      hydrodynamics: far_field
      initial: null
      interaction: oseen
      kinds: null
      oseen_velocity: slip
      physical: null
      population: two_kinds
      sigma: 0.0
      stresslets: false
    numerics: {anderson_depth: 8, contact_steps: heun, convection_tol: null, dt: 0.005, fluid_step: null, integrator: rk4, lubrication_cutoff: 8.0, lubrication_min_gap: 1.0e-05, oseen_skip_tol: 1.0e-06, output_every: 0.05, output_times: null, pair_sum: auto, precision: double, solver: auto, solver_max_iter: 1000, solver_tol: 1.0e-08, st_threshold: 0.001, stokesian_solver: auto, t_end: 0.1, tol: 1.0e-06, tree_tol: 1.0e-05}
name: release_case
seeds: [0]

# Sedov-Taylor blast (paper section 6.3), dimensionless version: rho = 1, E = 1 in the 8 central particles,
# periodic unit box, 64^3 lattice, gamma = 5/3, cold ambient gas (P = 1e-6), to t = 0.1.
# Analytic shock radius at t = 0.1: R = 1.15167 (E t^2 / rho)^(1/5) = 0.4585.
Run:
  name: sedov
  dimension: 3
  box_size: 1.0
  periodic: true
InitialConditions:
  type: sedov
  particles_per_side: 64
  density: 1.0
  energy: 1.0
  inject_particles: 8
  pressure: 1.0e-6
Hydro:
  gamma: 1.6666666666666667
  n_ngb: 48
  alpha_viscosity: 1.0
  # entropy equation made consistent with the nearest-neighbour h (eunha.hydro.solver): without it the point
  # explosion loses ~5% of its energy in the first steps (the paper's pure entropy scheme)
  energy_correction: true
TimeIntegration:
  time_end: 0.1
  courant: 0.15
  individual_steps: true
  limiter: true
Output:
  directory: output/sedov
  times: [0.05, 0.1]
  log_every: 50

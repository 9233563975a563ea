# Isolated Plummer sphere in equilibrium (G = M = a = 1), 10^4 particles, tree gravity, 10 dynamical
# times (t_dyn = sqrt(a^3 / G M) = 1).  Check: the 10-90% Lagrangian radii stay within 2% of their initial
# values and the total energy is conserved to 1e-3 (examples/plummer/check.py).
Run:
  name: plummer
  dimension: 3
  periodic: false
  seed: 1
InitialConditions:
  type: plummer
  particles: 10000
  mass: 1.0
  scale_radius: 1.0
  max_radius: 20.0
Hydro:
  enabled: false
Gravity:
  enabled: true
  G: 1.0
  softening: 0.02
  theta: 0.5
  eta_acceleration: 0.2
TimeIntegration:
  time_end: 10.0
  max_step: 0.05
  individual_steps: true
Output:
  directory: output/plummer
  initial_snapshot: true
  times: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
  log_every: 200

# Kepler two-body problem (G = 1, m1 = 1, m2 = 1e-3, a = 1, e = 0.5), effectively unsoftened (the spline softening
# reaches 2.8 eps = 0.0028, 180 times less than the pericentre distance 0.5).  About 3.2 orbits; check: the separation vector against the
# exact Kepler solution, energy and angular momentum (examples/two_body/check.py).
Run:
  name: two_body
  dimension: 3
  periodic: false
InitialConditions:
  type: two_body
  mass_1: 1.0
  mass_2: 0.001
  semi_major_axis: 1.0
  eccentricity: 0.5
Hydro:
  enabled: false
Gravity:
  enabled: true
  G: 1.0
  softening: 1.0e-3
  eta_acceleration: 0.2
TimeIntegration:
  time_end: 20.0
  individual_steps: false
Output:
  directory: output/two_body
  times: [5, 10, 15]
  log_every: 2000

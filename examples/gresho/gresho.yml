# Gresho-Chan vortex (a stationary vortex held by its pressure gradient; a standard test of viscosity switches).
# The L1 error of the azimuthal velocity profile at t = 1 measures how much shear the viscosity dissipates.
#   eunha run examples/gresho/gresho.yml && python examples/gresho/check.py output/gresho
#   (the paper's scheme: -P Hydro:scheme=entropy_sph)
Run:
  name: gresho
  dimension: 2
  box_size: 1.0
  periodic: true
InitialConditions:
  type: gresho
  particles_per_side: 64
Hydro:
  gamma: 1.6666666666666667
  n_ngb: 20
Gravity:
  enabled: false
TimeIntegration:
  time_end: 1.0
Output:
  directory: output/gresho
  initial_snapshot: true
  times: [0.25, 0.5, 0.75, 1.0]
  log_every: 100

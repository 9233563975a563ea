# Kelvin-Helmholtz instability, McNally, Lyra & Passy (2012, ApJS 201, 18) set-up: periodic unit square, smooth
# density and shear profiles (their eq. 1: rho1 = 1 outside moving at U1 = +0.5, rho2 = 2 in the central band
# 1/4 < y < 3/4 moving at U2 = -0.5, L = 0.025), P = 2.5, gamma = 5/3, seed v_y = 0.01 sin(4 pi x); to t = 2.
# n_dense = 128: 128^2 particles per unit area of the dense gas (12 213 particles in all).
#   eunha run examples/kelvin_helmholtz/mcnally.yml && python examples/kelvin_helmholtz/check.py output/kh_mcnally
# The paper's scheme: -P Hydro:scheme=entropy_sph
Run:
  name: kh_mcnally
  dimension: 2
  box_size: 1.0
  periodic: true
InitialConditions:
  type: kelvin_helmholtz
  setup: mcnally
  n_dense: 128
  pressure_from: sph       # u from the initial SPH density: uniform SPH pressure at t = 0
Hydro:
  scheme: entropy_sph_ac
  gamma: 1.6666666666666667
  n_ngb: 20                # 2D: support radius 2.5 mean spacings
  alpha_viscosity: 1.0
TimeIntegration:
  time_end: 2.0
  courant: 0.15
  individual_steps: true
  limiter: true
Output:
  directory: output/kh_mcnally
  times: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0]
  initial_snapshot: true
  log_every: 200

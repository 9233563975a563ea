# The isolated Milky-Way disc of the paper's section 6.4 (Hernquist 1993 model) without cooling, star formation
# or feedback: the test that the initial conditions are in equilibrium. Exponential gas (4.125e9 Msun) and
# stellar (3.715e10 Msun) discs, R_d = 3.33 kpc, z_0 = 0.3 kpc, in the fixed Hernquist bulge (1.375e10 Msun,
# a = 0.8 kpc) and halo (2.2e11 Msun, a = 10 kpc); gas at 1e4 K. 40,000 disc particles of 1.03e6 Msun
# (4,000 gas), to 0.5 Gyr.
#   eunha run examples/disc/disc_stability.yml
# Units: kpc, 1e10 Msun, km/s (time unit 977.8 Myr).
Run:
  name: disc_stability
  dimension: 3
  periodic: false
  seed: 1
Units:
  length_in_cm: 3.085678e21
  mass_in_g: 1.98841e43
  velocity_in_cm_per_s: 1.0e5
InitialConditions:
  type: disc_galaxy
  particles: 40000
  toomre_q: 1.5
  toomre_radius_kpc: 8.5
  gas_temperature_K: 1.0e4
Hydro:
  n_ngb: 48
  alpha_viscosity: 1.0
Gravity:
  enabled: true
  softening: 0.1                # kpc
  theta: 0.7
  external:
    - {type: hernquist, mass: 1.375, scale_length: 0.8}     # bulge, 1.375e10 Msun
    - {type: hernquist, mass: 22.0, scale_length: 10.0}     # halo, 2.2e11 Msun
TimeIntegration:
  time_end: 0.5113              # 0.5 Gyr
  individual_steps: true
  limiter: true
Output:
  directory: output/disc_stability
  initial_snapshot: true
  times: [0.1023, 0.2045, 0.3068, 0.4091, 0.5113]
  log_every: 100

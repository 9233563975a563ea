# The isolated Milky-Way disc of the paper's section 6.4 (Hernquist 1993 model) with radiative cooling (CLOUDY
# tables, UV background at z = 0, no self-shielding, as in the paper's test), Katz (1992) star formation and
# stochastic SN II feedback (the paper's eqs. 30-33).  Exponential gas (4.125e9 Msun) and stellar
# (3.715e10 Msun) discs, R_d = 3.33 kpc, z_0 = 0.3 kpc, in the fixed Hernquist bulge (1.375e10 Msun, a = 0.8 kpc)
# and halo (2.2e11 Msun, a = 10 kpc); gas at 1e4 K and solar metallicity.  The paper's resolution: 983,040 disc
# particles of 4.2e4 Msun (98,244 gas, 884,796 stars), to 0.5 Gyr.  For a bigger machine: examples/disc/README.md.
#   eunha run examples/disc/disc_paper.yml                       (tables from $EUNHA_DATA_DIR or `eunha data fetch`)
#   python examples/disc/check_sf.py output/disc_paper
# Units: kpc, 1e10 Msun, km/s (time unit 977.8 Myr).
Run:
  name: disc_paper
  dimension: 3
  periodic: false
  seed: 1
Units:
  length_in_cm: 3.085678e21
  mass_in_g: 1.98841e43
  velocity_in_cm_per_s: 1.0e5
InitialConditions:
  type: disc_galaxy
  particles: 983040
  toomre_q: 1.5
  toomre_radius_kpc: 8.5
  gas_temperature_K: 1.0e4
  gas_metallicity: 0.01295      # solar (Cooling.solar_metallicity); the paper does not state it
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
Cooling:
  model: cloudy_tables          # tables from Cooling.tables_dir, $EUNHA_DATA_DIR or `eunha data fetch`
  self_shielding_nH_cm3: null   # every gas particle sees the z = 0 UV background (the paper's test)
StarFormation:
  model: katz92                 # n_H > 0.1 cm^-3, T < 1e4 K, converging flow, c* = 0.0333
Feedback:
  model: okamoto08              # data from Feedback.data_dir or $EUNHA_DATA_DIR (yields/, lifetimes/)
  n_ngb: 32
TimeIntegration:
  time_end: 0.5113              # 0.5 Gyr
  individual_steps: true
  limiter: true
Output:
  directory: output/disc_paper
  initial_snapshot: true
  times: [0.05113, 0.1023, 0.1534, 0.2045, 0.2557, 0.3068, 0.3579, 0.4091, 0.4602, 0.5113]
  log_every: 100

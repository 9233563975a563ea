# Star formation in a uniform box (paper section 5.2, eqs. 30-32): cold gas at n_H = 1 cm^-3 that meets every
# criterion (the converging-flow criterion is switched off: the box is static), no gravity, no feedback.
# The stellar mass formed is compared with the prediction of eqs. 30-32 for a box whose gas density falls as
# its gas turns into stars: M_*(t) = M_0 [1 - (1 + t / (2 tau_0))^-2], tau_0 = t_dyn,0 / c* (check.py).
#   eunha run examples/star_formation/uniform_box.yml && python examples/star_formation/check.py output/sf_uniform_box
Run:
  name: sf_uniform_box
  dimension: 3
  box_size: 1.0                 # kpc
  periodic: true
Units:                          # kpc, Msun, km/s (time unit 977.8 Myr)
  length_in_cm: 3.085678e21
  mass_in_g: 1.98841e33
  velocity_in_cm_per_s: 1.0e5
InitialConditions:
  type: uniform_box
  particles_per_side: 16
  hydrogen_density_cm3: 1.0
  temperature_K: 10.0           # metal-free gas at the tables' floor: it neither heats nor cools
  mean_molecular_weight: 1.23
Hydro:
  gamma: 1.6666666666666667
  n_ngb: 32
Gravity:
  enabled: false
Cooling:
  model: cloudy_tables          # tables from Cooling.tables_dir, $EUNHA_DATA_DIR or `eunha data fetch`
StarFormation:
  model: katz92
  converging_flow: false        # the box is static: div v is noise
Feedback:
  model: none
TimeIntegration:
  time_end: 8.5                 # 8.31 Gyr: the gas mass falls by two e-folds (t = 2 (e - 1) tau_0 = 8.28 Gyr)
  max_step: 0.05
Output:
  directory: output/sf_uniform_box
  initial_snapshot: true
  times: [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5, 6.0, 6.5, 7.0, 7.5, 8.0, 8.5]
  log_every: 50

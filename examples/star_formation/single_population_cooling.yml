# single_population.yml with radiative cooling on (CLOUDY tables; z = 0, the gas at n_H = 0.1 cm^-3 counts as
# shielded): the blast radiates; check_population.py compares the budget delivered and checks that the energy
# radiated is recorded (E_lost) and that the run's energy check still closes.
#   eunha run examples/star_formation/single_population_cooling.yml
#   python examples/star_formation/check_population.py output/single_population_cooling
Run:
  name: single_population_cooling
  dimension: 3
  box_size: 6.0                 # kpc
  periodic: true
Units:                          # kpc, Msun, km/s (time unit 977.8 Myr)
  length_in_cm: 3.085678e21
  mass_in_g: 1.98841e33
  velocity_in_cm_per_s: 1.0e5
InitialConditions:
  type: single_population
  particles_per_side: 32
  hydrogen_density_cm3: 0.1
  temperature_K: 1.0e4
  mean_molecular_weight: 1.23   # neutral primordial gas
  metallicity: 0.0
  star_mass: 1.0e6              # Msun
  star_metallicity: 0.02
  star_age_Myr: 0.0
Hydro:
  gamma: 1.6666666666666667
  n_ngb: 32
Gravity:
  enabled: false
Cooling:
  model: cloudy_tables          # tables from Cooling.tables_dir, $EUNHA_DATA_DIR or `eunha data fetch`
StarFormation:
  model: none
Feedback:
  model: okamoto08              # data from Feedback.data_dir or $EUNHA_DATA_DIR (yields/, lifetimes/)
  n_ngb: 32
TimeIntegration:
  time_end: 0.0460220412    # 45 Myr
Output:
  directory: output/single_population_cooling
  initial_snapshot: true
  times: [0.00102271, 0.00204542, 0.00306814, 0.00409085, 0.00511356, 0.00613627, 0.00715898, 0.0081817, 0.00920441, 0.01022712, 0.01124983, 0.01227254, 0.01329526, 0.01431797, 0.01534068, 0.01636339, 0.0173861, 0.01840882, 0.01943153, 0.02045424, 0.02147695, 0.02249966, 0.02352238, 0.02454509, 0.0255678, 0.02659051, 0.02761322, 0.02863594, 0.02965865, 0.03068136, 0.03170407, 0.03272678, 0.0337495, 0.03477221, 0.03579492, 0.03681763, 0.03784034, 0.03886306, 0.03988577, 0.04090848, 0.04193119, 0.04295391, 0.04397662, 0.04499933, 0.04602204]
  log_every: 100

# Kelvin-Helmholtz instability, the paper's set-up (section 6.2, eq. 35, Figure 3): a periodic cube of 1 kpc, the
# central region |y/L - 0.5| < 0.25 at 2 rho_c (rho_c = 7.22e7 Msun/kpc^3), T = 50 000 K, v_x = +0.5 V_s, the
# outer region at rho_c, 100 000 K, v_x = -0.5 V_s (V_s = 8.8 km/s; pressure equilibrium), perturbed with
# v_y = 0.1 V_s sin(4 pi X) [exp(-(Y-1/4)^2/(2 s^2)) + exp(-(Y-3/4)^2/(2 s^2))], s = 0.05/sqrt(2) (Springel 2010).
# Units kpc, Msun, km/s: the time unit is 977.8 Myr and T_s = 55.52 Myr = 0.0567810; outputs at 0.25, 0.5, 0.75,
# 1, 1.25, 1.5, 1.75, 2 T_s (Figure 3: 0.25, 0.75, 1.25 T_s).
# n_dense = 141: 141^3/2 + (141/2^(1/3))^3/2 ~ 2.10e6 particles in all, the paper's 128^3 (its text does not say
# how the particles were laid out; here equal masses on two cubic lattices).  Far beyond a 2-core machine;
# paper_slab.yml is the 2D version that runs in minutes.  mean_molecular_weight 0.59 and n_ngb 48 are assumed.
#   eunha run examples/kelvin_helmholtz/paper.yml && python examples/kelvin_helmholtz/check.py output/kh_paper
Run:
  name: kh_paper
  dimension: 3
  box_size: 1.0
  periodic: true
Units:
  length_in_cm: 3.0856775814913673e21
  mass_in_g: 1.988409870698051e33
  velocity_in_cm_per_s: 1.0e5
InitialConditions:
  type: kelvin_helmholtz
  setup: paper
  n_dense: 141
  density_Msun_kpc3: 7.22e7
  density_ratio: 2.0
  shear_velocity_km_s: 8.8
  temperature_dense_K: 5.0e4
  mean_molecular_weight: 0.59
  w0: 0.1
  sigma: 0.035355339059327376   # 0.05 / sqrt(2)
Hydro:
  scheme: entropy_sph
  gamma: 1.6666666666666667
  n_ngb: 48
  alpha_viscosity: 1.0
  energy_correction: false   # the paper's scheme: entropy changes only through viscosity
TimeIntegration:
  time_end: 0.113562         # 2 T_s
  courant: 0.15
  individual_steps: true
  limiter: true
Output:
  directory: output/kh_paper
  times: [0.0141952, 0.0283905, 0.0425857, 0.056781, 0.0709762, 0.0851715, 0.0993667, 0.113562]
  initial_snapshot: true
  log_every: 200

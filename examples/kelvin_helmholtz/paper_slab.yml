# Kelvin-Helmholtz instability, the paper's set-up (section 6.2, eq. 35, Figure 3) in 2D: the x-y plane of
# paper.yml (a periodic 1 kpc square; the central band |y/L - 0.5| < 0.25 at 2 rho_c, 50 000 K, +0.5 V_s, the outer
# gas at rho_c, 100 000 K, -0.5 V_s, V_s = 8.8 km/s; eq. 35's perturbation), at n_dense = 128: 12 288 particles.
# Runs in a few minutes on 2 cores.  Units kpc, Msun, km/s: T_s = 55.52 Myr = 0.0567810 time units; outputs at
# 0.25 ... 2 T_s.  In 2D the density is a surface density: rho_c is read as Msun/kpc^2 of the slab (the density
# ratio, the temperatures and the velocities, which set the dynamics, are the paper's).
#   eunha run examples/kelvin_helmholtz/paper_slab.yml && python examples/kelvin_helmholtz/check.py output/kh_paper_slab
Run:
  name: kh_paper_slab
  dimension: 2
  box_size: 1.0
  periodic: true
Units:
  length_in_cm: 3.0856775814913673e21
  mass_in_g: 1.988409870698051e33
  velocity_in_cm_per_s: 1.0e5
InitialConditions:
  type: kelvin_helmholtz
  setup: paper
  n_dense: 128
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
  n_ngb: 20
  alpha_viscosity: 1.0
  energy_correction: false   # the paper's scheme: entropy changes only through viscosity
TimeIntegration:
  time_end: 0.113562         # 2 T_s
  courant: 0.15
  individual_steps: true
  limiter: true
Output:
  directory: output/kh_paper_slab
  times: [0.0141952, 0.0283905, 0.0425857, 0.056781, 0.0709762, 0.0851715, 0.0993667, 0.113562]
  initial_snapshot: true
  log_every: 200

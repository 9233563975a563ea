#!/usr/bin/env python
"""Compare a Sedov run with the Sedov-Taylor solution (paper section 6.3, Figure 4).

    eunha run examples/sedov/sedov.yml && python examples/sedov/check.py examples/sedov/sedov.yml

Prints, for every snapshot, the shock radius (density peak of the binned radial profile) against
R = xi0 (E t^2 / rho0)^(1/5) (xi0 = 1.15167 for gamma = 5/3), the L1 error of the binned density inside 1.2 R,
the peak density, and the energy error of the run (timesteps.txt); draws sedov.png (density, internal energy,
pressure vs r); exits 1 if the shock radius is off by more than 3% or energy is not conserved to 1% (issue 4).
"""

import sys
from pathlib import Path

import numpy as np

from eunha.analysis.post_run import sedov_energy
from eunha.analysis.sedov_check import plot_sedov, sedov_metrics
from eunha.config import load_parameters

#: issue 4: shock radius within 3% of the analytic value at t = 0.1 (64^3), energy conserved to 1%
SHOCK_RADIUS_TOL = 0.03
ENERGY_TOL = 0.01


def main() -> int:
    params = load_parameters(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).with_name("sedov.yml"))
    out = Path(params.Output.directory or f"output/{params.Run.name}")
    snaps = sorted(out.glob(f"{params.Output.basename}_*.hdf5"))
    if not snaps:
        print(f"no snapshots in {out}", file=sys.stderr)
        return 1
    E, rho0, gamma = sedov_energy(params), params.InitialConditions.density, params.Hydro.gamma
    ok = True
    for s in snaps:
        m = sedov_metrics(s, E, rho0, gamma)
        bad = abs(m["shock_radius_error"]) > SHOCK_RADIUS_TOL
        ok &= not bad
        print(f"{s.name}: t = {m['time']:.4g}  R_peak = {m['R_peak']:.4f}  R_exact = {m['R_exact']:.4f}  "
              f"error {100 * m['shock_radius_error']:+.2f}% (bin {m['bin_width']:.4f})  "
              f"L1(rho, r < 1.2 R) = {m['L1_rho_inside_1.2R']:.4f}  rho_peak = {m['rho_peak']:.3f} "
              f"(exact {m['rho_peak_exact']:.3f})  {'FAIL' if bad else 'ok'}")
    log = np.loadtxt(out / "timesteps.txt")
    etot = log[:, 7]
    fin = np.isfinite(etot)
    de = abs(etot[fin][-1] - etot[fin][0]) / abs(etot[fin][0])
    ok &= de < ENERGY_TOL
    print(f"energy error {de:.2e} (tolerance {ENERGY_TOL}) {'ok' if de < ENERGY_TOL else 'FAIL'}")
    fig = plot_sedov({params.Run.name: snaps[-1]}, E, rho0, gamma, out / "sedov.png")
    print(f"figure: {fig}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

r"""Glass pre-initial conditions (White 1994): a particle load with no preferred direction and almost no
large-scale power.

Method
------
``N = n^3`` particles of equal mass ``m = 1/N`` (total mass 1, mean density ``rho = 1``, ``G = 1``) start at
uniform random positions in the periodic unit box ``[0, 1)^3`` and relax under *repulsive* gravity with
the Ewald convention (the mean density is removed: a uniform attracting background neutralises the
particles, so the uniform state is the equilibrium and any density excess pushes particles away).  The
motion is over-damped (velocities are reset to zero every step, i.e. gradient descent on the potential
energy)::

    x_i <- x_i + tau a_i,      a_i = -g_i,      tau = step_factor / (4 pi G rho),

with ``g_i`` the periodic TreePM gravitational acceleration of particle ``i``.

Why this step: for an over-damped motion ``v = tau a / dt`` the continuity equation with the repulsive
Poisson equation ``div a = + 4 pi G rho delta`` gives ``delta <- (1 - 4 pi G rho tau) delta`` on every scale
larger than the interparticle spacing, so ``step_factor = 1`` removes the long-wave density fluctuations in
one step (the Newton step of these modes; stable for ``step_factor < 2``).  On the particle scale the trace
of each particle's 3x3 Hessian block is exactly ``4 pi G rho`` for the Newtonian pair potential (the pair
terms are harmonic; only the background contributes), so the same step is also the natural one there.
While the distribution is still close to Poisson, close pairs feel forces far above the mean; every
particle's step is therefore capped at ``max_move`` mean spacings.  The forces come from
:func:`eunha.gravity.accelerations` with ``box_size = 1`` (periodic TreePM): the short-range tree part
resolves the interparticle scale, so the glass is isotropic down to it (a PM-only force would imprint
the mesh).  Softening: Plummer-equivalent ``eps = softening * d`` with ``d = N^(-1/3)`` the mean spacing
(spline support ``2.8 eps = 0.14 d`` at the default, well inside the final nearest-neighbour distance
``~0.9 d``); it only tames the first steps.

Convergence: the residual of a step is the rms displacement ``sqrt(<|tau a_i|^2>) / d`` (in mean spacings);
the relaxation stops when it falls below ``tolerance`` or after ``max_steps``.  Measured (theta 0.5, defaults;
examples/glass/README.md): after ~20 steps ``P(k)`` at the fundamental mode of a 16^3 glass is ~1e-5 of the
Poisson shot noise ``1/N``; the residual decays roughly as 0.2/step and reaches 1e-3 after ~200 steps
(206 for 32^3 and 16^3, seed 42).  The 32^3 glass then has ``P/P_shot`` = 2.7e-8, 3.1e-7, 1.1e-6, 3.3e-6 in
the bins at 1.3, 2.2, 3.1, 4.1 ``k_f`` (rising as ``k^4``), a minimum nearest-neighbour distance of 0.92 ``d``
(a Poisson load: ~0.01 ``d``) and no axis-versus-diagonal anisotropy beyond the mode scatter.  The glass is
not a perfect minimum (soft transverse modes relax slowly, as 1/steps), but its low-k power is what
pre-initial conditions need.

File format (``write_glass`` / ``read_glass``): HDF5, dataset ``Coordinates`` (N, 3) float64 in units of the
box side (unit box), root attributes ``BoxSize = 1.0``, ``NumPart``, ``Seed``, ``Steps``, ``Code = "eunha glass"``
and the relaxation settings; written atomically (temporary name in the same folder, fsync, rename).
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import time
from pathlib import Path

import h5py
import numpy as np

from ..config.schema import GlassICs, Parameters
from ..particles import ParticleSet

__all__ = [
    "DEFAULT_MAX_MOVE",
    "DEFAULT_MAX_STEPS",
    "DEFAULT_SOFTENING",
    "DEFAULT_STEP_FACTOR",
    "DEFAULT_TOLERANCE",
    "add_glass_arguments",
    "glass_command",
    "glass_positions",
    "make_glass",
    "make_glass_box",
    "plot_glass_power",
    "poisson_positions",
    "read_glass",
    "tile_glass",
    "write_glass",
]

log = logging.getLogger(__name__)

#: Step ``tau = DEFAULT_STEP_FACTOR / (4 pi G rho)``: the Newton step of the long-wave density modes.
DEFAULT_STEP_FACTOR = 1.0
#: Stop when the rms displacement per step is below this many mean spacings (reached after ~200 steps).
DEFAULT_TOLERANCE = 1e-3
#: Upper bound on the number of relaxation steps.
DEFAULT_MAX_STEPS = 500
#: Largest move of one particle in one step, in mean spacings (tames close pairs of the Poisson start).
DEFAULT_MAX_MOVE = 0.1
#: Plummer-equivalent softening in mean spacings.
DEFAULT_SOFTENING = 0.05
#: Code attribute of glass files.
GLASS_CODE = "eunha glass"


# ---------------------------------------------------------------------- positions
def _wrap_unit(x: np.ndarray) -> np.ndarray:
    """Wrap into ``[0, 1)`` in place (``np.mod`` can round a tiny negative value to exactly 1.0)."""
    np.mod(x, 1.0, out=x)
    x[x >= 1.0] = 0.0
    return x


def poisson_positions(n_per_side: int, seed: int = 42) -> np.ndarray:
    """The uniform random start of :func:`make_glass`: ``default_rng(seed).random((n^3, 3))`` in ``[0, 1)``."""
    n = int(n_per_side)
    if n < 1:
        raise ValueError(f"n_per_side must be >= 1, got {n_per_side}")
    return np.random.default_rng(seed).random((n**3, 3))


def make_glass(
    n_per_side: int,
    seed: int = 42,
    *,
    max_steps: int = DEFAULT_MAX_STEPS,
    tolerance: float = DEFAULT_TOLERANCE,
    log_every: int | None = 50,
    step_factor: float = DEFAULT_STEP_FACTOR,
    max_move: float = DEFAULT_MAX_MOVE,
    softening: float = DEFAULT_SOFTENING,
    theta: float = 0.5,
    pm_grid: int | None = None,
) -> dict:
    """Relax ``n_per_side**3`` random particles into a glass in the periodic unit box (module docstring).

    Parameters
    ----------
    n_per_side
        ``N = n_per_side**3`` particles (>= 2 per side).
    seed
        Seed of the uniform random start (``numpy.random.default_rng(seed)``); the result is a deterministic
        function of the arguments (the gravity is bitwise independent of the thread count).
    max_steps
        Largest number of relaxation steps (>= 0; 0 returns the Poisson start).
    tolerance
        Stop once the rms displacement of a step is below ``tolerance`` mean spacings ``d = N^(-1/3)``.
    log_every
        Log the residual every this many steps at INFO level (None: only the summary).
    step_factor
        ``tau = step_factor / (4 pi G rho)`` with ``G = rho = 1`` (0 < step_factor < 2).
    max_move
        Cap on one particle's move per step, in mean spacings.
    softening
        Plummer-equivalent softening in mean spacings.
    theta, pm_grid
        TreePM opening angle and mesh (None: :func:`eunha.gravity.default_pm_grid`).

    Returns
    -------
    dict
        ``positions`` (N, 3) float64 in ``[0, 1)``; ``steps`` (steps taken); ``converged`` (bool);
        ``residual`` (steps,) rms displacement per step in mean spacings; ``acceleration_ratio`` (steps,)
        rms repulsive acceleration relative to that of the Poisson start (step 0); ``seed``, ``tolerance``,
        ``step_factor``, ``max_move``, ``softening`` (in mean spacings), ``theta``, ``wall_time`` (s).
    """
    from ..gravity import accelerations

    n = int(n_per_side)
    if n < 2:
        raise ValueError(f"n_per_side must be >= 2, got {n_per_side}")
    if int(max_steps) < 0:
        raise ValueError(f"max_steps must be >= 0, got {max_steps}")
    if not 0.0 < step_factor < 2.0:
        raise ValueError(f"step_factor must lie in (0, 2) (stability of the damped step), got {step_factor}")
    if not (tolerance > 0.0 and max_move > 0.0 and softening >= 0.0):
        raise ValueError("tolerance and max_move must be > 0 and softening >= 0")
    npart = n**3
    d = 1.0 / n
    mass = 1.0 / npart
    tau = step_factor / (4.0 * math.pi)  # G = rho = 1
    cap = max_move * d
    eps = softening * d
    x = poisson_positions(n, seed)
    residual: list[float] = []
    acc_ratio: list[float] = []
    a_poisson = None
    converged = False
    t0 = time.perf_counter()
    log.info("glass: N = %d^3 = %d, seed %d, step %.3g/(4 pi G rho), tolerance %.3g d", n, npart, seed,
             step_factor, tolerance)
    for step in range(int(max_steps)):
        dx = accelerations(x, mass, eps, box_size=1.0, theta=theta, pm_grid=pm_grid, G=1.0)
        np.negative(dx, out=dx)  # repulsive gravity
        a2 = np.einsum("ij,ij->i", dx, dx)
        a_rms = math.sqrt(float(np.mean(a2)))
        if a_poisson is None:
            a_poisson = a_rms if a_rms > 0.0 else 1.0
        dx *= tau
        move = tau * np.sqrt(a2)
        big = move > cap
        if np.any(big):
            dx[big] *= (cap / move[big])[:, None]
        x += dx
        _wrap_unit(x)
        res = math.sqrt(float(np.mean(np.einsum("ij,ij->i", dx, dx)))) / d
        residual.append(res)
        acc_ratio.append(a_rms / a_poisson)
        if log_every and (step % int(log_every) == 0):
            log.info("glass step %4d: rms move %.3e d, rms acceleration %.3e of the Poisson start, %.1f s",
                     step, res, a_rms / a_poisson, time.perf_counter() - t0)
        if res < tolerance:
            converged = True
            break
    wall = time.perf_counter() - t0
    steps = len(residual)
    if converged:
        log.info("glass: converged after %d steps (rms move %.3e d), %.1f s", steps, residual[-1], wall)
    else:
        log.warning("glass: not converged after %d steps (rms move %.3e d > tolerance %.3g), %.1f s", steps,
                    residual[-1] if residual else float("nan"), tolerance, wall)
    return {
        "positions": x,
        "steps": steps,
        "converged": converged,
        "residual": np.asarray(residual),
        "acceleration_ratio": np.asarray(acc_ratio),
        "seed": int(seed),
        "tolerance": float(tolerance),
        "step_factor": float(step_factor),
        "max_move": float(max_move),
        "softening": float(softening),
        "theta": float(theta),
        "wall_time": wall,
    }


# ---------------------------------------------------------------------- files
def _check_unit_positions(pos, where: str) -> np.ndarray:
    pos = np.asarray(pos)
    if pos.ndim != 2 or pos.shape[1] != 3 or pos.shape[0] < 1:
        raise ValueError(f"{where}: Coordinates must have shape (N, 3) with N >= 1, got {pos.shape}")
    if not np.issubdtype(pos.dtype, np.floating):
        raise ValueError(f"{where}: Coordinates must be floating point, got {pos.dtype}")
    pos = np.asarray(pos, dtype=np.float64)
    if not np.all(np.isfinite(pos)):
        raise ValueError(f"{where}: Coordinates contain NaN or infinite values")
    if pos.min() < 0.0 or pos.max() >= 1.0:
        raise ValueError(f"{where}: Coordinates must lie in the unit box [0, 1), found values in "
                         f"[{pos.min():.6g}, {pos.max():.6g}]")
    return pos


def _attr(value):
    if isinstance(value, str):
        return np.bytes_(value.encode("utf-8"))
    return value


def write_glass(path: str | os.PathLike, pos: np.ndarray, meta: dict | None = None) -> None:
    """Write a glass file atomically (module docstring for the layout).

    Parameters
    ----------
    path
        Output file.
    pos
        (N, 3) positions in the unit box ``[0, 1)`` (stored bitwise as float64).
    meta
        Extra root attributes; ``Seed`` and ``Steps`` are written as -1 when absent.  ``BoxSize``,
        ``NumPart`` and ``Code`` are set here.  Numbers and strings only.

    Raises
    ------
    ValueError
        ``pos`` is not a valid unit-box glass.
    eunha.io.snapshot.SnapshotError
        The file cannot be written (the message names it); an earlier file of that name is kept.
    """
    from ..io.snapshot import atomic_h5_write

    pos = _check_unit_positions(pos, str(path))
    attrs = {"Seed": -1, "Steps": -1}
    attrs.update(meta or {})
    attrs.update({"BoxSize": 1.0, "NumPart": int(pos.shape[0]), "Code": GLASS_CODE})

    def writer(f: h5py.File) -> None:
        ds = f.create_dataset("Coordinates", data=pos, dtype=np.float64)
        ds.attrs["Description"] = _attr("Positions in units of the box side (periodic unit box)")
        for key, value in attrs.items():
            f.attrs[key] = _attr(value)

    atomic_h5_write(path, writer)
    log.info("wrote glass %s (%d particles)", path, pos.shape[0])


def read_glass(path: str | os.PathLike) -> np.ndarray:
    """Read and validate the ``Coordinates`` (N, 3) float64 of a glass file (unit box).

    Raises ValueError naming the file and the problem: missing, not HDF5, no ``Coordinates``, wrong shape,
    non-finite values, values outside ``[0, 1)``, a ``BoxSize`` attribute other than 1.
    """
    path = Path(path)
    if not path.exists():
        raise ValueError(f"{path}: glass file not found")
    if path.is_dir():
        raise ValueError(f"{path}: is a directory, not a glass file")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise ValueError(f"{path}: not a readable HDF5 glass file ({exc})") from None
    with f:
        if "Coordinates" not in f or not isinstance(f["Coordinates"], h5py.Dataset):
            raise ValueError(f"{path}: no Coordinates dataset; not a glass file written by `eunha glass`")
        box = f.attrs.get("BoxSize", 1.0)
        try:
            box_ok = np.size(box) == 1 and float(np.asarray(box).ravel()[0]) == 1.0
        except (TypeError, ValueError):
            box_ok = False
        if not box_ok:
            raise ValueError(f"{path}: BoxSize attribute must be 1.0 (a unit-box glass), got {box!r}")
        try:
            pos = f["Coordinates"][...]
        except OSError as exc:
            raise ValueError(f"{path}: cannot read Coordinates ({exc})") from None
    return _check_unit_positions(pos, str(path))


def tile_glass(pos_unit: np.ndarray, tiles: int) -> np.ndarray:
    """``tiles^3`` copies of a unit-box glass, side by side and rescaled back into the unit box.

    Copy ``(i, j, k)`` is ``(pos + (i, j, k)) / tiles``; the result has ``tiles^3 N`` particles in
    ``[0, 1)``, ordered by copy (i slowest), and is again a periodic glass (each copy is periodic).
    """
    tiles = int(tiles)
    if tiles < 1:
        raise ValueError(f"tiles must be >= 1, got {tiles}")
    pos = _check_unit_positions(pos_unit, "tile_glass")
    if tiles == 1:
        return pos.copy()
    r = np.arange(tiles, dtype=np.float64)
    shifts = np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3)
    out = (pos[None, :, :] + shifts[:, None, :]).reshape(-1, 3) / tiles
    out[out >= 1.0] = 0.0  # (pos + tiles - 1) can round up to tiles
    return out


def _cube_root(n: int) -> int | None:
    r = round(n ** (1.0 / 3.0))
    for c in (r - 1, r, r + 1):
        if c > 0 and c**3 == n:
            return c
    return None


def glass_positions(path: str | os.PathLike, n_target_per_side: int | None = None,
                    tiles: int | None = None) -> np.ndarray:
    """Unit-box positions from a glass file, tiled.

    The result holds ``N = tiles^3 * N_glass`` particles.  To get ``N = n^3`` particles from a glass of
    ``N_glass = g^3`` particles, pass ``n_target_per_side = n`` (``n`` must be a multiple of ``g``; then
    ``tiles = n / g``) or ``tiles`` directly; both given must agree; neither means ``tiles = 1``.
    Multiply by the box side to get physical positions.  Raises ValueError (naming the file) on a bad file
    or an impossible target.
    """
    pos = read_glass(path)
    if n_target_per_side is not None:
        g = _cube_root(pos.shape[0])
        if g is None:
            raise ValueError(f"{path}: the glass holds {pos.shape[0]} particles, not a cube g^3; "
                             "pass tiles instead of n_target_per_side")
        n = int(n_target_per_side)
        if n < g or n % g:
            raise ValueError(f"{path}: {n}^3 particles cannot be tiled from a {g}^3 glass "
                             f"(n_target_per_side must be a multiple of {g})")
        t = n // g
        if tiles is not None and int(tiles) != t:
            raise ValueError(f"{path}: tiles = {tiles} disagrees with n_target_per_side = {n} for a {g}^3 glass "
                             f"(needs tiles = {t})")
        tiles = t
    return tile_glass(pos, 1 if tiles is None else tiles)


# ---------------------------------------------------------------------- ICs generator
def make_glass_box(params: Parameters) -> dict[str, ParticleSet]:
    """Gas on a tiled glass filling ``Run.box_size`` (``InitialConditions: {type: glass, ...}``).

    ``N = tiles^3 N_glass`` particles at ``x = box * glass`` (per axis: a non-cubic box stretches the glass),
    equal masses ``m = density V / N``, density ``rho = density``, entropic function
    ``A = pressure / density^gamma`` (paper eq. 8 with ``gamma = Hydro.gamma``), zero velocities, IDs 1..N.
    """
    ic: GlassICs = params.InitialConditions
    gamma = params.Hydro.gamma
    box = np.asarray(params.Run.box_vector(), dtype=np.float64)
    unit = glass_positions(ic.glass_file, tiles=ic.tiles)
    pos = unit * box[None, :]
    npart = pos.shape[0]
    mass = ic.density * float(np.prod(box)) / npart
    gas = ParticleSet.from_arrays(
        "gas",
        pos=pos,
        vel=np.zeros_like(pos),
        mass=np.full(npart, mass),
        ids=np.arange(1, npart + 1, dtype=np.int64),
        rho=np.full(npart, ic.density),
    )
    gas.set("entropy", np.full(npart, ic.pressure / ic.density**gamma))
    log.info("glass ICs: %d gas particles from %s (%d^3 tiles), m = %.6g", npart, ic.glass_file, ic.tiles, mass)
    return {"gas": gas}


# ---------------------------------------------------------------------- figure and CLI
def plot_glass_power(path: str | os.PathLike, glass: np.ndarray, poisson: np.ndarray | None = None,
                     n_grid: int | None = None, title: str | None = None) -> dict:
    """Figure of ``P(k) / P_shot`` of a unit-box glass (and optionally of its Poisson start); returns the spectra.

    ``P_shot = 1/N`` (unit box); CIC with interlacing on a mesh of ``n_grid`` cells per side (default four
    times the particles per side: the mesh Nyquist frequency is then ``4 pi N^(1/3)``, beyond the glass's
    peak near ``2 pi / d``).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..analysis.power_spectrum import power_spectrum

    n_side = max(2, round(glass.shape[0] ** (1.0 / 3.0)))
    ng = int(n_grid) if n_grid else 4 * n_side
    out = {"glass": power_spectrum(glass, 1.0, ng, assignment="cic", interlace=True)}
    if poisson is not None:
        out["poisson"] = power_spectrum(poisson, 1.0, ng, assignment="cic", interlace=True)
    fig, ax = plt.subplots(figsize=(6, 4.2))
    styles = {"poisson": ("C1", "Poisson start"), "glass": ("C0", "glass")}
    for name in ("poisson", "glass"):
        if name in out:
            r = out[name]
            ax.loglog(r["k"], r["P"] / r["shot_noise"], "o-", ms=3, color=styles[name][0], label=styles[name][1])
    kp = math.pi * n_side  # particle Nyquist frequency (unit box)
    ax.axhline(1.0, color="k", lw=0.8, ls="--", label="shot noise $1/N$")
    ax.axvline(kp, color="0.5", lw=0.8, ls=":", label=r"particle $k_{\rm Ny} = \pi N^{1/3}$")
    ax.set_xlabel(r"$k$ [rad / box side]")
    ax.set_ylabel(r"$P(k) / P_{\rm shot}$")
    ax.set_title(title or f"glass of {glass.shape[0]} particles")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return out


def add_glass_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``eunha glass OUTPUT.hdf5 --particles-per-side N [--seed S] [--max-steps M] [--plot PNG]``."""
    parser.add_argument("output", help="glass file to write (HDF5)")
    parser.add_argument("--particles-per-side", "-n", type=int, required=True, metavar="N",
                        help="N^3 particles in the unit box")
    parser.add_argument("--seed", type=int, default=42, help="seed of the random start (default 42)")
    parser.add_argument("--max-steps", type=int, default=DEFAULT_MAX_STEPS,
                        help=f"largest number of relaxation steps (default {DEFAULT_MAX_STEPS})")
    parser.add_argument("--tolerance", type=float, default=DEFAULT_TOLERANCE,
                        help="stop when the rms move per step is below this many mean spacings "
                             f"(default {DEFAULT_TOLERANCE})")
    parser.add_argument("--plot", default=None, metavar="PNG",
                        help="also write a figure of P(k)/shot noise of the glass and of its random start")


def glass_command(args: argparse.Namespace) -> int:
    """Run ``eunha glass``: relax, write the file (atomically), optionally plot.  Returns 0.

    Bad arguments or an unwritable output folder raise ValueError with a one-line message, before any
    relaxation work is done.
    """
    n = int(args.particles_per_side)
    if n < 2:
        raise ValueError(f"--particles-per-side must be >= 2, got {n}")
    if args.max_steps < 0:
        raise ValueError(f"--max-steps must be >= 0, got {args.max_steps}")
    tolerance = float(getattr(args, "tolerance", DEFAULT_TOLERANCE))
    if not tolerance > 0:
        raise ValueError(f"--tolerance must be > 0, got {tolerance}")
    for target in [args.output] + ([args.plot] if args.plot else []):
        folder = Path(target).resolve().parent
        if not folder.is_dir():
            raise ValueError(f"{target}: folder {folder} does not exist")
        if not os.access(folder, os.W_OK):
            raise ValueError(f"{target}: folder {folder} is not writable")
        if Path(target).is_dir():
            raise ValueError(f"{target}: is a directory")
    res = make_glass(n, args.seed, max_steps=args.max_steps, tolerance=tolerance)
    meta = {
        "Seed": int(args.seed),
        "Steps": int(res["steps"]),
        "Converged": int(res["converged"]),
        "Tolerance": res["tolerance"],
        "FinalResidual": float(res["residual"][-1]) if res["steps"] else float("nan"),
        "StepFactor": res["step_factor"],
        "MaxMove": res["max_move"],
        "Softening": res["softening"],
        "Theta": res["theta"],
    }
    from ..io.snapshot import SnapshotError

    try:
        write_glass(args.output, res["positions"], meta)
    except SnapshotError as exc:
        raise ValueError(str(exc)) from None
    if args.plot:
        spectra = plot_glass_power(args.plot, res["positions"], poisson_positions(n, args.seed))
        g = spectra["glass"]
        log.info("glass P(k)/P_shot in the first four bins: %s; figure %s",
                 ", ".join(f"{v:.2e}" for v in (g["P"][:4] / g["shot_noise"])), args.plot)
    return 0

"""The paper's hydro scheme as a :class:`~eunha.hydro.base.HydroScheme`: entropy-conserving SPH (Springel &
Hernquist 2002) on the oct-sibling tree with exact N-nearest-neighbour smoothing lengths.

This module only orchestrates; the numba kernels live in :mod:`eunha.tree` (oct-sibling tree, exact
N-nearest-neighbour search) and :mod:`eunha.hydro.entropy_sph` (density with grad-h factor, entropy-conserving
forces with Monaghan signal-velocity viscosity).

Variable: the entropic function A = P / rho^gamma (ideal gas, paper eqs. 12-17), u = A rho^(gamma-1) / (gamma-1);
its rate dA/dt comes from viscosity (and the energy correction below).  In cosmological runs the kernels work in
the physical frame (r = a x, peculiar velocity p / a, box a L, Hubble flow H r_ij in the viscosity, paper eq.
22); A is the same in both frames, the comoving hydro acceleration is g_h = a^(3 gamma - 2) dv_pec/dt.

Smoothing length convention: ``h_i`` is the kernel *support radius* and equals the distance to the
``n_ngb``-th nearest gas particle counting particle i itself (paper section 3.3; GADGET's convention of a
kernel that vanishes at one smoothing length).  It is found directly on the tree, with no iteration.

Energy consistency (``Hydro.energy_correction``).  The grad-h factor of eq. 19 is derived for an h that follows
rho h^ndim = const, i.e. dh_i/dt = (h_i / ndim) div v_i (with the f-weighted div v of the density loop, which is
-(1/rho) drho/dt under that assumption).  The nearest-neighbour h instead moves with its N-th neighbour n(i):
dh_i/dt = rhat_{i n} . (v_i - v_n).  The actual density then changes by drho/dh (dh/dt_kNN - dh/dt_assumed) more
than the force assumes, and the thermal energy A rho^(gamma-1)/(gamma-1) picks up work that no force did.  At a
point explosion this is 5% of the blast energy (measured: the kNN h of the hot particles grows twice as fast as
assumed).  With the correction the entropy equation gets

    dA_i/dt += -(gamma - 1) A_i / rho_i * (drho_i/dh_i) * (dh_i/dt_kNN - h_i div v_i / ndim),

which cancels that work exactly (measured energy errors: Riemann problem 1 9.0e-4 -> 1.1e-6, Sedov 32^3
5.5% -> 0.67%, same shock positions), at the price that A is no longer constant in adiabatic flow where the
two definitions of h disagree.  Where several particles share the N-th distance (lattices), dh/dt_kNN is the rate
of the member of the tied set that will be the N-th a moment later (:mod:`.hdot`), not of whichever one the
search returned.

Kernel (``Hydro.kernel``): the cubic spline of the paper, or Wendland C2 (Dehnen & Aly 2012), which is free of
the pairing instability at large neighbour numbers but has a larger self-contribution bias and needs more
neighbours for the same density accuracy: Dehnen & Aly recommend about n_ngb = 100 in 3D for C2 (the spline is
used with 32-64); in 1D and 2D take about twice the spline's number.  Only the density and force loops take the
kernel; the feedback weights (eunha.feedback.okamoto08) keep the spline, and the snapshot's SmoothingLength
attribute still names the spline.

Periodic boxes: the neighbour search uses the minimum image only, so a kernel support above half the box is
refused with an error naming the particle (it would silently miss the further images of its neighbours).
"""

from __future__ import annotations

import math
import time as _time

import numpy as np
from numba import njit, prange

from ...config.schema import HydroSection
from ...io.snapshot import SnapshotDataset
from ...memory import release_free_memory
from ...parallel import threads_for
from ...particles import FieldSpec
from ...tree import build_tree, knn, neighbours_within, refit_tree, tree_ordered
from ..base import Frame, HydroScheme
from .density import sph_density
from .forces import balsara_switch, sph_forces
from .hdot import TIE_TOLERANCE, nth_neighbour_rates, tied_shell_rates

__all__ = ["EntropySPH"]

_INVT = (0.0, 0.0, -1.0, 0.0)
_NONE = (0.0, 0.0, 0.0, 0.0)


@njit(cache=True, parallel=True)
def _predict_rho_h(rho, h, div_v, dt, ndim, rho_out, h_out):
    """rho exp(-div v dt) and h exp(div v dt / ndim) of every particle (GADGET-2's prediction), one pass."""
    for i in prange(rho.shape[0]):
        e = div_v[i] * dt[i]
        rho_out[i] = rho[i] * math.exp(-e)
        h_out[i] = h[i] * math.exp(e / ndim)


#: particle updates, as a fraction of the gas particles, after which the neighbour tree is built afresh instead of
#: refitted (:meth:`EntropySPH.build`).  GADGET-2's usual TreeDomainUpdateFrequency.  Measured on the Sedov blast
#: (2 threads): 64^3 to t = 0.1 takes 110 s with 0.1, 119 s with 0 (a new tree every step) and ~120 s with 1 (the
#: searches slow down on a stale tree around the blast, where they all happen); 32^3: 10.4 s (0.1), 9.9 s (0),
#: 11.5 s (1).
TREE_REBUILD_FRACTION = 0.1

#: active fraction of the gas above which a step returns the allocator's free memory to the system before its
#: neighbour searches (:func:`eunha.memory.release_free_memory`): those steps set the run's peak memory
LARGE_STEP_FRACTION = 0.25
#: ... and at least this many active particles: below it the searches' lists are a few MB, and the trim (about
#: 0.5 ms a call) would cost 3% of a small all-active run (McNally KH 128^2) for no memory gain
LARGE_STEP_MIN = 65536


def _large_step(n_targets: int, n_gas: int) -> bool:
    """Whether a step's neighbour searches are large enough to trim the allocator before them."""
    return n_targets > LARGE_STEP_FRACTION * n_gas and n_targets >= LARGE_STEP_MIN

#: tied targets whose candidate lists the energy correction searches at once (:meth:`EntropySPH._hdot`): bounds
#: the lists' memory (about 60 int32 entries per target in 3D) without changing any result.
TIE_BATCH = 32768


class EntropySPH(HydroScheme):
    """Entropy-conserving SPH (paper section 3).

    Parameters
    ----------
    params : the ``Hydro`` section.
    ndim : number of dimensions.
    box : (3,) box lengths (comoving).
    periodic : minimum-image distances.
    """

    FIELDS = (
        FieldSpec("entropy", np.float64, 1, "Entropy", None, 0.0,
                  "Entropic function A = P / rho^gamma (half-step value in memory); units depend on gamma"),
        FieldSpec("dentropy_dt", np.float64, 1, None, _INVT, 0.0,
                  "Rate of change of A (viscosity, energy correction), per unit physical time"),
        FieldSpec("f_gradh", np.float64, 1, None, _NONE, 0.0, "grad-h correction factor f_i (paper eq. 19)",
                  default=1.0),
        FieldSpec("div_v", np.float64, 1, None, _INVT, 0.0, "SPH velocity divergence"),
        FieldSpec("curl_v", np.float64, 1, None, _INVT, 0.0, "Magnitude of the SPH velocity curl"),
        FieldSpec("balsara", np.float64, 1, None, _NONE, 0.0, "Balsara shear-limiter factor (1 if off)", False,
                  default=1.0),
        FieldSpec("u_hold", np.float64, 1, None, (2.0, 0.0, -2.0, 0.0), 0.0,
                  "Physical u to impose at the next density estimate after a mass change (feedback's mass return; "
                  "A depends on the density the new mass gives), NaN if none", default=np.nan),
    )
    INTEGRATED = (("entropy", "dentropy_dt"),)
    POSITIVE = ("entropy",)
    FINITE = ("acc", "acc_hydro", "dentropy_dt", "rho", "h")

    def __init__(self, params: HydroSection, ndim: int, box, periodic: bool, leaf_size: int = 8):
        self.params = params
        self.ndim = ndim
        self.box = np.asarray(box, dtype=np.float64)
        self.periodic = periodic
        self.leaf_size = leaf_size
        self.gamma = float(params.gamma)
        self._tree = None
        self._updates_since_build = 0
        self.scale = 1.0
        self.hubble_flow = 0.0
        self.last_neighbours = None

    # -- frame and neighbour search ------------------------------------------------------------------------
    def set_frame(self, scale: float, hubble: float) -> None:
        """Evaluate in the physical frame of a cosmological run: positions given to the methods are physical
        (a x), the periodic box is ``scale`` times the comoving one, and the viscosity sees the Hubble flow
        ``hubble * r_ij`` (paper eq. 22).  ``(1, 0)``: a Newtonian run."""
        self.scale = float(scale)
        self.hubble_flow = float(hubble)

    @property
    def frame_box(self) -> np.ndarray:
        """The periodic box in the current frame."""
        return self.box * self.scale

    def _to_frame(self, pos, vel, frame: Frame):
        """Positions and velocities in the kernels' frame: physical in cosmological runs; returns (pos, vel, a)."""
        if not frame.comoving:
            return pos, vel, 1.0
        a = frame.a
        self.set_frame(a, frame.hubble)
        return pos * a, vel / a, a

    def build(self, pos: np.ndarray, n_active: int | None = None) -> None:
        """The neighbour tree over the (drifted) gas positions: built afresh, or the last one refitted.

        A full build sorts the particles along the Morton curve (O(N log N)); a refit keeps the order and the
        nodes and recomputes their bounding boxes at the new positions (:func:`eunha.tree.refit_tree`, O(N)):
        the searches stay exact and get slower as particles move away from the cells they were sorted into.
        GADGET-2's rule decides (its TreeDomainUpdateFrequency): a new tree once the particle updates since the
        last build reach :data:`TREE_REBUILD_FRACTION` of the gas (``n_active`` per call; None: always build), and
        whenever the number of particles changed, in 1D (the line search needs sorted positions) or after
        :meth:`invalidate_tree`.  Results do not depend on the choice except in the order of equal-distance
        neighbours and of the sums over them (rounding)."""
        t = self._tree
        fresh = (n_active is None or t is None or self.ndim == 1 or t.pos.shape[0] != len(pos)
                 or self._updates_since_build + n_active > TREE_REBUILD_FRACTION * len(pos))
        with threads_for(len(pos)):
            if fresh:
                t = self._tree = None  # the old tree is freed before the new one is built (peak memory)
                self._tree = build_tree(pos, ndim=self.ndim, box=self.frame_box, periodic=self.periodic,
                                        leaf_size=self.leaf_size)
                self._updates_since_build = 0
            else:
                # Newtonian frame: the drift has wrapped the positions (a x may round onto the box edge)
                self._tree = refit_tree(t, pos, box=self.frame_box if self.periodic else None,
                                        wrapped=self.scale == 1.0)
        self._updates_since_build += 0 if n_active is None else n_active

    def invalidate_tree(self) -> None:
        self._tree = None

    def density(self, pos, vel, mass, targets, out: dict[str, np.ndarray]) -> None:
        """Smoothing lengths, densities, grad-h factors and velocity derivatives of ``targets`` (kernel frame).

        Writes into the arrays of ``out`` (``h``, ``rho``, ``f_gradh``, ``div_v``, ``curl_v``) at the target
        indices.  ``h`` is the distance to the ``n_ngb``-th nearest gas particle, self included.
        """
        k = self.params.n_ngb
        if k > len(mass):
            raise ValueError(f"Hydro.n_ngb = {k} exceeds the number of gas particles ({len(mass)})")
        correct = self.params.energy_correction
        # the energy correction looks one neighbour further, to see a tie at the N-th distance
        kq = k + 1 if (correct and k < len(mass)) else k
        if _large_step(len(targets), len(mass)):
            release_free_memory()
        with threads_for(len(targets) * k):
            # distances of the (k-1)-th, k-th and (k+1)-th neighbours only: h and the tie test need no others;
            # column c of ``last`` is the distance of neighbour number kq - ncol + c (0-based: kq - ncol + c)
            ncol = min(kq, 3)
            last, idx = knn(self._tree, kq, targets, dist_cols=ncol)
            col = {j: last[:, j - (kq - ncol)] for j in range(kq - ncol, kq)}  # 0-based neighbour number -> column
            h_t = col[k - 1].copy()
            h = out["h"]
            h[targets] = h_t
            res = sph_density(pos, vel, mass, h, targets, idx, ndim=self.ndim, box=self.frame_box,
                              periodic=self.periodic, kernel=self.params.kernel, n_cols=k)
            n_th = np.ascontiguousarray(idx[:, k - 1]) if correct else None
            del idx  # (n_targets, k) lists: freed before the tie search below allocates its own (peak memory)
        if correct:
            hdot_knn = self._hdot(pos, vel, targets, col, n_th, h, k)
            hdot_assumed = h_t / self.ndim * res["div_v"]
            self._energy_terms = (np.asarray(targets, dtype=np.int64), res["drho_dh"], hdot_knn - hdot_assumed)
        rho = res["rho"]
        if self.params.min_density > 0:
            rho = np.maximum(rho, self.params.min_density)
        out["rho"][targets] = rho
        out["f_gradh"][targets] = res["f_gradh"]
        out["div_v"][targets] = res["div_v"]
        out["curl_v"][targets] = res["curl_v"]

    def _hdot(self, pos, vel, targets, col, n_th, h, k) -> np.ndarray:
        """dh/dt of the nearest-neighbour h of ``targets``: the radial rate of the N-th neighbour ``n_th`` (one
        per target), or of the right member of the tied set where several particles share the N-th distance
        (:mod:`.hdot`).  ``col[j]``: the distances of neighbour number j (0-based; j = k - 2, k - 1 and k where
        they exist).  The tied targets' lists are searched in batches of :data:`TIE_BATCH` (on a lattice every
        target is tied, and one list of all of them would set the run's peak memory)."""
        box = np.asarray(self.frame_box, dtype=np.float64) if self.periodic else np.zeros(3)
        with threads_for(len(targets)):
            hdot = nth_neighbour_rates(pos, vel, np.ascontiguousarray(targets, dtype=np.int64), n_th, box,
                                       bool(self.periodic))
        h_t = col[k - 1]
        tol = TIE_TOLERANCE * h_t
        tied = np.zeros(len(targets), dtype=bool)
        if k >= 2:
            tied |= h_t - col[k - 2] <= tol
        if k in col:
            tied |= col[k] - h_t <= tol
        if np.any(tied):
            where = np.flatnonzero(tied)
            tt_all = np.asarray(targets, dtype=np.int64)[where]
            reach = h.copy()
            reach[tt_all] *= 1.0 + 4.0 * TIE_TOLERANCE
            for b0 in range(0, len(tt_all), TIE_BATCH):
                tt = tt_all[b0 : b0 + TIE_BATCH]
                with threads_for(len(tt) * k):
                    offsets, nb = neighbours_within(self._tree, reach, tt, symmetric=False)
                    rates, _ = tied_shell_rates(pos, vel, tt, offsets, nb, h, k, TIE_TOLERANCE, self.frame_box,
                                                self.periodic)
                hdot[where[b0 : b0 + TIE_BATCH]] = rates
                del offsets, nb
        return hdot

    def forces(self, pos, vel, mass, entropy, state: dict[str, np.ndarray], targets) -> dict[str, np.ndarray]:
        """Hydrodynamic accelerations, entropy rates and signal velocities of ``targets`` (kernel frame).

        ``vel`` and ``entropy`` are the values predicted to the current time; ``state`` holds ``h``, ``rho``,
        ``f_gradh``, ``div_v``, ``curl_v`` of *all* gas particles (neighbours need them).
        """
        gamma = self.gamma
        h = state["h"]
        rho = state["rho"]
        if self._uses_balsara():
            c = np.sqrt(gamma * entropy * rho ** (gamma - 1.0))
            balsara = balsara_switch(state["div_v"], state["curl_v"], c, h)
        else:
            balsara = np.ones_like(rho)
        state["balsara"][:] = balsara
        self.last_neighbours = None  # the previous step's lists: freed before the new ones are built (peak memory)
        if _large_step(len(targets), len(h)):
            release_free_memory()
        with threads_for(len(targets) * self.params.n_ngb):
            offsets, nb = neighbours_within(self._tree, h, targets, symmetric=True)
            self.last_neighbours = (np.asarray(targets, dtype=np.int64), offsets, nb)
            res = self._pair_forces(pos, vel, mass, entropy, state, balsara, targets, offsets, nb)
        if self.params.energy_correction:
            t, drho_dh, dhdot = self._energy_terms
            if not np.array_equal(t, np.asarray(targets, dtype=np.int64)):
                raise RuntimeError("internal: energy correction needs density and forces of the same targets")
            corr = (gamma - 1.0) * entropy[targets] * drho_dh * dhdot / rho[targets]
            res["dentropy_dt"] = res["dentropy_dt"] - corr
        return res

    def _uses_balsara(self) -> bool:
        """Whether the viscosity carries the Balsara factor."""
        return bool(self.params.balsara_switch)

    def _pair_forces(self, pos, vel, mass, entropy, state, balsara, targets, offsets, nb) -> dict:
        """The force loop over the neighbour lists (:func:`eunha.hydro.entropy_sph.forces.sph_forces`)."""
        return sph_forces(pos, vel, mass, state["h"], state["rho"], entropy, state["f_gradh"], balsara, targets,
                          offsets, nb, ndim=self.ndim, box=self.frame_box, periodic=self.periodic, gamma=self.gamma,
                          alpha=self.params.alpha_viscosity, hubble_flow=self.hubble_flow, kernel=self.params.kernel)

    def _check_support(self, gas, idx, h) -> None:
        """Periodic runs use the minimum image only: a kernel support above half the box would miss the
        neighbours' further images, so it is refused (h comoving, against the comoving box)."""
        if not self.periodic or h.size == 0:
            return
        half = 0.5 * float(np.min(self.box[: self.ndim]))
        worst = int(np.argmax(h))
        if h[worst] > half:
            raise ValueError(
                f"Hydro: gas particle ID {gas.ids[idx[worst]]} has smoothing length {h[worst]:.6g} > half the "
                f"periodic box ({half:.6g}): its {self.params.n_ngb} nearest neighbours reach beyond the nearest "
                f"images. Use fewer neighbours (Hydro.n_ngb) or more particles")

    # -- the step ------------------------------------------------------------------------------------------
    def update(self, gas, vel, predicted, active, frame, elapsed, timers) -> None:
        g = self.gamma
        entropy_pred = predicted["entropy"]
        t0 = _time.perf_counter()
        fpos, fvel, a = self._to_frame(gas.pos, vel, frame)
        self.build(fpos, active.size)
        # the active gas in tree order: the searches take it so, and the force lists then need no reordering
        # copy (peak memory); every result below is written by index, so the order changes nothing else
        active = tree_ordered(self._tree, active)
        self._before_density(gas, active)
        t1 = _time.perf_counter()
        self.density(fpos, fvel, gas.mass, active, gas.data)
        if a != 1.0:
            gas.h[active] /= a
            gas.rho[active] *= a**3
        self._check_support(gas, active, gas.h[active])
        if gas.pending_internal_energy is not None:
            # u is physical; A = (gamma - 1) u / rho_phys^(gamma - 1)
            entropy_pred[:] = (g - 1.0) * gas.pending_internal_energy / (gas.rho / a**3) ** (g - 1.0)
            gas.entropy[:] = entropy_pred
            gas.pending_internal_energy = None
        self._impose_held_energy(gas, active, entropy_pred, a)
        self._after_density(gas, active, a, elapsed)
        t2 = _time.perf_counter()
        state = self._predicted_state(gas, active, elapsed)
        state["h"][active] = gas.h[active]
        state["rho"][active] = gas.rho[active]
        if a != 1.0:
            state["h"] = state["h"] * a
            state["rho"] = state["rho"] / a**3
        res = self.forces(fpos, fvel, gas.mass, entropy_pred, state, active)
        t3 = _time.perf_counter()
        # physical dv_pec/dt -> comoving g_h = a^(3 gamma - 2) dv/dt, kicked with hydrokick (timestep/clock.py)
        gas.acc_hydro[active] = res["acc"] * a ** (3.0 * g - 2.0) if a != 1.0 else res["acc"]
        gas.dentropy_dt[active] = res["dentropy_dt"]
        gas.vsig[active] = res["vsig_max"]
        timers["tree"] += t1 - t0
        timers["density"] += t2 - t1
        timers["force"] += t3 - t2

    def _before_density(self, gas, active) -> None:
        """Hook before the density estimate of the ``active`` gas (in the order the step uses); nothing here."""

    def _after_density(self, gas, active, a, elapsed) -> None:
        """Hook between the density estimate of the ``active`` gas (h, rho, div v stored, comoving) and the
        force loop; nothing here (:mod:`eunha.hydro.entropy_sph_ac` updates its viscosity switch)."""

    def _predicted_state(self, gas, active, elapsed) -> dict[str, np.ndarray]:
        """Comoving h and rho of every gas particle now: from the last density estimate (at the start of the
        particle's step) predicted with the velocity divergence over the physical time elapsed,
        rho(t) = rho exp(-div v dt), h(t) = h exp(div v dt / ndim) (GADGET-2's prediction; div v is the peculiar
        divergence, which is what changes the comoving density); the caller overwrites the active ones."""
        state = {k: gas.data[k] for k in ("f_gradh", "div_v", "curl_v", "balsara")}
        if active.size == gas.n:
            state["h"] = gas.h
            state["rho"] = gas.rho
            return state
        dt = np.ascontiguousarray(np.broadcast_to(elapsed(), (gas.n,)), dtype=np.float64)
        state["rho"] = np.empty(gas.n)
        state["h"] = np.empty(gas.n)
        with threads_for(gas.n):
            _predict_rho_h(gas.rho, gas.h, gas.div_v, dt, float(self.ndim), state["rho"], state["h"])
        return state

    def densities(self, gas, pos, vel, frame) -> dict[str, np.ndarray]:
        dens = {k: gas.data[k].copy() for k in ("h", "rho", "f_gradh", "div_v", "curl_v")}
        fpos, fvel, a = self._to_frame(pos, vel, frame)
        self.build(fpos)
        self.density(fpos, fvel, gas.mass, np.arange(gas.n, dtype=np.int64), dens)
        if a != 1.0:
            dens["h"] /= a
            dens["rho"] *= a**3
        self._check_support(gas, np.arange(gas.n), dens["h"])
        return {"h": dens["h"], "rho": dens["rho"]}

    # -- thermodynamics ------------------------------------------------------------------------------------
    def physical_internal_energy(self, gas, idx, a=1.0, values=None):
        g = self.gamma
        src = gas.data if values is None else values
        rho = src["rho"][idx] / a**3
        return src["entropy"][idx] * rho ** (g - 1.0) / (g - 1.0)

    def set_physical_internal_energy(self, gas, idx, u, a=1.0):
        g = self.gamma
        gas.entropy[idx] = (g - 1.0) * np.asarray(u) / (gas.rho[idx] / a**3) ** (g - 1.0)

    def add_physical_internal_energy(self, gas, idx, du, a=1.0):
        g = self.gamma
        gas.entropy[idx] += (g - 1.0) * np.asarray(du) / (gas.rho[idx] / a**3) ** (g - 1.0)

    def sound_speed(self, gas, idx, a=1.0):
        g = self.gamma
        return np.sqrt(g * gas.entropy[idx] * (gas.rho[idx] / a**3) ** (g - 1.0))

    def velocity_divergence(self, gas, idx, a=1.0):
        return gas.div_v[idx]  # computed in the physical frame from peculiar velocities (density loop)

    def set_mass_and_internal_energy(self, gas, idx, mass, u, a=1.0):
        """New masses and physical u of particles ``idx``.  A = (gamma - 1) u / rho^(gamma - 1) depends on the
        density, which the new mass changes (its own kernel term, and its neighbours'), so u is held
        (``u_hold``) and A set from it again with the particle's next density estimate; until then A is set
        from the current density."""
        gas.mass[idx] = mass
        self.set_physical_internal_energy(gas, idx, u, a)
        gas.u_hold[idx] = u

    def hold_internal_energy(self, gas, idx, a=1.0):
        idx = np.asarray(idx, dtype=np.int64)
        free = idx[~np.isfinite(gas.u_hold[idx])]
        gas.u_hold[free] = self.physical_internal_energy(gas, free, a)

    def _impose_held_energy(self, gas, active, entropy_pred, a) -> None:
        """A from the held u and the new density for active particles after a mass change (the half-step A is
        shifted with the predicted one, so the kicks go on from it).

        The shifted half-step value is target - (the first half kick's increment), and the second half kick adds
        the new rate's: A(t_end) = target + (rate_new - rate_old) dt / 2.  After a feedback event the old rate
        is that of the particle's pre-explosion state and the two can differ by more than the target (measured
        in the disc galaxy: A(t_end) < 0 and NaN from the cooling), so the shifted value is kept at or above
        half the target: A(t_end) >= target / 2 for any new rate >= 0 (negative ones are clamped by the kick)."""
        hold = gas.u_hold[active]
        now = np.isfinite(hold)
        if not now.any():
            return
        sel = active[now]
        g = self.gamma
        target = (g - 1.0) * hold[now] / (gas.rho[sel] / a**3) ** (g - 1.0)
        gas.entropy[sel] = np.maximum(gas.entropy[sel] + (target - entropy_pred[sel]), 0.5 * target)
        entropy_pred[sel] = target
        gas.u_hold[sel] = np.nan

    def internal_energy_rate(self, gas, idx, a=1.0):
        """du/dt = rho^(gamma-1) / (gamma-1) dA/dt - (P / rho) div v (physical; div v peculiar)."""
        g = self.gamma
        rho = gas.rho[idx] / a**3
        A = gas.entropy[idx]
        return rho ** (g - 1.0) / (g - 1.0) * gas.dentropy_dt[idx] - A * rho ** (g - 1.0) * gas.div_v[idx]

    def thermal_energy(self, gas, a=1.0) -> float:
        g = self.gamma
        rho = gas.rho / a**3
        return float(np.sum(gas.mass * gas.entropy * rho ** (g - 1.0))) / (g - 1.0)

    def expansion_work_coefficient(self) -> float:
        return 3.0 * (self.gamma - 1.0)

    def physical_acceleration(self, acc_hydro, a):
        return acc_hydro * a ** (2.0 - 3.0 * self.gamma)

    def snapshot_units(self):
        g = self.gamma
        return {"entropy": (3 * g - 1, 1 - g, -2, 0)}

    def snapshot_outputs(self, gas, state, a):
        """u = A (rho / a^3)^(gamma-1) / (gamma-1) and P = A (rho / a^3)^gamma, both physical."""
        g = self.gamma
        rho = state["rho"]
        rho_phys = rho / a**3 if a != 1.0 else rho
        entropy = state["entropy"]
        return {
            "InternalEnergy": SnapshotDataset(
                entropy * rho_phys ** (g - 1.0) / (g - 1.0), (2, 0, -2, 0), 0.0,
                "Specific internal energy u = A rho_phys^(gamma-1)/(gamma-1), physical (rho_phys = Density / a^3)"),
            "Pressure": SnapshotDataset(
                entropy * rho_phys**g, (-1, 1, -2, 0), 0.0,
                "Pressure P = A rho_phys^gamma, physical (rho_phys = Density / a^3)"),
        }

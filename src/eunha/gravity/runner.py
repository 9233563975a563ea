"""Gravity inside a run: self-gravity of all particle types plus external potentials.

Orchestration only: gathers the particles of every type into one array (gas, dm, stars order), calls the
engine :func:`eunha.gravity.treepm.evaluate` (tree for isolated runs, TreePM for periodic cubes; the options of
the run in one :class:`eunha.gravity.GravityOptions`) for the active particles, adds the external terms, and
scatters the accelerations back.  At full sync points it also returns the potential energy ``E_pot = 1/2 sum m phi_self + sum m phi_ext``.
"""

from __future__ import annotations

import numpy as np

from ..constants import gravitational_constant
from ..parallel import threads_for
from . import external_accelerations, external_potential
from .treepm import GravityOptions, evaluate

__all__ = ["GravitySolver"]


class GravitySolver:
    """Self-gravity and external potentials for :class:`eunha.simulation.Simulation`.

    Parameters
    ----------
    params : the run's parameters (``Gravity`` section, ``Units`` for G).
    box : (3,) box lengths for periodic runs, None for isolated ones.
    """

    def __init__(self, params, box):
        g = params.Gravity
        self.enabled = g.enabled
        self.G = gravitational_constant(params)
        self.softening = g.softening
        self.softening_comoving = g.softening
        self.softening_max_physical = g.softening_max_physical if params.Cosmology.enabled else None
        self.theta = g.theta
        self.criterion = g.criterion
        self.pm_grid = g.pm_grid
        self.r_s_cells = g.pm_smoothing_cells
        self.r_cut_rs = g.pm_cutoff
        self.long_range_step = g.long_range_step
        self.box_size = None if box is None else float(box[0])
        #: the solver options of every call of the run
        self.options = GravityOptions(theta=self.theta, pm_grid=self.pm_grid, G=self.G, criterion=self.criterion,
                                      r_s_cells=self.r_s_cells, r_cut_rs=self.r_cut_rs)
        self.external = [
            {"type": e.type, "mass": e.mass, "scale_length": e.scale_length, "center": tuple(e.centre)}
            for e in g.external
        ]

    @property
    def split_long_range(self) -> bool:
        """TreePM whose long-range (PM) part gets its own step (``Gravity.long_range_step``)."""
        return self.enabled and self.box_size is not None and self.long_range_step

    def update(self, particles: dict, active: dict, a: float, want_potential: bool, pm_sync: bool,
               old_acc: dict | None = None) -> float:
        """The gravity of one step: accelerations of the active particles into ``acc`` (with a long-range step:
        the short-range part, and at its ends the long-range part of every particle into ``acc_pm``); returns
        E_pot (physical: the comoving potential energy / a) when ``want_potential``, else NaN.

        In cosmological runs with ``Gravity.softening_max_physical`` the comoving softening is capped so that
        the physical one a eps never exceeds it.  ``old_acc`` (per kind, rows of ``active``): the particles'
        previous accelerations for the relative opening criterion (None: the solver makes a geometric first pass,
        i.e. walks the tree twice)."""
        eps_max = self.softening_max_physical
        if eps_max is not None:
            self.softening = min(self.softening_comoving, eps_max / a)
        if self.split_long_range:
            epot = self.accelerate(particles, active, want_potential, components="short", old_acc=old_acc)
            if pm_sync:
                for ps in particles.values():
                    ps.acc_pm[:] = 0.0
                every = {k: np.arange(ps.n, dtype=np.int64) for k, ps in particles.items()}
                epot += self.accelerate(particles, every, want_potential, components="long", field="acc_pm")
        else:
            epot = self.accelerate(particles, active, want_potential, old_acc=old_acc)
        return epot / a

    def accelerate(self, particles: dict, active: dict, want_potential: bool, components: str = "all",
                   field: str = "acc", old_acc: dict | None = None) -> float:
        """Add g to ``field`` of the active particles of every type; E_pot when ``want_potential``.

        ``components``: "all"; or for TreePM "short" (tree part and external terms) or "long" (PM part only),
        see :func:`eunha.gravity.treepm.evaluate`.
        """
        kinds = list(particles)
        offsets = np.cumsum([0] + [particles[k].n for k in kinds])
        n_act = sum(active[k].size for k in kinds)
        if n_act == 0:
            return np.nan
        pos = np.concatenate([particles[k].pos for k in kinds])
        mass = np.concatenate([particles[k].mass for k in kinds])
        targets = np.concatenate([active[k] + offsets[i] for i, k in enumerate(kinds)])
        acc = np.zeros((targets.size, 3))
        epot = 0.0
        if self.enabled:
            # the walk costs ~ n_targets log N, the tree build ~ N: small steps run on one thread
            with threads_for(max(targets.size * 50, pos.shape[0] if targets.size > 100 else 0)):
                a_old = (None if old_acc is None or components == "long" else
                         np.concatenate([np.asarray(old_acc[k]).reshape(-1, 3) for k in kinds]))
                a, phi = evaluate(pos, mass, self.softening, box_size=self.box_size, active=targets, want_acc=True,
                                  want_pot=want_potential, components=components, options=self.options,
                                  old_accelerations=a_old)
            if want_potential:
                epot += 0.5 * float(np.sum(mass[targets] * phi))
            acc += a
        if self.external and components != "long":
            acc += external_accelerations(pos[targets], self.external, self.G)
            if want_potential:
                epot += float(np.sum(mass[targets] * external_potential(pos[targets], self.external, self.G)))
        for i, k in enumerate(kinds):
            sel = slice(sum(active[kk].size for kk in kinds[:i]), sum(active[kk].size for kk in kinds[: i + 1]))
            particles[k].data[field][active[k]] += acc[sel]
        return epot if want_potential else np.nan

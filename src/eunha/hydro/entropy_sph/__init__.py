"""Entropy-conserving SPH (Springel & Hernquist 2002; GADGET-2 form), the paper's hydro scheme.

Public functions (thin Python wrappers over numba kernels; all take arrays and scalars only):

- :func:`sph_density` -- density, grad-h factor (paper eq. 19), div v and |curl v| (density.py)
- :func:`sph_forces` -- pressure force with grad-h terms (eq. 18), Monaghan (1997) viscosity with
  an optional Balsara factor (eqs. 20-24), viscous entropy rate, signal velocity (eq. 28)
  (forces.py)
- :func:`balsara_switch`, :func:`pressure`, :func:`sound_speed` -- vectorised helpers

Smoothing length ``h`` is the kernel support radius (GADGET convention); kernels live in
:mod:`eunha.hydro.kernels`.  Nothing is compiled at import (numba compiles on first call, cached).
"""

from eunha.hydro.entropy_sph.density import sph_density
from eunha.hydro.entropy_sph.forces import balsara_switch, pressure, sound_speed, sph_forces

__all__ = ["sph_density", "sph_forces", "balsara_switch", "pressure", "sound_speed"]

"""SPH smoothing kernels in 1, 2 and 3 dimensions (support-radius convention).

Convention (GADGET's): the smoothing length ``h`` is the kernel SUPPORT RADIUS, so
``W(r, h) = 0`` for ``r >= h``.  With ``q = r / h`` every kernel is written as

    W(r, h) = sigma_d / h**d * F_d(q)

where ``d`` is the number of dimensions and ``sigma_d`` makes ``int W dV = 1``.

Kernels
-------
Cubic spline (Monaghan 1992; the kernel of the paper, sect. 3.2), in the support-radius form::

    F(q) = 1 - 6 q^2 + 6 q^3        0   <= q < 1/2
         = 2 (1 - q)^3              1/2 <= q < 1
         = 0                        q >= 1
    sigma_1 = 4/3,  sigma_2 = 40/(7 pi),  sigma_3 = 8/pi

Wendland C2 (Wendland 1995; Dehnen & Aly 2012), support-radius form::

    d = 2, 3:  F(q) = (1 - q)^4 (1 + 4 q),   sigma_2 = 7/pi,  sigma_3 = 21/(2 pi)
    d = 1:     F(q) = (1 - q)^3 (1 + 3 q),   sigma_1 = 5/4

Derivatives: ``dW/dr = sigma_d / h**(d+1) * F'(q)`` and, from the scaling form,
``dW/dh = -(d W + r dW/dr) / h`` (used for the grad-h term, paper eq. 19).

Units: ``r`` and ``h`` in any length unit L; ``W`` in L^-d, ``dW/dr`` and ``dW/dh`` in L^-(d+1).

Also here: the periodic minimum-image helpers used by the SPH loops.

All functions are scalar ``@njit(cache=True)`` functions meant to be called from other numba
kernels (they also work from Python, one value at a time).
"""

from __future__ import annotations

import math

from numba import njit

__all__ = [
    "CUBIC_SPLINE",
    "WENDLAND_C2",
    "KERNEL_IDS",
    "kernel_id",
    "kernel_norm",
    "kernel_shape",
    "kernel_shape_dq",
    "kernel_w",
    "kernel_dwdr",
    "kernel_dwdh",
    "wendland_c2_w",
    "wendland_c2_dwdr",
    "wendland_c2_dwdh",
    "kernel_w_any",
    "kernel_dwdr_any",
    "kernel_dwdh_any",
    "min_image",
    "pair_separation",
]

#: Integer id of the cubic spline kernel (the paper's kernel; default everywhere).
CUBIC_SPLINE = 0
#: Integer id of the Wendland C2 kernel.
WENDLAND_C2 = 1
#: Kernel names accepted by :func:`kernel_id` (and by the SPH loop wrappers' ``kernel=``).
KERNEL_IDS = {"cubic_spline": CUBIC_SPLINE, "wendland_c2": WENDLAND_C2}


def kernel_id(name: str | int) -> int:
    """Integer kernel id from a name in :data:`KERNEL_IDS` (an int is checked, passed through)."""
    if isinstance(name, (int,)) and not isinstance(name, bool):
        if name not in KERNEL_IDS.values():
            raise ValueError(f"unknown kernel id {name}; known: {sorted(KERNEL_IDS.values())}")
        return int(name)
    try:
        return KERNEL_IDS[str(name).lower()]
    except KeyError:
        raise ValueError(f"unknown kernel {name!r}; known: {sorted(KERNEL_IDS)}") from None


# --------------------------------------------------------------------------------------------
# dimensionless pieces
# --------------------------------------------------------------------------------------------
@njit(cache=True)
def kernel_norm(ndim, kid=0):
    """Normalisation ``sigma_d`` of kernel ``kid`` in ``ndim`` dimensions (support-radius form).

    Parameters
    ----------
    ndim : int
        1, 2 or 3.
    kid : int
        :data:`CUBIC_SPLINE` (0) or :data:`WENDLAND_C2` (1).

    Returns
    -------
    float
        ``sigma_d`` such that ``int sigma_d / h^d F(r/h) dV = 1``; NaN for an unknown combination.
    """
    if kid == 0:
        if ndim == 3:
            return 8.0 / math.pi
        if ndim == 2:
            return 40.0 / (7.0 * math.pi)
        if ndim == 1:
            return 4.0 / 3.0
    elif kid == 1:
        if ndim == 3:
            return 21.0 / (2.0 * math.pi)
        if ndim == 2:
            return 7.0 / math.pi
        if ndim == 1:
            return 5.0 / 4.0
    return math.nan


@njit(cache=True)
def kernel_shape(q, ndim, kid=0):
    """Dimensionless kernel shape ``F_d(q)`` (``W = sigma_d h^-d F_d(q)``), 0 for ``q >= 1``."""
    if q >= 1.0:
        return 0.0
    if kid == 0:
        if q < 0.5:
            return 1.0 - 6.0 * q * q + 6.0 * q * q * q
        u = 1.0 - q
        return 2.0 * u * u * u
    u = 1.0 - q
    if ndim == 1:
        return u * u * u * (1.0 + 3.0 * q)
    u2 = u * u
    return u2 * u2 * (1.0 + 4.0 * q)


@njit(cache=True)
def kernel_shape_dq(q, ndim, kid=0):
    """Derivative ``dF_d/dq`` of :func:`kernel_shape`; 0 for ``q >= 1`` (both kernels are C1)."""
    if q >= 1.0:
        return 0.0
    if kid == 0:
        if q < 0.5:
            return q * (18.0 * q - 12.0)
        u = 1.0 - q
        return -6.0 * u * u
    u = 1.0 - q
    if ndim == 1:
        return -12.0 * q * u * u
    return -20.0 * q * u * u * u


@njit(cache=True)
def _hinv_pow(h, ndim):
    """``h**-ndim`` by multiplication (ndim in 1..3)."""
    hi = 1.0 / h
    if ndim == 1:
        return hi
    if ndim == 2:
        return hi * hi
    return hi * hi * hi


# --------------------------------------------------------------------------------------------
# any kernel, selected by id
# --------------------------------------------------------------------------------------------
@njit(cache=True)
def kernel_w_any(r, h, ndim, kid):
    """Kernel value ``W(r, h)`` [L^-ndim] of kernel ``kid``; ``h`` is the support radius."""
    q = r / h
    if q >= 1.0:
        return 0.0
    return kernel_norm(ndim, kid) * _hinv_pow(h, ndim) * kernel_shape(q, ndim, kid)


@njit(cache=True)
def kernel_dwdr_any(r, h, ndim, kid):
    """Radial derivative ``dW/dr`` [L^-(ndim+1)] of kernel ``kid`` (<= 0; 0 at r = 0 and r >= h)."""
    q = r / h
    if q >= 1.0:
        return 0.0
    return kernel_norm(ndim, kid) * _hinv_pow(h, ndim) / h * kernel_shape_dq(q, ndim, kid)


@njit(cache=True)
def kernel_dwdh_any(r, h, ndim, kid):
    """``dW/dh`` at fixed ``r`` [L^-(ndim+1)] of kernel ``kid``: ``-(ndim W + r dW/dr) / h``."""
    q = r / h
    if q >= 1.0:
        return 0.0
    norm = kernel_norm(ndim, kid) * _hinv_pow(h, ndim) / h
    return -norm * (ndim * kernel_shape(q, ndim, kid) + q * kernel_shape_dq(q, ndim, kid))


# --------------------------------------------------------------------------------------------
# the cubic spline (fixed public names)
# --------------------------------------------------------------------------------------------
@njit(cache=True)
def kernel_w(r, h, ndim):
    """Cubic-spline kernel ``W(r, h)`` (Monaghan 1992, support radius ``h``).

    Parameters
    ----------
    r : float
        Distance, >= 0 [L].
    h : float
        Smoothing length = support radius, > 0 [L].
    ndim : int
        Number of dimensions, 1, 2 or 3.

    Returns
    -------
    float
        ``sigma_d / h^d F(r/h)`` [L^-ndim]; 0 for ``r >= h``.
    """
    return kernel_w_any(r, h, ndim, 0)


@njit(cache=True)
def kernel_dwdr(r, h, ndim):
    """Cubic-spline ``dW/dr`` at fixed ``h`` [L^-(ndim+1)]; see :func:`kernel_w`."""
    return kernel_dwdr_any(r, h, ndim, 0)


@njit(cache=True)
def kernel_dwdh(r, h, ndim):
    """Cubic-spline ``dW/dh`` at fixed ``r`` [L^-(ndim+1)] = ``-(ndim W + r dW/dr) / h``."""
    return kernel_dwdh_any(r, h, ndim, 0)


# --------------------------------------------------------------------------------------------
# Wendland C2
# --------------------------------------------------------------------------------------------
@njit(cache=True)
def wendland_c2_w(r, h, ndim):
    """Wendland C2 kernel ``W(r, h)`` [L^-ndim] (support radius ``h``; 1D uses the 1D C2 form)."""
    return kernel_w_any(r, h, ndim, 1)


@njit(cache=True)
def wendland_c2_dwdr(r, h, ndim):
    """Wendland C2 ``dW/dr`` at fixed ``h`` [L^-(ndim+1)]."""
    return kernel_dwdr_any(r, h, ndim, 1)


@njit(cache=True)
def wendland_c2_dwdh(r, h, ndim):
    """Wendland C2 ``dW/dh`` at fixed ``r`` [L^-(ndim+1)]."""
    return kernel_dwdh_any(r, h, ndim, 1)


# --------------------------------------------------------------------------------------------
# periodic geometry
# --------------------------------------------------------------------------------------------
@njit(cache=True)
def _rint(x):
    """Round half away from zero (an odd function, unlike floor(x + 0.5))."""
    if x >= 0.0:
        return math.floor(x + 0.5)
    return -math.floor(-x + 0.5)


@njit(cache=True)
def min_image(dx, box_a, periodic):
    """Minimum-image separation along one axis.

    Parameters
    ----------
    dx : float
        Coordinate difference ``x_i - x_j`` along the axis.
    box_a : float
        Box length along the axis; ``<= 0`` means "not periodic along this axis" (e.g. the unused
        axes of 1D/2D runs).
    periodic : bool
        Apply the wrap at all.

    Returns
    -------
    float
        ``dx`` if ``|dx| <= box_a/2``, else ``dx - box_a * round(dx / box_a)`` (round half away
        from zero); in ``[-box_a/2, box_a/2]`` for any ``dx``.  The map is exactly odd
        (``min_image(-dx) == -min_image(dx)`` bitwise), which the pair loops rely on for momentum
        conservation to round-off.
    """
    # the division is only paid for pairs that actually cross the box (|dx| > L/2)
    if periodic and box_a > 0.0 and abs(dx) > 0.5 * box_a:
        return dx - box_a * _rint(dx / box_a)
    return dx


@njit(cache=True)
def pair_separation(pos, i, j, box, periodic):
    """Separation vector ``x_i - x_j`` (minimum image) and its length.

    Parameters
    ----------
    pos : ndarray, (N, 3) float64
        Positions; unused axes of 1D/2D runs are zero.
    i, j : int
        Particle indices.
    box : ndarray, (3,) float64
        Box lengths (ignored unless ``periodic``; an axis with ``box <= 0`` is never wrapped).
    periodic : bool
        Use periodic minimum images.

    Returns
    -------
    dx, dy, dz, r : float
        Components of ``x_i - x_j`` and ``r = |x_i - x_j|``; swapping ``i`` and ``j`` negates the
        components exactly and leaves ``r`` bitwise unchanged.
    """
    dx = min_image(pos[i, 0] - pos[j, 0], box[0], periodic)
    dy = min_image(pos[i, 1] - pos[j, 1], box[1], periodic)
    dz = min_image(pos[i, 2] - pos[j, 2], box[2], periodic)
    return dx, dy, dz, math.sqrt(dx * dx + dy * dy + dz * dz)

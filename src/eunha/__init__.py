"""EUNHA: Evolution of the Universe simulated with N-body and Hydrodynamic Algorithms.

A cosmological TreePM + entropy-conserving SPH code (Python, numba).
Nothing happens at import beyond defining names.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]

"""Tie keys: float comparisons that a last-bit difference between CPUs cannot flip.

Two machines can compute the same cost one unit in the last place apart (another BLAS
kernel, another SIMD width, a fused multiply-add). A discrete choice made by comparing
such floats exactly (an A* tie, a nearest node, an arg-min) can then differ between the
machines, and so can every path that follows from it. attgym decides discrete things on
*tie keys* instead (docs/design.md §6.4):

* :func:`tie_round` rounds a float to :data:`TIE_BITS` significant bits (a relative
  quantum of about 5e-10). Rounding is exact arithmetic (``frexp``, ``ldexp``,
  round-half-even), so the key of a given float is the same on every machine, and two
  floats a few ulps apart get the same key unless a rounding boundary lies between them
  (probability about ``ulps * 2**-21``).
* Equal keys are ties, and ties are broken by integer keys (node indices, slot numbers),
  never by the floats themselves.

Pure functions of floats and arrays; no RL framework.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["TIE_BITS", "TIE_RTOL", "tie_round", "tie_round_array", "within_rtol_of_min"]

#: Significant bits kept by :func:`tie_round`.
TIE_BITS = 31

#: Relative tolerance of "equal" for arg-min style choices (:func:`within_rtol_of_min`).
TIE_RTOL = 1e-9


def tie_round(x: float) -> float:
    """Round ``x`` to :data:`TIE_BITS` significant bits (exact arithmetic, any CPU).

    Parameters
    ----------
    x : float
        A finite float (``inf`` is returned unchanged).

    Returns
    -------
    float
        The nearest float with at most ``TIE_BITS`` significant bits (ties to even);
        monotone non-decreasing in ``x``.
    """
    if x == 0.0 or not math.isfinite(x):
        return x
    m, e = math.frexp(x)
    return math.ldexp(round(math.ldexp(m, TIE_BITS)), e - TIE_BITS)


def tie_round_array(x: ArrayLike) -> NDArray[np.float64]:
    """Vectorised :func:`tie_round` (elementwise, exact: ``frexp``, ``rint``, ``ldexp``).

    Parameters
    ----------
    x : array_like of float

    Returns
    -------
    ndarray of float64, the shape of ``x``
    """
    a = np.asarray(x, dtype=np.float64)
    m, e = np.frexp(a)
    out = np.ldexp(np.rint(np.ldexp(m, TIE_BITS)), e - TIE_BITS)
    return np.where(np.isfinite(a), out, a)


def within_rtol_of_min(x: ArrayLike, rtol: float = TIE_RTOL) -> NDArray[np.bool_]:
    """Which entries are within a relative ``rtol`` of the least: the tied arg-mins.

    ``x_i <= min(x) + rtol * max(|min(x)|, spread)`` with ``spread = max(x) - min(x)``,
    so values that differ only in their last bits are all marked, on every machine.

    Parameters
    ----------
    x : array_like of float, shape (n,), n >= 1
    rtol : float

    Returns
    -------
    ndarray of bool, shape (n,)
    """
    a = np.asarray(x, dtype=np.float64)
    lo = float(a.min())
    scale = max(abs(lo), float(a.max()) - lo)
    return np.asarray(a <= lo + rtol * scale)

"""Conical keep-out / keep-in tests over many attitudes (docs/design.md §3, paper section 2.2).

Pure functions of NumPy arrays. Attitudes ``sigma_BN`` have shape ``(..., 3)`` (any MRP
set, shadow sets included: the tests depend on the attitude only); body-frame boresights
``boresights_B`` have shape ``(M, 3)``, the inertial direction ``direction_N`` shape
``(3,)``; all direction vectors must be unit vectors (the public classes in
:mod:`attgym.model.constraints` normalise them). Angles in rad.

The cosine between a boresight and the inertial direction is that of
``[BN]^T b_B`` and ``d_N``, computed in the same order as Basilisk's
``constrainedAttitudeManeuver`` (``b_N = b_B^T [BN]``, then ``b_N . d_N``). The rules
(docs/design.md §3), inclusive at the cone edge exactly as Basilisk:

* keep-out ``(b_B, d_N, beta)`` is violated when ``([BN]^T b_B) . d_N >= cos(beta)``;
* keep-in ``({b_B}, d_N, beta)`` is satisfied when at least one boresight has
  ``([BN]^T b_B) . d_N >= cos(beta)``.

Signed angular margins (positive = compliant) are
``angle(b_N, d_N) - beta`` for a keep-out cone and ``beta - min_m angle(b_N,m, d_N)`` for
a keep-in cone. The boolean tests use the cosine rules, never the margins (``arccos``
loses the inclusive edge to rounding).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from attgym.core.mrp import mrp_to_dcm

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def _dcm(sigma_BN: ArrayLike | None, C_BN: ArrayLike | None) -> FloatArray:
    if C_BN is None:
        if sigma_BN is None:
            raise ValueError("give sigma_BN or its DCM C_BN")
        return mrp_to_dcm(sigma_BN)
    return np.asarray(C_BN, dtype=np.float64)


def boresight_cosines(
    sigma_BN: ArrayLike | None,
    boresights_B: ArrayLike,
    direction_N: ArrayLike,
    *,
    C_BN: ArrayLike | None = None,
) -> FloatArray:
    """Cosines between inertial boresights ``[BN]^T b_B`` and an inertial direction.

    Parameters
    ----------
    sigma_BN : array_like, shape (..., 3), or None
        Attitudes (MRP of B relative to N; any set). May be None when ``C_BN`` is given.
    boresights_B : array_like, shape (M, 3)
        Unit boresights in the body frame.
    direction_N : array_like, shape (3,)
        Unit direction of the object in the inertial frame.
    C_BN : array_like, shape (..., 3, 3), optional
        ``[BN]`` of ``sigma_BN`` if already computed (to share one DCM among several
        constraints); ``sigma_BN`` is then ignored.

    Returns
    -------
    ndarray, shape (..., M)
        ``([BN]^T b_m) . d_N``, in ``[-1, 1]`` up to rounding.
    """
    C = _dcm(sigma_BN, C_BN)
    b = np.asarray(boresights_B, dtype=np.float64)
    d = np.asarray(direction_N, dtype=np.float64)
    # b_N[..., m, i] = sum_j C[..., j, i] b[m, j], summed in the order j = 0, 1, 2.
    Cm = C[..., None, :, :]
    b_N = (
        Cm[..., 0, :] * b[:, 0, None]
        + Cm[..., 1, :] * b[:, 1, None]
        + Cm[..., 2, :] * b[:, 2, None]
    )
    return b_N[..., 0] * d[0] + b_N[..., 1] * d[1] + b_N[..., 2] * d[2]


def cone_angles(cosines: ArrayLike) -> FloatArray:
    """Angles of cosines, clipped to ``[-1, 1]`` first so rounding never gives NaN.

    Parameters
    ----------
    cosines : array_like, shape (...)

    Returns
    -------
    ndarray, shape (...)
        ``arccos(clip(cosines, -1, 1))`` in ``[0, pi]``, rad.
    """
    return np.arccos(np.clip(np.asarray(cosines, dtype=np.float64), -1.0, 1.0))


def keep_out_violated(
    sigma_BN: ArrayLike | None,
    boresight_B: ArrayLike,
    direction_N: ArrayLike,
    half_angle: float,
    *,
    C_BN: ArrayLike | None = None,
) -> BoolArray:
    """Keep-out test: ``([BN]^T b_B) . d_N >= cos(beta)`` (docs/design.md §3).

    Parameters
    ----------
    sigma_BN : array_like, shape (..., 3), or None
        Attitudes (any MRP set); may be None when ``C_BN`` is given.
    boresight_B : array_like, shape (3,)
        Unit boresight in B.
    direction_N : array_like, shape (3,)
        Unit direction of the object in N.
    half_angle : float
        Cone half-angle ``beta``, rad.
    C_BN : array_like, shape (..., 3, 3), optional
        Precomputed ``[BN]`` of ``sigma_BN``.

    Returns
    -------
    ndarray of bool, shape (...)
        True where the boresight is inside the cone or on its edge (violated).
    """
    b = np.asarray(boresight_B, dtype=np.float64).reshape(1, 3)
    c = boresight_cosines(sigma_BN, b, direction_N, C_BN=C_BN)[..., 0]
    return np.asarray(c >= math.cos(half_angle))  # libm, not numpy's SIMD: same bits everywhere


def keep_in_satisfied(
    sigma_BN: ArrayLike | None,
    boresights_B: ArrayLike,
    direction_N: ArrayLike,
    half_angle: float,
    *,
    C_BN: ArrayLike | None = None,
) -> BoolArray:
    """Keep-in test: some boresight has ``([BN]^T b_B) . d_N >= cos(beta)`` (docs/design.md §3).

    Parameters
    ----------
    sigma_BN : array_like, shape (..., 3), or None
        Attitudes (any MRP set); may be None when ``C_BN`` is given.
    boresights_B : array_like, shape (M, 3)
        Unit boresights in B.
    direction_N : array_like, shape (3,)
        Unit direction of the object in N.
    half_angle : float
        Cone half-angle ``beta``, rad.
    C_BN : array_like, shape (..., 3, 3), optional
        Precomputed ``[BN]`` of ``sigma_BN``.

    Returns
    -------
    ndarray of bool, shape (...)
        True where at least one boresight is inside the cone or on its edge.
    """
    c = boresight_cosines(sigma_BN, boresights_B, direction_N, C_BN=C_BN)
    return np.asarray(np.any(c >= math.cos(half_angle), axis=-1))


def keep_out_margin(
    sigma_BN: ArrayLike | None,
    boresight_B: ArrayLike,
    direction_N: ArrayLike,
    half_angle: float,
    *,
    C_BN: ArrayLike | None = None,
) -> FloatArray:
    """Signed keep-out margin ``angle(b_N, d_N) - beta`` (positive = compliant).

    Parameters
    ----------
    sigma_BN : array_like, shape (..., 3), or None
        Attitudes (any MRP set); may be None when ``C_BN`` is given.
    boresight_B : array_like, shape (3,)
        Unit boresight in B.
    direction_N : array_like, shape (3,)
        Unit direction of the object in N.
    half_angle : float
        Cone half-angle ``beta``, rad.
    C_BN : array_like, shape (..., 3, 3), optional
        Precomputed ``[BN]`` of ``sigma_BN``.

    Returns
    -------
    ndarray, shape (...)
        Margin in rad, in ``[-beta, pi - beta]``.
    """
    b = np.asarray(boresight_B, dtype=np.float64).reshape(1, 3)
    c = boresight_cosines(sigma_BN, b, direction_N, C_BN=C_BN)[..., 0]
    return cone_angles(c) - half_angle


def keep_in_margin(
    sigma_BN: ArrayLike | None,
    boresights_B: ArrayLike,
    direction_N: ArrayLike,
    half_angle: float,
    *,
    C_BN: ArrayLike | None = None,
) -> FloatArray:
    """Signed keep-in margin ``beta - min_m angle(b_N,m, d_N)`` (positive = compliant).

    Parameters
    ----------
    sigma_BN : array_like, shape (..., 3), or None
        Attitudes (any MRP set); may be None when ``C_BN`` is given.
    boresights_B : array_like, shape (M, 3)
        Unit boresights in B.
    direction_N : array_like, shape (3,)
        Unit direction of the object in N.
    half_angle : float
        Cone half-angle ``beta``, rad.
    C_BN : array_like, shape (..., 3, 3), optional
        Precomputed ``[BN]`` of ``sigma_BN``.

    Returns
    -------
    ndarray, shape (...)
        Margin in rad, in ``[beta - pi, beta]``.
    """
    c = boresight_cosines(sigma_BN, boresights_B, direction_N, C_BN=C_BN)
    return half_angle - cone_angles(np.max(c, axis=-1))

"""Modified Rodrigues Parameters: conversions and kinematics (paper eqs. 1-9).

Pure functions of NumPy arrays, vectorised over any leading axes: a single MRP has
shape ``(3,)``, a batch ``(..., 3)``; matrices are ``(..., 3, 3)``. Angles in rad.

Beside their references are the compiled twins (numba) that the hot path calls:
:func:`mrp_dcm` of :func:`mrp_to_dcm`, :func:`_end_rate` of :func:`omega_to_sigma_dot`,
and :func:`mrp_dist` and :func:`pair_distances` of :func:`mrp_distance` (with the
inlined :func:`shadow_of` and :func:`dist_with_shadows` that the compiled grid build
shares). Their arrays are float64 and C-contiguous; they check no inputs.

Conventions (docs/design.md §2):

* ``sigma = e tan(Phi/4)`` (eq. 1); shadow set ``sigma^S = -sigma/|sigma|^2`` (eq. 2).
* ``[BN] = I + (8 [s~]^2 - 4 (1 - s^2) [s~]) / (1 + s^2)^2`` maps N-frame components
  to B-frame components.
* Quaternions are scalar first, ``(beta_0, beta_1, beta_2, beta_3)``, with
  ``sigma = beta_{1:3} / (1 + beta_0)``.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

#: Below this norm an MRP is treated as the origin (its shadow set is at infinity).
SHADOW_EPS = 1e-8

#: The compiled functions' threshold on ``|sigma|^2`` (``SHADOW_EPS**2`` rounds one ulp
#: above it).
_SHADOW_EPS2 = 1e-16


def _vec(x: ArrayLike) -> FloatArray:
    a = np.asarray(x, dtype=np.float64)
    if a.shape[-1:] != (3,):
        raise ValueError(f"expected an array of shape (..., 3), got shape {a.shape}")
    return a


def skew(v: ArrayLike) -> FloatArray:
    """Skew-symmetric cross-product matrix ``[v~]`` with ``[v~] w = v x w``.

    Parameters
    ----------
    v : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    v = _vec(v)
    out = np.zeros((*v.shape[:-1], 3, 3))
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    out[..., 0, 1] = -w
    out[..., 0, 2] = y
    out[..., 1, 0] = w
    out[..., 1, 2] = -x
    out[..., 2, 0] = -y
    out[..., 2, 1] = x
    return out


def mrp_to_dcm(sigma_BN: ArrayLike) -> FloatArray:
    """Direction cosine matrix ``[BN]`` of an MRP set (any set, shadow sets included).

    Parameters
    ----------
    sigma_BN : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``[BN] = I + (8 [s~]^2 - 4 (1 - s^2) [s~]) / (1 + s^2)^2``.
    """
    s = _vec(sigma_BN)
    s2 = np.sum(s * s, axis=-1)[..., None, None]
    S = skew(s)
    return np.eye(3) + (8.0 * (S @ S) - 4.0 * (1.0 - s2) * S) / (1.0 + s2) ** 2


@njit(cache=True)
def mrp_dcm(s: np.ndarray, C: np.ndarray, S: np.ndarray) -> None:  # pragma: no cover
    """[BN] of an MRP into C (3, 3); S is a (3, 3) work array."""
    ss = s[0] * s[0] + s[1] * s[1] + s[2] * s[2]
    den = (1.0 + ss) ** 2
    S[0, 0] = 0.0
    S[0, 1] = -s[2]
    S[0, 2] = s[1]
    S[1, 0] = s[2]
    S[1, 1] = 0.0
    S[1, 2] = -s[0]
    S[2, 0] = -s[1]
    S[2, 1] = s[0]
    S[2, 2] = 0.0
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for k in range(3):
                acc += S[i, k] * S[k, j]
            C[i, j] = (8.0 * acc - 4.0 * (1.0 - ss) * S[i, j]) / den
        C[i, i] += 1.0


def dcm_to_quat(C: ArrayLike) -> FloatArray:
    """Quaternion (scalar first, ``beta_0 >= 0``) of a DCM by Sheppard's method.

    Parameters
    ----------
    C : array_like, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (..., 4)
    """
    C = np.asarray(C, dtype=np.float64)
    if C.shape[-2:] != (3, 3):
        raise ValueError(f"expected an array of shape (..., 3, 3), got shape {C.shape}")
    tr = np.trace(C, axis1=-2, axis2=-1)
    b2 = np.stack(
        [
            (1.0 + tr) / 4.0,
            (1.0 + 2.0 * C[..., 0, 0] - tr) / 4.0,
            (1.0 + 2.0 * C[..., 1, 1] - tr) / 4.0,
            (1.0 + 2.0 * C[..., 2, 2] - tr) / 4.0,
        ],
        axis=-1,
    )
    i = np.argmax(b2, axis=-1)
    c01 = (C[..., 1, 2] - C[..., 2, 1]) / 4.0
    c02 = (C[..., 2, 0] - C[..., 0, 2]) / 4.0
    c03 = (C[..., 0, 1] - C[..., 1, 0]) / 4.0
    c12 = (C[..., 0, 1] + C[..., 1, 0]) / 4.0
    c13 = (C[..., 2, 0] + C[..., 0, 2]) / 4.0
    c23 = (C[..., 1, 2] + C[..., 2, 1]) / 4.0
    with np.errstate(divide="ignore", invalid="ignore"):
        rows = []
        for k in range(4):
            bk = np.sqrt(np.maximum(b2[..., k], 0.0))
            if k == 0:
                q = [bk, c01 / bk, c02 / bk, c03 / bk]
            elif k == 1:
                q = [c01 / bk, bk, c12 / bk, c13 / bk]
            elif k == 2:
                q = [c02 / bk, c12 / bk, bk, c23 / bk]
            else:
                q = [c03 / bk, c13 / bk, c23 / bk, bk]
            rows.append(np.stack(q, axis=-1))
    cand = np.stack(rows, axis=-2)  # (..., 4 choices, 4)
    b = np.take_along_axis(cand, i[..., None, None], axis=-2)[..., 0, :]
    return b * np.where(b[..., :1] < 0.0, -1.0, 1.0)


def quat_to_mrp(beta: ArrayLike) -> FloatArray:
    """Short MRP set (``|sigma| <= 1``) of a quaternion.

    Parameters
    ----------
    beta : array_like, shape (..., 4)
        Scalar-first quaternion; normalised here.

    Returns
    -------
    ndarray, shape (..., 3)
    """
    b = np.asarray(beta, dtype=np.float64)
    if b.shape[-1:] != (4,):
        raise ValueError(f"expected an array of shape (..., 4), got shape {b.shape}")
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    b = b * np.where(b[..., :1] < 0.0, -1.0, 1.0)
    return b[..., 1:] / (1.0 + b[..., :1])


def mrp_to_quat(sigma_BN: ArrayLike) -> FloatArray:
    """Quaternion (scalar first, ``beta_0 >= 0``) of an MRP set.

    Parameters
    ----------
    sigma_BN : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 4)
    """
    s = _vec(sigma_BN)
    s2 = np.sum(s * s, axis=-1, keepdims=True)
    b = np.concatenate([(1.0 - s2) / (1.0 + s2), 2.0 * s / (1.0 + s2)], axis=-1)
    return b * np.where(b[..., :1] < 0.0, -1.0, 1.0)


def dcm_to_mrp(C: ArrayLike) -> FloatArray:
    """Short MRP set (``|sigma| <= 1``) of a DCM ``[BN]``.

    Parameters
    ----------
    C : array_like, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (..., 3)
    """
    return quat_to_mrp(dcm_to_quat(C))


def prv_to_mrp(e: ArrayLike, phi: ArrayLike) -> FloatArray:
    """MRP of a principal rotation (eq. 1): ``sigma = e tan(phi/4)``.

    Parameters
    ----------
    e : array_like, shape (..., 3)
        Principal axis (normalised here).
    phi : array_like, shape (...)
        Principal angle, rad.

    Returns
    -------
    ndarray, shape (..., 3)
    """
    e = _vec(e)
    n = np.linalg.norm(e, axis=-1, keepdims=True)
    if np.any(n == 0.0):
        raise ValueError("principal axis e must be non-zero")
    return e / n * np.tan(np.asarray(phi, dtype=np.float64) / 4.0)[..., None]


def mrp_to_prv(sigma_BN: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Principal axis and angle of an MRP (inverse of eq. 1).

    Parameters
    ----------
    sigma_BN : array_like, shape (..., 3)

    Returns
    -------
    e : ndarray, shape (..., 3)
        Unit axis; ``(1, 0, 0)`` for the identity.
    phi : ndarray, shape (...)
        Angle ``4 arctan|sigma|`` in ``[0, 2 pi)``, rad.
    """
    s = _vec(sigma_BN)
    n = np.linalg.norm(s, axis=-1)
    phi = 4.0 * np.arctan(n)
    safe = np.where(n > 0.0, n, 1.0)[..., None]
    e = np.where(n[..., None] > 0.0, s / safe, np.array([1.0, 0.0, 0.0]))
    return e, phi


def mrp_shadow(sigma_BN: ArrayLike) -> FloatArray:
    """Shadow set ``-sigma/|sigma|^2`` (eq. 2).

    Parameters
    ----------
    sigma_BN : array_like, shape (..., 3)
        Must not contain the origin (its shadow is at infinity).

    Returns
    -------
    ndarray, shape (..., 3)
    """
    s = _vec(sigma_BN)
    s2 = np.sum(s * s, axis=-1, keepdims=True)
    if np.any(s2 <= SHADOW_EPS**2):
        raise ValueError("the origin sigma = 0 has no finite shadow set")
    return -s / s2


def mrp_switch(sigma_BN: ArrayLike, threshold: float = 1.0) -> FloatArray:
    """Switch to the shadow set wherever ``|sigma| > threshold``.

    Parameters
    ----------
    sigma_BN : array_like, shape (..., 3)
    threshold : float
        Switching norm, ``>= 1``; the default gives the short set ``|sigma| <= 1``.

    Returns
    -------
    ndarray, shape (..., 3)
    """
    s = _vec(sigma_BN)
    s2 = np.sum(s * s, axis=-1, keepdims=True)
    return np.where(s2 > threshold**2, -s / np.where(s2 > 0.0, s2, 1.0), s)


def B_matrix(sigma: ArrayLike) -> FloatArray:
    """Kinematic matrix ``[B(sigma)] = (1 - s^2) I + 2 [s~] + 2 s s^T`` (eq. 5).

    Parameters
    ----------
    sigma : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    s = _vec(sigma)
    s2 = np.sum(s * s, axis=-1)[..., None, None]
    return (1.0 - s2) * np.eye(3) + 2.0 * skew(s) + 2.0 * s[..., :, None] * s[..., None, :]


def B_inverse(sigma: ArrayLike) -> FloatArray:
    """Inverse ``[B]^-1 = [B]^T / (1 + s^2)^2`` (eq. 6).

    Parameters
    ----------
    sigma : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    s = _vec(sigma)
    s2 = np.sum(s * s, axis=-1)[..., None, None]
    return np.swapaxes(B_matrix(s), -1, -2) / (1.0 + s2) ** 2


def B_dot(sigma: ArrayLike, sigma_dot: ArrayLike) -> FloatArray:
    """Rate of the kinematic matrix (eq. 9).

    ``[B'] = -2 (s . s') I + 2 [s'~] + 2 (s s'^T + s' s^T)``.

    Parameters
    ----------
    sigma, sigma_dot : array_like, shape (..., 3)
        MRP and its time derivative (1/s).

    Returns
    -------
    ndarray, shape (..., 3, 3), 1/s
    """
    s = _vec(sigma)
    sd = _vec(sigma_dot)
    dot = np.sum(s * sd, axis=-1)[..., None, None]
    outer = s[..., :, None] * sd[..., None, :]
    return -2.0 * dot * np.eye(3) + 2.0 * skew(sd) + 2.0 * (outer + np.swapaxes(outer, -1, -2))


def omega_to_sigma_dot(sigma: ArrayLike, omega_BN_B: ArrayLike) -> FloatArray:
    """MRP rate ``sigma' = (1/4) [B] omega`` (eq. 3).

    Parameters
    ----------
    sigma : array_like, shape (..., 3)
    omega_BN_B : array_like, shape (..., 3)
        Body rate in B, rad/s.

    Returns
    -------
    ndarray, shape (..., 3), 1/s
    """
    w = _vec(omega_BN_B)
    return 0.25 * np.einsum("...ij,...j->...i", B_matrix(sigma), w)


@njit(cache=True)
def _end_rate(s: np.ndarray, w: np.ndarray, sd: np.ndarray) -> None:  # pragma: no cover
    """Sigma' = (1/4) B(s) w (eq. 3) of the stored set s."""
    ss = s[0] * s[0] + s[1] * s[1] + s[2] * s[2]
    g = 1.0 - ss
    sw = s[0] * w[0] + s[1] * w[1] + s[2] * w[2]
    sd[0] = 0.25 * (g * w[0] + 2.0 * (s[1] * w[2] - s[2] * w[1]) + 2.0 * s[0] * sw)
    sd[1] = 0.25 * (g * w[1] + 2.0 * (s[2] * w[0] - s[0] * w[2]) + 2.0 * s[1] * sw)
    sd[2] = 0.25 * (g * w[2] + 2.0 * (s[0] * w[1] - s[1] * w[0]) + 2.0 * s[2] * sw)


def sigma_dot_to_omega(sigma: ArrayLike, sigma_dot: ArrayLike) -> FloatArray:
    """Body rate ``omega = 4 [B]^-1 sigma'`` (eq. 4).

    Parameters
    ----------
    sigma, sigma_dot : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3), rad/s
    """
    return 4.0 * np.einsum("...ij,...j->...i", B_inverse(sigma), _vec(sigma_dot))


def omega_dot_to_sigma_ddot(
    sigma: ArrayLike, omega_BN_B: ArrayLike, omega_dot_BN_B: ArrayLike
) -> FloatArray:
    """MRP acceleration ``sigma'' = (1/4)([B] omega' + [B'] omega)`` (eq. 7).

    Parameters
    ----------
    sigma : array_like, shape (..., 3)
    omega_BN_B : array_like, shape (..., 3)
        rad/s.
    omega_dot_BN_B : array_like, shape (..., 3)
        rad/s^2.

    Returns
    -------
    ndarray, shape (..., 3), 1/s^2
    """
    s = _vec(sigma)
    w = _vec(omega_BN_B)
    sd = omega_to_sigma_dot(s, w)
    return 0.25 * (
        np.einsum("...ij,...j->...i", B_matrix(s), _vec(omega_dot_BN_B))
        + np.einsum("...ij,...j->...i", B_dot(s, sd), w)
    )


def sigma_ddot_to_omega_dot(
    sigma: ArrayLike, sigma_dot: ArrayLike, sigma_ddot: ArrayLike
) -> FloatArray:
    """Body acceleration ``omega' = 4 [B]^-1 (sigma'' - [B'] [B]^-1 sigma')`` (eq. 8).

    Parameters
    ----------
    sigma, sigma_dot, sigma_ddot : array_like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3), rad/s^2
    """
    s = _vec(sigma)
    sd = _vec(sigma_dot)
    Binv = B_inverse(s)
    w4 = np.einsum("...ij,...j->...i", Binv, sd)
    inner = _vec(sigma_ddot) - np.einsum("...ij,...j->...i", B_dot(s, sd), w4)
    return 4.0 * np.einsum("...ij,...j->...i", Binv, inner)


def mrp_distance(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Shadow-aware distance between attitudes (docs/design.md §3).

    ``d(a, b) = min(|a-b|, |a-b^S|, |a^S-b|, |a^S-b^S|)``; a shadow term is skipped for
    an operand with ``|sigma| <= 1e-8``.

    Pairs of finite (k, 3) arrays (a path's steps) take the compiled loop
    :func:`mrp_distances_into`, which gives the NumPy formula's bits; other shapes
    broadcast through NumPy.

    Parameters
    ----------
    a, b : array_like, shape (..., 3)
        Broadcast against each other.

    Returns
    -------
    ndarray, shape (...)
    """
    a = _vec(a)
    b = _vec(b)
    if a.ndim == 2 and a.shape == b.shape and np.isfinite(a).all() and np.isfinite(b).all():
        out = np.empty(a.shape[0])
        mrp_distances_into(np.ascontiguousarray(a), np.ascontiguousarray(b), SHADOW_EPS**2, out)
        return out
    a2 = np.sum(a * a, axis=-1, keepdims=True)
    b2 = np.sum(b * b, axis=-1, keepdims=True)
    ta = a2 > SHADOW_EPS**2
    tb = b2 > SHADOW_EPS**2
    aS = np.where(ta, -a / np.where(ta, a2, 1.0), a)
    bS = np.where(tb, -b / np.where(tb, b2, 1.0), b)
    d = np.linalg.norm(a - b, axis=-1)
    d = np.minimum(d, np.linalg.norm(a - bS, axis=-1))
    d = np.minimum(d, np.linalg.norm(aS - b, axis=-1))
    return np.minimum(d, np.linalg.norm(aS - bS, axis=-1))


@njit(cache=True, inline="always")
def _sq3(x: float, y: float, z: float) -> float:  # pragma: no cover - compiled
    """``x*x + y*y + z*z``, summed left to right (as NumPy sums a last axis of 3)."""
    return x * x + y * y + z * z


@njit(cache=True, inline="always")
def shadow_of(
    x: float, y: float, z: float, eps2: float
) -> tuple[float, float, float, bool]:  # pragma: no cover - compiled
    """Shadow set ``-s/|s|^2`` of ``s = (x, y, z)`` and True (``s``, False if ``|s|^2 <= eps2``)."""
    n = _sq3(x, y, z)
    if n > eps2:
        return -x / n, -y / n, -z / n, True
    return x, y, z, False


@njit(cache=True, inline="always")
def dist_with_shadows(
    a0: float,
    a1: float,
    a2: float,
    sa0: float,
    sa1: float,
    sa2: float,
    ta: bool,
    b0: float,
    b1: float,
    b2: float,
    sb0: float,
    sb1: float,
    sb2: float,
    tb: bool,
) -> float:  # pragma: no cover - compiled
    """:func:`mrp_dist` of ``a`` and ``b`` from their :func:`shadow_of` (``ta``, ``tb``: exist)."""
    best = min(1e300, _sq3(a0 - b0, a1 - b1, a2 - b2))  # no NaN: min is the strict <
    if tb:
        best = min(best, _sq3(a0 - sb0, a1 - sb1, a2 - sb2))
    if ta:
        best = min(best, _sq3(sa0 - b0, sa1 - b1, sa2 - b2))
        if tb:
            best = min(best, _sq3(sa0 - sb0, sa1 - sb1, sa2 - sb2))
    return np.sqrt(best)


@njit(cache=True, fastmath=False)
def mrp_dist(
    a: np.ndarray, b: np.ndarray, eps2: float = _SHADOW_EPS2
) -> float:  # pragma: no cover - compiled
    """Shadow-aware MRP distance (docs/design.md §3); no shadow term for ``|sigma|^2 <= eps2``.

    The least of ``|a-b|^2, |a-b^S|^2, |a^S-b|^2, |a^S-b^S|^2`` (in that order, from
    ``1e300``), then its square root.
    """
    sa0, sa1, sa2, ta = shadow_of(a[0], a[1], a[2], eps2)
    sb0, sb1, sb2, tb = shadow_of(b[0], b[1], b[2], eps2)
    return dist_with_shadows(
        a[0], a[1], a[2], sa0, sa1, sa2, ta, b[0], b[1], b[2], sb0, sb1, sb2, tb
    )


@njit(cache=True)
def mrp_distances_into(
    a: np.ndarray, b: np.ndarray, eps2: float, out: np.ndarray
) -> None:  # pragma: no cover - compiled
    """``out[e] = d(a[e], b[e])`` by :func:`mrp_distance`'s NumPy formula, term by term.

    ``a``, ``b`` (k, 3) finite, ``out`` (k,). The shadow set of an operand with
    ``|sigma|^2 > eps2``, the norms ``sqrt(x^2 + y^2 + z^2)`` of the four differences
    (``a - b``, ``a - b^S``, ``a^S - b``, ``a^S - b^S``, an operand without a shadow set
    standing for itself) and their running minimum, in NumPy's order.
    """
    for e in range(a.shape[0]):
        a0, a1, a2 = a[e, 0], a[e, 1], a[e, 2]
        b0, b1, b2 = b[e, 0], b[e, 1], b[e, 2]
        sa0, sa1, sa2, _ = shadow_of(a0, a1, a2, eps2)
        sb0, sb1, sb2, _ = shadow_of(b0, b1, b2, eps2)
        d = np.sqrt(_sq3(a0 - b0, a1 - b1, a2 - b2))
        t = np.sqrt(_sq3(a0 - sb0, a1 - sb1, a2 - sb2))
        d = t if t < d else d
        t = np.sqrt(_sq3(sa0 - b0, sa1 - b1, sa2 - b2))
        d = t if t < d else d
        t = np.sqrt(_sq3(sa0 - sb0, sa1 - sb1, sa2 - sb2))
        out[e] = t if t < d else d


@njit(cache=True)
def pair_distances(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover
    """``out[e] = d(a[e], b[e])``, the shadow-aware distance of many pairs."""
    for e in range(a.shape[0]):
        out[e] = mrp_dist(a[e], b[e])

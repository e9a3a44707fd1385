"""Clamped degree-4 B-spline trajectories through MRP waypoints (paper eqs. 10-14).

This is the general, readable path built on :mod:`scipy.interpolate`; it is the
reference that the compiled hot path (:mod:`attgym.core.kernels`) is tested against.
All functions are pure functions of arrays. Times in s, MRPs dimensionless.

The construction follows docs/design.md §4 (the authors' convention, Basilisk's
``BSpline.cpp``):

1. :func:`store_waypoints` makes the waypoint sequence continuous in R^3 across the
   ``|sigma| = 1`` boundary by storing waypoints after a crossing as shadow sets.
2. :func:`waypoint_times` assigns the time tags (``"chord"`` or ``"rate"`` law).
3. :func:`interp_knots` / :func:`lsq_knots` build the clamped knot vector.
4. :func:`fit_control_points` solves the end-condition system (eq. 13) and the
   waypoint system (eq. 14), exactly (interpolation) or in the least-squares sense.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import BSpline

from attgym.core.mrp import SHADOW_EPS, mrp_distance

FloatArray = NDArray[np.float64]

#: Polynomial degree p of the trajectory (paper section 2.3).
DEGREE = 4

FitMode = Literal["interp", "lsq"]
TimeLaw = Literal["chord", "rate"]


def store_waypoints(sigma_BN: FloatArray) -> FloatArray:
    """Representation of each waypoint that makes the sequence continuous (docs/design.md §4).

    After a step with ``|sigma_{k+1} - sigma_k| > 1`` (a boundary crossing, measured on
    the given sets) the following waypoints are stored as shadow sets; a second crossing
    switches back. If, in shadow mode, the path reaches the origin (whose shadow set is
    at infinity), all earlier waypoints are flipped to their other set instead and
    shadow mode ends, as the authors' code does. The flip stops at an earlier visit of
    the origin: a walk that revisits the origin after a crossing has no continuous
    representation (graph searches never produce one; agents may), and no stored set
    may be infinite.

    Parameters
    ----------
    sigma_BN : ndarray, shape (q+1, 3)
        Waypoints as given by the grid (``|sigma| <= 1``).

    Returns
    -------
    ndarray, shape (q+1, 3)
        The stored waypoints (some possibly with ``|sigma| > 1``).
    """
    raw = np.asarray(sigma_BN, dtype=np.float64)
    out = raw.copy()
    shadow = False
    n_pts = raw.shape[0]
    for n in range(n_pts):
        s = raw[n]
        s2 = float(s @ s)
        if shadow:
            if s2 <= SHADOW_EPS**2:
                norms2 = np.sum(out[:n] * out[:n], axis=1)
                origins = np.flatnonzero(norms2 <= SHADOW_EPS**2)
                first = int(origins[-1]) + 1 if origins.size else 0
                prev = out[first:n]
                out[first:n] = -prev / np.sum(prev * prev, axis=1, keepdims=True)
                shadow = False
                out[n] = s
            else:
                out[n] = -s / s2
        else:
            out[n] = s
        if n + 1 < n_pts and np.linalg.norm(raw[n] - raw[n + 1]) > 1.0:
            shadow = not shadow
    return out


def waypoint_times(stored: FloatArray, omega_avg: float, law: TimeLaw = "chord") -> FloatArray:
    """Time tags of the waypoints (docs/design.md §4).

    Parameters
    ----------
    stored : ndarray, shape (q+1, 3)
        Stored (continuous) waypoints from :func:`store_waypoints`.
    omega_avg : float
        Mean body rate, rad/s.
    law : {"chord", "rate"}
        ``"chord"``: ``t_k = (4/omega_avg) sum_{m<k} d(sigma_m, sigma_{m+1})`` with the
        shadow-aware distance (the authors' law). ``"rate"``:
        ``dt_m = 4 d_m / ((1 + s_m^2) omega_avg)`` with ``d_m`` the step and ``s_m`` the
        norm of the segment's midpoint, both of the stored sets, so that the mean
        ``|omega|`` matches ``omega_avg`` (``|omega| = 4 |sigma'| / (1 + s^2)``).

    Returns
    -------
    ndarray, shape (q+1,)
        ``t_0 = 0 < t_1 < ... < t_q = T``, s.
    """
    if law == "chord":
        d = mrp_distance(stored[:-1], stored[1:])
        dt = 4.0 * d / omega_avg
    else:
        step = stored[1:] - stored[:-1]
        d = np.linalg.norm(step, axis=1)
        mid = 0.5 * (stored[1:] + stored[:-1])
        dt = 4.0 * d / ((1.0 + np.sum(mid * mid, axis=1)) * omega_avg)
    return np.concatenate([[0.0], np.cumsum(dt)])


def interp_knots(uk: FloatArray, p: int = DEGREE) -> FloatArray:
    """Knot vector for interpolation with both end derivatives (Piegl & Tiller 9.2.2).

    Clamped, with averaged interior knots ``U[p+1+j] = (1/p) sum_{i=j}^{j+p-1} u_i``
    (indices past ``q`` clamp to ``u_q = 1``), as in the authors' ``BSpline.cpp``.

    Parameters
    ----------
    uk : ndarray, shape (q+1,)
        Normalised waypoint parameters, ``0 = u_0 < ... < u_q = 1``.
    p : int
        Degree.

    Returns
    -------
    ndarray, shape (q + p + 4,)
        ``q + 3`` control points, ``q - 2`` interior knots.
    """
    q = uk.shape[0] - 1
    n_int = q + 3 - (p + 1)
    idx = np.minimum(np.arange(n_int)[:, None] + np.arange(p)[None, :], q)
    interior = np.sum(uk[idx] / p, axis=1) if n_int > 0 else np.empty(0)
    return np.concatenate([np.zeros(p + 1), interior, np.ones(p + 1)])


def lsq_knots(uk: FloatArray, n_ctrl: int, p: int = DEGREE) -> FloatArray:
    """Knot vector for least-squares approximation (Piegl & Tiller eqs. 9.68-9.69).

    ``d = (q + 1) / (n - p + 1)``, ``U[p + j] = (1 - alpha) u_{i-1} + alpha u_i`` with
    ``i = int(j d)``, ``alpha = j d - i``, exactly as the released Basilisk (2.12) places
    them (no clamping of the first and last interior knots).

    Parameters
    ----------
    uk : ndarray, shape (q+1,)
    n_ctrl : int
        Number of control points, ``p + 1 <= n_ctrl <= q + 2``.
    p : int

    Returns
    -------
    ndarray, shape (n_ctrl + p + 1,)
    """
    q = uk.shape[0] - 1
    n = n_ctrl - 1
    d = (q + 1) / (n - p + 1)
    U = np.concatenate([np.zeros(p + 1), np.zeros(n - p), np.ones(p + 1)])
    for j in range(1, n - p + 1):
        i = int(j * d)
        alpha = j * d - i
        U[p + j] = (1.0 - alpha) * uk[i - 1] + alpha * uk[i]
    return U


def effective_degree(n_waypoints: int) -> int:
    """Degree actually used: ``min(4, q + 2)``.

    Two waypoints and two end rates give four conditions, which fix a cubic (Hermite)
    segment; three or more waypoints give the paper's quartic.
    """
    return min(DEGREE, n_waypoints + 1)


def fit_control_points(
    stored: FloatArray,
    t: FloatArray,
    sigma_dot_0: FloatArray,
    sigma_dot_q: FloatArray,
    mode: FitMode = "interp",
    n_ctrl: int | None = None,
) -> tuple[FloatArray, FloatArray, int]:
    """Solve eqs. 13-14 for the control points (scipy reference path).

    Parameters
    ----------
    stored : ndarray, shape (q+1, 3)
        Stored waypoints.
    t : ndarray, shape (q+1,)
        Time tags, s; ``T = t[-1]``.
    sigma_dot_0, sigma_dot_q : ndarray, shape (3,)
        MRP rates at both ends (1/s), of the stored sets at the ends.
    mode : {"interp", "lsq"}
        ``"interp"``: ``q + 3`` control points through every waypoint.
        ``"lsq"``: ``n_ctrl`` control points (default ``q + 2``), end conditions exact,
        interior waypoints in the least-squares sense. Paths with fewer than four
        waypoints are always interpolated (too few conditions for a fit).
    n_ctrl : int, optional

    Returns
    -------
    knots : ndarray, shape (n_ctrl + p + 1,)
    ctrl : ndarray, shape (n_ctrl, 3)
        Control points in ``u = t / T``.
    p : int
        Degree.
    """
    q = stored.shape[0] - 1
    T = float(t[-1])
    uk = t / T
    p = effective_degree(q + 1)
    if mode == "lsq" and q >= 3:
        nc = q + 2 if n_ctrl is None else n_ctrl
        U = lsq_knots(uk, nc, p)
    else:
        nc = q + 3
        U = interp_knots(uk, p)
    n = nc - 1
    ctrl = np.empty((nc, 3))
    ctrl[0] = stored[0]
    ctrl[1] = stored[0] + U[p + 1] / p * T * sigma_dot_0
    ctrl[n] = stored[q]
    ctrl[n - 1] = stored[q] - (1.0 - U[n]) / p * T * sigma_dot_q
    if nc > 4:
        A = BSpline.design_matrix(uk[1:q], U, p).toarray()  # (q-1, nc)
        rhs = stored[1:q] - A[:, [0, 1, n - 1, n]] @ ctrl[[0, 1, n - 1, n]]
        inner = A[:, 2 : n - 1]
        if inner.shape[0] == inner.shape[1]:
            ctrl[2 : n - 1] = np.linalg.solve(inner, rhs)
        else:
            ctrl[2 : n - 1] = np.linalg.lstsq(inner, rhs, rcond=None)[0]
    return U, ctrl, p


def spline_of(knots: FloatArray, ctrl: FloatArray, p: int) -> BSpline:
    """The scipy :class:`~scipy.interpolate.BSpline` of a fit (parameter ``u`` in [0, 1])."""
    return BSpline(knots, ctrl, p, extrapolate=False)


def evaluate_spline(
    knots: FloatArray, ctrl: FloatArray, p: int, T: float, t: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Evaluate ``sigma``, ``sigma'`` and ``sigma''`` at times ``t`` (scipy reference).

    Parameters
    ----------
    knots, ctrl, p
        From :func:`fit_control_points`.
    T : float
        Duration, s.
    t : ndarray, shape (S,)
        Times in ``[0, T]``, s.

    Returns
    -------
    sigma, sigma_dot, sigma_ddot : ndarray, shape (S, 3)
        In 1, 1/s and 1/s^2 (``sigma_dot = sigma'(u)/T``, ``sigma_ddot = sigma''(u)/T^2``).
    """
    spl = BSpline(knots, ctrl, p)
    u = np.clip(np.asarray(t, dtype=np.float64) / T, 0.0, 1.0)
    return spl(u), spl(u, nu=1) / T, spl(u, nu=2) / T**2

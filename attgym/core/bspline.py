"""Clamped degree-4 B-spline trajectories through MRP waypoints (paper eqs. 10-14).

The readable reference is built on :mod:`scipy.interpolate`. All functions are pure
functions of arrays. Times in s, MRPs dimensionless.

The construction follows docs/design.md §4 (the authors' convention, Basilisk's
``BSpline.cpp``):

1. :func:`store_waypoints` makes the waypoint sequence continuous in R^3 across the
   ``|sigma| = 1`` boundary by storing waypoints after a crossing as shadow sets.
2. :func:`waypoint_times` assigns the time tags (``"chord"`` or ``"rate"`` law).
3. :func:`interp_knots` / :func:`lsq_knots` build the clamped knot vector.
4. :func:`fit_control_points` solves the end-condition system (eq. 13) and the
   waypoint system (eq. 14), exactly (interpolation) or in the least-squares sense.

Beside each step is its compiled twin (numba), which the hot path calls and the tests
hold to the reference to 1e-12: :func:`store_waypoints_into`,
:func:`waypoint_times_into`, :func:`fit` (with :func:`find_span` and
:func:`basis_ders`, Piegl & Tiller A2.1 and A2.3), and :func:`to_pp`, the
piecewise-polynomial form of the spline, which :func:`_point` evaluates to ``sigma``,
``omega`` (eq. 4) and ``omega_dot`` (eq. 8). The compiled functions take float64,
C-contiguous arrays and check no inputs.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numba import njit
from numpy.typing import NDArray
from scipy.interpolate import BSpline

from attgym.core.mrp import _SHADOW_EPS2, SHADOW_EPS, mrp_dist, mrp_distance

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


@njit(cache=True)
def store_waypoints_into(raw: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover
    """Compiled twin of :func:`store_waypoints` (writes ``out``)."""
    n_pts = raw.shape[0]
    shadow = False
    for n in range(n_pts):
        s2 = raw[n, 0] ** 2 + raw[n, 1] ** 2 + raw[n, 2] ** 2
        if shadow:
            if s2 <= _SHADOW_EPS2:
                for m in range(n - 1, -1, -1):
                    p2 = out[m, 0] ** 2 + out[m, 1] ** 2 + out[m, 2] ** 2
                    if p2 <= _SHADOW_EPS2:  # an earlier visit of the origin: stop there
                        break
                    for c in range(3):
                        out[m, c] = -out[m, c] / p2
                shadow = False
                for c in range(3):
                    out[n, c] = raw[n, c]
            else:
                for c in range(3):
                    out[n, c] = -raw[n, c] / s2
        else:
            for c in range(3):
                out[n, c] = raw[n, c]
        if n + 1 < n_pts:
            d2 = 0.0
            for c in range(3):
                d2 += (raw[n, c] - raw[n + 1, c]) ** 2
            if d2 > 1.0:
                shadow = not shadow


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


@njit(cache=True)
def waypoint_times_into(
    stored: np.ndarray, omega_avg: float, law: int, t: np.ndarray
) -> None:  # pragma: no cover
    """Compiled twin of :func:`waypoint_times` (writes ``t``)."""
    t[0] = 0.0
    for m in range(stored.shape[0] - 1):
        if law == 0:
            d = mrp_dist(stored[m], stored[m + 1])
            dt = 4.0 * d / omega_avg
        else:
            d2 = 0.0
            s2 = 0.0
            for c in range(3):
                d2 += (stored[m + 1, c] - stored[m, c]) ** 2
                s2 += (0.5 * (stored[m + 1, c] + stored[m, c])) ** 2
            dt = 4.0 * np.sqrt(d2) / ((1.0 + s2) * omega_avg)
        t[m + 1] = t[m] + dt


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


@njit(cache=True)
def find_span(n: int, p: int, u: float, U: np.ndarray) -> int:  # pragma: no cover
    """Knot span index of ``u`` (Piegl & Tiller A2.1); ``n`` = number of controls - 1."""
    if u >= U[n + 1]:
        return n
    if u <= U[p]:
        return p
    lo = p
    hi = n + 1
    mid = (lo + hi) // 2
    while u < U[mid] or u >= U[mid + 1]:
        if u < U[mid]:
            hi = mid
        else:
            lo = mid
        mid = (lo + hi) // 2
    return mid


@njit(cache=True)
def basis_ders(
    span: int, u: float, p: int, U: np.ndarray, ders: np.ndarray, scratch: np.ndarray
) -> None:  # pragma: no cover
    """Non-zero basis functions and their derivatives (Piegl & Tiller A2.3).

    Writes ``ders[k, j]`` = k-th derivative of ``N_{span-p+j, p}(u)``,
    k = 0..nd with ``nd = ders.shape[0] - 1 <= p``.
    ``scratch`` is a work array of shape (p + 5, p + 1).
    """
    nd = ders.shape[0] - 1
    ndu = scratch[0 : p + 1]
    left = scratch[p + 1]
    right = scratch[p + 2]
    a = scratch[p + 3 : p + 5]
    ndu[0, 0] = 1.0
    for j in range(1, p + 1):
        left[j] = u - U[span + 1 - j]
        right[j] = U[span + j] - u
        saved = 0.0
        for r in range(j):
            ndu[j, r] = right[r + 1] + left[j - r]
            temp = ndu[r, j - 1] / ndu[j, r]
            ndu[r, j] = saved + right[r + 1] * temp
            saved = left[j - r] * temp
        ndu[j, j] = saved
    for j in range(p + 1):
        ders[0, j] = ndu[j, p]
        for k in range(1, nd + 1):
            ders[k, j] = 0.0
    for r in range(p + 1):
        s1 = 0
        s2 = 1
        a[0, 0] = 1.0
        for k in range(1, nd + 1):
            d = 0.0
            rk = r - k
            pk = p - k
            if pk < 0:
                break
            if r >= k:
                a[s2, 0] = a[s1, 0] / ndu[pk + 1, rk]
                d = a[s2, 0] * ndu[rk, pk]
            j1 = 1 if rk >= -1 else -rk
            j2 = k - 1 if r - 1 <= pk else p - r
            for j in range(j1, j2 + 1):
                a[s2, j] = (a[s1, j] - a[s1, j - 1]) / ndu[pk + 1, rk + j]
                d += a[s2, j] * ndu[rk + j, pk]
            if r <= pk:
                a[s2, k] = -a[s1, k - 1] / ndu[pk + 1, r]
                d += a[s2, k] * ndu[r, pk]
            ders[k, r] = d
            s1, s2 = s2, s1
    fac = float(p)
    for k in range(1, nd + 1):
        for j in range(p + 1):
            ders[k, j] *= fac
        fac *= p - k


@njit(cache=True)
def fit(
    stored: np.ndarray,
    t: np.ndarray,
    sd0: np.ndarray,
    sdq: np.ndarray,
    lsq: int,
    n_ctrl: int,
) -> tuple[np.ndarray, np.ndarray, int]:  # pragma: no cover
    """Compiled twin of :func:`fit_control_points`.

    Returns ``(knots, ctrl, p)``.
    """
    q = stored.shape[0] - 1
    T = t[q]
    uk = t / T
    p = 4 if q + 2 >= 4 else q + 2
    if lsq == 1 and q >= 3:
        nc = q + 2 if n_ctrl <= 0 else min(n_ctrl, q + 2)  # at most q + 2 (a short path)
        n = nc - 1
        U = np.zeros(nc + p + 1)
        for i in range(n + 1, nc + p + 1):
            U[i] = 1.0
        d = (q + 1) / (n - p + 1)
        for j in range(1, n - p + 1):
            i = int(j * d)
            alpha = j * d - i
            U[p + j] = (1.0 - alpha) * uk[i - 1] + alpha * uk[i]
    else:
        nc = q + 3
        n = nc - 1
        U = np.zeros(nc + p + 1)
        for i in range(n + 1, nc + p + 1):
            U[i] = 1.0
        for j in range(nc - p - 1):
            acc = 0.0
            for i in range(j, j + p):
                acc += uk[min(i, q)] / p
            U[p + 1 + j] = acc
    ctrl = np.empty((nc, 3))
    for c in range(3):
        ctrl[0, c] = stored[0, c]
        ctrl[1, c] = stored[0, c] + U[p + 1] / p * T * sd0[c]
        ctrl[n, c] = stored[q, c]
        ctrl[n - 1, c] = stored[q, c] - (1.0 - U[n]) / p * T * sdq[c]
    m_in = nc - 4
    if m_in > 0:
        rows = q - 1
        A = np.zeros((rows, m_in))
        rhs = np.empty((rows, 3))
        ders = np.empty((1, p + 1))  # the basis functions alone, no derivatives
        scratch = np.empty((p + 5, p + 1))
        for r in range(rows):
            u = uk[r + 1]
            span = find_span(n, p, u, U)
            basis_ders(span, u, p, U, ders, scratch)
            for c in range(3):
                rhs[r, c] = stored[r + 1, c]
            for jj in range(p + 1):
                col = span - p + jj
                b = ders[0, jj]
                if col == 0 or col == 1 or col == n - 1 or col == n:
                    for c in range(3):
                        rhs[r, c] -= b * ctrl[col, c]
                else:
                    A[r, col - 2] = b
        if rows == m_in:
            sol = np.linalg.solve(A, rhs)
        else:
            sol = np.linalg.solve(A.T @ A, A.T @ rhs)
        for i in range(m_in):
            for c in range(3):
                ctrl[2 + i, c] = sol[i, c]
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


@njit(cache=True)
def to_pp(
    U: np.ndarray, ctrl: np.ndarray, p: int
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
    """Piecewise-polynomial (Taylor) form of the spline on its non-empty knot spans.

    Returns ``brk`` (ns + 1,) span breaks in u and ``coef`` (ns, p + 1, 3) with
    ``sigma(u) = sum_k coef[i, k] (u - brk[i])^k`` on span i. Evaluating this is much
    cheaper than de Boor's recursion at every sample.
    """
    n = ctrl.shape[0] - 1
    ns = 0
    for k in range(p, n + 1):
        if U[k + 1] > U[k]:
            ns += 1
    brk = np.empty(ns + 1)
    coef = np.zeros((ns, p + 1, 3))
    ders = np.empty((p + 1, p + 1))
    scratch = np.empty((p + 5, p + 1))
    i = 0
    for k in range(p, n + 1):
        if U[k + 1] <= U[k]:
            continue
        brk[i] = U[k]
        basis_ders(k, U[k], p, U, ders, scratch)
        fact = 1.0
        for d in range(p + 1):
            if d > 0:
                fact *= d
            for j in range(p + 1):
                b = ders[d, j] / fact
                for c in range(3):
                    coef[i, d, c] += b * ctrl[k - p + j, c]
        brk[i + 1] = U[k + 1]
        i += 1
    return brk, coef


@njit(cache=True, inline="always")
def _span_of(brk: np.ndarray, u: float) -> int:  # pragma: no cover
    """Span ``i`` of :func:`to_pp`'s breaks that holds ``u``: ``brk[i] <= u < brk[i + 1]``.

    ``u`` below the first break goes to span 0, ``u`` at or past the last to the last span.
    """
    ns = brk.shape[0] - 1
    if u >= brk[ns]:
        return ns - 1
    lo = 0
    hi = ns
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if u >= brk[mid]:
            lo = mid
        else:
            hi = mid
    return lo


@njit(cache=True, inline="always")
def _rates(
    s0: float,
    s1: float,
    s2: float,
    d0: float,
    d1: float,
    d2: float,
    a0: float,
    a1: float,
    a2: float,
    T: float,
) -> tuple[float, float, float, float, float, float]:  # pragma: no cover
    """``omega`` (eq. 4) and ``omega_dot`` (eq. 8) from ``sigma``, ``sigma'(u)``, ``sigma''(u)``.

    ``d`` and ``a`` are the derivatives in ``u = t / T``; returns ``(w0, w1, w2, wd0, wd1,
    wd2)`` in rad/s and rad/s^2.
    """
    d0 /= T
    d1 /= T
    d2 /= T
    T2 = T * T
    a0 /= T2
    a1 /= T2
    a2 /= T2
    ss = s0 * s0 + s1 * s1 + s2 * s2
    g = 1.0 - ss
    # B = g I + 2 [s~] + 2 s s^T ; B^T x = g x - 2 s x x + 2 s (s.x)
    f = 4.0 / (1.0 + ss) ** 2
    sx = s0 * d0 + s1 * d1 + s2 * d2
    w0 = f * (g * d0 - 2.0 * (s1 * d2 - s2 * d1) + 2.0 * s0 * sx)
    w1 = f * (g * d1 - 2.0 * (s2 * d0 - s0 * d2) + 2.0 * s1 * sx)
    w2 = f * (g * d2 - 2.0 * (s0 * d1 - s1 * d0) + 2.0 * s2 * sx)
    # Bdot w = -2 (s.sd) w + 2 sd x w + 2 (s (sd.w) + sd (s.w))
    sdw = d0 * w0 + d1 * w1 + d2 * w2
    sw = s0 * w0 + s1 * w1 + s2 * w2
    y0 = -2.0 * sx * w0 + 2.0 * (d1 * w2 - d2 * w1) + 2.0 * (s0 * sdw + d0 * sw)
    y1 = -2.0 * sx * w1 + 2.0 * (d2 * w0 - d0 * w2) + 2.0 * (s1 * sdw + d1 * sw)
    y2 = -2.0 * sx * w2 + 2.0 * (d0 * w1 - d1 * w0) + 2.0 * (s2 * sdw + d2 * sw)
    # omega_dot = 4 B^-1 (sddot - Bdot omega / 4)   (eq. 8)
    x0 = a0 - 0.25 * y0
    x1 = a1 - 0.25 * y1
    x2 = a2 - 0.25 * y2
    sxx = s0 * x0 + s1 * x1 + s2 * x2
    return (
        w0,
        w1,
        w2,
        f * (g * x0 - 2.0 * (s1 * x2 - s2 * x1) + 2.0 * s0 * sxx),
        f * (g * x1 - 2.0 * (s2 * x0 - s0 * x2) + 2.0 * s1 * sxx),
        f * (g * x2 - 2.0 * (s0 * x1 - s1 * x0) + 2.0 * s2 * sxx),
    )


@njit(cache=True, inline="always")
def _leading_terms(
    coef: np.ndarray, i: int, p: int
) -> tuple[float, float, float, float, float, float, float, float, float]:  # pragma: no cover
    """Horner's starting values on span ``i``: ``c_p``, ``p c_p`` and ``p (p - 1) c_p``.

    The leading coefficients of ``sigma``, ``sigma'`` and ``sigma''`` (3 components each).
    """
    return (
        coef[i, p, 0],
        coef[i, p, 1],
        coef[i, p, 2],
        p * coef[i, p, 0],
        p * coef[i, p, 1],
        p * coef[i, p, 2],
        p * (p - 1) * coef[i, p, 0],
        p * (p - 1) * coef[i, p, 1],
        p * (p - 1) * coef[i, p, 2],
    )


@njit(cache=True)
def _point(
    brk: np.ndarray, coef: np.ndarray, p: int, T: float, u: float, out: np.ndarray
) -> None:  # pragma: no cover
    """sigma, omega, omega_dot at ``u`` into ``out[0:3]``, ``out[3:6]``, ``out[6:9]``."""
    i = _span_of(brk, u)
    x = u - brk[i]
    s0, s1, s2, d0, d1, d2, a0, a1, a2 = _leading_terms(coef, i, p)
    for k in range(p - 1, -1, -1):
        s0 = s0 * x + coef[i, k, 0]
        s1 = s1 * x + coef[i, k, 1]
        s2 = s2 * x + coef[i, k, 2]
        if k >= 1:
            d0 = d0 * x + k * coef[i, k, 0]
            d1 = d1 * x + k * coef[i, k, 1]
            d2 = d2 * x + k * coef[i, k, 2]
        if k >= 2:
            f = k * (k - 1)
            a0 = a0 * x + f * coef[i, k, 0]
            a1 = a1 * x + f * coef[i, k, 1]
            a2 = a2 * x + f * coef[i, k, 2]
    out[0] = s0
    out[1] = s1
    out[2] = s2
    out[3], out[4], out[5], out[6], out[7], out[8] = _rates(s0, s1, s2, d0, d1, d2, a0, a1, a2, T)


@njit(cache=True, inline="always")
def _horner_step(
    V0: np.ndarray,
    V1: np.ndarray,
    V2: np.ndarray,
    X: np.ndarray,
    n: int,
    coef: np.ndarray,
    i: int,
    k: int,
    m: int,
) -> None:  # pragma: no cover
    """One Horner step over ``n`` columns: ``V[e] = V[e] X[e] + m coef[i, k]`` (3 components).

    ``m`` is the derivative's factor of the power ``k`` (1, ``k`` or ``k (k - 1)``).
    """
    c0 = m * coef[i, k, 0]
    c1 = m * coef[i, k, 1]
    c2 = m * coef[i, k, 2]
    for e in range(n):
        V0[e] = V0[e] * X[e] + c0
        V1[e] = V1[e] * X[e] + c1
        V2[e] = V2[e] * X[e] + c2


#: Rows of :func:`points_into`'s output: ``sigma`` (3), ``omega`` (3), ``omega_dot`` (3).
N_POINT_ROWS = 9


@njit(cache=True, error_model="numpy")
def points_into(
    brk: np.ndarray, coef: np.ndarray, p: int, T: float, u: np.ndarray, n: int, P: np.ndarray
) -> None:  # pragma: no cover
    """:func:`_point` at ``u[:n]``, column by column, with the same bits.

    ``P[0:3, e]`` receives sigma, ``P[3:6, e]`` omega (eq. 4) and ``P[6:9, e]``
    omega_dot (eq. 8) at ``u[e]``. When every ``u[e]`` lies in one span (a quadrature
    panel), the polynomial is evaluated for all of them at once, one Horner step at a
    time over the columns (loops the compiler vectorises: its divisions follow IEEE
    arithmetic, without Python's zero-division check, so ``T`` must be positive);
    otherwise point by point. ``P`` has shape (2 * N_POINT_ROWS, >= n): rows 9-16 are
    work rows.
    """
    i = _span_of(brk, u[0])
    ns = brk.shape[0] - 1
    lo = brk[i]
    hi = brk[i + 1]
    for e in range(n):  # the span search of every point would find span i
        if not ((i == 0 or u[e] >= lo) and (i == ns - 1 or u[e] < hi)):
            pt = np.empty(N_POINT_ROWS)
            for e2 in range(n):
                _point(brk, coef, p, T, u[e2], pt)
                for r in range(N_POINT_ROWS):
                    P[r, e2] = pt[r]
            return
    X = P[N_POINT_ROWS]
    S0 = P[0]
    S1 = P[1]
    S2 = P[2]
    D0 = P[N_POINT_ROWS + 1]
    D1 = P[N_POINT_ROWS + 2]
    D2 = P[N_POINT_ROWS + 3]
    A0 = P[N_POINT_ROWS + 4]
    A1 = P[N_POINT_ROWS + 5]
    A2 = P[N_POINT_ROWS + 6]
    c0, c1, c2, dc0, dc1, dc2, ac0, ac1, ac2 = _leading_terms(coef, i, p)
    for e in range(n):
        X[e] = u[e] - lo
        S0[e] = c0
        S1[e] = c1
        S2[e] = c2
        D0[e] = dc0
        D1[e] = dc1
        D2[e] = dc2
        A0[e] = ac0
        A1[e] = ac1
        A2[e] = ac2
    for k in range(p - 1, -1, -1):
        _horner_step(S0, S1, S2, X, n, coef, i, k, 1)
        if k >= 1:
            _horner_step(D0, D1, D2, X, n, coef, i, k, k)
        if k >= 2:
            _horner_step(A0, A1, A2, X, n, coef, i, k, k * (k - 1))
    W0 = P[3]
    W1 = P[4]
    W2 = P[5]
    Y0 = P[6]
    Y1 = P[7]
    Y2 = P[8]
    for e in range(n):
        W0[e], W1[e], W2[e], Y0[e], Y1[e], Y2[e] = _rates(
            S0[e], S1[e], S2[e], D0[e], D1[e], D2[e], A0[e], A1[e], A2[e], T
        )

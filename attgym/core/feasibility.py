"""Certified constraint margin of the continuous curve (docs/design.md §5.7).

A check by samples alone can miss a violation between two samples. This module bounds
the margin *between* samples, so that the check cannot miss a violation deeper than a
stated tolerance.

Why a bound exists
    The inertial direction of a body-fixed boresight, ``b_N = [BN]^T b_B``, turns at the
    rate ``|d b_N / dt| = |omega x b_B| <= |omega|``. So the angle between ``b_N`` and
    any fixed direction ``d_N`` changes at most at ``|omega|`` rad/s, and so does every
    signed margin: a keep-out margin ``angle - beta``, a keep-in margin
    ``beta - min_m angle_m`` (a minimum of such functions) and the minimum over all
    constraints. With eq. 4, ``|omega| = 4 |sigma_dot| / (1 + |sigma|^2) <= 4 |sigma_dot|``,
    and in the spline parameter ``u = t / T`` the margin is therefore Lipschitz with
    constant ``L = 4 max |d sigma / du|`` (rad per unit of u; T cancels).

The bound on an interval
    On ``[a, b]`` with margins ``m_a`` and ``m_b`` at the ends, every point keeps at
    least ``(m_a + m_b - L (b - a)) / 2``. Inside one knot span ``d sigma / du`` is a
    polynomial of degree ``p - 1``; its norm on ``[a, a + h]`` is bounded by the Taylor
    series at ``a``, ``sum_j |sigma^(j)(a)| h^(j-1) / (j-1)!`` (finite, exact for a
    polynomial), so ``L`` is rigorous per interval and tight on short ones.

Branch and bound (:func:`curve_margin`)
    The curve is cut at its knots and each span into :data:`INITIAL_PIECES` pieces.
    An interval is *settled* when its lower bound is at least the threshold ``mu``, or
    within ``tol`` of the worst margin sampled so far, or when ``L (b - a) / 2 <= tol``;
    otherwise it is halved and its midpoint sampled. The result brackets the true
    minimum, ``m_lo <= min_u m(u) <= m_hi``, with ``m_hi`` the worst sampled margin;
    either ``m_hi < mu`` (a violation is certain: with ``early=1`` the search stops
    there), or ``m_lo >= mu`` (the curve keeps ``mu`` everywhere: certain), or
    ``m_hi - m_lo <= tol``. A feasibility decision accepts a curve only when
    ``m_lo > mu``: it never accepts a curve that violates ``mu``, and it can reject a
    compliant one only when the curve's true minimum lies within ``tol`` of ``mu``.

Cones are one :class:`PackedCones` (a named tuple of arrays, passed to the compiled
functions as a struct), made by :func:`attgym.model.certification.pack_constraints`: ``dirs``
(n, 3) unit directions in N, ``beta`` (n,) half-angles in rad, ``keep_in`` (n,) int 0/1,
``bores`` (nb, 3) unit boresights in B, ``bstart`` (n + 1,) int offsets of each
constraint's boresights in ``bores``.

No input checks happen here (as in :mod:`attgym.core.paths`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from attgym.core.bspline import to_pp
from attgym.core.mrp import mrp_dcm
from attgym.core.paths import PathParams, completion_path, fit_path, prefix_buffer


class PackedCones(NamedTuple):
    """The constraints as arrays (module docstring)."""

    dirs: np.ndarray
    beta: np.ndarray
    keep_in: np.ndarray
    bores: np.ndarray
    bstart: np.ndarray


#: Pieces per knot span before refinement.
INITIAL_PIECES = 4

#: Most intervals held at once by the branch and bound (depth-first, so this bounds the
#: refinement depth times the number of initial pieces; never reached in practice).
_STACK = 4096

#: Result slots of :func:`curve_margin`.
RES_HI, RES_LO, RES_U, RES_WHICH, RES_EVALS = 0, 1, 2, 3, 4


@njit(cache=True)
def _sigma_at(
    coef: np.ndarray, i: int, p: int, x: float, s: np.ndarray
) -> None:  # pragma: no cover
    """Sigma on span i at local coordinate x (Horner) into s (3,)."""
    for c in range(3):
        acc = coef[i, p, c]
        for k in range(p - 1, -1, -1):
            acc = acc * x + coef[i, k, c]
        s[c] = acc


@njit(cache=True)
def _rate_bound(coef: np.ndarray, i: int, p: int, x: float, h: float) -> float:  # pragma: no cover
    """Upper bound of ``|d sigma / du|`` on ``[x, x + h]`` of span i (Taylor series at x)."""
    bound = 0.0
    hp = 1.0  # h^(j-1) / (j-1)!
    for j in range(1, p + 1):
        # sigma^(j)(x) = sum_{k>=j} k!/(k-j)! c_k x^(k-j)
        n2 = 0.0
        for c in range(3):
            acc = 0.0
            for k in range(p, j - 1, -1):
                f = 1.0
                for r in range(k - j + 1, k + 1):
                    f *= r
                acc = acc * x + f * coef[i, k, c]
            n2 += acc * acc
        bound += np.sqrt(n2) * hp
        hp *= h / j
    return bound


@njit(cache=True)
def margin_of(
    s: np.ndarray,
    cones: PackedCones,
    C: np.ndarray,
    S: np.ndarray,
) -> tuple[float, int]:  # pragma: no cover
    """Worst signed margin (rad) over the constraints at the MRP ``s``, and which one."""
    dirs, beta, keep_in, bores, bstart = cones
    mrp_dcm(s, C, S)
    worst = 1e300
    which = -1
    for n in range(dirs.shape[0]):
        best_cos = -2.0
        for m in range(bstart[n], bstart[n + 1]):
            # b_N = C^T b_B
            c = 0.0
            for a in range(3):
                bn = C[0, a] * bores[m, 0] + C[1, a] * bores[m, 1] + C[2, a] * bores[m, 2]
                c += bn * dirs[n, a]
            if c > best_cos:
                best_cos = c
        if best_cos > 1.0:
            best_cos = 1.0
        elif best_cos < -1.0:
            best_cos = -1.0
        ang = np.arccos(best_cos)
        mg = beta[n] - ang if keep_in[n] == 1 else ang - beta[n]
        if mg < worst:
            worst = mg
            which = n
    return worst, which


@njit(cache=True)
def curve_margin(
    brk: np.ndarray,
    coef: np.ndarray,
    p: int,
    u_max: float,
    cones: PackedCones,
    mu: float,
    tol: float,
    early: int,
    res: np.ndarray,
) -> None:  # pragma: no cover
    """Bracket the worst margin of the curve on ``u`` in ``[0, u_max]`` (module docstring).

    ``brk``, ``coef``: :func:`attgym.core.bspline.to_pp` of the spline. ``mu``, ``tol``
    in rad. Writes ``res = [m_hi, m_lo, u_worst, which, evaluations]`` (margins in rad;
    ``u_worst`` where ``m_hi`` was sampled, ``which`` its constraint index).
    """
    ns = coef.shape[0]
    s = np.empty(3)
    C = np.empty((3, 3))
    Sk = np.empty((3, 3))
    st_a = np.empty(_STACK)
    st_b = np.empty(_STACK)
    st_ma = np.empty(_STACK)
    st_mb = np.empty(_STACK)
    st_i = np.empty(_STACK, dtype=np.int64)
    m_hi = 1e300
    m_lo = 1e300
    u_w = 0.0
    w_w = -1
    evals = 0
    top = 0
    for i in range(ns):
        ua = brk[i]
        if ua >= u_max:
            break
        ub = brk[i + 1] if brk[i + 1] < u_max else u_max
        h = (ub - ua) / INITIAL_PIECES
        prev = 0.0
        for e in range(INITIAL_PIECES + 1):
            x = h * e
            _sigma_at(coef, i, p, x, s)
            mg, wh = margin_of(s, cones, C, Sk)
            evals += 1
            if mg < m_hi:
                m_hi = mg
                u_w = ua + x
                w_w = wh
            if e > 0 and top < _STACK:
                st_a[top] = x - h
                st_b[top] = x
                st_ma[top] = prev
                st_mb[top] = mg
                st_i[top] = i
                top += 1
            prev = mg
        if early == 1 and m_hi < mu:
            top = 0
            break
    while top > 0:
        top -= 1
        a = st_a[top]
        b = st_b[top]
        ma = st_ma[top]
        mb = st_mb[top]
        i = st_i[top]
        w = b - a
        half_drop = 2.0 * _rate_bound(coef, i, p, a, w) * w  # L (b - a) / 2 with L = 4 max|s'|
        lo = 0.5 * (ma + mb) - half_drop
        if lo >= mu or lo >= m_hi - tol or half_drop <= tol or top + 2 > _STACK:
            if lo < m_lo:
                m_lo = lo
            continue
        x = 0.5 * (a + b)
        _sigma_at(coef, i, p, x, s)
        mg, wh = margin_of(s, cones, C, Sk)
        evals += 1
        if mg < m_hi:
            m_hi = mg
            u_w = brk[i] + x
            w_w = wh
            if early == 1 and m_hi < mu:
                top = 0
                break
        st_a[top] = a
        st_b[top] = x
        st_ma[top] = ma
        st_mb[top] = mg
        st_i[top] = i
        st_a[top + 1] = x
        st_b[top + 1] = b
        st_ma[top + 1] = mg
        st_mb[top + 1] = mb
        st_i[top + 1] = i
        top += 2
    if m_lo > m_hi:
        m_lo = m_hi
    res[RES_HI] = m_hi
    res[RES_LO] = m_lo
    res[RES_U] = u_w
    res[RES_WHICH] = w_w
    res[RES_EVALS] = evals


@njit(cache=True)
def path_margin(
    raw: np.ndarray,
    omega_0: np.ndarray,
    omega_q: np.ndarray,
    par: PathParams,
    upto: int,
    cones: PackedCones,
    mu: float,
    tol: float,
    early: int,
    res: np.ndarray,
) -> None:  # pragma: no cover
    """Fit the trajectory through ``raw`` and bracket its margin up to waypoint ``upto``.

    ``upto`` < 0 (or the last waypoint) checks the whole curve. ``par`` as in
    :mod:`attgym.core.paths`.
    """
    U, ctrl, p, t = fit_path(raw, omega_0, omega_q, par)
    brk, coef = to_pp(U, ctrl, p)
    q = raw.shape[0] - 1
    u_max = 1.0 if upto < 0 or upto >= q else t[upto] / t[q]
    curve_margin(brk, coef, p, u_max, cones, mu, tol, early, res)


@njit(cache=True)
def extension_margins(
    prefix: np.ndarray,
    cands: np.ndarray,
    goal: np.ndarray,
    cand_is_goal: np.ndarray,
    check: np.ndarray,
    prefix_only: int,
    omega_0: np.ndarray,
    omega_q: np.ndarray,
    par: PathParams,
    cones: PackedCones,
    mu: float,
    tol: float,
    out: np.ndarray,
) -> None:  # pragma: no cover
    """Certified lower margin (rad) of ``prefix + [cand] + [goal]`` for flagged candidates.

    For every ``c`` with ``check[c]``: ``out[c]`` is ``m_lo`` of the curve, checked in
    decision mode against ``mu`` (so ``out[c] > mu`` exactly when the curve certainly
    keeps more than ``mu``). A goal candidate's whole curve is checked; another candidate's curve
    up to its own waypoint when ``prefix_only``, else the whole curve. Unflagged
    candidates get ``+inf``.
    """
    L = prefix.shape[0]
    buf = prefix_buffer(prefix, 2)
    res = np.empty(5)
    for k in range(cands.shape[0]):
        if not check[k]:
            out[k] = np.inf
            continue
        for c in range(3):
            buf[L, c] = cands[k, c]
            buf[L + 1, c] = goal[c]
        n_pts = L + 1 if cand_is_goal[k] else L + 2
        upto = -1 if cand_is_goal[k] or prefix_only == 0 else L
        path_margin(buf[:n_pts], omega_0, omega_q, par, upto, cones, mu, tol, 1, res)
        out[k] = res[RES_LO] if res[RES_HI] > mu else res[RES_HI]


@njit(cache=True)
def completion_margin(
    prefix: np.ndarray,
    cand: int,
    sigma: np.ndarray,
    next_hop: np.ndarray,
    goal: int,
    omega_0: np.ndarray,
    omega_q: np.ndarray,
    par: PathParams,
    cones: PackedCones,
    mu: float,
    tol: float,
) -> float:  # pragma: no cover
    """Decision margin (rad) of ``prefix + [cand] + completion(cand)``'s whole curve.

    The completion follows ``next_hop`` from ``cand`` to ``goal``, as
    :func:`attgym.core.paths.completion_costs` builds it; the margin is
    :func:`path_margin`'s in decision mode: ``> mu`` exactly when the curve is certified
    to keep more than ``mu``.
    """
    L = prefix.shape[0]
    buf = prefix_buffer(prefix, sigma.shape[0])
    n_pts = completion_path(buf, L, cand, sigma, next_hop, goal)
    res = np.empty(5)
    path_margin(buf[:n_pts], omega_0, omega_q, par, -1, cones, mu, tol, 1, res)
    return res[RES_LO] if res[RES_HI] > mu else res[RES_HI]

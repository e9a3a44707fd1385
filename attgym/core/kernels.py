"""Compiled hot path: fit a trajectory through waypoints and integrate its costs.

The planner evaluates one trajectory per candidate neighbour and the environment one
per step, hundreds of thousands of times, so this path is compiled with numba
(docs/design.md §4 allows it; scipy's fit alone costs about 150 us). Every function here
mirrors a readable reference in :mod:`attgym.core.bspline` and
:mod:`attgym.core.dynamics`, and the tests hold the two together to 1e-12.

No input checks happen here: callers validate at the public edge (scipy's
``construct_fast`` idea). Arrays are float64 and C-contiguous.

The scalar settings shared by all entry points are one :class:`PathParams` (a named
tuple, passed to the compiled functions as a struct): ``omega_avg``; ``time_law`` 0 =
chord, 1 = rate; ``lsq`` 0/1; ``n_ctrl`` <= 0 for the default; ``rk4`` 0 = exact wheel
speeds with composite Gauss-Legendre quadrature at ``max(samples, 3 panels)`` nodes
(the rule of :func:`attgym.core.quadrature.quadrature_panels` and
:func:`attgym.core.quadrature.panel_integrals`), 1 = RK4 with the trapezoid rule at
``samples`` uniform samples; ``I_ws`` the wheels' spin inertia; ``only`` the parts
integrated (:func:`trajectory_costs`): 0 all, 1 C0 alone, 2 C1 alone.
:func:`extension_costs` and :func:`completion_costs` call the same :func:`path_costs`,
so every cost here uses the same rule.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from attgym.core.bspline import _point, fit, store_waypoints_into, to_pp, waypoint_times_into
from attgym.core.mrp import mrp_dcm
from attgym.core.quadrature import GL_X, _panel_integrals


class PathParams(NamedTuple):
    """Scalar settings of the hot path, by name (module docstring).

    Build it with :class:`attgym.model.costs.CostModel` (its ``par``); the field types must
    stay ``float`` and ``int`` so that every call compiles to the same specialisation.
    """

    omega_avg: float
    time_law: int
    lsq: int
    n_ctrl: int
    rk4: int
    samples: int
    I_ws: float
    only: int


class CostArgs(NamedTuple):
    """A scenario's arguments of the cost kernels, in one struct.

    Built by :class:`attgym.model.costs.CostModel` (its ``args``).
    ``omega_0``, ``omega_q`` (3,) end rates in B, rad/s; ``I_B``, ``I_RW`` (3, 3) hub and
    total inertia, kg m^2; ``Gs`` (3, M) spin axes in B and ``Gp`` (M, 3) its
    pseudo-inverse; ``Omega0`` (M,) initial wheel speeds, rad/s; ``par`` the settings.
    """

    omega_0: np.ndarray
    omega_q: np.ndarray
    I_B: np.ndarray
    I_RW: np.ndarray
    Gs: np.ndarray
    Gp: np.ndarray
    Omega0: np.ndarray
    par: PathParams


@njit(cache=True)
def _rw_rhs(
    w: np.ndarray,
    wd: np.ndarray,
    Om: np.ndarray,
    I_RW: np.ndarray,
    Gs: np.ndarray,
    Gp: np.ndarray,
    I_ws: float,
    us: np.ndarray,
    Lr: np.ndarray,
) -> None:  # pragma: no cover
    """Eq. 19 torques ``us`` and ``Lr = I_RW w' + w x (I_RW w + Gs h_s)`` for given Omega."""
    M = Gs.shape[1]
    h0 = I_RW[0, 0] * w[0] + I_RW[0, 1] * w[1] + I_RW[0, 2] * w[2]
    h1 = I_RW[1, 0] * w[0] + I_RW[1, 1] * w[1] + I_RW[1, 2] * w[2]
    h2 = I_RW[2, 0] * w[0] + I_RW[2, 1] * w[1] + I_RW[2, 2] * w[2]
    for m in range(M):
        hs = I_ws * (Gs[0, m] * w[0] + Gs[1, m] * w[1] + Gs[2, m] * w[2] + Om[m])
        h0 += Gs[0, m] * hs
        h1 += Gs[1, m] * hs
        h2 += Gs[2, m] * hs
    for i in range(3):
        Lr[i] = I_RW[i, 0] * wd[0] + I_RW[i, 1] * wd[1] + I_RW[i, 2] * wd[2]
    Lr[0] += w[1] * h2 - w[2] * h1
    Lr[1] += w[2] * h0 - w[0] * h2
    Lr[2] += w[0] * h1 - w[1] * h0
    for m in range(M):
        us[m] = -(Gp[m, 0] * Lr[0] + Gp[m, 1] * Lr[1] + Gp[m, 2] * Lr[2])


@njit(cache=True, inline="always")
def _mv(
    A: np.ndarray, x0: float, x1: float, x2: float
) -> tuple[float, float, float]:  # pragma: no cover
    """3x3 matrix times vector, as a tuple (no allocation)."""
    return (
        A[0, 0] * x0 + A[0, 1] * x1 + A[0, 2] * x2,
        A[1, 0] * x0 + A[1, 1] * x1 + A[1, 2] * x2,
        A[2, 0] * x0 + A[2, 1] * x1 + A[2, 2] * x2,
    )


@njit(cache=True, inline="always")
def _euler_norm(
    I: np.ndarray,
    w0: float,
    w1: float,
    w2: float,
    a0: float,
    a1: float,
    a2: float,
    h0: float,
    h1: float,
    h2: float,
) -> float:  # pragma: no cover
    """``|I a + w x h|``: eq. 15 with h = I w (C0), eq. 27 with h = H_B (C1)."""
    l0, l1, l2 = _mv(I, a0, a1, a2)
    l0 += w1 * h2 - w2 * h1
    l1 += w2 * h0 - w0 * h2
    l2 += w0 * h1 - w1 * h0
    return np.sqrt(l0 * l0 + l1 * l1 + l2 * l2)


@njit(cache=True)
def trajectory_costs(
    U: np.ndarray,
    ctrl: np.ndarray,
    p: int,
    T: float,
    I_B: np.ndarray,
    I_RW: np.ndarray,
    Gs: np.ndarray,
    Gp: np.ndarray,
    I_ws: float,
    Omega0: np.ndarray,
    method: int,
    samples: int,
    t_state: float,
    only: int,
    out: np.ndarray,
    state: np.ndarray,
) -> None:  # pragma: no cover
    """Costs of a fitted trajectory (eqs. 15-29; docs/design.md §5).

    Writes ``out = [C0, C1, E_plus, W_net]`` with ``E_plus = sum_i int max(W_i, 0) dt``
    and ``W_net = sum_i int W_i dt`` (so ``C2(eta) = (1 - eta) E_plus + eta W_net``), and
    ``state = [omega (3), Omega (M)]`` at time ``t_state`` (exact method: evaluated
    there; rk4: at the nearest integration sample). ``only`` 1: C0 alone is integrated
    (same quadrature, no wheel dynamics), the other outputs and the state are zero;
    ``only`` 2: C1 alone (and the state), C0, E_plus and W_net are zero. Either gives
    the same bits as the full integration for its part: the parts are integrated
    independently of each other.

    ``method`` 0 ("exact"): the integrands are evaluated at the ``max(samples, 3 n)``
    nodes of the composite Gauss-Legendre rule of
    :func:`attgym.core.quadrature.quadrature_panels` (``n`` panels) and integrated panel
    by panel by :func:`attgym.core.quadrature._panel_integrals`. ``method`` 1 ("rk4"):
    ``samples`` uniform samples, RK4 steps between them and the trapezoid rule.
    """
    M = Gs.shape[1]
    pt = np.empty(9)
    brk, coef = to_pp(U, ctrl, p)
    C = np.empty((3, 3))
    Sk = np.empty((3, 3))
    us = np.empty(M)
    Lr = np.empty(3)
    c0 = 0.0
    c1 = 0.0
    ep = 0.0
    wn = 0.0
    _point(brk, coef, p, T, 0.0, pt)
    if method == 0:
        # Exact wheel speeds from momentum conservation, composite Gauss-Legendre.
        wheels = only != 1
        n_comp = 6 + M if wheels else 3
        mrp_dcm(pt[0:3], C, Sk)
        hb0, hb1, hb2 = _mv(I_RW, pt[3], pt[4], pt[5])
        for m in range(M):
            hs = I_ws * (Gs[0, m] * pt[3] + Gs[1, m] * pt[4] + Gs[2, m] * pt[5] + Omega0[m])
            hb0 += Gs[0, m] * hs
            hb1 += Gs[1, m] * hs
            hb2 += Gs[2, m] * hs
        # H_N = [BN]^T H_B
        HN0 = C[0, 0] * hb0 + C[1, 0] * hb1 + C[2, 0] * hb2
        HN1 = C[0, 1] * hb0 + C[1, 1] * hb1 + C[2, 1] * hb2
        HN2 = C[0, 2] * hb0 + C[1, 2] * hb1 + C[2, 2] * hb2
        g0 = 0.0
        g1 = 0.0
        g2 = 0.0
        for m in range(M):
            g0 += Gs[0, m] * Omega0[m]
            g1 += Gs[1, m] * Omega0[m]
            g2 += Gs[2, m] * Omega0[m]
        GGt = np.zeros((3, 3))
        for i in range(3):
            for j in range(3):
                for m in range(M):
                    GGt[i, j] += Gs[i, m] * Gs[j, m]
        # panels: every knot span split into per_span equal panels sharing the nodes
        n_spans = brk.shape[0] - 1
        per_span = -(-samples // (n_spans * GL_X.shape[1]))
        n_panels = n_spans * per_span
        base = samples // n_panels
        extra = samples - base * n_panels
        if base < 3:
            base = 3
            extra = 0
        F = np.empty((GL_X.shape[1], n_comp))
        V = np.empty((2 * GL_X.shape[1] + 1, max(M, 1)))
        cw = np.empty(GL_X.shape[1])
        SD = np.empty((GL_X.shape[1] // 2, 6))
        acc = np.zeros(4)
        # one extra pass (ip == n_panels) evaluates the state at t_state
        for ip in range(n_panels + 1):
            if ip < n_panels:
                ks = ip // per_span
                js = ip - ks * per_span
                hs_ = brk[ks + 1] - brk[ks]
                ua = brk[ks] + hs_ * (js / per_span)
                hu = brk[ks] + hs_ * ((js + 1) / per_span) - ua
                g = base + 1 if ip < extra else base
            else:
                if not wheels:
                    break
                ua = t_state / T
                hu = 0.0
                g = 1
            for e in range(g):
                u = ua + hu * GL_X[g, e] if ip < n_panels else ua
                _point(brk, coef, p, T, u, pt)
                w0 = pt[3]
                w1 = pt[4]
                w2 = pt[5]
                a0 = pt[6]
                a1 = pt[7]
                a2 = pt[8]
                i0, i1, i2 = _mv(I_B, w0, w1, w2)
                l0, l1, l2 = _mv(I_B, a0, a1, a2)
                F[e, 0] = l0 + w1 * i2 - w2 * i1
                F[e, 1] = l1 + w2 * i0 - w0 * i2
                F[e, 2] = l2 + w0 * i1 - w1 * i0
                if not wheels:
                    continue
                mrp_dcm(pt[0:3], C, Sk)
                H0, H1, H2 = _mv(C, HN0, HN1, HN2)
                # Lr = I_RW w' + w x H_B ; us = -Gs^+ Lr
                l0, l1, l2 = _mv(I_RW, a0, a1, a2)
                l0 += w1 * H2 - w2 * H1
                l1 += w2 * H0 - w0 * H2
                l2 += w0 * H1 - w1 * H0
                # Gs (Omega - Omega0) = (H_B - I_RW w)/I_ws - Gs Gs^T w - Gs Omega0
                r0, r1, r2 = _mv(I_RW, w0, w1, w2)
                q0, q1, q2 = _mv(GGt, w0, w1, w2)
                d0 = (H0 - r0) / I_ws - q0 - g0
                d1 = (H1 - r1) / I_ws - q1 - g1
                d2 = (H2 - r2) / I_ws - q2 - g2
                # the wheel torque Gs u_s = -Gs Gs^+ Lr = -Lr (Gs has rank 3): |Gs u_s| = |Lr|
                F[e, 3] = l0
                F[e, 4] = l1
                F[e, 5] = l2
                for m in range(M):
                    om = Omega0[m] + Gp[m, 0] * d0 + Gp[m, 1] * d1 + Gp[m, 2] * d2
                    um = -(Gp[m, 0] * l0 + Gp[m, 1] * l1 + Gp[m, 2] * l2)
                    F[e, 6 + m] = um * om
                    if ip == n_panels:
                        state[3 + m] = om
                if ip == n_panels:
                    state[0] = w0
                    state[1] = w1
                    state[2] = w2
            if ip < n_panels:
                _panel_integrals(F, g, n_comp, hu * T, V, cw, SD, acc, only)
        c0 = acc[0]
        c1 = acc[1]
        ep = acc[2]
        wn = acc[3]
        if not wheels:
            for i in range(state.shape[0]):
                state[i] = 0.0
    elif only == 1:
        dt = T / (samples - 1.0)
        prev = 0.0
        for s in range(samples):
            _point(brk, coef, p, T, s / (samples - 1.0), pt)
            i0, i1, i2 = _mv(I_B, pt[3], pt[4], pt[5])
            f0 = _euler_norm(I_B, pt[3], pt[4], pt[5], pt[6], pt[7], pt[8], i0, i1, i2)
            if s > 0:
                c0 += 0.5 * dt * (prev + f0)
            prev = f0
        for i in range(state.shape[0]):
            state[i] = 0.0
    else:
        # The paper's RK4 (eqs. 22-24) on a uniform grid, trapezoid rule.
        S = samples
        n_ev = 2 * S - 1
        W_ = np.empty((n_ev, 3))
        WD = np.empty((n_ev, 3))
        for e in range(n_ev):
            u = e / (n_ev - 1.0)
            _point(brk, coef, p, T, u, pt)
            for i in range(3):
                W_[e, i] = pt[3 + i]
                WD[e, i] = pt[6 + i]
        dt = T / (S - 1.0)
        Om = Omega0.copy()
        K = np.empty((4, M))
        tmp = np.empty(M)
        i_state = int(np.floor(t_state / dt + 0.5))
        if i_state > S - 1:
            i_state = S - 1
        if i_state < 0:
            i_state = 0
        prev_c0 = 0.0
        prev_c1 = 0.0
        prev_p = 0.0
        prev_w = 0.0
        for s in range(S):
            e = 2 * s
            w = W_[e]
            wd = WD[e]
            _rw_rhs(w, wd, Om, I_RW, Gs, Gp, I_ws, us, Lr)
            i0, i1, i2 = _mv(I_B, w[0], w[1], w[2])
            f0 = _euler_norm(I_B, w[0], w[1], w[2], wd[0], wd[1], wd[2], i0, i1, i2)
            f1 = np.sqrt(Lr[0] ** 2 + Lr[1] ** 2 + Lr[2] ** 2)
            wsum = 0.0
            psum = 0.0
            for m in range(M):
                Wm = us[m] * Om[m]
                wsum += Wm
                if Wm > 0.0:
                    psum += Wm
            if s == i_state:
                for i in range(3):
                    state[i] = w[i]
                for m in range(M):
                    state[3 + m] = Om[m]
            if s > 0:
                c0 += 0.5 * dt * (prev_c0 + f0)
                c1 += 0.5 * dt * (prev_c1 + f1)
                ep += 0.5 * dt * (prev_p + psum)
                wn += 0.5 * dt * (prev_w + wsum)
            prev_c0 = f0
            prev_c1 = f1
            prev_p = psum
            prev_w = wsum
            if s == S - 1:
                break
            # RK4 step to s + 1 with stage rates at e, e + 1 (midpoint), e + 2.
            for stage in range(4):
                if stage == 0:
                    ee = e
                    for m in range(M):
                        tmp[m] = Om[m]
                elif stage == 3:
                    ee = e + 2
                    for m in range(M):
                        tmp[m] = Om[m] + dt * K[2, m]
                else:
                    ee = e + 1
                    for m in range(M):
                        tmp[m] = Om[m] + 0.5 * dt * K[stage - 1, m]
                wS = W_[ee]
                wdS = WD[ee]
                _rw_rhs(wS, wdS, tmp, I_RW, Gs, Gp, I_ws, us, Lr)
                for m in range(M):
                    K[stage, m] = us[m] / I_ws - (
                        Gs[0, m] * wdS[0] + Gs[1, m] * wdS[1] + Gs[2, m] * wdS[2]
                    )
            for m in range(M):
                Om[m] += dt * (K[0, m] + 2.0 * K[1, m] + 2.0 * K[2, m] + K[3, m]) / 6.0
    if only == 2:
        c0 = 0.0
        ep = 0.0
        wn = 0.0
    out[0] = c0
    out[1] = c1
    out[2] = ep
    out[3] = wn


@njit(cache=True)
def _end_rate(s: np.ndarray, w: np.ndarray, sd: np.ndarray) -> None:  # pragma: no cover
    """Sigma' = (1/4) B(s) w (eq. 3) of the stored set s."""
    ss = s[0] * s[0] + s[1] * s[1] + s[2] * s[2]
    g = 1.0 - ss
    sw = s[0] * w[0] + s[1] * w[1] + s[2] * w[2]
    sd[0] = 0.25 * (g * w[0] + 2.0 * (s[1] * w[2] - s[2] * w[1]) + 2.0 * s[0] * sw)
    sd[1] = 0.25 * (g * w[1] + 2.0 * (s[2] * w[0] - s[0] * w[2]) + 2.0 * s[1] * sw)
    sd[2] = 0.25 * (g * w[2] + 2.0 * (s[0] * w[1] - s[1] * w[0]) + 2.0 * s[2] * sw)


@njit(cache=True)
def fit_path(
    raw: np.ndarray, omega_0: np.ndarray, omega_q: np.ndarray, par: PathParams
) -> tuple[np.ndarray, np.ndarray, int, np.ndarray]:  # pragma: no cover
    """Store, time and fit one waypoint path: ``(knots, ctrl, p, t)`` (``t`` the tags, s)."""
    n_pts = raw.shape[0]
    stored = np.empty((n_pts, 3))
    store_waypoints_into(raw, stored)
    t = np.empty(n_pts)
    waypoint_times_into(stored, par.omega_avg, par.time_law, t)
    sd0 = np.empty(3)
    sdq = np.empty(3)
    _end_rate(stored[0], omega_0, sd0)
    _end_rate(stored[n_pts - 1], omega_q, sdq)
    U, ctrl, p = fit(stored, t, sd0, sdq, par.lsq, par.n_ctrl)
    return U, ctrl, p, t


@njit(cache=True)
def path_costs(
    raw: np.ndarray,
    m: CostArgs,
    i_state: int,
    out: np.ndarray,
    state: np.ndarray,
) -> None:  # pragma: no cover
    """Store, time, fit and cost one waypoint path (the whole hot path).

    ``raw`` (q+1, 3) waypoints as on the grid; ``m`` the scenario (:class:`CostArgs`);
    ``i_state`` the waypoint whose time the ``state`` output refers to.
    """
    par = m.par
    U, ctrl, p, t = fit_path(raw, m.omega_0, m.omega_q, par)
    T = t[raw.shape[0] - 1]
    trajectory_costs(
        U,
        ctrl,
        p,
        T,
        m.I_B,
        m.I_RW,
        m.Gs,
        m.Gp,
        par.I_ws,
        m.Omega0,
        par.rk4,
        par.samples,
        t[i_state],
        par.only,
        out,
        state,
    )


@njit(cache=True, inline="always")
def c2_mix(E_plus: float, W_net: float, eta: float) -> float:  # pragma: no cover - compiled
    """``C2(eta) = (1 - eta) E_plus + eta W_net``: :func:`attgym.core.dynamics.c2_from_parts`."""
    return (1.0 - eta) * E_plus + eta * W_net


@njit(cache=True)
def prefix_buffer(prefix: np.ndarray, extra: int) -> np.ndarray:  # pragma: no cover
    """A (L + extra, 3) path buffer whose first L rows are ``prefix`` (L, 3)."""
    L = prefix.shape[0]
    buf = np.empty((L + extra, 3))
    for i in range(L):
        for c in range(3):
            buf[i, c] = prefix[i, c]
    return buf


@njit(cache=True)
def extension_costs(
    prefix: np.ndarray,
    cands: np.ndarray,
    goal: np.ndarray,
    cand_is_goal: np.ndarray,
    m: CostArgs,
    out: np.ndarray,
) -> None:  # pragma: no cover
    """Costs of ``prefix + [cand] + [goal]`` for every candidate (effort A*'s batch).

    ``out`` has shape (C, 4). Where ``cand_is_goal[c]`` the goal is not appended twice.
    """
    L = prefix.shape[0]
    M = m.Gs.shape[1]
    buf = prefix_buffer(prefix, 2)
    state = np.empty(3 + M)
    res = np.empty(4)
    for k in range(cands.shape[0]):
        for c in range(3):
            buf[L, c] = cands[k, c]
            buf[L + 1, c] = goal[c]
        n_pts = L + 1 if cand_is_goal[k] else L + 2
        path_costs(buf[:n_pts], m, 0, res, state)
        for j in range(4):
            out[k, j] = res[j]


@njit(cache=True)
def completion_path(
    buf: np.ndarray, L: int, cand: int, sigma: np.ndarray, next_hop: np.ndarray, goal: int
) -> int:  # pragma: no cover
    """Write ``cand`` and its ``next_hop`` chain to ``goal`` into ``buf[L:]``; return the end.

    ``buf`` (L + K, 3) holds the prefix in its first ``L`` rows; the chain stops at the
    goal (or when ``buf`` is full, which a shortest-path tree never reaches).
    """
    n_pts = L
    j = cand
    while True:
        for c in range(3):
            buf[n_pts, c] = sigma[j, c]
        n_pts += 1
        if j == goal or n_pts == buf.shape[0]:
            return n_pts
        j = next_hop[j]


@njit(cache=True)
def completion_costs(
    prefix: np.ndarray,
    cands: np.ndarray,
    sigma: np.ndarray,
    next_hop: np.ndarray,
    goal: int,
    m: CostArgs,
    out: np.ndarray,
) -> None:  # pragma: no cover
    """Costs of ``prefix + [cand] + completion(cand)`` for every candidate node.

    ``cands`` (C,) node indices into ``sigma`` (K, 3); the completion follows
    ``next_hop`` (K,) from the candidate to node ``goal`` (``next_hop[goal]`` unused;
    every candidate must lead to the goal). ``out`` has shape (C, 4).
    """
    L = prefix.shape[0]
    M = m.Gs.shape[1]
    buf = prefix_buffer(prefix, sigma.shape[0])
    state = np.empty(3 + M)
    res = np.empty(4)
    for k in range(cands.shape[0]):
        n_pts = completion_path(buf, L, cands[k], sigma, next_hop, goal)
        path_costs(buf[:n_pts], m, 0, res, state)
        for j in range(4):
            out[k, j] = res[j]

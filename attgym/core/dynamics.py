"""Reaction-wheel dynamics along a reference trajectory and the costs C0, C1, C2.

Pure NumPy reference implementation of paper section 3-4 (eqs. 15-29) with the
corrections of docs/design.md §5; vectorised over the time samples.

Beside the references are their compiled twins (numba), which compute the same numbers
one sample at a time: :func:`_euler_norm` (the norm of :func:`euler_torque`),
:func:`_euler_torques_into` (:func:`euler_torque` of the nodes of a panel),
:func:`_rw_rhs` (:func:`wheel_torques`), :func:`c2_mix` (:func:`c2_from_parts`) and
:func:`trajectory_costs`, which integrates ``C0, C1, E_plus, W_net`` of a fitted
trajectory: with the exact wheel speeds of :func:`wheel_speeds_exact` and the composite
Gauss-Legendre rule of :mod:`attgym.core.quadrature`, or with the paper's RK4
(:func:`wheel_speeds_rk4`) and the trapezoid rule. The tests hold its costs to those of
:func:`attgym.model.costs.evaluate_path` to 1e-12. The compiled functions take float64,
C-contiguous arrays and check no inputs.

Symbols: ``I_B`` (3, 3) hub inertia, kg m^2; ``Gs_B`` (3, M) unit spin axes in B;
``I_ws``/``I_wt`` wheel spin/transverse inertia, kg m^2; ``Omega`` (..., M) wheel speeds
relative to the body, rad/s; ``u_s`` (..., M) motor torques, N m; ``W`` (..., M) motor
powers, W.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from attgym.core.bspline import N_POINT_ROWS, _point, points_into, to_pp
from attgym.core.mrp import mrp_dcm, mrp_to_dcm
from attgym.core.quadrature import FINE_SUB, GL_MAX, GL_X, N_FINE_ROWS, _panel_integrals

FloatArray = NDArray[np.float64]


def rw_inertia(I_B: FloatArray, Gs_B: FloatArray, I_wt: float) -> FloatArray:
    """``[I_RW] = [I] + sum_i I_wt (g_t g_t^T + g_g g_g^T)`` (eq. 17).

    With ``g_t g_t^T + g_g g_g^T = I - g_s g_s^T`` this is
    ``I_B + I_wt (M I - Gs Gs^T)``.

    Parameters
    ----------
    I_B : ndarray, shape (3, 3)
    Gs_B : ndarray, shape (3, M)
    I_wt : float

    Returns
    -------
    ndarray, shape (3, 3), kg m^2
    """
    M = Gs_B.shape[1]
    return I_B + I_wt * (M * np.eye(3) - Gs_B @ Gs_B.T)


def min_norm_map(Gs_B: FloatArray) -> FloatArray:
    """Minimum-norm torque distribution ``Gs^+ = Gs^T (Gs Gs^T)^-1`` (eq. 19).

    Returns
    -------
    ndarray, shape (M, 3)
    """
    return Gs_B.T @ np.linalg.inv(Gs_B @ Gs_B.T)


def total_momentum_N(
    sigma_BN: FloatArray,
    omega_BN_B: FloatArray,
    Omega: FloatArray,
    I_RW: FloatArray,
    Gs_B: FloatArray,
    I_ws: float,
) -> FloatArray:
    """System angular momentum in N, ``[BN]^T (I_RW omega + Gs h_s)`` (eqs. 16, 18).

    Parameters
    ----------
    sigma_BN, omega_BN_B : ndarray, shape (..., 3)
    Omega : ndarray, shape (..., M)

    Returns
    -------
    ndarray, shape (..., 3), N m s
    """
    h_s = I_ws * (np.einsum("im,...i->...m", Gs_B, omega_BN_B) + Omega)
    H_B = np.einsum("ij,...j->...i", I_RW, omega_BN_B) + np.einsum("im,...m->...i", Gs_B, h_s)
    return np.einsum("...ji,...j->...i", mrp_to_dcm(sigma_BN), H_B)


def kinetic_energy(
    omega_BN_B: FloatArray, Omega: FloatArray, I_RW: FloatArray, Gs_B: FloatArray, I_ws: float
) -> FloatArray:
    """``K = 1/2 omega^T I_RW omega + 1/2 I_ws |Gs^T omega + Omega|^2`` (docs/design.md §5), J."""
    v = np.einsum("im,...i->...m", Gs_B, omega_BN_B) + Omega
    return 0.5 * np.einsum("...i,ij,...j->...", omega_BN_B, I_RW, omega_BN_B) + 0.5 * I_ws * np.sum(
        v * v, axis=-1
    )


def euler_torque(I_B: FloatArray, omega: FloatArray, omega_dot: FloatArray) -> FloatArray:
    """``L = [I] omega' + omega x [I] omega`` (eq. 15), shape (..., 3), N m."""
    return np.einsum("ij,...j->...i", I_B, omega_dot) + np.cross(
        omega, np.einsum("ij,...j->...i", I_B, omega)
    )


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
def _euler_torques_into(
    I_B: np.ndarray, P: np.ndarray, n: int, F: np.ndarray
) -> None:  # pragma: no cover
    """Euler torques ``L = [I] omega' + omega x [I] omega`` (eq. 15) of ``n`` states.

    ``P`` holds the states column by column (:func:`attgym.core.bspline.points_into`:
    ``omega`` in rows 3-5, ``omega_dot`` in rows 6-8); ``F[0:3, e]`` receives ``L`` of
    column ``e``, N m (the arithmetic of :func:`_euler_norm`, without the norm).
    """
    for e in range(n):
        w0 = P[3, e]
        w1 = P[4, e]
        w2 = P[5, e]
        i0, i1, i2 = _mv(I_B, w0, w1, w2)
        l0, l1, l2 = _mv(I_B, P[6, e], P[7, e], P[8, e])
        F[0, e] = l0 + w1 * i2 - w2 * i1
        F[1, e] = l1 + w2 * i0 - w0 * i2
        F[2, e] = l2 + w0 * i1 - w1 * i0


def wheel_torques(
    omega: FloatArray,
    omega_dot: FloatArray,
    Omega: FloatArray,
    I_RW: FloatArray,
    Gs_B: FloatArray,
    Gs_pinv: FloatArray,
    I_ws: float,
) -> FloatArray:
    """Minimum-norm motor torques (eq. 19).

    ``u_s = -Gs^+ (I_RW omega' + omega x (I_RW omega + Gs h_s))``, shape (..., M), N m.
    """
    h_s = I_ws * (np.einsum("im,...i->...m", Gs_B, omega) + Omega)
    H_B = np.einsum("ij,...j->...i", I_RW, omega) + np.einsum("im,...m->...i", Gs_B, h_s)
    L_r = np.einsum("ij,...j->...i", I_RW, omega_dot) + np.cross(omega, H_B)
    return -np.einsum("mi,...i->...m", Gs_pinv, L_r)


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


def wheel_speed_rate(
    omega: FloatArray,
    omega_dot: FloatArray,
    Omega: FloatArray,
    I_RW: FloatArray,
    Gs_B: FloatArray,
    Gs_pinv: FloatArray,
    I_ws: float,
) -> FloatArray:
    """``Omega' = f(t, Omega)`` of eq. 22 (eq. 19 into eq. 20), rad/s^2."""
    u_s = wheel_torques(omega, omega_dot, Omega, I_RW, Gs_B, Gs_pinv, I_ws)
    return u_s / I_ws - np.einsum("im,...i->...m", Gs_B, omega_dot)


def wheel_speeds_exact(
    sigma_BN: FloatArray,
    omega: FloatArray,
    sigma_BN_0: FloatArray,
    omega_0: FloatArray,
    Omega_0: FloatArray,
    I_RW: FloatArray,
    Gs_B: FloatArray,
    Gs_pinv: FloatArray,
    I_ws: float,
) -> FloatArray:
    """Wheel speeds from momentum conservation (docs/design.md §5, method "exact").

    With the minimum-norm mapping every wheel acceleration lies in the row space of
    ``Gs``, so ``Omega(t) = Omega_0 + Gs^+ (Gs Omega(t) - Gs Omega_0)`` with
    ``Gs Omega(t) = ([BN] H_N - I_RW omega)/I_ws - Gs Gs^T omega``; ``H_N`` is fixed by
    the initial state. No sequential loop.

    Parameters
    ----------
    sigma_BN, omega : ndarray, shape (S, 3)
        Attitude and body rate samples.
    sigma_BN_0, omega_0 : ndarray, shape (3,)
        Initial attitude and body rate.
    Omega_0 : ndarray, shape (M,)
        Initial wheel speeds.

    Returns
    -------
    ndarray, shape (S, M), rad/s
    """
    H_N = total_momentum_N(sigma_BN_0, omega_0, Omega_0, I_RW, Gs_B, I_ws)
    H_B = np.einsum("...ij,j->...i", mrp_to_dcm(sigma_BN), H_N)
    GsOm = (H_B - omega @ I_RW.T) / I_ws - omega @ (Gs_B @ Gs_B.T).T
    return Omega_0 + (GsOm - Gs_B @ Omega_0) @ Gs_pinv.T


def wheel_speeds_rk4(
    omega_stages: FloatArray,
    omega_dot_stages: FloatArray,
    dt: float,
    Omega_0: FloatArray,
    I_RW: FloatArray,
    Gs_B: FloatArray,
    Gs_pinv: FloatArray,
    I_ws: float,
) -> FloatArray:
    """The paper's RK4 integration of eq. 22 (eqs. 23-24) on a uniform grid.

    Parameters
    ----------
    omega_stages, omega_dot_stages : ndarray, shape (2 S - 1, 3)
        Body rate and acceleration at the samples and at the midpoints between them
        (even rows: samples, odd rows: midpoints), from the spline.
    dt : float
        Step, s.
    Omega_0 : ndarray, shape (M,)

    Returns
    -------
    ndarray, shape (S, M)
    """
    S = (omega_stages.shape[0] + 1) // 2
    out = np.empty((S, Omega_0.shape[0]))
    Om = np.array(Omega_0, dtype=np.float64)
    out[0] = Om

    def f(e: int, x: FloatArray) -> FloatArray:
        return wheel_speed_rate(omega_stages[e], omega_dot_stages[e], x, I_RW, Gs_B, Gs_pinv, I_ws)

    for s in range(S - 1):
        e = 2 * s
        k1 = f(e, Om)
        k2 = f(e + 1, Om + 0.5 * dt * k1)
        k3 = f(e + 1, Om + 0.5 * dt * k2)
        k4 = f(e + 2, Om + dt * k3)
        Om = Om + dt * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
        out[s + 1] = Om
    return out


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
        per_span = -(-samples // (n_spans * GL_MAX))
        n_panels = n_spans * per_span
        base = samples // n_panels
        extra = samples - base * n_panels
        if base < 3:
            base = 3
            extra = 0
        F = np.empty((n_comp, GL_MAX))
        V = np.empty((2 * GL_MAX + 1, max(M, 1)))
        cw = np.empty(GL_MAX)
        E = np.empty((N_FINE_ROWS, FINE_SUB * GL_MAX // 2))
        uu = np.empty(GL_MAX)
        P = np.empty((2 * N_POINT_ROWS, GL_MAX))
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
                for e in range(g):
                    uu[e] = ua + hu * GL_X[g, e]
            else:
                if not wheels:
                    break
                hu = 0.0
                g = 1
                uu[0] = t_state / T
            points_into(brk, coef, p, T, uu, g, P)
            _euler_torques_into(I_B, P, g, F)
            if wheels:
                for e in range(g):
                    w0 = P[3, e]
                    w1 = P[4, e]
                    w2 = P[5, e]
                    a0 = P[6, e]
                    a1 = P[7, e]
                    a2 = P[8, e]
                    for c in range(3):
                        pt[c] = P[c, e]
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
                    F[3, e] = l0
                    F[4, e] = l1
                    F[5, e] = l2
                    for m in range(M):
                        om = Omega0[m] + Gp[m, 0] * d0 + Gp[m, 1] * d1 + Gp[m, 2] * d2
                        um = -(Gp[m, 0] * l0 + Gp[m, 1] * l1 + Gp[m, 2] * l2)
                        F[6 + m, e] = um * om
                        if ip == n_panels:
                            state[3 + m] = om
                    if ip == n_panels:
                        state[0] = w0
                        state[1] = w1
                        state[2] = w2
            if ip < n_panels:
                _panel_integrals(F, g, n_comp, hu * T, V, cw, E, acc, only)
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


def c2_from_parts(E_plus: Any, W_net: Any, eta: float) -> Any:
    """``C2(eta) = (1 - eta) E_plus + eta W_net`` (eq. 29 rewritten, docs/design.md §5).

    ``(1 + eta)/2 W + (1 - eta)/2 |W| = (1 - eta) max(W, 0) + eta W``, integrated. The one
    place the mix is written: floats or arrays (the environment's and the planner's
    parts arrays).
    """
    return (1.0 - eta) * E_plus + eta * W_net


@njit(cache=True, inline="always")
def c2_mix(E_plus: float, W_net: float, eta: float) -> float:  # pragma: no cover - compiled
    """``C2(eta) = (1 - eta) E_plus + eta W_net``, compiled: :func:`c2_from_parts`."""
    return (1.0 - eta) * E_plus + eta * W_net

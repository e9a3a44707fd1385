"""Reaction-wheel dynamics along a reference trajectory and the costs C0, C1, C2.

Pure NumPy reference implementation of paper section 3-4 (eqs. 15-29) with the
corrections of docs/design.md §5; vectorised over the time samples. The compiled hot path in
:mod:`attgym.core.kernels` computes the same numbers and is tested against this module.

Symbols: ``I_B`` (3, 3) hub inertia, kg m^2; ``Gs_B`` (3, M) unit spin axes in B;
``I_ws``/``I_wt`` wheel spin/transverse inertia, kg m^2; ``Omega`` (..., M) wheel speeds
relative to the body, rad/s; ``u_s`` (..., M) motor torques, N m; ``W`` (..., M) motor
powers, W.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from attgym.core.mrp import mrp_to_dcm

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


def c2_from_parts(E_plus: Any, W_net: Any, eta: float) -> Any:
    """``C2(eta) = (1 - eta) E_plus + eta W_net`` (eq. 29 rewritten, docs/design.md §5).

    ``(1 + eta)/2 W + (1 - eta)/2 |W| = (1 - eta) max(W, 0) + eta W``, integrated. The one
    place the mix is written: floats or arrays (the environment's and the planner's
    parts arrays).
    """
    return (1.0 - eta) * E_plus + eta * W_net

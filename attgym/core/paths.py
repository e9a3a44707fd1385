"""Compiled hot path: fit and cost whole waypoint paths, one path or a batch of candidates.

The planner evaluates one trajectory per candidate neighbour and the environment one
per step, hundreds of thousands of times, so this path is compiled with numba
(docs/design.md §4 allows it; scipy's fit alone costs about 150 us). Its entry points
chain the compiled twins that sit beside their readable references:

* :func:`fit_path` stores, times and fits one path (:mod:`attgym.core.bspline`,
  eqs. 10-14);
* :func:`path_costs` also integrates its costs (:mod:`attgym.core.dynamics` and
  :mod:`attgym.core.quadrature`, eqs. 15-29);
* :func:`extension_costs` and :func:`completion_costs` cost a batch of candidate paths
  that share a prefix (:func:`prefix_buffer`, :func:`completion_path`).

The tests hold them to the references to 1e-12.

No input checks happen here: callers validate at the public edge (scipy's
``construct_fast`` idea). Arrays are float64 and C-contiguous.

The scalar settings shared by all entry points are one :class:`PathParams` (a named
tuple, passed to the compiled functions as a struct): ``omega_avg``; ``time_law`` 0 =
chord, 1 = rate; ``lsq`` 0/1; ``n_ctrl`` <= 0 for the default; ``rk4`` 0 = exact wheel
speeds with composite Gauss-Legendre quadrature at ``max(samples, 3 panels)`` nodes
(the rule of :func:`attgym.core.quadrature.quadrature_panels` and
:func:`attgym.core.quadrature.panel_integrals`), 1 = RK4 with the trapezoid rule at
``samples`` uniform samples; ``I_ws`` the wheels' spin inertia; ``only`` the parts
integrated (:func:`attgym.core.dynamics.trajectory_costs`): 0 all, 1 C0 alone, 2 C1
alone. :func:`extension_costs` and :func:`completion_costs` call the same
:func:`path_costs`, so every cost here uses the same rule.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from attgym.core.bspline import fit, store_waypoints_into, waypoint_times_into
from attgym.core.dynamics import trajectory_costs
from attgym.core.mrp import _end_rate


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

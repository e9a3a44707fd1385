"""Evaluate a waypoint path: trajectory, wheel dynamics, costs (paper eqs. 15-29).

Two paths compute the same numbers:

* :func:`evaluate_path` - the readable reference on scipy/NumPy that also returns the
  time series; for users, reports and tests.
* :class:`CostModel` - the compiled hot path (:mod:`attgym.core.kernels`) that the
  planner and the environment call for every candidate and step; costs only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.polynomial import legendre as leg
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq

from attgym.constants import COST_NAMES as COST_NAMES
from attgym.core import dynamics as dyn
from attgym.core import kernels
from attgym.core.mrp import mrp_distance, mrp_switch
from attgym.model.certification import reported_margin_deg
from attgym.model.limits import is_integer
from attgym.model.scenario import Scenario
from attgym.model.trajectory import Trajectory

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Most uniform samples of an evaluation's time series (``samples``; 100 000 rows of
#: ``3 + 3 + 3 + 3 * M`` columns are about 50 MB of CSV).
MAX_SERIES_SAMPLES = 100_000

#: Fewest constraint-check samples per waypoint interval (``check_samples``): the
#: boresight turns by at most a few degrees between two samples, so no cone is skipped.
MIN_CHECK_SAMPLES_PER_SEGMENT = 20

#: Default constraint-check samples (more on paths of over 100 waypoint intervals).
DEFAULT_CHECK_SAMPLES = 2001


class NonFiniteResultError(ValueError):
    """A cost, energy or time series came out NaN or infinite (never reported as a result)."""


def check_samples_for(n_waypoints: int, check_samples: int | None = None) -> int:
    """The constraint-check samples of a path, validated (``check_samples`` rule).

    Parameters
    ----------
    n_waypoints : int
        Waypoints of the path, ``k >= 2``.
    check_samples : int, optional
        Requested samples; default ``max(DEFAULT_CHECK_SAMPLES, minimum)``.

    Returns
    -------
    int

    Raises
    ------
    TypeError
        If ``check_samples`` is not an integer.
    ValueError
        If it is below the minimum ``MIN_CHECK_SAMPLES_PER_SEGMENT * (k - 1) + 1``, which
        samples every interval between two waypoints densely enough that a violation
        between them is not missed.
    """
    minimum = MIN_CHECK_SAMPLES_PER_SEGMENT * (int(n_waypoints) - 1) + 1
    if check_samples is None:
        return max(DEFAULT_CHECK_SAMPLES, minimum)
    if not is_integer(check_samples):
        raise TypeError(f"check_samples must be an integer, got {check_samples!r}")
    if check_samples < minimum:
        raise ValueError(
            f"check_samples={check_samples} is too few for a path of {n_waypoints} waypoints: "
            f"at least {MIN_CHECK_SAMPLES_PER_SEGMENT} per waypoint interval, i.e. "
            f"{minimum}, so that no violation between waypoints is missed"
        )
    return int(check_samples)


@dataclass(frozen=True)
class Evaluation:
    """Costs and time series of one trajectory (docs/design.md §9).

    Attributes
    ----------
    costs : dict
        ``{"C0": N m s, "C1": N m s, "C2": J}``, C2 at the scenario's ``eta``.
    E_plus : float
        Positive motor work ``sum_i int max(W_i, 0) dt``, J.
    W_net : float
        Net motor work ``sum_i int W_i dt``, J (equals ``K(T) - K(0)``).
    K0, KT : float
        Kinetic energy of hub and wheels at start and end, J.
    t : ndarray, shape (S,)
        Uniform sample times, s.
    sigma : ndarray, shape (S, 3)
        Attitude, short MRP sets.
    omega, omega_dot : ndarray, shape (S, 3)
        Body rate and acceleration in B, rad/s and rad/s^2.
    Omega : ndarray, shape (S, M)
        Wheel speeds relative to the body, rad/s.
    u_s : ndarray, shape (S, M)
        Motor torques (eq. 19), N m.
    W : ndarray, shape (S, M)
        Motor powers (eq. 25), W.
    trajectory : Trajectory
    min_margin_deg : float
        Worst constraint margin of the continuous curve, deg, certified: positive
        exactly when the whole curve keeps every constraint
        (:func:`attgym.model.certification.reported_margin_deg`; ``inf`` without constraints).
    """

    costs: dict[str, float]
    E_plus: float
    W_net: float
    K0: float
    KT: float
    t: FloatArray
    sigma: FloatArray
    omega: FloatArray
    omega_dot: FloatArray
    Omega: FloatArray
    u_s: FloatArray
    W: FloatArray
    trajectory: Trajectory
    min_margin_deg: float

    @property
    def compliant(self) -> bool:
        """Whether the continuous curve satisfies every constraint."""
        return self.min_margin_deg > 0.0

    def c2(self, eta: float) -> float:
        """C2 at another regeneration efficiency, J (docs/design.md §5)."""
        return dyn.c2_from_parts(self.E_plus, self.W_net, eta)


def quadrature_panels(knots: FloatArray, samples: int) -> tuple[FloatArray, FloatArray, IntArray]:
    """Panels of the composite Gauss-Legendre rule of method "exact" (docs/design.md §5).

    Every non-empty knot span is split into ``P = ceil(samples / (spans * 48))`` equal
    panels; the ``n = spans * P`` panels share ``max(samples, 3 n)`` nodes, the first
    ``samples mod n`` panels one more than the others (at least 3, at most 48 each).
    The integrands are smooth inside a knot span, so they are smooth on every panel.

    Parameters
    ----------
    knots : ndarray
        Clamped knot vector in ``u = t / T``.
    samples : int
        Requested number of nodes (the scenario's ``samples``).

    Returns
    -------
    ua, ub : ndarray, shape (n,)
        Panel ends in ``u``.
    order : ndarray of int64, shape (n,)
        Nodes of each panel.
    """
    brk = np.unique(knots)
    spans = brk.size - 1
    per_span = -(-samples // (spans * kernels.GL_MAX))
    n = spans * per_span
    base, extra = divmod(samples, n)
    if base < 3:
        base, extra = 3, 0
    frac = np.arange(per_span + 1) / per_span
    edges = brk[:-1, None] + np.diff(brk)[:, None] * frac[None, :]
    order = np.full(n, base, dtype=np.int64)
    order[:extra] += 1
    return edges[:, :-1].ravel(), edges[:, 1:].ravel(), order


def quadrature_nodes(knots: FloatArray, samples: int, T: float) -> tuple[FloatArray, FloatArray]:
    """Nodes and weights of the composite Gauss-Legendre rule (method "exact").

    The nodes of :func:`quadrature_panels`, panel after panel: the times at which the
    trajectory, the wheel speeds and the torques are evaluated for the cost integrals.
    The weights integrate smooth integrands (``W_net``); the costs themselves are
    integrated by :func:`panel_integrals`.

    Returns
    -------
    t, w : ndarray, shape (max(samples, 3 panels),)
        Nodes in s and weights in s.
    """
    ua, ub, order = quadrature_panels(knots, samples)
    x = np.concatenate([kernels.GL_X[g, :g] for g in order])
    w = np.concatenate([kernels.GL_W[g, :g] for g in order])
    h = np.repeat(ub - ua, order)
    return (np.repeat(ua, order) + h * x) * T, h * w * T


def _positive_part(c: FloatArray, xi: FloatArray) -> float:
    """``int_{-1}^{1} max(p, 0) dxi`` of the Legendre series ``c``.

    The roots of ``p`` are located (``brentq``) in every bracket where its sign changes
    between consecutive points ``xi`` (ascending, from -1 to 1); ``p`` is integrated
    exactly (``legint``) on the pieces where it is positive. Roots that come in pairs
    between two points are not seen: their lobe is below the interpolation error.
    """
    v = leg.legval(xi, c)
    pos = v > 0.0
    ends = [-1.0]
    signs = [bool(pos[0])]
    for j in np.nonzero(pos[:-1] != pos[1:])[0]:
        ends.append(brentq(leg.legval, xi[j], xi[j + 1], args=(c,), xtol=1e-13))
        signs.append(bool(pos[j + 1]))
    ends.append(1.0)
    A = leg.legval(np.array(ends), leg.legint(c, lbnd=-1.0))
    return math.fsum(float(b - a) for a, b, up in zip(A[:-1], A[1:], signs, strict=True) if up)


def panel_integrals(
    L0: FloatArray, Lr: FloatArray, W: FloatArray, h: float
) -> tuple[float, float, float, float]:
    """``C0, C1, E_plus, W_net`` of one panel from the integrands at its ``g`` nodes.

    The rule (docs/design.md §5), the same in :mod:`attgym.core.kernels`: the
    torques ``L0`` and ``L_r`` and the powers ``W`` are smooth on a panel, so each
    component is replaced by its interpolating polynomial of degree ``g - 1`` through
    the nodes. ``W_net`` is the Gauss-Legendre sum. The norms ``|L0|``, ``|L_r|`` are not
    smooth where a torque nearly vanishes, so they are integrated from the interpolants
    by the order-``g`` rule on ``FINE_SUB`` equal sub-panels (``kernels.fine_points``).
    ``max(W_i, 0)`` has a kink where ``W_i`` changes sign: its interpolant is integrated
    exactly between its roots, bracketed by the sign changes over the panel ends, the
    nodes and the midpoints between them (``kernels.bracket_points``).

    Parameters
    ----------
    L0, Lr : ndarray, shape (g, 3)
        Euler torque (eq. 15) and wheel torque ``Gs u_s`` (eq. 27) at the nodes, N m.
    W : ndarray, shape (g, M)
        Motor powers at the nodes, W.
    h : float
        Panel length, s.

    Returns
    -------
    C0, C1, E_plus, W_net : float
        N m s, N m s, J, J.
    """
    g = L0.shape[0]
    xi = 2.0 * kernels.GL_X[g, :g] - 1.0
    wg = kernels.GL_W[g, :g]
    coef = np.asarray(
        np.linalg.solve(leg.legvander(xi, g - 1), np.hstack([L0, Lr, W])), dtype=np.float64
    )
    fine = leg.legval(kernels.fine_points(g), coef[:, :6]).T  # (FINE_SUB g, 6)
    wf = h * np.tile(wg, kernels.FINE_SUB) / kernels.FINE_SUB
    C0 = float(wf @ np.linalg.norm(fine[:, 0:3], axis=1))
    C1 = float(wf @ np.linalg.norm(fine[:, 3:6], axis=1))
    xb = kernels.bracket_points(g)
    E_plus = 0.5 * h * math.fsum(_positive_part(coef[:, 6 + m], xb) for m in range(W.shape[1]))
    W_net = float(h * wg @ W.sum(axis=1))
    return C0, C1, E_plus, W_net


def _series(
    scenario: Scenario, traj: Trajectory, t: FloatArray, method: str, Omega_0: FloatArray
) -> tuple[FloatArray, ...]:
    sc = scenario.spacecraft
    s, _, _, w, wd = traj.states(t)
    if method == "exact":
        s0, _, _, w0, _ = traj.states(np.zeros(1))
        Om = dyn.wheel_speeds_exact(
            s, w, s0[0], w0[0], Omega_0, sc.I_RW, sc.Gs_B_array, sc.Gs_pinv, sc.I_ws
        )
    else:
        tt = np.linspace(0.0, traj.T, 2 * t.size - 1)
        _, _, _, ws, wds = traj.states(tt)
        Om = dyn.wheel_speeds_rk4(
            ws, wds, t[1] - t[0], Omega_0, sc.I_RW, sc.Gs_B_array, sc.Gs_pinv, sc.I_ws
        )
    u_s = dyn.wheel_torques(w, wd, Om, sc.I_RW, sc.Gs_B_array, sc.Gs_pinv, sc.I_ws)
    return s, w, wd, Om, u_s, u_s * Om


_SERIES = ("t", "sigma", "omega", "omega_dot", "Omega", "u_s", "W")


def _check_endpoints(scenario: Scenario, wp: FloatArray) -> None:
    if wp.ndim != 2 or wp.shape[1] != 3:
        raise ValueError(f"waypoints must have shape (k, 3), got {wp.shape}")
    if wp.shape[0] < 2:
        raise ValueError(f"a path needs at least two waypoints (start and goal), got {wp.shape[0]}")
    if not np.all(np.isfinite(wp)):
        raise ValueError("waypoints must be finite (found NaN or inf)")
    for k, (name, ref) in enumerate(
        (("start", scenario.sigma_start), ("goal", scenario.sigma_goal))
    ):
        i = 0 if k == 0 else -1
        d = float(mrp_distance(wp[i], ref))
        if d > 1e-9:
            raise ValueError(
                f"waypoints[{i}] = {wp[i].tolist()} is not the scenario's {name} attitude "
                f"{ref.tolist()} (distance {d:.3g}); a path runs from start to goal"
            )


def evaluate_path(
    scenario: Scenario,
    waypoints: ArrayLike,
    samples: int | None = None,
    wheel_method: str | None = None,
    check_samples: int | None = None,
) -> Evaluation:
    """Fit the trajectory through ``waypoints`` and evaluate it (docs/design.md §9).

    Parameters
    ----------
    scenario : Scenario
        Spacecraft, boundary states and settings.
    waypoints : array_like, shape (k, 3)
        The path, from the start attitude to the goal attitude (``k >= 2``).
    samples : int, optional
        Default ``scenario.samples``. Method "exact": the costs are integrated from the
        integrands at the ``max(samples, 3 panels)`` nodes of :func:`quadrature_nodes`
        (:func:`panel_integrals`); "rk4": at ``samples`` uniform samples. Also the number
        of uniform samples of the returned time series, 10 .. :data:`MAX_SERIES_SAMPLES`.
    wheel_method : {"exact", "rk4"}, optional
        Default ``scenario.wheel_method``.
    check_samples : int, optional
        Validated for compatibility (at least :data:`MIN_CHECK_SAMPLES_PER_SEGMENT` per
        waypoint interval, plus one; :func:`check_samples_for`), but no longer decides the
        margin: the continuous curve's margin is certified
        (:func:`attgym.model.certification.reported_margin_deg`, docs/design.md §5.7).

    Returns
    -------
    Evaluation

    Raises
    ------
    ValueError
        On waypoints that do not run from start to goal, ``samples`` or
        ``check_samples`` out of range, an unknown ``wheel_method``;
        :class:`NonFiniteResultError` if a cost or series is not finite.
    """
    wp = np.asarray(waypoints, dtype=np.float64)
    _check_endpoints(scenario, wp)
    if samples is not None and not is_integer(samples):
        raise TypeError(f"samples must be an integer, got {samples!r}")
    S = scenario.samples if samples is None else int(samples)
    if not 10 <= S <= MAX_SERIES_SAMPLES:
        raise ValueError(f"samples must be an integer in [10, {MAX_SERIES_SAMPLES}], got {S}")
    check_samples_for(wp.shape[0], check_samples)  # validated (compatibility)
    method = scenario.wheel_method if wheel_method is None else wheel_method
    if method not in ("exact", "rk4"):
        raise ValueError(f"wheel_method must be 'exact' or 'rk4', got {method!r}")
    traj = Trajectory.for_scenario(scenario, wp)
    sc = scenario.spacecraft
    Om0 = np.array(scenario.Omega_start)
    t_u = traj.uniform_times(S)
    s, w, wd, Om, u_s, W = _series(scenario, traj, t_u, method, Om0)
    if method == "exact":
        ua, ub, order = quadrature_panels(traj.knots, S)
        tq, _ = quadrature_nodes(traj.knots, S, traj.T)
        _, wq_, wdq, _, usq, Wq = _series(scenario, traj, tq, "exact", Om0)
        L0 = dyn.euler_torque(sc.I_B_array, wq_, wdq)
        Lr = usq @ sc.Gs_B_array.T
        parts = np.zeros(4)
        first = np.concatenate([[0], np.cumsum(order)])
        for k in range(order.size):
            i = slice(first[k], first[k + 1])
            parts += panel_integrals(L0[i], Lr[i], Wq[i], (ub[k] - ua[k]) * traj.T)
        C0, C1, E_plus, W_net = (float(x) for x in parts)
    else:
        L0 = dyn.euler_torque(sc.I_B_array, w, wd)
        Lr = u_s @ sc.Gs_B_array.T
        C0 = float(np.trapezoid(np.linalg.norm(L0, axis=1), t_u))
        C1 = float(np.trapezoid(np.linalg.norm(Lr, axis=1), t_u))
        E_plus = float(np.trapezoid(np.sum(np.maximum(W, 0.0), axis=1), t_u))
        W_net = float(np.trapezoid(np.sum(W, axis=1), t_u))
    K = dyn.kinetic_energy(w[[0, -1]], Om[[0, -1]], sc.I_RW, sc.Gs_B_array, sc.I_ws)
    margin = reported_margin_deg(traj.knots, traj.ctrl, traj.degree, traj.T, scenario.constraints)
    arrays = [t_u, mrp_switch(s), w, wd, Om, u_s, W]
    C2 = dyn.c2_from_parts(E_plus, W_net, scenario.eta)
    scalars = {"C0": C0, "C1": C1, "C2": C2, "E_plus": E_plus, "W_net": W_net, "T": traj.T}
    bad = [k for k, v in scalars.items() if not math.isfinite(v)]
    bad += [n for n, a in zip(_SERIES, arrays, strict=True) if not np.all(np.isfinite(a))]
    if bad or math.isnan(margin):
        raise NonFiniteResultError(
            f"the evaluation of this path is not finite ({', '.join(bad) or 'margin'}); the "
            "scenario's numbers are outside what the float arithmetic can represent"
        )
    for a in arrays:
        a.setflags(write=False)
    return Evaluation(
        costs={"C0": C0, "C1": C1, "C2": C2},
        E_plus=E_plus,
        W_net=W_net,
        K0=float(K[0]),
        KT=float(K[1]),
        t=arrays[0],
        sigma=arrays[1],
        omega=arrays[2],
        omega_dot=arrays[3],
        Omega=arrays[4],
        u_s=arrays[5],
        W=arrays[6],
        trajectory=traj,
        min_margin_deg=margin,
    )


class CostModel:
    """Compiled cost evaluation of waypoint paths for one scenario (the hot path).

    Holds the scenario's arrays in the layout of :mod:`attgym.core.kernels`. Inputs are
    trusted (no checks): the planner and the environment build paths from the grid.

    Parameters
    ----------
    scenario : Scenario
    eta : float, optional
        Regeneration efficiency for C2; default ``scenario.eta``.
    c0_only : bool
        Integrate C0 alone (no wheel dynamics; about 3x faster). The other parts and
        the state are then zero. For the C0 planner, which needs nothing else.
    c1_only : bool
        Integrate C1 alone (and the state): C0, ``E_plus`` and ``W_net`` are then zero
        (method "exact"; "rk4" integrates all). C1 has the same bits as with every part.
        For searches and rollouts that rank by C1.
    """

    def __init__(
        self,
        scenario: Scenario,
        eta: float | None = None,
        c0_only: bool = False,
        c1_only: bool = False,
    ) -> None:
        if c0_only and c1_only:
            raise ValueError("CostModel: c0_only and c1_only exclude each other")
        sc = scenario.spacecraft
        self.scenario = scenario
        self.eta = scenario.eta if eta is None else float(eta)
        self.M = sc.M
        self._I_B = np.ascontiguousarray(sc.I_B_array, dtype=np.float64)
        self._I_RW = np.ascontiguousarray(sc.I_RW, dtype=np.float64)
        self._Gs = np.ascontiguousarray(sc.Gs_B_array, dtype=np.float64)
        self._Gp = np.ascontiguousarray(sc.Gs_pinv, dtype=np.float64)
        self._Om0 = np.array(scenario.Omega_start, dtype=np.float64)
        self._w0 = np.array(scenario.omega_BN_B_start, dtype=np.float64)
        self._wq = np.array(scenario.omega_BN_B_goal, dtype=np.float64)
        #: The kernels' scalar settings (:class:`attgym.core.kernels.PathParams`).
        self.par = kernels.PathParams(
            omega_avg=float(scenario.omega_avg),
            time_law=0 if scenario.time_law == "chord" else 1,
            lsq=1 if scenario.fit == "lsq" else 0,
            n_ctrl=-1 if scenario.n_ctrl is None else int(scenario.n_ctrl),
            rk4=0 if scenario.wheel_method == "exact" else 1,
            samples=int(scenario.samples),
            I_ws=float(sc.I_ws),
            only=1 if c0_only else (2 if c1_only else 0),
        )
        self.c0_only = c0_only
        self.c1_only = c1_only
        #: The kernels' scenario arguments (:class:`attgym.core.kernels.CostArgs`).
        self.args = kernels.CostArgs(
            self._w0, self._wq, self._I_B, self._I_RW, self._Gs, self._Gp, self._Om0, self.par
        )
        self._out = np.empty(4)
        self._state = np.empty(3 + self.M)

    def parts(self, waypoints: FloatArray, i_state: int = 0) -> tuple[FloatArray, FloatArray]:
        """``[C0, C1, E_plus, W_net]`` and ``[omega, Omega]`` at waypoint ``i_state``.

        Parameters
        ----------
        waypoints : ndarray, shape (k, 3), float64, C-contiguous
            Path from start to goal as on the grid.
        i_state : int
            Waypoint at whose time the state is reported.

        Returns
        -------
        parts : ndarray, shape (4,)
        state : ndarray, shape (3 + M,)
            Fresh arrays.
        """
        kernels.path_costs(
            waypoints,
            self.args,
            i_state,
            self._out,
            self._state,
        )
        return self._out.copy(), self._state.copy()

    def costs(self, waypoints: FloatArray) -> dict[str, float]:
        """``{"C0", "C1", "C2"}`` of a path (C2 at this model's eta)."""
        p, _ = self.parts(waypoints)
        return {"C0": float(p[0]), "C1": float(p[1]), "C2": dyn.c2_from_parts(p[2], p[3], self.eta)}

    def extensions(
        self,
        prefix: FloatArray,
        cands: FloatArray,
        goal: FloatArray,
        cand_is_goal: NDArray[np.bool_],
    ) -> FloatArray:
        """Parts of ``prefix + [cand] + [goal]`` for every candidate, shape (C, 4)."""
        out = np.empty((cands.shape[0], 4))
        kernels.extension_costs(
            prefix,
            cands,
            goal,
            cand_is_goal,
            self.args,
            out,
        )
        return out

    def completions(
        self,
        prefix: FloatArray,
        cands: NDArray[np.integer[Any]],
        sigma: FloatArray,
        next_hop: NDArray[np.integer[Any]],
        goal: int,
    ) -> FloatArray:
        """Parts of ``prefix + [cand] + completion(cand)`` for every candidate, shape (C, 4).

        Parameters
        ----------
        prefix : ndarray, shape (L, 3), float64, C-contiguous
            Waypoints from the start to the current node.
        cands : ndarray, shape (C,), int64
            Candidate node indices into ``sigma``.
        sigma : ndarray, shape (K, 3), float64, C-contiguous
            Grid nodes (MRPs).
        next_hop : ndarray, shape (K,), int64
            Next node towards ``goal`` from each node (a shortest-path tree); every
            candidate must lead to ``goal``.
        goal : int
            Goal node index.
        """
        out = np.empty((cands.shape[0], 4))
        kernels.completion_costs(
            prefix,
            cands,
            sigma,
            next_hop,
            goal,
            self.args,
            out,
        )
        return out

    def select(self, parts: FloatArray, cost: str) -> FloatArray:
        """Pick one cost from parts arrays (..., 4): ``"C0"``, ``"C1"`` or ``"C2"``."""
        if cost == "C0":
            return parts[..., 0]
        if cost == "C1":
            return parts[..., 1]
        return dyn.c2_from_parts(parts[..., 2], parts[..., 3], self.eta)

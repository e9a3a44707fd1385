"""Evaluate a waypoint path: trajectory, wheel dynamics, costs (paper eqs. 15-29).

Two paths compute the same numbers:

* :func:`evaluate_path` - the readable reference on scipy/NumPy that also returns the
  time series; for users, reports and tests.
* :class:`CostModel` - the compiled hot path (:mod:`attgym.core.paths`) that the
  planner and the environment call for every candidate and step; costs only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from attgym.constants import COST_NAMES as COST_NAMES
from attgym.constants import DEFAULT_MARGIN_DEG
from attgym.core import dynamics as dyn
from attgym.core import paths
from attgym.core.mrp import mrp_distance, mrp_switch
from attgym.core.quadrature import panel_integrals, quadrature_nodes, quadrature_panels
from attgym.model.certification import DEFAULT_TOL_DEG, CurveChecker, reported_margin_deg
from attgym.model.constraints import Constraint
from attgym.model.limits import is_integer
from attgym.model.scenario import Scenario
from attgym.model.trajectory import Trajectory

FloatArray = NDArray[np.float64]

#: Most uniform samples of an evaluation's time series (``samples``; 100 000 rows of
#: ``3 + 3 + 3 + 3 * M`` columns are about 50 MB of CSV).
MAX_SERIES_SAMPLES = 100_000

#: Fewest constraint-check samples per waypoint interval (``check_samples``): the
#: boresight turns by at most a few degrees between two samples, so no cone is skipped.
MIN_CHECK_SAMPLES_PER_SEGMENT = 20

#: Default constraint-check samples (more on paths of over 100 waypoint intervals).
DEFAULT_CHECK_SAMPLES = 2001


class RankedCost(Protocol):
    """What :meth:`CostModel.for_objective` reads of an objective (:class:`attgym.Objective`)."""

    @property
    def cost(self) -> str:
        """The ranked cost's name."""

    @property
    def eta(self) -> float | None:
        """C2's regeneration efficiency; None: the scenario's."""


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


#: The kernels' ``PathParams.only`` of a cost integrated alone (:class:`CostModel`'s
#: ``alone``): by :attr:`attgym.model.objective.Objective.cost_index`, 0 C0 and 1 C1;
#: every other cost integrates every part (``only`` 0).
_ALONE_PARTS = {0: 1, 1: 2}


class CostModel:
    """Compiled cost evaluation of waypoint paths for one scenario (the hot path).

    Holds the scenario's arrays in the layout of :mod:`attgym.core.paths`. Inputs are
    trusted (no checks): the planner and the environment build paths from the grid.
    :meth:`for_objective` builds the model that ranks by an objective's cost.

    Parameters
    ----------
    scenario : Scenario
    eta : float, optional
        Regeneration efficiency for C2; default ``scenario.eta``.
    alone : {"C0", "C1"}, optional
        Integrate this cost alone: ``"C0"`` without the wheel dynamics (about 3x
        faster; the other parts and the state are then zero), for the C0 planner;
        ``"C1"`` with the state (C0, ``E_plus`` and ``W_net`` are then zero; method
        "exact", "rk4" integrates all), with the same bits as with every part, for
        searches and steps that rank by C1. Default (and any other cost): every part.
    """

    def __init__(
        self,
        scenario: Scenario,
        eta: float | None = None,
        alone: str | None = None,
    ) -> None:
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
        index = COST_NAMES.index(alone) if alone in COST_NAMES else -1
        #: The cost integrated alone (``"C0"``, ``"C1"``), or None: every part.
        self.alone = COST_NAMES[index] if index in _ALONE_PARTS else None
        #: The kernels' scalar settings (:class:`attgym.core.paths.PathParams`).
        self.par = paths.PathParams(
            omega_avg=float(scenario.omega_avg),
            time_law=0 if scenario.time_law == "chord" else 1,
            lsq=1 if scenario.fit == "lsq" else 0,
            n_ctrl=-1 if scenario.n_ctrl is None else int(scenario.n_ctrl),
            rk4=0 if scenario.wheel_method == "exact" else 1,
            samples=int(scenario.samples),
            I_ws=float(sc.I_ws),
            only=_ALONE_PARTS.get(index, 0),
        )
        #: The kernels' scenario arguments (:class:`attgym.core.paths.CostArgs`).
        self.args = paths.CostArgs(
            self._w0, self._wq, self._I_B, self._I_RW, self._Gs, self._Gp, self._Om0, self.par
        )
        self._out = np.empty(4)
        self._state = np.empty(3 + self.M)

    @classmethod
    def for_objective(
        cls, scenario: Scenario, objective: RankedCost, *, alone: bool = True
    ) -> CostModel:
        """The model that ranks paths by ``objective``'s cost on ``scenario``.

        Parameters
        ----------
        scenario : Scenario
        objective : Objective
            Its ``eta`` (None: the scenario's) is the model's C2 efficiency; its cost
            (C0, C1) is integrated alone, with the same bits.
        alone : bool
            False: integrate every part whatever the cost (a model whose other costs
            are read too).

        Returns
        -------
        CostModel
        """
        return cls(scenario, objective.eta, objective.cost if alone else None)

    @property
    def omega_start(self) -> FloatArray:
        """Start rate ``omega_BN_B`` of the fitted curves, rad/s, shape (3,) (a copy)."""
        return self._w0.copy()

    @property
    def omega_goal(self) -> FloatArray:
        """Goal rate ``omega_BN_B`` of the fitted curves, rad/s, shape (3,) (a copy)."""
        return self._wq.copy()

    def curve_checker(
        self,
        constraints: Sequence[Constraint],
        margin_deg: float = DEFAULT_MARGIN_DEG,
        tol_deg: float = DEFAULT_TOL_DEG,
    ) -> CurveChecker:
        """The certified check of this model's curves: its end rates and fit settings.

        Parameters
        ----------
        constraints : sequence of KeepOut / KeepIn
            The scenario's own (not inflated) constraints.
        margin_deg : float
            Margin the whole curve must keep, deg, finite and >= 0 (trusted; an
            objective's: :meth:`attgym.model.objective.Objective.curve_checker`).
        tol_deg : float
            Tolerance of the check, deg.

        Returns
        -------
        CurveChecker
        """
        return CurveChecker(self._w0, self._wq, self.par, constraints, margin_deg, tol_deg)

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
        paths.path_costs(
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
        paths.extension_costs(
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
        paths.completion_costs(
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

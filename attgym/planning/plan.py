"""`plan`: constraint-compliant slews by A* or beam search (docs/design.md §6 and §9).

``plan(scenario)`` builds the MRP grid of the scenario (``N`` and the constraints,
docs/design.md §3), puts the exact start and goal attitudes on their nearest free nodes, checks
that the goal can be reached, searches the graph (:mod:`attgym.planning.astar`), and
evaluates the trajectory through the path with :func:`attgym.model.costs.evaluate_path`:
all three costs, the time series and the worst constraint margin of the continuous curve.

Grids depend only on ``(N, constraints)``; the 8 most recent ones are cached (they are
read-only), so planning many instances on the same grid skips the build.
``Plan.timings["grid_s"]`` shows whether a call built one.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from attgym.constants import (
    BEST_KNOWN_BEAM_WIDTH,
    DEFAULT_BEAM_WIDTH,
    DEFAULT_COST,
    DEFAULT_FEASIBILITY,
    DEFAULT_MARGIN_DEG,
)
from attgym.core.mrp import mrp_distance
from attgym.core.ties import tie_round
from attgym.model.certification import (
    DEFAULT_TOL_DEG,
    MarginCheck,
    certified_margin,
    inflated,
    keeps_margin,
    reported_margin_deg,
)
from attgym.model.constraints import require_compliant
from attgym.model.costs import (
    CostModel,
    Evaluation,
    NonFiniteResultError,
    evaluate_path,
)
from attgym.model.limits import is_integer
from attgym.model.objective import Objective
from attgym.model.problem import ProblemGraph, clear_caches
from attgym.model.scenario import Scenario
from attgym.model.trajectory import Trajectory
from attgym.planning.astar import (
    DEFAULT_MAX_EXPANSIONS_EFFORT,
    HEURISTICS,
    PlanningError,
    SearchProblem,
    SearchResult,
    check_reachable,
    effort_search,
    metric_astar,
)
from attgym.planning.beam import beam_search, improve_path

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Planning methods: metric A*, effort A*, beam search, and the best-known search
#: (effort A* and a wide beam, each path then improved locally; the cheapest).
METHODS = ("metric", "effort", "beam", "best")

#: Default expansion cap of metric A*, per grid node (a consistent heuristic expands every
#: node at most once; reopening with ``heuristic="distance"`` may need more).
DEFAULT_MAX_EXPANSIONS_METRIC_PER_NODE = 4


class ConstraintViolationWarning(UserWarning):
    """A planned trajectory leaves a keep-in cone or enters a keep-out cone between waypoints."""


def clear_grid_cache() -> None:
    """Forget the cached grids (for timings that must include the grid build).

    :func:`attgym.model.problem.clear_caches`: the base grids and the problem graphs.
    """
    clear_caches()


def _ro(a: NDArray[Any]) -> NDArray[Any]:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


@dataclass(frozen=True)
class Plan:
    """A planned slew: the graph path, its trajectory and its costs (docs/design.md §9).

    Attributes
    ----------
    waypoints : ndarray, shape (k, 3)
        MRPs ``sigma_BN`` from the exact start to the exact goal attitude (short sets,
        ``|sigma| <= 1``); read-only.
    node_path : ndarray of int64, shape (k,)
        Grid node indices of the waypoints (:class:`attgym.model.mrp_grid.MRPGrid` of the scenario).
    node_keys : ndarray of int64, shape (k, 3)
        Integer grid keys ``(i, j, k)`` of the waypoints (docs/design.md §3).
    costs : dict
        ``{"C0": N m s, "C1": N m s, "C2": J}`` of the final trajectory by
        :func:`~attgym.model.costs.evaluate_path` (eqs. 26, 27, 29), C2 at :attr:`eta`.
        Always all three, whatever the search minimised.
    expansions : int
        Nodes the search expanded.
    evaluations : int
        Trajectory evaluations: one per candidate of effort A*, plus the final one.
    wall_time_s : float
        Wall time of the call: grid (built or cached), search and final evaluation, s.
    min_margin_deg : float
        Worst constraint margin of the continuous curve, deg (``inf`` without
        constraints), certified (docs/design.md §5.7): positive exactly when the
        whole curve keeps every constraint, within ``margin_check.tol_deg`` of the true
        worst margin (:func:`attgym.model.certification.reported_margin_deg`).
    compliant : bool
        Whether the continuous curve certainly satisfies every constraint (margin 0).
    trajectory : Trajectory
        The fitted B-spline reference (docs/design.md §4).
    evaluation : Evaluation
        Time series (``t, sigma, omega, omega_dot, Omega, u_s, W``) and energy terms by
        :func:`~attgym.model.costs.evaluate_path`, computed on first access (it costs a few
        ms; :attr:`costs` come from the compiled evaluator and equal its costs to 1e-12).
    method : {"metric", "effort", "beam", "best"}
    cost : {"distance", "C0", "C1", "C2"}
        What the search minimised: the path length ``sum d`` for metric A*.
    eta : float
        Regeneration efficiency of the reported C2 (and of the search for ``cost="C2"``).
    search_cost : float
        The search's own optimum: the path length for metric A*, the goal priority (the
        compiled cost of the same trajectory) for effort A*.
    path_length : float
        ``sum d`` of the path (docs/design.md §3 distance).
    timings : dict
        ``{"grid_s", "search_s", "evaluation_s"}``, s.
    scenario : Scenario
        The scenario with the options of the call applied.
    feasibility : {"continuous", "waypoints"}
        The rule the search applied (docs/design.md §6.5).
    margin_deg : float
        The margin the plan had to keep, deg.
    feasible : bool
        Whether the whole continuous curve certainly keeps ``margin_deg`` from every
        constraint (always True for ``feasibility="continuous"``).
    margin_check : MarginCheck
        The certified bracket of the worst margin.
    """

    waypoints: FloatArray
    node_path: IntArray
    node_keys: IntArray
    costs: dict[str, float]
    expansions: int
    evaluations: int
    wall_time_s: float
    min_margin_deg: float
    compliant: bool
    trajectory: Trajectory = field(repr=False)
    method: str
    cost: str
    eta: float
    search_cost: float
    path_length: float
    timings: dict[str, float]
    scenario: Scenario = field(repr=False)
    feasibility: str = DEFAULT_FEASIBILITY
    margin_deg: float = DEFAULT_MARGIN_DEG
    feasible: bool = True
    margin_check: MarginCheck | None = field(default=None, repr=False)

    @cached_property
    def evaluation(self) -> Evaluation:
        """The reference evaluation of the final trajectory (computed once, on demand)."""
        return evaluate_path(self.scenario, self.waypoints)

    @property
    def duration_s(self) -> float:
        """Maneuver time ``T`` of the trajectory, s."""
        return self.trajectory.T

    def to_dict(self) -> dict[str, Any]:
        """JSON-able summary (no time series; non-finite numbers become ``None``).

        Returns
        -------
        dict
            ``method, cost, eta, costs, energy {E_plus, W_net, K0, KT} (J), duration_s,
            min_margin_deg, compliant, feasibility, margin_deg, feasible, expansions,
            evaluations, wall_time_s, timings, search_cost, path_length, waypoints,
            node_path, node_keys, scenario_hash, scenario`` (the :meth:`Scenario.to_dict`
            form).
        """
        ev = self.evaluation
        return {
            "method": self.method,
            "cost": self.cost,
            "eta": self.eta,
            "costs": {k: float(v) for k, v in self.costs.items()},
            "energy": {"E_plus": ev.E_plus, "W_net": ev.W_net, "K0": ev.K0, "KT": ev.KT},
            "duration_s": self.duration_s,
            "min_margin_deg": _finite_or_none(self.min_margin_deg),
            "compliant": self.compliant,
            "feasibility": self.feasibility,
            "margin_deg": self.margin_deg,
            "feasible": self.feasible,
            "expansions": self.expansions,
            "evaluations": self.evaluations,
            "wall_time_s": self.wall_time_s,
            "timings": dict(self.timings),
            "search_cost": self.search_cost,
            "path_length": self.path_length,
            "waypoints": self.waypoints.tolist(),
            "node_path": self.node_path.tolist(),
            "node_keys": self.node_keys.tolist(),
            "scenario_hash": self.scenario.hash,
            "scenario": self.scenario.to_dict(),
        }


def _check_choice(name: str, value: object, allowed: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"{name}={value!r} is not one of {list(allowed)}")
    return value


def plan(
    scenario: Scenario,
    method: str = "metric",
    cost: str = DEFAULT_COST,
    eta: float | None = None,
    fit: str | None = None,
    time_law: str | None = None,
    samples: int | None = None,
    max_expansions: int | None = None,
    progress: bool = False,
    heuristic: str = "angle",
    feasibility: str = DEFAULT_FEASIBILITY,
    margin_deg: float = DEFAULT_MARGIN_DEG,
    beam_width: int | None = None,
    objective: Objective | None = None,
    _prune: bool | None = None,
) -> Plan:
    """Plan a constraint-compliant slew on the MRP grid (docs/design.md §6 and §9).

    Parameters
    ----------
    scenario : Scenario
        The instance: spacecraft, constraints, boundary states, ``N``, trajectory settings.
    method : {"metric", "effort", "beam", "best"}
        ``"metric"``: A* on the distance ``d``, the shortest path of the graph.
        ``"effort"``: effort A* (paper section 4) with priority ``cost``.
        ``"beam"``: beam search with effort A*'s priority, ``beam_width`` paths a layer,
        paths of at most ``4 (N - 1)`` links (:func:`attgym.planning.beam.beam_search`).
        ``"best"``: the best-known search: effort A* and a beam of width
        ``beam_width`` (default :data:`BEST_KNOWN_BEAM_WIDTH`), each path then improved
        by :func:`attgym.planning.beam.improve_path`; the cheapest (slow; for the
        stored best-known costs).
    cost : {"C0", "C1", "C2"}
        The searches' priority: eq. 26 (hub torque), eq. 27 (wheel torque), eq. 29
        (motor energy at ``eta``). Default :data:`~attgym.constants.DEFAULT_COST`
        (``"C1"``), the environment's and the commands' default (earlier versions
        defaulted to ``"C0"``: pass ``cost="C0"`` for their effort, beam and best-known
        results). Ignored by metric A* (``Plan.cost`` is then ``"distance"``). All three
        are reported either way.
    eta : float, optional
        Regeneration efficiency ``0 <= eta <= 1`` of C2; default ``scenario.eta``. Effort
        A* refuses ``cost="C2"`` with ``eta=1`` (no signal, docs/design.md §5).
    fit, time_law, samples : optional
        Override the scenario's spline fit (``"interp"``/``"lsq"``), time law
        (``"chord"``/``"rate"``) and cost samples (docs/design.md §4).
    max_expansions : int, optional
        Expansion cap; default :data:`DEFAULT_MAX_EXPANSIONS_EFFORT` for effort A*,
        :data:`DEFAULT_MAX_EXPANSIONS_METRIC_PER_NODE` times the node count for metric A*.
    progress : bool
        Show a tqdm bar of effort A*'s expansions (on stderr).
    heuristic : {"angle", "distance"}
        Metric A*'s heuristic: ``"angle"`` (consistent: the optimum of the graph) or
        ``"distance"`` (Basilisk's ``d(n, goal)``, not admissible;
        :mod:`attgym.planning.astar`).
    feasibility : {"continuous", "waypoints"}
        ``"continuous"`` (the default): only a trajectory whose whole continuous curve is
        certified to keep ``margin_deg`` from every constraint is returned
        (docs/design.md §5.7 and 6.5). ``"waypoints"``: the paper's rule, only
        the waypoints are checked (to reproduce the paper; the curve may violate).
    margin_deg : float
        Margin, deg (finite, >= 0; default 0), that the waypoints (and, with
        ``"continuous"``, the whole curve) keep from every cone: keep-out cones are
        widened and keep-in cones narrowed by it on the grid.
    beam_width : int, optional
        Paths per layer of ``"beam"`` (default :data:`DEFAULT_BEAM_WIDTH`) and
        ``"best"`` (default :data:`BEST_KNOWN_BEAM_WIDTH`); ignored by A*.
    objective : Objective, optional
        ``cost``, ``eta``, ``feasibility`` and ``margin_deg`` in one
        :class:`~attgym.model.objective.Objective` (those four are then left at their
        defaults).

    Returns
    -------
    Plan

    Raises
    ------
    ValueError
        On an unknown option, an option outside its range (a negative or non-finite
        ``margin_deg`` included), ``cost="C2"`` with ``eta=1`` for effort A*, start and
        goal on the same grid node, or a ``margin_deg`` that the start or the goal
        attitude does not keep (naming the constraint).
    TypeError
        With ``objective`` and one of its fields, or a scenario that is not a Scenario.
    ExpansionLimitError
        If the search hits ``max_expansions`` (no path is returned; ``"waypoints"``).
    UnreachableGoalError
        If the constraints wall the goal off from the start on this grid.
    NonFiniteResultError
        If a cost of the final trajectory is not finite (a ``ValueError``; never reported
        as a result).
    InfeasibleTrajectoryError
        With ``"continuous"``, if no trajectory keeping the margin was found within
        ``max_expansions`` (no path is returned).

    Warns
    -----
    ConstraintViolationWarning
        With ``"waypoints"``, if the continuous curve violates a constraint between
        compliant waypoints.

    Examples
    --------
    >>> from attgym.scenarios import paper_case
    >>> p = plan(paper_case("a"), method="effort", cost="C1")  # doctest: +SKIP
    >>> p.costs["C1"], p.expansions  # doctest: +SKIP
    """
    # -- validation at the public edge ---------------------------------------------------
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be an attgym.Scenario, got {type(scenario).__name__}")
    method = _check_choice("method", method, METHODS)
    obj = Objective.of(
        objective, cost=cost, eta=eta, feasibility=feasibility, margin_deg=margin_deg
    )
    heuristic = _check_choice("heuristic", heuristic, HEURISTICS)
    if max_expansions is not None and (not is_integer(max_expansions) or max_expansions < 1):
        raise ValueError(f"max_expansions={max_expansions!r} must be a positive integer or None")
    if beam_width is not None and (not is_integer(beam_width) or beam_width < 1):
        raise ValueError(f"beam_width={beam_width!r} must be a positive integer or None")
    overrides = {
        k: v
        for k, v in (
            ("eta", obj.eta),
            ("fit", fit),
            ("time_law", time_law),
            ("samples", samples),
        )
        if v is not None
    }
    sc = scenario.replace(**overrides) if overrides else scenario
    if method != "metric":  # the searches rank fitted trajectories by the cost
        obj.trajectory_cost(f"{method} search")
        obj.eta_for(sc)  # refuses C2 at the scenario's eta = 1
    margin = obj.margin_deg

    # -- grid, reachability, search --------------------------------------------------------
    grid_constraints = inflated(sc.constraints, margin)
    if margin > 0.0:
        for what, s_BN in (("start", sc.sigma_start), ("goal", sc.sigma_goal)):
            try:
                require_compliant(grid_constraints, s_BN, f"{what} attitude")
            except ValueError as exc:
                raise ValueError(
                    f"margin_deg={margin:g} is not kept by the {what} attitude: {exc} "
                    "(the cones here are widened, keep-in cones narrowed, by margin_deg); "
                    "lower margin_deg"
                ) from None
    model = CostModel(sc)
    checker = obj.curve_checker(sc, model)
    t0 = time.perf_counter()
    pg = ProblemGraph.build(sc.N, grid_constraints, sc.sigma_start, sc.sigma_goal)
    check_reachable(pg.grid, pg.i_start, pg.i_goal, pg.labels)
    t1 = time.perf_counter()
    if method == "metric":
        problem = SearchProblem(pg, obj, None, checker)
        cap = (
            DEFAULT_MAX_EXPANSIONS_METRIC_PER_NODE * len(pg.grid)
            if max_expansions is None
            else int(max_expansions)
        )
        res = metric_astar(problem, cap, heuristic)
        evaluations = 1
        cost_label = "distance"
    else:
        # the search ranks by one cost: integrate it alone (the same bits, faster)
        problem = SearchProblem(pg, obj, CostModel.for_objective(sc, obj), checker)
        cost_label = obj.cost
    if method in ("beam", "best"):
        width = beam_width or (DEFAULT_BEAM_WIDTH if method == "beam" else BEST_KNOWN_BEAM_WIDTH)
        links = 4 * (sc.N - 1)
        cap = width * links if max_expansions is None else int(max_expansions)
        if method == "beam":
            res = beam_search(problem, width, links, cap)
        else:
            res = _best_search(problem, width, links)
        evaluations = res.evaluations + 1
    elif method == "effort":
        cap = DEFAULT_MAX_EXPANSIONS_EFFORT if max_expansions is None else int(max_expansions)
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=cap, desc=f"effort A* {obj.cost}", unit="exp", leave=False)
        tick = None if bar is None else (lambda _n: bar.update(1))
        try:
            res = effort_search(problem, cap, tick, _prune)
        finally:
            if bar is not None:
                bar.close()
        evaluations = res.evaluations + 1
    t2 = time.perf_counter()

    # -- final evaluation ------------------------------------------------------------------
    grid = pg.grid
    waypoints = _ro(grid.sigma[res.node_path])
    trajectory = Trajectory.for_grid_path(sc, waypoints)
    costs = model.costs(waypoints)
    curve = (trajectory.knots, trajectory.ctrl, trajectory.degree, trajectory.T)
    cones = None if checker is None else checker.cones  # the same constraints, packed
    check = certified_margin(*curve, sc.constraints, DEFAULT_TOL_DEG, cones)
    compliant = _keeps(check, trajectory, sc, 0.0)
    reported = reported_margin_deg(*curve, sc.constraints, DEFAULT_TOL_DEG, check)
    feasible = True if checker is not None else _keeps(check, trajectory, sc, margin)
    t3 = time.perf_counter()
    bad = [k for k, v in costs.items() if not math.isfinite(v)]
    if bad or not math.isfinite(trajectory.T) or math.isnan(check.margin_deg):
        raise NonFiniteResultError(
            f"the planned trajectory's {', '.join(bad) or 'duration or margin'} is not finite "
            f"({costs}); the scenario's numbers are outside what the float arithmetic can "
            "represent"
        )
    path = res.node_path
    length = float(np.sum(mrp_distance(waypoints[:-1], waypoints[1:])))
    if not compliant:
        warnings.warn(
            f"the planned trajectory violates a constraint between its waypoints: worst "
            f"margin {check.margin_deg:.3g} deg; the waypoints are compliant, the spline "
            "overshoots between them (feasibility='waypoints', the paper's rule). Plan "
            "with feasibility='continuous' for a feasible trajectory",
            ConstraintViolationWarning,
            stacklevel=2,
        )
    return Plan(
        waypoints=waypoints,
        node_path=_ro(path),
        node_keys=_ro(grid.keys[path]),
        costs=costs,
        expansions=res.expansions,
        evaluations=evaluations,
        wall_time_s=t3 - t0,
        min_margin_deg=reported,
        compliant=compliant,
        trajectory=trajectory,
        method=method,
        cost=cost_label,
        eta=sc.eta,
        search_cost=float(res.search_cost),
        path_length=length,
        timings={"grid_s": t1 - t0, "search_s": t2 - t1, "evaluation_s": t3 - t2},
        scenario=sc,
        feasibility=obj.feasibility,
        margin_deg=margin,
        feasible=feasible,
        margin_check=check,
    )


def _keeps(check: MarginCheck, trajectory: Trajectory, sc: Scenario, margin: float) -> bool:
    """Certified decision on the final curve, from its bracket or, if it straddles, anew."""
    known = check.certain(margin)
    if known is not None:
        return known
    return keeps_margin(
        trajectory.knots, trajectory.ctrl, trajectory.degree, sc.constraints, margin
    )


def _best_search(problem: SearchProblem, width: int, links: int) -> SearchResult:
    """The best-known search: effort A* and a beam, each improved locally; the cheapest.

    Ties go to effort A*'s path. Raises the beam's error when neither finds a path.
    """
    found: list[SearchResult] = []
    expansions = evaluations = 0
    error: PlanningError | None = None
    for run in ("effort", "beam"):
        try:
            if run == "effort":
                r = effort_search(problem, DEFAULT_MAX_EXPANSIONS_EFFORT)
            else:
                r = beam_search(problem, width, links, width * links)
        except PlanningError as exc:
            error = exc
            continue
        better = improve_path(problem, r.node_path)
        expansions += r.expansions + better.expansions
        evaluations += r.evaluations + better.evaluations
        found.append(better)
    if not found:
        assert error is not None
        raise error
    best = min(found, key=lambda r: tie_round(r.search_cost))  # the first of equal keys
    return SearchResult(best.node_path, expansions, evaluations, best.search_cost)

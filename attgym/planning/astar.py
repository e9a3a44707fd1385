"""Graph searches on the MRP grid: metric A* and effort A* (docs/design.md §6, paper section 4).

Both searches work on an :class:`attgym.model.mrp_grid.MRPGrid` whose start and goal nodes carry the
exact attitudes (:meth:`~attgym.model.mrp_grid.MRPGrid.with_endpoints`). They trust their inputs:
:func:`attgym.planning.plan` validates at the public edge, and the loops below do no checks.

Metric A*
    Edge cost: the shadow-aware distance ``d`` of docs/design.md §3 (``grid.edge_length``).
    Heuristic: a quarter of the rotation angle between the node and the goal,
    ``h(n) = Phi(n, goal) / 4`` (:func:`angle_heuristic`). It is *consistent*, so the
    search returns a shortest path of the graph: the rotation angle is a metric on SO(3),
    and every link satisfies ``Phi(a, b) <= 4 d(a, b)``, because the straight segment
    between any two MRP sets of ``a`` and ``b`` is a rotation path of angle
    ``int 4 |dsigma| / (1 + |sigma|^2) <= 4 |a - b|`` (eq. 4 with
    ``|B(sigma)^-1 x| = |x| / (1 + sigma^2)``, eq. 6). The heuristic ``d(n, goal)`` that
    Basilisk's ``AStar`` uses is *not* admissible: the shadow map
    ``sigma -> -sigma/|sigma|^2`` is not an isometry, so ``d`` breaks the triangle
    inequality next to the unit sphere (by up to 0.28 on the N = 5..9 grids), and A*
    with it can miss the shortest path (2 of 40 random instances at N = 5..9, longer
    by up to 0.0028). It is
    kept as ``heuristic="distance"`` for comparisons with Basilisk. Closed nodes are
    reopened when a shorter path reaches them, so even that heuristic gives a valid path.

Effort A* (Basilisk's ``effortBasedAStar``)
    The priority of a node ``n`` reached from the expanded node ``m`` is the cost
    (C0, C1 or C2(eta), paper eqs. 26, 27, 29) of the trajectory fitted through
    ``{sigma_start, ..., sigma_m, sigma_n, sigma_goal}`` along ``m``'s backpointers
    (the goal not repeated when ``n`` is the goal). A closed set; an open node's priority
    and backpointer are replaced when a lower priority is found; the search ends when the
    goal has the lowest priority of the open set. All candidate neighbours of one
    expansion are evaluated in one :meth:`attgym.model.costs.CostModel.extensions` call.
    Not provably optimal (the paper says so, section 5).

Determinism
    Priorities are compared by their tie keys (:func:`attgym.core.ties.tie_round`: the
    float rounded to 31 significant bits, exact arithmetic), so that costs which two CPUs
    compute a few ulps apart still order alike (docs/design.md §6.4). The open set
    is a binary heap of ``(key(f), key(h), node)`` entries for metric A* (compiled,
    :mod:`attgym.core.astar_kernels`; :func:`metric_astar_reference` is the same search
    with :mod:`heapq`) and ``(key(p), node)`` for effort A* (compiled,
    :mod:`attgym.planning.effort_kernel`; :func:`effort_astar_reference` with
    :mod:`heapq`): equal keys
    in ``f`` go to the node nearer the goal (smaller ``key(h)``), then to the smaller
    node index; equal keys in ``p`` to the smaller node index. A node's backpointer is
    replaced only when the new key is strictly smaller, so a near-tie keeps the parent
    found first. Neighbours are visited in slot order (:attr:`attgym.model.mrp_grid.MRPGrid.slots`).
    Superseded heap entries are skipped when popped (lazy deletion). The same inputs
    therefore give the same path, node for node, on every machine.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from attgym.constants import COST_NAMES
from attgym.core import astar_kernels as _ak
from attgym.core.mrp import mrp_distance, mrp_to_quat
from attgym.core.paths import PathParams
from attgym.core.ties import tie_round, tie_round_array
from attgym.model.certification import CurveChecker, pack_constraints
from attgym.model.costs import CostModel
from attgym.model.mrp_grid import MRPGrid
from attgym.model.objective import Objective
from attgym.model.problem import ProblemGraph, component_labels, problem_graph
from attgym.model.scenario import Scenario
from attgym.planning import effort_kernel as _ek

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Heuristics of metric A*: ``"angle"`` (consistent, the default) or ``"distance"`` (Basilisk's).
HEURISTICS = ("angle", "distance")

#: :func:`attgym.planning.effort_kernel.effort_run`'s checker arguments when nothing is
#: checked (never read).
_NO_CHECK = (
    np.zeros(3),
    np.zeros(3),
    PathParams(1.0, 0, 0, -1, 0, 10, 1.0, 0),
    pack_constraints(()),
    0.0,
    1.0,
)

#: Default expansion cap of effort A*. The paper's cases need 20-200 expansions at N = 7;
#: every expansion costs about 0.3-1 ms, so the cap bounds a search to about 1-2 s.
DEFAULT_MAX_EXPANSIONS_EFFORT = 2000


class PlanningError(RuntimeError):
    """A search ended without a path from start to goal (docs/design.md §6)."""


class ExpansionLimitError(PlanningError):
    """The search hit its expansion cap before the goal had the lowest priority.

    Attributes
    ----------
    expansions : int
        Expansions made (equal to the cap).
    max_expansions : int
        The cap.
    """

    def __init__(self, message: str, expansions: int, max_expansions: int) -> None:
        super().__init__(message)
        self.expansions = expansions
        self.max_expansions = max_expansions


class UnreachableGoalError(PlanningError):
    """No chain of free, linked nodes joins the start node to the goal node.

    Attributes
    ----------
    i_start, i_goal : int
        Grid indices of the start and goal nodes.
    """

    def __init__(self, message: str, i_start: int, i_goal: int) -> None:
        super().__init__(message)
        self.i_start = i_start
        self.i_goal = i_goal


class InfeasibleTrajectoryError(PlanningError):
    """No path was found whose continuous curve keeps every constraint with the margin.

    Raised by the searches with ``feasibility="continuous"`` (docs/design.md section
    6.5) when the open set runs empty or the expansion cap is hit before a goal
    candidate with a certified curve reaches the top of the open set. No path is
    returned: a violating path is never reported as a success.

    Attributes
    ----------
    expansions : int
        Expansions made.
    max_expansions : int
        The cap.
    margin_deg : float
        The margin the curve had to keep, deg.
    best_margin_deg : float
        The largest certified worst margin of any rejected goal candidate, deg
        (``-inf`` if no goal candidate was seen).
    """

    def __init__(
        self,
        message: str,
        expansions: int,
        max_expansions: int,
        margin_deg: float,
        best_margin_deg: float,
    ) -> None:
        PlanningError.__init__(self, message)
        self.expansions = expansions
        self.max_expansions = max_expansions
        self.margin_deg = margin_deg
        self.best_margin_deg = best_margin_deg


class InfeasibleAtLimitError(InfeasibleTrajectoryError, ExpansionLimitError):
    """No feasible trajectory within the expansion cap (a raised cap may still find one).

    Both an :class:`InfeasibleTrajectoryError` and an :class:`ExpansionLimitError`.
    """

    def __init__(
        self,
        message: str,
        expansions: int,
        max_expansions: int,
        margin_deg: float,
        best_margin_deg: float,
    ) -> None:
        InfeasibleTrajectoryError.__init__(
            self, message, expansions, max_expansions, margin_deg, best_margin_deg
        )


def _infeasible_error(
    kind: str, grid: MRPGrid, expansions: int, cap: int, checker: CurveChecker, best: float
) -> InfeasibleTrajectoryError:
    why = (
        f"hit max_expansions={cap}"
        if expansions >= cap
        else f"exhausted the open set after {expansions} expansions"
    )
    seen = (
        "no goal candidate was reached"
        if best == -math.inf
        else f"the best rejected trajectory has a worst margin of {math.degrees(best):.3g} deg"
    )
    cls = InfeasibleAtLimitError if expansions >= cap else InfeasibleTrajectoryError
    return cls(
        f"{kind} {why} without finding a trajectory whose continuous curve keeps "
        f"margin_deg={checker.margin_deg:g} from every constraint on this grid (N={grid.N}); "
        f"{seen}; no path is returned. Raise max_expansions, refine the grid (larger N), "
        "lower margin_deg, or plan with feasibility='waypoints' (the paper's rule)",
        expansions,
        cap,
        checker.margin_deg,
        -math.inf if best == -math.inf else math.degrees(best),
    )


@dataclass(frozen=True)
class SearchResult:
    """Outcome of one graph search.

    Attributes
    ----------
    node_path : ndarray of int64, shape (k,)
        Grid indices from the start node to the goal node.
    expansions : int
        Nodes expanded (taken from the open set and closed; the goal's final pop is not
        counted, as in Basilisk).
    evaluations : int
        Trajectory evaluations made by the search (0 for metric A*).
    search_cost : float
        Metric A*: the path length ``sum d`` (MRP distance, dimensionless). Effort A*: the goal's
        priority, the cost of the fitted trajectory (N m s for C0/C1, J for C2) as the
        compiled :class:`~attgym.model.costs.CostModel` computes it.
    """

    node_path: IntArray
    expansions: int
    evaluations: int
    search_cost: float


@dataclass(frozen=True)
class SearchProblem:
    """What a search solves: the problem graph and the objective, with its compiled parts.

    The searches trust it (no checks on their hot path): the objective is validated
    when it is built, and :func:`attgym.planning.plan` checks the rest at the public
    edge (reachability, a cost that fits the method).

    Attributes
    ----------
    graph : ProblemGraph
        The grid with the exact start and goal attitudes and their node indices.
    objective : Objective
        The ranked cost (C0, C1 or C2 at the model's eta for effort A* and beam search;
        ignored by metric A*), the feasibility rule and the margin.
    model : CostModel or None
        The compiled cost the searches rank by (:meth:`CostModel.for_objective`); None
        for metric A*, which fits no trajectory to rank.
    checker : CurveChecker or None
        The certified continuous-curve check at the objective's margin
        (:meth:`Objective.curve_checker`): with it, only a path whose whole curve keeps
        the margin is returned (docs/design.md §6.5); None for the waypoint rule or a
        scenario without constraints.
    """

    graph: ProblemGraph
    objective: Objective
    model: CostModel | None = None
    checker: CurveChecker | None = None

    @classmethod
    def for_scenario(
        cls,
        scenario: Scenario,
        objective: Objective,
        graph: ProblemGraph | None = None,
        model: CostModel | None = None,
    ) -> SearchProblem:
        """The search problem of a scenario and an objective.

        Parameters
        ----------
        scenario : Scenario
        objective : Objective
        graph : ProblemGraph, optional
            Default the scenario's cached :func:`~attgym.model.problem.problem_graph`
            (its own constraints: a positive margin needs the inflated grid of
            :func:`attgym.planning.plan`).
        model : CostModel, optional
            Default :meth:`CostModel.for_objective` (the objective's cost alone).

        Returns
        -------
        SearchProblem
        """
        g = problem_graph(scenario) if graph is None else graph
        m = CostModel.for_objective(scenario, objective) if model is None else model
        return cls(g, objective, m, objective.curve_checker(scenario, m))

    @property
    def grid(self) -> MRPGrid:
        """The grid with the exact endpoints."""
        return self.graph.grid

    @property
    def i_start(self) -> int:
        """Start node index."""
        return self.graph.i_start

    @property
    def i_goal(self) -> int:
        """Goal node index."""
        return self.graph.i_goal

    @property
    def cost(self) -> str:
        """The ranked cost's name (the objective's)."""
        return self.objective.cost


def _key(grid: MRPGrid, i: int) -> tuple[int, ...]:
    return tuple(int(x) for x in grid.keys[i])


def angle_heuristic(sigma_BN: FloatArray, sigma_goal_BN: FloatArray) -> FloatArray:
    """Quarter rotation angle to the goal, ``Phi / 4``: the consistent A* heuristic.

    ``Phi = 4 atan2(min(|q - q_g|, |q + q_g|), max(|q - q_g|, |q + q_g|))`` with the unit
    quaternions ``q`` of the attitudes (accurate at small and large angles).

    Parameters
    ----------
    sigma_BN : ndarray, shape (K, 3)
        Node attitudes (any MRP set).
    sigma_goal_BN : ndarray, shape (3,)
        Goal attitude.

    Returns
    -------
    ndarray, shape (K,)
        ``Phi(node, goal) / 4`` in rad / 4, in ``[0, pi/4]``; a lower bound of the
        distance ``d`` along any path of the grid (module docstring).
    """
    q = mrp_to_quat(sigma_BN)
    qg = mrp_to_quat(sigma_goal_BN)
    a = np.linalg.norm(q - qg, axis=-1)
    b = np.linalg.norm(q + qg, axis=-1)
    return np.asarray(np.arctan2(np.minimum(a, b), np.maximum(a, b)), dtype=np.float64)


def check_reachable(
    grid: MRPGrid, i_start: int, i_goal: int, labels: IntArray | None = None
) -> None:
    """Fail fast when the goal node cannot be reached from the start node.

    Parameters
    ----------
    grid : MRPGrid
    i_start, i_goal : int
        Node indices.
    labels : ndarray of int, shape (K,), optional
        :func:`component_labels` of ``grid`` (or of a grid with the same links), if known.

    Raises
    ------
    UnreachableGoalError
        Naming both nodes, the size of the start's component and what to do.
    """
    lab = component_labels(grid) if labels is None else labels
    if lab[i_start] == lab[i_goal]:
        return
    n_comp = int(np.count_nonzero(lab == lab[i_start]))
    n_free = int(np.count_nonzero(grid.free))
    raise UnreachableGoalError(
        f"the goal node {_key(grid, i_goal)} cannot be reached from the start node "
        f"{_key(grid, i_start)}: the constraints wall it off on this grid (N={grid.N}; the "
        f"start's connected region has {n_comp} of the {n_free} free nodes). Relax or "
        "remove a constraint, move the goal, or refine the grid (larger N)",
        i_start,
        i_goal,
    )


def _backtrack(parent: list[int], node: int) -> list[int]:
    path = [node]
    while parent[node] >= 0:
        node = parent[node]
        path.append(node)
    path.reverse()
    return path


def _limit_error(kind: str, expansions: int, cap: int, hint: str) -> ExpansionLimitError:
    return ExpansionLimitError(
        f"{kind} stopped after max_expansions={cap} expansions without the goal reaching "
        f"the top of the open set; no path is returned. {hint}",
        expansions,
        cap,
    )


def metric_astar(
    problem: SearchProblem, max_expansions: int, heuristic: str = "angle"
) -> SearchResult:
    """Shortest path of the grid graph by A* on the distance ``d`` (docs/design.md §6).

    The loop is compiled (:func:`attgym.core.astar_kernels.metric_run`) and returns to
    Python only to check the curve of a goal candidate; it expands the nodes of
    :func:`metric_astar_reference` in the same order (module docstring).

    Parameters
    ----------
    problem : SearchProblem
        The grid with the exact start and goal attitudes (free, distinct nodes); its
        cost is ignored. With a ``checker`` (``feasibility="continuous"``), the goal is
        relaxed from a node only when the whole curve through the path to it and the
        goal is certified (docs/design.md §6.5). When the unchecked shortest path is
        feasible the result is that path, node for node.
    max_expansions : int
        Cap on expansions (reopened nodes count again).
    heuristic : {"angle", "distance"}
        ``"angle"``: :func:`angle_heuristic`, consistent, so the result is a shortest path.
        ``"distance"``: ``d(n, goal)`` as Basilisk (not admissible, see module docstring).

    Returns
    -------
    SearchResult
        ``search_cost`` is the path length ``sum d``.

    Raises
    ------
    ExpansionLimitError
        If the cap is hit (without a checker).
    UnreachableGoalError
        If the open set runs empty (without a checker).
    InfeasibleTrajectoryError
        With a checker, instead of either.
    """
    grid, i_start, i_goal, checker = problem.grid, problem.i_start, problem.i_goal, problem.checker
    sig = grid.sigma
    h = _metric_heuristic(sig, i_goal, heuristic)
    hk = tie_round_array(h)
    K = len(grid)
    g = np.full(K, np.inf)
    gk = np.full(K, np.inf)
    parent = np.full(K, -1, dtype=np.int64)
    g[i_start] = gk[i_start] = 0.0
    heap = np.empty((64, 4))
    heap[0] = (hk[i_start], hk[i_start], i_start, 0.0)
    st = np.zeros(5, dtype=np.int64)
    st[_ak.ST_SIZE] = 1
    best = -math.inf  # best decision margin of a rejected goal candidate, rad
    accept = False
    while True:
        status, heap = _ak.metric_run(
            grid.indptr, grid.indices, grid.edge_length, h, hk, g, gk, parent, heap, st,
            i_goal, max_expansions, checker is not None, accept,
        )  # fmt: skip
        if status == _ak.FOUND:
            path = _ak.backtrack(parent, i_goal)
            return SearchResult(path, int(st[_ak.ST_EXPANSIONS]), 0, float(g[i_goal]))
        if status != _ak.CHECK:
            break
        assert checker is not None
        n = int(st[_ak.ST_NODE])
        mg = checker.path_margin(sig[[*_ak.backtrack(parent, n).tolist(), i_goal]])
        accept = mg > checker.mu
        if not accept:
            best = max(best, mg)
    expansions = int(st[_ak.ST_EXPANSIONS])
    raise _metric_failure(
        grid, i_start, i_goal, expansions, max_expansions, checker, best, status == _ak.LIMIT
    )


def _metric_failure(
    grid: MRPGrid,
    i_start: int,
    i_goal: int,
    expansions: int,
    cap: int,
    checker: CurveChecker | None,
    best: float,
    limit: bool,
) -> PlanningError:
    """The error of a metric A* that hit its cap (``limit``) or ran out of open nodes."""
    if checker is not None:
        return _infeasible_error("metric A*", grid, expansions, cap, checker, best)
    if limit:
        return _limit_error(
            "metric A*",
            expansions,
            cap,
            "Raise max_expansions (a grid of K nodes needs at most about K).",
        )
    return UnreachableGoalError(
        f"metric A* exhausted the open set: the goal node {_key(grid, i_goal)} cannot be "
        f"reached from the start node {_key(grid, i_start)} (N={grid.N}). Relax a "
        "constraint, move the goal, or refine the grid (larger N)",
        i_start,
        i_goal,
    )


def _metric_heuristic(sig: FloatArray, i_goal: int, heuristic: str) -> FloatArray:
    """Metric A*'s heuristic of every node: :func:`angle_heuristic` or ``d(n, goal)``."""
    if heuristic == "angle":
        return angle_heuristic(sig, sig[i_goal])
    return np.asarray(mrp_distance(sig, sig[i_goal]), dtype=np.float64)


def metric_astar_reference(
    problem: SearchProblem, max_expansions: int, heuristic: str = "angle"
) -> SearchResult:
    """:func:`metric_astar` in Python with :mod:`heapq`: the reference of its compiled loop.

    Same parameters, result and errors as :func:`metric_astar`.
    """
    grid, i_start, i_goal, checker = problem.grid, problem.i_start, problem.i_goal, problem.checker
    sig = grid.sigma
    h_arr = _metric_heuristic(sig, i_goal, heuristic)
    h = h_arr.tolist()
    hk = tie_round_array(h_arr).tolist()
    indptr = grid.indptr.tolist()
    indices = grid.indices
    length = grid.edge_length
    inf = float("inf")
    g = [inf] * len(h)
    gk = [inf] * len(h)  # tie keys of g
    parent = [-1] * len(h)
    g[i_start] = gk[i_start] = 0.0
    # entries (key(f), key(h), node, g at push): the last field only identifies the entry
    heap: list[tuple[float, float, int, float]] = [(hk[i_start], hk[i_start], i_start, 0.0)]
    pop, push = heapq.heappop, heapq.heappush
    expansions = 0
    best = -math.inf  # best decision margin of a rejected goal candidate, rad
    while heap:
        _, _, n, g_push = pop(heap)
        gn = g[n]
        if g_push != gn:  # superseded entry
            continue
        if n == i_goal:
            path = np.asarray(_backtrack(parent, n), dtype=np.int64)
            return SearchResult(path, expansions, 0, gn)
        if expansions >= max_expansions:
            raise _metric_failure(
                grid, i_start, i_goal, expansions, max_expansions, checker, best, True
            )
        expansions += 1
        a, b = indptr[n], indptr[n + 1]
        for j, w in zip(indices[a:b].tolist(), length[a:b].tolist(), strict=True):
            gj = gn + w
            kj = tie_round(gj)
            if kj < gk[j]:
                if checker is not None and j == i_goal:
                    mg = checker.path_margin(sig[[*_backtrack(parent, n), j]])
                    if not mg > checker.mu:
                        best = max(best, mg)
                        continue
                g[j] = gj
                gk[j] = kj
                parent[j] = n
                push(heap, (tie_round(gj + h[j]), hk[j], j, gj))
    raise _metric_failure(grid, i_start, i_goal, expansions, max_expansions, checker, best, False)


def effort_astar(
    problem: SearchProblem,
    max_expansions: int,
    on_expansion: Callable[[int], object] | None = None,
    prune: bool = False,
) -> SearchResult:
    """Effort-based A* (paper section 4, Basilisk's ``effortBasedAStar``; docs/design.md §6).

    The loop is compiled (:func:`attgym.planning.effort_kernel.effort_run`); it expands
    the nodes of :func:`effort_astar_reference` in the same order, evaluates the same
    candidates and returns the same path (module docstring).

    Parameters
    ----------
    problem : SearchProblem
        The grid with the exact start and goal attitudes (free, distinct, connected
        nodes: see :func:`check_reachable`); the priority is its objective's cost (C0,
        C1 or C2, eq. 26, 27 or 29) by its ``model`` (whose ``eta`` is the C2
        efficiency). With a ``checker`` (``feasibility="continuous"``), a goal candidate
        is kept only when its whole curve is certified to keep the margin
        (docs/design.md §6.5), so the goal's priority is that of the best feasible
        trajectory found so far. When the unchecked search's path is feasible, the
        result is that path, node for node.
    max_expansions : int
        Cap on expansions.
    on_expansion : callable, optional
        Called with the number of expansions after each (progress bars).
    prune : bool
        With a checker, also drop every candidate whose curve violates the margin up to
        the candidate's own waypoint.

    Returns
    -------
    SearchResult
        ``search_cost`` is the goal's priority.

    Raises
    ------
    ExpansionLimitError
        If the cap is hit (without a checker).
    UnreachableGoalError
        If the open set runs empty (without a checker; cannot happen after
        :func:`check_reachable`).
    InfeasibleTrajectoryError
        With a checker, instead of either.
    """
    grid, i_start, i_goal, checker = problem.grid, problem.i_start, problem.i_goal, problem.checker
    model, cost = problem.model, problem.cost
    assert model is not None
    K = len(grid)
    prio = np.full(K, np.inf)
    prio_k = np.full(K, np.inf)
    parent = np.full(K, -1, dtype=np.int64)
    closed = np.zeros(K, dtype=bool)
    prio[i_start] = prio_k[i_start] = 0.0
    heap = np.empty((64, 4))
    heap[0] = (0.0, i_start, i_start, 0.0)  # (key(p), node, node, p)
    st = np.zeros(4, dtype=np.int64)
    st[_ek.ST_SIZE] = 1
    best = np.full(1, -math.inf)  # best decision margin of a rejected goal candidate, rad
    if checker is None:
        check, cargs = _ek.CHECK_NONE, _NO_CHECK
    else:
        check = _ek.CHECK_ALL if prune else _ek.CHECK_GOAL
        cargs = checker.kernel_args
    steps = 0 if on_expansion is None else 1
    index = COST_NAMES.index(cost)
    sig = np.ascontiguousarray(grid.sigma)
    while True:
        status, heap = _ek.effort_run(
            grid.indptr, grid.indices, sig, i_goal, max_expansions, steps,
            model.args, index, model.eta, check, cargs,
            prio, prio_k, parent, closed, heap, st, best,
        )  # fmt: skip
        if status != _ek.PAUSED:
            break
        assert on_expansion is not None
        on_expansion(int(st[_ek.ST_EXPANSIONS]))
    if checker is not None:
        checker.checks += int(st[_ek.ST_CHECKS])
    expansions, evaluations = int(st[_ek.ST_EXPANSIONS]), int(st[_ek.ST_EVALUATIONS])
    if status == _ek.FOUND:
        path = _ak.backtrack(parent, i_goal)
        return SearchResult(path, expansions, evaluations, float(prio[i_goal]))
    raise _effort_failure(problem, expansions, max_expansions, float(best[0]), status == _ek.LIMIT)


def _effort_failure(
    problem: SearchProblem, expansions: int, cap: int, best: float, limit: bool
) -> PlanningError:
    """The error of an effort A* that hit its cap (``limit``) or ran out of open nodes."""
    grid, checker, cost = problem.grid, problem.checker, problem.cost
    if checker is not None:
        return _infeasible_error(f"effort A* ({cost})", grid, expansions, cap, checker, best)
    if limit:
        return _limit_error(
            f"effort A* ({cost})",
            expansions,
            cap,
            "Raise max_expansions, coarsen the grid (smaller N), or plan with method='metric'.",
        )
    i_start, i_goal = problem.i_start, problem.i_goal
    return UnreachableGoalError(
        f"effort A* ({cost}) exhausted the open set: the goal node {_key(grid, i_goal)} "
        f"cannot be reached from the start node {_key(grid, i_start)} (N={grid.N}). Relax "
        "a constraint, move the goal, or refine the grid (larger N)",
        i_start,
        i_goal,
    )


def effort_astar_reference(
    problem: SearchProblem,
    max_expansions: int,
    on_expansion: Callable[[int], object] | None = None,
    prune: bool = False,
) -> SearchResult:
    """:func:`effort_astar` in Python with :mod:`heapq`: the reference of its compiled loop.

    Same parameters, result and errors as :func:`effort_astar`.
    """
    grid, i_start, i_goal, checker = problem.grid, problem.i_start, problem.i_goal, problem.checker
    model, cost = problem.model, problem.cost
    assert model is not None
    sig = grid.sigma
    goal = np.ascontiguousarray(sig[i_goal])
    indptr = grid.indptr
    indices = grid.indices
    K = len(grid)
    inf = float("inf")
    prio = [inf] * K
    prio_k = [inf] * K  # tie keys of prio
    parent = [-1] * K
    closed = np.zeros(K, dtype=bool)
    prio[i_start] = prio_k[i_start] = 0.0
    # entries (key(p), node, p): the last field only identifies the entry
    heap: list[tuple[float, int, float]] = [(0.0, i_start, 0.0)]
    pop, push = heapq.heappop, heapq.heappush
    extensions, select = model.extensions, model.select
    expansions = 0
    evaluations = 0
    best = -math.inf  # best decision margin of a rejected goal candidate, rad
    while heap:
        _, n, p = pop(heap)
        if closed[n] or p != prio[n]:  # superseded entry
            continue
        if n == i_goal:
            path = np.asarray(_backtrack(parent, n), dtype=np.int64)
            return SearchResult(path, expansions, evaluations, p)
        if expansions >= max_expansions:
            raise _effort_failure(problem, expansions, max_expansions, best, True)
        expansions += 1
        closed[n] = True
        nb = indices[indptr[n] : indptr[n + 1]]
        nb = nb[~closed[nb]]
        if nb.size:
            prefix = sig[_backtrack(parent, n)]
            parts = extensions(prefix, sig[nb], goal, nb == i_goal)
            evaluations += nb.size
            pj_all = select(parts, cost)
            if checker is not None:
                is_goal = nb == i_goal
                check = np.ones(nb.size, dtype=bool) if prune else is_goal
                if check.any():
                    mg = checker.extension_margins(prefix, sig[nb], goal, is_goal, check)
                    ok = mg > checker.mu
                    rejected_goal = is_goal & ~ok
                    if rejected_goal.any():
                        best = max(best, float(np.max(mg[rejected_goal])))
                    if not ok.all():
                        nb, pj_all = nb[ok], pj_all[ok]
            keys = tie_round_array(pj_all).tolist()
            for j, pj, kj in zip(nb.tolist(), pj_all.tolist(), keys, strict=True):
                if kj < prio_k[j]:
                    prio[j] = pj
                    prio_k[j] = kj
                    parent[j] = n
                    push(heap, (kj, j, pj))
        if on_expansion is not None:
            on_expansion(expansions)
    raise _effort_failure(problem, expansions, max_expansions, best, False)


def effort_search(
    problem: SearchProblem,
    max_expansions: int = DEFAULT_MAX_EXPANSIONS_EFFORT,
    on_expansion: Callable[[int], object] | None = None,
    prune: bool | None = None,
) -> SearchResult:
    """Effort A* with the feasibility strategy of docs/design.md §6.5.

    With a checker and ``prune=None``: :func:`effort_astar` without pruning (its path,
    node for node, when the unchecked search's path is feasible), and, if it finds no
    feasible trajectory, again with ``prune=True``. Without a checker, or with
    ``prune`` given, one :func:`effort_astar`.

    Parameters
    ----------
    problem : SearchProblem
    max_expansions : int
        Cap on expansions of each search (default
        :data:`DEFAULT_MAX_EXPANSIONS_EFFORT`).
    on_expansion : callable, optional
        As in :func:`effort_astar`.
    prune : bool, optional
        Force one search with (True) or without (False) pruning.

    Returns
    -------
    SearchResult

    Raises
    ------
    PlanningError
        The errors of :func:`effort_astar`.
    """
    if problem.checker is None or prune is not None:
        return effort_astar(problem, max_expansions, on_expansion, bool(prune))
    try:
        return effort_astar(problem, max_expansions, on_expansion, False)
    except InfeasibleTrajectoryError:
        return effort_astar(problem, max_expansions, on_expansion, True)

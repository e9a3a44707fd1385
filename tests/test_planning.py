"""Planners: metric A* against Dijkstra, effort A*, errors, determinism (docs/design.md §6)."""

from __future__ import annotations

import itertools
import json
from typing import Any

import numpy as np
import pytest
import scipy.sparse.csgraph

from attgym.core.mrp import mrp_distance
from attgym.model.constraints import KeepIn, KeepOut, is_compliant
from attgym.model.costs import evaluate_path
from attgym.model.mrp_grid import MRPGrid
from attgym.model.scenario import Scenario
from attgym.model.spacecraft import Spacecraft
from attgym.planning import (
    ExpansionLimitError,
    Plan,
    PlanningError,
    UnreachableGoalError,
    angle_heuristic,
    clear_grid_cache,
    plan,
)
from attgym.scenarios.paper import paper_case

pytestmark = pytest.mark.filterwarnings("ignore::attgym.planning.ConstraintViolationWarning")


def random_instance(seed: int, N: int = 5) -> Scenario | None:
    """Seeded instance: 1-2 keep-out cones, random attitudes, rates and wheel speeds."""
    rng = np.random.default_rng(seed)
    cons = tuple(
        KeepOut(rng.normal(size=3), rng.normal(size=3), float(rng.uniform(15.0, 30.0)))
        for _ in range(int(rng.integers(1, 3)))
    )
    for _ in range(50):
        q = rng.normal(size=(2, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        q *= np.sign(q[:, :1])
        s = q[:, 1:] / (1.0 + q[:, :1])
        if np.all(is_compliant(cons, s)) and np.linalg.norm(s[0] - s[1]) > 0.5:
            break
    else:
        return None
    sc = Spacecraft.four_wheel() if rng.integers(0, 2) else Spacecraft.three_wheel()
    try:
        return Scenario(
            spacecraft=sc,
            constraints=cons,
            sigma_BN_start=tuple(s[0]),
            sigma_BN_goal=tuple(s[1]),
            omega_BN_B_start=tuple(rng.uniform(-0.02, 0.02, 3)),
            Omega_start=tuple(rng.uniform(-300.0, 300.0, sc.M)),
            N=N,
        )
    except ValueError:
        return None


def instances(n: int, N: int | tuple[int, ...] = 5, first_seed: int = 0) -> list[Scenario]:
    out: list[Scenario] = []
    seed = first_seed
    Ns = (N,) if isinstance(N, int) else N
    while len(out) < n:
        sc = random_instance(seed, Ns[seed % len(Ns)])
        seed += 1
        if sc is None:
            continue
        grid = MRPGrid(sc.N, sc.constraints)
        try:
            g, i0, i1 = grid.with_endpoints(sc.sigma_start, sc.sigma_goal)
        except ValueError:
            continue
        if np.isfinite(scipy.sparse.csgraph.dijkstra(g.adjacency(), indices=i0)[i1]):
            out.append(sc)
    return out


def endpoint_grid(sc: Scenario) -> tuple[MRPGrid, int, int]:
    return MRPGrid(sc.N, sc.constraints).with_endpoints(sc.sigma_start, sc.sigma_goal)


def assert_linked_path(grid: MRPGrid, path: np.ndarray) -> None:
    for a, b in itertools.pairwise(path.tolist()):
        assert int(b) in grid.neighbors(int(a)).tolist(), f"{a} -> {b} is not a link"


# -- metric A* -----------------------------------------------------------------------------------
def test_metric_astar_matches_dijkstra_on_random_instances() -> None:
    for sc in instances(10, N=(5, 6, 7)):
        p = plan(sc, feasibility="waypoints")  # the graph optimum: the paper's rule
        grid, i0, i1 = endpoint_grid(sc)
        best = scipy.sparse.csgraph.dijkstra(grid.adjacency(), indices=i0)[i1]
        length = float(np.sum(mrp_distance(p.waypoints[:-1], p.waypoints[1:])))
        assert length == pytest.approx(best, rel=1e-12, abs=1e-12)
        assert p.path_length == pytest.approx(best, rel=1e-12, abs=1e-12)
        assert p.node_path[0] == i0 and p.node_path[-1] == i1
        assert_linked_path(grid, p.node_path)
        assert p.expansions >= 1 and p.evaluations == 1


def test_angle_heuristic_is_consistent_and_distance_is_not() -> None:
    # h(u) <= d(u, v) + h(v) on every link: the property that makes metric A* optimal.
    worst_angle, worst_dist = -np.inf, -np.inf
    for N in (5, 7):
        grid = MRPGrid(N)
        src = np.repeat(np.arange(len(grid)), np.diff(grid.indptr))
        for goal in np.random.default_rng(N).choice(len(grid), 25, replace=False):
            for h, name in (
                (angle_heuristic(grid.sigma, grid.sigma[goal]), "angle"),
                (mrp_distance(grid.sigma, grid.sigma[goal]), "distance"),
            ):
                slack = float(np.max(h[src] - grid.edge_length - h[grid.indices]))
                if name == "angle":
                    worst_angle = max(worst_angle, slack)
                else:
                    worst_dist = max(worst_dist, slack)
    assert worst_angle <= 1e-12
    assert worst_dist > 1e-3  # d(n, goal) (Basilisk's heuristic) breaks the triangle inequality


def _search_outcome(search: Any, *args: Any) -> tuple[Any, ...]:
    try:
        r = search(*args)
    except PlanningError as exc:
        return (type(exc).__name__, str(exc), getattr(exc, "expansions", None))
    return (r.node_path.tolist(), r.expansions, r.evaluations, r.search_cost)


def test_compiled_metric_astar_equals_the_python_reference() -> None:
    """Paths, expansions, costs and errors, both heuristics, with and without the checker."""
    from attgym.model.costs import CostModel
    from attgym.model.objective import Objective
    from attgym.model.problem import ProblemGraph
    from attgym.planning import astar
    from attgym.scenarios import get_suite

    seen = set()
    for suite in ("train", "hard"):
        s = get_suite(suite)
        for i in range(25):
            sc = s[i]
            pg = ProblemGraph.build(sc.N, sc.constraints, sc.sigma_start, sc.sigma_goal)
            checker = CostModel(sc).curve_checker(sc.constraints, 0.0)
            for heuristic, chk, cap in itertools.product(
                ("angle", "distance"), (None, checker), (4 * len(pg.grid), 6)
            ):
                problem = astar.SearchProblem(pg, Objective("metric"), None, chk)
                args = (problem, cap, heuristic)
                got = _search_outcome(astar.metric_astar, *args)
                assert got == _search_outcome(astar.metric_astar_reference, *args)
                seen.add(got[0] if isinstance(got[0], str) else "path")
    assert {"path", "ExpansionLimitError", "InfeasibleAtLimitError"} <= seen


def test_compiled_effort_astar_equals_the_python_reference() -> None:
    """Paths, expansions, evaluations, priorities, errors, progress calls and curve checks,
    for every cost, with and without the checker, pruning and a small cap."""
    from attgym.model.costs import CostModel
    from attgym.model.objective import Objective
    from attgym.model.problem import ProblemGraph
    from attgym.planning import astar
    from attgym.scenarios import get_suite

    seen = set()
    settings = (("C0", False, 2000), ("C1", True, 2000), ("C2", False, 2000), ("C1", False, 3))
    for suite in ("train", "hard"):
        s = get_suite(suite)
        for i in range(6):
            sc = s[i].replace(eta=0.5)
            pg = ProblemGraph.build(sc.N, sc.constraints, sc.sigma_start, sc.sigma_goal)
            for (cost, prune, cap), feasibility in itertools.product(
                settings, ("continuous", "waypoints")
            ):
                obj = Objective(cost, feasibility=feasibility)
                outcomes = []
                for search in (astar.effort_astar, astar.effort_astar_reference):
                    checker = obj.curve_checker(sc)
                    problem = astar.SearchProblem(
                        pg, obj, CostModel.for_objective(sc, obj), checker
                    )
                    ticks: list[int] = []
                    got = _search_outcome(search, problem, cap, ticks.append, prune)
                    outcomes.append((got, ticks, None if checker is None else checker.checks))
                assert outcomes[0] == outcomes[1]
                seen.add(outcomes[0][0][0] if isinstance(outcomes[0][0][0], str) else "path")
    assert {"path", "ExpansionLimitError", "InfeasibleAtLimitError"} <= seen


def test_metric_astar_is_deterministic() -> None:
    sc = instances(1, N=7, first_seed=3)[0]
    a = plan(sc)
    clear_grid_cache()
    b = plan(sc)
    c = plan(sc)
    assert a.node_path.tolist() == b.node_path.tolist() == c.node_path.tolist()
    assert np.array_equal(a.waypoints, b.waypoints)


# -- effort A* -----------------------------------------------------------------------------------
@pytest.mark.parametrize("cost", ["C0", "C1", "C2"])
def test_effort_astar_reaches_goal_with_compliant_waypoints(cost: str) -> None:
    for sc in (paper_case("c"), *instances(2, N=5, first_seed=11)):
        p = plan(sc, method="effort", cost=cost)
        grid, i0, i1 = endpoint_grid(sc)
        assert p.node_path[0] == i0 and p.node_path[-1] == i1
        assert np.array_equal(p.waypoints[0], sc.sigma_start)
        assert np.array_equal(p.waypoints[-1], sc.sigma_goal)
        assert np.all(is_compliant(sc.constraints, p.waypoints))
        assert_linked_path(grid, p.node_path)
        assert p.method == "effort" and p.cost == cost
        assert p.evaluations > p.expansions >= 1
        # the search's priority of the goal is the cost of the returned trajectory
        assert p.search_cost == pytest.approx(p.costs[cost], rel=1e-9)


def test_effort_astar_is_deterministic() -> None:
    sc = paper_case("d")
    paths = [plan(sc, method="effort", cost="C1").node_path.tolist() for _ in range(2)]
    clear_grid_cache()
    paths.append(plan(sc, method="effort", cost="C1").node_path.tolist())
    assert paths[0] == paths[1] == paths[2]


@pytest.mark.parametrize("cost", ["C0", "C1", "C2"])
def test_effort_astar_beats_metric_on_average_under_its_cost(cost: str) -> None:
    ratios = []
    for sc in instances(12, N=5, first_seed=100):
        effort = plan(sc, method="effort", cost=cost).costs[cost]
        metric = plan(sc).costs[cost]
        ratios.append(effort / metric)
    assert float(np.mean(ratios)) < 0.95, ratios


# -- errors ----------------------------------------------------------------------------------------
def test_expansion_cap_raises() -> None:
    sc = paper_case("d")  # effort C0 needs 23 expansions
    with pytest.raises(ExpansionLimitError, match="max_expansions=3") as info:
        plan(sc, method="effort", cost="C0", max_expansions=3)
    assert info.value.expansions == 3 and info.value.max_expansions == 3
    assert isinstance(info.value, PlanningError) and isinstance(info.value, RuntimeError)
    with pytest.raises(ExpansionLimitError):
        plan(sc, max_expansions=2)


def walled_off() -> Scenario:
    # Allowed: +b_x within 30 deg of n_x, or -b_x within 30 deg of n_x. The two regions
    # are 120 deg apart in SO(3) and no link (at most ~100 deg at N = 5) joins them.
    keep_in = KeepIn([(1.0, 0.0, 0.0), (-1.0, 0.0, 0.0)], (1.0, 0.0, 0.0), 30.0)
    return Scenario(
        constraints=(keep_in,), sigma_BN_start=(0.0, 0.0, 0.0), sigma_BN_goal=(0.0, 0.0, 1.0), N=5
    )


@pytest.mark.parametrize("method", ["metric", "effort"])
def test_unreachable_goal_raises(method: str) -> None:
    with pytest.raises(UnreachableGoalError, match="cannot be reached") as info:
        plan(walled_off(), method=method, cost="C1")
    assert info.value.i_start != info.value.i_goal
    assert "Relax" in str(info.value)


def test_c2_with_eta_one_is_refused_for_effort() -> None:
    sc = paper_case("a")
    with pytest.raises(ValueError, match="no signal"):
        plan(sc, method="effort", cost="C2", eta=1.0)
    with pytest.raises(ValueError, match="no signal"):
        plan(sc.replace(eta=1.0), method="effort", cost="C2")
    p = plan(sc, eta=1.0)  # metric A* does not use the cost: fine, C2(1) reported
    assert p.costs["C2"] == pytest.approx(p.evaluation.KT - p.evaluation.K0, rel=1e-9)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"method": "dijkstra"}, "method='dijkstra'"),
        ({"cost": "C3"}, "cost='C3'"),
        ({"max_expansions": 0}, "max_expansions=0"),
        ({"eta": 1.5}, "eta"),
        ({"samples": 3}, "samples"),
        ({"heuristic": "zero"}, "heuristic='zero'"),
    ],
)
def test_bad_options_name_the_value(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        plan(paper_case("a"), **kwargs)  # type: ignore[arg-type]


# -- Plan ------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("method", "cost"), [("metric", "C0"), ("effort", "C1"), ("effort", "C0")])
def test_plan_costs_equal_evaluate_path(method: str, cost: str) -> None:
    sc = paper_case("b")
    p = plan(sc, method=method, cost=cost, eta=0.4)
    assert isinstance(p, Plan)
    assert set(p.costs) == {"C0", "C1", "C2"}
    ref = evaluate_path(sc.replace(eta=0.4), p.waypoints)
    for k in ("C0", "C1", "C2"):
        assert p.costs[k] == pytest.approx(ref.costs[k], rel=1e-12)
    assert p.eta == 0.4
    assert p.min_margin_deg == pytest.approx(ref.min_margin_deg, rel=1e-12)
    assert p.compliant == (ref.min_margin_deg > 0)
    assert p.trajectory.T == pytest.approx(ref.trajectory.T)
    assert p.wall_time_s >= p.timings["search_s"] > 0
    d = json.loads(json.dumps(p.to_dict(), allow_nan=False))
    assert d["costs"]["C1"] == p.costs["C1"]
    assert Scenario.from_dict(d["scenario"]) == p.scenario
    assert len(d["waypoints"]) == len(p.node_path) == len(d["node_keys"])


def test_options_override_the_scenario() -> None:
    sc = paper_case("a")
    p = plan(sc, method="effort", cost="C1", time_law="rate", samples=60, fit="lsq")
    assert (p.scenario.time_law, p.scenario.samples, p.scenario.fit) == ("rate", 60, "lsq")
    ref = evaluate_path(p.scenario, p.waypoints)
    assert p.costs["C1"] == pytest.approx(ref.costs["C1"], rel=1e-12)
    assert sc.time_law == "chord"  # the input is unchanged

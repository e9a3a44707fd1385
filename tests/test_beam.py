"""Beam search and local improvement (attgym.planning.beam) and plan()'s beam/best methods."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from attgym.core.ties import tie_round
from attgym.model.costs import CostModel
from attgym.model.objective import Objective
from attgym.model.problem import ProblemGraph
from attgym.planning import InfeasibleTrajectoryError, SearchProblem, plan
from attgym.planning.beam import _moves, beam_search, improve_path, path_cost
from attgym.policies import AStarPolicy, astar_solver_name, load_policy
from attgym.scenarios import get_suite


def _setup(i: int):
    sc = get_suite("test")[i]
    pg = ProblemGraph.build(sc.N, sc.constraints, sc.sigma_start, sc.sigma_goal)
    problem = SearchProblem.for_scenario(sc, Objective("C1"), pg)
    return sc, problem, problem.checker, pg


def _assert_valid_path(pg, path, checker):
    g = pg.grid
    path = [int(x) for x in path]
    assert path[0] == pg.i_start and path[-1] == pg.i_goal
    assert len(set(path)) == len(path), "a node visited twice"
    for a, b in itertools.pairwise(path):
        assert b in g.indices[g.indptr[a] : g.indptr[a + 1]], f"{a} -> {b} is not a link"
    assert checker.path_margin(g.sigma[path]) > checker.mu, "the curve is not certified"


@pytest.mark.parametrize("i", [0, 1, 5])
def test_beam_path_is_a_feasible_simple_path_with_its_cost(i):
    sc, problem, checker, pg = _setup(i)
    r = beam_search(problem, 8, 4 * (sc.N - 1), 10**6)
    _assert_valid_path(pg, r.node_path, checker)
    assert len(r.node_path) - 1 <= 4 * (sc.N - 1)
    # search_cost is the cost of the returned trajectory, as the full model computes it
    full = CostModel(sc).costs(np.ascontiguousarray(pg.grid.sigma[r.node_path]))["C1"]
    assert r.search_cost == pytest.approx(full, rel=1e-12)
    again = beam_search(problem, 8, 4 * (sc.N - 1), 10**6)
    assert np.array_equal(again.node_path, r.node_path)


def test_beam_respects_its_link_budget():
    _, problem, _, pg = _setup(0)
    hops = pg.hops()
    with pytest.raises(InfeasibleTrajectoryError, match="within"):
        beam_search(problem, 4, hops - 1, 10**6)


@pytest.mark.parametrize("i", [0, 3])
def test_improve_path_reaches_a_local_optimum_and_never_worsens(i):
    sc, problem, checker, pg = _setup(i)
    start = plan(sc, method="effort", cost="C1").node_path
    before = path_cost(problem, list(start))
    r = improve_path(problem, start)
    _assert_valid_path(pg, r.node_path, checker)
    assert r.search_cost <= before
    assert r.search_cost == path_cost(problem, list(r.node_path))
    # no delete / replace / insert move is both cheaper (by tie key) and feasible
    g = pg.grid
    nbr = {m: set(g.indices[g.indptr[m] : g.indptr[m + 1]].tolist()) for m in range(len(g.sigma))}
    key = tie_round(r.search_cost)
    for mv in _moves([int(x) for x in r.node_path], nbr):
        if tie_round(path_cost(problem, mv)) < key:
            assert checker.path_margin(g.sigma[mv]) <= checker.mu


def test_moves_are_paths_of_the_graph():
    sc, _, _, pg = _setup(2)
    g = pg.grid
    nbr = {m: set(g.indices[g.indptr[m] : g.indptr[m + 1]].tolist()) for m in range(len(g.sigma))}
    path = [int(x) for x in plan(sc, method="effort", cost="C1").node_path]
    moves = _moves(path, nbr)
    assert moves, "no move at all"
    for mv in moves:
        assert mv[0] == path[0] and mv[-1] == path[-1] and abs(len(mv) - len(path)) <= 1
        assert len(set(mv)) == len(mv)
        assert all(b in nbr[a] for a, b in itertools.pairwise(mv))


@pytest.mark.parametrize("i", [0, 1, 2, 4])
def test_best_is_no_worse_than_effort_astar_or_the_beam(i):
    sc = get_suite("test")[i]
    a = plan(sc, method="effort", cost="C1")
    b = plan(sc, method="beam", cost="C1")
    best = plan(sc, method="best", cost="C1")
    assert best.feasible and best.compliant and best.min_margin_deg > 0.0
    assert best.costs["C1"] <= a.costs["C1"] * (1 + 1e-12)
    assert best.costs["C1"] <= b.costs["C1"] * (1 + 1e-12)
    assert best.method == "best" and b.method == "beam"
    assert b.search_cost == pytest.approx(b.costs["C1"], rel=1e-12)


@pytest.mark.parametrize("width", [0, -1, 2.5, True, "8"])
def test_bad_beam_width_is_refused(width):
    sc = get_suite("test")[0]
    with pytest.raises(ValueError, match=r"beam_width=.* must be a positive integer"):
        plan(sc, method="beam", cost="C1", beam_width=width)


def test_beam_names_and_policies():
    assert astar_solver_name("beam", "C1") == "beam-C1"
    assert astar_solver_name("beam", "C1", beam_width=16) == "beam-C1"
    assert astar_solver_name("beam", "C1", beam_width=32) == "beam32-C1"
    assert astar_solver_name("best", "C1") == "best-known-C1"
    assert astar_solver_name("best", "C1", beam_width=8) == "best-known-C1-beam8"
    assert load_policy("beam").name == "beam-C1"
    assert load_policy("best-known").name == "best-known-C1"
    with pytest.raises(ValueError, match="method="):
        astar_solver_name("dfs", "C1")
    sc = get_suite("test")[0]
    sol = AStarPolicy("beam", "C1", beam_width=4).solve(sc)
    assert sol.node_path[0] != sol.node_path[-1] and sol.search_time_s > 0


@pytest.mark.parametrize("i", [0, 1, 5])
def test_beam_from_a_prefix_keeps_it_and_prices_the_whole_path(i):
    sc, problem, checker, pg = _setup(i)
    links = 4 * (sc.N - 1)
    full = beam_search(problem, 8, links, 10**6)
    default = beam_search(problem, 8, links, 10**6, prefix=[pg.i_start])
    assert np.array_equal(default.node_path, full.node_path)
    path = [int(n) for n in full.node_path]
    if len(path) < 3:
        pytest.skip("a one-link path has no interior prefix")  # pragma: no cover
    prefix = path[:2]
    r = beam_search(problem, 8, links, 10**6, prefix=prefix)
    got = [int(n) for n in r.node_path]
    assert got[:2] == prefix
    _assert_valid_path(pg, got, checker)
    assert r.search_cost == pytest.approx(path_cost(problem, got), rel=1e-12)
    # the link budget counts the prefix: a budget of the prefix's links alone finds nothing
    with pytest.raises(InfeasibleTrajectoryError):
        beam_search(problem, 8, 1, 10**6, prefix=prefix)

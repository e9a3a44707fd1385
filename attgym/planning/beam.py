"""Beam search and local improvement on the MRP grid: the deeper non-learned baselines.

Effort A* (:func:`attgym.planning.astar.effort_astar`) ranks a node by the cost of the
trajectory fitted through the path to it and then straight to the goal; it is not
admissible, so it can miss cheaper paths (docs/design.md §6). The two searches here use
the same priority and the same certified feasibility rule, and bound from below what a
planner or a policy on the same graph can reach:

:func:`beam_search`
    Breadth-first by depth (one link per layer). Every path of the beam is extended by
    each linked node it has not visited; each extension is ranked by the cost of the
    trajectory through ``path + [node] + [goal]`` (the goal not repeated), exactly effort
    A*'s priority (one :meth:`attgym.model.costs.CostModel.extensions` call per path).
    Extensions that reach the goal are complete paths: the cheapest whose whole
    continuous curve is certified (with a checker) is kept. Of the others, the ``width``
    cheapest with distinct end nodes form the next layer. The search ends when no
    extension ranks below the best complete path (by its own priority, as A* stops when
    the goal has the lowest priority), or the beam runs empty.

:func:`improve_path`
    Local search on the waypoint sequence of a feasible path: delete an interior node
    (its neighbours are linked), replace one by a node linked to both of its
    neighbours, or insert such a node between two consecutive ones. Each round scores
    every move by the cost of the whole fitted trajectory and applies the cheapest one
    that lowers the cost and keeps the curve certified; it stops when no move does (a
    local optimum of these moves) or after ``max_rounds``.

Determinism
    Costs are compared by their tie keys (:func:`attgym.core.ties.tie_round`); ties go to
    the extension of the earlier (cheaper) beam path, then to the lower slot order
    (:attr:`attgym.model.mrp_grid.MRPGrid.slots`), and, in :func:`improve_path`, to the earlier
    move in a fixed enumeration. The same inputs give the same path on every machine.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from attgym.core.ties import tie_round
from attgym.model.certification import CurveChecker
from attgym.model.mrp_grid import MRPGrid
from attgym.planning.astar import (
    InfeasibleTrajectoryError,
    SearchProblem,
    SearchResult,
    UnreachableGoalError,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = ["beam_search", "improve_path", "path_cost"]


def path_cost(problem: SearchProblem, path: list[int]) -> float:
    """The problem's cost (C0, C1 or C2 at its model's eta) of the trajectory through ``path``."""
    model = problem.model
    assert model is not None
    parts, _ = model.parts(np.ascontiguousarray(problem.grid.sigma[path]), 0)
    return float(model.select(parts, problem.cost))


def _feasible(grid: MRPGrid, path: list[int], checker: CurveChecker | None) -> bool:
    if checker is None:
        return True
    return checker.path_margin(grid.sigma[path]) > checker.mu


def beam_search(
    problem: SearchProblem,
    width: int,
    max_links: int,
    max_expansions: int,
    prefix: list[int] | None = None,
) -> SearchResult:
    """Beam search with effort A*'s priority (module docstring).

    Parameters
    ----------
    problem : SearchProblem
        The grid with the exact start and goal attitudes (free, distinct, connected
        nodes); the ranked cost is its objective's (C0, C1 or C2, eqs. 26, 27, 29) by
        its ``model``. With a ``checker``, a complete path counts only when its whole
        curve is certified (docs/design.md §6.5).
    width : int
        Paths kept per layer (>= 1).
    max_links : int
        Longest path searched, in links (the environment's episode limit is
        ``4 (N - 1)``).
    max_expansions : int
        Cap on the paths extended (all layers together).
    prefix : list of int, optional
        A path already taken, from ``i_start`` (its first node) to the node the search
        continues from; it is kept, costs count the whole trajectory, and ``max_links``
        counts its links too. Default: ``[i_start]``.

    Returns
    -------
    SearchResult
        ``search_cost``: the cost of the returned path's trajectory; ``expansions``: the
        paths extended; ``evaluations``: the trajectories fitted.

    Raises
    ------
    InfeasibleTrajectoryError
        With a checker, when no complete path is certified.
    UnreachableGoalError
        Without a checker, when no path reaches the goal.
    """
    grid, i_start, i_goal, checker = problem.grid, problem.i_start, problem.i_goal, problem.checker
    model, cost = problem.model, problem.cost
    assert model is not None
    sig = grid.sigma
    goal = np.ascontiguousarray(sig[i_goal])
    indptr, indices = grid.indptr, grid.indices
    beam: list[list[int]] = [list(prefix) if prefix else [i_start]]
    best_key, best_cost = math.inf, math.inf
    best_path: list[int] | None = None
    best_rejected = -math.inf
    expansions = evaluations = 0
    depth = len(beam[0]) - 1
    while beam and expansions < max_expansions and depth < max_links:
        depth += 1
        cands: list[tuple[float, int, int, int]] = []  # (key, beam rank, slot order, node)
        for rank, path in enumerate(beam):
            if expansions >= max_expansions:
                break
            m = path[-1]
            on = set(path)
            row = indices[indptr[m] : indptr[m + 1]]
            js = np.array([j for j in row.tolist() if j not in on], dtype=np.int64)
            if js.size == 0:
                continue
            expansions += 1
            evaluations += int(js.size)
            sig_path = np.ascontiguousarray(sig[path])
            cj = np.ascontiguousarray(sig[js])
            is_goal = js == i_goal
            p = model.select(model.extensions(sig_path, cj, goal, is_goal), cost)
            if is_goal.any():
                k = int(np.flatnonzero(is_goal)[0])
                key = tie_round(float(p[k]))
                if key < best_key:
                    ok = True
                    if checker is not None:
                        mg = float(
                            checker.extension_margins(sig_path, cj, goal, is_goal, is_goal)[k]
                        )
                        ok = mg > checker.mu
                        if not ok:
                            best_rejected = max(best_rejected, mg)
                    if ok:
                        best_key, best_cost, best_path = key, float(p[k]), [*path, i_goal]
            for k in np.flatnonzero(~is_goal).tolist():
                cands.append((tie_round(float(p[k])), rank, k, int(js[k])))
        if depth == max_links:
            break
        cands.sort()
        nxt: list[list[int]] = []
        ends: set[int] = set()
        for key, rank, _, j in cands:
            if key >= best_key or len(nxt) == width:
                break
            if j not in ends:
                ends.add(j)
                nxt.append([*beam[rank], j])
        beam = nxt
    if best_path is None:
        if checker is not None:
            seen = (
                "no path reached the goal"
                if best_rejected == -math.inf
                else f"the best rejected curve has a worst margin of "
                f"{math.degrees(best_rejected):.3g} deg"
            )
            raise InfeasibleTrajectoryError(
                f"beam search (width {width}) found no path to the goal whose continuous "
                f"curve keeps margin_deg={checker.margin_deg:g} within {max_links} links and "
                f"{expansions} expansions (N={grid.N}); {seen}. Widen the beam, raise "
                "max_expansions or use effort A*",
                expansions,
                max_expansions,
                checker.margin_deg,
                math.degrees(best_rejected) if best_rejected > -math.inf else -math.inf,
            )
        raise UnreachableGoalError(
            f"beam search (width {width}) reached no path to the goal within {max_links} "
            f"links and {expansions} expansions (N={grid.N}); widen the beam or raise "
            "max_expansions",
            i_start,
            i_goal,
        )
    return SearchResult(np.asarray(best_path, dtype=np.int64), expansions, evaluations, best_cost)


def _moves(path: list[int], nbr: dict[int, set[int]]) -> list[list[int]]:
    """Every delete, replace and insert move of ``path`` (a fixed order)."""
    on = set(path)
    out: list[list[int]] = []
    n = len(path)
    for i in range(1, n - 1):  # delete, then replace, node i
        a, b = path[i - 1], path[i + 1]
        if b in nbr[a]:
            out.append(path[:i] + path[i + 1 :])
        out.extend([*path[:i], c, *path[i + 1 :]] for c in sorted((nbr[a] & nbr[b]) - on))
    for i in range(n - 1):  # insert between i and i + 1
        a, b = path[i], path[i + 1]
        out.extend([*path[: i + 1], c, *path[i + 1 :]] for c in sorted((nbr[a] & nbr[b]) - on))
    return out


def improve_path(problem: SearchProblem, path: IntArray, max_rounds: int = 200) -> SearchResult:
    """Best-improvement local search on a path's waypoints (module docstring).

    Parameters
    ----------
    problem : SearchProblem
        The grid of ``path``, the ranked cost and, with a ``checker``, the rule that
        moves keep the curve certified.
    path : ndarray of int, shape (k,)
        A path from the start to the goal node (feasible, with a checker).
    max_rounds : int
        Cap on the applied moves.

    Returns
    -------
    SearchResult
        The improved path (``path`` itself when no move helps); ``expansions``: the moves
        applied; ``evaluations``: the trajectories fitted; ``search_cost``: its cost.
    """
    grid, checker = problem.grid, problem.checker
    indptr, indices = grid.indptr, grid.indices
    nbr: dict[int, set[int]] = {}

    def links(m: int) -> set[int]:
        s = nbr.get(m)
        if s is None:
            s = nbr[m] = set(indices[indptr[m] : indptr[m + 1]].tolist())
        return s

    cur = [int(x) for x in path]
    cur_cost = path_cost(problem, cur)
    cur_key = tie_round(cur_cost)
    applied = evaluations = 0
    while applied < max_rounds:
        for m in cur:
            links(m)
        for m in {c for a in cur for c in nbr[a]}:
            links(m)
        scored = []
        for order, mv in enumerate(_moves(cur, nbr)):
            c = path_cost(problem, mv)
            evaluations += 1
            if tie_round(c) < cur_key:
                scored.append((tie_round(c), order, c, mv))
        scored.sort(key=lambda t: (t[0], t[1]))
        for key, _, c, mv in scored:
            if _feasible(grid, mv, checker):
                cur, cur_cost, cur_key = mv, c, key
                applied += 1
                break
        else:
            break
    return SearchResult(np.asarray(cur, dtype=np.int64), applied, evaluations, cur_cost)

"""Compiled effort A* (the loop of :func:`attgym.planning.astar.effort_astar`).

The search is the one of :func:`attgym.planning.astar.effort_astar_reference`, step for
step (paper section 4, Basilisk's ``effortBasedAStar``; docs/design.md §6): the open set
is a binary heap of ``(key(p), node, node, p)`` entries compared lexicographically
(:mod:`attgym.core.astar_kernels`' heap), as :mod:`heapq` compares the reference's
``(key(p), node, p)`` tuples, so the entries leave the heap in the same order;
superseded and closed entries are skipped when popped; the candidates of an expansion
(the open neighbours, in slot order) are costed in one
:func:`attgym.core.paths.extension_costs` batch, the goal candidates (or, pruning, all)
checked by :func:`attgym.core.feasibility.extension_margins`; a node's priority and
backpointer are replaced only when the tie key (:func:`attgym.core.grid_kernels.tie_key`)
of the new priority is strictly smaller.

All the state lives in the arrays the caller passes (and in the returned heap, which
grows when full), so a search may be run in steps: :func:`effort_run` returns
:data:`PAUSED` after ``steps`` expansions (the caller reports progress, then calls
again). No input checks.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from attgym.core.astar_kernels import _pop, _push, backtrack
from attgym.core.dynamics import c2_mix
from attgym.core.feasibility import PackedCones, extension_margins
from attgym.core.grid_kernels import tie_key
from attgym.core.paths import CostArgs, PathParams, extension_costs

#: :func:`effort_run` outcomes: the goal was popped; the expansion cap was hit; the open
#: set ran empty; ``steps`` expansions were made (call again to go on).
FOUND, LIMIT, EXHAUSTED, PAUSED = 0, 1, 2, 3

#: Slots of the integer state: heap size, expansions, evaluations, margin checks made.
ST_SIZE, ST_EXPANSIONS, ST_EVALUATIONS, ST_CHECKS = 0, 1, 2, 3

#: :func:`effort_run`'s ``check``: no curve check, the goal candidates', every candidate's.
CHECK_NONE, CHECK_GOAL, CHECK_ALL = 0, 1, 2


@njit(cache=True)
def _priorities(
    parts: np.ndarray, cost: int, eta: float, out: np.ndarray
) -> None:  # pragma: no cover
    """The ranked cost of every row of ``parts`` (C, 4): C0, C1 or C2 at ``eta`` (eq. 29)."""
    for c in range(parts.shape[0]):
        if cost == 0:
            out[c] = parts[c, 0]
        elif cost == 1:
            out[c] = parts[c, 1]
        else:
            out[c] = c2_mix(parts[c, 2], parts[c, 3], eta)


@njit(cache=True)
def effort_run(
    indptr: np.ndarray,
    indices: np.ndarray,
    sigma: np.ndarray,
    i_goal: int,
    max_expansions: int,
    steps: int,
    args: CostArgs,
    cost: int,
    eta: float,
    check: int,
    checker: tuple[np.ndarray, np.ndarray, PathParams, PackedCones, float, float],
    prio: np.ndarray,
    prio_k: np.ndarray,
    parent: np.ndarray,
    closed: np.ndarray,
    heap: np.ndarray,
    st: np.ndarray,
    best: np.ndarray,
) -> tuple[int, np.ndarray]:  # pragma: no cover - compiled
    """Run effort A* until the goal is popped, the cap is hit or ``steps`` expansions.

    Parameters
    ----------
    indptr, indices : ndarray of int, shapes (K + 1,), (E,)
        Links, in slot order.
    sigma : ndarray, shape (K, 3), float64, C-contiguous
        Node attitudes (MRPs), the goal's exact at ``i_goal``.
    i_goal : int
    max_expansions : int
    steps : int
        Expansions before :data:`PAUSED` (``<= 0``: no pause).
    args : CostArgs
        The cost model's kernel arguments (:attr:`attgym.model.costs.CostModel.args`).
    cost : int
        The ranked cost: 0 C0, 1 C1, 2 C2 at ``eta``.
    eta : float
        C2's regeneration efficiency.
    check : int
        :data:`CHECK_NONE`, :data:`CHECK_GOAL` or :data:`CHECK_ALL` (pruning).
    checker : tuple
        The curve checker's ``(omega_0, omega_q, par, cones, mu, tol)``
        (:attr:`attgym.model.certification.CurveChecker.kernel_args`; ``cones`` without
        a cone certifies every curve, margin ``inf``).
    prio, prio_k : ndarray, shape (K,)
        Priorities and their tie keys (``inf`` where not reached); updated.
    parent : ndarray of int64, shape (K,)
        Backpointers (-1 for none); updated.
    closed : ndarray of bool, shape (K,)
        Expanded nodes; updated.
    heap : ndarray, shape (cap, 4)
        Open set, ``st[ST_SIZE]`` entries.
    st : ndarray of int64, shape (4,)
        Integer state (``ST_*``); updated.
    best : ndarray, shape (1,)
        Best decision margin of a rejected goal candidate, rad (``-inf``: none); updated.

    Returns
    -------
    status : int
        :data:`FOUND` (``prio[i_goal]`` is the goal's priority), :data:`LIMIT`,
        :data:`EXHAUSTED` or :data:`PAUSED`.
    heap : ndarray, shape (cap', 4)
        The open set (a new array when it grew).
    """
    omega_0, omega_q, par, cones, mu, tol = checker
    size = st[ST_SIZE]
    expansions = st[ST_EXPANSIONS]
    evaluations = st[ST_EVALUATIONS]
    checks = st[ST_CHECKS]
    goal = np.empty(3)
    for c in range(3):
        goal[c] = sigma[i_goal, c]
    any_cone = cones.beta.shape[0] > 0
    status = EXHAUSTED
    done = 0
    while True:
        if done == steps and steps > 0:
            status = PAUSED
            break
        if size == 0:
            break
        n, p = _pop(heap, size)
        size -= 1
        if closed[n] or p != prio[n]:  # superseded entry
            continue
        if n == i_goal:
            status = FOUND
            break
        if expansions >= max_expansions:
            status = LIMIT
            break
        expansions += 1
        closed[n] = True
        m = 0
        for e in range(indptr[n], indptr[n + 1]):
            if not closed[indices[e]]:
                m += 1
        if m > 0:
            nb = np.empty(m, dtype=np.int64)
            cands = np.empty((m, 3))
            is_goal = np.empty(m, dtype=np.bool_)
            k = 0
            for e in range(indptr[n], indptr[n + 1]):
                j = indices[e]
                if not closed[j]:
                    nb[k] = j
                    for c in range(3):
                        cands[k, c] = sigma[j, c]
                    is_goal[k] = j == i_goal
                    k += 1
            path = backtrack(parent, n)
            prefix = np.empty((path.shape[0], 3))
            for i in range(path.shape[0]):
                for c in range(3):
                    prefix[i, c] = sigma[path[i], c]
            parts = np.empty((m, 4))
            extension_costs(prefix, cands, goal, is_goal, args, parts)
            evaluations += m
            pj = np.empty(m)
            _priorities(parts, cost, eta, pj)
            keep = np.ones(m, dtype=np.bool_)
            if check != CHECK_NONE:
                flag = np.ones(m, dtype=np.bool_) if check == CHECK_ALL else is_goal
                n_flag = 0
                for c in range(m):
                    if flag[c]:
                        n_flag += 1
                if n_flag > 0:
                    mg = np.full(m, np.inf)
                    if any_cone:
                        checks += n_flag
                        extension_margins(
                            prefix, cands, goal, is_goal, flag, 1,
                            omega_0, omega_q, par, cones, mu, tol, mg,
                        )  # fmt: skip
                    for c in range(m):
                        keep[c] = mg[c] > mu
                        if is_goal[c] and not keep[c] and mg[c] > best[0]:
                            best[0] = mg[c]
            for c in range(m):
                if keep[c]:
                    j = nb[c]
                    kj = tie_key(pj[c])
                    if kj < prio_k[j]:
                        prio[j] = pj[c]
                        prio_k[j] = kj
                        parent[j] = n
                        heap = _push(heap, size, kj, float(j), j, pj[c])
                        size += 1
        done += 1
    st[ST_SIZE] = size
    st[ST_EXPANSIONS] = expansions
    st[ST_EVALUATIONS] = evaluations
    st[ST_CHECKS] = checks
    return status, heap

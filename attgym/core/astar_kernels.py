"""Compiled metric A* (the loop of :func:`attgym.planning.astar.metric_astar`).

The search is the one of :func:`attgym.planning.astar.metric_astar_reference`, step for
step: the open set is a binary heap of ``(key(f), key(h), node, g)`` entries compared
lexicographically, as :mod:`heapq` compares the reference's tuples (all entries differ:
a node's ``g`` only decreases), so the entries leave the heap in the same order;
superseded entries are skipped when popped; a node's ``g`` is replaced only when the tie
key (:func:`attgym.core.grid_kernels.tie_key`) of the new one is strictly smaller;
neighbours are relaxed in slot order.

A search with a curve checker must ask Python whether the goal may be relaxed from a
node. :func:`metric_run` then returns :data:`CHECK` with the node and the link in its
state; the next call, given the decision, resumes at that link. All the state lives in
the arrays the caller passes (and in the returned heap, which grows when full), so a
search is any number of calls. No input checks.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from attgym.core.grid_kernels import tie_key

#: :func:`metric_run` outcomes: the goal was popped; the expansion cap was hit; the open
#: set ran empty; a relaxation of the goal waits for the caller's decision.
FOUND, LIMIT, EXHAUSTED, CHECK = 0, 1, 2, 3

#: Slots of the integer state: heap size, expansions, paused node, paused link, paused.
ST_SIZE, ST_EXPANSIONS, ST_NODE, ST_LINK, ST_PAUSED = 0, 1, 2, 3, 4


@njit(cache=True)
def _lt(
    a0: float, a1: float, a2: float, a3: float, b0: float, b1: float, b2: float, b3: float
) -> bool:  # pragma: no cover - compiled
    """Whether the entry ``a`` sorts before the entry ``b`` (lexicographic, as tuples)."""
    if a0 != b0:
        return a0 < b0
    if a1 != b1:
        return a1 < b1
    if a2 != b2:
        return a2 < b2
    return a3 < b3


@njit(cache=True)
def _push(
    heap: np.ndarray, size: int, kf: float, kh: float, node: int, g: float
) -> np.ndarray:  # pragma: no cover - compiled
    """Add an entry (the heap doubles when full); returns the heap."""
    if size == heap.shape[0]:
        bigger = np.empty((2 * size, 4))
        bigger[:size] = heap[:size]
        heap = bigger
    nd = float(node)
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if not _lt(kf, kh, nd, g, heap[p, 0], heap[p, 1], heap[p, 2], heap[p, 3]):
            break
        heap[i] = heap[p]
        i = p
    heap[i, 0], heap[i, 1], heap[i, 2], heap[i, 3] = kf, kh, nd, g
    return heap


@njit(cache=True)
def _pop(heap: np.ndarray, size: int) -> tuple[int, float]:  # pragma: no cover - compiled
    """Remove the least of ``size >= 1`` entries; returns its node and ``g``."""
    node = int(heap[0, 2])
    g = heap[0, 3]
    size -= 1
    if size > 0:
        l0, l1, l2, l3 = heap[size, 0], heap[size, 1], heap[size, 2], heap[size, 3]
        i = 0
        while True:
            c = 2 * i + 1
            if c >= size:
                break
            if c + 1 < size and _lt(
                heap[c + 1, 0], heap[c + 1, 1], heap[c + 1, 2], heap[c + 1, 3],
                heap[c, 0], heap[c, 1], heap[c, 2], heap[c, 3],
            ):  # fmt: skip
                c += 1
            if not _lt(heap[c, 0], heap[c, 1], heap[c, 2], heap[c, 3], l0, l1, l2, l3):
                break
            heap[i] = heap[c]
            i = c
        heap[i, 0], heap[i, 1], heap[i, 2], heap[i, 3] = l0, l1, l2, l3
    return node, g


@njit(cache=True)
def metric_run(
    indptr: np.ndarray,
    indices: np.ndarray,
    length: np.ndarray,
    h: np.ndarray,
    hk: np.ndarray,
    g: np.ndarray,
    gk: np.ndarray,
    parent: np.ndarray,
    heap: np.ndarray,
    st: np.ndarray,
    i_goal: int,
    max_expansions: int,
    checked: bool,
    accept: bool,
) -> tuple[int, np.ndarray]:  # pragma: no cover - compiled
    """Run metric A* until the goal is popped, the cap is hit, or a goal check is due.

    Parameters
    ----------
    indptr, indices : ndarray of int64, shapes (K + 1,), (E,)
        Links, in slot order.
    length : ndarray, shape (E,)
        Link lengths ``d``.
    h, hk : ndarray, shape (K,)
        Heuristic and its tie keys.
    g, gk : ndarray, shape (K,)
        Path costs and their tie keys (``inf`` where not reached); updated.
    parent : ndarray of int64, shape (K,)
        Backpointers (-1 for none); updated.
    heap : ndarray, shape (cap, 4)
        Open set ``(key(f), key(h), node, g)``, ``st[ST_SIZE]`` entries.
    st : ndarray of int64, shape (5,)
        Integer state (``ST_*``); updated.
    i_goal : int
    max_expansions : int
    checked : bool
        Whether a relaxation of the goal needs the caller's decision.
    accept : bool
        The decision on the paused relaxation (when ``st[ST_PAUSED]``).

    Returns
    -------
    status : int
        :data:`FOUND` (the goal node is ``st[ST_NODE]``), :data:`LIMIT`,
        :data:`EXHAUSTED` or :data:`CHECK` (relaxing the goal from ``st[ST_NODE]``).
    heap : ndarray, shape (cap', 4)
        The open set (a new array when it grew).
    """
    size = st[ST_SIZE]
    expansions = st[ST_EXPANSIONS]
    n = st[ST_NODE]
    resume = st[ST_PAUSED] == 1
    st[ST_PAUSED] = 0
    while True:
        if resume:  # the paused relaxation of the goal, decided by the caller
            resume = False
            gn = g[n]
            e = st[ST_LINK]
            if accept:
                j = indices[e]
                gj = gn + length[e]
                g[j] = gj
                gk[j] = tie_key(gj)
                parent[j] = n
                heap = _push(heap, size, tie_key(gj + h[j]), hk[j], j, gj)
                size += 1
            first = e + 1
        else:
            if size == 0:
                st[ST_SIZE] = size
                st[ST_EXPANSIONS] = expansions
                return EXHAUSTED, heap
            n, g_push = _pop(heap, size)
            size -= 1
            gn = g[n]
            if g_push != gn:  # superseded entry
                continue
            if n == i_goal:
                st[ST_SIZE] = size
                st[ST_EXPANSIONS] = expansions
                st[ST_NODE] = n
                return FOUND, heap
            if expansions >= max_expansions:
                st[ST_SIZE] = size
                st[ST_EXPANSIONS] = expansions
                return LIMIT, heap
            expansions += 1
            first = indptr[n]
        for e in range(first, indptr[n + 1]):
            j = indices[e]
            gj = gn + length[e]
            kj = tie_key(gj)
            if kj < gk[j]:
                if checked and j == i_goal:
                    st[ST_SIZE] = size
                    st[ST_EXPANSIONS] = expansions
                    st[ST_NODE] = n
                    st[ST_LINK] = e
                    st[ST_PAUSED] = 1
                    return CHECK, heap
                g[j] = gj
                gk[j] = kj
                parent[j] = n
                heap = _push(heap, size, tie_key(gj + h[j]), hk[j], j, gj)
                size += 1


@njit(cache=True)
def backtrack(parent: np.ndarray, node: int) -> np.ndarray:  # pragma: no cover - compiled
    """Nodes from the root to ``node`` along the backpointers (-1 ends them)."""
    n = 1
    v = node
    while parent[v] >= 0:
        v = parent[v]
        n += 1
    out = np.empty(n, dtype=np.int64)
    v = node
    for i in range(n - 1, -1, -1):
        out[i] = v
        v = parent[v]
    return out

"""Compiled builders of the grid graph: free flags, links, components, lengths, endpoints.

Each kernel is the compiled twin of a NumPy reference and gives the same bits:

======================  ==================================================================
:func:`lattice`         :func:`attgym.core.grid.lattice_nodes` (boundary completion included)
:func:`cone_free`       :func:`attgym.model.constraints.is_compliant` on precomputed DCMs
:func:`build_links`     :func:`attgym.core.grid.slot_table` then ``links_csr``
:func:`filter_links`    the same, from the links of the all-free grid
:func:`link_table`      :func:`attgym.core.grid.slot_table` of the links (the environment's
                        table), from the all-free grid's
:func:`link_components` ``scipy.sparse.csgraph.connected_components`` (undirected) labels
:func:`linked`          whether two nodes have the same label
:func:`link_lengths`    :func:`attgym.core.grid.edge_lengths`
:func:`patch_lengths`   ``mrp_distance`` of the links at a few nodes
:func:`nearest_scan`    the distances, ties and twins of ``MRPGrid.nearest_free``
:func:`pick_tie`        its tie rule (:func:`tie_key` is :func:`attgym.core.ties.tie_round`)
:func:`endpoint_nodes`  both, for the start and the goal, and their twins
======================  ==================================================================

The floating-point operations are those of the references, in the same order
(``a*a + b*b + c*c`` left to right, as NumPy sums a last axis of length 3), and numba
compiles without ``fastmath``, so nothing is reassociated or fused. The tests hold each
kernel to its reference bit for bit. No input checks: the callers in
:mod:`attgym.model.mrp_grid` pass arrays of the documented dtypes, C-contiguous.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from attgym.core.mrp import dist_with_shadows, mrp_dist, shadow_of
from attgym.core.ties import TIE_BITS

#: Number of link slots per node (:data:`attgym.core.grid.N_SLOTS`).
_N_SLOTS = 52
#: :data:`attgym.core.grid.BOUNDARY_TOL`.
_BOUNDARY_TOL = 1e-5
_N_OFF = 26


@njit(cache=True)
def cone_free(
    C_BN: np.ndarray,
    keep_in: np.ndarray,
    bore_ptr: np.ndarray,
    boresights_B: np.ndarray,
    directions_N: np.ndarray,
    cos_beta: np.ndarray,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Whether every constraint holds at each attitude (the cosine rules, docs/design.md §3).

    Parameters
    ----------
    C_BN : ndarray, shape (3, 3, K)
        DCMs ``[BN]`` of the attitudes, attitude last (``C_BN[i, j, k]`` is entry
        ``(i, j)`` of attitude ``k``), so that the loops over the attitudes read
        contiguous memory and vectorise.
    keep_in : ndarray of bool, shape (n,)
        Per constraint: keep-in (True) or keep-out (False).
    bore_ptr : ndarray of int64, shape (n + 1,)
        Constraint ``c`` has the boresights ``boresights_B[bore_ptr[c]:bore_ptr[c + 1]]``.
    boresights_B : ndarray, shape (m, 3)
        Unit boresights in B.
    directions_N : ndarray, shape (n, 3)
        Unit inertial directions.
    cos_beta : ndarray, shape (n,)
        ``cos(half_angle)`` of each constraint.
    out : ndarray of bool, shape (K,)
        Written: True where all constraints hold.
    """
    K = C_BN.shape[2]
    inside = np.empty(K, dtype=np.bool_)
    for k in range(K):
        out[k] = True
    for c in range(keep_in.shape[0]):
        d0, d1, d2 = directions_N[c, 0], directions_N[c, 1], directions_N[c, 2]
        cb = cos_beta[c]
        for k in range(K):
            inside[k] = False
        for m in range(bore_ptr[c], bore_ptr[c + 1]):
            b0, b1, b2 = boresights_B[m, 0], boresights_B[m, 1], boresights_B[m, 2]
            for k in range(K):  # ([BN]^T b_B) . d_N >= cos(beta)
                x0 = C_BN[0, 0, k] * b0 + C_BN[1, 0, k] * b1 + C_BN[2, 0, k] * b2
                x1 = C_BN[0, 1, k] * b0 + C_BN[1, 1, k] * b1 + C_BN[2, 1, k] * b2
                x2 = C_BN[0, 2, k] * b0 + C_BN[1, 2, k] * b1 + C_BN[2, 2, k] * b2
                inside[k] |= x0 * d0 + x1 * d1 + x2 * d2 >= cb
        kin = keep_in[c]
        for k in range(K):
            out[k] &= inside[k] == kin


@njit(cache=True)
def build_links(
    keys: np.ndarray,
    free: np.ndarray,
    boundary: np.ndarray,
    flat: np.ndarray,
    N: int,
    offsets: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """Links of every free node in slot order, as compressed sparse rows.

    Parameters
    ----------
    keys : ndarray of int64, shape (K, 3)
        Node keys.
    free, boundary : ndarray of bool, shape (K,)
    flat : ndarray of int64, shape ((2N+1)^3,)
        :func:`attgym.core.grid.key_lookup` with ``pad=1``, raveled.
    N : int
        Nodes per semi-axis.
    offsets : ndarray of int64, shape (26,)
        Flat offsets ``OFFSETS @ (n*n, n, 1)`` with ``n = 2N+1``.

    Returns
    -------
    indptr : ndarray of int64, shape (K + 1,)
    indices : ndarray of int64, shape (E,)
    slots : ndarray of int8, shape (E,)
        As :func:`attgym.core.grid.links_csr` of :func:`attgym.core.grid.slot_table`.
    """
    K = keys.shape[0]
    n = 2 * N + 1
    nn = n * n
    indptr = np.zeros(K + 1, dtype=np.int64)
    tgt = np.empty(K * _N_SLOTS, dtype=np.int64)
    slt = np.empty(K * _N_SLOTS, dtype=np.int8)
    reg = np.empty(_N_OFF, dtype=np.int64)
    e = 0
    for a in range(K):
        if free[a]:
            k0, k1, k2 = keys[a, 0], keys[a, 1], keys[a, 2]
            base = (k0 + N) * nn + (k1 + N) * n + (k2 + N)
            n_reg = 0
            for s in range(_N_OFF):
                t = flat[base + offsets[s]]
                if t >= 0 and free[t]:
                    tgt[e] = t
                    slt[e] = s
                    e += 1
                    reg[n_reg] = t
                    n_reg += 1
            # an antipodal target -key + o_s equals a regular one key + o_r only if
            # 2 key = o_s - o_r, i.e. all |key| <= 1
            small = abs(k0) <= 1 and abs(k1) <= 1 and abs(k2) <= 1
            base = (N - k0) * nn + (N - k1) * n + (N - k2)
            for s in range(_N_OFF):
                t = flat[base + offsets[s]]
                if t < 0 or t == a or not free[t] or not (boundary[a] or boundary[t]):
                    continue
                if small:
                    dup = False
                    for r in range(n_reg):
                        if reg[r] == t:
                            dup = True
                            break
                    if dup:
                        continue
                tgt[e] = t
                slt[e] = _N_OFF + s
                e += 1
        indptr[a + 1] = e
    return indptr, tgt[:e].copy(), slt[:e].copy()


@njit(cache=True)
def link_table(
    table0: np.ndarray, reverse0: np.ndarray, free: np.ndarray
) -> np.ndarray:  # pragma: no cover - compiled
    """Target node of each of the 52 slots of every node, -1 where the slot is not a link.

    A slot is a link when its target exists and both nodes are free, and the structural
    conditions of the slot hold whatever the free flags (:func:`filter_links`), so the
    table of a free set is the all-free grid's table with the slots into, and out of,
    the nodes that are not free cleared: a copy, then work at those nodes only.

    Parameters
    ----------
    table0 : ndarray of int16, shape (K, 52)
        The all-free grid's table.
    reverse0 : ndarray of int8, shape (K, 52)
        For each of its links, the slot of the reverse link at the target (-1: no link).
    free : ndarray of bool, shape (K,)

    Returns
    -------
    ndarray of int16, shape (K, 52)
        The environment's link table (``K <= 32399`` nodes at ``N = 20``).
    """
    table = table0.copy()
    for b in range(table0.shape[0]):
        if not free[b]:
            for s in range(_N_SLOTS):
                t = table0[b, s]
                if t >= 0:
                    table[t, reverse0[b, s]] = -1
                table[b, s] = -1
    return table


@njit(cache=True)
def link_components(table: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """Connected component of every node of a symmetric slot table.

    Components are numbered in the order of their smallest node, as scipy's
    ``connected_components(..., directed=False)`` numbers them (it starts a search at
    each unlabelled node in index order), so the labels are equal, not only equivalent.

    Parameters
    ----------
    table : ndarray of int16, shape (K, 52)
        :func:`link_table`; every link appears in both directions.

    Returns
    -------
    ndarray of int64, shape (K,)
        A node without links is a component of its own.
    """
    K = table.shape[0]
    labels = np.full(K, -1, dtype=np.int64)
    queue = np.empty(K, dtype=np.int64)
    lab = 0
    for v in range(K):
        if labels[v] >= 0:
            continue
        labels[v] = lab
        queue[0] = v
        head, tail = 0, 1
        while head < tail:
            u = queue[head]
            head += 1
            for s in range(_N_SLOTS):
                w = table[u, s]
                if w >= 0 and labels[w] < 0:
                    labels[w] = lab
                    queue[tail] = w
                    tail += 1
        lab += 1
    return labels


@njit(cache=True)
def linked(table: np.ndarray, a: int, b: int) -> bool:  # pragma: no cover - compiled
    """Whether a chain of links joins nodes ``a`` and ``b`` of a symmetric slot table.

    The test of :func:`link_components` (equal labels), by two breadth-first searches,
    from ``a`` and from ``b``, that take turns by the shorter queue and stop where they
    meet (or when one has searched its whole component).
    """
    if a == b:
        return True
    K = table.shape[0]
    seen = np.zeros(K, dtype=np.int8)  # 1: reached from a, 2: from b
    queue = np.empty((2, K), dtype=np.int64)
    head = np.zeros(2, dtype=np.int64)
    tail = np.ones(2, dtype=np.int64)
    seen[a], seen[b] = 1, 2
    queue[0, 0], queue[1, 0] = a, b
    while head[0] < tail[0] and head[1] < tail[1]:
        q = 0 if tail[0] - head[0] <= tail[1] - head[1] else 1
        u = queue[q, head[q]]
        head[q] += 1
        for s in range(_N_SLOTS):
            w = table[u, s]
            if w >= 0:
                if seen[w] == 0:
                    seen[w] = q + 1
                    queue[q, tail[q]] = w
                    tail[q] += 1
                elif seen[w] != q + 1:
                    return True
    return False


@njit(cache=True)
def link_lengths(
    sigma: np.ndarray, indptr: np.ndarray, indices: np.ndarray, eps2: float
) -> np.ndarray:  # pragma: no cover - compiled
    """Shadow-aware distance ``d`` of every link (docs/design.md §3, ``kernels.mrp_dist``).

    Parameters
    ----------
    sigma : ndarray, shape (K, 3)
    indptr : ndarray of int64, shape (K + 1,)
    indices : ndarray of int64, shape (E,)
    eps2 : float
        A shadow term is skipped for ``|sigma|^2 <= eps2``.

    Returns
    -------
    ndarray, shape (E,)
    """
    K = sigma.shape[0]
    sh = np.empty((K, 3))
    has = np.empty(K, dtype=np.bool_)
    for i in range(K):
        sh[i, 0], sh[i, 1], sh[i, 2], has[i] = shadow_of(
            sigma[i, 0], sigma[i, 1], sigma[i, 2], eps2
        )
    out = np.empty(indices.shape[0])
    for a in range(K):
        for e in range(indptr[a], indptr[a + 1]):
            b = indices[e]
            out[e] = dist_with_shadows(
                sigma[a, 0], sigma[a, 1], sigma[a, 2], sh[a, 0], sh[a, 1], sh[a, 2], has[a],
                sigma[b, 0], sigma[b, 1], sigma[b, 2], sh[b, 0], sh[b, 1], sh[b, 2], has[b],
            )  # fmt: skip
    return out


@njit(cache=True)
def patch_lengths(
    sigma: np.ndarray,
    indptr: np.ndarray,
    indices: np.ndarray,
    nodes: np.ndarray,
    eps2: float,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Recompute the lengths of the links out of and into ``nodes`` (in place).

    Parameters
    ----------
    sigma : ndarray, shape (K, 3)
    indptr, indices : ndarray of int64, shapes (K + 1,), (E,)
        Symmetric links.
    nodes : ndarray of int64, shape (n,)
        The nodes whose attitude changed.
    eps2 : float
        As :func:`link_lengths`.
    out : ndarray, shape (E,)
        Lengths, updated in place.
    """
    for r in range(nodes.shape[0]):
        a = nodes[r]
        for e in range(indptr[a], indptr[a + 1]):
            b = indices[e]
            out[e] = mrp_dist(sigma[a], sigma[b], eps2)
            for f in range(indptr[b], indptr[b + 1]):  # the reverse link b -> a
                if indices[f] == a:
                    out[f] = mrp_dist(sigma[b], sigma[a], eps2)


@njit(cache=True)
def nearest_scan(
    sigma: np.ndarray, free: np.ndarray, s: np.ndarray, tol: float, same: float, eps2: float
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """Free nodes nearest to ``s`` by ``d`` (within ``tol`` of the least), and at ``d < same``.

    Parameters
    ----------
    sigma : ndarray, shape (K, 3)
    free : ndarray of bool, shape (K,)
    s : ndarray, shape (3,)
        The attitude.
    tol : float
        Distances ``<= min + tol`` are ties.
    same : float
        Distances ``< same`` are the same attitude.
    eps2 : float
        A shadow term is skipped for ``|sigma|^2 <= eps2``.

    Returns
    -------
    ties : ndarray of int64, shape (t,)
        Free nodes with ``d <= min + tol``, in index order (empty without free nodes).
    equal : ndarray of int64, shape (q,)
        Free nodes with ``d < same``, in index order.
    """
    K = sigma.shape[0]
    b2 = s[0] * s[0] + s[1] * s[1] + s[2] * s[2]
    tb = b2 > eps2
    bs0, bs1, bs2 = s[0], s[1], s[2]
    if tb:
        bs0, bs1, bs2 = -s[0] / b2, -s[1] / b2, -s[2] / b2
    d = np.empty(K)
    dmin = np.inf
    for i in range(K):
        if not free[i]:
            continue
        a0, a1, a2_ = sigma[i, 0], sigma[i, 1], sigma[i, 2]
        a2 = a0 * a0 + a1 * a1 + a2_ * a2_
        ta = a2 > eps2
        # the four terms of mrp_distance: |a-b|, |a-b^S|, |a^S-b|, |a^S-b^S|
        x = (a0 - s[0]) * (a0 - s[0]) + (a1 - s[1]) * (a1 - s[1]) + (a2_ - s[2]) * (a2_ - s[2])
        best = x
        if tb:
            x = (a0 - bs0) * (a0 - bs0) + (a1 - bs1) * (a1 - bs1) + (a2_ - bs2) * (a2_ - bs2)
            if x < best:
                best = x
        if ta:
            c0, c1, c2 = -a0 / a2, -a1 / a2, -a2_ / a2
            x = (c0 - s[0]) * (c0 - s[0]) + (c1 - s[1]) * (c1 - s[1]) + (c2 - s[2]) * (c2 - s[2])
            if x < best:
                best = x
            if tb:
                x = (c0 - bs0) * (c0 - bs0) + (c1 - bs1) * (c1 - bs1) + (c2 - bs2) * (c2 - bs2)
                if x < best:
                    best = x
        d[i] = np.sqrt(best)
        if d[i] < dmin:
            dmin = d[i]
    thr = dmin + tol
    n_tie = 0
    n_eq = 0
    ties = np.empty(K, dtype=np.int64)
    equal = np.empty(K, dtype=np.int64)
    for i in range(K):
        if free[i]:
            if d[i] <= thr:
                ties[n_tie] = i
                n_tie += 1
            if d[i] < same:
                equal[n_eq] = i
                n_eq += 1
    return ties[:n_tie].copy(), equal[:n_eq].copy()


@njit(cache=True)
def filter_links(
    indptr0: np.ndarray, indices0: np.ndarray, slots0: np.ndarray, free: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """The links between free nodes, from the links of the grid without constraints.

    A slot is a link when its target exists, both nodes are free and the structural
    conditions hold (module docstring of :mod:`attgym.core.grid`); the structural ones
    do not depend on the free flags (an antipodal target that repeats a regular target
    repeats a regular *link* exactly when both are free), so the links of any free set
    are those of the all-free grid whose two nodes are free, in the same order.

    Parameters
    ----------
    indptr0 : ndarray of int64, shape (K + 1,)
    indices0 : ndarray of int32, shape (E0,)
    slots0 : ndarray of int8, shape (E0,)
        :func:`build_links` with every node free.
    free : ndarray of bool, shape (K,)

    Returns
    -------
    indptr : ndarray of int64, shape (K + 1,)
    indices : ndarray of int64, shape (E,)
    slots : ndarray of int8, shape (E,)
    """
    K = indptr0.shape[0] - 1
    indptr = np.zeros(K + 1, dtype=np.int64)
    tgt = np.empty(indices0.shape[0], dtype=np.int64)
    slt = np.empty(indices0.shape[0], dtype=np.int8)
    e = 0
    for a in range(K):
        if free[a]:
            for f in range(indptr0[a], indptr0[a + 1]):
                t = indices0[f]
                if free[t]:
                    tgt[e] = t
                    slt[e] = slots0[f]
                    e += 1
        indptr[a + 1] = e
    return indptr, tgt[:e].copy(), slt[:e].copy()


@njit(cache=True)
def filter_values(
    indptr0: np.ndarray, indices0: np.ndarray, free: np.ndarray, values0: np.ndarray
) -> np.ndarray:  # pragma: no cover - compiled
    """Per-link values of the all-free grid, kept for the links of :func:`filter_links`.

    Parameters
    ----------
    indptr0 : ndarray of int64, shape (K + 1,)
    indices0 : ndarray of int32, shape (E0,)
    free : ndarray of bool, shape (K,)
    values0 : ndarray, shape (E0,)

    Returns
    -------
    ndarray, shape (E,)
        In the order of :func:`filter_links`' links.
    """
    K = indptr0.shape[0] - 1
    out = np.empty(values0.shape[0])
    e = 0
    for a in range(K):
        if free[a]:
            for f in range(indptr0[a], indptr0[a + 1]):
                if free[indices0[f]]:
                    out[e] = values0[f]
                    e += 1
    return out[:e].copy()


@njit(cache=True)
def short_set(s: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """:func:`attgym.core.mrp.mrp_switch` of one attitude, shape (3,): ``|sigma| <= 1``."""
    s2 = s[0] * s[0] + s[1] * s[1] + s[2] * s[2]
    out = np.empty(3)
    for c in range(3):
        out[c] = -s[c] / s2 if s2 > 1.0 else s[c]
    return out


@njit(cache=True)
def tie_key(x: float) -> float:  # pragma: no cover - compiled
    """:func:`attgym.core.ties.tie_round`: ``x`` rounded to ``TIE_BITS`` significant bits."""
    if x == 0.0 or not np.isfinite(x):
        return x
    m, e = math.frexp(x)
    return math.ldexp(np.rint(math.ldexp(m, TIE_BITS)), e - TIE_BITS)


@njit(cache=True)
def pick_tie(sigma: np.ndarray, ties: np.ndarray, s: np.ndarray) -> int:  # pragma: no cover
    """The tie rule of ``MRPGrid.nearest_free`` among the nodes ``ties``.

    The least tie key of ``|sigma|``, then of ``|sigma - s|``, then the first index
    (:func:`tie_key`; the norms summed as NumPy sums them).

    Parameters
    ----------
    sigma : ndarray, shape (K, 3)
    ties : ndarray of int64, shape (t,), t >= 1
        Candidate nodes, in index order.
    s : ndarray, shape (3,)
        The attitude.

    Returns
    -------
    int
        The chosen node.
    """
    best = -1
    best_norm = np.inf
    best_eucl = np.inf
    for r in range(ties.shape[0]):
        i = ties[r]
        a0, a1, a2 = sigma[i, 0], sigma[i, 1], sigma[i, 2]
        norm = tie_key(np.sqrt(a0 * a0 + a1 * a1 + a2 * a2))
        x0, x1, x2 = a0 - s[0], a1 - s[1], a2 - s[2]
        eucl = tie_key(np.sqrt(x0 * x0 + x1 * x1 + x2 * x2))
        if best < 0 or norm < best_norm or (norm == best_norm and eucl < best_eucl):
            best, best_norm, best_eucl = i, norm, eucl
    return best


@njit(cache=True)
def endpoint_nodes(
    sigma: np.ndarray,
    free: np.ndarray,
    s0: np.ndarray,
    s1: np.ndarray,
    tol: float,
    same: float,
    eps2: float,
) -> tuple[int, int, np.ndarray]:  # pragma: no cover - compiled
    """The nodes of two attitudes by the rule of ``MRPGrid.nearest_free``, and their twins.

    :func:`nearest_scan` and :func:`pick_tie` of each attitude, in one call.

    Parameters
    ----------
    sigma : ndarray, shape (K, 3)
    free : ndarray of bool, shape (K,)
    s0, s1 : ndarray, shape (3,)
        The two attitudes (short sets).
    tol, same, eps2 : float
        As :func:`nearest_scan`.

    Returns
    -------
    i0, i1 : int
        The nodes of ``s0`` and ``s1``; both -1 when no node is free.
    twins : ndarray of int64, shape (t,)
        The free nodes at ``d < same`` of ``s0`` or of ``s1``, other than ``i0`` and
        ``i1``, ascending.
    """
    ties0, same0 = nearest_scan(sigma, free, s0, tol, same, eps2)
    if ties0.shape[0] == 0:
        return -1, -1, same0
    ties1, same1 = nearest_scan(sigma, free, s1, tol, same, eps2)
    i0 = ties0[0] if ties0.shape[0] == 1 else pick_tie(sigma, ties0, s0)
    i1 = ties1[0] if ties1.shape[0] == 1 else pick_tie(sigma, ties1, s1)
    n0, n1 = same0.shape[0], same1.shape[0]
    twins = np.empty(n0 + n1, dtype=np.int64)
    n = 0
    a = 0
    b = 0
    while a < n0 or b < n1:  # merge the two ascending lists, once each
        if b >= n1 or (a < n0 and same0[a] <= same1[b]):
            v = same0[a]
            a += 1
            if b < n1 and same1[b] == v:
                b += 1
        else:
            v = same1[b]
            b += 1
        if v != i0 and v != i1:
            twins[n] = v
            n += 1
    return i0, i1, twins[:n].copy()


@njit(cache=True)
def lattice(N: int) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """:func:`attgym.core.grid.lattice_nodes`: keys and MRPs of all nodes, key order.

    The first octant with the boundary completion (:func:`attgym.core.grid.octant_nodes`,
    in its loop order), then mirrored into the 8 octants; the same floating-point
    operations as the reference (``u_n = n / (N - 1)``, ``u_i^2 + u_j^2 + u_k^2`` left to
    right, ``sqrt(1 - u_j^2 - u_k^2)``).

    Parameters
    ----------
    N : int
        Nodes per semi-axis, ``N >= 2``.

    Returns
    -------
    keys : ndarray of int64, shape (K, 3)
    sigma : ndarray, shape (K, 3)
    """
    u = np.empty(N)
    for n in range(N):
        u[n] = float(n) / (float(N) - 1.0)
    exists = np.zeros((N, N, N), dtype=np.bool_)
    bnd = np.zeros((N, N, N), dtype=np.bool_)
    oct_sigma = np.zeros((N, N, N, 3))
    for i in range(N):
        for j in range(N):
            for k in range(N):
                r2 = u[i] * u[i] + u[j] * u[j] + u[k] * u[k]
                if r2 <= 1.0:
                    exists[i, j, k] = True
                    bnd[i, j, k] = abs(np.sqrt(r2) - 1.0) < _BOUNDARY_TOL
                    oct_sigma[i, j, k, 0] = u[i]
                    oct_sigma[i, j, k, 1] = u[j]
                    oct_sigma[i, j, k, 2] = u[k]
    for i in range(N - 1):
        for j in range(N - 1):
            for k in range(N - 1):
                if not exists[i, j, k] or bnd[i, j, k]:
                    continue
                if not exists[i + 1, j, k]:
                    exists[i + 1, j, k] = bnd[i + 1, j, k] = True
                    oct_sigma[i + 1, j, k, 0] = np.sqrt(1.0 - u[j] * u[j] - u[k] * u[k])
                    oct_sigma[i + 1, j, k, 1] = u[j]
                    oct_sigma[i + 1, j, k, 2] = u[k]
                if not exists[i, j + 1, k]:
                    exists[i, j + 1, k] = bnd[i, j + 1, k] = True
                    oct_sigma[i, j + 1, k, 0] = u[i]
                    oct_sigma[i, j + 1, k, 1] = np.sqrt(1.0 - u[i] * u[i] - u[k] * u[k])
                    oct_sigma[i, j + 1, k, 2] = u[k]
                if not exists[i, j, k + 1]:
                    exists[i, j, k + 1] = bnd[i, j, k + 1] = True
                    oct_sigma[i, j, k + 1, 0] = u[i]
                    oct_sigma[i, j, k + 1, 1] = u[j]
                    oct_sigma[i, j, k + 1, 2] = np.sqrt(1.0 - u[i] * u[i] - u[j] * u[j])
    count = 0
    for i in range(N):
        for j in range(N):
            for k in range(N):
                if exists[i, j, k]:
                    count += (2 if i else 1) * (2 if j else 1) * (2 if k else 1)
    keys = np.empty((count, 3), dtype=np.int64)
    sigma = np.empty((count, 3))
    m = 0
    for i in range(-(N - 1), N):
        for j in range(-(N - 1), N):
            for k in range(-(N - 1), N):
                a, b, c = abs(i), abs(j), abs(k)
                if not exists[a, b, c]:
                    continue
                keys[m, 0], keys[m, 1], keys[m, 2] = i, j, k
                key = (i, j, k)
                for d in range(3):
                    x = oct_sigma[a, b, c, d]
                    sigma[m, d] = (x if key[d] > 0 else (-x if key[d] < 0 else 0.0 * x)) + 0.0
                m += 1
    return keys, sigma

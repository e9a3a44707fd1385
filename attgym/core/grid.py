"""Construction of the MRP grid graph (docs/design.md §3, paper section 2.2).

Pure array functions; the public, validated wrapper is :class:`attgym.model.mrp_grid.MRPGrid`.
The construction mirrors the authors' ``ConstrainedAttitudeManeuver::GenerateGrid`` in
Basilisk, with the links made undirected as docs/design.md §3.2 says.

Nodes
    ``N`` nodes per semi-axis including 0 and 1, ``u_n = n/(N-1)``. Integer keys
    ``(i, j, k)`` in ``[-(N-1), N-1]^3``. A lattice node is kept when
    ``u_i*u_i + u_j*u_j + u_k*u_k <= 1`` (evaluated in floating point as Basilisk does)
    and has ``sigma = sign(key) * u[|key|]``. Boundary completion adds the missing
    neighbours of the interior nodes on the unit sphere (:func:`octant_nodes`). Nodes are
    in lexicographic key order (``i``, then ``j``, then ``k`` ascending), Basilisk's
    ``std::map`` order. A node is a boundary node when ``abs(|sigma| - 1) < 1e-5``.

Links (the 52 action slots of the environment, docs/design.md §7)
    Slot ``s < 26``: target key ``key + OFFSETS[s]``. Slot ``26 + s``: target key
    ``-key + OFFSETS[s]`` (a neighbour of the antipodal key; on ``|sigma| = 1`` the
    antipodal node is the shadow set, the same attitude). A slot is a link when its target
    exists and both nodes are free, and, for an antipodal slot, when also either node is a
    boundary node and the target is not already a regular (slot < 26) link of the node.
    The reverse of the antipodal link ``a -> b = -a + o`` is ``b -> -b + o = a``, the
    antipodal slot with the same offset, so the link set is symmetric.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: ``abs(|sigma| - 1)`` below this makes a boundary node (Basilisk's ``isBoundary``).
BOUNDARY_TOL = 1e-5

#: Number of link slots per node: 26 lattice offsets, then the same 26 from the antipodal key.
N_SLOTS = 52

#: The 26 lattice offsets, in the order of Basilisk's ``neighboringNodes``; shape (26, 3).
OFFSETS: IntArray = np.array(
    [
        [-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1],
        [-1, -1, 0], [1, -1, 0], [-1, 1, 0], [1, 1, 0],
        [-1, 0, -1], [1, 0, -1], [-1, 0, 1], [1, 0, 1],
        [0, -1, -1], [0, 1, -1], [0, -1, 1], [0, 1, 1],
        [-1, -1, -1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1],
        [1, 1, -1], [1, -1, 1], [-1, 1, 1], [1, 1, 1],
    ],
    dtype=np.int64,
)  # fmt: skip
OFFSETS.flags.writeable = False


def axis_values(N: int) -> FloatArray:
    """Axis values ``u_n = n/(N-1)``, ``n = 0..N-1`` (docs/design.md §3).

    Parameters
    ----------
    N : int
        Nodes per semi-axis, ``N >= 2``.

    Returns
    -------
    ndarray, shape (N,)
    """
    return np.arange(N, dtype=np.float64) / (float(N) - 1.0)


def octant_nodes(N: int) -> tuple[BoolArray, FloatArray]:
    """Nodes of the first octant ``i, j, k >= 0``, boundary completion included.

    Interior lattice nodes: ``u_i*u_i + u_j*u_j + u_k*u_k <= 1``, ``sigma = (u_i, u_j, u_k)``.
    Boundary completion (docs/design.md §3): for ``i, j, k = 0..N-2`` in that order, over the
    existing nodes that are not boundary nodes, for the axes x, y, z in that order, if the
    next key along the axis is missing it is added on the unit sphere, projected along
    that axis (e.g. ``(sqrt(1 - u_j^2 - u_k^2), u_j, u_k)``); the first insertion of a key
    wins. Every insertion in Basilisk is mirrored into all 8 octants, so the grid is
    octant-symmetric and the first octant decides it.

    Parameters
    ----------
    N : int
        Nodes per semi-axis, ``N >= 2``.

    Returns
    -------
    exists : ndarray of bool, shape (N, N, N)
        ``exists[i, j, k]``: key ``(i, j, k)`` is a node.
    sigma : ndarray, shape (N, N, N, 3)
        Its (non-negative) MRP components; zero where there is no node.
    """
    u = axis_values(N)
    uu = u * u
    r2 = uu[:, None, None] + uu[None, :, None] + uu[None, None, :]
    exists = r2 <= 1.0
    sigma = np.zeros((N, N, N, 3))
    grid = np.meshgrid(u, u, u, indexing="ij")
    for a in range(3):
        sigma[..., a] = np.where(exists, grid[a], 0.0)
    boundary = exists & boundary_mask(sigma)

    # Boundary completion: O(N^3) scalar loop, in Basilisk's order (first insertion wins).
    ex = exists.tolist()
    bd = boundary.tolist()
    ul = u.tolist()
    added: list[tuple[int, int, int, int, float]] = []
    for i in range(N - 1):
        for j in range(N - 1):
            for k in range(N - 1):
                if not ex[i][j][k] or bd[i][j][k]:
                    continue
                if not ex[i + 1][j][k]:
                    ex[i + 1][j][k] = bd[i + 1][j][k] = True
                    added.append((i + 1, j, k, 0, math.sqrt(1.0 - ul[j] * ul[j] - ul[k] * ul[k])))
                if not ex[i][j + 1][k]:
                    ex[i][j + 1][k] = bd[i][j + 1][k] = True
                    added.append((i, j + 1, k, 1, math.sqrt(1.0 - ul[i] * ul[i] - ul[k] * ul[k])))
                if not ex[i][j][k + 1]:
                    ex[i][j][k + 1] = bd[i][j][k + 1] = True
                    added.append((i, j, k + 1, 2, math.sqrt(1.0 - ul[i] * ul[i] - ul[j] * ul[j])))
    for i, j, k, axis, x in added:
        sigma[i, j, k] = (u[i], u[j], u[k])
        sigma[i, j, k, axis] = x
    return np.array(ex, dtype=bool), sigma


def lattice_nodes(N: int) -> tuple[IntArray, FloatArray]:
    """All grid nodes, mirrored into the 8 octants, in lexicographic key order.

    Parameters
    ----------
    N : int
        Nodes per semi-axis, ``N >= 2``.

    Returns
    -------
    keys : ndarray of int64, shape (K, 3)
        Integer keys ``(i, j, k)``, sorted by ``i``, then ``j``, then ``k``.
    sigma : ndarray, shape (K, 3)
        MRPs ``sign(key) * sigma_octant[|key|]`` (``|sigma| <= 1`` up to rounding).

    Notes
    -----
    K = 437, 763, 1309, 1911, 2817 for N = 5..9 (docs/design.md §3).
    """
    exists, sigma_oct = octant_nodes(N)
    r = np.arange(-(N - 1), N, dtype=np.int64)
    I, J, K = np.meshgrid(r, r, r, indexing="ij")
    all_keys = np.stack([I.ravel(), J.ravel(), K.ravel()], axis=-1)  # lexicographic
    a = np.abs(all_keys)
    keep = exists[a[:, 0], a[:, 1], a[:, 2]]
    keys = all_keys[keep]
    a = a[keep]
    sigma = np.sign(keys).astype(np.float64) * sigma_oct[a[:, 0], a[:, 1], a[:, 2]]
    return keys, sigma + 0.0  # + 0.0 turns -0.0 into 0.0


def boundary_mask(sigma: FloatArray) -> BoolArray:
    """Boundary flags ``abs(|sigma| - 1) < 1e-5`` (Basilisk's ``isBoundary``).

    Parameters
    ----------
    sigma : ndarray, shape (..., 3)

    Returns
    -------
    ndarray of bool, shape (...)
    """
    return np.asarray(np.abs(np.sqrt(np.sum(sigma * sigma, axis=-1)) - 1.0) < BOUNDARY_TOL)


def key_lookup(keys: IntArray, N: int, pad: int = 0) -> IntArray:
    """Dense lookup from key to node index.

    Parameters
    ----------
    keys : ndarray of int, shape (K, 3)
        Keys in ``[-(N-1), N-1]^3``.
    N : int
        Nodes per semi-axis.
    pad : int
        Extra cells of ``-1`` on every side, so keys up to ``pad`` outside the range can
        be looked up without a bounds check.

    Returns
    -------
    ndarray of int64, shape (2N-1+2 pad,) * 3
        ``lookup[i + N-1 + pad, j + N-1 + pad, k + N-1 + pad]`` is the node index of key
        ``(i, j, k)``, or -1.
    """
    n = 2 * N - 1 + 2 * pad
    lookup = np.full((n, n, n), -1, dtype=np.int64)
    c = keys + (N - 1 + pad)
    lookup[c[:, 0], c[:, 1], c[:, 2]] = np.arange(len(keys), dtype=np.int64)
    return lookup


def slot_table(keys: IntArray, free: BoolArray, boundary: BoolArray, N: int) -> IntArray:
    """Target node of each of the 52 slots of every node, -1 where the slot is not a link.

    Parameters
    ----------
    keys : ndarray of int, shape (K, 3)
        Node keys (any order).
    free : ndarray of bool, shape (K,)
        Constraint-compliant nodes.
    boundary : ndarray of bool, shape (K,)
        Boundary nodes (``|sigma| = 1``).
    N : int
        Nodes per semi-axis.

    Returns
    -------
    ndarray of int64, shape (K, 52)
        Slot ``s < 26``: the node at ``key + OFFSETS[s]``; slot ``26 + s``: the node at
        ``-key + OFFSETS[s]``; -1 where the slot is not a link (module docstring).
    """
    # Flat indices into the lookup padded by one cell: every key +- offset stays inside.
    n = 2 * N + 1
    flat = key_lookup(keys, N, pad=1).ravel()
    stride = np.array([n * n, n, 1], dtype=np.int64)
    off = OFFSETS @ stride
    t_reg = flat[((keys + N) @ stride)[:, None] + off]
    t_anti = flat[((N - keys) @ stride)[:, None] + off]

    ok_reg = (t_reg >= 0) & free[:, None] & free[t_reg]
    ok_anti = (
        (t_anti >= 0)
        & free[:, None]
        & free[t_anti]
        & (boundary[:, None] | boundary[t_anti])
        & (t_anti != np.arange(len(keys))[:, None])
    )
    # Dedupe: an antipodal target that is already a regular link is masked. The targets
    # -key + o_s and key + o_r coincide only if 2 key = o_s - o_r, i.e. all |key| <= 1.
    rows = np.flatnonzero(np.all(np.abs(keys) <= 1, axis=1) & ok_anti.any(axis=1))
    if rows.size:
        regs = np.where(ok_reg[rows], t_reg[rows], -2)
        dup = np.any(t_anti[rows, :, None] == regs[:, None, :], axis=-1)
        ok_anti[rows] &= ~dup
    return np.concatenate([np.where(ok_reg, t_reg, -1), np.where(ok_anti, t_anti, -1)], axis=1)


def links_csr(table: IntArray) -> tuple[IntArray, IntArray, NDArray[np.int8]]:
    """Compressed sparse rows of a slot table, ordered by slot within each node.

    Parameters
    ----------
    table : ndarray of int, shape (K, 52)
        Output of :func:`slot_table`.

    Returns
    -------
    indptr : ndarray of int64, shape (K + 1,)
        The links of node ``i`` are ``indptr[i]:indptr[i + 1]``.
    indices : ndarray of int64, shape (E,)
        Target node of each link.
    slots : ndarray of int8, shape (E,)
        Slot ``0..51`` of each link.
    """
    mask = table >= 0
    indptr = np.zeros(len(table) + 1, dtype=np.int64)
    np.cumsum(mask.sum(axis=1), out=indptr[1:])
    rows, cols = np.nonzero(mask)
    return indptr, table[rows, cols].astype(np.int64), cols.astype(np.int8)


def edge_sources(indptr: IntArray) -> IntArray:
    """Source node of each link of a CSR structure.

    Parameters
    ----------
    indptr : ndarray of int, shape (K + 1,)

    Returns
    -------
    ndarray of int64, shape (E,)
    """
    return np.repeat(np.arange(len(indptr) - 1, dtype=np.int64), np.diff(indptr))


def edge_lengths(sigma: FloatArray, indptr: IntArray, indices: IntArray) -> FloatArray:
    """Length ``d(sigma_i, sigma_j)`` of every link (docs/design.md §3 distance).

    Parameters
    ----------
    sigma : ndarray, shape (K, 3)
        Node MRPs.
    indptr : ndarray of int, shape (K + 1,)
    indices : ndarray of int, shape (E,)

    Returns
    -------
    ndarray, shape (E,)
        Shadow-aware distances, as :func:`attgym.core.mrp.mrp_distance` (compiled:
        about 10x faster for the ~50k links of N = 7).
    """
    from attgym.core.mrp import pair_distances

    out = np.empty(indices.shape[0])
    pair_distances(
        np.ascontiguousarray(sigma[edge_sources(indptr)]), np.ascontiguousarray(sigma[indices]), out
    )
    return out


def nearest_free_reference(
    sigma: FloatArray, free: BoolArray, s: FloatArray, tol: float = 1e-6
) -> int:
    """Free node nearest to ``s`` by ``d`` (NumPy reference of ``MRPGrid.nearest_free``).

    Among the free nodes within ``tol`` of the least distance: the least tie key
    (:func:`attgym.core.ties.tie_round_array`) of ``|sigma|``, then of
    ``|sigma - s|``, then the first index.

    Parameters
    ----------
    sigma : ndarray, shape (K, 3)
        Node attitudes.
    free : ndarray of bool, shape (K,)
        At least one True.
    s : ndarray, shape (3,)
        The attitude, a short set (``|s| <= 1``).
    tol : float
        Tie tolerance on ``d``.

    Returns
    -------
    int
        Node index.
    """
    from attgym.core.mrp import mrp_distance
    from attgym.core.ties import tie_round_array

    cand = np.flatnonzero(free)
    sig = sigma[cand]
    d = mrp_distance(sig, s)
    tie = d <= d.min() + tol
    cand, sig = cand[tie], sig[tie]
    norm = tie_round_array(np.sqrt(np.sum(sig * sig, axis=-1)))
    eucl = tie_round_array(np.sqrt(np.sum((sig - s) ** 2, axis=-1)))
    return int(cand[np.lexsort((cand, eucl, norm))[0]])


def endpoint_arrays_reference(
    sigma: FloatArray,
    free: BoolArray,
    boundary: BoolArray,
    keys: IntArray,
    N: int,
    s0: FloatArray,
    s1: FloatArray,
    twin_tol: float = 1e-12,
) -> dict[str, Any]:
    """NumPy reference of ``MRPGrid.with_endpoints`` (after its checks of the attitudes).

    Parameters
    ----------
    sigma : ndarray, shape (K, 3)
    free, boundary : ndarray of bool, shape (K,)
    keys : ndarray of int64, shape (K, 3)
    N : int
    s0, s1 : ndarray, shape (3,)
        Start and goal, short sets, compliant, distinct.
    twin_tol : float
        A free node nearer than this to an endpoint is its twin (removed).

    Returns
    -------
    dict
        ``i_start, i_goal, sigma, free, indptr, indices, slots, edge_length`` of the
        new grid.
    """
    from attgym.core.mrp import mrp_distance

    i0 = nearest_free_reference(sigma, free, s0)
    i1 = nearest_free_reference(sigma, free, s1)
    sigma = sigma.copy()
    sigma[i0] = s0
    sigma[i1] = s1
    near = (mrp_distance(sigma, s0) < twin_tol) | (mrp_distance(sigma, s1) < twin_tol)
    twins = np.flatnonzero(free & near)
    twins = twins[(twins != i0) & (twins != i1)]
    free = free.copy()
    free[twins] = False
    indptr, indices, slots = links_csr(slot_table(keys, free, boundary, N))
    src = edge_sources(indptr)
    return {
        "i_start": i0,
        "i_goal": i1,
        "sigma": sigma,
        "free": free,
        "indptr": indptr,
        "indices": indices,
        "slots": slots,
        "edge_length": mrp_distance(sigma[src], sigma[indices]),
    }

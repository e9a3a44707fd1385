"""The MRP grid graph of the planner and the environment (docs/design.md §3 and §9).

:class:`MRPGrid` samples the unit MRP ball ``|sigma| <= 1`` with a uniform Cartesian
lattice of ``N`` nodes per semi-axis, completes it on the unit sphere, marks the nodes
that satisfy the constraints as free, and links free neighbours (26 lattice offsets, plus
the neighbours of the antipodal key for boundary nodes, whose shadow set ``-sigma`` is the
same attitude). The links are undirected. The construction is that of the authors'
Basilisk module ``constrainedAttitudeManeuver`` (paper section 2.2, its reference 10);
the arrays come from :mod:`attgym.core.grid`.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable
from typing import Any, NamedTuple

import numpy as np
import scipy.sparse
from numpy.typing import ArrayLike, NDArray

from attgym.core import grid as _g
from attgym.core import grid_kernels as _gk
from attgym.core.mrp import SHADOW_EPS, mrp_dist, mrp_to_dcm
from attgym.model.constraints import Constraint, _attitudes, as_constraints, cone_arrays
from attgym.model.constraints import require_compliant as _require_compliant
from attgym.model.limits import is_integer

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: Nodes per semi-axis accepted by :class:`MRPGrid`.
N_MIN, N_MAX = 2, 20

#: Distances within this of the minimum are ties in :meth:`MRPGrid.nearest_free`
#: (docs/design.md §3).
TIE_TOL = 1e-6

#: Start and goal closer than this (shadow-aware distance ``d``) are the same attitude:
#: :meth:`MRPGrid.with_endpoints` refuses them, whichever MRP set each is given in.
SAME_ATTITUDE_TOL = 1e-9

#: A free node closer than this to an endpoint (``d``) is its twin (:meth:`MRPGrid.with_endpoints`).
TWIN_TOL = 1e-12

#: Shadow thresholds ``|sigma|^2`` of the two distance codes: the compiled link lengths
#: (:func:`attgym.core.mrp.mrp_dist`) and :func:`attgym.core.mrp.mrp_distance`.
_EPS2_KERNEL = 1e-16
_EPS2_MRP = SHADOW_EPS**2

_ARRAYS = ("keys", "sigma", "free", "boundary", "indptr", "indices", "slots", "edge_length")


def _frozen(a: NDArray[Any]) -> NDArray[Any]:
    a = np.ascontiguousarray(a)
    a.flags.writeable = False
    return a


def _one_attitude(sigma_BN: ArrayLike, name: str) -> FloatArray:
    s = _attitudes(sigma_BN)
    if s.shape != (3,):
        raise ValueError(f"{name} must have shape (3,), got shape {s.shape}")
    return s


class _Topology(NamedTuple):
    """The constraint-free part of a grid of ``N`` nodes per semi-axis (read-only arrays)."""

    keys: IntArray  # (K, 3) lexicographic
    sigma: FloatArray  # (K, 3)
    boundary: BoolArray  # (K,)
    lookup: IntArray  # (2N-1,) * 3, key -> index or -1
    C_BN: FloatArray  # (3, 3, K) node DCMs, mrp_to_dcm(sigma), node last
    indptr: IntArray  # (K + 1,) links of the grid with every node free ...
    indices: NDArray[np.int32]  # (E0,) ... their targets
    slots: NDArray[np.int8]  # (E0,) ... and slots
    table: NDArray[np.int16]  # (K, 52) ... as a slot table (-1: no link)
    reverse: NDArray[np.int8]  # (K, 52) slot of each link's reverse at its target (-1: none)


@functools.lru_cache(maxsize=32)
def _topology(N: int) -> _Topology:
    """Keys, attitudes, boundary flags, key lookup, DCMs, links and slot tables of the lattice.

    They depend on ``N`` alone, so they are built once per ``N`` and shared (read-only);
    the links of a constrained grid are those of the all-free grid between free nodes
    (:func:`attgym.core.grid_kernels.filter_links`).
    """
    keys, sigma = _gk.lattice(N)  # attgym.core.grid.lattice_nodes, compiled
    boundary = _g.boundary_mask(sigma)
    n = 2 * N + 1
    offsets = _g.OFFSETS @ np.array([n * n, n, 1], dtype=np.int64)
    flat = _g.key_lookup(keys, N, pad=1).ravel()
    indptr, indices, slots = _gk.build_links(
        keys, np.ones(len(keys), dtype=bool), boundary, flat, N, offsets
    )
    src = _g.edge_sources(indptr)
    table = np.full((len(keys), _g.N_SLOTS), -1, dtype=np.int16)
    table[src, slots] = indices
    # The links are symmetric, so the links sorted by (source, target) and by (target,
    # source) pair each link with its reverse.
    back = np.empty_like(src)
    back[np.lexsort((indices, src))] = np.lexsort((src, indices))
    reverse = np.full((len(keys), _g.N_SLOTS), -1, dtype=np.int8)
    reverse[src, slots] = slots[back]
    return _Topology(
        keys=_frozen(keys),
        sigma=_frozen(sigma),
        boundary=_frozen(boundary),
        lookup=_frozen(_g.key_lookup(keys, N)),
        C_BN=_frozen(_node_last(mrp_to_dcm(sigma))),
        indptr=_frozen(indptr),
        indices=_frozen(indices.astype(np.int32)),
        slots=_frozen(slots),
        table=_frozen(table),
        reverse=_frozen(reverse),
    )


@functools.lru_cache(maxsize=32)
def _lengths_all_free(N: int) -> FloatArray:
    """Length ``d`` of every link of the all-free grid (``_Topology.indices``), computed once."""
    top = _topology(N)
    return _frozen(_gk.link_lengths(top.sigma, top.indptr, top.indices, _EPS2_KERNEL))


def _node_last(C_BN: FloatArray) -> FloatArray:
    """DCMs (K, 3, 3) as (3, 3, K), C-contiguous (the layout of ``grid_kernels.cone_free``)."""
    return np.ascontiguousarray(np.moveaxis(C_BN, 0, -1))


def _free_flags(constraints: tuple[Constraint, ...], C_BN: FloatArray) -> BoolArray:
    """:func:`attgym.model.constraints.is_compliant` of the attitudes of ``C_BN`` (compiled).

    ``C_BN`` has shape (3, 3, K) (:func:`_node_last`).
    """
    out = np.ones(C_BN.shape[2], dtype=bool)
    if constraints:
        _gk.cone_free(C_BN, *cone_arrays(constraints), out)
    return out


def _check_endpoints(constraints: tuple[Constraint, ...], s0: FloatArray, s1: FloatArray) -> None:
    """:func:`~attgym.model.constraints.require_compliant` of the start, then the goal; compiled.

    The DCMs of both come from one :func:`~attgym.core.mrp.mrp_to_dcm` call; a stacked
    ``matmul`` multiplies each matrix as a single one does, so they are the same bits.
    """
    if constraints:
        ok = _free_flags(constraints, _node_last(mrp_to_dcm(np.stack([s0, s1]))))
        for s, what, good in ((s0, "start attitude", ok[0]), (s1, "goal attitude", ok[1])):
            if not good:
                _require_compliant(constraints, s, what)  # raises, naming the constraints


class _Links(NamedTuple):
    """A grid's links in compressed sparse rows (read-only arrays)."""

    indptr: IntArray  # (K + 1,)
    indices: IntArray  # (E,)
    slots: NDArray[np.int8]  # (E,)


def _links(N: int, free: BoolArray) -> _Links:
    """CSR links of the free nodes (:func:`attgym.core.grid.slot_table`, ``links_csr``)."""
    top = _topology(N)
    indptr, indices, slots = _gk.filter_links(top.indptr, top.indices, top.slots, free)
    return _Links(_frozen(indptr), _frozen(indices), _frozen(slots))


class MRPGrid:
    """Grid graph over the MRP unit ball, with constraint-free nodes linked (docs/design.md §3).

    Parameters
    ----------
    N : int
        Nodes per semi-axis including 0 and 1 (axis values ``u_n = n/(N-1)``), in
        ``[2, 20]``. Node counts: N = 5..9 give 437, 763, 1309, 1911, 2817 nodes.
    constraints : iterable of KeepOut or KeepIn
        A node is free when all of them hold at its attitude (cosine rules).

    Attributes
    ----------
    N : int
        Nodes per semi-axis.
    constraints : tuple of KeepOut or KeepIn
    keys : ndarray of int64, shape (K, 3)
        Integer keys ``(i, j, k)`` in ``[-(N-1), N-1]^3``, sorted lexicographically.
    sigma : ndarray, shape (K, 3)
        Node attitudes ``sigma_BN`` (``|sigma| <= 1``); ``sign(key) u[|key|]`` inside, on
        the unit sphere for completed boundary nodes.
    free : ndarray of bool, shape (K,)
        Constraint-compliant nodes.
    boundary : ndarray of bool, shape (K,)
        Lattice nodes on ``|sigma| = 1`` (``abs(|sigma| - 1) < 1e-5``); a structural flag,
        kept by :meth:`with_endpoints`.
    indptr, indices : ndarray of int64, shapes (K + 1,), (E,)
        Links in compressed sparse rows: node ``i`` links to ``indices[indptr[i]:indptr[i+1]]``,
        ordered by slot. Only free nodes have links; every link appears in both directions.
    slots : ndarray of int8, shape (E,)
        Slot ``0..51`` of each link: ``s < 26`` reaches ``key + OFFSETS[s]``, ``26 + s``
        reaches ``-key + OFFSETS[s]`` (:data:`attgym.core.grid.OFFSETS`).
    edge_length : ndarray, shape (E,)
        Shadow-aware distance ``d`` (docs/design.md §3) of each link.
    lookup : ndarray of int64, shape (2N-1, 2N-1, 2N-1)
        ``lookup[i + N-1, j + N-1, k + N-1]``: node index of key ``(i, j, k)``, or -1.

    Notes
    -----
    All arrays are read-only. The links depend on the keys and the free flags only, so a
    grid from :meth:`with_endpoints` shares them and only recomputes ``edge_length``.
    The links, :meth:`slot_table` and the component labels are built on first use, from
    the free flags and the all-free grid's links and table (shared by every grid of the
    same ``N``), and shared with the grid they came from.
    """

    N: int
    constraints: tuple[Constraint, ...]
    _moved: tuple[int, ...] | None
    _like: MRPGrid | None
    _links: _Links | None
    _table: NDArray[np.int16] | None
    _labels: IntArray | None

    def __init__(self, N: int, constraints: Iterable[Constraint] = ()) -> None:
        if not is_integer(N):
            raise TypeError(f"N={N!r} must be an int (nodes per semi-axis), in [{N_MIN}, {N_MAX}]")
        n = int(N)
        if not N_MIN <= n <= N_MAX:
            raise ValueError(
                f"N={n} is out of range: nodes per semi-axis must be in [{N_MIN}, {N_MAX}]"
            )
        cs = as_constraints(constraints)
        top = _topology(n)
        free = _free_flags(cs, top.C_BN)
        self._set(n, cs, top.keys, top.sigma, free, top.boundary, None, None, top.lookup)
        self._moved = ()

    def _set(
        self,
        N: int,
        constraints: tuple[Constraint, ...],
        keys: IntArray,
        sigma: FloatArray,
        free: BoolArray,
        boundary: BoolArray,
        links: _Links | None,
        edge_length: FloatArray | None,
        lookup: IntArray | None = None,
        like: MRPGrid | None = None,
    ) -> None:
        """Set the arrays.

        The links (if None), the slot table and the component labels are built on first
        use, or taken from ``like``, a grid with the same keys and free flags.
        """
        self.N = N
        self.constraints = constraints
        self._keys = _frozen(keys)
        self._sigma = _frozen(sigma)
        self._free = _frozen(free)
        self._boundary = _frozen(boundary)
        self._like = like
        self._links = links
        # computed on first use: the effort planner and the env never need them
        self._edge_length = None if edge_length is None else _frozen(edge_length)
        self._lookup = _frozen(_g.key_lookup(keys, N)) if lookup is None else lookup
        # slot table and connected components of the links, computed on first use
        self._table = None
        self._labels = None
        # nodes whose sigma is not the lattice's (None: not known, lengths computed anew)
        self._moved = None

    # -- read-only arrays ------------------------------------------------------------------
    @property
    def keys(self) -> IntArray:
        """Integer keys, shape (K, 3), lexicographic order."""
        return self._keys

    @property
    def sigma(self) -> FloatArray:
        """Node attitudes ``sigma_BN``, shape (K, 3)."""
        return self._sigma

    @property
    def free(self) -> BoolArray:
        """Constraint-compliant nodes, shape (K,)."""
        return self._free

    @property
    def boundary(self) -> BoolArray:
        """Lattice nodes on the unit sphere, shape (K,)."""
        return self._boundary

    def _csr(self) -> _Links:
        """The links, built (or taken from the grid with the same links) on first use."""
        if self._links is None:
            like = self._like
            self._links = _links(self.N, self._free) if like is None else like._csr()
        return self._links

    @property
    def indptr(self) -> IntArray:
        """CSR row pointers of the links, shape (K + 1,)."""
        return self._csr().indptr

    @property
    def indices(self) -> IntArray:
        """CSR link targets, shape (E,)."""
        return self._csr().indices

    @property
    def slots(self) -> NDArray[np.int8]:
        """Slot 0..51 of each link, shape (E,)."""
        return self._csr().slots

    @property
    def edge_length(self) -> FloatArray:
        """Distance ``d`` of each link, shape (E,) (computed on first access)."""
        if self._edge_length is None:
            self._edge_length = _frozen(self._lengths())
        return self._edge_length

    def _lengths(self) -> FloatArray:
        """Link lengths: those of the all-free grid between free nodes, the moved nodes' anew."""
        if self._moved is None:
            return _gk.link_lengths(self._sigma, self.indptr, self.indices, _EPS2_KERNEL)
        top = _topology(self.N)
        out = _gk.filter_values(top.indptr, top.indices, self._free, _lengths_all_free(self.N))
        if self._moved:
            self._patch(out, self._moved)
        return out

    def _patch(self, lengths: FloatArray, nodes: tuple[int, ...]) -> None:
        """Recompute in place the lengths of the links at ``nodes`` (their sigma moved).

        The threshold is that of :func:`~attgym.core.mrp.mrp_distance`; the kernel's
        differs from it only for ``|sigma|^2`` in ``(1e-16, SHADOW_EPS**2]``, where the
        shadow set (``|sigma^S| > 1e8``) is never the nearer one, so both give the same bits.
        """
        links = self._csr()
        _gk.patch_lengths(
            self._sigma, links.indptr, links.indices, np.array(nodes, dtype=np.int64),
            _EPS2_MRP, lengths,
        )  # fmt: skip

    def slot_table(self) -> NDArray[np.int16]:
        """Target node of each of the 52 slots of every node; -1 where a slot is not a link.

        From the free flags and the all-free grid's table (the links are not needed).

        Returns
        -------
        ndarray of int16, shape (K, 52)
            Row ``i`` is :meth:`slot_targets` of node ``i`` (``K <= 32399`` at ``N = 20``);
            read-only, computed once.
        """
        if self._table is None:
            if self._like is not None:
                self._table = self._like.slot_table()
            else:
                top = _topology(self.N)
                self._table = _frozen(_gk.link_table(top.table, top.reverse, self._free))
        return self._table

    def _component_labels(self) -> IntArray:
        """Connected component of every node, numbered as scipy's ``connected_components``."""
        if self._labels is None:
            if self._like is not None:
                self._labels = self._like._component_labels()
            else:
                self._labels = _frozen(_gk.link_components(self.slot_table()))
        return self._labels

    def _linked(self, a: int, b: int) -> bool:
        """Whether nodes ``a`` and ``b`` are in the same component (labels kept or not)."""
        labels = self._labels
        if labels is None and self._like is not None:
            labels = self._like._labels
        if labels is not None:
            return bool(labels[a] == labels[b])
        return bool(_gk.linked(self.slot_table(), a, b))

    @property
    def lookup(self) -> IntArray:
        """Dense key-to-index table, shape (2N-1,) * 3, -1 where there is no node."""
        return self._lookup

    @property
    def n_links(self) -> int:
        """Number of directed links ``E`` (twice the number of undirected edges)."""
        return int(self.indices.size)

    # -- queries ---------------------------------------------------------------------------
    def __len__(self) -> int:
        return int(self._keys.shape[0])

    def __repr__(self) -> str:
        return (
            f"MRPGrid(N={self.N}, nodes={len(self)}, free={int(self._free.sum())}, "
            f"boundary={int(self._boundary.sum())}, edges={self.n_links // 2}, "
            f"constraints={len(self.constraints)})"
        )

    def _node(self, i: int) -> int:
        if not is_integer(i):
            raise TypeError(f"node index {i!r} must be an int")
        k = len(self)
        if not -k <= i < k:
            raise IndexError(f"node index {i} is out of range for a grid of {k} nodes")
        return int(i) % k

    def neighbors(self, i: int) -> IntArray:
        """Return the indices of the nodes linked to node ``i``, ordered by slot.

        Parameters
        ----------
        i : int
            Node index.

        Returns
        -------
        ndarray of int64, shape (n_i,)
            Empty for a node that is not free.
        """
        i = self._node(i)
        links = self._csr()
        return links.indices[links.indptr[i] : links.indptr[i + 1]]

    def neighbor_slots(self, i: int) -> NDArray[np.int8]:
        """Slot ``0..51`` of each link of node ``i`` (same order as :meth:`neighbors`).

        Parameters
        ----------
        i : int
            Node index.

        Returns
        -------
        ndarray of int8, shape (n_i,)
        """
        i = self._node(i)
        links = self._csr()
        return links.slots[links.indptr[i] : links.indptr[i + 1]]

    def slot_targets(self, i: int) -> IntArray:
        """Target node of each of the 52 slots of node ``i``; -1 where a slot is not a link.

        Parameters
        ----------
        i : int
            Node index.

        Returns
        -------
        ndarray of int64, shape (52,)
            ``slot_targets(i) >= 0`` is the environment's action mask at node ``i``.
        """
        i = self._node(i)
        links = self._csr()
        a, b = links.indptr[i], links.indptr[i + 1]
        out = np.full(_g.N_SLOTS, -1, dtype=np.int64)
        out[links.slots[a:b]] = links.indices[a:b]
        return out

    def index_of(self, key: ArrayLike) -> int:
        """Node index of an integer key.

        Parameters
        ----------
        key : array_like of int, shape (3,)
            ``(i, j, k)``.

        Returns
        -------
        int

        Raises
        ------
        KeyError
            If the key is not a node of this grid.
        """
        k = np.asarray(key)
        if k.shape != (3,) or not np.issubdtype(k.dtype, np.integer):
            raise KeyError(f"key {key!r} must be 3 integers (i, j, k)")
        n = self.N - 1
        t = tuple(int(x) for x in k)
        if all(-n <= x <= n for x in t):
            idx = int(self._lookup[t[0] + n, t[1] + n, t[2] + n])
            if idx >= 0:
                return idx
        raise KeyError(
            f"key {t} is not a node of this grid (N={self.N}): keys lie in [-{n}, {n}]^3 "
            "with |sigma| <= 1, completed on the unit sphere"
        )

    def nearest_free(self, sigma_BN: ArrayLike) -> int:
        """Free node nearest to an attitude by the distance ``d`` (docs/design.md §3).

        ``sigma_BN`` is first switched to its short set ``|sigma| <= 1``. Tie rule: among
        the free nodes whose distance is within ``1e-6`` of the minimum, the one with the
        smallest ``|sigma|`` (docs/design.md §3, as Basilisk), then the smallest Euclidean
        ``|sigma_node - sigma_BN|`` (this separates a boundary node from its antipodal
        twin), then the first in key order; the two norms are compared by their tie keys
        (:func:`attgym.core.ties.tie_round_array`), so the choice is the same on every
        machine.

        Parameters
        ----------
        sigma_BN : array_like, shape (3,)
            Attitude (any MRP set).

        Returns
        -------
        int
            Node index.

        Raises
        ------
        ValueError
            If the attitude is not finite, or no node is free.
        """
        s = _gk.short_set(_one_attitude(sigma_BN, "sigma_BN"))
        return self._nearest_free(s)

    def _nearest_free(self, s: FloatArray) -> int:
        return self._pick(s, self._scan(s)[0])

    def _scan(self, s: FloatArray) -> tuple[IntArray, IntArray]:
        """Free nodes within ``TIE_TOL`` of the least ``d`` to ``s``, and at ``d < TWIN_TOL``."""
        ties, same = _gk.nearest_scan(self._sigma, self._free, s, TIE_TOL, TWIN_TOL, _EPS2_MRP)
        if ties.size == 0:
            raise ValueError(
                f"no free node: the constraints exclude every node of {self!r}; "
                "relax them or increase N"
            )
        return ties, same

    def _pick(self, s: FloatArray, ties: IntArray) -> int:
        """The tie rule of :meth:`nearest_free` among the nodes ``ties`` (index order)."""
        if ties.size == 1:
            return int(ties[0])
        # compared by tie keys, so that a last-bit difference cannot reorder them
        return int(_gk.pick_tie(self._sigma, ties, s))

    def with_endpoints(
        self, sigma_start: ArrayLike, sigma_goal: ArrayLike
    ) -> tuple[MRPGrid, int, int]:
        """Return a new grid whose nearest free nodes to start and goal carry their exact attitudes.

        Both attitudes are switched to ``|sigma| <= 1`` and must satisfy the constraints
        (docs/design.md §3); each replaces the ``sigma`` of its :meth:`nearest_free` node.
        Keys, free flags and links are kept; edge lengths of the links at those two nodes
        are recomputed. A free node that is the *same attitude* as the start or the goal
        (``d < 1e-12``: the antipodal twin of a lattice boundary node that an endpoint
        sits on exactly) would be a zero-length step; it is removed from the graph
        (marked not free, links rebuilt). This grid is not changed.

        Parameters
        ----------
        sigma_start, sigma_goal : array_like, shape (3,)
            Start and goal attitudes ``sigma_BN`` (any MRP set).

        Returns
        -------
        grid : MRPGrid
            The new grid.
        i_start, i_goal : int
            Node indices of start and goal in it.

        Raises
        ------
        ValueError
            If an attitude is not finite, violates a constraint, if no node is free, if
            start and goal are the same attitude (``d < SAME_ATTITUDE_TOL``, in either MRP
            set), or if they map to the same grid node.
        """
        s0 = _gk.short_set(_one_attitude(sigma_start, "sigma_start"))
        s1 = _gk.short_set(_one_attitude(sigma_goal, "sigma_goal"))
        _check_endpoints(self.constraints, s0, s1)
        return self._with_endpoints(s0, s1)

    def _with_endpoints(self, s0: FloatArray, s1: FloatArray) -> tuple[MRPGrid, int, int]:
        """:meth:`with_endpoints` of two short-set attitudes known to keep the constraints.

        The caller has checked them (a :class:`~attgym.model.scenario.Scenario` checks its
        own); the remaining errors are those that depend on the grid.

        Parameters
        ----------
        s0, s1 : ndarray, shape (3,)
            Start and goal attitudes ``sigma_BN``, finite short sets ``|sigma| <= 1``.

        Returns
        -------
        grid : MRPGrid
        i_start, i_goal : int
        """
        d01 = mrp_dist(s0, s1, _EPS2_MRP)
        if d01 < SAME_ATTITUDE_TOL:
            raise ValueError(
                f"start sigma_BN={s0.tolist()} and goal sigma_BN={s1.tolist()} are the same "
                f"attitude (shadow-aware distance d = {d01:.3g}); there is nothing to plan"
            )
        i0, i1, twins = _gk.endpoint_nodes(
            self._sigma, self._free, s0, s1, TIE_TOL, TWIN_TOL, _EPS2_MRP
        )
        if i0 < 0:
            self._scan(s0)  # raises: no free node
        if i0 == i1:
            raise ValueError(
                f"start sigma_BN={s0.tolist()} and goal sigma_BN={s1.tolist()} map to the same "
                f"grid node {tuple(self._keys[i0].tolist())} (N={self.N}); increase N or "
                "choose attitudes further apart"
            )
        sigma = self._sigma.copy()
        sigma[i0] = s0
        sigma[i1] = s1
        moved = None if self._moved is None else tuple(sorted({*self._moved, i0, i1}))
        new = MRPGrid.__new__(MRPGrid)
        if twins.size:
            free = self._free.copy()
            free[twins] = False
            new._set(
                self.N, self.constraints, self._keys, sigma, free, self._boundary, None, None,
                self._lookup,
            )  # fmt: skip
            new._moved = moved
            return new, i0, i1
        new._set(
            self.N, self.constraints, self._keys, sigma, self._free, self._boundary,
            self._links, None, self._lookup, self,
        )  # fmt: skip
        new._moved = moved
        if self._edge_length is not None:
            edge_length = self._edge_length.copy()
            new._patch(edge_length, (i0, i1))
            new._edge_length = _frozen(edge_length)
        return new, i0, i1

    def adjacency(self) -> scipy.sparse.csr_matrix:
        """Weighted adjacency matrix for :mod:`scipy.sparse.csgraph`.

        Returns
        -------
        scipy.sparse.csr_matrix, shape (K, K)
            Entry ``(i, j)`` is the length ``d`` of the link ``i -> j``; symmetric.
        """
        k = len(self)
        return scipy.sparse.csr_matrix(
            (self.edge_length.copy(), self.indices.copy(), self.indptr.copy()), shape=(k, k)
        )

    # -- pickling (restores the read-only flags) ----------------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        state: dict[str, Any] = {"N": self.N, "constraints": self.constraints}
        state.update({name: getattr(self, name) for name in _ARRAYS})
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        a = {name: np.array(state[name]) for name in _ARRAYS}
        links = _Links(_frozen(a["indptr"]), _frozen(a["indices"]), _frozen(a["slots"]))
        self._set(
            state["N"], state["constraints"], a["keys"], a["sigma"], a["free"], a["boundary"],
            links, a["edge_length"],
        )  # fmt: skip

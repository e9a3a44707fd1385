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
import numbers
from collections.abc import Iterable
from typing import Any

import numpy as np
import scipy.sparse
from numpy.typing import ArrayLike, NDArray

from attgym.constraints import Constraint, _attitudes, as_constraints, is_compliant
from attgym.constraints import require_compliant as _require_compliant
from attgym.core import grid as _g
from attgym.core.mrp import mrp_distance, mrp_switch
from attgym.core.ties import tie_round_array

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


@functools.lru_cache(maxsize=32)
def _topology(N: int) -> tuple[IntArray, FloatArray, BoolArray, IntArray]:
    """Keys, node attitudes, boundary flags and key lookup of the lattice (no constraints).

    They depend on ``N`` alone, so they are built once per ``N`` and shared (read-only).
    """
    keys, sigma = _g.lattice_nodes(N)
    boundary = _g.boundary_mask(sigma)
    return (
        _frozen(keys),
        _frozen(sigma),
        _frozen(boundary),
        _frozen(_g.key_lookup(keys, N)),
    )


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
    """

    N: int
    constraints: tuple[Constraint, ...]

    def __init__(self, N: int, constraints: Iterable[Constraint] = ()) -> None:
        if isinstance(N, bool) or not isinstance(N, numbers.Integral):
            raise TypeError(f"N={N!r} must be an int (nodes per semi-axis), in [{N_MIN}, {N_MAX}]")
        n = int(N)
        if not N_MIN <= n <= N_MAX:
            raise ValueError(
                f"N={n} is out of range: nodes per semi-axis must be in [{N_MIN}, {N_MAX}]"
            )
        cs = as_constraints(constraints)
        keys, sigma, boundary, lookup = _topology(n)
        free = is_compliant(cs, sigma)
        indptr, indices, slots = _g.links_csr(_g.slot_table(keys, free, boundary, n))
        self._set(n, cs, keys, sigma, free, boundary, indptr, indices, slots, None, lookup)

    def _set(
        self,
        N: int,
        constraints: tuple[Constraint, ...],
        keys: IntArray,
        sigma: FloatArray,
        free: BoolArray,
        boundary: BoolArray,
        indptr: IntArray,
        indices: IntArray,
        slots: NDArray[np.int8],
        edge_length: FloatArray | None,
        lookup: IntArray | None = None,
    ) -> None:
        self.N = N
        self.constraints = constraints
        self._keys = _frozen(keys)
        self._sigma = _frozen(sigma)
        self._free = _frozen(free)
        self._boundary = _frozen(boundary)
        self._indptr = _frozen(indptr)
        self._indices = _frozen(indices)
        self._slots = _frozen(slots)
        # computed on first use: the effort planner and the env never need them
        self._edge_length = None if edge_length is None else _frozen(edge_length)
        self._lookup = _frozen(_g.key_lookup(keys, N)) if lookup is None else lookup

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

    @property
    def indptr(self) -> IntArray:
        """CSR row pointers of the links, shape (K + 1,)."""
        return self._indptr

    @property
    def indices(self) -> IntArray:
        """CSR link targets, shape (E,)."""
        return self._indices

    @property
    def slots(self) -> NDArray[np.int8]:
        """Slot 0..51 of each link, shape (E,)."""
        return self._slots

    @property
    def edge_length(self) -> FloatArray:
        """Distance ``d`` of each link, shape (E,) (computed on first access)."""
        if self._edge_length is None:
            self._edge_length = _frozen(_g.edge_lengths(self._sigma, self._indptr, self._indices))
        return self._edge_length

    @property
    def lookup(self) -> IntArray:
        """Dense key-to-index table, shape (2N-1,) * 3, -1 where there is no node."""
        return self._lookup

    @property
    def n_links(self) -> int:
        """Number of directed links ``E`` (twice the number of undirected edges)."""
        return int(self._indices.size)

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
        if isinstance(i, bool) or not isinstance(i, numbers.Integral):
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
        return self._indices[self._indptr[i] : self._indptr[i + 1]]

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
        return self._slots[self._indptr[i] : self._indptr[i + 1]]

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
        a, b = self._indptr[i], self._indptr[i + 1]
        out = np.full(_g.N_SLOTS, -1, dtype=np.int64)
        out[self._slots[a:b]] = self._indices[a:b]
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
        s = mrp_switch(_one_attitude(sigma_BN, "sigma_BN"))
        return self._nearest_free(s)

    def _nearest_free(self, s: FloatArray) -> int:
        cand = np.flatnonzero(self._free)
        if cand.size == 0:
            raise ValueError(
                f"no free node: the constraints exclude every node of {self!r}; "
                "relax them or increase N"
            )
        sig = self._sigma[cand]
        d = mrp_distance(sig, s)
        tie = d <= d.min() + TIE_TOL
        cand, sig = cand[tie], sig[tie]
        # compared by tie keys, so that a last-bit difference cannot reorder them
        norm = tie_round_array(np.sqrt(np.sum(sig * sig, axis=-1)))
        eucl = tie_round_array(np.sqrt(np.sum((sig - s) ** 2, axis=-1)))
        return int(cand[np.lexsort((cand, eucl, norm))[0]])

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
        s0 = mrp_switch(_one_attitude(sigma_start, "sigma_start"))
        s1 = mrp_switch(_one_attitude(sigma_goal, "sigma_goal"))
        _require_compliant(self.constraints, s0, "start attitude")
        _require_compliant(self.constraints, s1, "goal attitude")
        d01 = float(mrp_distance(s0, s1))
        if d01 < SAME_ATTITUDE_TOL:
            raise ValueError(
                f"start sigma_BN={s0.tolist()} and goal sigma_BN={s1.tolist()} are the same "
                f"attitude (shadow-aware distance d = {d01:.3g}); there is nothing to plan"
            )
        i0 = self._nearest_free(s0)
        i1 = self._nearest_free(s1)
        if i0 == i1:
            raise ValueError(
                f"start sigma_BN={s0.tolist()} and goal sigma_BN={s1.tolist()} map to the same "
                f"grid node {tuple(self._keys[i0].tolist())} (N={self.N}); increase N or "
                "choose attitudes further apart"
            )
        sigma = self._sigma.copy()
        sigma[i0] = s0
        sigma[i1] = s1
        free, indptr, indices, slots = self._free, self._indptr, self._indices, self._slots
        twins = np.flatnonzero(
            self._free & ((mrp_distance(sigma, s0) < 1e-12) | (mrp_distance(sigma, s1) < 1e-12))
        )
        twins = twins[(twins != i0) & (twins != i1)]
        if twins.size:
            free = self._free.copy()
            free[twins] = False
            indptr, indices, slots = _g.links_csr(
                _g.slot_table(self._keys, free, self._boundary, self.N)
            )
            new = MRPGrid.__new__(MRPGrid)
            new._set(
                self.N,
                self.constraints,
                self._keys,
                sigma,
                free,
                self._boundary,
                indptr,
                indices,
                slots,
                None,
                self._lookup,
            )
            return new, i0, i1
        edge_length = None
        if self._edge_length is not None:
            src = _g.edge_sources(self._indptr)
            touched = np.flatnonzero(
                (src == i0) | (src == i1) | (self._indices == i0) | (self._indices == i1)
            )
            edge_length = self._edge_length.copy()
            edge_length[touched] = mrp_distance(sigma[src[touched]], sigma[self._indices[touched]])
        new = MRPGrid.__new__(MRPGrid)
        new._set(
            self.N,
            self.constraints,
            self._keys,
            sigma,
            self._free,
            self._boundary,
            self._indptr,
            self._indices,
            self._slots,
            edge_length,
            self._lookup,
        )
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
            (self.edge_length.copy(), self._indices.copy(), self._indptr.copy()), shape=(k, k)
        )

    # -- pickling (restores the read-only flags) ----------------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        state: dict[str, Any] = {"N": self.N, "constraints": self.constraints}
        state.update({name: getattr(self, name) for name in _ARRAYS})
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self._set(state["N"], state["constraints"], *(np.array(state[name]) for name in _ARRAYS))

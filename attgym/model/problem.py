"""The problem graph of a scenario, built and cached in one place.

A scenario's *problem graph* is its constrained MRP grid with the exact start and goal
attitudes on their nearest free nodes (:meth:`attgym.model.mrp_grid.MRPGrid.with_endpoints`), the
start and goal node indices, the unweighted link graph and its connected components.
The planner (:func:`attgym.planning.plan`), the instance generator
(:mod:`attgym.scenarios.sampling`), the environment and the policies all take it from
here:

=========================  ==========================================================
:func:`base_grid`          ``MRPGrid(N, constraints)`` with its link lengths and
                           component labels, cached (:data:`BASE_GRID_CACHE` entries)
:func:`problem_graph`      a scenario's :class:`ProblemGraph`, cached by scenario hash
                           (:data:`PROBLEM_GRAPH_CACHE` entries)
:func:`link_graph`         unweighted link graph of a grid (ones for links)
:func:`component_labels`   connected component of every node: the one reachability test
:func:`clear_caches`       forget both caches (timings that must include the build)
=========================  ==========================================================

A grid from :meth:`~attgym.model.mrp_grid.MRPGrid.with_endpoints` keeps the base grid's keys,
free flags and links (and recomputes only the lengths of the links at the two
endpoints), so it shares the base grid's links, slot table and labels unless
``with_endpoints`` removed an endpoint's twin node (then the links differ and are built
again). The links and the labels are built on first use: reachability alone is two
searches, from the start node and from the goal node, that stop where they meet.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph
from numpy.typing import NDArray

from attgym.core.grid_kernels import short_set
from attgym.model.constraints import Constraint
from attgym.model.mrp_grid import MRPGrid
from attgym.model.scenario import Scenario

__all__ = [
    "BASE_GRID_CACHE",
    "PROBLEM_GRAPH_CACHE",
    "ProblemGraph",
    "base_grid",
    "clear_caches",
    "component_labels",
    "link_graph",
    "problem_graph",
    "scipy_component_labels",
]

IntArray = NDArray[np.int64]

#: Entries of the :func:`base_grid` cache.
BASE_GRID_CACHE = 8

#: Entries of the :func:`problem_graph` cache.
PROBLEM_GRAPH_CACHE = 8


def link_graph(grid: MRPGrid) -> scipy.sparse.csr_matrix:
    """Unweighted link graph of a grid (ones for links), for connectivity and hop counts.

    Unlike :meth:`MRPGrid.adjacency` it does not need the edge lengths.

    Parameters
    ----------
    grid : MRPGrid

    Returns
    -------
    scipy.sparse.csr_matrix, shape (K, K)
    """
    k = len(grid)
    return scipy.sparse.csr_matrix(
        (np.ones(grid.indices.size), grid.indices, grid.indptr), shape=(k, k)
    )


def component_labels(grid: MRPGrid) -> IntArray:
    """Connected component of every node of the link graph.

    Compiled breadth-first search, computed once per grid and kept with it (read-only);
    the labels equal those of ``scipy.sparse.csgraph.connected_components(...,
    directed=False)`` (:func:`scipy_component_labels`): components are numbered in the
    order of their smallest node.

    Parameters
    ----------
    grid : MRPGrid

    Returns
    -------
    ndarray of int64, shape (K,)
        Equal labels for nodes joined by a chain of links; a node that is not free is a
        component of its own.
    """
    return grid._component_labels()


def scipy_component_labels(grid: MRPGrid) -> IntArray:
    """:func:`component_labels` by ``scipy.sparse.csgraph.connected_components`` (reference)."""
    _, labels = scipy.sparse.csgraph.connected_components(link_graph(grid), directed=False)
    return np.asarray(labels, dtype=np.int64)


@lru_cache(maxsize=BASE_GRID_CACHE)
def _links_grid(N: int, constraints: tuple[Constraint, ...]) -> MRPGrid:
    """``MRPGrid(N, constraints)``; its links, labels and link lengths on first use."""
    return MRPGrid(N, constraints)


def base_grid(N: int, constraints: tuple[Constraint, ...]) -> tuple[MRPGrid, IntArray]:
    """``MRPGrid(N, constraints)`` with its link lengths computed, and its component labels.

    Cached (:data:`BASE_GRID_CACHE` entries). The link lengths are computed once:
    :meth:`~attgym.model.mrp_grid.MRPGrid.with_endpoints` then patches only the start's and the
    goal's links instead of every grid from it computing all of them again.
    :meth:`ProblemGraph.build` shares the cached grid but does not compute the lengths:
    a grid from it computes them when they are first used (metric A*).
    """
    grid = _links_grid(N, constraints)
    grid.edge_length  # noqa: B018
    return grid, component_labels(grid)


@dataclass(frozen=True)
class ProblemGraph:
    """A scenario's grid with exact endpoints, its nodes and its connectivity.

    Attributes
    ----------
    grid : MRPGrid
        The grid with the exact start and goal attitudes.
    i_start, i_goal : int
        Their node indices.
    """

    grid: MRPGrid
    i_start: int
    i_goal: int

    @classmethod
    def build(
        cls,
        N: int,
        constraints: tuple[Constraint, ...],
        sigma_start: NDArray[np.float64] | tuple[float, ...],
        sigma_goal: NDArray[np.float64] | tuple[float, ...],
    ) -> ProblemGraph:
        """The problem graph of a grid and two attitudes (not cached).

        Raises
        ------
        ValueError
            If start and goal map to the same grid node (and the other errors of
            :meth:`~attgym.model.mrp_grid.MRPGrid.with_endpoints`).
        """
        grid, i0, i1 = _links_grid(N, constraints).with_endpoints(sigma_start, sigma_goal)
        return cls(grid, int(i0), int(i1))

    @property
    def labels(self) -> IntArray:
        """:func:`component_labels` of ``grid``, shape (K,) (computed on first use)."""
        return component_labels(self.grid)

    @property
    def reachable(self) -> bool:
        """Whether the goal node is reachable from the start node (equal :attr:`labels`)."""
        return self.grid._linked(self.i_start, self.i_goal)

    def link_graph(self) -> scipy.sparse.csr_matrix:
        """:func:`link_graph` of the grid."""
        return link_graph(self.grid)

    def hops(self) -> int:
        """Fewest links from the start node to the goal node, -1 if not reachable."""
        if not self.reachable:
            return -1
        d = scipy.sparse.csgraph.dijkstra(
            self.link_graph(), directed=True, indices=self.i_start, unweighted=True
        )[self.i_goal]
        return int(d) if np.isfinite(d) else -1


_GRAPHS: OrderedDict[str, ProblemGraph] = OrderedDict()


def problem_graph(scenario: Scenario) -> ProblemGraph:
    """The scenario's :class:`ProblemGraph`, cached by scenario hash.

    The last few results are kept (:data:`PROBLEM_GRAPH_CACHE` entries), so that the
    feasibility check of :func:`attgym.scenarios.sampling.sample`, the environment's
    set-up of the same instance and the policies build it once.

    Raises
    ------
    ValueError
        If start and goal map to the same grid node.
    """
    key = scenario.hash
    hit = _GRAPHS.get(key)
    if hit is not None:
        _GRAPHS.move_to_end(key)
        return hit
    # A scenario's attitudes are finite and keep its constraints (it checked them when it
    # was built): the grid's own checks of them are skipped.
    s0 = short_set(np.array(scenario.sigma_BN_start, dtype=np.float64))
    s1 = short_set(np.array(scenario.sigma_BN_goal, dtype=np.float64))
    grid, i0, i1 = _links_grid(scenario.N, scenario.constraints)._with_endpoints(s0, s1)
    out = ProblemGraph(grid, int(i0), int(i1))
    _GRAPHS[key] = out
    while len(_GRAPHS) > PROBLEM_GRAPH_CACHE:
        _GRAPHS.popitem(last=False)
    return out


def clear_caches() -> None:
    """Forget the cached base grids and problem graphs."""
    _links_grid.cache_clear()
    _GRAPHS.clear()

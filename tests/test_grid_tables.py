"""The grid's slot table, components and endpoints from the all-free grid, against references.

:meth:`attgym.MRPGrid.slot_table`, the component labels and the reachability test are
built from the free flags and the all-free grid's table, without the grid's own links
(which are built on first use); each is held to its NumPy or scipy reference bit for
bit, on grids with and without constraints, with endpoints and with removed twins.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from attgym.core import grid as core_grid
from attgym.core import grid_kernels as gk
from attgym.core.mrp import mrp_switch
from attgym.model.mrp_grid import TIE_TOL, TWIN_TOL, MRPGrid
from attgym.model.problem import ProblemGraph, clear_caches, problem_graph, scipy_component_labels
from tests import grid_digest


def _cases() -> list[tuple[int, str]]:
    return [(N, c) for N, c in grid_digest.grid_cases() if N <= 9]


@pytest.mark.parametrize(("N", "name"), _cases())
def test_slot_table_and_labels_equal_numpy_reference(N: int, name: str) -> None:
    g = MRPGrid(N, grid_digest.constraint_sets()[name])
    table = g.slot_table()
    want = core_grid.slot_table(g.keys, g.free, g.boundary, N)
    assert table.dtype == np.int16 and not table.flags.writeable
    np.testing.assert_array_equal(table, want)
    labels = g._component_labels()
    np.testing.assert_array_equal(labels, scipy_component_labels(g))
    np.testing.assert_array_equal(gk.link_components(table), labels)
    # the links, built afterwards, have the same table
    np.testing.assert_array_equal(np.stack([g.slot_targets(i) for i in range(len(g))]), want)


def test_linked_equals_equal_labels() -> None:
    rng = np.random.default_rng(3)
    for N, name in (
        (4, "many"),
        (6, "keep_in"),
        (7, "many"),
        (5, "keep_out"),
        (3, "none"),
        (9, "many"),
    ):
        g = MRPGrid(N, grid_digest.constraint_sets()[name])
        table = g.slot_table()
        labels = scipy_component_labels(g)
        for a, b in rng.integers(0, len(g), size=(200, 2)):
            assert gk.linked(table, int(a), int(b)) == (labels[a] == labels[b])
            assert g._linked(int(a), int(b)) == (labels[a] == labels[b])


def test_endpoint_nodes_equal_nearest_scan_and_pick_tie() -> None:
    rng = np.random.default_rng(4)
    for N, name in ((3, "none"), (5, "keep_out"), (8, "many"), (6, "keep_in")):
        g = MRPGrid(N, grid_digest.constraint_sets()[name])
        pts = grid_digest.probe_attitudes(N)
        for k in range(len(pts)):
            s0 = gk.short_set(pts[k])
            s1 = gk.short_set(pts[rng.integers(len(pts))])
            i0, i1, twins = gk.endpoint_nodes(g.sigma, g.free, s0, s1, TIE_TOL, TWIN_TOL, 1e-16)
            ties0, same0 = gk.nearest_scan(g.sigma, g.free, s0, TIE_TOL, TWIN_TOL, 1e-16)
            ties1, same1 = gk.nearest_scan(g.sigma, g.free, s1, TIE_TOL, TWIN_TOL, 1e-16)
            assert i0 == g._pick(s0, ties0) and i1 == g._pick(s1, ties1)
            want = np.union1d(same0, same1)
            np.testing.assert_array_equal(twins, want[(want != i0) & (want != i1)])


def test_endpoint_grids_share_the_base_grids_tables() -> None:
    for N, s0, s1 in (
        (5, [0.1, 0.0, 0.0], [0.0, -0.7, 0.2]),
        (3, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]),  # the goal's antipodal twin is removed
    ):
        base = MRPGrid(N, ())
        g, i0, i1 = base.with_endpoints(np.array(s0), np.array(s1))
        want = core_grid.endpoint_arrays_reference(
            base.sigma, base.free, base.boundary, base.keys, N, mrp_switch(np.array(s0)),
            mrp_switch(np.array(s1)),
        )  # fmt: skip
        table = g.slot_table()
        np.testing.assert_array_equal(
            table, core_grid.slot_table(g.keys, want["free"], g.boundary, N)
        )
        shared = bool(np.array_equal(g.free, base.free))
        assert (table is base.slot_table()) == shared
        np.testing.assert_array_equal(g.indices, want["indices"])
        assert (g.indices is base.indices) == shared
        assert g._linked(i0, i1) == (scipy_component_labels(g)[i0] == scipy_component_labels(g)[i1])


def test_problem_graph_of_a_scenario_equals_the_checked_build() -> None:
    from attgym.scenarios import get_suite

    clear_caches()
    for suite in ("train", "hard"):
        s = get_suite(suite)
        for i in range(20):
            sc = s[i]
            pg = problem_graph(sc)
            ref = ProblemGraph.build(sc.N, sc.constraints, sc.sigma_start, sc.sigma_goal)
            assert (pg.i_start, pg.i_goal) == (ref.i_start, ref.i_goal)
            for name in ("sigma", "free", "indptr", "indices", "slots"):
                np.testing.assert_array_equal(getattr(pg.grid, name), getattr(ref.grid, name))
            np.testing.assert_array_equal(pg.grid.slot_table(), ref.grid.slot_table())
            np.testing.assert_array_equal(pg.labels, scipy_component_labels(ref.grid))
            assert pg.reachable == ref.reachable
            assert pg.reachable == (pg.labels[pg.i_start] == pg.labels[pg.i_goal])


def test_pickled_grid_keeps_its_arrays() -> None:
    g, _, _ = MRPGrid(5, grid_digest.constraint_sets()["keep_in"]).with_endpoints(
        np.array([0.16, -0.28, -0.55]), np.array([0.43, -0.56, 0.28])
    )
    h = pickle.loads(pickle.dumps(g))
    for name in grid_digest.GRID_ARRAYS:
        np.testing.assert_array_equal(getattr(h, name), getattr(g, name))
        assert not getattr(h, name).flags.writeable
    np.testing.assert_array_equal(h.slot_table(), g.slot_table())

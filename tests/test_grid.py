"""MRP grid graph: nodes, boundary completion, links, endpoints (docs/design.md §3)."""

from __future__ import annotations

import itertools
import math
import pickle
import time

import numpy as np
import pytest
import scipy.sparse
import scipy.sparse.csgraph

from attgym.core import grid as core_grid
from attgym.core.grid import OFFSETS
from attgym.core.mrp import mrp_distance, mrp_shadow
from attgym.model.constraints import KeepIn, KeepOut, is_compliant
from attgym.model.mrp_grid import MRPGrid

COUNTS = {5: (437, 186), 6: (763, 278), 7: (1309, 414), 8: (1911, 546), 9: (2817, 714)}

# The 26 offsets of Basilisk's neighboringNodes, written out independently.
BASILISK_OFFSETS = [
    (-1, 0, 0), (1, 0, 0), (0, -1, 0), (0, 1, 0), (0, 0, -1), (0, 0, 1),
    (-1, -1, 0), (1, -1, 0), (-1, 1, 0), (1, 1, 0),
    (-1, 0, -1), (1, 0, -1), (-1, 0, 1), (1, 0, 1),
    (0, -1, -1), (0, 1, -1), (0, -1, 1), (0, 1, 1),
    (-1, -1, -1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1),
    (1, 1, -1), (1, -1, 1), (-1, 1, 1), (1, 1, 1),
]  # fmt: skip


def three_keep_outs() -> list[KeepOut]:
    return [
        KeepOut((1, 0, 0), (0.3, 0.9, -0.2), 20.0),
        KeepOut((0, 1, 0), (-0.6, 0.2, 0.75), 20.0),
        KeepOut((0, 0, 1), (0.5, -0.5, 0.7), 20.0),
    ]


def mixed_constraints() -> list[KeepOut | KeepIn]:
    return [
        KeepOut((1, 0, 0), (0.3, 0.9, -0.2), 35.0),
        KeepOut((0, 1, 1), (0.3, 0.9, -0.2), 25.0),
        KeepIn([(0, 0, 1), (1, -1, 0)], (-0.5, 0.1, 0.8), 75.0),
    ]


# ------------------------------------------------------------------------------------------
# Brute-force reference: Basilisk's GenerateGrid with dicts and Python loops
# ------------------------------------------------------------------------------------------
def mirrors(key: tuple[int, int, int]) -> list[tuple[int, int, int]]:
    i, j, k = key
    return [(a * i, b * j, c * k) for a in (1, -1) for b in (1, -1) for c in (1, -1)]


def brute_nodes(N: int) -> dict[tuple[int, int, int], tuple[float, float, float]]:
    """Nodes by Basilisk's loops: every insertion mirrored into the 8 octants, first wins."""
    u = [n / (N - 1.0) for n in range(N)]
    nodes: dict[tuple[int, int, int], tuple[float, float, float]] = {}

    def sgn(x: int) -> float:
        return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)

    def insert(key: tuple[int, int, int], value: tuple[float, float, float]) -> None:
        for m in mirrors(key):
            if m not in nodes:
                nodes[m] = tuple(sgn(m[a]) * value[a] for a in range(3))  # type: ignore[assignment]

    for i, j, k in itertools.product(range(N), repeat=3):
        if u[i] * u[i] + u[j] * u[j] + u[k] * u[k] <= 1:
            insert((i, j, k), (u[i], u[j], u[k]))

    def is_boundary(key: tuple[int, int, int]) -> bool:
        return abs(math.sqrt(sum(x * x for x in nodes[key])) - 1.0) < 1e-5

    for i, j, k in itertools.product(range(N - 1), repeat=3):
        if (i, j, k) in nodes and not is_boundary((i, j, k)):
            if (i + 1, j, k) not in nodes:
                insert((i + 1, j, k), (math.sqrt(1 - u[j] ** 2 - u[k] ** 2), u[j], u[k]))
            if (i, j + 1, k) not in nodes:
                insert((i, j + 1, k), (u[i], math.sqrt(1 - u[i] ** 2 - u[k] ** 2), u[k]))
            if (i, j, k + 1) not in nodes:
                insert((i, j, k + 1), (u[i], u[j], math.sqrt(1 - u[i] ** 2 - u[j] ** 2)))
    return nodes


def brute_links_by_slot(
    keys: list[tuple[int, int, int]], free: dict, boundary: dict
) -> set[tuple[tuple[int, int, int], int, tuple[int, int, int]]]:
    """The link set defined slot by slot (module docstring of attgym.core.grid)."""
    out = set()
    keyset = set(keys)
    for a in keys:
        if not free[a]:
            continue
        regular = set()
        for s, o in enumerate(BASILISK_OFFSETS):
            b = (a[0] + o[0], a[1] + o[1], a[2] + o[2])
            if b in keyset and free[b]:
                out.add((a, s, b))
                regular.add(b)
        for s, o in enumerate(BASILISK_OFFSETS):
            b = (-a[0] + o[0], -a[1] + o[1], -a[2] + o[2])
            if (
                b in keyset
                and free[b]
                and (boundary[a] or boundary[b])
                and b not in regular
                and b != a
            ):
                out.add((a, 26 + s, b))
    return out


def basilisk_directed_links(
    keys: list[tuple[int, int, int]], free: dict, boundary: dict
) -> set[tuple[tuple[int, int, int], tuple[int, int, int]]]:
    """Basilisk's two link passes with its neighbour lists, appended in map order."""
    keyset = set(keys)
    nbrs: dict[tuple[int, int, int], list[tuple[int, int, int]]] = {a: [] for a in keys}
    for a in sorted(keys):
        for o in BASILISK_OFFSETS:
            b = (a[0] + o[0], a[1] + o[1], a[2] + o[2])
            if b in keyset and free[a] and free[b]:
                nbrs[a].append(b)
    for a in sorted(keys):
        if boundary[a] and free[a]:
            anti = (-a[0], -a[1], -a[2])
            for b in list(nbrs[anti]):
                if b not in nbrs[a]:
                    nbrs[a].append(b)
    return {(a, b) for a in keys for b in nbrs[a]}


def grid_link_set(g: MRPGrid) -> set[tuple[tuple[int, int, int], int, tuple[int, int, int]]]:
    keys = [tuple(int(x) for x in k) for k in g.keys]
    out = set()
    for i in range(len(g)):
        for j, s in zip(g.neighbors(i), g.neighbor_slots(i), strict=True):
            out.add((keys[i], int(s), keys[int(j)]))
    return out


# ------------------------------------------------------------------------------------------
# Nodes
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("N", sorted(COUNTS))
def test_node_counts(N: int) -> None:
    g = MRPGrid(N)
    n_all, n_boundary = COUNTS[N]
    assert len(g) == n_all
    assert int(g.boundary.sum()) == n_boundary
    r = np.linalg.norm(g.sigma, axis=1)
    assert int(np.sum(np.abs(r - 1.0) < 1e-12)) == n_boundary
    assert np.all(r <= 1.0 + 1e-15)


@pytest.mark.parametrize("N", [2, 3, 4, 5, 6, 7, 8, 11, 20])
def test_nodes_match_brute_force_basilisk_loops(N: int) -> None:
    ref = brute_nodes(N)
    g = MRPGrid(N)
    keys = [tuple(int(x) for x in k) for k in g.keys]
    assert keys == sorted(ref)  # lexicographic order, same key set
    expected = np.array([ref[k] for k in keys])
    np.testing.assert_array_equal(g.sigma, expected)  # bit for bit
    assert g.keys.dtype == np.int64 and g.sigma.dtype == np.float64


def test_interior_nodes_are_the_lattice() -> None:
    N = 7
    g = MRPGrid(N)
    interior = ~g.boundary
    np.testing.assert_array_equal(g.sigma[interior], g.keys[interior] / (N - 1.0))
    # Octant symmetry: the mirrored key has the mirrored sigma.
    for i in range(len(g)):
        j = g.index_of(-g.keys[i])
        np.testing.assert_array_equal(g.sigma[j], -g.sigma[i])


def test_lookup_and_index_of() -> None:
    g = MRPGrid(6)
    n = g.N - 1
    for i, k in enumerate(g.keys):
        assert g.index_of(k) == i
        assert g.index_of(tuple(int(x) for x in k)) == i
        assert g.lookup[k[0] + n, k[1] + n, k[2] + n] == i
    assert g.lookup.shape == (2 * n + 1,) * 3
    assert int(np.sum(g.lookup >= 0)) == len(g)
    with pytest.raises(KeyError, match=r"key \(5, 5, 5\) is not a node"):
        g.index_of((5, 5, 5))
    with pytest.raises(KeyError, match="not a node"):
        g.index_of((6, 0, 0))
    with pytest.raises(KeyError, match="3 integers"):
        g.index_of((0.5, 0, 0))


def test_free_flags_follow_constraints() -> None:
    cs = mixed_constraints()
    g = MRPGrid(7, cs)
    np.testing.assert_array_equal(g.free, is_compliant(cs, g.sigma))
    assert 0 < g.free.sum() < len(g)
    assert MRPGrid(7).free.all()
    # A boundary node and its antipodal twin are the same attitude: same flag.
    b = np.flatnonzero(g.boundary)
    twins = [g.index_of(-g.keys[i]) for i in b]
    np.testing.assert_array_equal(g.free[b], g.free[twins])


# ------------------------------------------------------------------------------------------
# Links
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("N", [2, 3, 4, 5, 6])
@pytest.mark.parametrize("constrained", [False, True])
def test_links_match_brute_force(N: int, constrained: bool) -> None:
    cs = mixed_constraints() if constrained else []
    g = MRPGrid(N, cs)
    keys = [tuple(int(x) for x in k) for k in g.keys]
    free = dict(zip(keys, g.free.tolist(), strict=True))
    boundary = dict(zip(keys, g.boundary.tolist(), strict=True))
    if constrained:
        assert not all(free.values())
    assert grid_link_set(g) == brute_links_by_slot(keys, free, boundary)
    # And the undirected graph is the symmetrisation of Basilisk's directed one.
    bsk = basilisk_directed_links(keys, free, boundary)
    ours = {(a, b) for a, _, b in grid_link_set(g)}
    assert ours == bsk | {(b, a) for a, b in bsk}
    assert bsk < ours or N == 2  # Basilisk's graph is not symmetric (N = 2 has no gap)


@pytest.mark.parametrize("N", [3, 5, 7, 9])
def test_links_symmetric_no_self_no_duplicates(N: int) -> None:
    g = MRPGrid(N, three_keep_outs())
    src = np.repeat(np.arange(len(g)), np.diff(g.indptr))
    pairs = set(zip(src.tolist(), g.indices.tolist(), strict=True))
    assert len(pairs) == g.n_links  # no duplicate link out of one node
    assert all((b, a) in pairs for a, b in pairs)  # every link both ways
    assert np.all(src != g.indices)  # no self links
    assert np.all(g.free[src]) and np.all(g.free[g.indices])
    assert np.all(np.diff(g.indptr)[~g.free] == 0)
    A = g.adjacency()
    assert isinstance(A, scipy.sparse.csr_matrix) and A.shape == (len(g), len(g))
    assert (A != A.T).nnz == 0


@pytest.mark.parametrize("N", [4, 7])
def test_slot_semantics(N: int) -> None:
    g = MRPGrid(N, three_keep_outs())
    src = np.repeat(np.arange(len(g)), np.diff(g.indptr))
    s = g.slots.astype(int)
    ka, kb = g.keys[src], g.keys[g.indices]
    reg = s < 26
    np.testing.assert_array_equal(kb[reg], ka[reg] + OFFSETS[s[reg]])
    np.testing.assert_array_equal(kb[~reg], -ka[~reg] + OFFSETS[s[~reg] - 26])
    # Antipodal slots join a boundary node to something.
    assert np.all(g.boundary[src[~reg]] | g.boundary[g.indices[~reg]])
    assert (~reg).any() and reg.any()
    for i in range(len(g)):
        sl = g.neighbor_slots(i)
        assert np.all(np.diff(sl.astype(int)) > 0)  # ordered by slot
        t = g.slot_targets(i)
        assert t.shape == (52,)
        np.testing.assert_array_equal(np.flatnonzero(t >= 0), sl)
        np.testing.assert_array_equal(t[sl], g.neighbors(i))


def test_offsets_are_basilisk_order() -> None:
    np.testing.assert_array_equal(OFFSETS, np.array(BASILISK_OFFSETS))
    assert len({tuple(o) for o in OFFSETS.tolist()}) == 26
    assert not OFFSETS.flags.writeable


def test_unconstrained_interior_and_boundary_neighbourhoods() -> None:
    g = MRPGrid(9)
    o = g.index_of((0, 0, 0))
    assert list(g.neighbor_slots(o)) == list(range(26))
    # A boundary node has antipodal links, and the node on -x links back.
    a = g.index_of((8, 0, 0))
    sl = g.neighbor_slots(a)
    assert (sl >= 26).any()
    for j in g.neighbors(a)[sl >= 26]:
        assert a in g.neighbors(int(j))
    # Antipodal slot of (8, 0, 0) with offset (+1, 0, 0) reaches (-7, 0, 0).
    assert g.slot_targets(a)[26 + 1] == g.index_of((-7, 0, 0))
    # ... and (-7, 0, 0) (interior) reaches (8, 0, 0) through its antipodal slot 26 + 1.
    assert g.slot_targets(g.index_of((-7, 0, 0)))[26 + 1] == a


def test_edge_lengths_are_mrp_distances() -> None:
    g = MRPGrid(6, three_keep_outs())
    src = np.repeat(np.arange(len(g)), np.diff(g.indptr))
    np.testing.assert_array_equal(g.edge_length, mrp_distance(g.sigma[src], g.sigma[g.indices]))
    assert np.all(g.edge_length > 0)
    # Across the boundary an antipodal link is as short as a regular one (the shadow set
    # is used), though its Euclidean length is more than 1.
    anti = g.slots >= 26
    assert g.edge_length[anti].max() <= g.edge_length[~anti].max()
    assert np.linalg.norm(g.sigma[src[anti]] - g.sigma[g.indices[anti]], axis=1).min() > 1.5
    A = g.adjacency()
    np.testing.assert_array_equal(A.data, g.edge_length)
    dist = scipy.sparse.csgraph.dijkstra(A, indices=[g.index_of((0, 0, 0))])
    assert np.isfinite(dist[0][g.free]).sum() > 0


def test_core_functions_agree_with_public_grid() -> None:
    N = 5
    keys, sigma = core_grid.lattice_nodes(N)
    g = MRPGrid(N)
    np.testing.assert_array_equal(keys, g.keys)
    table = core_grid.slot_table(keys, np.ones(len(keys), bool), core_grid.boundary_mask(sigma), N)
    indptr, indices, slots = core_grid.links_csr(table)
    np.testing.assert_array_equal(indptr, g.indptr)
    np.testing.assert_array_equal(indices, g.indices)
    np.testing.assert_array_equal(slots, g.slots)
    assert slots.dtype == np.int8


# ------------------------------------------------------------------------------------------
# Validation, determinism, immutability, pickling, speed
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("N", [0, 1, 21, -3, 100])
def test_N_out_of_range(N: int) -> None:
    with pytest.raises(ValueError, match=rf"N={N} is out of range.*\[2, 20\]"):
        MRPGrid(N)


@pytest.mark.parametrize("N", [5.0, "5", None, True, 5.5])
def test_N_not_int(N: object) -> None:
    with pytest.raises(TypeError, match="must be an int"):
        MRPGrid(N)  # type: ignore[arg-type]


def test_N_numpy_int_and_bad_constraints() -> None:
    assert MRPGrid(np.int64(4)).N == 4
    assert type(MRPGrid(np.int64(4)).N) is int
    with pytest.raises(TypeError, match="not a KeepOut or KeepIn"):
        MRPGrid(4, ["sun"])  # type: ignore[list-item]
    g = MRPGrid(4, iter(three_keep_outs()))
    assert isinstance(g.constraints, tuple) and len(g.constraints) == 3


def test_builds_are_deterministic() -> None:
    a, b = MRPGrid(8, mixed_constraints()), MRPGrid(8, mixed_constraints())
    for name in ("keys", "sigma", "free", "boundary", "indptr", "indices", "slots", "edge_length"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype
        np.testing.assert_array_equal(x, y)


def test_arrays_are_read_only() -> None:
    g = MRPGrid(4)
    for name in ("keys", "sigma", "free", "boundary", "indptr", "indices", "slots", "edge_length"):
        arr = getattr(g, name)
        assert not arr.flags.writeable
        with pytest.raises(ValueError):
            arr[0] = 0
        with pytest.raises(AttributeError):
            setattr(g, name, arr)
    assert not g.lookup.flags.writeable


def test_pickle_round_trip() -> None:
    g0 = MRPGrid(6, mixed_constraints())
    free = np.flatnonzero(g0.free)
    g, _, _ = g0.with_endpoints(g0.sigma[free[3]] * 0.99, g0.sigma[free[-5]] * 0.98)
    h = pickle.loads(pickle.dumps(g))
    assert h.N == g.N and h.constraints == g.constraints and len(h) == len(g)
    for name in ("keys", "sigma", "free", "boundary", "indptr", "indices", "slots", "edge_length"):
        np.testing.assert_array_equal(getattr(h, name), getattr(g, name))
        assert not getattr(h, name).flags.writeable
    np.testing.assert_array_equal(h.slot_targets(10), g.slot_targets(10))
    assert repr(h) == repr(g)


def test_repr_and_len() -> None:
    g = MRPGrid(5, three_keep_outs())
    r = repr(g)
    assert r.startswith("MRPGrid(N=5, nodes=437, free=") and "constraints=3" in r
    assert f"edges={g.n_links // 2}" in r
    assert len(g) == 437


def test_node_index_validation() -> None:
    g = MRPGrid(3)
    with pytest.raises(IndexError, match="out of range"):
        g.neighbors(len(g))
    with pytest.raises(TypeError, match="must be an int"):
        g.slot_targets(1.0)  # type: ignore[arg-type]
    np.testing.assert_array_equal(g.neighbors(-1), g.neighbors(len(g) - 1))


def test_build_speed_N9_three_constraints() -> None:
    cs = three_keep_outs()
    MRPGrid(9, cs)
    times = []
    for _ in range(3):
        t = time.perf_counter()
        MRPGrid(9, cs)
        times.append(time.perf_counter() - t)
    assert min(times) < 0.5, f"MRPGrid(9, 3 constraints) took {min(times):.3f} s"


# ------------------------------------------------------------------------------------------
# nearest_free and with_endpoints
# ------------------------------------------------------------------------------------------
def test_nearest_free_exact_and_shadow_input() -> None:
    g = MRPGrid(7, three_keep_outs())
    for i in np.flatnonzero(g.free)[::7]:
        s = g.sigma[i]
        assert g.nearest_free(s) == i
        if 0.05 < np.linalg.norm(s) < 1.0 - 1e-9:
            assert g.nearest_free(mrp_shadow(s)) == i  # the input is switched first


def test_nearest_free_is_nearest_by_brute_force() -> None:
    rng = np.random.default_rng(3)
    g = MRPGrid(6, mixed_constraints())
    idx = np.flatnonzero(g.free)
    for s in rng.normal(size=(200, 3)) * 0.6:
        i = g.nearest_free(s)
        assert g.free[i]
        d = mrp_distance(g.sigma[idx], s)
        assert float(mrp_distance(g.sigma[i], s)) <= d.min() + 1e-6
        ties = idx[d <= d.min() + 1e-6]
        norms = np.linalg.norm(g.sigma[ties], axis=1)
        # |sigma| is compared by tie keys (31 bits): equal within 1e-9, not bit for bit
        assert np.linalg.norm(g.sigma[i]) <= norms.min() * (1 + 1e-9)


def test_nearest_free_tie_rules() -> None:
    N = 5
    g = MRPGrid(N)
    # Half-way between the origin and (1, 0, 0): the smaller |sigma| wins.
    assert g.nearest_free([0.5 / (N - 1), 0.0, 0.0]) == g.index_of((0, 0, 0))
    # Within 1e-6 of a tie still counts as a tie.
    assert g.nearest_free([0.5 / (N - 1) + 4e-7, 0.0, 0.0]) == g.index_of((0, 0, 0))
    assert g.nearest_free([0.5 / (N - 1) + 1e-4, 0.0, 0.0]) == g.index_of((1, 0, 0))
    # On the sphere a node and its antipodal twin are the same attitude (d = 0 to both):
    # the Euclidean distance decides.
    a = g.index_of((4, 0, 0))
    b = g.index_of((-4, 0, 0))
    assert g.nearest_free([1.0, 0.0, 0.0]) == a
    assert g.nearest_free([-1.0, 0.0, 0.0]) == b
    assert g.nearest_free(g.sigma[g.index_of((0, -3, 2))]) == g.index_of((0, -3, 2))
    assert g.nearest_free(-g.sigma[g.index_of((0, -3, 2))]) == g.index_of((0, 3, -2))


def test_nearest_free_skips_blocked_nodes_and_reports_no_free_node() -> None:
    ko = KeepOut((1, 0, 0), (1, 0, 0), 30.0)
    g = MRPGrid(5, [ko])
    o = g.index_of((0, 0, 0))
    assert not g.free[o]
    i = g.nearest_free([0.0, 0.0, 0.0])
    assert i != o and g.free[i]
    everything = [KeepOut((1, 0, 0), (1, 0, 0), 179.9), KeepOut((1, 0, 0), (-1, 0, 0), 179.9)]
    g0 = MRPGrid(4, everything)
    assert not g0.free.any() and g0.n_links == 0
    with pytest.raises(ValueError, match="no free node"):
        g0.nearest_free([0.1, 0.0, 0.0])
    with pytest.raises(ValueError, match="finite"):
        g.nearest_free([np.nan, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        g.nearest_free(np.zeros((2, 3)))


def test_with_endpoints() -> None:
    g = MRPGrid(7, three_keep_outs())
    start = np.array([0.11, -0.23, 0.31])
    goal_shadow = mrp_shadow(np.array([-0.52, 0.4, 0.2]))
    h, i0, i1 = g.with_endpoints(start, goal_shadow)
    assert isinstance(h, MRPGrid) and h is not g
    assert i0 == g.nearest_free(start) and i1 == g.nearest_free(goal_shadow)
    np.testing.assert_array_equal(h.sigma[i0], start)
    np.testing.assert_allclose(h.sigma[i1], [-0.52, 0.4, 0.2], rtol=0, atol=1e-15)
    assert np.linalg.norm(h.sigma[i1]) <= 1.0
    # Only the two nodes moved; links and flags are kept.
    moved = np.flatnonzero(np.any(h.sigma != g.sigma, axis=1))
    assert set(moved.tolist()) == {i0, i1}
    for name in ("keys", "free", "boundary", "indptr", "indices", "slots"):
        np.testing.assert_array_equal(getattr(h, name), getattr(g, name))
    src = np.repeat(np.arange(len(h)), np.diff(h.indptr))
    np.testing.assert_array_equal(h.edge_length, mrp_distance(h.sigma[src], h.sigma[h.indices]))
    assert np.any(h.edge_length != g.edge_length)
    assert (h.adjacency() != h.adjacency().T).nnz == 0
    # The original grid is unchanged.
    np.testing.assert_array_equal(g.sigma, MRPGrid(7, three_keep_outs()).sigma)


def test_with_endpoints_errors() -> None:
    ko = KeepOut((1, 0, 0), (1, 0, 0), 20.0)
    ki = KeepIn((0, 0, 1), (0, 0, 1), 60.0)
    g = MRPGrid(5, [ko, ki])
    ok_a = [0.0, 0.0, math.tan(math.radians(40.0) / 4.0)]  # 40 deg about z
    ok_b = [0.0, 0.0, math.tan(math.radians(-90.0) / 4.0)]
    with pytest.raises(ValueError, match=r"^start attitude sigma_BN=\[0, 0, 0\] violates KeepOut"):
        g.with_endpoints([0.0, 0.0, 0.0], ok_b)
    with pytest.raises(ValueError, match=r"^goal attitude .* violates KeepIn.*outside the 60 deg"):
        g.with_endpoints(ok_a, [0.0, 0.6, 0.0])  # 124 deg about y: z_B leaves the keep-in cone
    with pytest.raises(ValueError, match=r"same grid node .* increase N"):
        g.with_endpoints(ok_a, np.array(ok_a) + 1e-3)
    with pytest.raises(ValueError, match="finite"):
        g.with_endpoints([np.inf, 0.0, 0.0], ok_b)
    h, i0, i1 = g.with_endpoints(ok_a, ok_b)
    assert i0 != i1 and h.free[i0] and h.free[i1]


# ------------------------------------------------------------------------------------------
# Cross-check against the authors' Basilisk module
# ------------------------------------------------------------------------------------------
@pytest.mark.basilisk
@pytest.mark.parametrize("N", [5, 7])
def test_nodes_and_free_flags_match_basilisk(N: int) -> None:
    cam = pytest.importorskip("Basilisk.fswAlgorithms.constrainedAttitudeManeuver")
    d_out = np.array([0.3, 0.9, -0.2]) / np.linalg.norm([0.3, 0.9, -0.2])
    d_in = np.array([-0.5, 0.1, 0.8]) / np.linalg.norm([-0.5, 0.1, 0.8])
    keep_out = [((1.0, 0.0, 0.0), 25.0), ((0.0, 1.0, 1.0), 30.0)]
    keep_in = [(0.0, 0.0, 1.0), (1.0, -1.0, 0.0)]
    beta_in = 65.0

    c = cam.ConstrainedAttitudeManeuver(N)
    # Not initialised by the C++ constructor.
    c.boresights.keepOutBoresightCount = 0
    c.boresights.keepInBoresightCount = 0
    for b, beta in keep_out:
        c.appendKeepOutDirection(list(b), math.radians(beta))
    for b in keep_in:
        c.appendKeepInDirection(list(b), math.radians(beta_in))
    c.constraints.keepOut = True
    c.constraints.keepOutDir_N = d_out.tolist()
    c.constraints.keepIn = True
    c.constraints.keepInDir_N = d_in.tolist()
    nodes = []
    for s in ([0.02, 0.01, 0.0], [0.0, 0.0, 0.5]):
        n = cam.Node()
        n.sigma_BN, n.isFree, n.isBoundary, n.neighborCount = s, True, False, 0
        nodes.append(n)
    c.GenerateGrid(nodes[0], nodes[1])
    replaced = {tuple(c.keyS), tuple(c.keyG)}

    g = MRPGrid(
        N, [KeepOut(b, d_out, beta) for b, beta in keep_out] + [KeepIn(keep_in, d_in, beta_in)]
    )
    assert 0 < g.free.sum() < len(g)
    n = N - 1
    count = 0
    for key in itertools.product(range(-n, n + 1), repeat=3):
        if c.returnNodeCoord(list(key), 0) == 1000:  # Basilisk's "no such node"
            assert g.lookup[key[0] + n, key[1] + n, key[2] + n] == -1, key
            continue
        i = g.index_of(key)
        count += 1
        if key in replaced:
            continue
        sigma = [c.returnNodeCoord(list(key), a) for a in range(3)]
        assert sigma == g.sigma[i].tolist(), key
        assert c.returnNodeState(list(key)) == bool(g.free[i]), key
    assert count == len(g)


def test_endpoint_on_a_boundary_node_removes_its_twin() -> None:
    """A goal exactly at a lattice boundary attitude: its antipodal twin (same attitude)
    would be a zero-length step, so it leaves the graph; planning still works."""
    import attgym
    from attgym.core.mrp import mrp_distance as _d

    g = MRPGrid(5)
    g2, _, i1 = g.with_endpoints((0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    twin = g.index_of((-4, 0, 0)) if tuple(g.keys[i1]) == (4, 0, 0) else g.index_of((4, 0, 0))
    assert _d(g2.sigma[twin], g2.sigma[i1]) < 1e-12
    assert not g2.free[twin] and g.free[twin]
    assert g2.neighbors(twin).size == 0
    for i in range(len(g2)):
        assert twin not in set(g2.neighbors(i).tolist())
    sc = attgym.Scenario(sigma_BN_start=(0.0, 0.0, 0.0), sigma_BN_goal=(1.0, 0.0, 0.0), N=5)
    for cost in ("C0", "C1"):
        p = attgym.plan(sc, method="effort", cost=cost)
        assert np.all(np.isfinite(list(p.costs.values())))

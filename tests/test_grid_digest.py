"""Same bits: the grid graph, problem graphs and A* paths against digests of the NumPy build.

The digests in :data:`EXPECTED` were computed by :mod:`tests.grid_digest` with the
NumPy build of the grid (``attgym.core.grid.slot_table``, ``links_csr``,
``constraints.is_compliant``, scipy's ``connected_components`` and NumPy's nearest node)
before the compiled build replaced it. The other tests hold each compiled kernel to its
NumPy reference bit for bit, on grids, random attitudes and the endpoints of suite
instances.
"""

from __future__ import annotations

import numpy as np
import pytest

from attgym.core import grid as core_grid
from attgym.core import grid_kernels as gk
from attgym.core.mrp import mrp_dist, mrp_distance, mrp_switch
from attgym.core.ties import tie_round_array
from attgym.model.constraints import is_compliant
from attgym.model.mrp_grid import MRPGrid
from attgym.model.problem import ProblemGraph, base_grid, clear_caches, scipy_component_labels
from tests import grid_digest

EXPECTED = {
    "grid/keep_in/boundary": "270243fed8b803c9d761",
    "grid/keep_in/edge_length": "99a96686052590b7e340",
    "grid/keep_in/free": "6388628dca2dc7536b04",
    "grid/keep_in/indices": "db0cba5a8fceb84f21ac",
    "grid/keep_in/indptr": "4dc0dd479949fb722df4",
    "grid/keep_in/keys": "bc7a6469b00f0112e27e",
    "grid/keep_in/labels": "322f36f26d9b9e0c8962",
    "grid/keep_in/lookup": "e1702ac0a67deeb91d3f",
    "grid/keep_in/nearest": "60572b888b75cbed2a29",
    "grid/keep_in/sigma": "422cb3b66edd570f0dcf",
    "grid/keep_in/slots": "5583a96288b115b9c2cb",
    "grid/keep_out/boundary": "270243fed8b803c9d761",
    "grid/keep_out/edge_length": "5f574f2321c02785a453",
    "grid/keep_out/free": "45c4b15414086456410a",
    "grid/keep_out/indices": "6154b38a169423125dd4",
    "grid/keep_out/indptr": "08662643b87e31e3fd38",
    "grid/keep_out/keys": "bc7a6469b00f0112e27e",
    "grid/keep_out/labels": "e24460b2bfedc8628163",
    "grid/keep_out/lookup": "e1702ac0a67deeb91d3f",
    "grid/keep_out/nearest": "640ce92e3012d24ab00d",
    "grid/keep_out/sigma": "422cb3b66edd570f0dcf",
    "grid/keep_out/slots": "087a2072e4dc947e2e12",
    "grid/many/boundary": "270243fed8b803c9d761",
    "grid/many/edge_length": "86638a08b4269073727a",
    "grid/many/free": "686d4dc55dceaae0621c",
    "grid/many/indices": "03ef511346f34346e39c",
    "grid/many/indptr": "6bb7c9ab004150fbd47e",
    "grid/many/keys": "bc7a6469b00f0112e27e",
    "grid/many/labels": "8cbcb088e46c107b45d0",
    "grid/many/lookup": "e1702ac0a67deeb91d3f",
    "grid/many/nearest": "a2acee1df0853a2be7aa",
    "grid/many/sigma": "422cb3b66edd570f0dcf",
    "grid/many/slots": "9536e774f657577fbf83",
    "grid/none/boundary": "50f192298f844bc149dc",
    "grid/none/edge_length": "20c19d0cb96da8f924ce",
    "grid/none/free": "260c4b2287a69707ff2c",
    "grid/none/indices": "16c70b5615c84fb41897",
    "grid/none/indptr": "ee445c259d00ea42c618",
    "grid/none/keys": "b3a0a674acc519dd7c53",
    "grid/none/labels": "81b9790eb2315ec838e0",
    "grid/none/lookup": "09a7bf8470b02be90a41",
    "grid/none/nearest": "98ba9897ce600064c37e",
    "grid/none/sigma": "d4f766295f35d5922cdc",
    "grid/none/slots": "b01d626db013e802937c",
    "twins/boundary": "52c487a197c124e83e82",
    "twins/edge_length": "583c40155e08c29fd009",
    "twins/ends": "3fd59a55440c4b8f261b",
    "twins/free": "e8401a428c9e25aa9556",
    "twins/indices": "30a2e6e43a8720c39e7a",
    "twins/indptr": "980705afcf82d95b204b",
    "twins/keys": "6ec2b3dd8e85a8472663",
    "twins/labels": "9c79a8d132c7c06c6a21",
    "twins/lookup": "a605a0176c09b4ab8318",
    "twins/sigma": "621127e3280c80b1f00e",
    "twins/slots": "c4f4ed2279e5786e5513",
    "hard/boundary": "0afdaa82047b2ae2fdcf",
    "hard/edge_length": "ae6da3063e821f960beb",
    "hard/ends": "53c616c2002ee63da2ad",
    "hard/free": "72fc63cfb0741d86708c",
    "hard/indices": "1a7482e0a3e0814f27be",
    "hard/indptr": "804f38dde098223bdd9d",
    "hard/keys": "898437655411e3a86de5",
    "hard/labels": "e3fa4d7357217bdf1d4a",
    "hard/lookup": "3e110708f90ed5f1af91",
    "hard/path_effort": "e1a77ac88a08b75a0678",
    "hard/path_metric": "a58e7f4e1d4d40ff759a",
    "hard/sigma": "971420fef545136c86a8",
    "hard/slots": "8ca33d7a18b36e713c39",
    "test/boundary": "668a07d02bc4c4ae8849",
    "test/edge_length": "073ca8e56f64cfdd8a35",
    "test/ends": "79b4e2425318a2659ea5",
    "test/free": "8c71a24941113a67c211",
    "test/indices": "9e92667faa89ed231879",
    "test/indptr": "b095fdcc3cb1c4744862",
    "test/keys": "93af8b77a2b20fbb2297",
    "test/labels": "695fd512b1809febb67b",
    "test/lookup": "734bf1b75fb3b8c535f9",
    "test/path_effort": "4a08caae8d33e33aaf0c",
    "test/path_metric": "c23e657ae6f46846c328",
    "test/sigma": "5960e0b1e8968d8d42bd",
    "test/slots": "37b1e8fcba078c291ada",
    "train/boundary": "cd127d0b703a07f1a81a",
    "train/edge_length": "55e0ca49723ea8e6c1f3",
    "train/ends": "057327d9d32ce76b459a",
    "train/free": "1990c330a5843c27596a",
    "train/indices": "9208a82c2c8ac549c55f",
    "train/indptr": "1cb86f89f444df7ec700",
    "train/keys": "fcad4db04a14e2960dfe",
    "train/labels": "82d8fb7c4a4b7b90695d",
    "train/lookup": "91fa54dc866160e1e6c3",
    "train/path_effort": "00d129d0d8ca041c8248",
    "train/path_metric": "91e52b7282345911101d",
    "train/sigma": "b6ad168c5648a6c77b12",
    "train/slots": "164c475f0f0033dea9f2",
}


_GRID_PARTS = ("grid", "twins")


def _check(got: dict[str, str], grid_part: bool) -> None:
    want = {k: v for k, v in EXPECTED.items() if (k.split("/")[0] in _GRID_PARTS) == grid_part}
    assert got.keys() == want.keys()
    changed = sorted(k for k in want if got[k] != want[k])
    assert not changed, f"arrays changed: {changed}"


def test_grid_digests_unchanged() -> None:
    _check(grid_digest.grid_digests(), True)


def test_suite_digests_unchanged() -> None:
    clear_caches()
    _check(grid_digest.suite_digests(), False)


def _cases() -> list[tuple[int, str]]:
    return [(N, c) for N, c in grid_digest.grid_cases() if N <= 9 or N in (14, 20)]


@pytest.mark.parametrize(("N", "name"), _cases())
def test_compiled_build_equals_numpy_reference(N: int, name: str) -> None:
    cs = grid_digest.constraint_sets()[name]
    g = MRPGrid(N, cs)
    keys, sigma = core_grid.lattice_nodes(N)
    np.testing.assert_array_equal(g.keys, keys)
    np.testing.assert_array_equal(g.sigma, sigma)
    free = is_compliant(cs, sigma)
    boundary = core_grid.boundary_mask(sigma)
    np.testing.assert_array_equal(g.free, free)
    np.testing.assert_array_equal(g.boundary, boundary)
    indptr, indices, slots = core_grid.links_csr(core_grid.slot_table(keys, free, boundary, N))
    for got, want in ((g.indptr, indptr), (g.indices, indices), (g.slots, slots)):
        assert got.dtype == want.dtype
        np.testing.assert_array_equal(got, want)
    src = core_grid.edge_sources(indptr)
    np.testing.assert_array_equal(g.edge_length, mrp_distance(sigma[src], sigma[indices]))
    np.testing.assert_array_equal(g.edge_length, core_grid.edge_lengths(sigma, indptr, indices))
    np.testing.assert_array_equal(g.lookup, core_grid.key_lookup(keys, N))
    labels = scipy_component_labels(g)
    np.testing.assert_array_equal(base_grid(N, g.constraints)[1], labels)
    if g.free.any():
        for s in grid_digest.probe_attitudes(N):
            short = mrp_switch(s)
            assert g.nearest_free(s) == core_grid.nearest_free_reference(sigma, free, short)


def _endpoint_pairs() -> list[tuple[int, str, np.ndarray, np.ndarray]]:
    from attgym.scenarios import get_suite

    out = []
    for suite in ("train", "hard"):
        s = get_suite(suite)
        for i in range(30):
            sc = s[i]
            out.append((sc.N, suite, np.array(sc.sigma_start), np.array(sc.sigma_goal)))
    # endpoints on lattice boundary nodes and their antipodal twins, and on ties
    for N in (3, 5, 8):
        h = 1.0 / (N - 1)
        out += [
            (N, "none", np.array([0.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])),
            (N, "none", np.array([0.5 * h, 0.0, 0.0]), np.array([0.0, -1.0, 0.0])),
            (N, "none", np.array([0.5 * h, 0.5 * h, 0.0]), np.array([-0.6, 0.8, 0.0])),
        ]
    return out


@pytest.mark.parametrize("lengths_first", [False, True])
def test_with_endpoints_equals_numpy_reference(lengths_first: bool) -> None:
    from attgym.scenarios import get_suite

    scs = {"train": get_suite("train"), "hard": get_suite("hard")}
    for k, (N, what, s0, s1) in enumerate(_endpoint_pairs()):
        cs = scs[what][k % 30].constraints if what in scs else ()
        base = MRPGrid(N, cs)
        if lengths_first:
            base.edge_length  # noqa: B018 - lengths patched, not computed anew
        g, i0, i1 = base.with_endpoints(s0, s1)
        want = core_grid.endpoint_arrays_reference(
            base.sigma, base.free, base.boundary, base.keys, N, mrp_switch(s0), mrp_switch(s1)
        )
        assert (i0, i1) == (want["i_start"], want["i_goal"])
        for name in ("sigma", "free", "indptr", "indices", "slots", "edge_length"):
            np.testing.assert_array_equal(getattr(g, name), want[name], err_msg=name)
        np.testing.assert_array_equal(
            ProblemGraph.build(N, base.constraints, s0, s1).labels, scipy_component_labels(g)
        )


@pytest.mark.parametrize("N", range(2, 21))
def test_compiled_lattice_equals_lattice_nodes(N: int) -> None:
    keys, sigma = gk.lattice(N)
    want_keys, want_sigma = core_grid.lattice_nodes(N)
    assert keys.dtype == want_keys.dtype and sigma.dtype == want_sigma.dtype
    np.testing.assert_array_equal(keys, want_keys)
    assert sigma.tobytes() == want_sigma.tobytes()  # -0.0 included


def test_tie_key_equals_tie_round() -> None:
    rng = np.random.default_rng(5)
    x = np.concatenate(
        [
            rng.normal(size=20000) * 10.0 ** rng.integers(-12, 12, size=20000),
            [0.0, -0.0, 1.0, 0.5, 2.0**-1074, 1e300, -3.0, np.inf, -np.inf],
            # halfway cases: 32 significant bits with a final 1
            (2.0**31 + 0.5 + rng.integers(0, 2**20, size=1000))
            * 2.0 ** rng.integers(-40, 40, 1000),
        ]
    )
    want = tie_round_array(x)
    got = np.array([gk.tie_key(v) for v in x])
    np.testing.assert_array_equal(got, want)
    assert np.array_equal(np.signbit(got), np.signbit(want))


def _mrp_dist_loop(a: np.ndarray, b: np.ndarray, eps2: float) -> float:
    """``mrp.mrp_dist`` as it was written first: four combinations in a loop."""
    a2 = a[0] * a[0] + a[1] * a[1] + a[2] * a[2]
    b2 = b[0] * b[0] + b[1] * b[1] + b[2] * b[2]
    best = 1e300
    for ia in range(1 + (a2 > eps2)):
        for ib in range(1 + (b2 > eps2)):
            d2 = 0.0
            for c in range(3):
                x = a[c] if ia == 0 else -a[c] / a2
                y = b[c] if ib == 0 else -b[c] / b2
                d2 += (x - y) * (x - y)
            best = min(best, d2) if d2 < best else best
    return float(np.sqrt(best))


def test_pair_kernels_equal_mrp_distance() -> None:
    rng = np.random.default_rng(6)
    n = 4000
    a = rng.normal(size=(n, 3)) * 10.0 ** rng.integers(-9, 3, size=(n, 1))
    b = rng.normal(size=(n, 3)) * 10.0 ** rng.integers(-9, 3, size=(n, 1))
    a[:50] = 0.0
    b[50:100] = 0.0
    b[100:150] *= 1e200
    for eps2 in (1e-16, 1e-8**2):
        got = np.array([mrp_dist(x, y, eps2) for x, y in zip(a, b, strict=True)])
        with np.errstate(over="ignore"):  # 1e200 squared
            want = np.array([_mrp_dist_loop(x, y, eps2) for x, y in zip(a, b, strict=True)])
            np.testing.assert_array_equal(got, want)
            if eps2 == 1e-8**2:
                np.testing.assert_array_equal(got, mrp_distance(a, b))
    g = MRPGrid(9, grid_digest.many_cones())
    np.testing.assert_array_equal(
        gk.link_lengths(g.sigma, g.indptr, g.indices, 1e-16),
        core_grid.edge_lengths(g.sigma, g.indptr, g.indices),
    )
    for s in a[:500]:
        np.testing.assert_array_equal(gk.short_set(s), mrp_switch(s))

"""Digests of the grid graph, the problem graphs and the A* paths (same bits, every build path).

:func:`compute` hashes every array of :class:`attgym.MRPGrid` (keys, sigma, free, boundary,
indptr, indices, slots, edge_length, lookup), the component labels, the nearest free nodes
of a fixed set of attitudes, and, for the first instances of the ``train``, ``test`` and
``hard`` suites, the problem graph (grid with endpoints, start and goal nodes, labels) and
the metric and effort A* paths. Run ``python -m tests.grid_digest`` to print them.
"""

from __future__ import annotations

import hashlib
import warnings
from typing import Any

import numpy as np

from attgym.model.constraints import KeepIn, KeepOut
from attgym.model.mrp_grid import MRPGrid

GRID_ARRAYS = (
    "keys", "sigma", "free", "boundary", "indptr", "indices", "slots", "edge_length", "lookup",
)  # fmt: skip

#: Instances of each suite in the digest.
N_INSTANCES = 50

#: Of those, the first ones also planned by effort A* (slower).
N_EFFORT = 12


def many_cones() -> list[KeepOut | KeepIn]:
    """Eight keep-out cones and two keep-in cones, some nearly blocking."""
    rng = np.random.default_rng(7)
    out: list[KeepOut | KeepIn] = [
        KeepOut(rng.normal(size=3), rng.normal(size=3), float(rng.uniform(8.0, 30.0)))
        for _ in range(8)
    ]
    out.append(KeepIn([(0.0, 0.0, 1.0), (1.0, -1.0, 0.0)], (-0.5, 0.1, 0.8), 95.0))
    out.append(KeepIn((0.0, 1.0, 0.0), (0.2, 0.9, 0.3), 120.0))
    return out


def constraint_sets() -> dict[str, list[Any]]:
    """Named constraint sets of the grid digests."""
    return {
        "none": [],
        "keep_out": [
            KeepOut((1, 0, 0), (0.3, 0.9, -0.2), 20.0),
            KeepOut((0, 1, 0), (-0.6, 0.2, 0.75), 20.0),
            KeepOut((0, 0, 1), (0.5, -0.5, 0.7), 20.0),
        ],
        "keep_in": [KeepIn([(0, 0, 1), (1, -1, 0)], (-0.5, 0.1, 0.8), 75.0)],
        "many": many_cones(),
    }


def grid_cases() -> list[tuple[int, str]]:
    """(N, constraint set) pairs: every N without constraints, a spread with them."""
    cases = [(N, "none") for N in range(2, 21)]
    for name in ("keep_out", "keep_in", "many"):
        cases += [(N, name) for N in (2, 3, 4, 5, 6, 7, 8, 9, 11, 14, 17, 20)]
    return cases


def probe_attitudes(N: int) -> np.ndarray:
    """Attitudes for :meth:`MRPGrid.nearest_free`: random, on nodes, halfway, shadows."""
    rng = np.random.default_rng(1000 + N)
    pts = [rng.uniform(-1.0, 1.0, size=(40, 3))]
    h = 1.0 / (N - 1)
    pts.append(rng.integers(-(N - 1), N, size=(20, 3)) * h)  # lattice points (some outside)
    pts.append((rng.integers(-(N - 1), N, size=(20, 3)) + 0.5) * h)  # midpoints: ties
    pts.append(np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 0, 0], [0.5 * h, 0, 0], [0, 1, 0]]))
    pts.append(rng.normal(size=(10, 3)) * 3.0)  # outside the unit ball: switched first
    return np.concatenate(pts)


class Hasher:
    """Per-name sha256 over a sequence of arrays (dtype, shape and bytes)."""

    def __init__(self) -> None:
        self.h: dict[str, Any] = {}

    def add(self, name: str, value: Any) -> None:
        a = np.ascontiguousarray(np.asarray(value))
        h = self.h.setdefault(name, hashlib.sha256())
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())

    def add_grid(self, prefix: str, grid: MRPGrid) -> None:
        for name in GRID_ARRAYS:
            self.add(f"{prefix}/{name}", getattr(grid, name))

    def digests(self) -> dict[str, str]:
        return {k: v.hexdigest()[:20] for k, v in sorted(self.h.items())}


def grid_digests() -> dict[str, str]:
    """Digests of the grids of :func:`grid_cases`, their labels and nearest free nodes."""
    from attgym.model.problem import component_labels

    sets = constraint_sets()
    hs = Hasher()
    for N, name in grid_cases():
        g = MRPGrid(N, sets[name])
        p = f"grid/{name}"
        hs.add_grid(p, g)
        hs.add(f"{p}/labels", component_labels(g))
        if g.free.any():
            hs.add(f"{p}/nearest", [g.nearest_free(s) for s in probe_attitudes(N)])
    # endpoints on boundary nodes: their antipodal twins leave the graph
    for N in (2, 3, 5, 8):
        g = MRPGrid(N)
        for s0, s1 in (((0.0, 0.0, 0.0), (1.0, 0.0, 0.0)), ((0.0, -1.0, 0.0), (0.0, 0.0, 1.0))):
            g2, i0, i1 = g.with_endpoints(s0, s1)
            hs.add_grid("twins", g2)
            hs.add("twins/labels", component_labels(g2))
            hs.add("twins/ends", [i0, i1])
    return hs.digests()


def suite_digests(n: int = N_INSTANCES, n_effort: int = N_EFFORT) -> dict[str, str]:
    """Digests of the problem graphs and A* paths of the first ``n`` suite instances."""
    from attgym.model.problem import ProblemGraph
    from attgym.planning import plan
    from attgym.scenarios import get_suite

    hs = Hasher()
    for suite in ("train", "test", "hard"):
        s = get_suite(suite)
        for i in range(n):
            sc = s[i]
            pg = ProblemGraph.build(sc.N, sc.constraints, sc.sigma_start, sc.sigma_goal)
            hs.add_grid(suite, pg.grid)
            hs.add(f"{suite}/labels", pg.labels)
            hs.add(f"{suite}/ends", [pg.i_start, pg.i_goal])
            methods = ("metric", "effort") if i < n_effort else ("metric",)
            for method in methods:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    try:
                        path = plan(sc, method=method, cost="C1").node_path
                    except Exception as exc:
                        path = np.frombuffer(type(exc).__name__.encode(), dtype=np.uint8)
                hs.add(f"{suite}/path_{method}", path)
    return hs.digests()


def compute() -> dict[str, str]:
    """All digests."""
    return {**grid_digests(), **suite_digests()}


if __name__ == "__main__":
    import json
    import sys

    d = compute()
    json.dump(d, sys.stdout, indent=1)
    print()

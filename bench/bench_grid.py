"""Time the grid graph and the problem graph: compiled build against the NumPy build.

Run ``python bench/bench_grid.py [--repeats 21] [--instances 40] [--json out.json]`` from
the repository root with attgym importable (installed, or ``PYTHONPATH=.``).

Two builds of the same arrays, timed interleaved in one run (old, new, old, new, ...),
medians of ``repeats`` after one warm-up:

* **numpy**: the NumPy reference build, as attgym built grids before the compiled
  kernels: ``is_compliant`` on the node attitudes, ``slot_table`` + ``links_csr``,
  ``edge_lengths``, scipy's ``connected_components``; for the endpoints
  ``mrp_switch``, ``require_compliant``, ``nearest_free_reference`` over all free nodes,
  the twin test and the patched link lengths with ``mrp_distance``. It checks that both
  builds give the same arrays.
* **compiled**: ``attgym.model.problem.base_grid`` and ``ProblemGraph.build`` (caches cleared
  before each run).

Rows, for N = 5..9 and 20 with three 20 deg keep-out cones:

* *build*: the grid of ``(N, constraints)``: free flags, links, link lengths and
  component labels (``base_grid``), the per-N topology excluded (built once per N and
  cached by both builds: nodes, boundary completion, key lookup; for the compiled build
  also the node DCMs and the links of the all-free grid with their lengths);
* *cold*: the same with the per-N topology built too (the first grid of an N in a process).

Then ``ProblemGraph.build`` (grid, exact endpoints, labels; the environment's set-up,
link lengths left to their first use) and the same with the link lengths (what metric A*
uses) on the first ``instances`` instances of the ``train`` suite (N = 5..7), medians
per instance. Times in ms and in us per grid node.
"""

from __future__ import annotations

import argparse
import functools
import json
import platform
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph

if str(Path(__file__).resolve().parents[1]) not in sys.path:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _timing import interleaved, median, median_ratio, timed  # bench/ is on sys.path

from attgym.core import grid as core_grid
from attgym.core.mrp import mrp_distance, mrp_switch
from attgym.model import mrp_grid as grid_module
from attgym.model import problem
from attgym.model.constraints import KeepOut, is_compliant, require_compliant
from attgym.scenarios import get_suite

CONSTRAINTS = (
    KeepOut((1.0, 0.0, 0.0), (0.3, 0.9, -0.2), 20.0),
    KeepOut((0.0, 1.0, 0.0), (-0.6, 0.2, 0.75), 20.0),
    KeepOut((0.0, 0.0, 1.0), (0.5, -0.5, 0.7), 20.0),
)

Arrays = dict[str, Any]

# ------------------------------------------------------------------------------ NumPy build
_NUMPY_TOPOLOGY: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}


def numpy_topology(N: int, cached: bool = True) -> tuple[np.ndarray, ...]:
    """Keys, sigma, boundary flags and key lookup (NumPy; cached per N like attgym's)."""
    if cached and N in _NUMPY_TOPOLOGY:
        return _NUMPY_TOPOLOGY[N]
    keys, sigma = core_grid.lattice_nodes(N)
    out = (keys, sigma, core_grid.boundary_mask(sigma), core_grid.key_lookup(keys, N))
    _NUMPY_TOPOLOGY[N] = out
    return out


def _labels(indptr: np.ndarray, indices: np.ndarray) -> np.ndarray:
    k = len(indptr) - 1
    graph = scipy.sparse.csr_matrix((np.ones(indices.size), indices, indptr), shape=(k, k))
    return np.asarray(scipy.sparse.csgraph.connected_components(graph, directed=False)[1])


def numpy_base_grid(N: int, constraints: tuple[Any, ...], cached: bool = True) -> Arrays:
    """The grid of ``(N, constraints)`` with link lengths and labels, by the NumPy build."""
    keys, sigma, boundary, _ = numpy_topology(N, cached)
    free = is_compliant(constraints, sigma)
    indptr, indices, slots = core_grid.links_csr(core_grid.slot_table(keys, free, boundary, N))
    return {
        "keys": keys,
        "sigma": sigma,
        "free": free,
        "boundary": boundary,
        "indptr": indptr,
        "indices": indices,
        "slots": slots,
        "edge_length": core_grid.edge_lengths(sigma, indptr, indices),
        "labels": _labels(indptr, indices),
    }


def numpy_problem_graph(
    N: int, constraints: tuple[Any, ...], s_start: Any, s_goal: Any, lengths: bool
) -> Arrays:
    """``ProblemGraph.build`` by the NumPy build (link lengths computed and patched)."""
    g = numpy_base_grid(N, constraints)
    s0, s1 = mrp_switch(np.asarray(s_start, float)), mrp_switch(np.asarray(s_goal, float))
    require_compliant(constraints, s0, "start attitude")
    require_compliant(constraints, s1, "goal attitude")
    float(mrp_distance(s0, s1))
    i0 = core_grid.nearest_free_reference(g["sigma"], g["free"], s0)
    i1 = core_grid.nearest_free_reference(g["sigma"], g["free"], s1)
    sigma = g["sigma"].copy()
    sigma[i0], sigma[i1] = s0, s1
    near = (mrp_distance(sigma, s0) < 1e-12) | (mrp_distance(sigma, s1) < 1e-12)
    twins = np.flatnonzero(g["free"] & near)
    twins = twins[(twins != i0) & (twins != i1)]
    out = dict(g, sigma=sigma, i_start=i0, i_goal=i1)
    if twins.size:
        free = g["free"].copy()
        free[twins] = False
        indptr, indices, slots = core_grid.links_csr(
            core_grid.slot_table(g["keys"], free, g["boundary"], N)
        )
        out.update(free=free, indptr=indptr, indices=indices, slots=slots)
        out["labels"] = _labels(indptr, indices)
        if lengths:
            out["edge_length"] = core_grid.edge_lengths(sigma, indptr, indices)
        return out
    src = core_grid.edge_sources(g["indptr"])
    touched = np.flatnonzero(
        (src == i0) | (src == i1) | (g["indices"] == i0) | (g["indices"] == i1)
    )
    length = g["edge_length"].copy()
    length[touched] = mrp_distance(sigma[src[touched]], sigma[g["indices"][touched]])
    out["edge_length"] = length
    return out


# ------------------------------------------------------------------------------ compiled build
def compiled_base_grid(N: int, constraints: tuple[Any, ...]) -> Arrays:
    """``attgym.model.problem.base_grid`` (caches cleared first)."""
    problem.clear_caches()
    g, labels = problem.base_grid(N, constraints)
    return {**{k: getattr(g, k) for k in core_grid_arrays()}, "labels": labels}


def compiled_cold(N: int, constraints: tuple[Any, ...]) -> Arrays:
    """:func:`compiled_base_grid` with the per-N topology and its link lengths rebuilt."""
    grid_module._topology.cache_clear()
    grid_module._lengths_all_free.cache_clear()
    return compiled_base_grid(N, constraints)


def compiled_problem_graph(
    N: int, constraints: tuple[Any, ...], s_start: Any, s_goal: Any, lengths: bool
) -> Arrays:
    """``ProblemGraph.build`` (caches cleared first), with the link lengths if asked."""
    problem.clear_caches()
    pg = problem.ProblemGraph.build(N, constraints, s_start, s_goal)
    if lengths:
        pg.grid.edge_length  # noqa: B018
    out = {k: getattr(pg.grid, k) for k in core_grid_arrays() if lengths or k != "edge_length"}
    return {**out, "labels": pg.labels, "i_start": pg.i_start, "i_goal": pg.i_goal}


def core_grid_arrays() -> tuple[str, ...]:
    return ("keys", "sigma", "free", "boundary", "indptr", "indices", "slots", "edge_length")


# ------------------------------------------------------------------------------ timing
def _same(a: Arrays, b: Arrays) -> bool:
    return all(np.array_equal(a[k], b[k]) for k in b)


def old_and_new(
    old: Callable[[], Arrays], new: Callable[[], Arrays], repeats: int
) -> tuple[float, float]:
    """Median wall times (s) of ``old`` and ``new``, run alternately; checks equal arrays."""
    if not _same(old(), new()):
        raise AssertionError("the NumPy and the compiled build differ")
    t = interleaved({"old": lambda _: timed(old)[0], "new": lambda _: timed(new)[0]}, repeats)
    return median(t["old"]), median(t["new"])


def _row(label: str, K: int, t_old: float, t_new: float) -> dict[str, Any]:
    return {
        "row": label,
        "nodes": K,
        "numpy_ms": 1e3 * t_old,
        "compiled_ms": 1e3 * t_new,
        "numpy_us_per_node": 1e6 * t_old / K,
        "compiled_us_per_node": 1e6 * t_new / K,
        "ratio_numpy_over_compiled": t_old / t_new,
    }


def bench_grid(repeats: int, Ns: tuple[int, ...] = (5, 6, 7, 8, 9, 20)) -> list[dict[str, Any]]:
    """Rows *build* and *cold* for each N."""
    rows = []
    for N in Ns:
        K = len(grid_module.MRPGrid(N))
        rows.append(
            _row(
                f"build N={N}",
                K,
                *old_and_new(
                    lambda N=N: numpy_base_grid(N, CONSTRAINTS),
                    lambda N=N: compiled_base_grid(N, CONSTRAINTS),
                    repeats,
                ),
            )
        )
        rows.append(
            _row(
                f"cold N={N}",
                K,
                *old_and_new(
                    lambda N=N: numpy_base_grid(N, CONSTRAINTS, cached=False),
                    lambda N=N: compiled_cold(N, CONSTRAINTS),
                    repeats,
                ),
            )
        )
    return rows


def bench_problem_graphs(repeats: int, instances: int) -> list[dict[str, Any]]:
    """Rows of ``ProblemGraph.build`` without and with link lengths: medians per instance."""
    suite = get_suite("train")
    scs = [suite[i] for i in range(instances)]
    rows = []
    for lengths in (False, True):
        args = [(sc.N, sc.constraints, sc.sigma_start, sc.sigma_goal, lengths) for sc in scs]
        per = [
            old_and_new(
                functools.partial(numpy_problem_graph, *a),
                functools.partial(compiled_problem_graph, *a),
                repeats,
            )
            for a in args
        ]
        nodes = [len(grid_module.MRPGrid(sc.N)) for sc in scs]
        t_old, t_new = [p[0] for p in per], [p[1] for p in per]
        row = _row(
            "ProblemGraph.build" + (" + lengths" if lengths else ""),
            int(median(nodes)),
            median(t_old),
            median(t_new),
        )
        row["numpy_us_per_node"] = 1e6 * median_ratio(t_old, nodes)
        row["compiled_us_per_node"] = 1e6 * median_ratio(t_new, nodes)
        row["ratio_numpy_over_compiled"] = median_ratio(t_old, t_new)
        rows.append(row)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=21)
    ap.add_argument("--instances", type=int, default=40, help="train instances (problem graph)")
    ap.add_argument("--json", type=str, default=None, help="also write the rows to this file")
    args = ap.parse_args()
    rows = bench_grid(args.repeats) + bench_problem_graphs(args.repeats, args.instances)
    print(
        f"grid and problem graph builds, 3 keep-out cones (train instances: their own), "
        f"medians of {args.repeats} interleaved runs after 1 warm-up"
    )
    machine = platform.processor() or platform.machine()
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}, {machine}")
    print(
        f"{'':28s} {'nodes':>6s} {'numpy ms':>9s} {'compiled ms':>11s} "
        f"{'numpy us/node':>13s} {'compiled us/node':>16s} {'ratio':>6s}"
    )
    for r in rows:
        print(
            f"{r['row']:28s} {r['nodes']:>6d} {r['numpy_ms']:>9.3f} {r['compiled_ms']:>11.3f} "
            f"{r['numpy_us_per_node']:>13.3f} {r['compiled_us_per_node']:>16.3f} "
            f"{r['ratio_numpy_over_compiled']:>6.1f}"
        )
    print(
        "(build: free flags, links, lengths, labels with the per-N topology cached; cold: "
        "topology built too; ProblemGraph.build: medians over train instances, nodes the "
        "median grid size)"
    )
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"repeats": args.repeats, "rows": rows}, f, indent=2)


if __name__ == "__main__":
    main()

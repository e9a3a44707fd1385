"""Time the construction of :class:`attgym.MRPGrid` (docs/design.md §3).

Run ``python bench/bench_grid.py [--repeats 7] [--json out.json]`` from the repository root
with attgym importable (installed, or ``PYTHONPATH=.``). For N = 5..9 and N = 20 it builds
the grid with three 20 deg keep-out cones (nodes, boundary completion, free flags, links,
edge lengths) and prints the median wall time of ``repeats`` builds after one warm-up
build, plus the same for ``with_endpoints``.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from collections.abc import Callable
from functools import partial

import numpy as np

from attgym.constraints import KeepOut
from attgym.grid import MRPGrid

CONSTRAINTS = (
    KeepOut((1.0, 0.0, 0.0), (0.3, 0.9, -0.2), 20.0),
    KeepOut((0.0, 1.0, 0.0), (-0.6, 0.2, 0.75), 20.0),
    KeepOut((0.0, 0.0, 1.0), (0.5, -0.5, 0.7), 20.0),
)


def _median_s(fn: Callable[[], object], repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def bench_grid(repeats: int = 7, Ns: tuple[int, ...] = (5, 6, 7, 8, 9, 20)) -> list[dict]:
    """Median build times, one row per N."""
    rows = []
    for N in Ns:
        grid = MRPGrid(N, CONSTRAINTS)
        free = np.flatnonzero(grid.free)
        s0, s1 = grid.sigma[free[1]] * 0.99, grid.sigma[free[-2]] * 0.99
        rows.append(
            {
                "N": N,
                "nodes": len(grid),
                "free": int(grid.free.sum()),
                "edges": grid.n_links // 2,
                "build_ms": 1e3 * _median_s(partial(MRPGrid, N, CONSTRAINTS), repeats),
                "with_endpoints_ms": 1e3 * _median_s(partial(grid.with_endpoints, s0, s1), repeats),
            }
        )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--json", type=str, default=None, help="also write the rows to this file")
    args = ap.parse_args()
    rows = bench_grid(args.repeats)
    print(f"MRPGrid build, 3 keep-out cones, median of {args.repeats} (after 1 warm-up)")
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}, {platform.processor()}")
    print(f"{'N':>3} {'nodes':>6} {'free':>6} {'edges':>7} {'build ms':>9} {'endpoints ms':>13}")
    for r in rows:
        print(
            f"{r['N']:>3} {r['nodes']:>6} {r['free']:>6} {r['edges']:>7} "
            f"{r['build_ms']:>9.2f} {r['with_endpoints_ms']:>13.2f}"
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"repeats": args.repeats, "rows": rows}, f, indent=2)


if __name__ == "__main__":
    main()

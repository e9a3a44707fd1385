"""Planner benchmark: metric A* and effort A* timings, expansions, and effort-vs-metric quality.

Run: ``.venv/bin/python bench/bench_planner.py [--repeats 7] [--instances 40]``.

Prints medians over ``--repeats`` runs (after one warm-up run that also loads the numba
kernels) of:

* metric A* at N = 9 on the paper's constraints: search only, ``plan()`` with the grid
  cached, and ``plan()`` with the grid built (target: search < 50 ms);
* metric A* on paper case (a) at N = 20, ``plan()`` with the grid built (target: a
  quarter of 150 ms);
* effort A* under C0 and C1 on paper case (a), N = 7 (target for C1: < 2 s; Basilisk's
  C++ planner takes 4.5-43 ms), and the other paper cases for reference;
* over a seeded set of random instances (N = 5), the share where effort A* is NOT
  cheaper than metric A* under effort A*'s own cost.
"""

from __future__ import annotations

import argparse
import functools
import platform
import sys
import time
import warnings
from pathlib import Path
from typing import Any

if str(Path(__file__).resolve().parents[1]) not in sys.path:  # the tests' instance generator
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _timing import median, median_time  # bench/ is on sys.path

from attgym.constants import COST_NAMES
from attgym.planning import ConstraintViolationWarning, PlanningError, clear_grid_cache, plan
from attgym.scenarios.paper import paper_case
from tests.test_planning import random_instance


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--instances", type=int, default=40)
    args = ap.parse_args()
    R = max(5, args.repeats)
    warnings.simplefilter("ignore", ConstraintViolationWarning)
    print(
        f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}"
    )
    print(f"medians over {R} repeats\n")

    # -- metric A* at N = 9 ----------------------------------------------------------------------
    sc9 = paper_case("a").replace(N=9)
    t_warm, p9 = median_time(lambda: plan(sc9), R)
    search = [plan(sc9).timings["search_s"] for _ in range(R)]

    def cold() -> Any:
        clear_grid_cache()
        return plan(sc9)

    t_cold, pc = median_time(cold, R)
    print("metric A*, paper constraints, N = 9")
    s_ms = 1e3 * median(search)
    print(f"  search only                       {s_ms:8.2f} ms  (target < 50)")
    print(f"  plan(), grid cached (+ evaluation) {1e3 * t_warm:8.2f} ms")
    g_ms = 1e3 * pc.timings["grid_s"]
    print(f"  plan(), grid built  (+ evaluation) {1e3 * t_cold:8.2f} ms  (grid {g_ms:.1f} ms)")
    k = len(p9.waypoints)
    print(f"  expansions {p9.expansions}, waypoints {k}, length {p9.path_length:.4f}\n")

    # -- metric A* at N = 20, grid built ---------------------------------------------------------
    sc20 = paper_case("a").replace(N=20)

    def cold20() -> Any:
        clear_grid_cache()
        return plan(sc20)

    t20_s, p20 = median_time(cold20, R)
    ms20 = 1e3 * t20_s
    t20 = {k: 1e3 * v for k, v in p20.timings.items()}
    print("metric A*, paper case (a), N = 20, plan() with the grid built")
    print(
        f"  {ms20:8.2f} ms  (target <= 37.5 ms, a quarter of 150 ms); grid {t20['grid_s']:.1f}, "
        f"search {t20['search_s']:.1f}, evaluation {t20['evaluation_s']:.1f} ms; "
        f"{p20.expansions} expansions\n"
    )

    # -- effort A* on the paper cases --------------------------------------------------------------
    print("effort A*, paper cases, N = 7 (plan(): search + final evaluation, grid cached)")
    print(f"  {'case':4s} {'cost':4s} {'plan [ms]':>10s} {'search [ms]':>12s} {'expansions':>10s} "
          f"{'evaluations':>11s} {'cost value':>12s}")  # fmt: skip
    for case in ("a", "b", "c", "d"):
        sc = paper_case(case)
        for cost in COST_NAMES:
            t, p = median_time(functools.partial(plan, sc, method="effort", cost=cost), R)
            s_ms = 1e3 * median(
                plan(sc, method="effort", cost=cost).timings["search_s"] for _ in range(R)
            )
            tgt = "  (target < 2000)" if (case, cost) == ("a", "C1") else ""
            print(f"  ({case})  {cost:4s} {1e3 * t:10.2f} {s_ms:12.2f} {p.expansions:10d} "
                  f"{p.evaluations:11d} {p.costs[cost]:12.2f}{tgt}")  # fmt: skip
    print()

    # -- effort vs metric on random instances ----------------------------------------------------
    n = 0
    worse = {"C0": 0, "C1": 0, "C2": 0}
    ratio: dict[str, list[float]] = {"C0": [], "C1": [], "C2": []}
    seed = 0
    t0 = time.perf_counter()
    while n < args.instances and seed < 20 * args.instances:
        sc_r = random_instance(seed)
        seed += 1
        if sc_r is None:
            continue
        try:
            pm = plan(sc_r)
            pe = {c: plan(sc_r, method="effort", cost=c) for c in worse}
        except (PlanningError, ValueError):
            continue
        n += 1
        for c, p in pe.items():
            worse[c] += p.costs[c] >= pm.costs[c]
            ratio[c].append(p.costs[c] / pm.costs[c])
    dt = time.perf_counter() - t0
    print(f"effort A* vs metric A* on {n} seeded random instances (N = 5), {dt:.1f} s")
    for c in worse:
        print(f"  {c}: effort NOT cheaper on {worse[c]}/{n} = {100 * worse[c] / max(n, 1):.0f} %;"
              f" median cost ratio effort/metric {median(ratio[c]):.3f}")  # fmt: skip


if __name__ == "__main__":
    main()

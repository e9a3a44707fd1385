"""The cost of feasibility: feasible effort A* against the paper's waypoint-only rule.

Run: ``.venv/bin/python bench/bench_feasibility.py [--suite test --limit 300] [--suite hard]
[--suite paper]``.

For each suite, effort A* with C1 plans every instance twice, side by side in one
process (:func:`attgym.benchmark.runner.run_side_by_side`, ABBA order): with
``feasibility="continuous"`` (the default, docs/design.md §6.5) and with
``feasibility="waypoints"`` (the paper's). It prints, from that one run:

* the share of waypoint-only paths whose continuous curve violates a constraint, and
  their worst margin;
* the share of instances where feasible A* finds a feasible trajectory;
* the C1 ratio feasible / waypoint-only over the instances both solved (median, p90,
  worst), where waypoint-only includes its violating paths;
* the planning-time ratio t(feasible) / t(waypoint-only): the median of the per-instance
  ratios (target: at most 3 on ``test``), and the ratio of the medians.
"""

from __future__ import annotations

import argparse

import numpy as np
from _timing import median, ratio_of_medians  # bench/ is on sys.path

from attgym.benchmark.metrics import feasible_success
from attgym.benchmark.runner import run_side_by_side
from attgym.policies import AStarPolicy
from attgym.scenarios import get_suite


def one_suite(name: str, limit: int | None) -> dict[str, float]:
    """Run both planners on a suite and return the table row."""
    suite = get_suite(name)
    n = len(suite) if limit is None else min(limit, len(suite))
    feas = AStarPolicy("effort", "C1")
    wp = AStarPolicy("effort", "C1", feasibility="waypoints")
    rf, rw = run_side_by_side([feas, wp], suite, progress=False, indices=range(n))
    ratios, t_ratio, tf, tw = [], [], [], []
    violating, margins, solved = 0, [], 0
    for a, b in zip(rf.results, rw.results, strict=True):
        tf.append(a.wall_time_s)
        tw.append(b.wall_time_s)
        t_ratio.append(a.wall_time_s / b.wall_time_s if b.wall_time_s > 0 else 1.0)
        if b.success and not feasible_success(b):
            violating += 1
            margins.append(b.min_margin_deg)
        if feasible_success(a):
            solved += 1
            if b.success:
                ratios.append(a.costs["C1"] / b.costs["C1"])
    r = np.array(ratios)
    return {
        "n": n,
        "waypoint_violating": violating / n,
        "waypoint_worst_margin_deg": min(margins) if margins else float("nan"),
        "feasible_solved": solved / n,
        "c1_ratio_median": median(ratios),
        "c1_ratio_p90": float(np.percentile(r, 90)),
        "c1_ratio_worst": float(r.max()),
        "time_ratio_median": median(t_ratio),
        "time_ratio_of_medians": ratio_of_medians(tf, tw),
        "t_feasible_median_ms": 1e3 * median(tf),
        "t_waypoints_median_ms": 1e3 * median(tw),
    }


def main() -> None:
    """Command line."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--suite", action="append", default=None)
    ap.add_argument("--limit", type=int, default=None, help="first N instances of each suite")
    args = ap.parse_args()
    print(
        "| suite | n | waypoint-only violating (worst margin) | feasible found | "
        "C1 ratio median | p90 | worst | time ratio (median per instance) | "
        "ratio of medians | median t feasible / waypoints |"
    )
    print("|---|---:|---|---:|---:|---:|---:|---:|---:|---|")
    for name in args.suite or ["test", "hard", "paper"]:
        row = one_suite(name, args.limit)
        print(
            f"| {name} | {row['n']} | {100 * row['waypoint_violating']:.1f}% "
            f"({row['waypoint_worst_margin_deg']:.1f} deg) | "
            f"{100 * row['feasible_solved']:.1f}% | {row['c1_ratio_median']:.3f} | "
            f"{row['c1_ratio_p90']:.3f} | {row['c1_ratio_worst']:.3f} | "
            f"{row['time_ratio_median']:.2f}x | {row['time_ratio_of_medians']:.2f}x | "
            f"{row['t_feasible_median_ms']:.1f} / {row['t_waypoints_median_ms']:.1f} ms |",
            flush=True,
        )


if __name__ == "__main__":
    main()

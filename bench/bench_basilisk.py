"""Time Basilisk's constrainedAttitudeManeuver planner (metric and effort A*).

Run ``python bench/bench_basilisk.py [--repeats 5] [--json out.json]`` from the repository
root with attgym importable (installed, or ``PYTHONPATH=.``). The figure timed is
the wall time of the module's ``Reset()`` alone (grid + search + spline + C0 cost), median of
``repeats`` fresh runs. :func:`bench_basilisk` returns the rows so that other benchmarks
(e.g. a ratio against attgym's planner) can reuse them.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.metadata
import json
import platform
import sys
from dataclasses import dataclass

import numpy as np
from _timing import median  # bench/ is on sys.path

from attgym.interop.basilisk import BasiliskProblem, run_basilisk, unit_test_problem

#: Paper's hub inertia (kg m^2).
I_PAPER = ((1700.0, 0.0, 0.0), (0.0, 1700.0, 0.0), (0.0, 0.0, 1800.0))


def paper_like_problem(
    *, effort: bool = False, spinning: bool = False, N: int = 7
) -> BasiliskProblem:
    """Paper-like slew: the paper's inertia, a star tracker on b_x with a 20 deg keep-out cone.

    A 120 deg slew about n_z from sigma = 0 to sigma = (0, 0, tan 30 deg), at 0.03 rad/s on
    average, ending at rest. The keep-out body lies in the n_x-n_y plane at 4 atan(1/3) =
    73.7 deg from n_x, where the star tracker points at the grid node (0, 0, 1/3) for N = 7,
    so the eigenaxis path is blocked on the grid and A* has to detour. Basilisk takes one
    keep-out direction only (the paper has two bodies).

    Parameters
    ----------
    effort : bool
        Effort A* (C0) instead of metric A*.
    spinning : bool
        Start at omega = (0, 0, 0.03) rad/s (the paper's cases a-c) instead of at rest.
    N : int
        Grid size.

    Returns
    -------
    BasiliskProblem
    """
    a = 4.0 * np.arctan(1.0 / 3.0)
    return BasiliskProblem(
        N=N,
        I_B=I_PAPER,
        sigma_BN_start=(0.0, 0.0, 0.0),
        omega_BN_B_start=(0.0, 0.0, 0.03) if spinning else (0.0, 0.0, 0.0),
        sigma_BN_goal=(0.0, 0.0, float(np.tan(np.pi / 6.0))),
        omega_BN_B_goal=(0.0, 0.0, 0.0),
        omega_avg=0.03,
        keep_out_dir_N=(float(np.cos(a)), float(np.sin(a)), 0.0),
        keep_out_boresights_B=((1.0, 0.0, 0.0),),
        keep_out_half_angles_rad=(float(np.deg2rad(20.0)),),
        effort=effort,
    )


def bench_cases() -> dict[str, BasiliskProblem]:
    """Name -> problem for every benchmarked case."""
    cases: dict[str, BasiliskProblem] = {}
    for effort in (False, True):
        method = "effort" if effort else "metric"
        cases[f"unit_test N=5 {method}"] = unit_test_problem(5, effort=effort)
        cases[f"paper_like N=7 rest {method}"] = paper_like_problem(effort=effort)
        cases[f"paper_like N=7 spin {method}"] = paper_like_problem(effort=effort, spinning=True)
    return cases


@dataclass(frozen=True)
class BenchRow:
    """Timing figures of one case."""

    name: str
    N: int
    method: str
    median_s: float
    times_s: tuple[float, ...]
    reached_goal: bool
    waypoints: int
    path_cost: float
    nodes: int


def time_basilisk(name: str, problem: BasiliskProblem, repeats: int = 5) -> BenchRow:
    """Run one problem ``repeats`` times (fresh module each) and collect the figures."""
    results = [run_basilisk(problem) for _ in range(repeats)]
    first = results[0]
    return BenchRow(
        name=name,
        N=problem.N,
        method="effort" if problem.effort else "metric",
        median_s=median(r.wall_time_s for r in results),
        times_s=tuple(r.wall_time_s for r in results),
        reached_goal=first.reached_goal,
        waypoints=int(first.path.shape[0]),
        path_cost=first.path_cost,
        nodes=first.node_count,
    )


def bench_basilisk(repeats: int = 5) -> list[BenchRow]:
    """Time every case of :func:`bench_cases`; return one row per case."""
    run_basilisk(unit_test_problem(5))  # warm-up: imports and first-call costs
    return [time_basilisk(name, prob, repeats) for name, prob in bench_cases().items()]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", help="also write the rows to this JSON file")
    args = parser.parse_args(argv)
    rows = bench_basilisk(args.repeats)
    bsk_version = importlib.metadata.version("bsk")
    print(f"Basilisk (bsk) {bsk_version}, Python {platform.python_version()}, {platform.machine()}")
    print(
        f"{'case':32s} {'median ms':>10s} {'goal':>5s} {'wpts':>5s} {'C0 cost':>12s} {'nodes':>6s}"
    )
    for r in rows:
        print(
            f"{r.name:32s} {r.median_s * 1e3:10.2f} {'yes' if r.reached_goal else 'NO':>5s} "
            f"{r.waypoints:5d} {r.path_cost:12.6g} {r.nodes:6d}"
        )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump([dataclasses.asdict(r) for r in rows], fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Hot-path benchmark: one full evaluation (fit + C0, C1, C2) of a 10-waypoint path.

Target: at most 100 us median on one core with the RK4 wheel integration at the
default 100 samples, and no unbounded allocation when ``evaluate_path`` runs in a loop.

Run: ``python bench/bench_core.py`` (pins itself to one core where the OS allows).
"""

from __future__ import annotations

import argparse
import gc
import os
import tracemalloc

import numpy as np
from _timing import per_call  # bench/ is on sys.path

from attgym import CostModel, Scenario, Spacecraft, evaluate_path


def path10() -> np.ndarray:
    """A grid-like 10-waypoint path (N = 7 steps)."""
    rng = np.random.default_rng(0)
    pts = [np.array([0.1, 0.2, 0.0])]
    while len(pts) < 10:
        d = rng.integers(-1, 2, size=3)
        nxt = pts[-1] + d / 6.0
        if d.any() and np.linalg.norm(nxt) < 0.95:
            pts.append(nxt)
    return np.array(pts)


def scenario_for(craft: Spacecraft, wp: np.ndarray, method: str = "exact") -> Scenario:
    """The benchmark's scenario for a path: spinning hub, wheels at -100..100 rad/s."""
    return Scenario(
        spacecraft=craft,
        sigma_BN_start=tuple(wp[0]),
        sigma_BN_goal=tuple(wp[-1]),
        omega_BN_B_start=(0.0, 0.0, 0.03),
        Omega_start=tuple(np.linspace(-100, 100, craft.M)),
        wheel_method=method,  # type: ignore[arg-type]
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--n", type=int, default=3000)
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    wp = np.ascontiguousarray(path10())
    print(f"10-waypoint path, samples = 100, median of {args.repeats} x {args.n} calls, one core")
    print(f"{'wheels':>6} {'method':>6} {'what':<28} {'us/call':>9}")
    for craft in (Spacecraft.three_wheel(), Spacecraft.four_wheel()):
        for method in ("rk4", "exact"):
            s = scenario_for(craft, wp, method)
            cm = CostModel(s)
            full = 1e6 * per_call(lambda cm=cm: cm.parts(wp), args.n, args.repeats)
            print(f"{craft.M:>6} {method:>6} {'fit + C0, C1, C2 (compiled)':<28} {full:9.1f}")
            if method == "exact" and craft.M == 3:
                c0 = CostModel(s, alone="C0")
                t0 = 1e6 * per_call(lambda c0=c0: c0.parts(wp), args.n, args.repeats)
                print(f"{craft.M:>6} {method:>6} {'fit + C0 only (compiled)':<28} {t0:9.1f}")
                ref = 1e6 * per_call(lambda s=s: evaluate_path(s, wp), 50, args.repeats)
                print(f"{craft.M:>6} {method:>6} {'evaluate_path (scipy ref.)':<28} {ref:9.1f}")
                print(f"{'':>6} {'':>6} {'ratio reference / compiled':<28} {ref / full:9.1f}")
    # memory: the loop must not grow
    s = Scenario(sigma_BN_start=tuple(wp[0]), sigma_BN_goal=tuple(wp[-1]))
    cm = CostModel(s)
    for label, fn, n in (
        ("evaluate_path", lambda: evaluate_path(s, wp), 200),
        ("CostModel.parts", lambda: cm.parts(wp), 20000),
    ):
        for _ in range(20):
            fn()
        growth = []
        for calls in (n, 5 * n):  # bounded: the growth does not scale with the calls
            gc.collect()
            tracemalloc.start()
            fn()
            base = tracemalloc.get_traced_memory()[0]
            for _ in range(calls):
                fn()
            gc.collect()
            growth.append((tracemalloc.get_traced_memory()[0] - base) / 1024)
            tracemalloc.stop()
        print(
            f"memory: {label}: traced heap grew by {growth[0]:.1f} KiB after {n} calls, "
            f"{growth[1]:.1f} KiB after {5 * n}"
        )


if __name__ == "__main__":
    main()

"""A* references on Ray against the local runners, and the figures of docs/scaling.md.

Part 1, in one run, interleaved (the order rotates each round), medians over
``--repeats`` rounds: effort A* (C1) over ``--n`` instances of the ``test`` suite with

* the single-worker local run (``run_astar(workers=1)``, in this process),
* the local process pool with 2 workers (``run_astar(workers=2)``),
* Ray with 2 workers (a local Ray of 2 CPUs, started once; ``run_astar(ray=...)``),

and the ratios single / Ray (target >= 1.6) and Ray / pool (target <= 1.15). Every round
uses a suite one instance larger than the last (``n``, ``n + 1``, ...), so no runner
finds the instances already drawn in a cache: each one draws them (about 6 ms each) and
plans them, as a first run of a suite does. Each run writes its resumable partial file
(``out=``, in a temporary folder) like ``baselines.run_references``. The results of the
three are checked equal, instance for instance (all fields but ``wall_time_s``).

Part 2 (``--scaling``, also on by default): the driver-side costs that bound a sweep on
many nodes: Ray tasks per second through the runner's task loop (empty tasks, batch 1
and 8), the driver's cost per result (decode + JSON line + write + fsync, and without
fsync), and the bytes per partial-file line.

Usage: ``python bench/bench_ray.py [--n 1000] [--repeats 3] [--no-scaling]``
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")  # a loopback-only Ray

from _timing import interleaved, median, timed

from attgym.benchmark import distributed
from attgym.benchmark.references import _append, run_astar
from attgym.benchmark.results import InstanceResult
from attgym.scenarios import get_suite


def _strip(run) -> list[dict]:
    return [r.to_dict() | {"wall_time_s": None} for r in run.results]


def compare_runners(n: int, repeats: int, tmp: Path) -> dict[str, list[float]]:
    opts = distributed.RayOptions(num_cpus=2)
    runners = {
        "single": lambda s, out: run_astar(s, workers=1, progress=False, out=out),
        "pool2": lambda s, out: run_astar(s, workers=2, progress=False, out=out),
        "ray2": lambda s, out: run_astar(s, progress=False, out=out, ray=opts),
    }
    # warm: compiled kernels in this process, the Ray workers started (not timed)
    run_astar(get_suite("test", 8), workers=1, progress=False)
    run_astar(get_suite("test", 8), progress=False, ray=opts)

    def measure(k: str) -> Callable[[int], tuple[float, list[dict]]]:
        def run(r: int) -> tuple[float, list[dict]]:
            s, out = get_suite("test", n + r), tmp / f"{k}-{r}.json"
            t, res = timed(lambda: runners[k](s, out))
            print(f"  round {r + 1}: {k:6s} {t:7.2f} s", flush=True)
            return t, _strip(res)

        return run

    got = interleaved({k: measure(k) for k in runners}, repeats, "rotate")
    for r in range(repeats):
        assert got["ray2"][r][1] == got["single"][r][1] == got["pool2"][r][1]
    return {k: [t for t, _ in v] for k, v in got.items()}


def _noop(batch: list[int]) -> list[int]:
    return batch


def driver_figures(tmp: Path) -> None:
    opts1 = distributed.RayOptions(batch_size=1)
    opts8 = distributed.RayOptions(batch_size=8)
    for label, opts, count in (("batch 1", opts1, 3000), ("batch 8", opts8, 24000)):
        t0 = time.perf_counter()
        got = list(distributed.run_batches(opts, _noop, range(count), (), lambda i, t: None))
        dt = time.perf_counter() - t0
        assert len(got) == count
        tasks = count / (opts.batch_size or 1)
        print(f"  Ray empty tasks, {label:8s}: {tasks / dt:8.0f} tasks/s, "
              f"{count / dt:8.0f} instances/s through the task loop "
              f"({1e3 * dt / tasks:.2f} ms/task)")  # fmt: skip
    run = run_astar(get_suite("test", 50), workers=1, progress=False)
    dicts = [r.to_dict() for r in run.results]
    size = median(len(json.dumps(d)) + 1 for d in dicts)
    reps = 20
    for fsync in (True, False):
        path = tmp / f"lines-{fsync}.jsonl"
        with open(path, "w", encoding="utf-8") as fh:
            t0 = time.perf_counter()
            for _ in range(reps):
                for d in dicts:
                    r = InstanceResult.from_dict(d)
                    if fsync:
                        _append(fh, r)
                    else:
                        fh.write(json.dumps(r.to_dict(), allow_nan=False) + "\n")
            dt = (time.perf_counter() - t0) / (reps * len(dicts))
        what = "decode + line + flush + fsync" if fsync else "decode + line, no fsync   "
        print(f"  driver per result, {what}: {1e6 * dt:7.1f} us -> {1 / dt:8.0f} results/s")
    times = sorted(r.wall_time_s for r in run.results)
    med, mean = 1e3 * median(times), 1e3 * statistics.fmean(times)
    print(f"  partial-file line: median {size:.0f} bytes; effort A* search time on test: "
          f"median {med:.1f} ms, mean {mean:.1f} ms")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=1000, help="instances (default 1000)")
    ap.add_argument("--repeats", type=int, default=3, help="rounds (default 3)")
    ap.add_argument("--no-scaling", action="store_true", help="skip part 2")
    args = ap.parse_args()
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"effort A* C1 on test[0:{args.n}+], {args.repeats} rounds")  # fmt: skip
    with (
        tempfile.TemporaryDirectory() as d,
        distributed.connected(distributed.RayOptions(num_cpus=2)),
    ):
        tmp = Path(d)
        t = compare_runners(args.n, args.repeats, tmp)
        med = {k: median(v) for k, v in t.items()}
        print(f"median wall: single {med['single']:.2f} s, pool2 {med['pool2']:.2f} s, "
              f"ray2 {med['ray2']:.2f} s")  # fmt: skip
        print(
            f"speed-up Ray(2) over single worker: {med['single'] / med['ray2']:.2f}x "
            "(target >= 1.6)"
        )
        print(
            f"Ray(2) time / local pool(2) time: {med['ray2'] / med['pool2']:.3f} (target <= 1.15)"
        )
        if not args.no_scaling:
            print("driver-side figures (docs/scaling.md):")
            driver_figures(tmp)


if __name__ == "__main__":
    main()

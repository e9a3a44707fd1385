"""First reset of an unseen instance against a cached reset, and the instance cache's memory.

For each of ``--n`` instances of the ``train`` suite (3000 stored instances, the
training configurations' size) that this process has not seen, it times the first
``reset`` (the problem graph and the environment's per-instance set-up, with the
instance cache and the problem-graph caches cleared first) and then a reset of the
same, now cached, instance, interleaved instance by instance, and prints the medians
and their ratio, for the default v1 observation for the shipped policy's
observation (turn, rollout and feasibility features) and for the observation of
``attgym/ConstrainedSlew-v2`` (v1 with turn and link-margin features: its set-up adds
the per-instance link-margin table). The suite's stored rows are
rebuilt and checked when the suite is first accessed (every row at once; here by the
untimed warm-up reset), not by the timed resets: that time is printed on its own, with
the suite file's read time. It also prints the bytes the instance cache holds per
instance (the arrays of :class:`attgym.envs.instance._Instance` and of its compiled
data).

Usage: ``python bench/bench_reset.py [--n 300]``
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from typing import Any

import numpy as np
from _timing import median, timed  # bench/ is on sys.path

from attgym.envs import instance as inst_mod
from attgym.envs.constrained_slew_v1 import ConstrainedSlewEnvV1
from attgym.model.problem import clear_caches
from attgym.scenarios import store
from attgym.scenarios.suites import SUITE_VERSIONS

SHIPPED = {"turn_features": True, "rollout_features": True, "feasibility_features": True}
V2 = {"turn_features": True, "link_margin_features": True}  # ConstrainedSlewEnvV2's default


def _nbytes(obj: Any, seen: set[int]) -> int:
    """Bytes of the numpy arrays reachable from an object (each counted once)."""
    if id(obj) in seen:
        return 0
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        return int(obj.nbytes) if obj.base is None or id(obj.base) not in seen else 0
    if isinstance(obj, dict):
        return sum(_nbytes(v, seen) for v in obj.values())
    if isinstance(obj, list | tuple):
        return sum(_nbytes(v, seen) for v in obj)
    if hasattr(obj, "__dict__"):
        return _nbytes(vars(obj), seen)
    return 0


def run(n: int, offset: int, **kwargs: Any) -> tuple[float, float, float]:
    """Median first-reset and cached-reset seconds, and MiB per cached instance."""
    env = ConstrainedSlewEnvV1(suite="train", suite_size=3000, mask_visited=True, **kwargs)
    env.reset(options={"index": 0})  # compilation
    first, cached = [], []
    for i in range(offset, offset + n):
        first.append(timed(lambda i=i: env.reset(options={"index": i}))[0])
        env.reset(options={"index": i - 1})
        cached.append(timed(lambda i=i: env.reset(options={"index": i}))[0])
    seen: set[int] = set()
    insts = list(inst_mod._CACHE.values())[-n:]
    for x in insts:
        x.data  # noqa: B018  (the compiled data of a stepped instance)
    mib = sum(_nbytes(x, seen) for x in insts) / len(insts) / 2**20
    return median(first), median(cached), mib


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=300)
    args = ap.parse_args()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"Python {platform.python_version()}, load average {load:.2f}")  # fmt: skip
    t = time.perf_counter()
    rows = store.StoredSuite(store.DATA_DIR / "train-v1.npz", SUITE_VERSIONS["train-v1"])
    read = time.perf_counter() - t
    t = time.perf_counter()
    for i in range(len(rows)):
        rows.scenario(i, f"train-v1/{i}")  # rebuilt and its hash checked
    print(
        f"train suite file: {len(rows)} instances read in {read:.3f} s, every row rebuilt and "
        f"its hash checked in {time.perf_counter() - t:.3f} s"
    )
    cases = (
        ("v1, default observation", {}, 1),
        ("v1, shipped observation", SHIPPED, 1001),
        ("v2, default observation", V2, 2001),
    )
    for what, kw, offset in cases:
        inst_mod.clear_instance_cache()
        clear_caches()
        f, c, mib = run(args.n, offset, **kw)
        print(
            f"{what}: first reset of an unseen instance median {f * 1e3:.3f} ms, cached "
            f"reset {c * 1e3:.3f} ms, ratio {f / c:.1f}x; {mib:.3f} MiB per cached instance "
            f"({args.n} instances)"
        )


if __name__ == "__main__":
    main()

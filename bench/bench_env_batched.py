"""Throughput of the batched environment against the single one, and its memory.

For three reward/observation settings of ``attgym/ConstrainedSlew-v1`` (C1 reward with
the default observation, metric reward, and C1 with the shipped reference policy's
observation: ``turn_features``, ``rollout_features``, ``feasibility_features``,
``mask_visited``) it prints, as medians over ``--repeats`` interleaved runs in this one
process, the env-steps per second of

* the single environment (``env.action_space.sample()``: a valid action; resets in
  the loop), and
* :class:`attgym.envs.vector.ConstrainedSlewVectorEnvV1` with ``--batch`` sub-environments
  (a valid action per sub-environment drawn with NumPy from ``info["action_mask"]``;
  next-step autoreset; the steps counted are transitions, not the autoreset steps),

and their ratio. Then the bound that the compiled work puts on that ratio: the
seconds per transition spent in the compiled kernels (``transition.batch_transition``,
``batch_final_margins`` and the resets' ``reset_episode``), timed on one thread, give the
fastest the batched environment could be on ``T`` threads with no Python at all
(``T`` / that time), and so the largest ratio to the single environment (Amdahl's law:
the kernels are the single environment's own, shared by both paths). Then the resident
memory: after set-up for B = 16, 64 and 256, and along a ``--long``-step run at B = 64
(metric reward), sampled every tenth of it.

The instances are those of the chosen suite (default ``train``, 200 instances), warmed
into the instance cache first. Threads: numba's default (the machine's cores), or
``--threads``.

Usage: ``python bench/bench_env_batched.py [--steps 20000] [--repeats 5] [--batch 64]
[--long 1000000] [--threads N]``
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import time
from typing import Any

import numba
import numpy as np
from _timing import interleaved, median  # bench/ is on sys.path

from attgym.envs import transition as tr
from attgym.envs.constrained_slew_v1 import ConstrainedSlewEnvV1
from attgym.envs.vector import ConstrainedSlewVectorEnvV1

SETTINGS: dict[str, dict[str, Any]] = {
    "C1 reward, default observation": {"cost": "C1"},
    "metric reward": {"cost": "metric"},
    "C1, reference policy's observation": {
        "cost": "C1",
        "turn_features": True,
        "rollout_features": True,
        "feasibility_features": True,
        "mask_visited": True,
    },
}


def rss_mib() -> float:
    """Resident set size of this process now, MiB (from /proc; ru_maxrss elsewhere)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except OSError:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def warm(suite: str, size: int, kw: dict[str, Any]) -> None:
    """Set up every instance of the suite once (the per-process instance cache)."""
    env = ConstrainedSlewEnvV1(suite=suite, suite_size=size, **kw)
    for i in range(size):
        env.reset(options={"index": i})


def single(kw: dict[str, Any], steps: int, suite: str, size: int, seed: int) -> float:
    """Steps per second of one environment."""
    env = ConstrainedSlewEnvV1(suite=suite, suite_size=size, **kw)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    sample, step = env.action_space.sample, env.step
    t = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = step(sample())
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t)


def batched(
    kw: dict[str, Any], steps: int, B: int, suite: str, size: int, seed: int
) -> tuple[float, Any, int]:
    """Transitions per second of the batched environment, the environment, the transitions."""
    vec = ConstrainedSlewVectorEnvV1(B, suite=suite, suite_size=size, **kw)
    rng = np.random.default_rng(seed)
    _, info = vec.reset(seed=seed)
    done = 0
    t = time.perf_counter()
    while done < steps:
        u = rng.random((B, 52)) * info["action_mask"]
        _, _, term, trunc, info = vec.step(np.argmax(u, axis=1))
        done += B - int(np.count_nonzero(vec._ended & ~(term | trunc)))
    return done / (time.perf_counter() - t), vec, done


def compiled_seconds(
    kw: dict[str, Any], steps: int, B: int, suite: str, size: int, seed: int
) -> float:
    """Seconds per transition in the compiled kernels of a batched run, on one thread."""
    spent = [0.0]

    def timed(f: Any) -> Any:
        def g(*a: Any) -> Any:
            t = time.perf_counter()
            out = f(*a)
            spent[0] += time.perf_counter() - t
            return out

        return g

    saved = tr.batch_transition, tr.batch_final_margins, tr.reset_episode
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    tr.batch_transition, tr.batch_final_margins, tr.reset_episode = map(timed, saved)
    try:
        _, _, done = batched(kw, steps, B, suite, size, seed)
    finally:
        tr.batch_transition, tr.batch_final_margins, tr.reset_episode = saved
        numba.set_num_threads(threads)
    return spent[0] / done


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--suite", default="train")
    ap.add_argument("--size", type=int, default=200)
    ap.add_argument("--long", type=int, default=1_000_000)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    if args.threads:
        numba.set_num_threads(args.threads)
    print(
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, numba threads "
        f"{numba.get_num_threads()}; suite {args.suite} ({args.size}), B = {args.batch}, "
        f"{args.steps} steps a run, median of {args.repeats} interleaved runs"
    )
    T = numba.get_num_threads()
    print(
        f"{'setting':38s} {'single steps/s':>15s} {'batched steps/s':>16s} {'ratio':>7s}   "
        f"compiled us/step (1 thread) -> bound on {T} threads: steps/s, ratio"
    )
    for name, kw in SETTINGS.items():
        warm(args.suite, args.size, kw)
        batched(kw, args.batch * 4, args.batch, args.suite, args.size, args.seed)  # compile
        rates = interleaved(
            {
                "single": lambda r, kw=kw: single(
                    kw, args.steps, args.suite, args.size, args.seed + r
                ),
                "batched": lambda r, kw=kw: batched(
                    kw, args.steps, args.batch, args.suite, args.size, args.seed + r
                )[0],
            },
            args.repeats,
        )
        s, b = median(rates["single"]), median(rates["batched"])
        c = median(
            compiled_seconds(kw, args.steps, args.batch, args.suite, args.size, args.seed + r)
            for r in range(args.repeats)
        )
        print(
            f"{name:38s} {s:15,.0f} {b:16,.0f} {b / s:6.2f}x   {c * 1e6:8.1f} us -> "
            f"{T / c:9,.0f} {T / c / s:6.2f}x"
        )

    print("\nresident memory (MiB), C1 reward, default observation:")
    kw = SETTINGS["C1 reward, default observation"]
    base = rss_mib()
    keep = []
    for B in (16, 64, 256):
        before = rss_mib()
        _, vec, _ = batched(kw, B * 8, B, args.suite, args.size, args.seed)
        keep.append(vec)
        print(f"  B = {B:4d}: +{rss_mib() - before:6.1f} MiB for the environment and a few steps")
    del keep
    print(f"  (process {rss_mib():.0f} MiB; {base:.0f} MiB before)")

    B = 64
    kw = SETTINGS["metric reward"]
    vec = ConstrainedSlewVectorEnvV1(B, suite=args.suite, suite_size=args.size, **kw)
    rng = np.random.default_rng(args.seed)
    _, info = vec.reset(seed=args.seed)
    samples, done, nxt = [], 0, 0
    t = time.perf_counter()
    while done < args.long:
        if done >= nxt:
            samples.append((done, rss_mib()))
            nxt += args.long // 10
        u = rng.random((B, 52)) * info["action_mask"]
        _, _, _, _, info = vec.step(np.argmax(u, axis=1))
        done += B
    samples.append((done, rss_mib()))
    dt = time.perf_counter() - t
    print(f"\n{args.long:,} steps at B = {B}, metric reward ({dt:.1f} s): resident MiB by step")
    print("  " + "  ".join(f"{n // 1000}k: {m:.0f}" for n, m in samples))
    print(f"  growth after the first tenth: {samples[-1][1] - samples[1][1]:+.1f} MiB")


if __name__ == "__main__":
    main()

"""Step time of ``attgym/ConstrainedSlew-v1`` (constraint signal) against v0, side by side.

Run: ``.venv/bin/python bench/bench_env_v1.py [--episodes 200] [--features]``.

Both environments replay the same random episodes on ``test`` (the same seeds, masked
random actions), interleaved in ABBA order episode by episode; prints the median per-step
time of each and their ratio (target: v1 at most 1.5x v0). ``--features`` compares the
observation of the shipped policies instead: v0 with ``turn_features``,
``rollout_features`` and ``mask_visited`` against v1 with the same plus
``feasibility_features``.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
from _timing import interleaved, median, median_ratio  # bench/ is on sys.path

import attgym  # noqa: F401


def episode(env: gym.Env, seed: int) -> float:
    """Time one masked random episode; returns the mean seconds per ``step``."""
    rng = np.random.default_rng(seed)
    _, info = env.reset(seed=seed, options={"index": seed % 2000})
    t = 0.0
    n = 0
    while True:
        a = int(rng.choice(np.flatnonzero(info["action_mask"])))
        t0 = time.perf_counter()
        _, _, term, trunc, info = env.step(a)
        t += time.perf_counter() - t0
        n += 1
        if term or trunc:
            return t / n


def main() -> None:
    """Command line."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--features", action="store_true", help="the policies' observation")
    args = ap.parse_args()
    kw = {}
    if args.features:
        kw = {"turn_features": True, "rollout_features": True, "mask_visited": True}
    v1_kw = {**kw, "feasibility_features": True} if args.features else {}
    envs = {
        "v0": gym.make("attgym/ConstrainedSlew-v0", suite="test", **kw),
        "v1": gym.make("attgym/ConstrainedSlew-v1", suite="test", **v1_kw),
    }
    for e in envs.values():
        episode(e, 0)  # warm-up: compile, instance cache
    per = interleaved(
        {name: lambda k, e=e: episode(e, k) for name, e in envs.items()}, args.episodes, "alternate"
    )
    m0, m1 = median(per["v0"]), median(per["v1"])
    ratio = median_ratio(per["v1"], per["v0"])
    print(f"median step v0 {1e6 * m0:.1f} us, v1 {1e6 * m1:.1f} us; ratio of medians "
          f"{m1 / m0:.2f}x, median per-episode ratio {ratio:.2f}x")  # fmt: skip


if __name__ == "__main__":
    main()

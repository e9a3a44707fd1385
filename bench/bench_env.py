"""Throughput of attgym/ConstrainedSlew-v0: steps per second, random valid actions, resets included.

Prints the median over ``--repeats`` runs of:

* single process, one core: C1 reward and metric reward, and C1 with the observation of
  the shipped reference policy (``turn_features``, ``rollout_features``, ``mask_visited``)
  (``env.action_space.sample()``,
  which draws a valid action; ``reset()`` inside the timed loop), per wall-clock second
  and per CPU second of the process (the latter is insensitive to other load);
* SubprocVecEnv with 2 workers against DummyVecEnv with 1 environment, C1 reward, the
  same driver loop (valid actions read from the mask in the observation, entries 42-93),
  and their ratio.

The instances are those of the chosen suite (default: the environment's default, the
200-instance ``train`` suite), warmed into the per-process instance cache first (the
warm-up, which draws and sets up every instance once, is timed and reported apart).

Usage: ``python bench/bench_env.py [--steps 20000] [--repeats 5] [--suite train] [--size 200]``
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable

import numpy as np
from _timing import interleaved, median  # bench/ is on sys.path

from attgym.envs.constrained_slew import ConstrainedSlewEnv


def warm(env: ConstrainedSlewEnv) -> float:
    """Set up every instance of the env's suite once; return the seconds it took."""
    assert env._suite is not None
    t = time.perf_counter()
    for i in range(len(env._suite)):
        env.reset(options={"index": i})
    return time.perf_counter() - t


def single(
    cost: str, steps: int, suite: str, size: int, seed: int, **features: bool
) -> tuple[float, float]:
    """Steps per wall-clock second and per CPU second of this process."""
    env = ConstrainedSlewEnv(suite=suite, suite_size=size, cost=cost, **features)
    warm(env)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    sample = env.action_space.sample
    step = env.step
    t, c = time.perf_counter(), time.process_time()
    for _ in range(steps):
        _, _, term, trunc, _ = step(sample())
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t), steps / (time.process_time() - c)


def _make(suite: str, size: int) -> Callable[[], ConstrainedSlewEnv]:
    def init() -> ConstrainedSlewEnv:
        env = ConstrainedSlewEnv(suite=suite, suite_size=size, cost="C1")
        warm(env)
        return env

    return init


def vec(n_envs: int, subproc: bool, steps: int, suite: str, size: int, seed: int) -> float:
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    fns = [_make(suite, size) for _ in range(n_envs)]
    venv = SubprocVecEnv(fns, start_method="fork") if subproc else DummyVecEnv(fns)
    try:
        venv.seed(seed)
        obs = venv.reset()
        rng = np.random.default_rng(seed)
        rounds = steps // n_envs
        t = time.perf_counter()
        for _ in range(rounds):
            masks = obs[:, 42:94] > 0.5
            u = rng.random(n_envs)
            actions = np.array(
                [np.flatnonzero(m)[int(x * m.sum())] for m, x in zip(masks, u, strict=True)]
            )
            obs, _, _, _ = venv.step(actions)
        return rounds * n_envs / (time.perf_counter() - t)
    finally:
        venv.close()


def ipc_floor(n_envs: int, steps: int) -> float:
    """Steps/s of SubprocVecEnv over a no-op env with attgym's spaces and info.

    This is the inter-process cost alone, whatever the environment computes.
    """
    import gymnasium as gym
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import SubprocVecEnv

    class Noop(gym.Env):  # type: ignore[type-arg]
        observation_space = spaces.Box(-1.0, 1.0, (229,), np.float32)
        action_space = spaces.Discrete(52)

        def reset(self, seed=None, options=None):  # type: ignore[no-untyped-def]
            return np.zeros(229, np.float32), {"action_mask": np.ones(52, bool)}

        def step(self, action):  # type: ignore[no-untyped-def]
            return np.zeros(229, np.float32), 0.0, False, False, {"action_mask": np.ones(52, bool)}

    venv = SubprocVecEnv([Noop for _ in range(n_envs)], start_method="fork")
    try:
        venv.reset()
        actions = np.zeros(n_envs, dtype=int)
        rounds = steps // n_envs
        t = time.perf_counter()
        for _ in range(rounds):
            venv.step(actions)
        return rounds * n_envs / (time.perf_counter() - t)
    finally:
        venv.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--suite", default="train")
    ap.add_argument("--size", type=int, default=200)
    args = ap.parse_args()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"Python {platform.python_version()}, load average {load:.2f}")  # fmt: skip
    env = ConstrainedSlewEnv(suite=args.suite, suite_size=args.size)
    print(f"warm-up ({args.suite}, {args.size} instances, drawn and set up): {warm(env):.1f} s")
    reference = {"turn_features": True, "rollout_features": True, "mask_visited": True}
    for cost, kw in (("C1", {}), ("metric", {}), ("C1", reference)):
        runs = [
            single(cost, args.steps, args.suite, args.size, r, **kw) for r in range(args.repeats)
        ]
        wall = [w for w, _ in runs]
        cpu = [c for _, c in runs]
        what = f"{cost}, turn+rollout features (the reference policy's env)" if kw else cost
        print(
            f"single process, {what:6s}: median {median(wall):8.0f} steps/s wall, "
            f"{median(cpu):8.0f} steps per CPU-s  "
            f"(wall runs: {', '.join(f'{x:.0f}' for x in wall)})"
        )
    n = args.steps // 2
    runs = interleaved(
        {
            "one": lambda r: vec(1, False, n, args.suite, args.size, seed=r),
            "sub": lambda r: vec(2, True, n, args.suite, args.size, seed=r),
        },
        args.repeats,
    )
    one_runs, sub_runs = runs["one"], runs["sub"]
    ratios = [s / o for s, o in zip(sub_runs, one_runs, strict=True)]
    print(f"DummyVecEnv(1), C1:      median {median(one_runs):8.0f} steps/s")
    print(f"SubprocVecEnv(2), C1:    median {median(sub_runs):8.0f} steps/s")
    print(f"SubprocVecEnv(2) / DummyVecEnv(1): median ratio {median(ratios):.2f} "
          f"(runs: {', '.join(f'{x:.2f}' for x in ratios)})")  # fmt: skip
    floor = median(ipc_floor(2, n) for _ in range(args.repeats))
    print(
        f"SubprocVecEnv(2) over a no-op env (the IPC floor on this machine): median {floor:8.0f} "
        f"steps/s; 1.6x DummyVecEnv(1) would need {1.6 * median(one_runs):.0f}"
    )


if __name__ == "__main__":
    main()

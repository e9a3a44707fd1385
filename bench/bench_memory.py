"""Resident memory of a MaskablePPO training run, sampled along the run.

Trains MaskablePPO with the v1 block of ``training/hyperparams/maskable_ppo.yml`` (the
default observation unless ``--shipped``) on the batched environment for ``-n`` env
steps, its training suite set up ahead of time as ``python -m training.train`` does
(``--lazy``: on first use). Every ``--every`` steps it prints the process's resident
set size (``/proc/self/statm``) and what the instance cache holds
(:func:`attgym.envs.instance.instance_cache_info`); at the end, the growth of the
resident memory after ``--after`` steps (the largest sample minus the one at
``--after``).

Usage: ``python bench/bench_memory.py [-n 2000000] [--every 100000] [--after 100000]``
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

if str(Path(__file__).resolve().parents[1]) not in sys.path:  # training/ is not installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from stable_baselines3.common.callbacks import BaseCallback

from attgym.envs import ENV_ID_V1
from attgym.envs.instance import instance_cache_info
from attgym.threads import set_thread_budget
from training.batched import BatchedVecEnv
from training.utils import build_model, prepare_hyperparams, resolve_hyperparams


def rss_mib() -> float:
    """Resident set size of this process, MiB."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


class Sampler(BaseCallback):  # type: ignore[misc]
    """Print and keep the resident memory every ``every`` env steps."""

    def __init__(self, every: int) -> None:
        super().__init__()
        self.every, self.next = every, every
        self.samples: list[tuple[int, float]] = []
        self.t0 = time.perf_counter()

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next:
            self.next += self.every
            r = rss_mib()
            self.samples.append((self.num_timesteps, r))
            c = instance_cache_info()
            print(
                f"{self.num_timesteps:>9,} steps  {time.perf_counter() - self.t0:7.1f} s  "
                f"RSS {r:8.1f} MiB  instance cache {c['instances']} instances, "
                f"{c['mib']:.1f} of {c['max_mib']:.0f} MiB",
                flush=True,
            )
        return True


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=2_000_000)
    ap.add_argument("--every", type=int, default=100_000)
    ap.add_argument("--after", type=int, default=100_000)
    ap.add_argument("--shipped", action="store_true", help="the shipped policy's observation")
    ap.add_argument(
        "--lazy", action="store_true", help="set instances up on first use, not ahead of time"
    )
    args = ap.parse_args()
    set_thread_budget(1)
    feats = "" if args.shipped else "False"
    over = (
        []
        if args.shipped
        else [f"{k}:{feats}" for k in ("turn_features", "rollout_features", "feasibility_features")]
    )
    raw, _, _ = resolve_hyperparams("maskable_ppo", ENV_ID_V1, env_kwargs=over)
    kwargs, st = prepare_hyperparams(raw)
    venv = BatchedVecEnv(ENV_ID_V1, st["env_kwargs"], st["n_envs"])
    if not args.lazy:  # as python -m training.train does
        t = time.perf_counter()
        n = venv.prepare_instances()
        print(f"{n} instances set up in {time.perf_counter() - t:.1f} s: RSS {rss_mib():.1f} MiB")
    model = build_model("maskable_ppo", venv, "MlpPolicy", kwargs, seed=0)
    cb = Sampler(args.every)
    print(f"start: RSS {rss_mib():.1f} MiB; {args.n:,} env steps, n_envs {st['n_envs']}")
    model.learn(args.n, callback=cb)
    after: list[Any] = [r for s, r in cb.samples if s >= args.after]
    if after:
        print(
            f"RSS at {args.after:,} steps {after[0]:.1f} MiB, largest after it {max(after):.1f} "
            f"MiB: growth {max(after) - after[0]:+.1f} MiB over {cb.samples[-1][0]:,} steps"
        )


if __name__ == "__main__":
    main()

"""End-to-end MaskablePPO throughput (collection + updates): DummyVecEnv against the batched env.

Trains sb3-contrib's MaskablePPO with the v1 hyperparameters of
``training/hyperparams/maskable_ppo.yml`` (actor [64, 64], critic [256, 256], 5 epochs,
batch 256, rollouts of 2048 steps) on the shipped reference policy's observation of
``attgym/ConstrainedSlew-v1`` (turn, rollout and feasibility features, ``mask_visited``;
no reward-shaping wrapper, which the batched env cannot apply), for ``--rollouts``
rollouts, and prints the env-steps per second of

* ``DummyVecEnv`` of 8 single environments, ``n_steps`` 256 (the training script's
  ``--vec dummy``), and
* :class:`training.batched.BatchedVecEnv` (``--vec batched``) with ``--batch`` environments
  and ``n_steps = 2048 / batch`` (the same rollout size),

as medians of ``--repeats`` interleaved runs in this process, and their ratio, with
``torch.set_num_threads(--torch-threads)``.

Usage: ``python bench/bench_training.py [--rollouts 2] [--repeats 3] [--batch 64]``
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numba
import torch
from sb3_contrib import MaskablePPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from attgym.envs import ENV_ID_V1

if str(Path(__file__).resolve().parents[1]) not in sys.path:  # training/ is not installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from training.batched import BatchedVecEnv
from training.envs import make_env

ENV_KWARGS: dict[str, Any] = {
    "suite": "train",
    "suite_size": 200,
    "cost": "C1",
    "mask_visited": True,
    "turn_features": True,
    "rollout_features": True,
    "feasibility_features": True,
}
ROLLOUT = 2048


def run(venv: VecEnv, n_steps: int, rollouts: int, seed: int) -> float:
    """Env-steps per second of ``rollouts`` MaskablePPO rollouts with their updates."""
    model = MaskablePPO(
        "MlpPolicy",
        venv,
        n_steps=n_steps,
        batch_size=256,
        n_epochs=5,
        gamma=0.995,
        learning_rate=3e-4,
        ent_coef=0.01,
        policy_kwargs={
            "net_arch": {"pi": [64, 64], "vf": [256, 256]},
            "activation_fn": torch.nn.Tanh,
        },
        seed=seed,
        device="cpu",
        verbose=0,
    )
    model.learn(n_steps * venv.num_envs)  # warm-up rollout (compilation, caches)
    t = time.perf_counter()
    model.learn(rollouts * n_steps * venv.num_envs, reset_num_timesteps=False)
    return rollouts * n_steps * venv.num_envs / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rollouts", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--torch-threads", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    torch.set_num_threads(args.torch_threads)
    print(
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, numba threads "
        f"{numba.get_num_threads()}, torch threads {torch.get_num_threads()}; rollouts of "
        f"{ROLLOUT} steps, {args.rollouts} timed a run, median of {args.repeats} runs"
    )
    dummy = DummyVecEnv([lambda: make_env(ENV_ID_V1, ENV_KWARGS) for _ in range(8)])
    batched = BatchedVecEnv(ENV_ID_V1, ENV_KWARGS, args.batch)
    d_rates, b_rates = [], []
    for r in range(args.repeats):
        d_rates.append(run(dummy, ROLLOUT // 8, args.rollouts, args.seed + r))
        b_rates.append(run(batched, ROLLOUT // args.batch, args.rollouts, args.seed + r))
        print(f"  run {r}: dummy {d_rates[-1]:,.0f}, batched {b_rates[-1]:,.0f} steps/s")
    d, b = statistics.median(d_rates), statistics.median(b_rates)
    print(f"DummyVecEnv(8):           {d:8,.0f} env-steps/s")
    print(f"BatchedVecEnv({args.batch}):       {b:8,.0f} env-steps/s")
    print(f"ratio batched / dummy:    {b / d:8.2f}x")


if __name__ == "__main__":
    main()

"""MaskablePPO end to end (collection + updates) against the batched env's own speed.

For the v1 block of ``training/hyperparams/maskable_ppo.yml`` (its ``n_envs``,
``n_steps``, ``batch_size``, ``n_epochs`` and networks; no evaluation, no reward
wrapper), on ``attgym/ConstrainedSlew-v1`` with the default observation and with the
shipped policy's observation (turn, rollout and feasibility features), it prints:

* the batched environment's random-action env-steps/s (``n_envs`` sub-environments,
  random valid actions read from the masks: what the environment alone allows),
* MaskablePPO's env-steps/s (``model.learn`` over ``--rollouts`` rollouts) as training
  runs it (:class:`training.lean_ppo.LeanMaskablePPO`, ``training.train``'s
  ``maskable_ppo``) and as ``sb3_contrib.MaskablePPO`` runs it (the same results, bit for
  bit), and the share of their time spent in the updates,
* the ratios: training / random actions, and training / sb3-contrib, each the median of
  the rounds' ratios (the runs of a round follow one another, so a shared machine's
  changing speed cancels), with the ratio of the medians beside it,
* for the default observation, one update alone (``train`` on the same stored rollout,
  training's loop and sb3-contrib's, interleaved): the update's share of the comparison
  without the environment's noise,

as medians of ``--repeats`` interleaved runs in this process (rotating order, garbage
collected before each run), after every instance of
the 3000-instance training suite was set up once (timed and printed apart: a training
run pays it once per process). The process starts as ``training.train`` starts it
(:func:`training.run_setup.start_up`: torch's distribution argument checks off, attgym's
thread budget of :mod:`attgym.threads`: numba on the cores, torch on one thread, passive
OpenMP waits);
``--wait-policy-active`` reruns the default observation in a child process with
``OMP_WAIT_POLICY=ACTIVE`` for comparison; ``--also n_epochs:3`` (repeatable) times
MaskablePPO with other settings in the same rounds.

Usage: ``python bench/bench_training.py [--rollouts 4] [--repeats 7] [--also KEY:VALUE]
[--wait-policy-active]``
"""

from __future__ import annotations

import argparse
import gc
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numba
import numpy as np
import torch
from _timing import interleaved, median  # bench/ is on sys.path

if str(Path(__file__).resolve().parents[1]) not in sys.path:  # training/ is not installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sb3_contrib import MaskablePPO

from attgym.envs import ENV_ID_V1
from attgym.envs.constrained_slew_v1 import ConstrainedSlewEnvV1
from training.batched import BatchedVecEnv
from training.lean_ppo import LeanMaskablePPO
from training.run_setup import start_up
from training.utils import (
    ALGOS,
    META_KEYS,
    build_model,
    prepare_hyperparams,
    resolve_hyperparams,
)

OBSERVATIONS: dict[str, dict[str, bool]] = {
    "default observation": {
        "turn_features": False,
        "rollout_features": False,
        "feasibility_features": False,
    },
    "shipped observation": {
        "turn_features": True,
        "rollout_features": True,
        "feasibility_features": True,
    },
}


def settings(features: dict[str, bool]) -> tuple[dict[str, Any], dict[str, Any]]:
    """The YAML's v1 block with these observation features (algo kwargs, settings)."""
    raw, _, _ = resolve_hyperparams(
        "maskable_ppo", ENV_ID_V1, env_kwargs=[f"{k}:{v}" for k, v in features.items()]
    )
    return prepare_hyperparams(raw)


def variants(kwargs: dict[str, Any], also: list[str]) -> list[tuple[str, dict[str, Any]]]:
    """``--also`` settings: each ``KEY:VALUE[,KEY:VALUE...]`` over the YAML's kwargs."""
    out = []
    for spec in also:
        raw, over, _ = resolve_hyperparams("maskable_ppo", ENV_ID_V1, hyperparams=spec.split(","))
        fixed = sorted(set(over) & set(META_KEYS))
        if fixed:
            raise SystemExit(
                f"--also {spec}: {fixed} shape the environment; only algorithm "
                "settings (n_epochs, batch_size, learning_rate, ...) can vary"
            )
        new, _ = prepare_hyperparams(raw)
        out.append((spec, {**kwargs, **{k: new[k] for k in over}}))
    return out


def random_rate(venv: BatchedVecEnv, steps: int, seed: int) -> float:
    """Env-steps/s of random valid actions (drawn from the masks, vectorised)."""
    gc.collect()  # no garbage of the previous measurement in this one's collections
    venv.seed(seed)
    venv.reset()
    rng = np.random.default_rng(seed)
    n = venv.num_envs
    t = time.perf_counter()
    for _ in range(steps // n):
        c = np.cumsum(venv.action_masks(), axis=1)
        r = (rng.random(n) * c[:, -1]).astype(np.int64)
        venv.step((c <= r[:, None]).sum(axis=1))
    return (steps // n) * n / (time.perf_counter() - t)


def ppo_rate(
    venv: BatchedVecEnv, kwargs: dict[str, Any], rollouts: int, seed: int, cls: type[Any]
) -> tuple[float, float]:
    """Env-steps/s of ``cls``'s ``learn`` and the share of it spent in ``train``."""
    gc.collect()
    ALGOS["maskable_ppo"] = cls
    try:
        model = build_model("maskable_ppo", venv, "MlpPolicy", kwargs, seed=seed)
    finally:
        ALGOS["maskable_ppo"] = LeanMaskablePPO
    spent = [0.0]
    inner = model.train

    def train() -> None:
        t = time.perf_counter()
        inner()
        spent[0] += time.perf_counter() - t

    model.train = train  # type: ignore[method-assign]
    roll = int(kwargs["n_steps"]) * venv.num_envs
    model.learn(roll)  # warm-up rollout and update
    spent[0] = 0.0
    t = time.perf_counter()
    model.learn(rollouts * roll, reset_num_timesteps=False)
    wall = time.perf_counter() - t
    return rollouts * roll / wall, spent[0] / wall


def update_ms(venv: BatchedVecEnv, kwargs: dict[str, Any], rounds: int) -> dict[str, list[float]]:
    """Times of one update on the same rollout: the lean loop's and sb3-contrib's (ms).

    Each model collects three rollouts (the same seed, so the same weights and rollouts,
    bit for bit); the last rollout is then kept and ``train`` timed on copies of it,
    interleaved, without the environment's share of the machine's noise.
    """
    saved = {}
    for key, cls in (("lean", LeanMaskablePPO), ("sb3", MaskablePPO)):
        ALGOS["maskable_ppo"] = cls
        try:
            model = build_model("maskable_ppo", venv, "MlpPolicy", kwargs, seed=0)
        finally:
            ALGOS["maskable_ppo"] = LeanMaskablePPO
        model.learn(3 * int(kwargs["n_steps"]) * venv.num_envs)
        buf = model.rollout_buffer
        arrays = {k: v.copy() for k, v in vars(buf).items() if isinstance(v, np.ndarray)}
        saved[key] = (model, arrays, buf.generator_ready)

    def once(key: str) -> float:
        model, arrays, ready = saved[key]
        buf = model.rollout_buffer
        for k, v in arrays.items():
            setattr(buf, k, v.copy())
        buf.generator_ready, buf.full = ready, True
        gc.collect()
        t = time.perf_counter()
        model.train()
        return 1000 * (time.perf_counter() - t)

    once("lean"), once("sb3")  # warm-up
    return interleaved({key: lambda r, key=key: once(key) for key in saved}, rounds, order="rotate")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rollouts", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", choices=sorted(OBSERVATIONS), default=None)
    ap.add_argument("--wait-policy-active", action="store_true")
    ap.add_argument(
        "--also",
        action="append",
        default=[],
        metavar="KEY:VALUE[,KEY:VALUE]",
        help="time MaskablePPO with these settings too, e.g. n_epochs:3 (repeatable)",
    )
    args = ap.parse_args()
    budget = start_up(1)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load average "
        f"{load:.2f}; numba threads {numba.get_num_threads()}, torch threads "
        f"{torch.get_num_threads()} (budget {budget}), OMP_WAIT_POLICY="
        f"{os.environ.get('OMP_WAIT_POLICY')}; {args.rollouts} rollouts a run, median of "
        f"{args.repeats} runs",
        flush=True,
    )
    for what, features in OBSERVATIONS.items():
        if args.only is not None and what != args.only:
            continue
        kwargs, st = settings(features)
        env_kwargs = st["env_kwargs"]
        t = time.perf_counter()
        warm = ConstrainedSlewEnvV1(**env_kwargs)
        for i in range(int(env_kwargs.get("suite_size", 200))):
            warm.reset(options={"index": i})
        setup = time.perf_counter() - t
        venv = BatchedVecEnv(ENV_ID_V1, env_kwargs, st["n_envs"])
        steps = 8 * int(kwargs["n_steps"]) * venv.num_envs
        runs = interleaved(
            {
                "random": lambda r, venv=venv, steps=steps: random_rate(venv, steps, r),
                "ppo": lambda r, venv=venv, kwargs=kwargs: ppo_rate(
                    venv, kwargs, args.rollouts, args.seed + r, LeanMaskablePPO
                ),
                "sb3": lambda r, venv=venv, kwargs=kwargs: ppo_rate(
                    venv, kwargs, args.rollouts, args.seed + r, MaskablePPO
                ),
                **{
                    f"also {v}": lambda r, venv=venv, kw=over: ppo_rate(
                        venv, kw, args.rollouts, args.seed + r, LeanMaskablePPO
                    )
                    for v, over in variants(kwargs, args.also)
                },
            },
            args.repeats,
            order="rotate",
        )
        rnd = runs["random"]
        lines = []
        rates = {}
        for key, label in (("ppo", "MaskablePPO (training)"), ("sb3", "sb3-contrib's own")):
            ppo, upd = [p for p, _ in runs[key]], [u for _, u in runs[key]]
            rates[key] = median(ppo)
            lines.append(
                f"  {label:23s}{rates[key]:9,.0f} env-steps/s  (runs "
                f"{', '.join(f'{x:,.0f}' for x in ppo)}; updates {100 * median(upd):.0f}% "
                "of the time)"
            )
        R = median(rnd)
        # ratios within a round (the three runs next to each other), then their median
        per_round = {
            key: median([p / q for (p, _), q in zip(runs["ppo"], base, strict=True)])
            for key, base in (("random", rnd), ("sb3", [p for p, _ in runs["sb3"]]))
        }
        print(
            f"{what}: n_envs {st['n_envs']}, n_steps {kwargs['n_steps']}, batch "
            f"{kwargs['batch_size']}, epochs {kwargs['n_epochs']}, nets "
            f"{kwargs['policy_kwargs']['net_arch']}; set-up of "
            f"{env_kwargs.get('suite_size')} instances {setup:.1f} s\n"
            f"  {'random actions':23s}{R:9,.0f} env-steps/s  (runs "
            f"{', '.join(f'{x:,.0f}' for x in rnd)})\n" + "\n".join(lines) + "\n"
            f"  MaskablePPO (training) / random actions: {per_round['random']:.2f} (median of "
            f"the rounds' ratios; of the medians {rates['ppo'] / R:.2f})\n"
            f"  MaskablePPO (training) / sb3-contrib's own: {per_round['sb3']:.2f} (of the "
            f"medians {rates['ppo'] / rates['sb3']:.2f})",
            flush=True,
        )
        if what == "default observation":
            ms = update_ms(venv, kwargs, 3 * args.repeats)
            ratio = median([a / b for a, b in zip(ms["lean"], ms["sb3"], strict=True)])
            print(
                f"  one update alone (the same rollout, {3 * args.repeats} interleaved rounds): "
                f"training {median(ms['lean']):.1f} ms, sb3-contrib's own "
                f"{median(ms['sb3']):.1f} ms, ratio {ratio:.2f} "
                "(median of the rounds' ratios)",
                flush=True,
            )
        for key in (k for k in runs if k.startswith("also ")):
            rate = [p for p, _ in runs[key]]
            to_rnd = median([p / q for p, q in zip(rate, rnd, strict=True)])
            to_yaml = median([p / q for p, (q, _) in zip(rate, runs["ppo"], strict=True)])
            print(
                f"  with {key[5:]}: {median(rate):,.0f} env-steps/s, {to_rnd:.2f} of random "
                f"actions, {to_yaml:.2f}x the YAML's settings (medians of the rounds' ratios)",
                flush=True,
            )
    if args.wait_policy_active:
        env = {**os.environ, "OMP_WAIT_POLICY": "ACTIVE"}
        cmd = [sys.executable, __file__, "--only", "default observation"]
        cmd += ["--rollouts", str(args.rollouts), "--repeats", str(args.repeats)]
        print("\nthe same with OMP_WAIT_POLICY=ACTIVE (spinning OpenMP threads):", flush=True)
        subprocess.run(cmd, env=env, check=True)


if __name__ == "__main__":
    main()

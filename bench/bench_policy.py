"""Inference time of the learned policies: the MLP and the action-scoring SlotPolicy.

For observations recorded from ``attgym/ConstrainedSlew-v1`` with the shipped policy's
observation (turn, rollout and feasibility features, ``mask_visited``), it prints the
median over ``--repeats`` runs of the time per decision of

* the shipped :class:`attgym.policies.MLPPolicy` (``reference``), one observation a call;
* a :class:`attgym.policies.SlotPolicy` of the default widths (context 64, scorer 32, 16;
  random weights: the time does not depend on them), one observation a call, and a
  batch of ``--batch`` observations a call (``act_batch``, as the batched environment
  gives them), with the ratio of the two.

Usage: ``python bench/bench_policy.py [--repeats 7] [--batch 64]``
"""

from __future__ import annotations

import argparse
import os
import platform

import numpy as np
from _timing import interleaved, median, per_call  # bench/ is on sys.path

from attgym.envs.constrained_slew_v1 import ConstrainedSlewEnvV1
from attgym.policies import SlotPolicy, load_policy
from attgym.policies.slot import slot_layout

KW = {"turn_features": True, "rollout_features": True, "feasibility_features": True,
      "mask_visited": True}  # fmt: skip


def observations(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` observations and masks along episodes of the shipped policy on ``test``."""
    env = ConstrainedSlewEnvV1(suite="test", **KW)
    pol = load_policy("reference")
    X, M = [], []
    i = 0
    while len(X) < n:
        obs, info = env.reset(options={"index": i})
        i += 1
        done = False
        while not done and len(X) < n:
            X.append(obs)
            M.append(info["action_mask"])
            obs, _, term, trunc, info = env.step(pol.act(obs, info["action_mask"], env))
            done = term or trunc
    return np.array(X), np.array(M)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--batch", type=int, default=64)
    args = ap.parse_args()
    X, M = observations(args.batch)
    mlp = load_policy("reference")
    lay = slot_layout(KW)
    k, C = lay.slot_idx.shape[0], lay.ctx_idx.size
    rng = np.random.default_rng(0)
    shapes = {"ctx_W": (64, C), "ctx_b": (64,), "W1": (32, k + 4 + 64), "b1": (32,),
              "W2": (16, 32), "b2": (16,), "Wo": (1, 16), "bo": (1,)}  # fmt: skip
    slot = SlotPolicy({n: rng.normal(0, 0.3, s) for n, s in shapes.items()}, KW)
    B = len(X)

    def mlp_single() -> None:
        for r in range(B):
            mlp.act(X[r], M[r], None)

    def slot_single() -> None:
        for r in range(B):
            slot.act(X[r], M[r], None)

    def slot_batch() -> None:
        slot.act_batch(X, M)

    for f in (mlp_single, slot_single, slot_batch):
        f()  # compile / warm
    runs = {"mlp": mlp_single, "single": slot_single, "batch": slot_batch}
    res = interleaved(
        {
            k: lambda _, f=f: per_call(f, 20, warmup=False, gc_off=False) / B
            for k, f in runs.items()
        },
        args.repeats,
    )
    m = {k: median(v) * 1e6 for k, v in res.items()}
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs; {B} "
          f"observations of test episodes, median of {args.repeats} interleaved runs")  # fmt: skip
    print(f"MLPPolicy (shipped), one a call:   {m['mlp']:7.1f} us a decision")
    print(f"SlotPolicy, one a call:            {m['single']:7.1f} us a decision")
    print(f"SlotPolicy, {B} a call (act_batch): {m['batch']:7.1f} us a decision "
          f"({m['single'] / m['batch']:.2f}x faster than one a call)")  # fmt: skip
    print(f"valid links per decision: mean {M.sum(axis=1).mean():.1f} of 52")


if __name__ == "__main__":
    main()

"""Behaviour cloning of an expert (effort A* by default) into a MaskablePPO policy.

The clone initialises RL fine-tuning.

Run from the repository root::

    python -m training.pretrain --seed 0                       # -> runs/pretrain_0/
    python -m training.train --init-from runs/pretrain_0/pretrained.zip --seed 0

Only ``--algo maskable_ppo`` is supported. The hyperparameter block, its overrides
(``--conf-file``, ``--hyperparams``, ``--env-kwargs``) and their parsing are those of
:mod:`training.train` (the shared set-up, :mod:`training.run_setup`), so the environment
(``env_kwargs``: the training suite, ``suite_size``, ``cost``, ``mask_visited``,
``turn_features``, ...) and the network (``policy``, ``policy_kwargs``) are the training
run's. The demonstrations, their file and the fit are :mod:`training.imitation`'s.

Demonstrations
    The expert (``--expert``) plays every instance of the training suite once
    in an environment built like the training one (same env kwargs and training-only
    ``env_wrapper``, so the recorded reward is the one PPO learns from). Experts:

    - ``astar`` (default): effort A* (:class:`attgym.policies.AStarPolicy` with the
      environment's ``cost`` and ``eta``; ``cost="metric"`` is refused), whose plan is
      feasible by default in ``attgym/ConstrainedSlew-v1`` and waypoint-compliant in v0;
    - ``rollout-feasible``: :class:`attgym.policies.FeasibleRolloutPolicy`, greedy on
      v1's certified-feasible rollout hint (needs ``attgym/ConstrainedSlew-v1`` with
      ``feasibility_features=True``); it reads only the observation;
    - ``beam``, ``best-known``: the beam search and the best-known search of
      :func:`attgym.planning.plan` (``method="beam"``, ``"best"``; docs/design.md §6.6)
      with the environment's cost: cheaper paths than effort A*'s, at 5-30x its time.

    Each step gives a sample (:class:`training.imitation.Demos`): the float32
    observation, the action, the action mask, the instance index and the reward.
    Instances where the expert fails
    (:class:`attgym.planning.PlanningError`, :class:`attgym.policies.PolicyError`, or an
    episode that is not a success: in v1 one that does not reach the goal on a feasible
    trajectory) are skipped and counted. Instances are played in chunks by a
    ``multiprocessing`` pool.
    The demonstrations are cached in the log directory (``demos.npz`` and its sidecar
    ``demos.json``: env id and kwargs, wrappers, suite, expert, package versions, SHA-256
    of the ``.npz``) and reused by a later run whose settings match.

Training
    The model is built as :func:`training.train.main` builds a new run
    (:func:`training.imitation.imitation_model`). The actor is trained with the masked
    cross-entropy of the demonstrated actions (``policy.get_distribution(obs,
    action_masks=mask)``: masked logits at -1e8, the exact SB3 network), the critic with
    the mean squared error to the discounted return-to-go (``gamma`` of the
    hyperparameters), weighted by ``vf_coef``, in one Adam optimiser (``--lr``). The last
    ``--val-fraction`` of the suite's instances is held out: its loss and masked accuracy
    are reported per epoch and the epoch with the lowest validation loss is kept. A run
    is a function of its seed (model initialisation and the shuffling generator; torch on
    one thread).

Outputs in ``--log-dir`` (default ``runs/pretrain_<seed>``), all written atomically:

=============================  ============================================================
File                           Content
=============================  ============================================================
``demos.npz``, ``demos.json``  the demonstrations and their cache key
``pretrained.zip``             the MaskablePPO model (``model.save``), for ``--init-from``
``pretrained_policy.npz``      the actor, weights only (``attgym evaluate --policy ...``)
``pretrain.json``              command, seed, env kwargs, counts, per-epoch metrics, the
                               chosen epoch, versions, wall time
=============================  ============================================================
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import torch
from sb3_contrib import MaskablePPO

from attgym.envs import ENV_ID_V1
from attgym.io import atomic_path, atomic_write_json, sha256_file, utc_now
from training import run_setup
from training.export import export_npz, package_versions
from training.imitation import (
    ALGO,
    DEMOS,
    DEMOS_META,
    EXPERTS,
    DemoSpec,
    Samples,
    fit,
    imitation_model,
    load_or_collect,
    masked_uniform_accuracy,
    n_held_out,
    returns_to_go,
)

__all__ = ["DEMOS", "DEMOS_META", "PRETRAINED", "PRETRAINED_POLICY", "RECORD", "main", "parse_args"]

PRETRAINED, PRETRAINED_POLICY, RECORD = "pretrained.zip", "pretrained_policy.npz", "pretrain.json"


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Parse the command line (see ``python -m training.pretrain --help``)."""
    p = argparse.ArgumentParser(
        prog="python -m training.pretrain",
        description="Behaviour cloning of an expert (effort A*, or v1's feasible rollout "
        "hint) into a MaskablePPO policy "
        "(initialisation for python -m training.train --init-from).",
    )
    p.add_argument(
        "--algo",
        choices=(ALGO,),
        default=ALGO,
        help="algorithm; only maskable_ppo is supported",
    )
    p.add_argument(
        "--expert",
        choices=EXPERTS,
        default="astar",
        help="who demonstrates: effort A* with the env's cost (default), "
        "'rollout-feasible' (greedy on the feasibility hint; needs "
        f"{ENV_ID_V1} with feasibility_features), or the slower and cheaper planners "
        "'beam' and 'best-known' (docs/design.md §6.6)",
    )
    run_setup.add_run_arguments(
        p, log_dir="runs/pretrain_<seed>", conf_file=f"training/hyperparams/{ALGO}.yml"
    )
    run_setup.add_fit_arguments(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    args = p.parse_args(argv)
    run_setup.check_fit_arguments(p, args)
    return args


def _write_outputs(
    model: MaskablePPO, log_dir: Path, spec: DemoSpec, seed: int, record: dict[str, Any]
) -> dict[str, Any]:
    """``pretrained.zip``, ``pretrained_policy.npz``, then ``pretrain.json`` (atomically)."""
    with atomic_path(log_dir / PRETRAINED) as tmp:
        model.save(tmp)
    meta = {"seed": seed, "pretrain": {"epoch": record["chosen_epoch"], "log_dir": str(log_dir)}}
    export_npz(
        model,
        log_dir / PRETRAINED_POLICY,
        env_id=spec.env_id,
        env_kwargs=spec.env_kwargs,
        algo=ALGO,
        meta=meta,
    )
    record["files"] = {
        name: {"path": name, "sha256": sha256_file(log_dir / name)}
        for name in (PRETRAINED, PRETRAINED_POLICY, DEMOS)
    }
    atomic_write_json(log_dir / RECORD, record)
    return record


def _print_summary(record: Mapping[str, Any], log_dir: Path) -> None:
    best = record["epochs"][record["chosen_epoch"]]
    val = best["val"]
    val_txt = f", val loss {val['loss']:.4f} acc {val['accuracy']:.1%}" if val else ""
    print(
        f"pretrain: {record['n_instances']} instances ({record['skipped']['count']} skipped), "
        f"{record['n_samples']['train']} train / {record['n_samples']['val']} val samples"
        f"{' (cached demos)' if record['demos']['reused'] else ''}; epoch "
        f"{record['chosen_epoch']}/{record['n_epochs']}: train acc "
        f"{best['train']['accuracy']:.1%}{val_txt} (uniform over valid actions "
        f"{record['uniform_accuracy']['train']:.1%}); wrote {log_dir / PRETRAINED}"
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the exit status.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name; default ``sys.argv[1:]``.

    Returns
    -------
    int
    """
    t0 = time.time()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(argv)
    run_setup.start_up(1)
    hp = run_setup.resolve(ALGO, args.env, args)
    settings = hp.settings
    if settings["normalize"] is not None:
        raise run_setup.fail("normalize is not supported by pretraining (set normalize: false)")
    spec = DemoSpec(args.env, settings["env_kwargs"], settings["env_wrapper"], args.expert)
    try:
        spec.check()
    except ValueError as e:
        raise run_setup.fail(str(e)) from e
    log_dir = run_setup.run_directory(args.log_dir, f"runs/pretrain_{args.seed}")
    demos, reused = load_or_collect(log_dir, spec, args.workers, progress=not args.no_progress)

    model = imitation_model(
        spec.env_id, spec.env_kwargs, settings["policy"], hp.algo_kwargs, args.seed
    )
    gamma, vf_coef = float(model.gamma), float(model.vf_coef)
    assert demos.reward is not None and demos.skipped is not None  # an expert's own episodes
    returns = returns_to_go(demos.reward, demos.instance, gamma)
    n_val = n_held_out(spec.suite_size, args.val_fraction)
    is_val = demos.instance >= spec.suite_size - n_val
    train, val = Samples.of(demos, ~is_val, returns), Samples.of(demos, is_val, returns)
    if len(train) == 0:
        raise run_setup.fail("no training samples (every training instance was skipped)")
    history, best_epoch = fit(
        model.policy,
        train,
        val if len(val) else None,
        epochs=args.epochs,
        batch_size=args.batch_size,
        lr=args.lr,
        vf_coef=vf_coef,
        seed=args.seed,
        progress=not args.no_progress,
    )
    record: dict[str, Any] = run_setup.record_header("training.pretrain", argv)
    record.update(
        {
            "algo": ALGO,
            "seed": args.seed,
            "env_id": spec.env_id,
            "env_kwargs": spec.env_kwargs,
            "env_wrapper": [list(w) for w in spec.wrappers],
            "hyperparams": hp.raw,
            "conf_file": hp.conf_file,
            "overrides": {"hyperparams": hp.overrides, "env_kwargs": hp.env_overrides},
            "suite": {"name": spec.suite, "size": spec.suite_size},
            "expert": spec.key()["expert"],
            "val_instances": [spec.suite_size - n_val, spec.suite_size],
            "n_instances": demos.n_instances,
            "n_samples": {"train": len(train), "val": len(val)},
            "skipped": {"count": len(demos.skipped), "instances": demos.skipped},
            "demos": {"path": DEMOS, "reused": reused},
            "uniform_accuracy": {
                "train": masked_uniform_accuracy(demos.masks[~is_val]),
                "val": masked_uniform_accuracy(demos.masks[is_val]) if len(val) else None,
            },
            "training": {
                "epochs": args.epochs,
                "batch_size": args.batch_size,
                "lr": args.lr,
                "gamma": gamma,
                "vf_coef": vf_coef,
                "loss": "ce + vf_coef * value_mse",
                "selection": "val_loss" if len(val) else "last",
            },
            "n_epochs": args.epochs,
            "epochs": history,
            "chosen_epoch": best_epoch,
            "versions": package_versions(),
            "torch_threads": torch.get_num_threads(),
        }
    )
    record["wall_time_s"] = time.time() - t0
    record["finished"] = utc_now()
    try:
        _write_outputs(model, log_dir, spec, args.seed, record)
    finally:
        env = model.get_env()
        if env is not None:
            env.close()
    _print_summary(record, log_dir)
    return 0


if __name__ == "__main__":
    sys.exit(
        run_setup.run_main(
            "python -m training.pretrain",
            main,
            "run the same command again (it reuses the demonstrations once all were collected)",
        )
    )

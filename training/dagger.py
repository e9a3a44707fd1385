r"""DAgger: a policy trained on the states it visits itself, labelled by a search expert.

Behaviour cloning (:mod:`training.pretrain`) learns from the expert's own states only,
so the clone's first mistakes take it where it has seen no data. DAgger (Ross, Gordon
and Bagnell, AISTATS 2011) plays the current policy and asks the expert what it would do
in each state the policy reaches, then retrains on everything gathered so far:

* round 0: the expert plays the first ``--first`` instances of the training suite (BC);
* round ``k >= 1``: the policy of round ``k - 1`` (its exported ``.npz``, the file that
  would be shipped) plays the next ``--per-round`` instances and takes its own actions;
  the expert labels every state (beta = 0 in the paper's mixture): the episode is
  :func:`attgym.rollout.play_episode`'s, the labels come from its ``on_step`` observer
  (:class:`ExpertLabels`);
* after each round the network is trained further (warm start) on all samples with the
  masked cross-entropy of :func:`training.imitation.fit` (``vf_coef = 0``: the critic is
  not trained), the epoch of lowest held-out loss kept (held out: the last
  ``--val-fraction`` of each round's instances), and the policy is scored on ``val``
  (:func:`training.curves.score`, against the stored feasible effort A*).

The expert is :class:`attgym.policies.RecedingBeamPolicy` with ``with_astar=True``: a
beam search of width ``--expert-width`` continued from the path taken, replanned at every
step and started from the cheaper of its plan and feasible effort A*'s (feasible by
construction, with the certified curve check; on ``val`` with width 8: feasible success
100% of A*'s instances, mean C1 ratio to A* 0.979, median 1.000). States where it knows
no feasible completion give no sample.

Run from the repository root::

    python -m training.dagger --conf-file training/hyperparams/maskable_ppo_slot.yml \
        --seed 0 --rounds 4 --first 1500 --per-round 750 --log-dir runs/dagger_0

The network, the environment (``env_kwargs``: suite, observation) and their overrides
are the hyperparameter block's, as in :mod:`training.train` (the shared set-up:
:mod:`training.run_setup`). Outputs in ``--log-dir``, written atomically after each
round; a rerun with the same settings resumes after the last finished round:

=========================  ================================================================
File                       Content
=========================  ================================================================
``samples_<k>.npz``        round ``k``'s states: ``obs``, ``masks``, expert ``actions``,
                           ``instance`` (the demonstrations file of
                           :class:`training.imitation.Demos`)
``round_<k>.zip``          the model after round ``k`` (``model.save``)
``round_<k>.npz``          its actor, weights only (``attgym evaluate --policy ...``)
``policy.npz``             the round selected on ``val`` (highest feasible success, then
                           lowest median ratio)
``eval/policies/``         ``policy_<steps>.npz``: round ``k``'s actor under the env steps
                           played so far, the layout of :mod:`training.train` runs, so
                           that :mod:`training.curves` draws DAgger's curve beside PPO's
``dagger.json``            settings, per-round counts, accuracies, val scores, wall times
=========================  ================================================================
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from attgym.io import atomic_path, atomic_write_json, utc_now
from attgym.policies import Policy, RecedingBeamPolicy, load_policy
from attgym.rollout import play_episode
from attgym.scenarios import get_suite
from attgym.scenarios.suites import SUITES
from training import run_setup
from training.envs import make_env
from training.export import export_npz, package_versions
from training.imitation import (
    ALGO,
    Demos,
    Samples,
    chunks,
    fit,
    imitation_model,
    n_held_out,
)

__all__ = ["Collected", "ExpertLabels", "collect", "label_episode", "main", "parse_args"]

RECORD = "dagger.json"
POLICY = "policy.npz"
FORMAT, FORMAT_VERSION = "attgym-dagger", 1


class ExpertLabels:
    """The ``on_step`` observer of :func:`attgym.rollout.play_episode` that labels states.

    At every step it asks the expert for its action in the state the player is in (the
    environment is still in it) and keeps the observation, the mask and that action
    where the expert's search knew a feasible completion (its ``fallbacks`` count did not
    grow).

    Parameters
    ----------
    expert : RecedingBeamPolicy
    env : gymnasium.Env
        The environment played; the expert reads its (unwrapped) state.
    plays : bool
        Whether the expert is the player itself (round 0): its chosen action is the
        label, and it is not asked twice.

    Attributes
    ----------
    obs : list of ndarray of float32, (obs_dim,)
    masks : list of ndarray of bool, (n_actions,)
    actions : list of int
        The labelled states and the expert's actions, in step order.
    """

    def __init__(self, expert: RecedingBeamPolicy, env: Any, *, plays: bool) -> None:
        self.expert = expert
        self.env = getattr(env, "unwrapped", env)
        self.plays = plays
        self._started = plays  # play_episode resets the expert when it plays
        self._fallbacks = expert.fallbacks
        self.obs: list[NDArray[np.float32]] = []
        self.masks: list[NDArray[np.bool_]] = []
        self.actions: list[int] = []

    def __call__(self, obs: NDArray[Any], mask: NDArray[Any], action: int) -> None:
        """Label the state ``obs`` (mask ``mask``) in which the player chose ``action``."""
        if not self._started:  # after env.reset, as a policy is reset
            self.expert.reset(self.env)
            self._started = True
        label = int(action) if self.plays else int(self.expert.act(obs, mask, self.env))
        if self.expert.fallbacks == self._fallbacks:
            self.obs.append(np.asarray(obs, dtype=np.float32).copy())
            self.masks.append(np.asarray(mask, dtype=bool).copy())
            self.actions.append(label)
        self._fallbacks = self.expert.fallbacks


def label_episode(
    env: Any, expert: RecedingBeamPolicy, student: Policy | None, index: int
) -> tuple[list[NDArray[np.float32]], list[NDArray[np.bool_]], list[int], bool, int]:
    """Play suite instance ``index``; label every state with the expert's action.

    The student acts (the expert where ``student`` is None), in
    :func:`attgym.rollout.play_episode` with an :class:`ExpertLabels` observer.

    Returns
    -------
    obs, masks, actions : list
        The labelled states (those where the expert's search knew a feasible
        completion) and the expert's actions.
    success : bool
        Whether the episode was a success.
    steps : int
        Its environment steps.
    """
    labels = ExpertLabels(expert, env, plays=student is None)
    player = expert if student is None else student
    ep = play_episode(player, env, options={"index": int(index)}, on_step=labels)
    return (
        labels.obs,
        labels.masks,
        labels.actions,
        bool(ep.info.get("is_success", False)),
        ep.n_steps,
    )


def _collect_chunk(
    task: tuple[str, dict[str, Any], list[int], str | None, int],
) -> list[tuple[int, tuple[Any, ...]]]:
    """One pool task: label a chunk of instances (one env, one expert, one student)."""
    env_id, env_kwargs, indices, student_path, width = task
    run_setup.start_up(1)
    env = make_env(env_id, env_kwargs)
    try:
        expert = RecedingBeamPolicy(width, str(env_kwargs.get("cost", "C1")), with_astar=True)
        student = None if student_path is None else load_policy(student_path)
        return [(i, label_episode(env, expert, student, i)) for i in indices]
    finally:
        env.close()


@dataclass
class Collected:
    """What one round's episodes gave (:func:`collect`).

    Attributes
    ----------
    demos : Demos
        The labelled states: ``obs`` (n, D) float32, ``masks`` (n, 52) bool, expert
        ``actions`` (n,) int64, ``instance`` (n,) int64.
    success : ndarray of bool, (n_instances,)
        Whether each episode was a success, in instance order.
    steps : int
        The environment steps played, labelled or not.
    """

    demos: Demos
    success: NDArray[np.bool_]
    steps: int


def collect(
    env_id: str,
    env_kwargs: Mapping[str, Any],
    indices: Sequence[int],
    student_path: str | None,
    width: int,
    workers: int,
) -> Collected:
    """Label the states of ``indices``' episodes (in a pool of ``workers`` processes).

    Raises
    ------
    RuntimeError
        If the expert labelled no state at all.
    """
    tasks = [(env_id, dict(env_kwargs), c, student_path, width) for c in chunks(indices, workers)]
    eps = [e for part in run_setup.pool_map(_collect_chunk, tasks, workers) for e in part]
    obs = [o for _, e in eps for o in e[0]]
    if not obs:
        raise RuntimeError(
            f"the expert labelled no state on instances {list(indices)[:3]}...: its search "
            "found no feasible completion anywhere (widen --expert-width)"
        )
    demos = Demos(
        np.stack(obs).astype(np.float32),
        np.asarray([a for _, e in eps for a in e[2]], dtype=np.int64),
        np.stack([m for _, e in eps for m in e[1]]).astype(bool),
        np.asarray([i for i, e in eps for _ in e[2]], dtype=np.int64),
    )
    success = np.asarray([e[3] for _, e in eps], dtype=bool)
    return Collected(demos, success, int(sum(e[4] for _, e in eps)))


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Parse the command line (see ``python -m training.dagger --help``)."""
    p = argparse.ArgumentParser(
        prog="python -m training.dagger",
        description="DAgger: train a MaskablePPO policy network on its own states, labelled "
        "by a receding-horizon beam search (attgym.policies.RecedingBeamPolicy).",
    )
    run_setup.add_run_arguments(
        p, log_dir="runs/dagger_<seed>", conf_file=f"training/hyperparams/{ALGO}.yml"
    )
    p.add_argument("--rounds", type=int, default=4, help="rounds after the first (default 4)")
    p.add_argument("--first", type=int, default=1500, help="instances of round 0 (default 1500)")
    p.add_argument("--per-round", type=int, default=750, help="instances per later round")
    p.add_argument("--expert-width", type=int, default=8, help="the expert's beam width (8)")
    run_setup.add_fit_arguments(p)
    p.add_argument("--val-suite", default="val", help="suite scored after each round (val)")
    p.add_argument("--val-size", type=int, default=None, help="its size (default the suite's)")
    args = p.parse_args(argv)
    run_setup.check_fit_arguments(p, args)
    for opt in ("first", "per_round", "expert_width"):
        if getattr(args, opt) < 1:
            p.error(f"--{opt.replace('_', '-')} must be at least 1, got {getattr(args, opt)}")
    if args.rounds < 0:
        p.error(f"--rounds must be at least 0, got {args.rounds}")
    if args.val_suite not in SUITES or args.val_suite == "test" or args.val_suite == "hard":
        p.error(f"--val-suite {args.val_suite!r}: use a model-selection suite, e.g. 'val'")
    return args


def _selected(rounds: Sequence[Mapping[str, Any]]) -> int:
    """The round chosen on the val suite: highest success, then lowest median ratio."""

    def key(k: int) -> tuple[float, float]:
        s = rounds[k]["val"]
        med = s["median_ratio"]
        return (-float(s["success"]), math.inf if med is None else float(med))

    return min(range(len(rounds)), key=key)


def _settings(args: argparse.Namespace, raw: Mapping[str, Any]) -> dict[str, Any]:
    """What defines a DAgger run (``dagger.json``'s ``settings``; a rerun must match)."""
    key = {
        "format": FORMAT, "format_version": FORMAT_VERSION, "env_id": args.env,
        "hyperparams": raw, "seed": args.seed, "first": args.first,
        "per_round": args.per_round, "expert": f"receding-beam{args.expert_width}-astar",
        "epochs": args.epochs, "batch_size": args.batch_size, "lr": args.lr,
        "val_fraction": args.val_fraction,
        "val": {"suite": args.val_suite, "size": args.val_size},
    }  # fmt: skip
    return _json(key)


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    from sb3_contrib import MaskablePPO

    from attgym.benchmark.references import load_reference
    from training.curves import score

    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(argv)
    run_setup.start_up(1)
    hp = run_setup.resolve(ALGO, args.env, args)
    env_kwargs = dict(hp.settings["env_kwargs"])
    suite = str(env_kwargs.get("suite") or "train")
    size = int(env_kwargs.get("suite_size") or SUITES[suite].default_size)
    need = args.first + args.rounds * args.per_round
    if need > size:
        raise run_setup.fail(
            f"--first {args.first} + --rounds {args.rounds} x --per-round "
            f"{args.per_round} = {need} instances, the training suite has suite_size={size}: "
            f"raise it (--env-kwargs suite_size:{need}) or play fewer"
        )
    workers = args.workers or (os.cpu_count() or 1)
    log_dir = run_setup.run_directory(args.log_dir, f"runs/dagger_{args.seed}")
    key = _settings(args, hp.raw)
    path = log_dir / RECORD
    record: dict[str, Any] = run_setup.resume_record(path, key) or {"settings": key, "rounds": []}
    model = imitation_model(args.env, env_kwargs, hp.settings["policy"], hp.algo_kwargs, args.seed)
    done = len(record["rounds"])
    if done:
        model.policy.load_state_dict(
            MaskablePPO.load(log_dir / f"round_{done - 1}.zip", device="cpu").policy.state_dict()
        )
    val = get_suite(args.val_suite, size=args.val_size)
    reference = load_reference(val)
    parts = [Demos.load(log_dir / f"samples_{k}.npz") for k in range(done)]
    steps_total = record["rounds"][-1]["env_steps_total"] if done else 0
    for k in range(done, args.rounds + 1):
        t0 = time.time()
        lo = 0 if k == 0 else args.first + (k - 1) * args.per_round
        n = args.first if k == 0 else args.per_round
        student = None if k == 0 else str(log_dir / f"round_{k - 1}.npz")
        got = collect(args.env, env_kwargs, range(lo, lo + n), student, args.expert_width, workers)
        got.demos.save(log_dir / f"samples_{k}.npz")
        parts.append(got.demos)
        t1 = time.time()
        held = np.concatenate(
            [
                d.instance >= (lo_k + n_k - n_held_out(n_k, args.val_fraction))
                for d, (lo_k, n_k) in zip(parts, _spans(args, k), strict=True)
            ]
        )
        every = Demos.concatenate(parts)
        history, best = fit(
            model.policy, Samples.of(every, ~held), Samples.of(every, held) if held.any() else None,
            epochs=args.epochs, batch_size=args.batch_size, lr=args.lr, vf_coef=0.0,
            seed=args.seed + 1000 * k,
        )  # fmt: skip
        with atomic_path(log_dir / f"round_{k}.zip") as tmp:
            model.save(tmp)
        npz = log_dir / f"round_{k}.npz"
        meta = {"seed": args.seed, "dagger": {"round": k, "log_dir": str(log_dir)}}
        export_npz(model, npz, env_id=args.env, env_kwargs=env_kwargs, algo=ALGO, meta=meta)
        t2 = time.time()
        scored = score(npz, val, reference)
        chosen = history[best]
        record["rounds"].append(
            {
                "round": k,
                "instances": [lo, lo + n],
                "student": student,
                "episode_success": float(got.success.mean()),
                "samples": len(got.demos),
                "samples_total": len(every),
                "env_steps": got.steps,
                "env_steps_total": steps_total + got.steps,
                "epoch": best,
                "accuracy": {
                    "train": chosen["train"]["accuracy"],
                    "held_out": None if chosen["val"] is None else chosen["val"]["accuracy"],
                },
                "val": scored,
                "wall_time_s": {"collect": t1 - t0, "fit": t2 - t1, "score": time.time() - t2},
            }
        )
        steps_total = record["rounds"][-1]["env_steps_total"]
        # the learning-curve layout of training.train runs (training.curves reads it)
        ckpt = log_dir / "eval" / "policies" / f"policy_{steps_total}.npz"
        ckpt.parent.mkdir(parents=True, exist_ok=True)
        _copy(npz, ckpt)
        sel = _selected(record["rounds"])
        _copy(log_dir / f"round_{sel}.npz", log_dir / POLICY)
        record.update(
            selected_round=sel,
            command=run_setup.command_line("training.dagger", argv),
            versions=package_versions(),
            updated=utc_now(),
        )
        atomic_write_json(path, record)
        r = record["rounds"][-1]
        acc = r["accuracy"]["held_out"]
        print(
            f"round {k}: {r['samples']} samples ({r['samples_total']} in all), episode "
            f"success {r['episode_success']:.1%}, held-out accuracy "
            f"{'-' if acc is None else f'{acc:.1%}'}; {args.val_suite}: feasible success "
            f"{_fmt(scored['success'], '.1%')}, median ratio {_fmt(scored['median_ratio'], '.3f')}",
            flush=True,
        )
    print(f"selected round {record['selected_round']}: {log_dir / POLICY}")
    return 0


def _copy(src: Path, dst: Path) -> None:
    """Copy ``src`` to ``dst`` atomically."""
    with atomic_path(dst) as tmp:
        shutil.copyfile(src, tmp)


def _spans(args: argparse.Namespace, k: int) -> list[tuple[int, int]]:
    """``(first index, count)`` of the instances of rounds ``0..k``."""
    out = [(0, args.first)]
    out += [(args.first + (r - 1) * args.per_round, args.per_round) for r in range(1, k + 1)]
    return out


def _fmt(x: float | None, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def _json(obj: Any) -> Any:
    return json.loads(json.dumps(obj, sort_keys=True, default=str))


if __name__ == "__main__":
    sys.exit(
        run_setup.run_main(
            "python -m training.dagger",
            main,
            "run the same command again to resume after the last finished round",
        )
    )

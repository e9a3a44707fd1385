r"""DAgger: a policy trained on the states it visits itself, labelled by a search expert.

Behaviour cloning (:mod:`training.pretrain`) learns from the expert's own states only,
so the clone's first mistakes take it where it has seen no data. DAgger (Ross, Gordon
and Bagnell, AISTATS 2011) plays the current policy and asks the expert what it would do
in each state the policy reaches, then retrains on everything gathered so far:

* round 0: the expert plays the first ``--first`` instances of the training suite (BC);
* round ``k >= 1``: the policy of round ``k - 1`` (its exported ``.npz``, the file that
  would be shipped) plays the next ``--per-round`` instances and takes its own actions;
  the expert labels every state (beta = 0 in the paper's mixture);
* after each round the network is trained further (warm start) on all samples with the
  masked cross-entropy of :func:`training.pretrain.fit` (``vf_coef = 0``: the critic is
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
are the hyperparameter block's, as in :mod:`training.train`. Outputs in ``--log-dir``,
written atomically after each round; a rerun with the same settings resumes after the
last finished round:

=========================  ================================================================
File                       Content
=========================  ================================================================
``samples_<k>.npz``        round ``k``'s states: ``obs``, ``masks``, expert ``actions``,
                           ``instance``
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
import multiprocessing
import shlex
import shutil
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from torch.distributions import Distribution

from attgym.envs import ENV_ID_V1, register_envs
from attgym.io import atomic_path, atomic_write_json, utc_now
from attgym.policies import Policy, RecedingBeamPolicy, load_policy
from attgym.scenarios import get_suite
from attgym.scenarios.suites import SUITES
from attgym.threads import set_thread_budget
from training.envs import make_env
from training.export import export_npz, package_versions
from training.pretrain import ALGO, DemoSpec, _Data, _make_model, _n_val, fit
from training.utils import prepare_hyperparams, resolve_hyperparams

__all__ = ["collect", "label_episode", "main", "parse_args"]

RECORD = "dagger.json"
POLICY = "policy.npz"
FORMAT, FORMAT_VERSION = "attgym-dagger", 1


def label_episode(
    env: Any, expert: RecedingBeamPolicy, student: Policy | None, index: int
) -> tuple[list[NDArray[np.float32]], list[NDArray[np.bool_]], list[int], bool, int]:
    """Play suite instance ``index``; label every state with the expert's action.

    The student acts (the expert where ``student`` is None). Returns the observations,
    masks and expert actions of the labelled states (those where the expert's search
    knew a feasible completion), whether the episode was a success, and its steps.
    """
    obs, info = env.reset(options={"index": int(index)})
    expert.reset(env)
    if student is not None:
        student.reset(env)
    observations, masks, actions = [], [], []
    steps = 0
    while True:
        mask = np.asarray(info["action_mask"], dtype=bool)
        before = expert.fallbacks
        a_exp = expert.act(obs, mask, env)
        if expert.fallbacks == before:
            observations.append(np.asarray(obs, dtype=np.float32))
            masks.append(mask)
            actions.append(a_exp)
        a = a_exp if student is None else student.act(obs, mask, env)
        obs, _, terminated, truncated, info = env.step(a)
        steps += 1
        if terminated or truncated:
            return observations, masks, actions, bool(info.get("is_success", False)), steps


def _collect_chunk(
    task: tuple[str, dict[str, Any], list[int], str | None, int],
) -> list[tuple[int, tuple[Any, ...]]]:
    """One pool task: label a chunk of instances (one env, one expert, one student)."""
    env_id, env_kwargs, indices, student_path, width = task
    register_envs()
    set_thread_budget(1)
    env = make_env(env_id, env_kwargs)
    try:
        expert = RecedingBeamPolicy(width, str(env_kwargs.get("cost", "C1")), with_astar=True)
        student = None if student_path is None else load_policy(student_path)
        return [(i, label_episode(env, expert, student, i)) for i in indices]
    finally:
        env.close()


def collect(
    env_id: str,
    env_kwargs: Mapping[str, Any],
    indices: Sequence[int],
    student_path: str | None,
    width: int,
    workers: int,
) -> dict[str, NDArray[Any]]:
    """Label the states of ``indices``' episodes (in a pool of ``workers`` processes).

    Returns
    -------
    dict
        ``obs`` (n, D) float32, ``masks`` (n, 52) bool, ``actions`` (n,) int64,
        ``instance`` (n,) int64, ``success`` (one bool per instance, in order) and
        ``steps`` (the env steps played, labelled or not).
    """
    size = max(1, min(25, math.ceil(len(indices) / (4 * max(workers, 1)))))
    chunks = [list(indices[k : k + size]) for k in range(0, len(indices), size)]
    tasks = [(env_id, dict(env_kwargs), c, student_path, width) for c in chunks]
    if workers <= 1:
        parts = list(map(_collect_chunk, tasks))
    else:
        with multiprocessing.Pool(workers) as pool:
            parts = list(pool.imap(_collect_chunk, tasks))
    eps = [e for part in parts for e in part]
    obs = [o for _, e in eps for o in e[0]]
    if not obs:
        raise RuntimeError(
            f"the expert labelled no state on instances {list(indices)[:3]}...: its search "
            "found no feasible completion anywhere (widen --expert-width)"
        )
    return {
        "obs": np.stack(obs).astype(np.float32),
        "masks": np.stack([m for _, e in eps for m in e[1]]).astype(bool),
        "actions": np.asarray([a for _, e in eps for a in e[2]], dtype=np.int64),
        "instance": np.asarray([i for i, e in eps for _ in e[2]], dtype=np.int64),
        "success": np.asarray([e[3] for _, e in eps], dtype=bool),
        "steps": np.asarray(sum(e[4] for _, e in eps), dtype=np.int64),
    }


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Parse the command line (see ``python -m training.dagger --help``)."""
    p = argparse.ArgumentParser(
        prog="python -m training.dagger",
        description="DAgger: train a MaskablePPO policy network on its own states, labelled "
        "by a receding-horizon beam search (attgym.policies.RecedingBeamPolicy).",
    )
    p.add_argument("--env", default=ENV_ID_V1, help=f"environment id (default {ENV_ID_V1})")
    p.add_argument("--conf-file", "-conf", default=None, help="hyperparameter YAML")
    p.add_argument("--hyperparams", "-params", nargs="+", default=None, metavar="KEY:VALUE")
    p.add_argument("--env-kwargs", nargs="+", default=None, metavar="KEY:VALUE")
    p.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    p.add_argument("--log-dir", "-f", default=None, help="output directory (runs/dagger_<seed>)")
    p.add_argument("--rounds", type=int, default=4, help="rounds after the first (default 4)")
    p.add_argument("--first", type=int, default=1500, help="instances of round 0 (default 1500)")
    p.add_argument("--per-round", type=int, default=750, help="instances per later round")
    p.add_argument("--expert-width", type=int, default=8, help="the expert's beam width (8)")
    p.add_argument("--epochs", type=int, default=30, help="epochs per round (default 30)")
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate (default 1e-3)")
    p.add_argument("--val-fraction", type=float, default=0.1)
    p.add_argument("--val-suite", default="val", help="suite scored after each round (val)")
    p.add_argument("--val-size", type=int, default=None, help="its size (default the suite's)")
    p.add_argument("--workers", type=int, default=None, help="processes (default cpu count)")
    args = p.parse_args(argv)
    for opt in ("first", "per_round", "expert_width", "epochs", "batch_size"):
        if getattr(args, opt) < 1:
            p.error(f"--{opt.replace('_', '-')} must be at least 1, got {getattr(args, opt)}")
    if args.rounds < 0:
        p.error(f"--rounds must be at least 0, got {args.rounds}")
    if not 0.0 <= args.val_fraction < 1.0:
        p.error(f"--val-fraction must lie in [0, 1), got {args.val_fraction}")
    if not args.lr > 0.0:
        p.error(f"--lr must be positive, got {args.lr}")
    if args.workers is not None and args.workers < 1:
        p.error(f"--workers must be at least 1, got {args.workers}")
    if args.val_suite not in SUITES or args.val_suite == "test" or args.val_suite == "hard":
        p.error(f"--val-suite {args.val_suite!r}: use a model-selection suite, e.g. 'val'")
    return args


def _tensors(data: Mapping[str, NDArray[Any]], rows: NDArray[np.bool_]) -> _Data:
    n = int(rows.sum())
    return _Data(
        torch.as_tensor(data["obs"][rows]),
        torch.as_tensor(data["actions"][rows]),
        torch.as_tensor(data["masks"][rows]),
        torch.zeros(n),
    )


def _selected(rounds: Sequence[Mapping[str, Any]]) -> int:
    """The round chosen on the val suite: highest success, then lowest median ratio."""

    def key(k: int) -> tuple[float, float]:
        s = rounds[k]["val"]
        med = s["median_ratio"]
        return (-float(s["success"]), math.inf if med is None else float(med))

    return min(range(len(rounds)), key=key)


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    from sb3_contrib import MaskablePPO

    from attgym.benchmark.runner import load_reference
    from training.curves import score

    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(argv)
    Distribution.set_default_validate_args(False)
    set_thread_budget(1)
    register_envs()
    raw, _, _ = resolve_hyperparams(
        ALGO, args.env, args.conf_file, args.hyperparams, args.env_kwargs
    )
    algo_kwargs, settings = prepare_hyperparams(raw)
    env_kwargs = dict(settings["env_kwargs"])
    suite = str(env_kwargs.get("suite") or "train")
    size = int(env_kwargs.get("suite_size") or SUITES[suite].default_size)
    need = args.first + args.rounds * args.per_round
    if need > size:
        raise SystemExit(
            f"error: --first {args.first} + --rounds {args.rounds} x --per-round "
            f"{args.per_round} = {need} instances, the training suite has suite_size={size}: "
            f"raise it (--env-kwargs suite_size:{need}) or play fewer"
        )
    workers = args.workers or multiprocessing.cpu_count()
    log_dir = Path(args.log_dir or f"runs/dagger_{args.seed}")
    log_dir.mkdir(parents=True, exist_ok=True)
    key = {
        "format": FORMAT, "format_version": FORMAT_VERSION, "env_id": args.env,
        "hyperparams": raw, "seed": args.seed, "first": args.first,
        "per_round": args.per_round, "expert": f"receding-beam{args.expert_width}-astar",
        "epochs": args.epochs, "batch_size": args.batch_size, "lr": args.lr,
        "val_fraction": args.val_fraction,
        "val": {"suite": args.val_suite, "size": args.val_size},
    }  # fmt: skip
    key = _json(key)
    record: dict[str, Any] = {"settings": key, "rounds": []}
    path = log_dir / RECORD
    if path.is_file():
        old = json.loads(path.read_text("utf-8"))
        if old.get("settings") != key:
            raise SystemExit(
                f"error: {path} was written with other settings; use another --log-dir or delete it"
            )
        record = old
    model = _make_model(DemoSpec(args.env, env_kwargs), settings, algo_kwargs, args.seed)
    done = len(record["rounds"])
    if done:
        model.policy.load_state_dict(
            MaskablePPO.load(log_dir / f"round_{done - 1}.zip", device="cpu").policy.state_dict()
        )
    val = get_suite(args.val_suite, size=args.val_size)
    reference = load_reference(val)
    data: dict[str, list[NDArray[Any]]] = {k: [] for k in ("obs", "actions", "masks", "instance")}
    for k in range(done):
        with np.load(log_dir / f"samples_{k}.npz", allow_pickle=False) as f:
            for name in data:
                data[name].append(f[name])
    steps_total = record["rounds"][-1]["env_steps_total"] if done else 0
    for k in range(done, args.rounds + 1):
        t0 = time.time()
        lo = 0 if k == 0 else args.first + (k - 1) * args.per_round
        n = args.first if k == 0 else args.per_round
        student = None if k == 0 else str(log_dir / f"round_{k - 1}.npz")
        got = collect(args.env, env_kwargs, range(lo, lo + n), student, args.expert_width, workers)
        with atomic_path(log_dir / f"samples_{k}.npz") as tmp, open(tmp, "wb") as fh:
            np.savez_compressed(
                fh, obs=got["obs"], actions=got["actions"], masks=got["masks"],
                instance=got["instance"],
            )  # fmt: skip
        for name in data:
            data[name].append(got[name])
        t1 = time.time()
        held = np.concatenate(
            [
                inst >= (lo_k + n_k - _n_val(n_k, args.val_fraction))
                for inst, (lo_k, n_k) in zip(data["instance"], _spans(args, k), strict=True)
            ]
        )
        allp = {name: np.concatenate(v) for name, v in data.items()}
        history, best = fit(
            model.policy, _tensors(allp, ~held), _tensors(allp, held) if held.any() else None,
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
                "episode_success": float(got["success"].mean()),
                "samples": int(got["actions"].size),
                "samples_total": int(allp["actions"].size),
                "env_steps": int(got["steps"]),
                "env_steps_total": steps_total + int(got["steps"]),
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
            command=" ".join(shlex.quote(a) for a in ["python", "-m", "training.dagger", *argv]),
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
    sys.exit(main())

"""Behaviour cloning of an expert (effort A* by default) into a MaskablePPO policy.

The clone initialises RL fine-tuning.

Run from the repository root::

    python -m training.pretrain --seed 0                       # -> runs/pretrain_0/
    python -m training.train --init-from runs/pretrain_0/pretrained.zip --seed 0

Only ``--algo maskable_ppo`` is supported. The hyperparameter block, its overrides
(``--conf-file``, ``--hyperparams``, ``--env-kwargs``) and their parsing are those of
:mod:`training.train`, so the environment (``env_kwargs``: the training suite,
``suite_size``, ``cost``, ``mask_visited``, ``turn_features``, ...) and the network
(``policy``, ``policy_kwargs``) are the training run's.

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

    Each step gives a sample: the float32 observation, the action, the action mask, the
    instance index and the reward. Instances where the expert fails
    (:class:`attgym.planning.PlanningError`, :class:`attgym.policies.PolicyError`, or an
    episode that is not a success: in v1 one that does not reach the goal on a feasible
    trajectory) are skipped and counted. Instances are played in chunks by a
    ``multiprocessing`` pool.
    The demonstrations are cached in the log directory (``demos.npz`` and its sidecar
    ``demos.json``: env id and kwargs, wrappers, suite, expert, package versions, SHA-256
    of the ``.npz``) and reused by a later run whose settings match.

Training
    The model is built as :func:`training.train.main` builds a new run
    (:func:`training.train.build_model`). The actor is trained with the masked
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
import copy
import functools
import json
import math
import multiprocessing
import os
import shlex
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from sb3_contrib import MaskablePPO
from stable_baselines3.common.vec_env import DummyVecEnv
from torch.distributions import Distribution
from tqdm.auto import tqdm

from attgym.envs import ENV_ID_V1, register_envs
from attgym.io import AtomicGroup, atomic_path, atomic_write_json, sha256_file, utc_now
from attgym.io import sha256_file as _sha256  # noqa: F401 (re-exported for old callers)
from attgym.planning import PlanningError
from attgym.policies import AStarPolicy, FeasibleRolloutPolicy, Policy, PolicyError
from attgym.rollout import play_episode
from attgym.scenarios.suites import SUITES
from attgym.threads import set_thread_budget
from training.envs import make_env
from training.export import export_npz, package_versions
from training.utils import HYPERPARAMS_DIR, build_model, prepare_hyperparams, resolve_hyperparams

__all__ = [
    "DemoSpec",
    "Demos",
    "collect_demonstrations",
    "evaluate",
    "fit",
    "load_or_collect",
    "main",
    "masked_uniform_accuracy",
    "parse_args",
    "returns_to_go",
]

ALGO = "maskable_ppo"
DEMOS, DEMOS_META = "demos.npz", "demos.json"
PRETRAINED, PRETRAINED_POLICY, RECORD = "pretrained.zip", "pretrained_policy.npz", "pretrain.json"
DEMOS_FORMAT, DEMOS_VERSION = "attgym-bc-demos", 1

#: Names of the ``--expert`` choices.
EXPERTS = ("astar", "rollout-feasible", "beam", "best-known")

#: :func:`attgym.planning.plan` method of each planner expert.
_PLANNER_METHODS = {"astar": "effort", "beam": "beam", "best-known": "best"}

#: Most instances per task of the collection pool.
CHUNK_SIZE = 25

#: Samples per forward pass when evaluating a whole data set.
EVAL_BATCH = 4096


# --------------------------------------------------------------------------- demonstrations


@dataclass(frozen=True)
class DemoSpec:
    """What defines a set of demonstrations (and the cache key of ``demos.npz``).

    Parameters
    ----------
    env_id : str
    env_kwargs : dict
        The training environment's arguments (suite mode).
    wrappers : list of (str, dict)
        The training-only wrappers (``env_wrapper``), e.g. reward shaping.
    expert : {"astar", "rollout-feasible", "beam", "best-known"}
        Who demonstrates (:data:`EXPERTS`, see the module doc).
    """

    env_id: str
    env_kwargs: dict[str, Any]
    wrappers: list[tuple[str, dict[str, Any]]] = field(default_factory=list)
    expert_name: str = "astar"

    @property
    def suite(self) -> str:
        """Suite name of the training instances."""
        return str(self.env_kwargs.get("suite") or "train")

    @property
    def suite_size(self) -> int:
        """Number of training instances (the env's ``suite_size``, or the suite's default)."""
        size = self.env_kwargs.get("suite_size")
        return int(size) if size is not None else SUITES[self.suite].default_size

    @property
    def cost(self) -> str:
        """Effort A*'s priority: the environment's reward cost."""
        return str(self.env_kwargs.get("cost", "C1"))

    def check(self) -> None:
        """Refuse settings that have no demonstration by the expert."""
        if self.expert_name not in EXPERTS:
            raise ValueError(f"expert {self.expert_name!r}: use one of {list(EXPERTS)}")
        if self.expert_name == "rollout-feasible" and not (
            self.env_id == ENV_ID_V1 and self.env_kwargs.get("feasibility_features")
        ):
            raise ValueError(
                f"expert 'rollout-feasible' reads the feasibility hint of {ENV_ID_V1} with "
                f"feasibility_features=True; got env {self.env_id!r} with feasibility_features="
                f"{self.env_kwargs.get('feasibility_features')!r} (pass --env {ENV_ID_V1} and "
                "--env-kwargs feasibility_features:True, or use its hyperparameter block)"
            )
        if self.cost == "metric":
            raise ValueError(
                "env_kwargs cost='metric': behaviour cloning needs a fitted cost (effort A* "
                "and the rollout hint rank by it), one of "
                "a cost C0, C1 or C2 (pass e.g. --env-kwargs cost:C1)"
            )
        for key in ("index", "scenario"):
            if self.env_kwargs.get(key) is not None:
                raise ValueError(f"env_kwargs {key}=...: pretraining needs suite mode")
        if self.suite not in SUITES:
            raise ValueError(f"unknown suite {self.suite!r} (one of {sorted(SUITES)})")

    def expert(self) -> Policy:
        """The expert: effort A* with the environment's cost and ``eta``, or the hint."""
        if self.expert_name == "rollout-feasible":
            return FeasibleRolloutPolicy()
        method = _PLANNER_METHODS[self.expert_name]
        return AStarPolicy(method, self.cost, eta=self.env_kwargs.get("eta"))

    def expert_key(self) -> dict[str, Any]:
        """JSON description of the expert (part of :meth:`key`)."""
        if self.expert_name == "rollout-feasible":
            return {"policy": "FeasibleRolloutPolicy"}
        return {
            "policy": "AStarPolicy",
            "method": _PLANNER_METHODS[self.expert_name],
            "cost": self.cost,
            "eta": self.env_kwargs.get("eta"),
        }

    def key(self) -> dict[str, Any]:
        """JSON cache key: env, wrappers, suite, expert and package versions."""
        key = {
            "format": DEMOS_FORMAT,
            "format_version": DEMOS_VERSION,
            "env_id": self.env_id,
            "env_kwargs": self.env_kwargs,
            "env_wrapper": [list(w) for w in self.wrappers],
            "suite": self.suite,
            "suite_size": self.suite_size,
            "expert": self.expert_key(),
            "versions": package_versions(),
        }
        return json.loads(json.dumps(key, sort_keys=True))


@dataclass
class Demos:
    """Demonstration samples, one per step, episodes contiguous and in instance order.

    Attributes
    ----------
    obs : ndarray of float32, (n, obs_dim)
    actions : ndarray of int64, (n,)
    masks : ndarray of bool, (n, n_actions)
        The action mask at each observation (``info["action_mask"]``).
    instance : ndarray of int64, (n,)
        Suite index of each sample's episode.
    reward : ndarray of float64, (n,)
        Reward of the step (of the training env, wrappers included).
    skipped : list of dict
        ``{"index", "reason"}`` of each instance where A* failed.
    """

    obs: NDArray[np.float32]
    actions: NDArray[np.int64]
    masks: NDArray[np.bool_]
    instance: NDArray[np.int64]
    reward: NDArray[np.float64]
    skipped: list[dict[str, Any]]

    @property
    def n_instances(self) -> int:
        """Instances with a demonstration."""
        return int(np.unique(self.instance).size)

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the arrays (``numpy.savez_compressed``, no pickle) to ``path`` (not atomically)."""
        with open(path, "wb") as f:
            np.savez_compressed(
                f,
                obs=self.obs,
                actions=self.actions,
                masks=self.masks,
                instance=self.instance,
                reward=self.reward,
                skipped_index=np.array([s["index"] for s in self.skipped], dtype=np.int64),
                skipped_reason=np.array([s["reason"] for s in self.skipped], dtype=str),
            )

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Demos:
        """Read a file written by :meth:`save`."""
        with np.load(path, allow_pickle=False) as f:
            skipped = [
                {"index": int(i), "reason": str(r)}
                for i, r in zip(f["skipped_index"], f["skipped_reason"], strict=True)
            ]
            return cls(f["obs"], f["actions"], f["masks"], f["instance"], f["reward"], skipped)


_Episode = tuple[NDArray[np.float32], NDArray[np.int64], NDArray[np.bool_], NDArray[np.float64]]


def _play(env: Any, expert: Policy, index: int) -> _Episode | str:
    """One expert episode on suite instance ``index``: its arrays, or why it failed."""
    ep = play_episode(
        expert, env, options={"index": int(index)}, record=True, catch=(PlanningError, PolicyError)
    )
    if ep.error is not None:
        return f"{type(ep.error).__name__}: {ep.error}"
    info = ep.info
    if not info.get("is_success", False):
        if info.get("reached_goal", False):
            return f"{expert.name}: the trajectory reached the goal but is not feasible"
        return f"{expert.name}: the path did not reach the goal in {ep.n_steps} steps"
    assert ep.obs is not None and ep.actions is not None and ep.masks is not None
    assert ep.rewards is not None
    return ep.obs, ep.actions, ep.masks, ep.rewards


def _collect_chunk(task: tuple[DemoSpec, list[int]]) -> list[tuple[int, _Episode | str]]:
    """Play the expert on the instances of one chunk (a pool task; one env per chunk)."""
    spec, indices = task
    env = make_env(spec.env_id, spec.env_kwargs, wrappers=spec.wrappers)
    try:
        expert = spec.expert()
        return [(i, _play(env, expert, i)) for i in indices]
    finally:
        env.close()


def _chunks(indices: Sequence[int], workers: int) -> list[list[int]]:
    """Split ``indices`` in chunks of at most :data:`CHUNK_SIZE`, about 4 per worker."""
    size = max(1, min(CHUNK_SIZE, math.ceil(len(indices) / (4 * max(workers, 1)))))
    return [list(indices[k : k + size]) for k in range(0, len(indices), size)]


def _run_chunks(
    chunks: list[list[int]], spec: DemoSpec, workers: int
) -> Iterator[list[tuple[int, _Episode | str]]]:
    """Results of :func:`_collect_chunk` in chunk order, in-process or in a pool."""
    tasks = [(spec, c) for c in chunks]
    if workers <= 1:
        yield from map(_collect_chunk, tasks)
        return
    with multiprocessing.Pool(workers) as pool:
        yield from pool.imap(_collect_chunk, tasks)


def collect_demonstrations(
    spec: DemoSpec,
    indices: Sequence[int] | None = None,
    workers: int | None = None,
    progress: bool = False,
) -> Demos:
    """Play the expert once on each training instance and record every step.

    Parameters
    ----------
    spec : DemoSpec
    indices : sequence of int, optional
        Suite indices; default all of ``range(spec.suite_size)``.
    workers : int, optional
        Pool processes; default ``os.cpu_count()``, capped at the number of chunks
        (1: in this process).
    progress : bool
        Show a tqdm bar over the instances.

    Returns
    -------
    Demos
        Samples in instance order; failed instances listed in ``skipped``.

    Raises
    ------
    ValueError
        If the settings are refused (:meth:`DemoSpec.check`) or no instance succeeds.
    """
    spec.check()
    todo = list(range(spec.suite_size)) if indices is None else [int(i) for i in indices]
    w0 = workers if workers is not None else (os.cpu_count() or 1)
    chunks = _chunks(todo, w0)
    n_workers = max(1, min(w0, len(chunks)))
    parts: list[_Episode] = []
    instance: list[NDArray[np.int64]] = []
    skipped: list[dict[str, Any]] = []
    desc = f"{spec.expert_name} demos"
    with tqdm(total=len(todo), unit="instance", disable=not progress, desc=desc) as bar:
        for results in _run_chunks(chunks, spec, n_workers):
            for i, ep in results:
                if isinstance(ep, str):
                    skipped.append({"index": i, "reason": ep})
                else:
                    parts.append(ep)
                    instance.append(np.full(len(ep[1]), i, dtype=np.int64))
            bar.update(len(results))
    if not parts:
        raise ValueError(
            f"{spec.expert_name} failed on all {len(todo)} instances; no demonstrations"
        )
    obs, actions, masks, reward = (np.concatenate(x) for x in zip(*parts, strict=True))
    return Demos(obs, actions, masks, np.concatenate(instance), reward, skipped)


def _cached(log_dir: Path, key: Mapping[str, Any]) -> Demos | None:
    """The cached demonstrations if ``demos.json`` matches ``key`` and ``demos.npz``."""
    meta_path, path = log_dir / DEMOS_META, log_dir / DEMOS
    if not (meta_path.is_file() and path.is_file()):
        return None
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except json.JSONDecodeError:
        return None
    if meta.get("key") != key or meta.get("sha256") != sha256_file(path):
        return None
    return Demos.load(path)


def load_or_collect(
    log_dir: str | os.PathLike[str],
    spec: DemoSpec,
    workers: int | None = None,
    progress: bool = False,
) -> tuple[Demos, bool]:
    """The demonstrations of ``spec``: from the cache in ``log_dir``, or collected and cached.

    Parameters
    ----------
    log_dir : path-like
        Holds ``demos.npz`` and ``demos.json`` (written together, atomically).
    spec : DemoSpec
    workers : int, optional
        See :func:`collect_demonstrations`.
    progress : bool

    Returns
    -------
    demos : Demos
    reused : bool
        Whether the cache was used.
    """
    log_dir = Path(log_dir)
    key = spec.key()
    demos = _cached(log_dir, key)
    if demos is not None:
        return demos, True
    t0 = time.perf_counter()
    demos = collect_demonstrations(spec, workers=workers, progress=progress)
    with AtomicGroup() as group:
        tmp = group.stage(log_dir / DEMOS)
        demos.save(tmp)
        meta = {
            "key": key,
            "sha256": sha256_file(tmp),
            "n_instances": demos.n_instances,
            "n_samples": len(demos.actions),
            "skipped": demos.skipped,
            "wall_time_s": time.perf_counter() - t0,
            "created": utc_now(),
        }
        group.stage(log_dir / DEMOS_META).write_text(json.dumps(meta, indent=2), "utf-8")
    return demos, False


def returns_to_go(
    reward: NDArray[np.floating[Any]], instance: NDArray[np.integer[Any]], gamma: float
) -> NDArray[np.float64]:
    """Discounted return from each step to the end of its episode.

    Parameters
    ----------
    reward : ndarray, (n,)
    instance : ndarray of int, (n,)
        Episode label of each step; episodes are contiguous runs of one label.
    gamma : float

    Returns
    -------
    ndarray of float64, (n,)
        ``G_t = r_t + gamma G_{t+1}``, ``G = 0`` after an episode's last step (A*'s
        episodes end at the goal: terminated, nothing to bootstrap).
    """
    out = np.empty(len(reward), dtype=np.float64)
    g = 0.0
    for t in range(len(reward) - 1, -1, -1):
        if t == len(reward) - 1 or instance[t + 1] != instance[t]:
            g = 0.0
        g = float(reward[t]) + gamma * g
        out[t] = g
    return out


def masked_uniform_accuracy(masks: NDArray[np.bool_]) -> float:
    """Expected accuracy of a uniformly random valid action: ``mean(1 / |mask|)``."""
    return float(np.mean(1.0 / masks.sum(axis=1)))


# --------------------------------------------------------------------------- training


@dataclass
class _Data:
    """Tensors of one split."""

    obs: torch.Tensor
    actions: torch.Tensor
    masks: torch.Tensor
    returns: torch.Tensor

    @classmethod
    def of(cls, demos: Demos, returns: NDArray[np.float64], rows: NDArray[np.bool_]) -> _Data:
        return cls(
            torch.as_tensor(demos.obs[rows]),
            torch.as_tensor(demos.actions[rows]),
            torch.as_tensor(demos.masks[rows]),
            torch.as_tensor(returns[rows], dtype=torch.float32),
        )

    def __len__(self) -> int:
        return int(self.actions.shape[0])

    def rows(self, idx: torch.Tensor | slice) -> _Data:
        return _Data(self.obs[idx], self.actions[idx], self.masks[idx], self.returns[idx])


def _losses(policy: Any, d: _Data) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Per-sample masked cross-entropy, squared value error, and correct argmax."""
    dist = policy.get_distribution(d.obs, action_masks=d.masks)
    ce = -dist.log_prob(d.actions)
    values = policy.predict_values(d.obs).flatten()
    return ce, (values - d.returns) ** 2, dist.mode() == d.actions


def evaluate(policy: Any, data: _Data | None, vf_coef: float) -> dict[str, float] | None:
    """Mean ``loss`` (= ``ce + vf_coef * value_mse``), ``ce``, ``value_mse``, ``accuracy``."""
    if data is None or len(data) == 0:
        return None
    policy.set_training_mode(False)
    sums = np.zeros(3)
    with torch.no_grad():
        for k in range(0, len(data), EVAL_BATCH):
            ce, se, ok = _losses(policy, data.rows(slice(k, k + EVAL_BATCH)))
            sums += [float(ce.sum()), float(se.sum()), float(ok.sum())]
    ce_m, mse, acc = sums / len(data)
    return {"loss": ce_m + vf_coef * mse, "ce": ce_m, "value_mse": mse, "accuracy": acc}


def fit(
    policy: Any,
    train: _Data,
    val: _Data | None,
    *,
    epochs: int,
    batch_size: int,
    lr: float,
    vf_coef: float,
    seed: int,
    progress: bool = False,
) -> tuple[list[dict[str, Any]], int]:
    """Train the actor (masked cross-entropy) and the critic (MSE) with Adam.

    Parameters
    ----------
    policy : MaskableActorCriticPolicy
        ``model.policy``; trained in place and left at the chosen epoch's weights.
    train, val : _Data
        Training and validation samples (``val`` may be None or empty).
    epochs, batch_size : int
    lr : float
        Adam's learning rate.
    vf_coef : float
        Weight of the value loss.
    seed : int
        Seed of the shuffling generator.
    progress : bool

    Returns
    -------
    history : list of dict
        ``{"epoch", "train", "val"}`` per epoch, epoch 0 before training; metrics of the
        whole split after the epoch (:func:`evaluate`).
    best_epoch : int
        The epoch with the lowest validation loss (the last one without validation).
    """
    opt = torch.optim.Adam(policy.parameters(), lr=lr)
    rng = np.random.default_rng(seed)
    history = [{"epoch": 0, "train": evaluate(policy, train, vf_coef), "val": None}]
    history[0]["val"] = evaluate(policy, val, vf_coef)
    best_epoch, best_loss, best_state = 0, math.inf, None
    for epoch in tqdm(range(1, epochs + 1), desc="BC", unit="epoch", disable=not progress):
        policy.set_training_mode(True)
        perm = torch.as_tensor(rng.permutation(len(train)))
        for k in range(0, len(train), batch_size):
            ce, se, _ = _losses(policy, train.rows(perm[k : k + batch_size]))
            loss = ce.mean() + vf_coef * se.mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        rec = {"epoch": epoch, "train": evaluate(policy, train, vf_coef)}
        rec["val"] = evaluate(policy, val, vf_coef)
        history.append(rec)
        if rec["val"] is None or rec["val"]["loss"] < best_loss:
            best_epoch = epoch
            best_loss = rec["val"]["loss"] if rec["val"] is not None else best_loss
            best_state = copy.deepcopy(policy.state_dict())
    if best_state is not None:
        policy.load_state_dict(best_state)
    return history, best_epoch


# --------------------------------------------------------------------------- CLI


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
        "--env", default=ENV_ID_V1, help=f"environment id (default {ENV_ID_V1}, the scored one)"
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
    p.add_argument(
        "--conf-file",
        "-conf",
        default=None,
        help="hyperparameter YAML (default training/hyperparams/maskable_ppo.yml)",
    )
    p.add_argument(
        "--hyperparams",
        "-params",
        nargs="+",
        default=None,
        metavar="KEY:VALUE",
        help="override hyperparameters as train.py does, e.g. 'policy_kwargs:dict(net_arch=[64])'",
    )
    p.add_argument(
        "--env-kwargs",
        nargs="+",
        default=None,
        metavar="KEY:VALUE",
        help="override environment arguments, e.g. suite_size:1000 (the training suite)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    p.add_argument("--log-dir", "-f", default=None, help="output directory (runs/pretrain_<seed>)")
    p.add_argument("--epochs", type=int, default=30, help="training epochs (default 30)")
    p.add_argument("--batch-size", type=int, default=256, help="minibatch size (default 256)")
    p.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate (default 1e-3)")
    p.add_argument(
        "--val-fraction",
        type=float,
        default=0.1,
        help="last fraction of the suite's instances held out for validation and the choice "
        "of epoch (default 0.1; 0: none, the last epoch is kept)",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="processes collecting demonstrations (default os.cpu_count(), at most one "
        "per chunk of instances; 1: in this process)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    args = p.parse_args(argv)
    if not 0.0 <= args.val_fraction < 1.0:
        p.error("--val-fraction must lie in [0, 1)")
    for opt in ("epochs", "batch_size"):
        if getattr(args, opt) < 1:
            p.error(f"--{opt.replace('_', '-')} must be at least 1")
    if args.workers is not None and args.workers < 1:
        p.error("--workers must be at least 1")
    if not args.lr > 0.0:
        p.error("--lr must be positive")
    return args


def _n_val(n_instances: int, fraction: float) -> int:
    """Held-out instances: ``round(fraction * n)``, at least 1 when ``fraction > 0``."""
    if fraction <= 0.0 or n_instances < 2:
        return 0
    return min(max(1, round(fraction * n_instances)), n_instances - 1)


def _make_model(
    spec: DemoSpec, settings: Mapping[str, Any], algo_kwargs: Mapping[str, Any], seed: int
) -> MaskablePPO:
    """The model a new ``train.py`` run would build (a DummyVecEnv of one env suffices)."""
    venv = DummyVecEnv([functools.partial(make_env, spec.env_id, dict(spec.env_kwargs))])
    model = build_model(
        ALGO, venv, settings["policy"], algo_kwargs, seed=seed, device="cpu",
        env_kwargs=spec.env_kwargs,
    )  # fmt: skip
    assert isinstance(model, MaskablePPO)
    return model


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
    Distribution.set_default_validate_args(False)
    set_thread_budget(1)
    register_envs()
    raw, overrides, env_over = resolve_hyperparams(
        ALGO, args.env, args.conf_file, args.hyperparams, args.env_kwargs
    )
    algo_kwargs, settings = prepare_hyperparams(raw)
    if settings["normalize"] is not None:
        raise SystemExit("error: normalize is not supported by pretraining (set normalize: false)")
    spec = DemoSpec(args.env, settings["env_kwargs"], settings["env_wrapper"], args.expert)
    try:
        spec.check()
    except ValueError as e:
        raise SystemExit(f"error: {e}") from e
    log_dir = Path(args.log_dir or f"runs/pretrain_{args.seed}")
    log_dir.mkdir(parents=True, exist_ok=True)
    demos, reused = load_or_collect(log_dir, spec, args.workers, progress=not args.no_progress)

    model = _make_model(spec, settings, algo_kwargs, args.seed)
    gamma, vf_coef = float(model.gamma), float(model.vf_coef)
    returns = returns_to_go(demos.reward, demos.instance, gamma)
    n_val = _n_val(spec.suite_size, args.val_fraction)
    is_val = demos.instance >= spec.suite_size - n_val
    train, val = _Data.of(demos, returns, ~is_val), _Data.of(demos, returns, is_val)
    if len(train) == 0:
        raise SystemExit("error: no training samples (every training instance was skipped)")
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
    record: dict[str, Any] = {
        "command": " ".join(shlex.quote(a) for a in ["python", "-m", "training.pretrain", *argv]),
        "argv": argv,
        "cwd": os.getcwd(),
        "algo": ALGO,
        "seed": args.seed,
        "env_id": spec.env_id,
        "env_kwargs": spec.env_kwargs,
        "env_wrapper": [list(w) for w in spec.wrappers],
        "hyperparams": raw,
        "conf_file": str(args.conf_file or HYPERPARAMS_DIR / f"{ALGO}.yml"),
        "overrides": {"hyperparams": overrides, "env_kwargs": env_over},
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
    sys.exit(main())

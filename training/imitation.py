"""Imitation learning: demonstrations, their one file format, and the supervised fit.

Shared by behaviour cloning (:mod:`training.pretrain`: an expert plays, every step is a
sample) and DAgger (:mod:`training.dagger`: the policy plays, an expert labels the states
it reaches).

Demonstrations
    :class:`Demos`: one sample per step, episodes contiguous and in instance order: the
    float32 observation, the action, the action mask and the suite index of the episode,
    and, for an expert's own episodes, the reward of the step and the instances the
    expert failed on. One file format, written atomically (:meth:`Demos.save`, a
    compressed ``.npz`` without pickled objects) and read by both commands
    (:meth:`Demos.load`): ``demos.npz`` of pretraining, ``samples_<k>.npz`` of DAgger.

Expert demonstrations (behaviour cloning)
    :class:`DemoSpec` says who demonstrates on which environment (the expert, see
    :data:`EXPERTS`); :func:`collect_demonstrations` plays the expert once per training
    instance with :func:`attgym.rollout.play_episode` (chunks of instances in a
    ``multiprocessing`` pool, :func:`training.run_setup.pool_map`);
    :func:`load_or_collect` keeps them in a run folder beside their cache key
    (``demos.json``), reused by a rerun whose settings match.

Fitting
    :func:`imitation_model` builds the MaskablePPO model a new ``train.py`` run builds;
    :func:`fit` trains its actor with the masked cross-entropy of the demonstrated
    actions (``policy.get_distribution(obs, action_masks=mask)``: masked logits at
    -1e8, the exact SB3 network) and its critic with the mean squared error to the
    discounted return-to-go (:func:`returns_to_go`), weighted by ``vf_coef``, in one
    Adam optimiser, keeping the epoch of the lowest held-out loss
    (:func:`n_held_out`: the last instances of a span). The command-line options of
    the fit are :func:`training.run_setup.add_fit_arguments`'s.
"""

from __future__ import annotations

import copy
import functools
import io
import json
import math
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from sb3_contrib import MaskablePPO
from stable_baselines3.common.vec_env import DummyVecEnv
from tqdm.auto import tqdm

from attgym.envs import ENV_ID_V1
from attgym.io import AtomicGroup, atomic_write_bytes, sha256_file, utc_now
from attgym.planning import PlanningError
from attgym.policies import AStarPolicy, FeasibleRolloutPolicy, Policy, PolicyError
from attgym.rollout import play_episode
from attgym.scenarios.suites import SUITES
from training.envs import make_env
from training.export import package_versions
from training.run_setup import pool_map
from training.utils import build_model

__all__ = [
    "ALGO",
    "CHUNK_SIZE",
    "DEMOS",
    "DEMOS_META",
    "EXPERTS",
    "DemoSpec",
    "Demos",
    "Samples",
    "cached_demos",
    "chunks",
    "collect_demonstrations",
    "evaluate",
    "fit",
    "imitation_model",
    "load_or_collect",
    "masked_uniform_accuracy",
    "n_held_out",
    "returns_to_go",
]

#: The algorithm whose policy imitation trains (the one ``--init-from`` reads).
ALGO = "maskable_ppo"

#: The demonstrations of a pretraining run and their cache key.
DEMOS, DEMOS_META = "demos.npz", "demos.json"
DEMOS_FORMAT, DEMOS_VERSION = "attgym-bc-demos", 1

#: Names of the ``--expert`` choices.
EXPERTS = ("astar", "rollout-feasible", "beam", "best-known")

#: :func:`attgym.planning.plan` method of each planner expert.
_PLANNER_METHODS = {"astar": "effort", "beam": "beam", "best-known": "best"}

#: Most instances per task of the collection pool.
CHUNK_SIZE = 25

#: Samples per forward pass when evaluating a whole data set.
EVAL_BATCH = 4096

# --------------------------------------------------------------------------- the demonstrations


@dataclass
class Demos:
    """Demonstration samples, one per step, episodes contiguous and in instance order.

    Attributes
    ----------
    obs : ndarray of float32, (n, obs_dim)
    actions : ndarray of int64, (n,)
        The demonstrated (or expert-labelled) action of each sample.
    masks : ndarray of bool, (n, n_actions)
        The action mask at each observation (``info["action_mask"]``).
    instance : ndarray of int64, (n,)
        Suite index of each sample's episode.
    reward : ndarray of float64, (n,), or None
        Reward of the step (of the training env, wrappers included); None where the
        player is not the demonstrator (DAgger's labels).
    skipped : list of dict, or None
        ``{"index", "reason"}`` of each instance where the expert failed; None where
        not recorded (DAgger's labels).
    """

    obs: NDArray[np.float32]
    actions: NDArray[np.int64]
    masks: NDArray[np.bool_]
    instance: NDArray[np.int64]
    reward: NDArray[np.float64] | None = None
    skipped: list[dict[str, Any]] | None = None

    def __len__(self) -> int:
        return int(self.actions.shape[0])

    @property
    def n_instances(self) -> int:
        """Instances with a demonstration."""
        return int(np.unique(self.instance).size)

    def arrays(self) -> dict[str, NDArray[Any]]:
        """The file's arrays, in its order (``reward`` and ``skipped_*`` where recorded)."""
        out: dict[str, NDArray[Any]] = {
            "obs": self.obs,
            "actions": self.actions,
            "masks": self.masks,
            "instance": self.instance,
        }
        if self.reward is not None:
            out["reward"] = self.reward
        if self.skipped is not None:
            out["skipped_index"] = np.array([s["index"] for s in self.skipped], dtype=np.int64)
            out["skipped_reason"] = np.array([s["reason"] for s in self.skipped], dtype=str)
        return out

    def to_bytes(self) -> bytes:
        """The ``.npz`` file (``numpy.savez_compressed``, no pickled object) as bytes."""
        buf = io.BytesIO()
        np.savez_compressed(buf, **self.arrays())  # type: ignore[arg-type]
        return buf.getvalue()

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the file to ``path`` atomically (:func:`attgym.io.atomic_write_bytes`)."""
        return atomic_write_bytes(path, self.to_bytes())

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Demos:
        """Read a file written by :meth:`save`.

        Raises
        ------
        ValueError
            If an array is missing or the arrays disagree on the number of samples,
            naming the file.
        """
        with np.load(path, allow_pickle=False) as f:
            missing = [k for k in ("obs", "actions", "masks", "instance") if k not in f.files]
            if missing:
                raise ValueError(f"{path}: no {missing} array (has {sorted(f.files)})")
            skipped = None
            if "skipped_index" in f.files:
                skipped = [
                    {"index": int(i), "reason": str(r)}
                    for i, r in zip(f["skipped_index"], f["skipped_reason"], strict=True)
                ]
            demos = cls(
                f["obs"],
                f["actions"],
                f["masks"],
                f["instance"],
                f["reward"] if "reward" in f.files else None,
                skipped,
            )
        sizes = {k: len(v) for k, v in demos.arrays().items() if not k.startswith("skipped")}
        if len(set(sizes.values())) > 1:
            raise ValueError(f"{path}: the arrays must hold one row per sample, got {sizes}")
        return demos

    @classmethod
    def concatenate(cls, parts: Sequence[Demos]) -> Demos:
        """The samples of ``parts``, one after the other (a field only if every part has it)."""
        if not parts:
            raise ValueError("no demonstrations to concatenate")
        rewards = [p.reward for p in parts]
        skipped = [p.skipped for p in parts]
        return cls(
            np.concatenate([p.obs for p in parts]),
            np.concatenate([p.actions for p in parts]),
            np.concatenate([p.masks for p in parts]),
            np.concatenate([p.instance for p in parts]),
            None if any(r is None for r in rewards) else np.concatenate(rewards),  # type: ignore[arg-type]
            None if any(s is None for s in skipped) else [x for s in skipped for x in s or []],
        )


# --------------------------------------------------------------------------- who demonstrates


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
    expert_name : {"astar", "rollout-feasible", "beam", "best-known"}
        Who demonstrates (:data:`EXPERTS`): effort A* (:class:`attgym.policies.AStarPolicy`
        with the environment's ``cost`` and ``eta``), greedy on v1's certified-feasible
        rollout hint (:class:`attgym.policies.FeasibleRolloutPolicy`), or the beam and
        best-known searches of :func:`attgym.planning.plan` (docs/design.md §6.6).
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
        """Refuse settings that have no demonstration by the expert.

        Raises
        ------
        ValueError
            Naming the setting and what it must be.
        """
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


# --------------------------------------------------------------------------- collection


def chunks(indices: Sequence[int], workers: int) -> list[list[int]]:
    """Split ``indices`` in chunks of at most :data:`CHUNK_SIZE`, about 4 per worker."""
    size = max(1, min(CHUNK_SIZE, math.ceil(len(indices) / (4 * max(workers, 1)))))
    return [list(indices[k : k + size]) for k in range(0, len(indices), size)]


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
        Samples in instance order, with rewards; failed instances (a planning or policy
        error, or an episode that is not a success: in v1 one that does not reach the
        goal on a feasible trajectory) listed in ``skipped``.

    Raises
    ------
    ValueError
        If the settings are refused (:meth:`DemoSpec.check`) or no instance succeeds.
    """
    spec.check()
    todo = list(range(spec.suite_size)) if indices is None else [int(i) for i in indices]
    w0 = workers if workers is not None else (os.cpu_count() or 1)
    tasks = [(spec, c) for c in chunks(todo, w0)]
    parts: list[_Episode] = []
    instance: list[NDArray[np.int64]] = []
    skipped: list[dict[str, Any]] = []
    desc = f"{spec.expert_name} demos"
    with tqdm(total=len(todo), unit="instance", disable=not progress, desc=desc) as bar:
        for results in pool_map(_collect_chunk, tasks, w0):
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


def cached_demos(log_dir: Path, key: Mapping[str, Any]) -> Demos | None:
    """The cached demonstrations if ``demos.json`` holds ``key`` and ``demos.npz``'s SHA-256."""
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
    demos = cached_demos(log_dir, key)
    if demos is not None:
        return demos, True
    t0 = time.perf_counter()
    demos = collect_demonstrations(spec, workers=workers, progress=progress)
    with AtomicGroup() as group:
        tmp = group.stage(log_dir / DEMOS)
        tmp.write_bytes(demos.to_bytes())
        meta = {
            "key": key,
            "sha256": sha256_file(tmp),
            "n_instances": demos.n_instances,
            "n_samples": len(demos),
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


def n_held_out(n_instances: int, fraction: float) -> int:
    """Held-out instances of a span: ``round(fraction * n)``, at least 1 when ``fraction > 0``.

    0 when the span has fewer than 2 instances; at most ``n_instances - 1``.
    """
    if fraction <= 0.0 or n_instances < 2:
        return 0
    return min(max(1, round(fraction * n_instances)), n_instances - 1)


# --------------------------------------------------------------------------- fitting


@dataclass
class Samples:
    """The tensors of one split of the samples (:func:`fit`).

    Attributes
    ----------
    obs : torch.Tensor of float32, (n, obs_dim)
    actions : torch.Tensor of int64, (n,)
    masks : torch.Tensor of bool, (n, n_actions)
    returns : torch.Tensor of float32, (n,)
        The critic's targets (zeros where the critic is not trained).
    """

    obs: torch.Tensor
    actions: torch.Tensor
    masks: torch.Tensor
    returns: torch.Tensor

    @classmethod
    def of(
        cls,
        demos: Demos,
        rows: NDArray[np.bool_],
        returns: NDArray[np.float64] | None = None,
    ) -> Samples:
        """The ``rows`` of ``demos`` (bool, (n,)), with the critic's targets ``returns``.

        ``returns`` (float64, (n,)): default zeros.
        """
        target = (
            torch.zeros(int(rows.sum()))
            if returns is None
            else torch.as_tensor(returns[rows], dtype=torch.float32)
        )
        return cls(
            torch.as_tensor(demos.obs[rows]),
            torch.as_tensor(demos.actions[rows]),
            torch.as_tensor(demos.masks[rows]),
            target,
        )

    def __len__(self) -> int:
        return int(self.actions.shape[0])

    def rows(self, idx: torch.Tensor | slice) -> Samples:
        """The samples ``idx`` (an index tensor or a slice)."""
        return Samples(self.obs[idx], self.actions[idx], self.masks[idx], self.returns[idx])


def imitation_model(
    env_id: str,
    env_kwargs: Mapping[str, Any],
    policy: str,
    algo_kwargs: Mapping[str, Any],
    seed: int,
) -> MaskablePPO:
    """The model a new ``train.py`` run would build (a DummyVecEnv of one env suffices).

    Parameters
    ----------
    env_id : str
    env_kwargs : mapping
        The training environment's arguments (they shape the observation).
    policy : str
        ``settings["policy"]`` of the hyperparameters (``MlpPolicy``, ``SlotPolicy``).
    algo_kwargs : mapping
        The algorithm's keyword arguments (:func:`training.utils.prepare_hyperparams`).
    seed : int
        SB3's seed (torch, numpy, random): the initial weights.
    """
    venv = DummyVecEnv([functools.partial(make_env, env_id, dict(env_kwargs))])
    model = build_model(
        ALGO, venv, policy, algo_kwargs, seed=seed, device="cpu", env_kwargs=env_kwargs
    )
    assert isinstance(model, MaskablePPO)
    return model


def _losses(policy: Any, d: Samples) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Per-sample masked cross-entropy, squared value error, and correct argmax."""
    dist = policy.get_distribution(d.obs, action_masks=d.masks)
    ce = -dist.log_prob(d.actions)
    values = policy.predict_values(d.obs).flatten()
    return ce, (values - d.returns) ** 2, dist.mode() == d.actions


def evaluate(policy: Any, data: Samples | None, vf_coef: float) -> dict[str, float] | None:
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
    train: Samples,
    val: Samples | None,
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
    train, val : Samples
        Training and validation samples (``val`` may be None or empty).
    epochs, batch_size : int
    lr : float
        Adam's learning rate.
    vf_coef : float
        Weight of the value loss (0: the critic is not trained).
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

"""Train agents on ``attgym/ConstrainedSlew-v0`` with Stable-Baselines3 (rl-zoo3 conventions).

Run from the repository root::

    python -m training.train --algo maskable_ppo --seed 0
    python -m training.train --algo maskable_ppo --seed 0 --resume   # continue a run

Algorithms: ``maskable_ppo`` (sb3-contrib MaskablePPO, the main agent: invalid actions
are masked in training and in evaluation) and the ablations ``ppo`` and ``dqn``, which
train without masks on the penalised no-op variant of the environment
(``invalid_action="noop"``, set in their hyperparameter files).

Hyperparameters come from ``training/hyperparams/<algo>.yml``, keyed by env id as in
rl-zoo3 (``n_envs``, ``n_timesteps``, ``policy``, ``policy_kwargs`` as a string such as
``"dict(net_arch=[256, 256])"``, ``normalize``, ``env_kwargs`` and the algorithm's own
arguments; ``lin_<x>`` is a linear schedule from ``x`` to 0 for ``learning_rate`` and
``clip_range``); ``--hyperparams key:value`` and ``--env-kwargs key:value`` override
entries.

A run directory (``--log-dir``, default ``runs/<algo>_<seed>``) holds:

=========================  ==================================================================
File                       Content
=========================  ==================================================================
``config.json``            resolved settings of the run (written once, read by ``--resume``)
``latest.zip``             checkpoint: the SB3 model (weights, optimiser, counters)
``replay_buffer.pkl``      checkpoint, DQN only: the replay buffer
``vecnormalize.pkl``       checkpoint, with ``normalize`` only: observation statistics
``state.json``             checkpoint: ``num_timesteps``, budget, seed, RNG states, SHA-256
                           of the checkpoint files, wall time, best evaluation so far
``best_model.zip``         model with the best mean evaluation reward (+ ``best_policy.npz``)
``final_model.zip``        model at the end of training
``policy.npz``             the final policy, weights only (:mod:`training.export`)
``run.json``               command line, seed, versions, env, timesteps, wall time, final
                           evaluation (per instance, with masks, by the exported policy)
``evaluations.jsonl``      one line per evaluation during training (learning curve)
``eval/evaluations.npz``   the same, in SB3's ``EvalCallback`` format
``monitor/``               ``Monitor`` CSV logs of the training environments
``tb/``                    TensorBoard logs
=========================  ==================================================================

Checkpoints are written every ``--save-freq`` timesteps, at the start of a rollout (PPO:
after the update of the previous one, so no collected data is lost; DQN: after the
gradient steps of the previous ``train_freq`` block), and at the end. All files are
written atomically and committed together (``state.json`` last, with the SHA-256 of the
others, checked on resume). ``--resume`` reloads the model (and the replay buffer, and the
normalisation statistics), restores the RNG states of Python, numpy, torch and the action
space, and continues with ``reset_num_timesteps=False`` towards the same total budget
(or a new ``--n-timesteps``): an interrupted and resumed run ends at the same
``num_timesteps`` as an uninterrupted one. It is not bit-identical to an uninterrupted
run: the episodes in flight at the checkpoint are dropped (the environments are reset,
with a seed derived from the run seed and the checkpoint's step), which SB3 cannot save.
Resuming the same checkpoint twice with ``--vec dummy`` gives identical runs.

``--init-from PATH`` starts a new MaskablePPO run from the policy weights of a ``.zip``
written by :mod:`training.pretrain` (behaviour cloning of effort A*): only the policy's
parameters (``policy.pth``) are read, with ``torch.load(weights_only=True)``, after a check
of the observation / action spaces and of every tensor's shape; the optimiser, counters
and schedules are the new run's. The file's path and SHA-256 are recorded in
``config.json`` and ``run.json``; ``--resume`` of such a run reloads its checkpoint.
"""

from __future__ import annotations

import argparse
import base64
import functools
import hashlib
import importlib.util
import inspect
import json
import math
import os
import platform
import random
import re
import shlex
import sys
import time
import warnings
import zipfile
from collections.abc import Callable, Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
import yaml
from sb3_contrib import MaskablePPO
from sb3_contrib.common.maskable.callbacks import MaskableEvalCallback
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.utils import LinearSchedule
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize
from torch.distributions import Distribution

from attgym.envs import ENV_ID, register_envs
from attgym.scenarios.suites import SUITES, suite_spec
from training.envs import make_env, parse_wrappers
from training.export import NpzPolicy, export_npz, package_versions
from training.fileio import AtomicGroup, atomic_path, atomic_write_json

__all__ = [
    "ALGOS",
    "HYPERPARAMS_DIR",
    "EvalSpec",
    "build_model",
    "evaluate_npz",
    "load_hyperparams",
    "load_policy_weights",
    "main",
    "parse_args",
    "prepare_hyperparams",
    "resolve_hyperparams",
]

#: Algorithms by CLI name.
ALGOS: dict[str, type[BaseAlgorithm]] = {"maskable_ppo": MaskablePPO, "ppo": PPO, "dqn": DQN}

#: Default hyperparameter files, ``<algo>.yml``.
HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"

LATEST, REPLAY, VECNORM, STATE = "latest.zip", "replay_buffer.pkl", "vecnormalize.pkl", "state.json"
CONFIG, RUN, POLICY, FINAL = "config.json", "run.json", "policy.npz", "final_model.zip"
BEST, BEST_POLICY, EVALS = "best_model.zip", "best_policy.npz", "evaluations.jsonl"

CHECKPOINT_VERSION = 1

#: Defaults of ``--save-freq`` and ``--eval-freq`` (timesteps) for a new run.
DEFAULT_SAVE_FREQ, DEFAULT_EVAL_FREQ = 50_000, 25_000

#: Entries of a hyperparameter block that are not keyword arguments of the algorithm.
META_KEYS = ("n_envs", "n_timesteps", "policy", "env_kwargs", "normalize", "env_wrapper")

#: Arguments that accept ``lin_<x>`` (linear schedule from x to 0).
SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")

#: Environment arguments that select instances; the evaluation env sets its own.
_INSTANCE_KEYS = ("suite", "suite_size", "index", "scenario")

_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


# --------------------------------------------------------------------------- hyperparameters


def load_hyperparams(
    algo: str, env_id: str = ENV_ID, conf_file: str | os.PathLike[str] | None = None
) -> dict[str, Any]:
    """The hyperparameter block of ``env_id`` in an rl-zoo3 style YAML file.

    Parameters
    ----------
    algo : str
        Algorithm name; selects ``training/hyperparams/<algo>.yml`` by default.
    env_id : str
        Top-level key of the file.
    conf_file : path-like, optional
        Another YAML file with the same layout.

    Returns
    -------
    dict
        The raw block (strings such as ``"lin_3e-4"`` not yet parsed).

    Raises
    ------
    FileNotFoundError, KeyError
        For a missing file or env id.
    """
    path = Path(conf_file) if conf_file is not None else HYPERPARAMS_DIR / f"{algo}.yml"
    with open(path, encoding="utf-8") as f:
        data = yaml.safe_load(f) or {}
    if env_id not in data:
        raise KeyError(f"{path} has no entry for {env_id!r} (entries: {sorted(data)})")
    block = data[env_id]
    if not isinstance(block, dict):
        raise ValueError(f"{path}: the entry of {env_id!r} must be a mapping")
    return dict(block)


def parse_key_values(items: Sequence[str] | None, what: str) -> dict[str, Any]:
    """Parse ``key:value`` items (values as YAML: ``0.1``, ``[64, 64]``, ``{a: 1}``, ``text``).

    Parameters
    ----------
    items : sequence of str, optional
    what : str
        Option name for error messages.

    Returns
    -------
    dict
    """
    out: dict[str, Any] = {}
    for item in items or ():
        key, sep, value = item.partition(":")
        if not sep or not key:
            raise ValueError(f"{what}: expected key:value, got {item!r}")
        out[key.strip()] = yaml.safe_load(value) if value.strip() else None
    return out


def _number(value: Any) -> Any:
    """``"3e-4"`` (YAML 1.1 reads it as a string) to a float; other values unchanged."""
    if isinstance(value, str) and _NUMBER.match(value.strip()):
        return float(value)
    return value


def _schedule(key: str, value: Any) -> Any:
    if isinstance(value, str) and value.startswith("lin_"):
        return LinearSchedule(float(value[4:]), 0.0, 1.0)
    value = _number(value)
    if not isinstance(value, int | float) or isinstance(value, bool):
        raise ValueError(f"{key}={value!r}: expected a number or 'lin_<number>'")
    return float(value)


def _policy_kwargs(value: Any) -> dict[str, Any]:
    if value is None:
        return {}
    if isinstance(value, dict):
        return dict(value)
    if not isinstance(value, str):
        raise ValueError(f"policy_kwargs={value!r}: expected a string like 'dict(net_arch=[64])'")
    namespace = {"dict": dict, "list": list, "nn": torch.nn, "th": torch, "torch": torch}
    try:
        out = eval(value, {"__builtins__": {}}, namespace)
    except Exception as e:
        raise ValueError(f"cannot evaluate policy_kwargs {value!r}: {e}") from e
    if not isinstance(out, dict):
        raise ValueError(f"policy_kwargs {value!r} does not evaluate to a dict")
    return out


def _normalize_kwargs(value: Any) -> dict[str, Any] | None:
    if value in (None, False):
        return None
    if value is True:
        return {}
    if isinstance(value, str):
        return _policy_kwargs(value)
    if isinstance(value, dict):
        return dict(value)
    raise ValueError(f"normalize={value!r}: expected a bool or 'dict(norm_obs=True, ...)'")


def prepare_hyperparams(raw: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Split a raw block into algorithm keyword arguments and run settings.

    Parameters
    ----------
    raw : mapping
        A block of a hyperparameter file (with overrides applied).

    Returns
    -------
    algo_kwargs : dict
        Keyword arguments of the algorithm's constructor (``policy`` excluded):
        schedules built, ``policy_kwargs`` evaluated, numbers parsed.
    settings : dict
        ``n_envs`` (int), ``n_timesteps`` (int), ``policy`` (str), ``env_kwargs`` (dict),
        ``normalize`` (dict of VecNormalize arguments, or None), ``env_wrapper`` (list of
        ``(class path, kwargs)``: training-only wrappers, e.g. reward shaping).
    """
    raw = dict(raw)
    settings = {
        "n_envs": int(_number(raw.get("n_envs", 1))),
        "n_timesteps": int(float(_number(raw.get("n_timesteps", 1_000_000)))),
        "policy": str(raw.get("policy", "MlpPolicy")),
        "env_kwargs": dict(raw.get("env_kwargs") or {}),
        "normalize": _normalize_kwargs(raw.get("normalize")),
        "env_wrapper": parse_wrappers(raw.get("env_wrapper")),
    }
    kwargs: dict[str, Any] = {}
    for key, value in raw.items():
        if key in META_KEYS:
            continue
        if key in SCHEDULE_KEYS:
            kwargs[key] = _schedule(key, value)
        elif key == "policy_kwargs":
            kwargs[key] = _policy_kwargs(value)
        else:
            kwargs[key] = _number(value)
    for key in ("n_steps", "batch_size", "n_epochs", "buffer_size", "learning_starts"):
        if key in kwargs and isinstance(kwargs[key], float) and kwargs[key].is_integer():
            kwargs[key] = int(kwargs[key])
    return kwargs, settings


def resolve_hyperparams(
    algo: str,
    env_id: str = ENV_ID,
    conf_file: str | os.PathLike[str] | None = None,
    hyperparams: Sequence[str] | None = None,
    env_kwargs: Sequence[str] | None = None,
) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """The raw hyperparameter block of a new run, with the command line's overrides applied.

    Parameters
    ----------
    algo : str
        Algorithm name (selects the default file, see :func:`load_hyperparams`).
    env_id : str
    conf_file : path-like, optional
        Another hyperparameter file.
    hyperparams : sequence of str, optional
        ``--hyperparams`` items, ``key:value``.
    env_kwargs : sequence of str, optional
        ``--env-kwargs`` items, merged into the block's ``env_kwargs``.

    Returns
    -------
    raw : dict
        The block with the overrides (input of :func:`prepare_hyperparams`).
    overrides : dict
        The parsed ``--hyperparams``.
    env_overrides : dict
        The parsed ``--env-kwargs``.
    """
    raw = load_hyperparams(algo, env_id, conf_file)
    overrides = parse_key_values(hyperparams, "--hyperparams")
    raw.update(overrides)
    env_over = parse_key_values(env_kwargs, "--env-kwargs")
    if env_over:
        raw["env_kwargs"] = {**dict(raw.get("env_kwargs") or {}), **env_over}
    return raw, overrides, env_over


def build_model(
    algo: str,
    env: VecEnv,
    policy: str,
    algo_kwargs: Mapping[str, Any],
    *,
    seed: int,
    device: str = "cpu",
    tensorboard_log: str | None = None,
    verbose: int = 0,
) -> BaseAlgorithm:
    """A new, untrained model, as a new run of :func:`main` builds it.

    Parameters
    ----------
    algo : str
        Key of :data:`ALGOS`.
    env : VecEnv
        Training environments (their spaces shape the networks).
    policy : str
        Policy name, e.g. ``"MlpPolicy"`` (``settings["policy"]`` of
        :func:`prepare_hyperparams`).
    algo_kwargs : mapping
        The algorithm's keyword arguments (first output of :func:`prepare_hyperparams`).
    seed : int
        Seeds torch, numpy, Python's ``random`` and the action space (SB3's ``seed``).
    device : str
    tensorboard_log : str, optional
    verbose : int

    Returns
    -------
    BaseAlgorithm
    """
    return ALGOS[algo](
        policy,
        env,
        seed=seed,
        device=device,
        tensorboard_log=tensorboard_log,
        verbose=verbose,
        **dict(algo_kwargs),
    )


# --------------------------------------------------------------------------- initial weights


def _saved_data(archive: zipfile.ZipFile) -> dict[str, Any]:
    """The JSON ``data`` entry of an SB3 zip, read as plain JSON (nothing is unpickled)."""
    if "data" not in archive.namelist():
        return {}
    data = json.loads(archive.read("data").decode("utf-8"))
    return data if isinstance(data, dict) else {}


def _check_saved_spaces(data: Mapping[str, Any], model: BaseAlgorithm, where: str) -> None:
    """Compare the readable fields of the saved spaces with the model's spaces."""
    obs = data.get("observation_space") or {}
    shape = obs.get("_shape")
    if shape is not None and tuple(shape) != tuple(model.observation_space.shape or ()):
        raise ValueError(
            f"{where}: observation space shape {tuple(shape)} differs from this run's "
            f"{model.observation_space.shape} (other env kwargs, e.g. turn_features, max_cones?)"
        )
    act = data.get("action_space") or {}
    n_run = getattr(model.action_space, "n", None)
    if act.get("n") is not None and n_run is not None and int(act["n"]) != int(n_run):
        raise ValueError(f"{where}: {act['n']} actions, this run has {n_run}")
    kwargs = data.get("policy_kwargs") or {}
    saved_act = kwargs.get("activation_fn") if isinstance(kwargs, dict) else None
    if saved_act is None:  # the file used the policy class's default
        default = inspect.signature(type(model.policy)).parameters.get("activation_fn")
        saved_act = None if default is None else str(default.default)
    run_act = str(getattr(model.policy, "activation_fn", None))
    if saved_act is not None and saved_act != run_act:
        raise ValueError(f"{where}: activation {saved_act}, this run's policy uses {run_act}")


def load_policy_weights(model: BaseAlgorithm, path: str | os.PathLike[str]) -> str:
    """Copy the policy parameters of a saved SB3 model (``.zip``) into ``model.policy``.

    Only the ``policy.pth`` entry (tensors, read with ``torch.load(weights_only=True)``) and
    the plain-JSON fields of ``data`` (space shapes, activation) are read: no pickled object
    of the file is loaded. The optimiser state, counters and schedules stay the model's.

    Parameters
    ----------
    model : BaseAlgorithm
        A freshly built model (:func:`build_model`).
    path : path-like
        A model saved by ``model.save``, e.g. ``pretrained.zip`` of :mod:`training.pretrain`.

    Returns
    -------
    str
        SHA-256 of the file.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        If the file is not an SB3 zip with ``policy.pth``, or its spaces, activation,
        parameter names or parameter shapes differ from the model's (the message names
        the first mismatches).
    """
    path = Path(path)
    where = str(path)
    if not path.is_file():
        raise FileNotFoundError(f"{where} does not exist")
    digest = _sha256(path)
    try:
        with zipfile.ZipFile(path) as archive:
            if "policy.pth" not in archive.namelist():
                raise ValueError(f"{where} has no policy.pth: not a Stable-Baselines3 model file")
            data = _saved_data(archive)
            with archive.open("policy.pth") as f:
                state = torch.load(f, map_location=model.device, weights_only=True)
    except zipfile.BadZipFile as e:
        raise ValueError(f"{where} is not a zip file (a Stable-Baselines3 model?)") from e
    _check_saved_spaces(data, model, where)
    own = model.policy.state_dict()
    missing, extra = sorted(set(own) - set(state)), sorted(set(state) - set(own))
    if missing or extra:
        raise ValueError(
            f"{where}: the policy parameters do not match this run's network "
            f"(missing {missing[:4]}, unexpected {extra[:4]}); use the same policy_kwargs"
        )
    bad = [
        f"{k}: file {tuple(state[k].shape)}, run {tuple(v.shape)}"
        for k, v in own.items()
        if tuple(state[k].shape) != tuple(v.shape)
    ]
    if bad:
        raise ValueError(
            f"{where}: parameter shapes differ from this run's network ({'; '.join(bad[:4])}); "
            "use the same policy_kwargs (net_arch) and env kwargs as the pretraining"
        )
    model.policy.load_state_dict(state)
    return digest


# --------------------------------------------------------------------------- evaluation set


class EvalSpec:
    """Which instances an evaluation covers: each once, deterministic policy.

    ``suite`` is a suite name or id (:func:`attgym.scenarios.suites.get_suite`): the first
    ``n_episodes`` instances. ``"val"`` is the validation suite, drawn from the training
    distribution on seeds disjoint from ``train`` and ``test``: select models on it,
    never on ``test``.

    Parameters
    ----------
    suite : str
    n_episodes : int or None
        Instances; default the suite's default size (100 for ``val``).
    train_size : int
        Training suite size (kept for the record; the suites' seeds are disjoint).
    """

    def __init__(self, suite: str, n_episodes: int | None, train_size: int) -> None:
        try:
            spec = suite_spec(suite)
        except ValueError as exc:
            raise ValueError(f"unknown eval suite {suite!r}: {exc}") from None
        default = 100 if spec.name == "val" else spec.default_size
        n = default if n_episodes is None else int(n_episodes)
        self.suite_name, self.suite_size = f"{spec.name}-v{spec.version}", n
        self.indices = list(range(n))
        if n < 1:
            raise ValueError("the evaluation needs at least one episode")
        self.name = suite

    def env_kwargs(self, train_env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
        """The training env's arguments with this suite (cost, invalid_action kept)."""
        out = {k: v for k, v in train_env_kwargs.items() if k not in _INSTANCE_KEYS}
        out.update(suite=self.suite_name, suite_size=self.suite_size)
        return out

    def to_json(self) -> dict[str, Any]:
        """JSON record of the spec."""
        return {
            "suite": self.name,
            "env_suite": self.suite_name,
            "suite_size": self.suite_size,
            "indices": [self.indices[0], self.indices[-1] + 1],
            "n_episodes": len(self.indices),
        }


def evaluate_npz(
    policy: NpzPolicy | str | os.PathLike[str],
    env_id: str,
    env_kwargs: Mapping[str, Any],
    indices: Sequence[int],
    use_masks: bool = True,
) -> dict[str, Any]:
    """Run an exported policy once on each suite instance ``indices`` (deterministic).

    Parameters
    ----------
    policy : NpzPolicy or path-like
    env_id : str
    env_kwargs : mapping
        Environment arguments in suite mode (``suite``, ``suite_size``, ...).
    indices : sequence of int
    use_masks : bool
        Take the argmax over valid actions only (``info["action_mask"]``).

    Returns
    -------
    dict
        ``summary`` (success rate, returns, lengths, cost relative to the direct
        trajectory, invalid actions) and ``episodes`` (one record per instance).
    """
    if not isinstance(policy, NpzPolicy):
        policy = NpzPolicy(policy)
    register_envs()
    env = gym.make(env_id, **dict(env_kwargs))
    episodes: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    try:
        for i in indices:
            obs, info = env.reset(options={"index": int(i)})
            h = info.get("scenario_hash")
            ret, invalid = 0.0, 0
            while True:
                a = policy.predict(obs, info["action_mask"] if use_masks else None)
                obs, r, term, trunc, info = env.step(int(a))
                ret += float(r)
                invalid += int(bool(info.get("invalid_action", False)))
                if term or trunc:
                    break
            pc = info.get("path_costs")
            episodes.append(
                {
                    "index": int(i),
                    "scenario_hash": h,
                    "success": bool(info.get("is_success", False)),
                    "return": ret,
                    "length": int(info["steps"]),
                    "cost": float(info["cost"]),
                    "cost_direct": float(info["cost_direct"]),
                    "path_costs": None if pc is None else {k: float(v) for k, v in pc.items()},
                    "invalid_actions": invalid,
                }
            )
    finally:
        env.close()
    wall = time.perf_counter() - t0
    rets = np.array([e["return"] for e in episodes])
    ok = [e for e in episodes if e["success"]]
    rel = np.array([e["cost"] / e["cost_direct"] for e in ok if e["cost_direct"] != 0.0])
    summary: dict[str, Any] = {
        "n_episodes": len(episodes),
        "success_rate": len(ok) / len(episodes),
        "mean_return": float(rets.mean()),
        "std_return": float(rets.std()),
        "median_return": float(np.median(rets)),
        "mean_length": float(np.mean([e["length"] for e in episodes])),
        "median_cost_over_direct": float(np.median(rel)) if rel.size else None,
        "invalid_actions": int(sum(e["invalid_actions"] for e in episodes)),
        "use_masks": use_masks,
        "wall_time_s": wall,
    }
    return {"summary": summary, "episodes": episodes}


# --------------------------------------------------------------------------- RNG and files


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _rng_state(model: BaseAlgorithm) -> dict[str, Any]:
    py = random.getstate()
    # SB3 draws minibatch permutations and DQN's epsilon from numpy's legacy global RNG.
    name, keys, pos, has_gauss, cached = np.random.get_state(legacy=True)  # noqa: NPY002
    return {
        "python": [py[0], list(py[1]), py[2]],
        "numpy": [name, keys.tolist(), int(pos), int(has_gauss), float(cached)],
        "torch": base64.b64encode(torch.get_rng_state().numpy().tobytes()).decode("ascii"),
        "action_space": model.action_space.np_random.bit_generator.state,
    }


def _restore_rng(state: Mapping[str, Any], model: BaseAlgorithm) -> None:
    py = state["python"]
    random.setstate((py[0], tuple(py[1]), py[2]))
    name, keys, pos, has_gauss, cached = state["numpy"]
    np.random.set_state((name, np.array(keys, dtype=np.uint32), pos, has_gauss, cached))  # noqa: NPY002
    raw = np.frombuffer(base64.b64decode(state["torch"]), dtype=np.uint8).copy()
    torch.set_rng_state(torch.from_numpy(raw))
    model.action_space.np_random.bit_generator.state = state["action_space"]


def _derived_seed(seed: int, num_timesteps: int) -> int:
    """Environment seed after a resume at ``num_timesteps`` (distinct from the run seed)."""
    return int(np.random.SeedSequence([int(seed), int(num_timesteps)]).generate_state(1)[0])


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


# --------------------------------------------------------------------------- callbacks


class TqdmCallback(BaseCallback):
    """Progress bar over the whole budget with tqdm only (SB3's bar also needs ``rich``)."""

    def __init__(self) -> None:
        super().__init__()
        self.pbar: Any = None

    def _on_training_start(self) -> None:
        from tqdm.auto import tqdm

        self.pbar = tqdm(
            total=int(self.locals["total_timesteps"]),
            initial=int(self.model.num_timesteps),
            unit="step",
            dynamic_ncols=True,
            mininterval=2.0,
            smoothing=0.05,
        )

    def _on_step(self) -> bool:
        self.pbar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        if self.pbar is not None:
            self.pbar.close()


class CheckpointCallback(BaseCallback):
    """Call ``save`` at the first rollout start after every ``save_freq`` timesteps.

    Rollout starts are consistent points: PPO has applied the update of the previous
    rollout and holds no collected data; DQN has done the gradient steps of the previous
    ``train_freq`` block and every transition is in the replay buffer.

    Parameters
    ----------
    save_freq : int
        Timesteps between checkpoints (``<= 0``: none).
    save : callable
        ``save()`` writes the checkpoint.
    """

    def __init__(self, save_freq: int, save: Callable[[], None]) -> None:
        super().__init__()
        self.save_freq = int(save_freq)
        self.save = save
        self._next = 0

    def _schedule_next(self) -> None:
        self._next = (self.model.num_timesteps // self.save_freq + 1) * self.save_freq

    def _on_training_start(self) -> None:
        if self.save_freq > 0:
            self._schedule_next()

    def _on_rollout_start(self) -> None:
        if self.save_freq > 0 and self.model.num_timesteps >= self._next:
            self.save()
            self._schedule_next()

    def _on_step(self) -> bool:
        return True


class AfterEvalCallback(BaseCallback):
    """Append each evaluation to ``evaluations.jsonl`` (child of an ``EvalCallback``)."""

    def __init__(self, path: Path, t_start: float, wall_before: float) -> None:
        super().__init__()
        self.path = path
        self.t_start = t_start
        self.wall_before = wall_before

    def _on_step(self) -> bool:
        parent = self.parent
        assert isinstance(parent, EvalCallback)
        rewards = np.asarray(parent.evaluations_results[-1], dtype=float)
        lengths = np.asarray(parent.evaluations_length[-1], dtype=float)
        succ = parent.evaluations_successes[-1] if parent.evaluations_successes else []
        rec = {
            "timesteps": int(self.num_timesteps),
            "mean_reward": float(rewards.mean()),
            "std_reward": float(rewards.std()),
            "median_reward": float(np.median(rewards)),
            "mean_ep_length": float(lengths.mean()),
            "success_rate": float(np.mean(succ)) if len(succ) else None,
            "n_episodes": int(rewards.size),
            "wall_time_s": self.wall_before + time.time() - self.t_start,
        }
        with open(self.path, "a", encoding="utf-8") as f:
            f.write(json.dumps(rec) + "\n")
            f.flush()
        return True


class SaveBestCallback(BaseCallback):
    """Save ``best_model.zip`` and ``best_policy.npz`` atomically on a new best evaluation."""

    def __init__(self, run_dir: Path, export: Callable[[BaseAlgorithm, Path], None]) -> None:
        super().__init__()
        self.run_dir = run_dir
        self.export = export

    def _on_step(self) -> bool:
        with atomic_path(self.run_dir / BEST) as tmp:
            self.model.save(tmp)
        self.export(self.model, self.run_dir / BEST_POLICY)
        parent = self.parent
        atomic_write_json(
            self.run_dir / "best.json",
            {
                "timesteps": int(self.num_timesteps),
                "mean_reward": float(getattr(parent, "best_mean_reward", float("nan"))),
            },
        )
        return True


# --------------------------------------------------------------------------- CLI


def _count(text: str) -> int:
    """``"2e6"`` or ``"2000000"`` to an int (argparse type)."""
    value = float(text)
    if not value.is_integer() or value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a non-negative whole number")
    return int(value)


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Parse the command line (see ``python -m training.train --help``)."""
    p = argparse.ArgumentParser(
        prog="python -m training.train",
        description="Train MaskablePPO (or the PPO / DQN ablations) on attgym/ConstrainedSlew-v0.",
    )
    p.add_argument(
        "--algo",
        choices=sorted(ALGOS),
        default=None,
        help="algorithm (default maskable_ppo; on --resume the run's)",
    )
    p.add_argument("--env", default=None, help=f"environment id (default {ENV_ID})")
    p.add_argument("--seed", type=int, default=None, help="run seed (default 0)")
    p.add_argument(
        "-n",
        "--n-timesteps",
        type=_count,
        default=None,
        help="total timesteps (default: the hyperparameter file's; on --resume the "
        "run's budget); on-policy runs round up to whole rollouts",
    )
    p.add_argument("--n-envs", type=int, default=None, help="parallel environments")
    p.add_argument(
        "--vec",
        choices=("subproc", "dummy"),
        default="subproc",
        help="vectorised env: SubprocVecEnv (default) or DummyVecEnv (one process)",
    )
    p.add_argument(
        "--log-dir", "-f", default=None, help="run directory (default runs/<algo>_<seed>)"
    )
    p.add_argument(
        "--conf-file",
        "-conf",
        default=None,
        help="hyperparameter YAML (default training/hyperparams/<algo>.yml)",
    )
    p.add_argument(
        "--hyperparams",
        "-params",
        nargs="+",
        default=None,
        metavar="KEY:VALUE",
        help="override hyperparameters, e.g. learning_rate:lin_1e-4 n_steps:512",
    )
    p.add_argument(
        "--env-kwargs",
        nargs="+",
        default=None,
        metavar="KEY:VALUE",
        help="override environment arguments, e.g. suite_size:1000",
    )
    p.add_argument(
        "--save-freq",
        type=_count,
        default=None,
        help="checkpoint every this many timesteps (0: only at the end; default 50000, on "
        "--resume the run's)",
    )
    p.add_argument(
        "--eval-freq",
        type=_count,
        default=None,
        help="evaluate every this many timesteps (0: never during training; default 25000, "
        "on --resume the run's)",
    )
    p.add_argument(
        "--eval-suite",
        default="test",
        help="evaluation instances: test (default), val (held-out train-distribution "
        "instances after the training suite), hard, paper or train",
    )
    p.add_argument(
        "--eval-episodes",
        type=int,
        default=None,
        help="evaluation instances, each once (default: the suite's size; val 100)",
    )
    p.add_argument("--resume", action="store_true", help="continue the run in --log-dir")
    p.add_argument(
        "--init-from",
        default=None,
        metavar="PATH",
        help="new maskable_ppo run only: start from the policy weights of a model .zip "
        "written by training.pretrain (only its policy parameters are read, without "
        "unpickling; spaces and network shapes must match)",
    )
    p.add_argument("--device", default="cpu", help="torch device (default cpu)")
    p.add_argument(
        "--torch-threads",
        type=int,
        default=None,
        help="torch intra-op threads (default 1; keep it fixed across resumes)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-tensorboard", action="store_true", help="no TensorBoard logs")
    p.add_argument("-v", "--verbose", type=int, default=1, help="SB3 verbosity (0, 1, 2)")
    return p.parse_args(argv)


def _fail(msg: str) -> SystemExit:
    return SystemExit(f"error: {msg}")


def _new_config(args: argparse.Namespace, argv: Sequence[str]) -> dict[str, Any]:
    algo = args.algo or "maskable_ppo"
    env_id = args.env or ENV_ID
    raw, overrides, env_over = resolve_hyperparams(
        algo, env_id, args.conf_file, args.hyperparams, args.env_kwargs
    )
    if args.n_envs is not None:
        raw["n_envs"] = args.n_envs
    if args.n_timesteps is not None:
        raw["n_timesteps"] = args.n_timesteps
    _, settings = prepare_hyperparams(raw)  # validates the block
    init_from = _init_from(args.init_from, algo, settings)
    train_size = int(settings["env_kwargs"].get("suite_size") or SUITES["train"].default_size)
    spec = EvalSpec(args.eval_suite, args.eval_episodes, train_size)
    return {
        "algo": algo,
        "env_id": env_id,
        "seed": 0 if args.seed is None else int(args.seed),
        "hyperparams": raw,
        "conf_file": str(args.conf_file or HYPERPARAMS_DIR / f"{algo}.yml"),
        "overrides": {"hyperparams": overrides, "env_kwargs": env_over},
        "init_from": init_from,
        "n_envs": settings["n_envs"],
        "total_timesteps": settings["n_timesteps"],
        "env_kwargs": settings["env_kwargs"],
        "eval": spec.to_json() | {"suite_arg": args.eval_suite},
        "eval_env_kwargs": spec.env_kwargs(settings["env_kwargs"]),
        "torch_threads": 1 if args.torch_threads is None else int(args.torch_threads),
        "save_freq": DEFAULT_SAVE_FREQ if args.save_freq is None else int(args.save_freq),
        "eval_freq": DEFAULT_EVAL_FREQ if args.eval_freq is None else int(args.eval_freq),
        "created": _now(),
        "argv": list(argv),
    }


def _init_from(path: str | None, algo: str, settings: Mapping[str, Any]) -> dict[str, str] | None:
    """``config.json`` record of ``--init-from``: absolute path and SHA-256 (checked early)."""
    if path is None:
        return None
    if algo != "maskable_ppo":
        raise _fail(f"--init-from supports --algo maskable_ppo only, not {algo}")
    if settings["normalize"] is not None:
        raise _fail(
            "--init-from with normalize: the pretrained policy was trained on raw "
            "observations; set normalize: false"
        )
    p = Path(path).resolve()
    if not p.is_file():
        raise _fail(f"--init-from: {p} does not exist")
    return {"path": str(p), "sha256": _sha256(p)}


def _check_resume_args(args: argparse.Namespace, config: Mapping[str, Any]) -> None:
    if args.init_from is not None:
        raise _fail(
            "--init-from starts a new run and cannot be combined with --resume (the "
            "checkpoint already holds the run's weights)"
        )
    for opt, key, value in (
        ("--algo", "algo", args.algo),
        ("--env", "env_id", args.env),
        ("--seed", "seed", args.seed),
        ("--n-envs", "n_envs", args.n_envs),
    ):
        if value is not None and value != config[key]:
            raise _fail(
                f"{opt} {value} differs from the run's {config[key]!r}; a resumed run keeps "
                "its settings (start a new run in another --log-dir instead)"
            )
    for opt, value in (
        ("--hyperparams", args.hyperparams),
        ("--env-kwargs", args.env_kwargs),
        ("--conf-file", args.conf_file),
        ("--eval-episodes", args.eval_episodes),
    ):
        if value is not None:
            raise _fail(f"{opt} cannot change on --resume (the run's config.json is used)")
    if args.eval_suite != "test" and args.eval_suite != config["eval"]["suite_arg"]:
        raise _fail("--eval-suite cannot change on --resume")


def _load_state(run_dir: Path, algo: str) -> dict[str, Any]:
    path = run_dir / STATE
    if not path.exists():
        raise _fail(f"{run_dir} has config.json but no checkpoint ({STATE}); nothing to resume")
    state = json.loads(path.read_text(encoding="utf-8"))
    if state.get("checkpoint_version") != CHECKPOINT_VERSION:
        raise _fail(f"{path}: unsupported checkpoint version {state.get('checkpoint_version')}")
    for name, digest in state["files"].items():
        f = run_dir / name
        if not f.exists() or _sha256(f) != digest:
            raise _fail(
                f"checkpoint file {f} is missing or does not match {STATE} (a crash while "
                "committing a checkpoint?); the checkpoint is inconsistent"
            )
    if state["algo"] != algo:
        raise _fail(f"{path} is a {state['algo']} checkpoint, config.json says {algo}")
    return state


def _make_vec(
    env_id: str,
    env_kwargs: Mapping[str, Any],
    n_envs: int,
    vec: str,
    monitor_dir: Path | None,
    append: bool,
    wrappers: Sequence[tuple[str, Mapping[str, Any]]] = (),
) -> VecEnv:
    fns = [
        functools.partial(
            make_env,
            env_id,
            dict(env_kwargs),
            None if monitor_dir is None else monitor_dir / f"train_{i}.monitor.csv",
            None,
            append,
            list(wrappers),
        )
        for i in range(n_envs)
    ]
    if vec == "subproc" and n_envs > 1:
        return SubprocVecEnv(fns)
    return DummyVecEnv(fns)


def _export_fn(config: Mapping[str, Any]) -> Callable[[BaseAlgorithm, Path], None]:
    def export(model: BaseAlgorithm, path: Path) -> None:
        export_npz(
            model,
            path,
            env_id=config["env_id"],
            env_kwargs=config["env_kwargs"],
            algo=config["algo"],
            meta={"seed": config["seed"], "run_created": config["created"]},
            vec_normalize=model.get_vec_normalize_env(),
        )

    return export


class _Session:
    """One training session of a run: env, model, callbacks, checkpointing."""

    def __init__(self, args: argparse.Namespace, argv: Sequence[str]) -> None:
        self.t_start = time.time()
        self.args = args
        algo0 = args.algo or "maskable_ppo"
        seed0 = 0 if args.seed is None else args.seed
        self.run_dir = Path(args.log_dir or f"runs/{algo0}_{seed0}")
        cfg_path = self.run_dir / CONFIG
        self.state: dict[str, Any] | None = None
        if args.resume:
            if not cfg_path.exists():
                raise _fail(f"--resume: {cfg_path} not found (no run in {self.run_dir})")
            self.config = json.loads(cfg_path.read_text(encoding="utf-8"))
            _check_resume_args(args, self.config)
            self.state = _load_state(self.run_dir, self.config["algo"])
        else:
            if cfg_path.exists():
                raise _fail(
                    f"{self.run_dir} already holds a run; pass --resume to continue it "
                    "or choose another --log-dir"
                )
            self.config = _new_config(args, argv)
            self.run_dir.mkdir(parents=True, exist_ok=True)
            # config.json is written by build(), once the model (and --init-from) is ready.
        cfg = self.config
        self.algo: str = cfg["algo"]
        self.seed: int = cfg["seed"]
        self.budget = int(
            args.n_timesteps
            if args.n_timesteps is not None
            else (self.state or cfg)["total_timesteps"]
        )
        self.algo_kwargs, self.settings = prepare_hyperparams(cfg["hyperparams"])
        self.wall_before = float(self.state["wall_time_s"]) if self.state else 0.0
        self.sessions = int(self.state["sessions"]) + 1 if self.state else 1
        self.best_mean_reward = (self.state or {}).get("eval", {}).get("best_mean_reward")
        self.eval_cb: EvalCallback | None = None
        self.save_freq = int(cfg["save_freq"] if args.save_freq is None else args.save_freq)
        self.eval_freq = int(cfg["eval_freq"] if args.eval_freq is None else args.eval_freq)

    # -- set-up ----------------------------------------------------------------------------
    def build(self) -> None:
        cfg, args = self.config, self.args
        torch.set_num_threads(int(args.torch_threads or cfg["torch_threads"]))
        resumed = self.state is not None
        venv = _make_vec(
            cfg["env_id"],
            cfg["env_kwargs"],
            cfg["n_envs"],
            args.vec,
            self.run_dir / "monitor",
            append=resumed,
            wrappers=self.settings["env_wrapper"],
        )
        norm = self.settings["normalize"]
        if norm is not None:
            if resumed:
                venv = VecNormalize.load(str(self.run_dir / VECNORM), venv)
                venv.training = True
            else:
                venv = VecNormalize(venv, **norm)
        self.venv = venv
        tb = None if args.no_tensorboard else str(self.run_dir / "tb")
        if resumed:
            assert self.state is not None
            model = ALGOS[self.algo].load(
                self.run_dir / LATEST,
                env=venv,
                device=args.device,
                tensorboard_log=tb,
                verbose=args.verbose,
            )
            if isinstance(model, OffPolicyAlgorithm):
                model.load_replay_buffer(self.run_dir / REPLAY)
            if model.num_timesteps != self.state["num_timesteps"]:
                raise _fail("latest.zip and state.json disagree on num_timesteps")
            _restore_rng(self.state["rng"], model)
            venv.seed(_derived_seed(self.seed, model.num_timesteps))
        else:
            venv.seed(self.seed)
            model = build_model(
                self.algo,
                venv,
                self.settings["policy"],
                self.algo_kwargs,
                seed=self.seed,
                device=args.device,
                tensorboard_log=tb,
                verbose=args.verbose,
            )
            self._init_weights(model)
            atomic_write_json(self.run_dir / CONFIG, cfg)
        self.model = model

    def _init_weights(self, model: BaseAlgorithm) -> None:
        """Load ``--init-from`` (new runs only); its SHA-256 must be the recorded one."""
        init = self.config.get("init_from")
        if not init:
            return
        try:
            digest = load_policy_weights(model, init["path"])
        except (OSError, ValueError) as e:
            raise _fail(f"--init-from: {e}") from e
        if digest != init["sha256"]:
            raise _fail(f"--init-from: {init['path']} changed while the run was starting")

    def _eval_callback(self) -> EvalCallback | None:
        freq = self.eval_freq
        if freq <= 0:
            return None
        cfg = self.config
        spec = cfg["eval"]
        lo, hi = spec["indices"]
        eval_env: VecEnv = DummyVecEnv(
            [
                functools.partial(
                    make_env, cfg["env_id"], cfg["eval_env_kwargs"], None, list(range(lo, hi))
                )
            ]
        )
        if self.settings["normalize"] is not None:
            eval_env = VecNormalize(eval_env, training=False, norm_reward=False)
        n_envs = self.model.n_envs
        kwargs: dict[str, Any] = {
            "n_eval_episodes": hi - lo,
            "eval_freq": max(freq // n_envs, 1),
            "log_path": str(self.run_dir / "eval"),
            "best_model_save_path": None,
            "deterministic": True,
            "verbose": self.args.verbose,
            "warn": False,
            "callback_on_new_best": SaveBestCallback(self.run_dir, _export_fn(cfg)),
            "callback_after_eval": AfterEvalCallback(
                self.run_dir / EVALS, self.t_start, self.wall_before
            ),
        }
        cb: EvalCallback
        if self.algo == "maskable_ppo":
            cb = MaskableEvalCallback(eval_env, use_masking=True, **kwargs)
        else:
            cb = EvalCallback(eval_env, **kwargs)
        # Evaluate on the same timestep grid after a resume, keep the best so far.
        cb.n_calls = self.model.num_timesteps // n_envs
        if self.best_mean_reward is not None:
            cb.best_mean_reward = float(self.best_mean_reward)
        old = self.run_dir / "eval" / "evaluations.npz"
        if self.state is not None and old.exists():
            with np.load(old) as f:
                keep = f["timesteps"] <= self.model.num_timesteps
                cb.evaluations_timesteps = f["timesteps"][keep].tolist()
                cb.evaluations_results = f["results"][keep].tolist()
                cb.evaluations_length = f["ep_lengths"][keep].tolist()
                if "successes" in f.files:
                    cb.evaluations_successes = f["successes"][keep].tolist()
        return cb

    # -- checkpoints -----------------------------------------------------------------------
    def wall_time(self) -> float:
        return self.wall_before + time.time() - self.t_start

    def save_checkpoint(self) -> None:
        """Commit ``latest.zip`` (+ replay buffer, + VecNormalize) and then ``state.json``."""
        model, run_dir = self.model, self.run_dir
        files: dict[str, str] = {}
        with AtomicGroup() as group:
            if isinstance(model, OffPolicyAlgorithm):
                tmp = group.stage(run_dir / REPLAY)
                model.save_replay_buffer(tmp)
                files[REPLAY] = _sha256(tmp)
            vn = model.get_vec_normalize_env()
            if vn is not None:
                tmp = group.stage(run_dir / VECNORM)
                vn.save(str(tmp))
                files[VECNORM] = _sha256(tmp)
            tmp = group.stage(run_dir / LATEST)
            model.save(tmp)
            files[LATEST] = _sha256(tmp)
            best = self.best_mean_reward
            if self.eval_cb is not None and math.isfinite(self.eval_cb.best_mean_reward):
                best = float(self.eval_cb.best_mean_reward)
            state = {
                "checkpoint_version": CHECKPOINT_VERSION,
                "algo": self.algo,
                "env_id": self.config["env_id"],
                "seed": self.seed,
                "num_timesteps": int(model.num_timesteps),
                "total_timesteps": self.budget,
                "episodes": int(model._episode_num),
                "wall_time_s": self.wall_time(),
                "sessions": self.sessions,
                "saved_at": _now(),
                "files": files,
                "eval": {"best_mean_reward": best},
                "rng": _rng_state(model),
                "versions": package_versions(),
            }
            group.stage(run_dir / STATE).write_text(json.dumps(state), encoding="utf-8")
        self.state = state

    # -- run -------------------------------------------------------------------------------
    def learn(self) -> bool:
        """Train up to the budget; ``False`` if interrupted (Ctrl-C)."""
        model = self.model
        callbacks: list[BaseCallback] = [CheckpointCallback(self.save_freq, self.save_checkpoint)]
        self.eval_cb = self._eval_callback()
        if self.eval_cb is not None:
            callbacks.append(self.eval_cb)
        sb3_bar = False
        if not self.args.no_progress:
            if importlib.util.find_spec("rich") and importlib.util.find_spec("tqdm"):
                sb3_bar = True
            else:
                callbacks.append(TqdmCallback())
        remaining = self.budget - model.num_timesteps
        if remaining <= 0:
            print(f"{self.run_dir}: already at {model.num_timesteps} >= {self.budget} timesteps")
            return True
        # An eval env is always a DummyVecEnv; SB3 warns when the training env is not.
        warnings.filterwarnings("ignore", message="Training and eval env are not of the same type")
        try:
            model.learn(
                total_timesteps=remaining,
                callback=CallbackList(callbacks),
                reset_num_timesteps=self.state is None,
                tb_log_name="run",
                progress_bar=sb3_bar,
            )
        except KeyboardInterrupt:
            last = self.state["num_timesteps"] if self.state else None
            print(
                f"\ninterrupted at {model.num_timesteps} timesteps; the last checkpoint is at "
                f"{last} timesteps. Continue with: python -m training.train --log-dir "
                f"{shlex.quote(str(self.run_dir))} --resume",
                file=sys.stderr,
            )
            return False
        return True

    def finish(self, argv: Sequence[str]) -> dict[str, Any]:
        """Final checkpoint, final model, ``policy.npz``, final evaluation, ``run.json``."""
        model, cfg, run_dir = self.model, self.config, self.run_dir
        self.save_checkpoint()
        with atomic_path(run_dir / FINAL) as tmp:
            model.save(tmp)
        _export_fn(cfg)(model, run_dir / POLICY)
        lo, hi = cfg["eval"]["indices"]
        final = evaluate_npz(
            run_dir / POLICY, cfg["env_id"], cfg["eval_env_kwargs"], range(lo, hi), use_masks=True
        )
        atomic_write_json(run_dir / "final_eval.json", final)
        s = final["summary"]
        print(
            f"final evaluation on {cfg['eval']['suite']} ({s['n_episodes']} instances, masks): "
            f"success {s['success_rate']:.1%}, mean return {s['mean_return']:.4f}, "
            f"median cost/direct {s['median_cost_over_direct']}"
        )
        state = self.state or {}
        record = {
            "command": " ".join(shlex.quote(a) for a in ["python", "-m", "training.train", *argv]),
            "argv": list(argv),
            "first_command": cfg["argv"],
            "cwd": os.getcwd(),
            "algo": self.algo,
            "seed": self.seed,
            "env_id": cfg["env_id"],
            "env_kwargs": cfg["env_kwargs"],
            "eval": cfg["eval"],
            "eval_env_kwargs": cfg["eval_env_kwargs"],
            "hyperparams": cfg["hyperparams"],
            "init_from": cfg.get("init_from"),
            "n_envs": cfg["n_envs"],
            "vec": self.args.vec,
            "torch_threads": torch.get_num_threads(),
            "total_timesteps": self.budget,
            "num_timesteps": int(model.num_timesteps),
            "episodes": int(model._episode_num),
            "wall_time_s": state.get("wall_time_s", self.wall_time()),
            "sessions": self.sessions,
            "final_eval": s,
            "policy": {"path": POLICY, "sha256": _sha256(run_dir / POLICY)},
            "versions": package_versions(),
            "machine": {
                "platform": platform.platform(),
                "processor": platform.processor(),
                "cpu_count": os.cpu_count(),
            },
            "finished": _now(),
        }
        atomic_write_json(run_dir / RUN, record)
        return record

    def close(self) -> None:
        for env in (getattr(self, "venv", None), getattr(self.eval_cb, "eval_env", None)):
            if env is not None:
                env.close()


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the exit status (130 when interrupted).

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name; default ``sys.argv[1:]``.

    Returns
    -------
    int
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(argv)
    # Argument validation of torch distributions costs ~10% of a MaskablePPO step here.
    Distribution.set_default_validate_args(False)
    register_envs()
    session = _Session(args, argv)
    try:
        session.build()
        done = session.learn()
        if not done:
            return 130
        session.finish(argv)
    finally:
        session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())

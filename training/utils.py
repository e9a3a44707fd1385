"""Hyperparameters, models, initial weights and RNG state of the training runs.

The rl-zoo3 ``utils`` of :mod:`training.train`: the hyperparameter files and overrides
(``training/hyperparams/<algo>.yml``), building a model, loading the policy weights of
a ``.zip`` (``--init-from``), the RNG states a checkpoint saves, and the run directory's
file names.
"""

from __future__ import annotations

import base64
import inspect
import json
import os
import random
import re
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.utils import LinearSchedule
from stable_baselines3.common.vec_env import VecEnv

from attgym.envs import ENV_ID
from attgym.io import sha256_file
from attgym.model.limits import is_bool
from training.envs import parse_wrappers
from training.lean_ppo import LeanMaskablePPO

#: Algorithms by CLI name.
ALGOS: dict[str, type[BaseAlgorithm]] = {"maskable_ppo": LeanMaskablePPO, "ppo": PPO, "dqn": DQN}

#: Default hyperparameter files, ``<algo>.yml``.
HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"

#: The files of a run directory (module docstring of :mod:`training.train`).
LATEST, REPLAY, VECNORM, STATE = "latest.zip", "replay_buffer.pkl", "vecnormalize.pkl", "state.json"
CONFIG, RUN, POLICY, FINAL = "config.json", "run.json", "policy.npz", "final_model.zip"
BEST, BEST_POLICY, EVALS = "best_model.zip", "best_policy.npz", "evaluations.jsonl"

#: Folder of the policy evaluated at each evaluation (``policy_<steps>.npz``).
CHECKPOINT_POLICIES = "eval/policies"

CHECKPOINT_VERSION = 1

#: Defaults of ``--save-freq`` and ``--eval-freq`` (timesteps) for a new run.
DEFAULT_SAVE_FREQ, DEFAULT_EVAL_FREQ = 50_000, 25_000

#: Evaluation and selection suite of a training run: never ``test`` (the final score).
DEFAULT_EVAL_SUITE = "val"

#: Entries of a hyperparameter block that are not keyword arguments of the algorithm.
META_KEYS = ("n_envs", "n_timesteps", "policy", "env_kwargs", "normalize", "env_wrapper")

#: Arguments that accept ``lin_<x>`` (linear schedule from x to 0).
SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")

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
    if not isinstance(value, int | float) or is_bool(value):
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
    env_kwargs: Mapping[str, Any] | None = None,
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
        :func:`prepare_hyperparams`), ``"SlotPolicy"``: the action-scoring policy
        (:class:`training.slot_policy.SlotActorCriticPolicy`, MaskablePPO only), or
        ``"PriorPolicy"``: the MLP with a learned linear prior on its logits
        (:class:`training.prior_policy.PriorActorCriticPolicy`, MaskablePPO only).
    algo_kwargs : mapping
        The algorithm's keyword arguments (first output of :func:`prepare_hyperparams`).
    seed : int
        Seeds torch, numpy, Python's ``random`` and the action space (SB3's ``seed``).
    device : str
    tensorboard_log : str, optional
    verbose : int
    env_kwargs : mapping, optional
        The environment's arguments: ``"SlotPolicy"`` and ``"PriorPolicy"`` read the
        observation's layout from them, and the layout arguments absent from them from
        ``env`` (unless ``policy_kwargs`` has ``observation``).

    Returns
    -------
    BaseAlgorithm
    """
    policy_obj: Any = policy
    if policy in ("SlotPolicy", "PriorPolicy"):
        if algo != "maskable_ppo":
            raise ValueError(f"policy {policy!r} is for maskable_ppo, not {algo!r}")
        from training.prior_policy import PriorActorCriticPolicy, with_observation
        from training.slot_policy import SlotActorCriticPolicy

        policy_obj = SlotActorCriticPolicy if policy == "SlotPolicy" else PriorActorCriticPolicy
        algo_kwargs = {
            **algo_kwargs,
            "policy_kwargs": with_observation(  # the env's defaults fill what env_kwargs omit
                algo_kwargs.get("policy_kwargs") or {}, env_kwargs or {}, env
            ),
        }
    return ALGOS[algo](
        policy_obj,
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
    digest = sha256_file(path)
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


# --------------------------------------------------------------------------- RNG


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

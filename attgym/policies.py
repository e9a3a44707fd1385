"""Policies for evaluation: a policy maps ``(observation, action_mask, env)`` to an action.

A policy is whatever chooses the next link of ``attgym/ConstrainedSlew-v0``
(:class:`attgym.envs.ConstrainedSlewEnv`): a learned network, a heuristic or a planner.
:func:`attgym.benchmark.runner.run_policy` scores any of them on a suite against the
A* reference. This module never imports an RL framework at import time; torch and
sb3-contrib are imported only inside the two functions that read SB3 ``.zip`` files.

Policies
--------
=====================  ==========================================================
:class:`Policy`        base class: ``act(observation, action_mask, env) -> int``,
                       ``reset(env, seed)`` at the start of each episode
:class:`MLPPolicy`     actor MLP in NumPy, masked argmax; from a weights-only ``.npz``
                       (:meth:`MLPPolicy.from_npz`) or the weights of an SB3 ``.zip``
:class:`GreedyPolicy`  the valid neighbour nearest to the goal (docs/design.md §3 distance),
                       avoiding revisits when it can
:class:`RandomPolicy`  uniform over the valid actions, seeded
:class:`AStarPolicy`   a :class:`PlannerPolicy`: runs :func:`attgym.planning.plan` on
                       the instance (effort A* C1 by default) and follows its path
:class:`CallablePolicy`  a user function ``f(observation, action_mask, env) -> action``
=====================  ==========================================================

:func:`load_policy` turns a string into a policy (the ``--policy`` argument of
``attgym evaluate``):

=========================  ==================================================================
spec                       policy
=========================  ==================================================================
``"reference"``            the shipped ``attgym/data/policies/reference.npz``
``path/to/policy.npz``     :meth:`MLPPolicy.from_npz` (safe: arrays only, no code runs)
``path/to/model.zip``      an SB3 model: only the weights (``policy.pth``, read with
                           ``torch.load(weights_only=True)``); ``trust=True`` uses SB3's full
                           ``load`` instead, which unpickles the file (runs its code)
``"module:function"``      your own Python callable (or :class:`Policy` instance/class)
``"greedy"``, ``"random"``  :class:`GreedyPolicy`, :class:`RandomPolicy`
``"rollout"``              :class:`RolloutPolicy` (greedy on the rollout cost features)
``"rollout-feasible"``     :class:`FeasibleRolloutPolicy` (greedy on v1's certified-feasible
                           rollout hint; runs in ``attgym/ConstrainedSlew-v1``)
``"astar"``                effort A* with C1 (:class:`AStarPolicy`, solver name
                           ``"astar-effort-C1"``, that of the stored reference);
                           ``"astar-effort-C0"``, ``"astar-effort-C2"``, ``"astar-metric"``
                           likewise (``"astar-C0"`` ... ``"astar-C2"`` are aliases)
=========================  ==================================================================

The ``.npz`` policy format
--------------------------
``attgym-mlp-policy`` version 1, written by ``training/export.py`` (``export_npz``) and
:meth:`MLPPolicy.to_npz`. Arrays:

===========================  =========================================================
name                         content
===========================  =========================================================
``W0, b0, ..., W{L-1}, ...``  hidden layers, ``W`` shaped (in, out): ``h = act(h @ W + b)``
``Wout, bout``               the last layer, ``Wout`` shaped (last width, n_actions)
``activation``               string: ``"tanh"`` or ``"relu"`` (all hidden layers)
``n_hidden``                 ``L`` (may be 0)
``obs_dim``, ``n_actions``   integers, checked against the environment's spaces
``output``                   ``"logits"`` (PPO, MaskablePPO) or ``"q_values"`` (DQN)
``env_id``                   string, ``"attgym/ConstrainedSlew-v0"``
``env_kwargs_json``          JSON of the training environment's arguments;
                             ``max_cones`` and ``mask_visited`` shape the observation
                             and are used when the policy is evaluated
``algo``, ``meta_json``      algorithm name; JSON of free metadata (seed, steps, ...)
``format``                   ``"attgym-mlp-policy"``; ``format_version``: 1
``obs_mean``, ``obs_var``    optional observation normalisation (VecNormalize):
                             ``clip((obs - mean) / sqrt(var + obs_epsilon), -obs_clip,
                             obs_clip)`` (defaults 1e-8 and 10)
===========================  =========================================================

A file without ``format`` may instead store ``W`` shaped (out, in), as torch ``Linear``
weights; the layout is then inferred from ``obs_dim`` and ``n_actions`` (an ambiguous
file is refused). The action is ``argmax`` of the outputs over the valid actions (the
deterministic policy; ties go to the lower action index). Files are read with
``np.load(path, allow_pickle=False)``: an ``.npz`` can hold no code.
"""

from __future__ import annotations

import importlib
import io
import json
import os
import re
import warnings
import zipfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

__all__ = [
    "ACTIVATIONS",
    "BUILTIN_POLICIES",
    "NPZ_FORMAT",
    "NPZ_FORMAT_VERSION",
    "OBSERVATION_ENV_KWARGS",
    "REFERENCE_POLICY_PATH",
    "AStarPolicy",
    "CallablePolicy",
    "ExternalModelWarning",
    "GreedyPolicy",
    "MLPPolicy",
    "PlannerPolicy",
    "PlannerSolution",
    "Policy",
    "PolicyError",
    "RandomPolicy",
    "RolloutPolicy",
    "SB3Policy",
    "load_policy",
    "load_sb3_zip_trusted",
    "load_sb3_zip_weights",
    "mlp_from_state_dict",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Hidden-layer activations of :class:`MLPPolicy`.
ACTIVATIONS: dict[str, Callable[[FloatArray], FloatArray]] = {
    "tanh": np.tanh,
    "relu": lambda x: np.maximum(x, 0.0),
}

#: The shipped reference policy (may be absent in a source checkout).
REFERENCE_POLICY_PATH = Path(__file__).resolve().parent / "data" / "policies" / "reference.npz"

#: Environment id the policies act in.
_ENV_ID = "attgym/ConstrainedSlew-v0"

#: Environment arguments that shape the observation or the mask; a policy carries them
#: from training to evaluation (:attr:`Policy.env_kwargs`).
OBSERVATION_ENV_KWARGS = (
    "max_cones",
    "mask_visited",
    "turn_features",
    "rollout_features",
    "feasibility_features",
)

#: Entries per cone row of the observation (see the environment).
_CONE_FIELDS = 10  # ConstrainedSlew-v0

#: The ``format`` entry of policy files (``training/export.py`` writes them).
NPZ_FORMAT = "attgym-mlp-policy"
NPZ_FORMAT_VERSION = 1

#: Oldest torch whose ``torch.load(weights_only=True)`` cannot be made to run code
#: (CVE-2025-32434 was fixed in 2.6.0); the ``train`` extra requires it.
MIN_SAFE_TORCH = (2, 6)

#: Largest ``policy.pth`` read from an SB3 zip (a zip bomb guard), bytes.
_MAX_PTH_BYTES = 1 << 30

#: Largest total of the (uncompressed) arrays of a policy ``.npz``, bytes: the same
#: guard, checked on the zip's directory before anything is decompressed.
_MAX_NPZ_BYTES = 1 << 30


def torch_is_safe(version: str) -> bool:
    """Whether a torch version string is at least :data:`MIN_SAFE_TORCH`.

    Parameters
    ----------
    version : str
        ``torch.__version__``, e.g. ``"2.13.0+cpu"``.

    Returns
    -------
    bool
        False also for a version that can not be read.
    """
    m = re.match(r"(\d+)\.(\d+)", version)
    return m is not None and (int(m.group(1)), int(m.group(2))) >= MIN_SAFE_TORCH


class PolicyError(ValueError):
    """A policy that cannot be loaded or cannot act in the given environment."""


class ExternalModelWarning(UserWarning):
    """A model file made outside attgym is being loaded."""


# --------------------------------------------------------------------------- base classes


class Policy:
    """Base class of evaluation policies.

    Subclasses implement :meth:`act`; :meth:`reset` is called by
    :func:`attgym.benchmark.runner.run_policy` after every ``env.reset`` with a
    per-instance seed. Calling the policy is :meth:`act`.

    Attributes
    ----------
    name : str
        Label of the solver in results and reports.
    env_kwargs : dict
        Environment arguments the policy needs (keys of :data:`OBSERVATION_ENV_KWARGS`);
        evaluation builds the environment with them.
    deterministic : bool
        Whether the policy's actions depend only on the episode (not on a seed).
    """

    name: str = "policy"
    env_kwargs: dict[str, Any]
    deterministic: bool = True

    def __init__(self) -> None:
        self.env_kwargs = {}

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Start an episode (called after ``env.reset``); default: nothing."""

    def act(self, observation: NDArray[Any], action_mask: BoolArray, env: Any) -> int:
        """Choose an action.

        Parameters
        ----------
        observation : ndarray, shape (obs_dim,)
            The environment's observation.
        action_mask : ndarray of bool, shape (52,)
            Valid actions (``info["action_mask"]``).
        env : ConstrainedSlewEnv
            The environment (the unwrapped one), for policies that read its state.

        Returns
        -------
        int
            An action in ``0..51``.
        """
        raise NotImplementedError

    def check_env(self, env: Any) -> None:
        """Raise :class:`PolicyError` if the policy cannot act in ``env``; default: accept."""

    def __call__(self, observation: NDArray[Any], action_mask: BoolArray, env: Any) -> int:
        """Same as :meth:`act`."""
        return self.act(observation, action_mask, env)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


@dataclass(frozen=True)
class PlannerSolution:
    """A planner's answer for one instance.

    Attributes
    ----------
    waypoints : ndarray, shape (k, 3)
        MRPs from the exact start to the exact goal attitude.
    node_path : ndarray of int64, shape (k,)
        Grid node indices (the environment's node numbering).
    search_time_s : float
        Time of the search itself, s (not the grid set-up, not the final evaluation).
    expansions : int or None
        Node expansions.
    """

    waypoints: FloatArray
    node_path: NDArray[np.int64]
    search_time_s: float
    expansions: int | None


class PlannerPolicy(Policy):
    """A policy that plans the whole path of an instance at once.

    :func:`attgym.benchmark.runner.run_policy` calls :meth:`solve` on each instance
    instead of stepping the environment. In an environment, :meth:`act` follows the
    planned path link by link (planning at the first step of each episode).
    """

    def __init__(self) -> None:
        super().__init__()
        self._path: NDArray[np.int64] | None = None
        self._for: Any = None

    def solve(self, scenario: Any) -> PlannerSolution:
        """Plan the instance; raise :class:`attgym.planning.PlanningError` on failure."""
        raise NotImplementedError

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Forget the path of the previous episode."""
        self._path = None
        self._for = None

    def act(self, observation: NDArray[Any], action_mask: BoolArray, env: Any) -> int:
        """The action that moves along the planned path from the current node."""
        from attgym.scenarios.sampling import endpoint_grid

        scenario = env.scenario
        path = env.node_path
        if self._path is None or self._for is not scenario or len(path) == 1:
            self._path = self.solve(scenario).node_path
            self._for = scenario
        plan_path = self._path
        k = len(path) - 1
        if k + 1 >= len(plan_path) or not np.array_equal(path, plan_path[: k + 1]):
            raise PolicyError(
                f"{self.name}: the episode left the planned path (visited {path.tolist()}, "
                f"planned {plan_path.tolist()}); call policy.reset(env) after env.reset()"
            )
        grid, _, _ = endpoint_grid(scenario)
        targets = grid.slot_targets(int(plan_path[k]))
        mask = np.asarray(action_mask, dtype=bool)
        hits = np.flatnonzero((targets == int(plan_path[k + 1])) & mask)
        if hits.size == 0:
            raise PolicyError(
                f"{self.name}: no valid action links node {int(plan_path[k])} to the planned "
                f"next node {int(plan_path[k + 1])}"
            )
        return int(hits[0])


# --------------------------------------------------------------------------- MLP policy


def _as_str(a: NDArray[Any], name: str, where: str) -> str:
    if a.dtype.kind not in "US":
        raise PolicyError(f"{where}: array {name!r} must be a string, got dtype {a.dtype}")
    if a.size != 1:
        raise PolicyError(f"{where}: array {name!r} must hold one string, got shape {a.shape}")
    v = a.reshape(()).item()
    return v.decode() if isinstance(v, bytes) else str(v)


def _as_int(a: NDArray[Any], name: str, where: str) -> int:
    if a.size != 1 or a.dtype.kind not in "iu":
        raise PolicyError(
            f"{where}: array {name!r} must be one integer, got dtype {a.dtype} shape {a.shape}"
        )
    return int(a.reshape(()).item())


def _env_id_of(env: Any) -> str:
    """The id of an environment built directly (no ``spec``): v1 for its class, else v0."""
    from attgym.envs import ENV_ID_V1
    from attgym.envs.constrained_slew import ConstrainedSlewEnvV1

    v1 = isinstance(getattr(env, "unwrapped", env), ConstrainedSlewEnvV1)
    return ENV_ID_V1 if v1 else _ENV_ID


def _infer_max_cones(obs_dim: int, env_kwargs: Mapping[str, Any] | None = None) -> int | None:
    """``max_cones`` that gives ``obs_dim`` with the feature blocks of ``env_kwargs``."""
    from attgym.envs.constrained_slew import observation_layout

    kw = env_kwargs or {}
    lay = observation_layout(
        0,
        bool(kw.get("turn_features", False)),
        bool(kw.get("rollout_features", False)),
        bool(kw.get("feasibility_features", False)),
    )
    n, r = divmod(obs_dim - lay["slot_rollout_feasible_best"].stop, _CONE_FIELDS)
    return n if r == 0 and n >= 0 else None


class MLPPolicy(Policy):
    """A deterministic actor MLP evaluated in NumPy (masked argmax of the outputs).

    Parameters
    ----------
    weights : sequence of ndarray
        ``W`` of each layer, hidden layers then the action head, shaped (out, in) as
        torch ``Linear`` weights.
    biases : sequence of ndarray
        ``b`` of each layer, shaped (out,).
    activation : str or sequence of str
        ``"tanh"`` or ``"relu"``, for all hidden layers or one per hidden layer.
    name : str
    env_id : str
        Environment id the policy was trained in.
    env_kwargs : mapping, optional
        Observation-shaping environment arguments (:data:`OBSERVATION_ENV_KWARGS`);
        ``max_cones`` is inferred from the input size when absent.
    obs_mean, obs_var : ndarray, optional
        Observation normalisation (VecNormalize statistics).
    obs_clip, obs_epsilon : float
        Clip bound and variance offset of the normalisation.
    algo : str
    output : {"logits", "q_values"}
        What the last layer gives (the action is its masked argmax either way).
    meta : dict, optional
        Free metadata (training run, seed, ...).
    training_env_kwargs : dict, optional
        All arguments of the training environment, for the record.

    Notes
    -----
    The arithmetic runs in the weights' dtype (float32 for exported networks), as
    ``h = act(h @ W.T + b)`` with ``W.T`` stored contiguously: the same operations as
    the reference reader ``training.export.NpzPolicy``, so both give the same actions.

    Raises
    ------
    PolicyError
        If the layer shapes do not chain, or an activation is unknown.
    """

    def __init__(
        self,
        weights: list[NDArray[Any]],
        biases: list[NDArray[Any]],
        activation: str | list[str] = "tanh",
        *,
        name: str = "mlp",
        env_id: str = _ENV_ID,
        env_kwargs: Mapping[str, Any] | None = None,
        obs_mean: NDArray[Any] | None = None,
        obs_var: NDArray[Any] | None = None,
        obs_clip: float = 10.0,
        obs_epsilon: float = 1e-8,
        algo: str = "",
        output: str = "logits",
        meta: dict[str, Any] | None = None,
        training_env_kwargs: dict[str, Any] | None = None,
    ) -> None:
        super().__init__()
        where = f"policy {name!r}"
        if len(weights) != len(biases) or not weights:
            raise PolicyError(
                f"{where}: needs as many biases as weights and at least one layer, got "
                f"{len(weights)} weights and {len(biases)} biases"
            )
        Ws = [np.asarray(w) for w in weights]
        bs = [np.asarray(b) for b in biases]
        for m, (W, b) in enumerate(zip(Ws, bs, strict=True)):
            if W.dtype.kind != "f" or b.dtype.kind != "f":
                raise PolicyError(
                    f"{where}: layer {m}: weights must be floating point, got {W.dtype}, {b.dtype}"
                )
            if W.ndim != 2 or b.shape != (W.shape[0],):
                raise PolicyError(
                    f"{where}: layer {m}: W must be 2-D (out, in) and b (out,), got W "
                    f"{W.shape} and b {b.shape}"
                )
            if not (np.all(np.isfinite(W)) and np.all(np.isfinite(b))):
                raise PolicyError(f"{where}: layer {m} has non-finite weights")
            if m > 0 and W.shape[1] != Ws[m - 1].shape[0]:
                raise PolicyError(
                    f"{where}: layer {m} takes {W.shape[1]} inputs but layer {m - 1} gives "
                    f"{Ws[m - 1].shape[0]} (W is shaped (out, in), as torch Linear weights)"
                )
        n_hidden = len(Ws) - 1
        acts = [activation] * n_hidden if isinstance(activation, str) else list(activation)
        if len(acts) != n_hidden:
            raise PolicyError(
                f"{where}: {len(acts)} activations for {n_hidden} hidden layers; give one "
                "for all or one per hidden layer"
            )
        for a in acts:
            if a not in ACTIVATIONS:
                raise PolicyError(f"{where}: activation {a!r} is not one of {sorted(ACTIVATIONS)}")
        if output not in ("logits", "q_values"):
            raise PolicyError(f"{where}: output {output!r} is not 'logits' or 'q_values'")
        self.dtype = np.result_type(*Ws, *bs)
        #: Layers as (W.T contiguous (in, out), b), in the compute dtype.
        self._layers = [
            (np.ascontiguousarray(W.T, dtype=self.dtype), np.asarray(b, dtype=self.dtype))
            for W, b in zip(Ws, bs, strict=True)
        ]
        self.activations = acts
        self.name = name
        self.env_id = env_id
        self.obs_dim = int(Ws[0].shape[1])
        self.n_actions = int(Ws[-1].shape[0])
        self.algo = algo
        self.output = output
        self.meta = dict(meta or {})
        self.training_env_kwargs = dict(training_env_kwargs or {})
        kw = {k: v for k, v in dict(env_kwargs or {}).items() if k in OBSERVATION_ENV_KWARGS}
        if "max_cones" not in kw:
            mc = _infer_max_cones(self.obs_dim, kw)
            if mc is not None and mc != 8:
                kw["max_cones"] = mc
        self.env_kwargs = kw
        self.obs_clip = float(obs_clip)
        self.obs_epsilon = float(obs_epsilon)
        self._norm: tuple[NDArray[Any], NDArray[Any], NDArray[Any]] | None = None
        if (obs_mean is None) != (obs_var is None):
            raise PolicyError(f"{where}: give both obs_mean and obs_var, or neither")
        if obs_mean is not None and obs_var is not None:
            mean, var = np.asarray(obs_mean), np.asarray(obs_var)
            for nm, arr in (("obs_mean", mean), ("obs_var", var)):
                if arr.shape != (self.obs_dim,) or arr.dtype.kind != "f":
                    raise PolicyError(
                        f"{where}: {nm} must be floats of shape ({self.obs_dim},), got "
                        f"{arr.dtype} {arr.shape}"
                    )
            if np.any(var < 0) or not (np.all(np.isfinite(var)) and np.all(np.isfinite(mean))):
                raise PolicyError(f"{where}: obs_mean and obs_var must be finite, obs_var >= 0")
            eps = np.asarray(obs_epsilon, dtype=var.dtype)
            self._norm = (mean, var, np.sqrt(var + eps))

    @property
    def weights(self) -> list[NDArray[Any]]:
        """``W`` of each layer, (out, in) as torch ``Linear`` weights."""
        return [W.T for W, _ in self._layers]

    @property
    def biases(self) -> list[NDArray[Any]]:
        """``b`` of each layer."""
        return [b for _, b in self._layers]

    # -- loading -----------------------------------------------------------------------------
    @classmethod
    def from_npz(cls, path: str | os.PathLike[str], name: str | None = None) -> MLPPolicy:
        """Read a weights-only ``.npz`` policy (format in the module docstring).

        Parameters
        ----------
        path : path-like
        name : str, optional
            Solver label; default ``"mlp:<file stem>"``.

        Returns
        -------
        MLPPolicy

        Raises
        ------
        PolicyError
            If the file is missing, not an ``.npz``, holds pickled objects, or an array
            is missing or malformed; the message names the file and the array.
        """
        p = Path(path)
        where = f"policy file {str(p)!r}"
        if not p.is_file():
            raise PolicyError(f"{where} does not exist")
        try:
            with zipfile.ZipFile(p) as zf:
                total = sum(info.file_size for info in zf.infolist())
        except (OSError, zipfile.BadZipFile, EOFError) as exc:
            raise PolicyError(f"{where}: not a readable .npz file: {exc}") from None
        if total > _MAX_NPZ_BYTES:
            raise PolicyError(
                f"{where}: its arrays hold {total} bytes uncompressed, more than the "
                f"{_MAX_NPZ_BYTES} bytes (1 GiB) a policy may have; not loaded"
            )
        try:
            with np.load(p, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except ValueError as exc:
            raise PolicyError(
                f"{where}: cannot read it without unpickling ({exc}); a policy .npz holds "
                "only numeric and string arrays"
            ) from None
        except (OSError, zipfile.BadZipFile, EOFError) as exc:
            raise PolicyError(f"{where}: not a readable .npz file: {exc}") from None
        for k in ("Wout", "bout", "activation", "obs_dim", "n_actions"):
            if k not in arrays:
                raise PolicyError(
                    f"{where}: missing array {k!r} (has {sorted(arrays)}); expected W0, b0, "
                    "..., Wout, bout, activation, obs_dim, n_actions, env_id, env_kwargs_json"
                )
        fmt = _as_str(arrays["format"], "format", where) if "format" in arrays else None
        if fmt is not None:
            version = _as_int(arrays.get("format_version", np.array(-1)), "format_version", where)
            if fmt != NPZ_FORMAT or version != NPZ_FORMAT_VERSION:
                raise PolicyError(
                    f"{where}: format {fmt!r} version {version}; this attgym reads "
                    f"{NPZ_FORMAT!r} version {NPZ_FORMAT_VERSION}"
                )
        n_hidden = 0
        while f"W{n_hidden}" in arrays:
            if f"b{n_hidden}" not in arrays:
                raise PolicyError(f"{where}: has W{n_hidden} but no b{n_hidden}")
            n_hidden += 1
        stray = sorted(k for k in arrays if re.fullmatch(r"[Wb]\d+", k) and int(k[1:]) >= n_hidden)
        if stray:
            raise PolicyError(
                f"{where}: layer arrays {stray} do not follow W0..W{n_hidden - 1} consecutively"
            )
        if "n_hidden" in arrays and _as_int(arrays["n_hidden"], "n_hidden", where) != n_hidden:
            raise PolicyError(
                f"{where}: n_hidden={int(arrays['n_hidden'])} but {n_hidden} hidden layers stored"
            )
        obs_dim = _as_int(arrays["obs_dim"], "obs_dim", where)
        n_actions = _as_int(arrays["n_actions"], "n_actions", where)
        Ws = [arrays[f"W{m}"] for m in range(n_hidden)] + [arrays["Wout"]]
        bs = [arrays[f"b{m}"] for m in range(n_hidden)] + [arrays["bout"]]
        for m, W in enumerate(Ws):
            if W.ndim != 2:
                raise PolicyError(f"{where}: layer {m} weights must be 2-D, got {W.shape}")
        if fmt is not None:
            in_out = True  # the attgym-mlp-policy layout: h @ W + b
        else:
            in_out = _infer_in_out(Ws, obs_dim, n_actions, where)
        if in_out:
            Ws = [W.T for W in Ws]
        act = arrays["activation"]
        if act.dtype.kind not in "US":
            raise PolicyError(f"{where}: array 'activation' must hold strings, got {act.dtype}")
        acts = [a.decode() if isinstance(a, bytes) else str(a) for a in act.reshape(-1).tolist()]
        activation: str | list[str] = acts[0] if len(acts) == 1 else acts
        env_id = _as_str(arrays["env_id"], "env_id", where) if "env_id" in arrays else _ENV_ID
        env_kwargs: dict[str, Any] = {}
        meta: dict[str, Any] = {}
        for key, target in (("env_kwargs_json", env_kwargs), ("meta_json", meta)):
            if key in arrays:
                text = _as_str(arrays[key], key, where)
                try:
                    val = json.loads(text) if text else {}
                except json.JSONDecodeError as exc:
                    raise PolicyError(f"{where}: {key} is not valid JSON: {exc}") from None
                if not isinstance(val, dict):
                    raise PolicyError(f"{where}: {key} must be a JSON object")
                target.update(val)

        def scalar(k: str, default: float) -> float:
            return float(arrays[k].reshape(()).item()) if k in arrays else default

        pol = cls(
            Ws,
            bs,
            activation,
            name=name or f"mlp:{p.stem}",
            env_id=env_id,
            env_kwargs=env_kwargs,
            obs_mean=arrays.get("obs_mean"),
            obs_var=arrays.get("obs_var"),
            obs_clip=scalar("obs_clip", 10.0),
            obs_epsilon=scalar("obs_epsilon", 1e-8),
            algo=_as_str(arrays["algo"], "algo", where) if "algo" in arrays else "",
            output=_as_str(arrays["output"], "output", where) if "output" in arrays else "logits",
            meta=meta,
            training_env_kwargs=env_kwargs,
        )
        if pol.obs_dim != obs_dim or pol.n_actions != n_actions:
            raise PolicyError(
                f"{where}: the layers map {pol.obs_dim} inputs to {pol.n_actions} actions, but "
                f"obs_dim={obs_dim} and n_actions={n_actions} are recorded"
            )
        return pol

    def to_npz(self, path: str | os.PathLike[str]) -> Path:
        """Write the policy as an ``attgym-mlp-policy`` v1 ``.npz`` (atomically)."""
        from attgym.io import atomic_write_bytes

        if len(set(self.activations)) > 1:
            raise PolicyError(
                f"{self.name}: the npz format has one activation for all hidden layers, this "
                f"network has {self.activations}"
            )
        arrays: dict[str, NDArray[Any]] = {}
        for m, (Wt, b) in enumerate(self._layers[:-1]):
            arrays[f"W{m}"], arrays[f"b{m}"] = Wt, b
        arrays["Wout"], arrays["bout"] = self._layers[-1]
        arrays["activation"] = np.array(self.activations[0] if self.activations else "tanh")
        arrays["n_hidden"] = np.array(len(self._layers) - 1, dtype=np.int64)
        arrays["obs_dim"] = np.array(self.obs_dim, dtype=np.int64)
        arrays["n_actions"] = np.array(self.n_actions, dtype=np.int64)
        arrays["output"] = np.array(self.output)
        arrays["algo"] = np.array(self.algo)
        arrays["env_id"] = np.array(self.env_id)
        arrays["env_kwargs_json"] = np.array(
            json.dumps({**self.training_env_kwargs, **self.env_kwargs}, sort_keys=True)
        )
        arrays["meta_json"] = np.array(json.dumps(self.meta, sort_keys=True))
        arrays["format"] = np.array(NPZ_FORMAT)
        arrays["format_version"] = np.array(NPZ_FORMAT_VERSION, dtype=np.int64)
        if self._norm is not None:
            mean, var, _ = self._norm
            arrays["obs_mean"], arrays["obs_var"] = mean, var
            arrays["obs_clip"] = np.array(self.obs_clip, dtype=var.dtype)
            arrays["obs_epsilon"] = np.array(self.obs_epsilon, dtype=var.dtype)
        buf = io.BytesIO()
        np.savez(buf, **arrays)  # type: ignore[arg-type]
        return atomic_write_bytes(path, buf.getvalue())

    # -- acting ------------------------------------------------------------------------------
    def logits(self, observation: NDArray[Any]) -> NDArray[Any]:
        """The last layer's output for one observation (or a batch, leading axis)."""
        h = np.asarray(observation, dtype=self.dtype)
        if h.shape[-1] != self.obs_dim:
            raise PolicyError(
                f"{self.name}: observation of size {h.shape[-1]}, the network takes {self.obs_dim}"
            )
        if self._norm is not None:
            mean, _, std = self._norm
            h = np.clip((h - mean) / std, -self.obs_clip, self.obs_clip).astype(self.dtype)
        for (Wt, b), a in zip(self._layers[:-1], self.activations, strict=True):
            h = ACTIVATIONS[a](h @ Wt + b)
        Wt, b = self._layers[-1]
        return np.asarray(h @ Wt + b)

    def act(self, observation: NDArray[Any], action_mask: BoolArray, env: Any) -> int:
        """Masked argmax of the outputs (ties to the lower action index)."""
        z = self.logits(observation)
        mask = np.asarray(action_mask, dtype=bool)
        if mask.shape != z.shape:
            raise PolicyError(
                f"{self.name}: action mask of shape {mask.shape} for {self.n_actions} actions"
            )
        a = _masked_argmax(z, mask)  # argmax(where(mask, z, -inf)), compiled: one call a step
        if a < 0:
            raise PolicyError(f"{self.name}: the action mask allows no action")
        return a

    def check_env(self, env: Any) -> None:
        """Check the input and output sizes against ``env``'s spaces.

        Raises
        ------
        PolicyError
            Naming the sizes and the environment argument that would fix them.
        """
        env_id = getattr(getattr(env, "spec", None), "id", None) or _env_id_of(env)
        if self.env_id != env_id and self.env_id != _ENV_ID:
            raise PolicyError(
                f"{self.name}: trained in environment {self.env_id!r}, evaluated in {env_id!r}"
            )
        shape = getattr(env.observation_space, "shape", None)
        if shape is None or len(shape) != 1:
            raise PolicyError(f"{self.name}: needs a flat Box observation space, got {shape}")
        if int(shape[0]) != self.obs_dim:
            hint = ""
            mc = _infer_max_cones(self.obs_dim, self.env_kwargs)
            if mc is not None:
                hint = f" (the network's input fits max_cones={mc})"
            raise PolicyError(
                f"{self.name}: the network takes observations of size {self.obs_dim}, the "
                f"environment gives {int(shape[0])}{hint}"
            )
        n = getattr(env.action_space, "n", None)
        if n is None or int(n) != self.n_actions:
            raise PolicyError(
                f"{self.name}: the network has {self.n_actions} actions, the environment's "
                f"action space is {env.action_space}"
            )


@njit(cache=True)
def _masked_argmax(z: NDArray[Any], mask: BoolArray) -> int:  # pragma: no cover - compiled
    """``argmax(where(mask, z, -inf))`` (the first of equal maxima); -1 if nothing is valid."""
    best = -1
    for a in range(z.shape[0]):
        if mask[a] and (best < 0 or z[a] > z[best]):
            best = a
    return best


def _infer_in_out(Ws: list[NDArray[Any]], obs_dim: int, n_actions: int, where: str) -> bool:
    """Layout of a file without a ``format`` entry: True for (in, out), False for (out, in)."""

    def chains(shapes: list[tuple[int, int]]) -> bool:
        n = obs_dim
        for a, b in shapes:
            if a != n:
                return False
            n = b
        return n == n_actions

    io_ok = chains([(int(W.shape[0]), int(W.shape[1])) for W in Ws])
    oi_ok = chains([(int(W.shape[1]), int(W.shape[0])) for W in Ws])
    if io_ok and oi_ok:
        raise PolicyError(
            f"{where}: the layer shapes fit both (in, out) and (out, in); add "
            f"format={NPZ_FORMAT!r}, format_version={NPZ_FORMAT_VERSION} ((in, out) layout)"
        )
    if not (io_ok or oi_ok):
        shapes = [tuple(W.shape) for W in Ws]
        raise PolicyError(
            f"{where}: the layer shapes {shapes} do not chain from obs_dim={obs_dim} to "
            f"n_actions={n_actions}"
        )
    return io_ok


# --------------------------------------------------------------------------- SB3 zips


_PN = re.compile(r"^mlp_extractor\.policy_net\.(\d+)\.(weight|bias)$")


def mlp_from_state_dict(
    state_dict: Mapping[str, Any], activation: str = "tanh", name: str = "sb3"
) -> MLPPolicy:
    """The actor MLP of an SB3 ``ActorCriticPolicy`` state dict.

    Parameters
    ----------
    state_dict : mapping of str to array-like
        ``mlp_extractor.policy_net.<i>.weight/bias`` (Linear layers) and
        ``action_net.weight/bias``; value and optimiser entries are ignored.
    activation : {"tanh", "relu"}
        Activation of the hidden layers (not stored in the weights; SB3's default for
        PPO is tanh).
    name : str

    Returns
    -------
    MLPPolicy

    Raises
    ------
    PolicyError
        If the actor has layers other than a flat MLP (a feature extractor with
        parameters, shared layers) or the action head is missing.
    """

    def arr(v: Any) -> NDArray[Any]:
        if hasattr(v, "detach"):
            v = v.detach().cpu().numpy()
        a = np.asarray(v)
        if a.dtype.kind != "f":
            raise PolicyError(f"{name}: a weight is not a float tensor ({a.dtype})")
        return a

    keys = list(state_dict)
    odd = [
        k
        for k in keys
        if k.startswith(("features_extractor.", "pi_features_extractor.", "mlp_extractor.shared"))
    ]
    if odd:
        raise PolicyError(
            f"{name}: the actor has parameters outside a flat MLP ({odd[:4]}); only "
            "MlpPolicy actors (Flatten features, mlp_extractor.policy_net, action_net) are "
            "read from weights; export the policy to .npz or pass trust=True"
        )
    layers: dict[int, dict[str, NDArray[Any]]] = {}
    for k in keys:
        m = _PN.match(k)
        if m:
            layers.setdefault(int(m.group(1)), {})[m.group(2)] = arr(state_dict[k])
    if "action_net.weight" not in state_dict or "action_net.bias" not in state_dict:
        raise PolicyError(
            f"{name}: no action_net.weight/bias in the weights (keys {keys[:6]}...); is this a "
            "discrete-action SB3 ActorCriticPolicy?"
        )
    Ws, bs = [], []
    for i in sorted(layers):
        lay = layers[i]
        if set(lay) != {"weight", "bias"}:
            raise PolicyError(f"{name}: mlp_extractor.policy_net.{i} lacks a weight or a bias")
        Ws.append(lay["weight"])
        bs.append(lay["bias"])
    Ws.append(arr(state_dict["action_net.weight"]))
    bs.append(arr(state_dict["action_net.bias"]))
    return MLPPolicy(Ws, bs, activation, name=name, algo="sb3")


def load_sb3_zip_weights(path: str | os.PathLike[str], activation: str = "tanh") -> MLPPolicy:
    """Read only the actor weights of an SB3 model ``.zip`` (the safe path).

    Only the zip's ``policy.pth`` entry is read, with ``torch.load(...,
    weights_only=True)``, which refuses anything but tensors and plain containers; the
    zip's ``data`` entry (cloudpickled objects) is never read. Warns
    :class:`ExternalModelWarning`.

    Parameters
    ----------
    path : path-like
        A file written by ``model.save`` of stable-baselines3 / sb3-contrib.
    activation : {"tanh", "relu"}
        Hidden-layer activation (not in the weights; SB3's default is tanh).

    Returns
    -------
    MLPPolicy

    Raises
    ------
    PolicyError
        If torch is not installed, the file is not a zip with ``policy.pth``, the
        weights hold other objects than tensors, or the actor is not a flat MLP.
    """
    p = Path(path)
    where = f"SB3 model {str(p)!r}"
    if activation not in ACTIVATIONS:
        raise PolicyError(f"activation {activation!r} is not one of {sorted(ACTIVATIONS)}")
    if not p.is_file():
        raise PolicyError(f"{where} does not exist")
    try:
        import torch
    except ImportError:
        raise PolicyError(
            f"{where}: reading SB3 weights needs torch (pip install 'attgym[train]'); or "
            "export the policy to a weights-only .npz with the training tools"
        ) from None
    if not torch_is_safe(torch.__version__):
        raise PolicyError(
            f"{where}: torch {torch.__version__} is installed, but torch.load(weights_only=True) "
            f"can be bypassed before torch {'.'.join(map(str, MIN_SAFE_TORCH))} "
            "(CVE-2025-32434), so the weights are not read; upgrade torch "
            "(pip install 'attgym[train]')"
        )
    warnings.warn(
        f"{where} comes from outside attgym; only its actor weights (policy.pth, read with "
        f"torch.load(weights_only=True)) are loaded, assuming activation={activation!r} and "
        "no observation normalisation; its pickled 'data' is not read",
        ExternalModelWarning,
        stacklevel=2,
    )
    try:
        with zipfile.ZipFile(p) as zf:
            try:
                info = zf.getinfo("policy.pth")
            except KeyError:
                raise PolicyError(
                    f"{where}: no 'policy.pth' entry (entries {zf.namelist()}); not an SB3 model"
                ) from None
            if info.file_size > _MAX_PTH_BYTES:
                raise PolicyError(f"{where}: policy.pth is {info.file_size} bytes, too large")
            raw = zf.read(info)
    except zipfile.BadZipFile as exc:
        raise PolicyError(f"{where}: not a zip file: {exc}") from None
    try:
        sd = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch's UnpicklingError and friends
        raise PolicyError(
            f"{where}: policy.pth is not a plain weights file ({type(exc).__name__}: "
            f"{str(exc).splitlines()[0] if str(exc) else ''}); refusing to unpickle it"
        ) from None
    if not isinstance(sd, Mapping):
        raise PolicyError(f"{where}: policy.pth holds a {type(sd).__name__}, not a state dict")
    pol = mlp_from_state_dict(sd, activation, name=f"sb3:{p.stem}")
    return pol


class SB3Policy(Policy):
    """An SB3 model loaded with its own ``load`` (``trust=True``); deterministic predict."""

    def __init__(self, model: Any, name: str) -> None:
        super().__init__()
        self.model = model
        self.name = name
        shape = getattr(model.observation_space, "shape", None)
        if shape is not None and len(shape) == 1:
            mc = _infer_max_cones(int(shape[0]))
            if mc is not None and mc != 8:
                self.env_kwargs["max_cones"] = mc

    def act(self, observation: NDArray[Any], action_mask: BoolArray, env: Any) -> int:
        """``model.predict(obs, action_masks=mask, deterministic=True)``."""
        try:
            a, _ = self.model.predict(observation, action_masks=action_mask, deterministic=True)
        except TypeError:  # a model without masking
            a, _ = self.model.predict(observation, deterministic=True)
        return int(np.asarray(a).reshape(()))

    def check_env(self, env: Any) -> None:
        """Compare the model's observation and action spaces with ``env``'s."""
        ms, es = self.model.observation_space.shape, env.observation_space.shape
        if tuple(ms) != tuple(es):
            raise PolicyError(f"{self.name}: model observations {ms}, environment {es}")
        if int(self.model.action_space.n) != int(env.action_space.n):
            raise PolicyError(
                f"{self.name}: model has {self.model.action_space.n} actions, environment "
                f"{env.action_space.n}"
            )


def load_sb3_zip_trusted(path: str | os.PathLike[str]) -> SB3Policy:
    """Load an SB3 model with ``MaskablePPO.load`` (UNPICKLES the file: runs its code).

    Only for files you made yourself or trust completely. Warns
    :class:`ExternalModelWarning` (shown on stderr).
    """
    p = Path(path)
    if not p.is_file():
        raise PolicyError(f"SB3 model {str(p)!r} does not exist")
    msg = (
        f"!!! trust=True: loading {str(p)!r} with sb3_contrib.MaskablePPO.load, which "
        "UNPICKLES the file and can run arbitrary code from it. Do this only for files you "
        "made or fully trust; without --trust only the weights are read. !!!"
    )
    warnings.warn(msg, ExternalModelWarning, stacklevel=2)
    try:
        from sb3_contrib import MaskablePPO
    except ImportError:
        raise PolicyError("trust=True needs sb3-contrib (pip install 'attgym[train]')") from None
    try:
        model = MaskablePPO.load(str(p), device="cpu")
    except Exception as exc:  # a malformed file: SB3 / zipfile / pickle errors
        raise PolicyError(
            f"SB3 model {str(p)!r}: MaskablePPO.load failed ({type(exc).__name__}: "
            f"{_first_line(exc)}); not a model saved by sb3-contrib"
        ) from None
    return SB3Policy(model, name=f"sb3:{p.stem}")


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else "(no message)"


# --------------------------------------------------------------------------- built-ins


class _EpisodeGrid:
    """Per-episode lookups of the built-in heuristics (the environment's grid)."""

    def __init__(self, scenario: Any) -> None:
        from attgym.core.mrp import mrp_distance
        from attgym.scenarios.sampling import endpoint_grid

        self.scenario = scenario
        grid, _, i_goal = endpoint_grid(scenario)
        self.grid = grid
        self.d_goal: FloatArray = mrp_distance(grid.sigma, grid.sigma[i_goal])


class GreedyPolicy(Policy):
    """Step to the valid neighbour nearest to the goal by the docs/design.md §3 distance ``d``.

    Neighbours already visited in the episode are avoided while an unvisited valid one
    exists; ties go to the lower action index. Deterministic.
    """

    name = "greedy"

    def __init__(self) -> None:
        super().__init__()
        self._ep: _EpisodeGrid | None = None

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Set up the lookups of the episode's instance."""
        self._ep = _EpisodeGrid(env.scenario)

    def act(self, observation: NDArray[Any], action_mask: BoolArray, env: Any) -> int:
        """The valid action whose target is nearest to the goal (unvisited first)."""
        sc = env.scenario
        if self._ep is None or self._ep.scenario is not sc:
            self._ep = _EpisodeGrid(sc)
        ep = self._ep
        node = int(env.node)
        targets = ep.grid.slot_targets(node)
        mask = np.asarray(action_mask, dtype=bool) & (targets >= 0)
        valid = np.flatnonzero(mask)
        if valid.size == 0:
            raise PolicyError(f"greedy: no valid action at node {node}")
        visited = np.zeros(len(ep.grid), dtype=bool)
        visited[env.node_path] = True
        fresh = valid[~visited[targets[valid]]]
        pick = fresh if fresh.size else valid
        d = ep.d_goal[targets[pick]]
        return int(pick[int(np.argmin(d))])


class RolloutPolicy(Policy):
    """Take the action of least rollout cost: greedy on the ``rollout_features`` block.

    The environment's ``slot_rollout_rank`` (built with ``rollout_features=True`` and
    ``mask_visited=True``) rates each link by the cost of the trajectory that follows it
    and then the metric shortest path to the goal; this picks the least, ties to the
    lower action index. A one-step rollout of the metric planner without learning: the
    baseline that shows what a policy trained on that observation adds. Deterministic.
    """

    name = "rollout"

    def __init__(self) -> None:
        super().__init__()
        self.env_kwargs = {"rollout_features": True, "mask_visited": True}

    def check_env(self, env: Any) -> None:
        """Require ``rollout_features``."""
        if not getattr(env, "rollout_features", False):
            raise PolicyError("rollout: needs an environment with rollout_features=True")

    def act(self, observation: NDArray[Any], action_mask: BoolArray, env: Any) -> int:
        """The valid action with the lowest ``slot_rollout_rank``."""
        from attgym.envs.constrained_slew import observation_layout

        lay = observation_layout(env.max_cones, env.turn_features, True)
        mask = np.asarray(action_mask, dtype=bool)
        if not mask.any():
            raise PolicyError("rollout: the action mask allows no action")
        rank = np.where(mask, np.asarray(observation)[lay["slot_rollout_rank"]], np.inf)
        return int(np.argmin(rank))


class FeasibleRolloutPolicy(Policy):
    """Take the least-cost action whose rollout completion is certified feasible (v1).

    Greedy on ``attgym/ConstrainedSlew-v1``'s ``slot_rollout_feasible_best`` block (built
    with ``feasibility_features=True``, which needs ``rollout_features=True``; with
    ``mask_visited=True``): among the marked actions, the one of lowest
    ``slot_rollout_rank`` (ties to the lower action index); where no action is marked (no
    one-link completion is feasible), the :class:`RolloutPolicy` choice. The feasible
    counterpart of ``rollout``: the non-learned baseline of what a v1 policy trained on
    that observation adds. Deterministic.
    """

    name = "rollout-feasible"

    def __init__(self) -> None:
        super().__init__()
        from attgym.envs import ENV_ID_V1

        self.env_id = ENV_ID_V1
        self.env_kwargs = {
            "rollout_features": True,
            "mask_visited": True,
            "feasibility_features": True,
        }
        self._layout: tuple[tuple[int, bool], slice, slice] | None = None

    def check_env(self, env: Any) -> None:
        """Require ``feasibility_features`` (``attgym/ConstrainedSlew-v1``)."""
        if not getattr(env, "feasibility_features", False):
            raise PolicyError(
                "rollout-feasible: needs attgym/ConstrainedSlew-v1 with "
                "feasibility_features=True (and rollout_features=True)"
            )

    def act(self, observation: NDArray[Any], action_mask: BoolArray, env: Any) -> int:
        """The marked valid action of lowest rollout rank (the rollout choice if none)."""
        key = (env.max_cones, env.turn_features)
        if self._layout is None or self._layout[0] != key:
            from attgym.envs.constrained_slew import observation_layout

            lay = observation_layout(env.max_cones, env.turn_features, True, True)
            self._layout = (key, lay["slot_rollout_feasible_best"], lay["slot_rollout_rank"])
        _, hint, rank_slice = self._layout
        mask = np.asarray(action_mask, dtype=bool)
        if not mask.any():
            raise PolicyError("rollout-feasible: the action mask allows no action")
        obs = np.asarray(observation)
        marked = mask & (obs[hint] > 0.5)
        pick = marked if marked.any() else mask
        rank = np.where(pick, obs[rank_slice], np.inf)
        return int(np.argmin(rank))


class RandomPolicy(Policy):
    """Uniform over the valid actions; seeded per episode by :meth:`reset`.

    Parameters
    ----------
    seed : int
        Seed used when :meth:`act` is called without a :meth:`reset`.
    """

    name = "random"
    deterministic = False

    def __init__(self, seed: int = 0) -> None:
        super().__init__()
        self._rng = np.random.default_rng(seed)

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Reseed (``seed`` None keeps the stream going)."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)

    def act(self, observation: NDArray[Any], action_mask: BoolArray, env: Any) -> int:
        """A uniformly drawn valid action."""
        valid = np.flatnonzero(np.asarray(action_mask, dtype=bool))
        if valid.size == 0:
            raise PolicyError("random: the action mask allows no action")
        return int(valid[int(self._rng.integers(valid.size))])


class AStarPolicy(PlannerPolicy):
    """A* as a policy: plans each instance with :func:`attgym.planning.plan`.

    Parameters
    ----------
    method : {"effort", "metric"}
    cost : {"C0", "C1", "C2"}
        Effort A*'s priority.
    eta : float, optional
        C2's regeneration efficiency; default the scenario's.
    max_expansions : int, optional
        The planner's cap (default the planner's).
    feasibility : {"continuous", "waypoints"}
        The planner's rule (docs/design.md §6.5); ``"waypoints"`` (the paper's)
        appends ``-waypoints`` to the name.
    """

    def __init__(
        self,
        method: str = "effort",
        cost: str = "C1",
        eta: float | None = None,
        max_expansions: int | None = None,
        feasibility: str = "continuous",
    ) -> None:
        super().__init__()
        if method not in ("effort", "metric"):
            raise PolicyError(f"method={method!r} is not 'effort' or 'metric'")
        if cost not in ("C0", "C1", "C2"):
            raise PolicyError(f"cost={cost!r} is not one of ['C0', 'C1', 'C2']")
        self.method = method
        self.cost = cost
        self.eta = eta
        self.max_expansions = max_expansions
        # the names of the stored references (attgym.benchmark.runner.REFERENCE_SOLVERS)
        self.name = "astar-metric" if method == "metric" else f"astar-effort-{cost}"
        if feasibility not in ("continuous", "waypoints"):
            raise PolicyError(f"feasibility={feasibility!r} is not 'continuous' or 'waypoints'")
        self.feasibility = feasibility
        if feasibility == "waypoints":
            self.name += "-waypoints"

    def solve(self, scenario: Any) -> PlannerSolution:
        """Run the planner (its constraint-violation warnings are silenced)."""
        from attgym.planning import ConstraintViolationWarning, plan

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConstraintViolationWarning)
            p = plan(
                scenario,
                method=self.method,
                cost=self.cost,
                eta=self.eta,
                max_expansions=self.max_expansions,
                feasibility=self.feasibility,
            )
        return PlannerSolution(
            waypoints=np.asarray(p.waypoints),
            node_path=np.asarray(p.node_path, dtype=np.int64),
            search_time_s=float(p.timings["search_s"]),
            expansions=int(p.expansions),
        )


class CallablePolicy(Policy):
    """Wrap a function ``f(observation, action_mask, env) -> action``.

    Parameters
    ----------
    fn : callable
    name : str
    deterministic : bool
        Whether ``fn`` is deterministic (recorded; a seed is passed to ``fn.reset``
        when ``fn`` has one).
    """

    def __init__(self, fn: Callable[..., Any], name: str, deterministic: bool = True) -> None:
        super().__init__()
        if not callable(fn):
            raise PolicyError(f"{name}: {fn!r} is not callable")
        self.fn = fn
        self.name = name
        self.deterministic = deterministic

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Call ``fn.reset(env, seed)`` if the function has one."""
        r = getattr(self.fn, "reset", None)
        if callable(r):
            r(env, seed)

    def act(self, observation: NDArray[Any], action_mask: BoolArray, env: Any) -> int:
        """``fn(observation, action_mask, env)``, which must be one integer action."""
        a = self.fn(observation, action_mask, env)
        arr = np.asarray(a) if isinstance(a, np.ndarray | np.generic | int) else None
        if arr is None or arr.size != 1 or arr.dtype.kind not in "iu":
            raise PolicyError(
                f"{self.name}: returned {a!r}, not one integer action (Python or NumPy int)"
            )
        return int(arr.reshape(()))


#: Names accepted by :func:`load_policy` besides paths and ``module:function``.
BUILTIN_POLICIES = (
    "reference",
    "greedy",
    "rollout",
    "rollout-feasible",
    "random",
    "astar",
    "astar-effort-C0",
    "astar-effort-C1",
    "astar-effort-C2",
    "astar-C0",
    "astar-C1",
    "astar-C2",
    "astar-metric",
)


def _from_callable_spec(spec: str) -> Policy:
    mod_name, _, attr = spec.partition(":")
    if not mod_name or not attr:
        raise PolicyError(f"policy {spec!r}: use 'module:function'")
    try:
        mod = importlib.import_module(mod_name)
    except ImportError as exc:
        raise PolicyError(
            f"policy {spec!r}: cannot import module {mod_name!r}: {exc} (is it on PYTHONPATH?)"
        ) from None
    except SyntaxError as exc:
        raise PolicyError(
            f"policy {spec!r}: module {mod_name!r} has a syntax error: {exc.msg} "
            f"({exc.filename}, line {exc.lineno})"
        ) from None
    except (Exception, SystemExit) as exc:  # the module's own code failed at import
        raise PolicyError(
            f"policy {spec!r}: importing module {mod_name!r} raised {type(exc).__name__}: "
            f"{_first_line(exc)}"
        ) from None
    obj: Any = mod
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise PolicyError(f"policy {spec!r}: module {mod_name!r} has no {attr!r}")
        obj = getattr(obj, part)
    if isinstance(obj, type) and issubclass(obj, Policy):
        obj = obj()
    if isinstance(obj, Policy):
        if obj.name in ("policy", ""):
            obj.name = spec
        return obj
    return CallablePolicy(obj, name=spec)


def load_policy(
    spec: str | Policy, *, trust: bool = False, activation: str = "tanh", seed: int = 0
) -> Policy:
    """Build a policy from a string (the ``--policy`` argument; table in the module doc).

    Parameters
    ----------
    spec : str or Policy
        ``"reference"``, a built-in name (:data:`BUILTIN_POLICIES`), a path ending in
        ``.npz`` or ``.zip``, or ``"module:function"``. A :class:`Policy` is returned as
        it is.
    trust : bool
        For ``.zip`` files only: load with SB3's own ``load``, which unpickles the file
        (runs code from it). Default False: read the weights only.
    activation : {"tanh", "relu"}
        Hidden-layer activation assumed for a ``.zip``'s weights (SB3's default tanh).
    seed : int
        Seed of ``"random"`` outside :func:`~attgym.benchmark.runner.run_policy` (which
        reseeds each episode).

    Returns
    -------
    Policy

    Raises
    ------
    PolicyError
        For an unknown name, a missing file, a bad format; the message says what is
        accepted (and, for ``"reference"``, how to train one).
    """
    if isinstance(spec, Policy):
        return spec
    if not isinstance(spec, str) or not spec:
        raise PolicyError(f"policy spec must be a non-empty string, got {spec!r}")
    low = spec.lower()
    if spec == "reference":
        if not REFERENCE_POLICY_PATH.is_file():
            raise PolicyError(
                f"no reference policy is shipped at {str(REFERENCE_POLICY_PATH)!r}. Train one "
                "with the tools in training/ (MaskablePPO on attgym/ConstrainedSlew-v0) and "
                "export its actor as a weights-only .npz to that path, or pass the path of "
                "your own .npz with --policy"
            )
        return MLPPolicy.from_npz(REFERENCE_POLICY_PATH, name="reference")
    if spec == "greedy":
        return GreedyPolicy()
    if spec == "rollout":
        return RolloutPolicy()
    if spec == "rollout-feasible":
        return FeasibleRolloutPolicy()
    if spec == "random":
        return RandomPolicy(seed)
    if spec in ("astar", "astar-C1", "astar-effort-C1"):
        return AStarPolicy("effort", "C1")
    if spec in ("astar-C0", "astar-C2", "astar-effort-C0", "astar-effort-C2"):
        return AStarPolicy("effort", spec[-2:])
    if spec == "astar-metric":
        return AStarPolicy("metric", "C0")
    if low.endswith(".npz"):
        if trust:
            warnings.warn(
                "trust=True has no effect on .npz files (they hold no code)", stacklevel=2
            )
        return MLPPolicy.from_npz(spec)
    if low.endswith(".zip"):
        if trust:
            return load_sb3_zip_trusted(spec)
        return load_sb3_zip_weights(spec, activation)
    if ":" in spec and not os.path.exists(spec):
        return _from_callable_spec(spec)
    raise PolicyError(
        f"unknown policy {spec!r}: use one of {list(BUILTIN_POLICIES)}, a path ending in .npz "
        "(weights-only MLP) or .zip (SB3 model), or 'module:function'"
    )

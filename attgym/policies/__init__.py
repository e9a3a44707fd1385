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
:class:`SlotPolicy`    action-scoring network (shared weights over the 52 links), compiled;
                       from a weights-only ``.npz`` (:meth:`SlotPolicy.from_npz`)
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
``"ppo-scratch"``          the shipped ``attgym/data/policies/ppo-scratch.npz``: MaskablePPO
                           trained from scratch (no imitation), selected on ``val`` (an
                           MLP or an ``attgym-slot-policy`` file)
``path/to/policy.npz``     :meth:`MLPPolicy.from_npz`, or :meth:`SlotPolicy.from_npz` for a
                           file of format ``attgym-slot-policy`` (safe: arrays only, no
                           code runs)
``path/to/model.zip``      an SB3 model: only the weights (``policy.pth``, read with
                           ``torch.load(weights_only=True)``); ``trust=True`` uses SB3's full
                           ``load`` instead, which unpickles the file (runs its code)
``"module:function"``      your own Python callable (or :class:`Policy` instance/class)
``"greedy"``, ``"random"``  :class:`GreedyPolicy`, :class:`RandomPolicy`
``"rollout"``              :class:`RolloutPolicy` (greedy on the rollout cost features)
``"rollout-feasible"``     :class:`FeasibleRolloutPolicy` (greedy on v1's certified-feasible
                           rollout hint; runs in ``attgym/ConstrainedSlew-v1``)
``"beam"``                 beam search of width 16 with effort A*'s C1 priority
                           (:class:`AStarPolicy` with ``method="beam"``, ``beam-C1``)
``"best-known"``           the best-known search (effort A* and a beam of width 64, both
                           improved locally; ``best-known-C1``; slow)
``"astar"``                effort A* with C1 (:class:`AStarPolicy`, solver name
                           ``"astar-effort-C1"``, that of the stored reference);
                           ``"astar-effort-C0"``, ``"astar-effort-C2"``, ``"astar-metric"``
                           likewise (``"astar-C0"`` ... ``"astar-C2"`` are aliases)
=========================  ==================================================================

The ``.npz`` policy format
--------------------------
``attgym-mlp-policy`` version 1, or 2 with a logit prior: read by
:func:`~attgym.policies.npz.read_npz` and written by :func:`~attgym.policies.npz.write_npz`
(used by :meth:`MLPPolicy.from_npz`, :meth:`MLPPolicy.to_npz` and
``training/export.py``'s ``export_npz``). Every policy
``.npz``, this format and the action-scoring ``attgym-slot-policy`` of
:class:`SlotPolicy`, is written by the one writer
:func:`~attgym.policies.npz.write_policy_npz`. Arrays:

===========================  =========================================================
name                         content
===========================  =========================================================
``W0, b0, ..., W{L-1}, ...``  hidden layers, ``W`` shaped (in, out): ``h = act(h @ W + b)``;
                             float32 or float64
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
``format``                   ``"attgym-mlp-policy"``; ``format_version``: 1, or 2 in a
                             file with ``prior_starts`` and ``prior_weights``
``obs_mean``, ``obs_var``    optional observation normalisation (VecNormalize):
                             ``clip((obs - mean) / sqrt(var + obs_epsilon), -obs_clip,
                             obs_clip)`` (defaults 1e-8 and 10; ranges in
                             docs/limits.md)
``prior_starts``             version 2: int64 (k,), start of each per-action block of the
                             raw observation (before any normalisation)
``prior_weights``            version 2: (k,), the weights' dtype; the outputs become
                             ``y + sum_j prior_weights[j] * obs[prior_starts[j] :
                             prior_starts[j] + n_actions]``, summed in block order
===========================  =========================================================

A file without ``format`` may instead store ``W`` shaped (out, in), as torch ``Linear``
weights; the layout is then inferred from ``obs_dim`` and ``n_actions`` (an ambiguous
file is refused). The action is ``argmax`` of the outputs over the valid actions (the
deterministic policy; ties go to the lower action index). Files are read with
``np.load(path, allow_pickle=False)``: an ``.npz`` can hold no code.

Modules
-------
* :mod:`attgym.policies.base` - :class:`Policy`, :class:`PlannerPolicy`,
  :class:`CallablePolicy`, :class:`PolicyError`;
* :mod:`attgym.policies.heuristics` - greedy, rollout, rollout-feasible, random;
* :mod:`attgym.policies.planner` - :class:`AStarPolicy`, :class:`RecedingBeamPolicy`
  (beam search replanned at each step) and :func:`astar_solver_name`, the one name of
  each A* solver;
* :mod:`attgym.policies.mlp` - :class:`MLPPolicy`, the NumPy forward pass;
* :mod:`attgym.policies.slot` - :class:`SlotPolicy`, the action-scoring network;
* :mod:`attgym.policies.npz` - the ``.npz`` files: :func:`read_npz`, :func:`write_npz`,
  :func:`~attgym.policies.npz.write_policy_npz` (the one writer);
* :mod:`attgym.policies.sb3` - SB3 ``.zip`` files (weights only, or SB3's own loader);
* this package - the registry: :func:`load_policy`, :data:`BUILTIN_POLICIES`, and every
  name above.
"""

from __future__ import annotations

import importlib
import os
import warnings
from pathlib import Path
from typing import Any

from attgym.policies.base import (
    OBSERVATION_ENV_KWARGS,
    CallablePolicy,
    ExternalModelWarning,
    PlannerPolicy,
    PlannerSolution,
    Policy,
    PolicyError,
)
from attgym.policies.base import _first_line as _first_line
from attgym.policies.heuristics import (
    FeasibleRolloutPolicy,
    GreedyPolicy,
    RandomPolicy,
    RolloutPolicy,
)
from attgym.policies.mlp import (
    ACTIVATIONS,
    MLPPolicy,
)
from attgym.policies.npz import (
    NPZ_FORMAT,
    NPZ_FORMAT_VERSION,
    NpzPolicyFile,
    npz_format,
    read_npz,
    write_npz,
)
from attgym.policies.planner import (
    AStarPolicy,
    RecedingBeamPolicy,
    astar_solver_name,
)
from attgym.policies.sb3 import (
    MIN_SAFE_TORCH,
    SB3Policy,
    load_sb3_zip_trusted,
    load_sb3_zip_weights,
    mlp_from_state_dict,
    torch_is_safe,
)
from attgym.policies.slot import SLOT_NPZ_FORMAT, SlotPolicy

__all__ = [
    "ACTIVATIONS",
    "BUILTIN_POLICIES",
    "MIN_SAFE_TORCH",
    "NPZ_FORMAT",
    "NPZ_FORMAT_VERSION",
    "OBSERVATION_ENV_KWARGS",
    "PPO_SCRATCH_POLICY_PATH",
    "REFERENCE_POLICY_PATH",
    "SLOT_NPZ_FORMAT",
    "AStarPolicy",
    "CallablePolicy",
    "ExternalModelWarning",
    "FeasibleRolloutPolicy",
    "GreedyPolicy",
    "MLPPolicy",
    "NpzPolicyFile",
    "PlannerPolicy",
    "PlannerSolution",
    "Policy",
    "PolicyError",
    "RandomPolicy",
    "RecedingBeamPolicy",
    "RolloutPolicy",
    "SB3Policy",
    "SlotPolicy",
    "astar_solver_name",
    "load_policy",
    "load_sb3_zip_trusted",
    "load_sb3_zip_weights",
    "mlp_from_state_dict",
    "npz_format",
    "read_npz",
    "torch_is_safe",
    "write_npz",
]


#: The shipped reference policy (may be absent in a source checkout).
REFERENCE_POLICY_PATH = Path(__file__).resolve().parents[1] / "data" / "policies" / "reference.npz"

#: The shipped policy that reinforcement learning reached alone: MaskablePPO from scratch.
PPO_SCRATCH_POLICY_PATH = REFERENCE_POLICY_PATH.with_name("ppo-scratch.npz")


#: Names accepted by :func:`load_policy` besides paths and ``module:function``.
BUILTIN_POLICIES = (
    "reference",
    "ppo-scratch",
    "greedy",
    "rollout",
    "rollout-feasible",
    "random",
    "beam",
    "best-known",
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
    if spec == "ppo-scratch":
        if not PPO_SCRATCH_POLICY_PATH.is_file():
            raise PolicyError(
                f"no from-scratch policy is shipped at {str(PPO_SCRATCH_POLICY_PATH)!r}; "
                "sh training/learned_baselines.sh trains the candidates (docs/learning.md)"
            )
        if npz_format(PPO_SCRATCH_POLICY_PATH) == SLOT_NPZ_FORMAT:
            return SlotPolicy.from_npz(PPO_SCRATCH_POLICY_PATH, name="ppo-scratch")
        return MLPPolicy.from_npz(PPO_SCRATCH_POLICY_PATH, name="ppo-scratch")
    if spec == "greedy":
        return GreedyPolicy()
    if spec == "rollout":
        return RolloutPolicy()
    if spec == "rollout-feasible":
        return FeasibleRolloutPolicy()
    if spec == "random":
        return RandomPolicy(seed)
    if spec == "beam":
        return AStarPolicy("beam", "C1")
    if spec == "best-known":
        return AStarPolicy("best", "C1")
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
        if npz_format(spec) == SLOT_NPZ_FORMAT:
            return SlotPolicy.from_npz(spec)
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

"""The evaluation of a training run: which instances, and the exported policy's episodes.

:func:`evaluate_npz` plays each instance once with :func:`attgym.rollout.play_episode`
(the one rollout loop) and the exported ``.npz`` policy (deterministic, masked).
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from attgym.core.grid import N_SLOTS
from attgym.envs import register_envs
from attgym.policies import SLOT_NPZ_FORMAT, SlotPolicy, npz_format
from attgym.rollout import play_episode
from attgym.scenarios.suites import suite_spec
from training.export import NpzPolicy

#: Environment arguments that select instances; the evaluation env sets its own.
_INSTANCE_KEYS = ("suite", "suite_size", "index", "scenario")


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


class _Greedy:
    """An exported policy as a rollout policy: its greedy (masked) action."""

    def __init__(self, policy: NpzPolicy | SlotPolicy, use_masks: bool) -> None:
        self.policy, self.use_masks = policy, use_masks

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Nothing to reset (deterministic)."""

    def act(self, observation: Any, action_mask: Any, env: Any) -> int:
        """``predict(obs, mask)`` (all actions valid without ``use_masks``)."""
        if isinstance(self.policy, SlotPolicy):
            mask = action_mask if self.use_masks else np.ones(N_SLOTS, dtype=bool)
            return self.policy.act(observation, mask, env)
        return int(self.policy.predict(observation, action_mask if self.use_masks else None))


def evaluate_npz(
    policy: NpzPolicy | SlotPolicy | str | os.PathLike[str],
    env_id: str,
    env_kwargs: Mapping[str, Any],
    indices: Sequence[int],
    use_masks: bool = True,
) -> dict[str, Any]:
    """Run an exported policy once on each suite instance ``indices`` (deterministic).

    Parameters
    ----------
    policy : NpzPolicy, SlotPolicy or path-like
        An MLP export, or an action-scoring one (format ``attgym-slot-policy``).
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
    if not isinstance(policy, NpzPolicy | SlotPolicy):
        if npz_format(policy) == SLOT_NPZ_FORMAT:
            policy = SlotPolicy.from_npz(policy)
        else:
            policy = NpzPolicy(policy)
    register_envs()
    env = gym.make(env_id, **dict(env_kwargs))
    actor = _Greedy(policy, use_masks)
    episodes: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    try:
        for i in indices:
            ep = play_episode(actor, env, options={"index": int(i)})
            info = ep.info
            pc = info.get("path_costs")
            episodes.append(
                {
                    "index": int(i),
                    "scenario_hash": ep.reset_info.get("scenario_hash"),
                    "success": bool(info.get("is_success", False)),
                    "return": ep.total_reward,
                    "length": int(info["steps"]),
                    "cost": float(info["cost"]),
                    "cost_direct": float(info["cost_direct"]),
                    "path_costs": None if pc is None else {k: float(v) for k, v in pc.items()},
                    "invalid_actions": ep.invalid_actions,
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

"""Lagrangian penalty on ``attgym/ConstrainedSlew-v1``'s constraint signal (training only).

A constrained-RL recipe (Lagrangian PPO, e.g. Ray, Achiam & Amodei 2019): maximise the
return subject to an expected episode cost ``E[sum constraint_cost] <= cost_limit``, by
training on ``r - lambda c`` and raising the multiplier ``lambda`` by dual ascent,
``lambda <- max(0, lambda + lr (episode cost - cost_limit))`` after every episode.
:class:`LagrangianPenalty` does both as a Gymnasium wrapper, so any SB3 algorithm
(MaskablePPO in :mod:`training.train`) becomes its Lagrangian version;
:class:`VecLagrangianPenalty` is the same for attgym's batched environment, with one
multiplier for the whole batch (``python -m training.train --lagrangian`` applies it).
The cost is
``info["constraint_cost"]`` (degrees of violation depth of the final trajectory; its
episode sum is exactly that depth).
"""

from __future__ import annotations

import math
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from attgym.model.limits import is_bool

__all__ = ["LagrangianPenalty", "VecLagrangianPenalty"]


def _check_dual(lam: float, lr: float, cost_limit: float) -> None:
    """The multiplier, its step size and the cost limit: finite numbers >= 0."""
    for name, v in (("lam", lam), ("lr", lr), ("cost_limit", cost_limit)):
        if is_bool(v) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"{name}={v!r} must be a finite number")
        if v < 0:
            raise ValueError(f"{name}={v!r} must be >= 0")


class LagrangianPenalty(gym.Wrapper[Any, Any, Any, Any]):
    """Reward ``r - lambda * constraint_cost`` with ``lambda`` learned by dual ascent.

    Parameters
    ----------
    env : gymnasium.Env
        An ``attgym/ConstrainedSlew-v1`` environment (possibly wrapped).
    lam : float
        Initial multiplier, reward units per degree (>= 0).
    lr : float
        Dual step size per episode (>= 0; 0 keeps ``lam`` fixed).
    cost_limit : float
        Allowed expected episode cost, deg (>= 0).

    Attributes
    ----------
    lam : float
        The current multiplier (``info["lagrange_multiplier"]`` on every step).
    """

    def __init__(
        self, env: gym.Env[Any, Any], lam: float = 0.1, lr: float = 0.05, cost_limit: float = 0.0
    ) -> None:
        super().__init__(env)
        _check_dual(lam, lr, cost_limit)
        self.lam = float(lam)
        self.lr = float(lr)
        self.cost_limit = float(cost_limit)
        self._episode_cost = 0.0

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        """Reset the episode cost."""
        self._episode_cost = 0.0
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Penalise the constraint cost; update the multiplier at the episode's end."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        if "constraint_cost" not in info:
            raise ValueError(
                "the environment reports no info['constraint_cost']: use attgym/ConstrainedSlew-v1"
            )
        c = float(info["constraint_cost"])
        self._episode_cost += c
        info["lagrange_multiplier"] = self.lam
        shaped = float(reward) - self.lam * c
        if terminated or truncated:
            self.lam = max(0.0, self.lam + self.lr * (self._episode_cost - self.cost_limit))
        return obs, shaped, terminated, truncated, info


class VecLagrangianPenalty(VecEnvWrapper):  # type: ignore[misc]
    """:class:`LagrangianPenalty` for a vectorised environment: one multiplier for the batch.

    Every step's reward becomes ``r - lambda * constraint_cost``; each episode that ends
    moves ``lambda`` by ``lr * (episode cost - cost_limit)`` (clipped at 0), in the order of
    the environments within a step. With ``lr = 0`` the rewards are those of
    :class:`LagrangianPenalty` on each environment.

    Parameters
    ----------
    venv : VecEnv
        Environments of ``attgym/ConstrainedSlew-v1`` (their infos carry
        ``constraint_cost``), e.g. :class:`training.batched.BatchedVecEnv`.
    lam, lr, cost_limit : float
        As :class:`LagrangianPenalty`.
    """

    def __init__(
        self, venv: VecEnv, lam: float = 0.1, lr: float = 0.05, cost_limit: float = 0.0
    ) -> None:
        super().__init__(venv)
        _check_dual(lam, lr, cost_limit)
        self.lam = float(lam)
        self.lr = float(lr)
        self.cost_limit = float(cost_limit)
        self._episode_cost = np.zeros(self.num_envs)

    def reset(self) -> Any:
        """Reset every environment and the episode costs."""
        self._episode_cost[:] = 0.0
        return self.venv.reset()

    def step_wait(self) -> VecEnvStepReturn:
        """Penalise the constraint costs; update the multiplier for the episodes that ended."""
        obs, reward, dones, infos = self.venv.step_wait()
        ended = np.flatnonzero(dones).tolist()
        if any("constraint_cost" not in infos[b] for b in ended):
            raise ValueError(
                "the environment reports no info['constraint_cost']: use attgym/ConstrainedSlew-v1"
            )
        # the signal is 0 before an episode's last step (the batched env's infos of running
        # episodes are empty)
        c = np.array([float(info.get("constraint_cost", 0.0)) for info in infos])
        shaped = np.asarray(reward, dtype=np.float64) - self.lam * c
        self._episode_cost += c
        for b in ended:
            infos[b]["lagrange_multiplier"] = self.lam
            excess = self._episode_cost[b] - self.cost_limit
            self.lam = max(0.0, self.lam + self.lr * excess)
            self._episode_cost[b] = 0.0
        return obs, shaped.astype(np.float32), dones, infos

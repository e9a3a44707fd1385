"""Training-time reward shaping for ``attgym/ConstrainedSlew-v0`` (the benchmark env stays exact).

The environment's reward telescopes to ``-(C(final) - C(direct)) / scale``: the planner's
objective, and nothing else. That objective says nothing about *arriving*: the cost
``p(n)`` of a partial path already includes the final link to the goal, so an episode
truncated next to the goal scores about what reaching it would, and a random walk
rarely reaches the goal at all. :class:`ProgressShaping` adds, for training only,

* potential-based shaping (Ng, Harada & Russell, 1999) with the potential
  ``Phi(n) = -k d(n, goal) / d(start, goal)`` (``d`` the shadow-aware distance of
  docs/design.md §3): the shaping terms of an episode telescope to
  ``Phi(final) - Phi(start)``, which is the same constant ``k`` for every episode that
  reaches the goal, so it does not change which successful path is best;
* a penalty ``truncation_penalty`` when the episode is truncated before the goal.

Evaluation (``attgym evaluate``) uses the plain environment, so reported returns and
costs are the benchmark's.
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

__all__ = ["ProgressShaping", "VecProgressShaping"]


def _check_shaping(k: float, truncation_penalty: float, gamma: float) -> None:
    """Refuse shaping weights outside their ranges, naming the value."""
    if not (np.isfinite(k) and k >= 0.0):
        raise ValueError(f"k must be a finite weight >= 0, got {k!r}")
    if not (np.isfinite(truncation_penalty) and truncation_penalty >= 0.0):
        raise ValueError(f"truncation_penalty must be finite and >= 0, got {truncation_penalty!r}")
    if not 0.0 < gamma <= 1.0:
        raise ValueError(f"gamma must lie in (0, 1], got {gamma!r}")


class ProgressShaping(gym.Wrapper[Any, Any, Any, Any]):
    """Add distance-to-goal shaping and a truncation penalty to the reward.

    Parameters
    ----------
    env : gymnasium.Env
        An ``attgym/ConstrainedSlew-v0`` environment (possibly wrapped).
    k : float
        Weight of the potential ``-k d(n, goal) / d(start, goal)``, reward units.
    truncation_penalty : float
        Subtracted from the reward of a step that truncates an unfinished episode.
    gamma : float
        Discount of the learner; the shaping term is ``gamma Phi(n') - Phi(n)``.
    """

    def __init__(
        self,
        env: gym.Env[Any, Any],
        k: float = 1.0,
        truncation_penalty: float = 1.0,
        gamma: float = 1.0,
    ) -> None:
        super().__init__(env)
        _check_shaping(k, truncation_penalty, gamma)
        self.k = float(k)
        self.truncation_penalty = float(truncation_penalty)
        self.gamma = float(gamma)
        self._phi = 0.0
        self._d0 = 1.0

    def _potential(self) -> float:
        base = self.env.unwrapped
        inst = base._inst  # the per-instance constants of ConstrainedSlewEnv
        d = float(inst.d_goal[base.node])  # the instance's table, as VecProgressShaping
        return -self.k * d / self._d0

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        """Reset and set the potential of the start node."""
        obs, info = self.env.reset(**kwargs)
        base = self.env.unwrapped
        inst = base._inst
        self._d0 = max(float(inst.d_goal[base.node]), 1e-9)
        self._phi = self._potential()
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step and add ``gamma Phi(n') - Phi(n)`` (and the truncation penalty)."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        phi = 0.0 if terminated else self._potential()
        shaped = float(reward) + self.gamma * phi - self._phi
        self._phi = phi
        if truncated and not terminated:
            shaped -= self.truncation_penalty
        return obs, shaped, terminated, truncated, info


class VecProgressShaping(VecEnvWrapper):  # type: ignore[misc]
    """:class:`ProgressShaping` for the batched environment, computed for the whole batch.

    The same terms per environment: ``gamma Phi(n') - Phi(n)`` with ``Phi(n) = -k d(n,
    goal) / d(start, goal)`` (0 at the goal) and the truncation penalty, added to the
    environment's float64 reward before SB3's float32 batch. ``d`` comes from each
    instance's table of node distances to the goal
    (:meth:`attgym.envs.vector.ConstrainedSlewVectorEnv.goal_distances`).

    Parameters
    ----------
    venv : VecEnv
        A :class:`training.batched.BatchedVecEnv`, possibly under ``VecMonitor`` (which
        then records the environment's own reward, as ``Monitor`` does under
        :class:`ProgressShaping`).
    k, truncation_penalty, gamma : float
        As :class:`ProgressShaping`.
    """

    def __init__(
        self, venv: VecEnv, k: float = 1.0, truncation_penalty: float = 1.0, gamma: float = 1.0
    ) -> None:
        from training.batched import BatchedVecEnv

        super().__init__(venv)
        _check_shaping(k, truncation_penalty, gamma)
        base = venv.unwrapped
        if not isinstance(base, BatchedVecEnv):
            raise TypeError(
                f"VecProgressShaping shapes training.batched.BatchedVecEnv, got "
                f"{type(base).__name__}; wrap single environments in ProgressShaping"
            )
        self._vec = base.venv  # attgym's batched environment
        self.k = float(k)
        self.truncation_penalty = float(truncation_penalty)
        self.gamma = float(gamma)
        n = self.num_envs
        self._phi = np.zeros(n)
        self._d0 = np.ones(n)
        self._insts: list[Any] = [None] * n

    def _start(self, idx: np.ndarray) -> None:
        """Potentials of the episodes that just started in the environments ``idx``."""
        d = self._vec.goal_distances()
        self._d0[idx] = np.maximum(d[idx], 1e-9)
        self._phi[idx] = -self.k * d[idx] / self._d0[idx]
        for b in idx.tolist():
            self._insts[b] = self._vec.envs[b]._inst

    def reset(self) -> Any:
        """Reset every environment and set the potentials of their start nodes."""
        obs = self.venv.reset()
        self._start(np.arange(self.num_envs))
        return obs

    def step_wait(self) -> VecEnvStepReturn:
        """Step and add the shaping terms (and the truncation penalty)."""
        obs, _, dones, infos = self.venv.step_wait()
        reward = self._vec._rew.copy()  # the float64 rewards of this step
        phi = -self.k * self._vec.goal_distances() / self._d0
        truncated = np.zeros(self.num_envs, dtype=bool)
        ended = np.flatnonzero(dones)
        for b in ended.tolist():  # the final node, on the instance before the reset
            info = infos[b]
            truncated[b] = bool(info.get("TimeLimit.truncated", False))
            node = int(info["node"])
            phi[b] = -self.k * self._insts[b].d_goal[node] / self._d0[b] if truncated[b] else 0.0
        shaped = reward + self.gamma * phi - self._phi
        shaped[truncated] -= self.truncation_penalty
        self._phi = phi
        if ended.size:
            self._start(ended)
        return obs, shaped.astype(np.float32), dones, infos

"""attgym's batched environment as a Stable-Baselines3 ``VecEnv``.

:class:`BatchedVecEnv` wraps :class:`attgym.envs.vector.ConstrainedSlewVectorEnv`
(``gymnasium.make_vec(env_id, num_envs=n)``, same-step autoreset) in SB3's ``VecEnv``
interface: ``reset``/``step`` return SB3's batches (float32 rewards, ``dones``, one
info dict per environment with ``terminal_observation`` and ``TimeLimit.truncated`` on
the last step of an episode), and :meth:`BatchedVecEnv.action_masks` (also reached
through ``env_method("action_masks")``, as sb3-contrib's ``get_action_masks`` calls it)
gives the (n, 52) masks, so ``MaskablePPO``, ``PPO`` and ``DQN`` train on it unchanged.
Episode statistics: wrap it in SB3's ``VecMonitor``.

The per-step infos hold only the episode-end entries (on the last step of an episode:
the single environment's whole final ``info``); the other steps' dicts are empty.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from attgym.envs.vector import sub_info

__all__ = ["BatchedVecEnv"]


class BatchedVecEnv(VecEnv):  # type: ignore[misc]
    """SB3 ``VecEnv`` over ``n_envs`` sub-environments stepped in one compiled call.

    Parameters
    ----------
    env_id : str
        ``attgym/ConstrainedSlew-v0`` or ``-v1``.
    env_kwargs : mapping
        The single environment's arguments.
    n_envs : int
        Sub-environments (>= 1).
    """

    def __init__(self, env_id: str, env_kwargs: Mapping[str, Any], n_envs: int) -> None:
        from attgym.envs import register_envs

        register_envs()
        self.venv = gym.make_vec(
            env_id,
            num_envs=n_envs,
            vectorization_mode="vector_entry_point",
            autoreset_mode=AutoresetMode.SAME_STEP,
            **dict(env_kwargs),
        )
        super().__init__(n_envs, self.venv.single_observation_space, self.venv.single_action_space)
        self._seed: int | None = None
        self._actions: np.ndarray = np.zeros(n_envs, dtype=np.int64)

    def prepare_instances(self) -> int:
        """Set up every instance of the training suite once (the process-wide cache).

        Returns the number of instances (:meth:`attgym.envs.ConstrainedSlewEnv.prepare_instances`).
        """
        return int(self.venv.unwrapped.envs[0].prepare_instances())

    # -- VecEnv API --------------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        """Reset every environment (environment ``i`` with the pending seed + ``i``)."""
        obs, infos = self.venv.reset(seed=self._seed)
        self._seed = None
        self.reset_infos = [sub_info(infos, b) for b in range(self.num_envs)]
        return np.asarray(obs)

    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions of the next :meth:`step_wait`."""
        self._actions = np.asarray(actions).reshape(self.num_envs)

    def step_wait(self) -> VecEnvStepReturn:
        """Step every environment; ended ones are reset in the same step."""
        obs, rew, term, trunc, infos = self.venv.step(self._actions)
        dones = term | trunc
        out: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for b in np.flatnonzero(dones).tolist():
            info = sub_info(infos["final_info"], b)
            info["terminal_observation"] = infos["final_obs"][b]
            info["TimeLimit.truncated"] = bool(trunc[b] and not term[b])
            out[b] = info
        return np.asarray(obs), rew.astype(np.float32), dones, out

    def action_masks(self) -> np.ndarray:
        """Valid actions of every environment, bool (n, 52)."""
        return np.asarray(self.venv.action_masks())

    def close(self) -> None:
        """Close the batched environment."""
        self.venv.close()

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed the next reset: environment ``i`` gets ``seed + i``."""
        self._seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """An attribute of each sub-environment."""
        return [getattr(self.venv.envs[i], attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute of each sub-environment."""
        for i in self._get_indices(indices):
            setattr(self.venv.envs[i], attr_name, value)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        """Call a method of each sub-environment (``action_masks`` in one batch)."""
        idx = list(self._get_indices(indices))
        if method_name == "action_masks":
            masks = self.action_masks()
            return [masks[i] for i in idx]
        return [getattr(self.venv.envs[i], method_name)(*method_args, **method_kwargs) for i in idx]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper[Any, Any, Any, Any]], indices: VecEnvIndices = None
    ) -> list[bool]:
        """No sub-environment is wrapped."""
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """The batched environment does not render."""
        return [None for _ in range(self.num_envs)]

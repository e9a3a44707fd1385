"""The one rollout loop: play a policy for one episode of an environment.

:func:`play_episode` is what every caller that plays episodes uses: the benchmark's
per-instance task (:mod:`attgym.benchmark.tasks`, whose timing it defines), the
training evaluation (``training.evaluation.evaluate_npz``), the demonstrations of
``training.imitation`` (behaviour cloning) and ``training.dagger`` (an expert labels
the states the policy reaches, through the ``on_step`` observer) and the runner's
untimed warm-up. Like stable-baselines3's ``evaluate_policy`` it knows nothing of what
a caller scores; it returns an :class:`Episode` record of what happened.

Timing (docs/design.md §8): ``wall_time_s`` is the time of ``policy.reset`` plus every
``policy.act`` and ``env.step``; ``env.reset``, the optional recording and the
``on_step`` observer are outside it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["Episode", "FirstValidAction", "StepObserver", "play_episode"]

#: ``on_step(observation, action_mask, action)`` of :func:`play_episode`: called after the
#: policy chose ``action`` on ``observation`` (float, (obs_dim,)) with the valid actions
#: ``action_mask`` (bool, (n_actions,)), before the environment steps.
StepObserver = Callable[[NDArray[Any], NDArray[Any], int], None]


@dataclass
class Episode:
    """What one episode of :func:`play_episode` did.

    Attributes
    ----------
    terminated, truncated : bool
        How the last step ended the episode (both False when ``max_steps`` or an error
        stopped it).
    info : dict
        The last ``info`` (of ``env.reset`` when no step was taken).
    reset_info : dict
        The ``info`` of ``env.reset``.
    wall_time_s : float
        ``policy.reset`` plus every ``policy.act`` + ``env.step``, s.
    n_steps : int
        ``env.step`` calls that returned.
    total_reward : float
        Sum of the rewards.
    invalid_actions : int
        Steps whose ``info["invalid_action"]`` was true.
    dead_end : bool
        Whether any step reported ``info["dead_end"]``.
    error : BaseException or None
        The exception (one of ``catch``) that the policy or the step raised; it ended
        the episode.
    obs, actions, masks, rewards : ndarray or None
        With ``record=True``: per step the observation the action was chosen on
        (float32), the action (int64), the action mask (bool) and the reward (float64).
    """

    terminated: bool = False
    truncated: bool = False
    info: dict[str, Any] = field(default_factory=dict)
    reset_info: dict[str, Any] = field(default_factory=dict)
    wall_time_s: float = 0.0
    n_steps: int = 0
    total_reward: float = 0.0
    invalid_actions: int = 0
    dead_end: bool = False
    error: BaseException | None = None
    obs: NDArray[np.float32] | None = None
    actions: NDArray[np.int64] | None = None
    masks: NDArray[np.bool_] | None = None
    rewards: NDArray[np.float64] | None = None

    @property
    def done(self) -> bool:
        """Whether the environment ended the episode (terminated or truncated)."""
        return self.terminated or self.truncated


class FirstValidAction:
    """The lowest valid action (an untimed warm-up's policy: loads the env's kernels)."""

    name = "first-valid"

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Nothing to reset."""

    def act(self, observation: Any, action_mask: Any, env: Any) -> int:
        """The first action the mask allows."""
        return int(np.flatnonzero(action_mask)[0])


def play_episode(
    policy: Any,
    env: Any,
    *,
    seed: int | None = None,
    options: dict[str, Any] | None = None,
    policy_seed: int | None = None,
    record: bool = False,
    catch: tuple[type[BaseException], ...] = (),
    max_steps: int | None = None,
    on_step: StepObserver | None = None,
) -> Episode:
    """Reset ``env``, then ``policy.act`` and ``env.step`` until the episode ends.

    Parameters
    ----------
    policy : Policy
        Anything with ``act(observation, action_mask, env) -> int`` and ``reset(env,
        seed)`` (:class:`attgym.policies.Policy`); it gets the unwrapped environment.
    env : gymnasium.Env
        Whose ``info["action_mask"]`` gives the valid actions (wrappers allowed).
    seed, options
        Of ``env.reset``; an error there propagates (it is not the policy's).
    policy_seed : int, optional
        Passed to ``policy.reset`` (default ``seed``).
    record : bool
        Keep the per-step observations, actions, masks and rewards.
    catch : tuple of exception types
        Exceptions of ``policy.reset``, ``policy.act`` or ``env.step`` that end the
        episode and are returned in :attr:`Episode.error` instead of raised.
    max_steps : int, optional
        Stop after this many steps even if the episode goes on.
    on_step : callable, optional
        ``on_step(observation, action_mask, action)`` (:data:`StepObserver`), called at
        every step after ``policy.act`` and before ``env.step``, with the observation and
        mask the policy was given and the action it chose; the environment is still in
        the state the action was chosen in, so an expert can label it (``training.dagger``).
        Not timed; an exception it raises is treated as one of ``policy.act``.

    Returns
    -------
    Episode
    """
    obs, info = env.reset(seed=seed, options=options)
    base = env.unwrapped
    ep = Episode(info=info, reset_info=info)
    rows: list[tuple[NDArray[np.float32], int, NDArray[np.bool_], float]] = []
    wall = 0.0
    try:
        t0 = time.perf_counter()
        policy.reset(base, seed if policy_seed is None else policy_seed)
        wall += time.perf_counter() - t0
        while max_steps is None or ep.n_steps < max_steps:
            mask = info["action_mask"]
            if record:
                row_obs = np.asarray(obs, dtype=np.float32).copy()
                row_mask = np.asarray(mask, dtype=bool).copy()
            t0 = time.perf_counter()
            a = policy.act(obs, mask, base)
            if on_step is not None:
                wall += time.perf_counter() - t0
                on_step(obs, mask, a)
                t0 = time.perf_counter()
            obs, r, terminated, truncated, info = env.step(a)
            wall += time.perf_counter() - t0
            ep.n_steps += 1
            ep.info = info
            ep.total_reward += float(r)
            ep.invalid_actions += int(bool(info.get("invalid_action", False)))
            ep.dead_end = ep.dead_end or bool(info.get("dead_end", False))
            if record:
                rows.append((row_obs, int(a), row_mask, float(r)))
            if terminated or truncated:
                ep.terminated, ep.truncated = bool(terminated), bool(truncated)
                break
    except catch as exc:
        ep.error = exc
    ep.wall_time_s = wall
    if record and rows:
        o, a_, m, r_ = zip(*rows, strict=True)
        ep.obs, ep.masks = np.stack(o), np.stack(m)
        ep.actions = np.array(a_, dtype=np.int64)
        ep.rewards = np.array(r_, dtype=np.float64)
    return ep

"""Environment factories for training and evaluation.

Subprocess workers of ``SubprocVecEnv`` unpickle :func:`make_env` by reference; the
factory registers ``attgym/ConstrainedSlew-v0`` itself, so a fresh worker needs nothing
but this module on its path.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym

__all__ = ["CycleInstances", "make_env", "parse_wrappers"]


class CycleInstances(gym.Wrapper[Any, Any, Any, Any]):
    """Reset to the suite instances ``indices`` in turn (``reset(options={"index": i})``).

    Any ``N`` consecutive episodes cover each of the ``N`` instances exactly once, so an
    evaluation of ``N`` episodes scores every instance once whatever the starting point.
    A reset that passes its own ``index`` or ``scenario`` option is left alone.

    Parameters
    ----------
    env : gymnasium.Env
        An ``attgym/ConstrainedSlew-v0`` environment in suite mode.
    indices : sequence of int
        Suite indices to cycle through.
    """

    def __init__(self, env: gym.Env[Any, Any], indices: Sequence[int]) -> None:
        super().__init__(env)
        if not len(indices):
            raise ValueError("CycleInstances needs at least one index")
        self.indices = tuple(int(i) for i in indices)
        self._k = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset to the next instance of the cycle (see the class docstring)."""
        if not options or ("index" not in options and "scenario" not in options):
            options = {**(options or {}), "index": self.indices[self._k % len(self.indices)]}
            self._k += 1
        return self.env.reset(seed=seed, options=options)


def _import(path: str) -> Any:
    mod, sep, name = path.replace(":", ".").rpartition(".")
    if not sep or not mod:
        raise ValueError(f"env_wrapper {path!r}: expected 'package.module.Class'")
    try:
        return getattr(importlib.import_module(mod), name)
    except (ImportError, AttributeError) as e:
        raise ValueError(f"env_wrapper {path!r}: cannot import it ({e})") from e


def parse_wrappers(spec: Any) -> list[tuple[str, dict[str, Any]]]:
    """Normalise an rl-zoo3 ``env_wrapper`` entry to ``[(class path, kwargs), ...]``.

    Parameters
    ----------
    spec : None, str, dict or list
        ``"pkg.mod.Class"``, ``{"pkg.mod.Class": {kwargs}}``, or a list of these (applied
        in order, the first innermost).

    Returns
    -------
    list of (str, dict)

    Raises
    ------
    ValueError
        For another layout or a class that cannot be imported.
    """
    if spec is None:
        return []
    items = spec if isinstance(spec, list) else [spec]
    out: list[tuple[str, dict[str, Any]]] = []
    for item in items:
        if isinstance(item, str):
            out.append((item, {}))
        elif isinstance(item, dict) and len(item) == 1:
            ((path, kwargs),) = item.items()
            if kwargs is not None and not isinstance(kwargs, dict):
                raise ValueError(f"env_wrapper {path!r}: its arguments must be a mapping")
            out.append((str(path), dict(kwargs or {})))
        else:
            raise ValueError(
                f"env_wrapper entry {item!r}: use 'pkg.mod.Class' or {{'pkg.mod.Class': {{...}}}}"
            )
    for path, _ in out:
        _import(path)
    return out


def make_env(
    env_id: str,
    env_kwargs: Mapping[str, Any],
    monitor_file: str | os.PathLike[str] | None = None,
    indices: Sequence[int] | None = None,
    append_monitor: bool = False,
    wrappers: Sequence[tuple[str, Mapping[str, Any]]] = (),
) -> gym.Env[Any, Any]:
    """``gymnasium.make(env_id, **env_kwargs)`` wrapped for Stable-Baselines3.

    Parameters
    ----------
    env_id : str
    env_kwargs : mapping
        Keyword arguments of the environment.
    monitor_file : path-like, optional
        CSV episode log of the ``Monitor`` wrapper (``None``: no file).
    indices : sequence of int, optional
        Cycle through these suite instances (:class:`CycleInstances`), for evaluation.
    append_monitor : bool
        Append to an existing monitor file (resumed runs) instead of overwriting it.
    wrappers : sequence of (str, mapping)
        Training-time wrappers (:func:`parse_wrappers`), applied outside ``Monitor``, so
        the monitor (and SB3's ``rollout/ep_rew_mean``) records the environment's own
        reward, not a shaped one.

    Returns
    -------
    gymnasium.Env
        The environment, wrapped in ``Monitor`` (episode return, length and
        ``is_success``), then in ``wrappers``.
    """
    from stable_baselines3.common.monitor import Monitor

    from attgym.envs import register_envs

    register_envs()  # subprocess workers start without the registration
    env = gym.make(env_id, **dict(env_kwargs))
    if indices is not None:
        env = CycleInstances(env, indices)
    env = Monitor(
        env,
        filename=None if monitor_file is None else os.fspath(monitor_file),
        info_keywords=("is_success",),
        override_existing=not append_monitor,
    )
    for path, kwargs in wrappers:
        env = _import(path)(env, **dict(kwargs))
    return env

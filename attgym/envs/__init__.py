"""Gymnasium environments of attgym (SPEC section 7).

``attgym/ConstrainedSlew-v0`` (:class:`~attgym.envs.constrained_slew.ConstrainedSlewEnv`)
is registered by :func:`register_envs`, which ``import attgym`` calls. Registering
imports only Gymnasium; the environment module is imported on first use
(``gymnasium.make`` or attribute access here).

Step limit policy: the id is registered without ``max_episode_steps``, so
``gymnasium.make`` adds no :class:`~gymnasium.wrappers.TimeLimit`; the environment
truncates itself at its ``max_steps`` argument (default ``4 (N - 1)`` steps per
instance). ``gymnasium.make(ENV_ID, **kwargs)`` and ``ConstrainedSlewEnv(**kwargs)`` thus
give the same episodes. ``gymnasium.make(ENV_ID, max_episode_steps=n)`` would add a
``TimeLimit`` on top; prefer ``max_steps=n``, which the observation's progress entry
knows about.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

import gymnasium

if TYPE_CHECKING:
    from attgym.envs.constrained_slew import ConstrainedSlewEnv, InvalidActionError

__all__ = ["ENTRY_POINT", "ENV_ID", "ConstrainedSlewEnv", "InvalidActionError", "register_envs"]

#: The environment id.
ENV_ID = "attgym/ConstrainedSlew-v0"

#: Its entry point.
ENTRY_POINT = "attgym.envs.constrained_slew:ConstrainedSlewEnv"

_LAZY = {"ConstrainedSlewEnv", "InvalidActionError"}


def register_envs() -> None:
    """Register ``attgym/ConstrainedSlew-v0`` with Gymnasium (idempotent, cheap)."""
    if ENV_ID in gymnasium.registry:
        return
    gymnasium.register(id=ENV_ID, entry_point=ENTRY_POINT, max_episode_steps=None)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module("attgym.envs.constrained_slew"), name)
    raise AttributeError(f"module 'attgym.envs' has no attribute {name!r}")

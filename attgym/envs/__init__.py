"""Gymnasium environments of attgym (docs/design.md §7).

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

from attgym.constants import ENV_ID, ENV_ID_V1

if TYPE_CHECKING:
    from attgym.envs.constrained_slew import (
        ConstrainedSlewEnv,
        ConstrainedSlewEnvV1,
        InvalidActionError,
    )

__all__ = [
    "ENTRY_POINT",
    "ENTRY_POINT_V1",
    "ENV_ID",
    "ENV_ID_V1",
    "ConstrainedSlewEnv",
    "ConstrainedSlewEnvV1",
    "InvalidActionError",
    "register_envs",
]

#: Its entry point.
ENTRY_POINT = "attgym.envs.constrained_slew:ConstrainedSlewEnv"

#: Its entry point.
ENTRY_POINT_V1 = "attgym.envs.constrained_slew:ConstrainedSlewEnvV1"

_LAZY = {"ConstrainedSlewEnv", "ConstrainedSlewEnvV1", "InvalidActionError"}


def register_envs() -> None:
    """Register ``attgym/ConstrainedSlew-v0`` and ``-v1`` with Gymnasium (idempotent)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point=ENTRY_POINT, max_episode_steps=None)
    if ENV_ID_V1 not in gymnasium.registry:
        gymnasium.register(id=ENV_ID_V1, entry_point=ENTRY_POINT_V1, max_episode_steps=None)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module("attgym.envs.constrained_slew"), name)
    raise AttributeError(f"module 'attgym.envs' has no attribute {name!r}")

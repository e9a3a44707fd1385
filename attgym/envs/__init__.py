"""Gymnasium environments of attgym (docs/design.md §7).

``attgym/ConstrainedSlew-v0`` (:class:`~attgym.envs.constrained_slew.ConstrainedSlewEnv`),
``-v1`` (:class:`~attgym.envs.constrained_slew_v1.ConstrainedSlewEnvV1`) and ``-v2``
(:class:`~attgym.envs.constrained_slew_v2.ConstrainedSlewEnvV2`) are registered by
:func:`register_envs`, which ``import attgym`` calls, with their batched environments
(:mod:`attgym.envs.vector`) as ``vector_entry_point``: ``gymnasium.make_vec(ENV_ID_V1,
num_envs=B)`` steps B instances in one compiled call. Registering imports only Gymnasium;
the environment modules are imported on first use (``gymnasium.make`` or attribute access
here).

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

from attgym.constants import ENV_ID, ENV_ID_V1, ENV_ID_V2

if TYPE_CHECKING:
    from attgym.envs.constrained_slew import ConstrainedSlewEnv, InvalidActionError
    from attgym.envs.constrained_slew_v1 import ConstrainedSlewEnvV1
    from attgym.envs.constrained_slew_v2 import ConstrainedSlewEnvV2
    from attgym.envs.vector import (
        ConstrainedSlewVectorEnv,
        ConstrainedSlewVectorEnvV1,
        ConstrainedSlewVectorEnvV2,
    )

__all__ = [
    "ENTRY_POINT",
    "ENTRY_POINT_V1",
    "ENTRY_POINT_V2",
    "ENV_ID",
    "ENV_ID_V1",
    "ENV_ID_V2",
    "VECTOR_ENTRY_POINT",
    "VECTOR_ENTRY_POINT_V1",
    "VECTOR_ENTRY_POINT_V2",
    "ConstrainedSlewEnv",
    "ConstrainedSlewEnvV1",
    "ConstrainedSlewEnvV2",
    "ConstrainedSlewVectorEnv",
    "ConstrainedSlewVectorEnvV1",
    "ConstrainedSlewVectorEnvV2",
    "InvalidActionError",
    "register_envs",
]

#: Its entry point.
ENTRY_POINT = "attgym.envs.constrained_slew:ConstrainedSlewEnv"

#: Its entry point.
ENTRY_POINT_V1 = "attgym.envs.constrained_slew_v1:ConstrainedSlewEnvV1"

#: Its entry point.
ENTRY_POINT_V2 = "attgym.envs.constrained_slew_v2:ConstrainedSlewEnvV2"

#: The batched environments' entry points (``gymnasium.make_vec``).
VECTOR_ENTRY_POINT = "attgym.envs.vector:ConstrainedSlewVectorEnv"
VECTOR_ENTRY_POINT_V1 = "attgym.envs.vector:ConstrainedSlewVectorEnvV1"
VECTOR_ENTRY_POINT_V2 = "attgym.envs.vector:ConstrainedSlewVectorEnvV2"

#: The names imported on first use, and the module of each.
_LAZY = {
    "ConstrainedSlewEnv": "attgym.envs.constrained_slew",
    "InvalidActionError": "attgym.envs.constrained_slew",
    "ConstrainedSlewEnvV1": "attgym.envs.constrained_slew_v1",
    "ConstrainedSlewEnvV2": "attgym.envs.constrained_slew_v2",
    "ConstrainedSlewVectorEnv": "attgym.envs.vector",
    "ConstrainedSlewVectorEnvV1": "attgym.envs.vector",
    "ConstrainedSlewVectorEnvV2": "attgym.envs.vector",
}


def register_envs() -> None:
    """Register ``attgym/ConstrainedSlew-v0``, ``-v1`` and ``-v2`` with Gymnasium (idempotent)."""
    for env_id, entry, vector_entry in (
        (ENV_ID, ENTRY_POINT, VECTOR_ENTRY_POINT),
        (ENV_ID_V1, ENTRY_POINT_V1, VECTOR_ENTRY_POINT_V1),
        (ENV_ID_V2, ENTRY_POINT_V2, VECTOR_ENTRY_POINT_V2),
    ):
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point=entry,
                vector_entry_point=vector_entry,
                max_episode_steps=None,
            )


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'attgym.envs' has no attribute {name!r}")

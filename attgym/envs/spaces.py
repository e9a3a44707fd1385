"""The environment's action space: :class:`SlotSpace` (52 link slots, masked sampling).

Beside it, how the environment reads an action: :func:`action_index` (the integer types
an action may have) and :func:`slot_description` (an action's target in words, for the
error of a masked action).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.spaces.space import MaskNDArray
from numpy.typing import NDArray

from attgym.core.grid import N_SLOTS, OFFSETS
from attgym.model.limits import is_integer

_SLOT_OFFSETS: tuple[tuple[int, int, int], ...] = tuple(
    (int(o[0]), int(o[1]), int(o[2])) for o in OFFSETS.tolist()
)


class SampledAction(int):
    """An action drawn by :meth:`SlotSpace.sample`: an ``int`` that remembers its draw.

    If it is stepped at a node where it is masked (the environment was reset between the
    draw and the step, as Gymnasium's ``check_env`` does), the environment resolves the
    draw ``u`` in [0, 1) to the same-ranked valid action of the current node instead of
    raising: a sample of the action space is a random *valid* action wherever it is
    used. Actions an agent chooses are plain ints and are never remapped.
    """

    u: float

    def __new__(cls, value: int, u: float) -> SampledAction:
        """Action ``value`` drawn with the uniform number ``u``."""
        obj = super().__new__(cls, value)
        obj.u = u
        return obj

    def __reduce__(self) -> tuple[Any, ...]:
        return (SampledAction, (int(self), self.u))


class SlotSpace(spaces.Discrete):
    """``Discrete(52)`` action space whose :meth:`sample` respects the current mask.

    ``sample()`` without a mask draws uniformly among the actions that are valid at the
    owning environment's current node (so the usual random-agent loop
    ``env.step(env.action_space.sample())`` never hits a masked action), and returns a
    :class:`SampledAction` that stays valid if the environment moves to another node
    before it is stepped; with a ``mask`` or ``probability`` argument it is
    :meth:`gymnasium.spaces.Discrete.sample`.
    A copy made without its environment (pickled alone, as vector environments do with
    spaces) samples uniformly from all 52 actions. Equal to ``Discrete(52)``. A vector
    environment that reuses its first environment's space (SB3's ``DummyVecEnv``) would
    sample from that environment's mask only: take vectorised random actions from the
    masks (``get_action_masks`` / ``info["action_mask"]``) instead.
    """

    def __init__(self, seed: int | np.random.Generator | None = None) -> None:
        super().__init__(N_SLOTS, seed=seed)
        self._live_mask: NDArray[np.int8] | None = None

    def sample(  # type: ignore[override]
        self, mask: MaskNDArray | None = None, probability: MaskNDArray | None = None
    ) -> np.int64 | SampledAction:
        """Random action; valid at the current node unless ``mask``/``probability`` is given."""
        live = self._live_mask
        if mask is None and probability is None and live is not None:
            valid = np.flatnonzero(live)
            if valid.size:
                # Uniform index from one double (Generator.integers is ~10x slower here).
                u = float(self.np_random.random())
                k = min(int(u * valid.size), valid.size - 1)
                return SampledAction(int(self.start + valid[k]), u)
        return super().sample(mask=mask, probability=probability)

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_live_mask"] = None  # the environment re-links its own copy
        return state


def action_index(action: Any) -> int:
    """An action as an int: Python and NumPy integers (and 0-d integer arrays) only."""
    if type(action) is int or type(action) is SampledAction:
        return action
    if is_integer(action):
        return int(action)
    if isinstance(action, np.ndarray) and action.shape == () and action.dtype.kind in "iu":
        return int(action)
    raise TypeError(
        f"action must be an integer (Python or NumPy int) of Discrete({N_SLOTS}), got "
        f"{type(action).__name__} {action!r}"
    )


def slot_description(a: int) -> str:
    """Target of action ``a`` in words: ``key + (dx, dy, dz)`` or ``-key + (dx, dy, dz)``."""
    return ("key + " if a < 26 else "-key + ") + str(_SLOT_OFFSETS[a % 26])

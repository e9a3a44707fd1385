"""The observation of ``attgym/ConstrainedSlew-v0``: its layout, bounds and compiled kernels.

:class:`_Layout` names every index range of the observation vector (the Observation
Space table of :class:`~attgym.envs.constrained_slew.ConstrainedSlewEnv`);
:func:`observation_layout` is its public form. The compiled per-step kernels
(:func:`_slot_progress`, :func:`_turns_kernel`) fill the per-action blocks.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from attgym.core.grid import N_SLOTS

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


#: Clip of the per-action distance change, in lattice steps.
SLOT_PROGRESS_BOUND = 4.0

#: Wheel slots of the observation (instances have 3 or 4 wheels; more is an error).
MAX_WHEELS = 4

#: Clip bounds of the unbounded observation fields (rates, wheel speeds, cost to date).
RATE_BOUND = 20.0

COST_BOUND = 100.0

#: Where along each link ``slot_link_margin`` samples the straight MRP segment besides
#: the target node (fractions of the way from the current node; symmetric about 1/2).
LINK_MARGIN_FRACTIONS = (0.25, 0.5, 0.75)

#: ``slot_link_margin`` is the worst margin along the link divided by this, in deg,
#: then clipped to [-1, 1].
LINK_MARGIN_SCALE_DEG = 10.0

#: Fields per constraint row of the observation.
CONE_FIELDS = 10

#: The fields of a cone row (entries ``cones.start + CONE_FIELDS * r + field``): the
#: boresight in B, the object direction in B (per node), cos(half-angle), and the
#: keep-in, extra-boresight and valid flags.
CONE_BORESIGHT, CONE_DIRECTION = slice(0, 3), slice(3, 6)
CONE_COS, CONE_KEEP_IN, CONE_EXTRA, CONE_VALID = 6, 7, 8, 9


@dataclass(frozen=True)
class _Layout:
    """Index ranges of the observation vector."""

    max_cones: int
    turns: bool = False
    rollout: bool = False
    feasible: bool = False  # v1's feasibility_features (needs rollout)
    margins: bool = False  # v1's link_margin_features

    sigma: ClassVar[slice] = slice(0, 3)
    sigma_rel: ClassVar[slice] = slice(3, 6)
    sigma_goal: ClassVar[slice] = slice(6, 9)
    omega: ClassVar[slice] = slice(9, 12)
    wheel_speed: ClassVar[slice] = slice(12, 16)
    omega_goal: ClassVar[slice] = slice(16, 19)
    wheel_present: ClassVar[slice] = slice(19, 23)
    spin_axes: ClassVar[slice] = slice(23, 35)
    inertia: ClassVar[slice] = slice(35, 41)
    grid_step: ClassVar[slice] = slice(41, 42)
    mask: ClassVar[slice] = slice(42, 94)

    @functools.cached_property  # read on every step: computed once
    def cones(self) -> slice:
        a = self.mask.stop
        return slice(a, a + CONE_FIELDS * self.max_cones)

    @functools.cached_property
    def progress(self) -> slice:
        a = self.cones.stop
        return slice(a, a + 3)

    @functools.cached_property
    def slot_progress(self) -> slice:
        a = self.progress.stop
        return slice(a, a + N_SLOTS)

    @functools.cached_property
    def slot_turn(self) -> slice:
        a = self.slot_progress.stop
        return slice(a, a + (N_SLOTS if self.turns else 0))

    @functools.cached_property
    def slot_goal_turn(self) -> slice:
        a = self.slot_turn.stop
        return slice(a, a + (N_SLOTS if self.turns else 0))

    @functools.cached_property
    def slot_rollout(self) -> slice:
        a = self.slot_goal_turn.stop
        return slice(a, a + (N_SLOTS if self.rollout else 0))

    @functools.cached_property
    def slot_rollout_rank(self) -> slice:
        a = self.slot_rollout.stop
        return slice(a, a + (N_SLOTS if self.rollout else 0))

    @functools.cached_property
    def slot_rollout_best(self) -> slice:
        a = self.slot_rollout_rank.stop
        return slice(a, a + (N_SLOTS if self.rollout else 0))

    @functools.cached_property
    def slot_rollout_feasible_best(self) -> slice:
        a = self.slot_rollout_best.stop
        return slice(a, a + (N_SLOTS if self.feasible else 0))

    @functools.cached_property
    def slot_link_margin(self) -> slice:
        a = self.slot_rollout_feasible_best.stop
        return slice(a, a + (N_SLOTS if self.margins else 0))

    @functools.cached_property
    def size(self) -> int:
        return self.slot_link_margin.stop


def observation_layout(
    max_cones: int = 8,
    turn_features: bool = False,
    rollout_features: bool = False,
    feasibility_features: bool = False,
    link_margin_features: bool = False,
) -> dict[str, slice]:
    """Name to index range of the observation vector (the Observation Space table).

    Parameters
    ----------
    max_cones : int
        The environment's ``max_cones``.
    turn_features : bool
        The environment's ``turn_features``.
    rollout_features : bool
        The environment's ``rollout_features``.
    feasibility_features : bool
        ``attgym/ConstrainedSlew-v1``'s ``feasibility_features`` (v0: False).
    link_margin_features : bool
        ``attgym/ConstrainedSlew-v1``'s ``link_margin_features`` (v0: False; on by default
        in ``-v2``).

    Returns
    -------
    dict of str to slice
        Keys ``sigma_BN``, ``sigma_GB``, ``sigma_BN_goal``, ``omega_BN_B``, ``Omega``,
        ``omega_BN_B_goal``, ``wheel_present``, ``Gs_B``, ``inertia``, ``grid_step``,
        ``action_mask``, ``cones``, ``progress``, ``slot_progress``, ``slot_turn``,
        ``slot_goal_turn`` (these two empty without ``turn_features``), ``slot_rollout``,
        ``slot_rollout_rank`` and ``slot_rollout_best`` (empty without
        ``rollout_features``) and ``slot_rollout_feasible_best`` (empty without
        ``feasibility_features``) and ``slot_link_margin`` (empty without
        ``link_margin_features``); the cone rows are
        ``cones.start + 10 r + (0..9)``.
    """
    lay = _Layout(
        max_cones,
        bool(turn_features),
        bool(rollout_features),
        bool(feasibility_features),
        bool(link_margin_features),
    )
    return {
        "sigma_BN": lay.sigma, "sigma_GB": lay.sigma_rel, "sigma_BN_goal": lay.sigma_goal,
        "omega_BN_B": lay.omega, "Omega": lay.wheel_speed, "omega_BN_B_goal": lay.omega_goal,
        "wheel_present": lay.wheel_present, "Gs_B": lay.spin_axes, "inertia": lay.inertia,
        "grid_step": lay.grid_step, "action_mask": lay.mask, "cones": lay.cones,
        "progress": lay.progress, "slot_progress": lay.slot_progress,
        "slot_turn": lay.slot_turn, "slot_goal_turn": lay.slot_goal_turn,
        "slot_rollout": lay.slot_rollout, "slot_rollout_rank": lay.slot_rollout_rank,
        "slot_rollout_best": lay.slot_rollout_best,
        "slot_rollout_feasible_best": lay.slot_rollout_feasible_best,
        "slot_link_margin": lay.slot_link_margin,
    }  # fmt: skip


@functools.lru_cache(maxsize=64)
def _bounds(lay: _Layout) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Observation bounds of a layout (read-only; computed once per layout)."""
    low = np.full(lay.size, -1.0, dtype=np.float32)
    high = np.full(lay.size, 1.0, dtype=np.float32)
    for s in (lay.omega, lay.wheel_speed, lay.omega_goal):
        low[s], high[s] = -RATE_BOUND, RATE_BOUND
    for s in (lay.wheel_present, lay.grid_step, lay.mask):
        low[s] = 0.0
    rows = np.arange(lay.max_cones) * CONE_FIELDS + lay.cones.start
    for k in (CONE_KEEP_IN, CONE_EXTRA, CONE_VALID):
        low[rows + k] = 0.0
    p = lay.progress.start
    low[p], high[p] = 0.0, 1.0
    low[p + 1], high[p + 1] = 0.0, 2.0
    low[p + 2], high[p + 2] = -COST_BOUND, COST_BOUND
    low[lay.slot_progress], high[lay.slot_progress] = -SLOT_PROGRESS_BOUND, SLOT_PROGRESS_BOUND
    low[lay.slot_rollout], high[lay.slot_rollout] = -COST_BOUND, COST_BOUND
    low[lay.slot_rollout_rank] = 0.0
    low[lay.slot_rollout_feasible_best] = 0.0
    low.flags.writeable = high.flags.writeable = False
    return low, high

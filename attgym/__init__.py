"""attgym: constrained spacecraft attitude planning (Calaon & Schaub, IAC-22) as a benchmark.

Layers, bottom up:

* :mod:`attgym.core` - pure functions of arrays in SI units (MRP kinematics, the grid,
  cones, B-splines, wheel dynamics, the compiled hot path). No RL framework.
* objects - :class:`Spacecraft`, :class:`KeepOut`/:class:`KeepIn`, :class:`MRPGrid`,
  :class:`Scenario`, :class:`Trajectory`, :class:`Objective` (what is minimised and kept),
  :func:`evaluate_path`, :func:`plan`.
* :mod:`attgym.envs` - thin Gymnasium adapters (``attgym/ConstrainedSlew-v0``).
"""

from __future__ import annotations

from attgym import threads as _threads  # noqa: F401  (first: the OpenMP wait policy)
from attgym.constants import __version__
from attgym.envs import register_envs as _register_envs
from attgym.model.constraints import KeepIn, KeepOut
from attgym.model.costs import CostModel, Evaluation, evaluate_path
from attgym.model.mrp_grid import MRPGrid
from attgym.model.objective import Objective
from attgym.model.scenario import Scenario
from attgym.model.spacecraft import Spacecraft
from attgym.model.trajectory import Trajectory
from attgym.planning import (
    ExpansionLimitError,
    InfeasibleTrajectoryError,
    Plan,
    PlanningError,
    UnreachableGoalError,
    plan,
)
from attgym.policies import Policy, load_policy

_register_envs()  # attgym/ConstrainedSlew-v0 (the env module itself loads on first make)

__all__ = [
    "CostModel",
    "Evaluation",
    "ExpansionLimitError",
    "InfeasibleTrajectoryError",
    "KeepIn",
    "KeepOut",
    "MRPGrid",
    "Objective",
    "Plan",
    "PlanningError",
    "Policy",
    "Scenario",
    "Spacecraft",
    "Trajectory",
    "UnreachableGoalError",
    "__version__",
    "evaluate_path",
    "load_policy",
    "plan",
]

"""Names shared across attgym, defined once (a leaf module: it imports nothing of attgym).

===================  ==============================================================
name                 meaning
===================  ==============================================================
:data:`ENV_ID`       ``attgym/ConstrainedSlew-v0``, the environment (its id carries its
                     version); results and policies record it
:data:`ENV_ID_V1`    ``attgym/ConstrainedSlew-v1``, v0 plus the continuous-curve check
:data:`ENV_ID_V2`    ``attgym/ConstrainedSlew-v2``, v1 with per-link turn and margin
                     observation blocks on by default
:data:`COST_NAMES`   ``("C0", "C1", "C2")``, the costs of docs/design.md §5
:data:`OBJECTIVE_COSTS`  :data:`COST_NAMES` and ``"metric"`` (the path length): what a
                     solver or the environment's reward may minimise
:data:`CostName`     the type of those (a ``Literal``)
:data:`DEFAULT_COST`  ``"C1"``, the cost minimised unless another is named
:data:`FEASIBILITY_RULES`  ``("continuous", "waypoints")``, the feasibility rules
:data:`DEFAULT_FEASIBILITY`  ``"continuous"``, the rule unless another is named
:data:`DEFAULT_MARGIN_DEG`  0, the constraint margin unless another is named, deg
:data:`REFERENCE_ETA`  0, C2's regeneration efficiency in the stored A* references
:data:`DEFAULT_BEAM_WIDTH`  16, the width of the ``beam-C1`` baseline
:data:`BEST_KNOWN_BEAM_WIDTH`  64, the beam width of the stored best-known search
:data:`__version__`  attgym's version (as in ``pyproject.toml``)
===================  ==============================================================
"""

from __future__ import annotations

from typing import Final, Literal

__all__ = [
    "BEST_KNOWN_BEAM_WIDTH",
    "COST_NAMES",
    "DEFAULT_BEAM_WIDTH",
    "DEFAULT_COST",
    "DEFAULT_FEASIBILITY",
    "DEFAULT_MARGIN_DEG",
    "ENV_ID",
    "ENV_ID_V1",
    "ENV_ID_V2",
    "FEASIBILITY_RULES",
    "OBJECTIVE_COSTS",
    "REFERENCE_ETA",
    "CostName",
    "__version__",
]

__version__ = "0.1.0"

#: Gymnasium id of the environment (v0).
ENV_ID = "attgym/ConstrainedSlew-v0"

#: Gymnasium id of v1: the feasible environment (docs/design.md §7.7).
ENV_ID_V1 = "attgym/ConstrainedSlew-v1"

#: Gymnasium id of v2: v1 whose default observation gives each link its turn and margin.
ENV_ID_V2 = "attgym/ConstrainedSlew-v2"

#: The costs of a trajectory (docs/design.md §5): hub torque, wheel torque, motor energy.
COST_NAMES = ("C0", "C1", "C2")

#: What an objective may minimise (:class:`attgym.Objective`): a trajectory cost, or
#: ``"metric"``, the path length ``sum d`` of docs/design.md §3 (metric A*, and the
#: environment's metric reward). An objective's ``cost_index`` is the position here.
OBJECTIVE_COSTS = (*COST_NAMES, "metric")

#: The type of an objective's cost: :data:`OBJECTIVE_COSTS` for type checkers (the
#: tests hold the two equal).
CostName = Literal["C0", "C1", "C2", "metric"]

#: The cost minimised where none is named: the planner, the environment, the policies,
#: the runners and the commands.
DEFAULT_COST: Final = "C1"

#: Feasibility rules (docs/design.md §6.5): ``"continuous"``, the whole curve keeps the
#: margin (certified); ``"waypoints"``, the paper's rule, only the waypoints are checked.
FEASIBILITY_RULES = ("continuous", "waypoints")

#: The feasibility rule where none is named.
DEFAULT_FEASIBILITY: Final = "continuous"

#: The margin, deg, that a feasible trajectory keeps from every cone where none is named.
DEFAULT_MARGIN_DEG: Final = 0.0

#: Regeneration efficiency of the stored references' C2.
REFERENCE_ETA = 0.0

#: Paths per layer of ``plan(method="beam")``: the ``beam-C1`` baseline.
DEFAULT_BEAM_WIDTH = 16

#: Paths per layer of the beam in ``plan(method="best")``: the stored best-known costs.
BEST_KNOWN_BEAM_WIDTH = 64

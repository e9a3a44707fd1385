"""Graph search planners on the MRP grid (docs/design.md §6): metric A* and effort A*.

Public entry point: :func:`plan`, also exported as ``attgym.plan``.
"""

from attgym.planning.astar import (
    ExpansionLimitError,
    InfeasibleTrajectoryError,
    PlanningError,
    SearchResult,
    UnreachableGoalError,
    angle_heuristic,
    check_reachable,
    effort_astar,
    metric_astar,
)
from attgym.planning.plan import (
    DEFAULT_MAX_EXPANSIONS_EFFORT,
    ConstraintViolationWarning,
    Plan,
    clear_grid_cache,
    plan,
)

__all__ = [
    "DEFAULT_MAX_EXPANSIONS_EFFORT",
    "ConstraintViolationWarning",
    "ExpansionLimitError",
    "InfeasibleTrajectoryError",
    "Plan",
    "PlanningError",
    "SearchResult",
    "UnreachableGoalError",
    "angle_heuristic",
    "check_reachable",
    "clear_grid_cache",
    "effort_astar",
    "metric_astar",
    "plan",
]

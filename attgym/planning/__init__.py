"""Graph search planners on the MRP grid (docs/design.md §6): metric A*, effort A*, beam search.

Public entry point: :func:`plan`, also exported as ``attgym.plan``.
"""

from attgym.planning.astar import (
    ExpansionLimitError,
    InfeasibleTrajectoryError,
    PlanningError,
    SearchProblem,
    SearchResult,
    UnreachableGoalError,
    angle_heuristic,
    check_reachable,
    effort_astar,
    effort_search,
    metric_astar,
)
from attgym.planning.beam import beam_search, improve_path
from attgym.planning.plan import (
    BEST_KNOWN_BEAM_WIDTH,
    DEFAULT_BEAM_WIDTH,
    DEFAULT_MAX_EXPANSIONS_EFFORT,
    ConstraintViolationWarning,
    Plan,
    clear_grid_cache,
    plan,
)

__all__ = [
    "BEST_KNOWN_BEAM_WIDTH",
    "DEFAULT_BEAM_WIDTH",
    "DEFAULT_MAX_EXPANSIONS_EFFORT",
    "ConstraintViolationWarning",
    "ExpansionLimitError",
    "InfeasibleTrajectoryError",
    "Plan",
    "PlanningError",
    "SearchProblem",
    "SearchResult",
    "UnreachableGoalError",
    "angle_heuristic",
    "beam_search",
    "check_reachable",
    "clear_grid_cache",
    "effort_astar",
    "effort_search",
    "improve_path",
    "metric_astar",
    "plan",
]

"""The graph planners as a policy (:class:`AStarPolicy`) and the one name of each solver."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from attgym.constants import BEST_KNOWN_BEAM_WIDTH, DEFAULT_BEAM_WIDTH, REFERENCE_ETA
from attgym.feasibility import check_feasibility
from attgym.policies.base import PlannerPolicy, PlannerSolution, PolicyError


class AStarPolicy(PlannerPolicy):
    """A* (or beam search) as a policy: plans each instance with :func:`attgym.planning.plan`.

    Parameters
    ----------
    method : {"effort", "metric", "beam", "best"}
        :func:`attgym.planning.plan`'s method: A*, beam search, or the best-known search.
    cost : {"C0", "C1", "C2"}
        The searched priority (effort A*, beam, best).
    eta : float, optional
        C2's regeneration efficiency; default the scenario's.
    max_expansions : int, optional
        The planner's cap (default the planner's).
    feasibility : {"continuous", "waypoints"}
        The planner's rule (docs/design.md §6.5); ``"waypoints"`` (the paper's)
        appends ``-waypoints`` to the name.
    beam_width : int, optional
        Beam width of ``"beam"`` and ``"best"`` (default the planner's); a width other
        than the default is part of the name.
    """

    def __init__(
        self,
        method: str = "effort",
        cost: str = "C1",
        eta: float | None = None,
        max_expansions: int | None = None,
        feasibility: str = "continuous",
        beam_width: int | None = None,
    ) -> None:
        super().__init__()
        if method not in ("effort", "metric", "beam", "best"):
            raise PolicyError(
                f"method={method!r} is not one of ['effort', 'metric', 'beam', 'best']"
            )
        if cost not in ("C0", "C1", "C2"):
            raise PolicyError(f"cost={cost!r} is not one of ['C0', 'C1', 'C2']")
        self.method = method
        self.cost = cost
        self.eta = eta
        self.max_expansions = max_expansions
        if feasibility not in ("continuous", "waypoints"):
            raise PolicyError(f"feasibility={feasibility!r} is not 'continuous' or 'waypoints'")
        self.feasibility = feasibility
        self.beam_width = beam_width
        # the names of the stored references (attgym.benchmark.runner.REFERENCE_SOLVERS);
        # the name leaves eta out (a run at the scenarios' own eta has no eta suffix)
        self.name = astar_solver_name(method, cost, feasibility=feasibility, beam_width=beam_width)

    def solve(self, scenario: Any) -> PlannerSolution:
        """Run the planner (its constraint-violation warnings are silenced)."""
        from attgym.planning import ConstraintViolationWarning, plan

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConstraintViolationWarning)
            p = plan(
                scenario,
                method=self.method,
                cost=self.cost,
                eta=self.eta,
                max_expansions=self.max_expansions,
                feasibility=self.feasibility,
                beam_width=self.beam_width,
            )
        return PlannerSolution(
            waypoints=np.asarray(p.waypoints),
            node_path=np.asarray(p.node_path, dtype=np.int64),
            search_time_s=float(p.timings["search_s"]),
            expansions=int(p.expansions),
        )


def astar_solver_name(
    method: str,
    cost: str = "C1",
    eta: float = REFERENCE_ETA,
    feasibility: str = "continuous",
    beam_width: int | None = None,
) -> str:
    """Label of a planner run: ``astar-metric``, ``astar-effort-C1``, ``beam-C1``, ...

    ``astar-effort-C2[-eta0.5]``, ``beam-C1`` (the default width), ``beam32-C1``,
    ``best-known-C1``.

    Parameters
    ----------
    method : {"metric", "effort", "beam", "best"}
    cost : {"C0", "C1", "C2"}
    eta : float
        Part of the label only when it matters (C2 with ``eta != 0``).
    feasibility : {"continuous", "waypoints"}
        ``"waypoints"`` (the paper's rule) appends ``-waypoints``.
    beam_width : int, optional
        Part of the label when it is not the method's default width.

    Returns
    -------
    str
    """
    if method != "metric" and cost not in ("C0", "C1", "C2"):
        raise ValueError(f"cost={cost!r} is not one of ['C0', 'C1', 'C2']")
    if method == "metric":
        name = "astar-metric"
    elif method == "effort":
        name = f"astar-effort-{cost}"
    elif method == "beam":
        w = "" if beam_width in (None, DEFAULT_BEAM_WIDTH) else str(beam_width)
        name = f"beam{w}-{cost}"
    elif method == "best":
        w = "" if beam_width in (None, BEST_KNOWN_BEAM_WIDTH) else f"-beam{beam_width}"
        name = f"best-known-{cost}{w}"
    else:
        raise ValueError(f"method={method!r} is not one of ['metric', 'effort', 'beam', 'best']")
    if eta != REFERENCE_ETA:
        name += f"-eta{eta:g}"
    if check_feasibility(feasibility) == "waypoints":
        name += "-waypoints"
    return name

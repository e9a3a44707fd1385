"""The graph planners as policies, and the one name of each solver.

:class:`AStarPolicy` plans the whole path at the first step; :class:`RecedingBeamPolicy`
replans a beam search from the path taken at every step.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from attgym.constants import (
    BEST_KNOWN_BEAM_WIDTH,
    DEFAULT_BEAM_WIDTH,
    DEFAULT_COST,
    DEFAULT_FEASIBILITY,
    DEFAULT_MARGIN_DEG,
    ENV_ID_V1,
    REFERENCE_ETA,
)
from attgym.core.ties import tie_round
from attgym.model.limits import is_integer
from attgym.model.objective import Objective
from attgym.policies.base import BoolArray, PlannerPolicy, PlannerSolution, Policy, PolicyError

#: Methods of :class:`AStarPolicy` (those of :func:`attgym.planning.plan`).
METHODS = ("effort", "metric", "beam", "best")

#: The objective of the stored reference ``astar-effort-C1``: the default cost at the
#: references' ``eta`` (:data:`~attgym.constants.REFERENCE_ETA`). The runners' and
#: :func:`astar_solver_name`'s keywords default to its fields, so that a run's C2
#: compares with the references'.
REFERENCE_OBJECTIVE = Objective(eta=REFERENCE_ETA)


class AStarPolicy(PlannerPolicy):
    """A* (or beam search) as a policy: plans each instance with :func:`attgym.planning.plan`.

    Parameters
    ----------
    method : {"effort", "metric", "beam", "best"}
        :func:`attgym.planning.plan`'s method: A*, beam search, or the best-known search.
    cost : {"C0", "C1", "C2"}
        The searched priority (effort A*, beam, best); default
        :data:`~attgym.constants.DEFAULT_COST` (``"C1"``).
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
    objective : Objective, optional
        ``cost``, ``eta`` and ``feasibility`` (and a margin) in one
        :class:`~attgym.model.objective.Objective` (those are then left at their
        defaults).

    Attributes
    ----------
    objective : Objective
        What the planner minimises and keeps (:attr:`cost`, :attr:`eta` and
        :attr:`feasibility` are its fields).
    """

    def __init__(
        self,
        method: str = "effort",
        cost: str = DEFAULT_COST,
        eta: float | None = None,
        max_expansions: int | None = None,
        feasibility: str = DEFAULT_FEASIBILITY,
        beam_width: int | None = None,
        *,
        objective: Objective | None = None,
    ) -> None:
        super().__init__()
        if method not in METHODS:
            raise PolicyError(f"method={method!r} is not one of {list(METHODS)}")
        try:
            self.objective = Objective.of(objective, cost=cost, eta=eta, feasibility=feasibility)
            # the names of the stored references (attgym.benchmark.references.REFERENCE_SOLVERS);
            # the name leaves eta out (a run at the scenarios' own eta has no eta suffix)
            self.name = astar_solver_name(
                method, beam_width=beam_width, objective=self.objective.replace(eta=None)
            )
        except (TypeError, ValueError) as exc:
            raise PolicyError(str(exc)) from None
        self.method = method
        self.max_expansions = max_expansions
        self.beam_width = beam_width

    @property
    def cost(self) -> str:
        """The searched cost (the objective's)."""
        return self.objective.cost

    @property
    def eta(self) -> float | None:
        """C2's efficiency of the search (the objective's; None: each scenario's)."""
        return self.objective.eta

    @property
    def feasibility(self) -> str:
        """The planner's feasibility rule (the objective's)."""
        return self.objective.feasibility

    def solve(self, scenario: Any) -> PlannerSolution:
        """Run the planner (its constraint-violation warnings are silenced)."""
        from attgym.planning import ConstraintViolationWarning, plan

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConstraintViolationWarning)
            p = plan(
                scenario,
                method=self.method,
                max_expansions=self.max_expansions,
                beam_width=self.beam_width,
                objective=self.objective,
            )
        return PlannerSolution(
            waypoints=np.asarray(p.waypoints),
            node_path=np.asarray(p.node_path, dtype=np.int64),
            search_time_s=float(p.timings["search_s"]),
            expansions=int(p.expansions),
        )


class RecedingBeamPolicy(Policy):
    """Beam search from the path taken so far, replanned at every step; its first link.

    At each step, :func:`attgym.planning.beam.beam_search` continues the episode's path
    (``prefix`` = the nodes visited, the environment's ``node_path``) with width
    ``width``, paths of at most the episode limit ``4 (N - 1)`` links, and the certified
    continuous-feasibility rule. The incumbent, the best path found at an earlier step of
    the episode, is kept while the episode follows it unless the new search returns a
    cheaper one (by tie key), so the planned cost never rises and a search that loses the
    incumbent from its beam costs nothing; the action is the link to the incumbent's next
    node. Where no feasible completion is known, the valid link nearest to the goal
    (unvisited first), as :class:`~attgym.policies.GreedyPolicy`; ``fallbacks`` counts
    those steps. Deterministic (the search decides by tie keys). Model-predictive control over the
    graph: the expert that :mod:`training.dagger` labels the states of a learned policy
    with, at about 10x effort A*'s planning time (width 8).

    Parameters
    ----------
    width : int
        Beam width (>= 1).
    cost : {"C0", "C1", "C2"}
        The ranked cost; ``None``: the environment's ``cost``.
    with_astar : bool
        At the first step, also plan the instance with feasible effort A* and start from
        the cheaper of its path and the beam's: the episode then costs no more than
        effort A*'s plan and fails only where A* does (``-astar`` in the name).
    """

    def __init__(self, width: int = 8, cost: str | None = None, with_astar: bool = False) -> None:
        super().__init__()
        if not is_integer(width) or width < 1:
            raise PolicyError(f"width={width!r} must be an integer >= 1")
        if cost is not None:
            try:
                Objective(cost).trajectory_cost("the receding beam")
            except ValueError as exc:
                raise PolicyError(str(exc)) from None
        self.width = int(width)
        self.cost = cost
        self.with_astar = bool(with_astar)
        self.name = (
            f"receding-beam{self.width}"
            + (f"-{cost}" if cost else "")
            + ("-astar" if with_astar else "")
        )
        self.env_id = ENV_ID_V1
        self.fallbacks = 0  # steps where the search found no feasible completion
        self._key: Any = None
        self._ep: tuple[Any, Any] | None = None
        self._plan: tuple[list[int], float] | None = None  # the incumbent: path, cost

    def _episode(self, env: Any) -> tuple[Any, Any]:
        """The episode's search problem (the environment's scenario, cost and eta)."""
        from attgym.planning.astar import SearchProblem

        sc = env.scenario
        cost = self.cost or str(env.cost)
        eta = sc.eta if env.eta is None else env.eta
        key = (sc.hash, cost, eta)
        if self._ep is None or self._key != key:
            try:
                objective = Objective(cost, eta)
                objective.trajectory_cost("the receding beam")
            except ValueError as exc:
                raise PolicyError(
                    f"{self.name}: the environment's {exc}; or pass cost='C1' to the policy"
                ) from None
            problem = SearchProblem.for_scenario(sc, objective)
            self._key, self._ep = key, (problem.graph, problem)
            self._plan = None
        return self._ep

    def act(self, observation: Any, action_mask: BoolArray, env: Any) -> int:
        """The first link of the beam's best feasible completion of the path so far."""
        from attgym.planning import PlanningError
        from attgym.planning.beam import beam_search

        u = getattr(env, "unwrapped", env)
        pg, problem = self._episode(u)
        mask = np.asarray(action_mask, dtype=bool)
        valid = np.flatnonzero(mask)
        if valid.size == 0:
            raise PolicyError(f"{self.name}: the action mask allows no action")
        prefix = [int(n) for n in u.node_path]
        links = 4 * (u.scenario.N - 1)
        plan = self._plan
        if plan is None or len(prefix) == 1 or plan[0][: len(prefix)] != prefix:
            plan = None  # a new episode, or the path left the incumbent
        try:
            res = beam_search(problem, self.width, links, self.width * links, prefix=prefix)
            if plan is None or tie_round(res.search_cost) < tie_round(plan[1]):
                plan = ([int(n) for n in res.node_path], float(res.search_cost))
        except PlanningError:
            pass
        if self.with_astar and len(prefix) == 1:
            a_star = self._astar(problem)
            if a_star is not None and (plan is None or tie_round(a_star[1]) <= tie_round(plan[1])):
                plan = a_star  # ties to A*'s path, as the best-known search
        if plan is None:
            self.fallbacks += 1
            self._plan = None
            return self._greedy(pg, prefix, valid)
        self._plan = plan
        nxt = plan[0][len(prefix)]
        slots = np.flatnonzero(pg.grid.slot_targets(prefix[-1]) == nxt)
        hit = slots[mask[slots]]
        if hit.size == 0:  # the search's link is masked (not expected): be safe
            self.fallbacks += 1
            return self._greedy(pg, prefix, valid)
        return int(hit[0])

    @staticmethod
    def _astar(problem: Any) -> tuple[list[int], float] | None:
        """Feasible effort A*'s path and cost, or None where it finds none."""
        from attgym.planning import PlanningError, effort_search

        try:
            r = effort_search(problem)
        except PlanningError:
            return None
        return [int(n) for n in r.node_path], float(r.search_cost)

    @staticmethod
    def _greedy(pg: Any, prefix: list[int], valid: Any) -> int:
        """The valid link nearest to the goal, unvisited first (GreedyPolicy's rule)."""
        from attgym.core.mrp import mrp_distance

        targets = pg.grid.slot_targets(prefix[-1])[valid]
        fresh = ~np.isin(targets, prefix)
        pick = valid[fresh] if fresh.any() else valid
        d = mrp_distance(
            pg.grid.sigma[targets[fresh] if fresh.any() else targets], pg.grid.sigma[pg.i_goal]
        )
        return int(pick[int(np.argmin(d))])


def astar_solver_name(
    method: str,
    cost: str = DEFAULT_COST,
    eta: float | None = REFERENCE_ETA,
    feasibility: str = DEFAULT_FEASIBILITY,
    beam_width: int | None = None,
    *,
    objective: Objective | None = None,
) -> str:
    """Label of a planner run: ``astar-metric``, ``astar-effort-C1``, ``beam-C1``, ...

    ``astar-effort-C2[-eta0.5]``, ``beam-C1`` (the default width), ``beam32-C1``,
    ``best-known-C1``, then ``-waypoints`` and ``-margin<deg>`` where they apply.

    Parameters
    ----------
    method : {"metric", "effort", "beam", "best"}
    cost : {"C0", "C1", "C2"}
        Default :data:`~attgym.constants.DEFAULT_COST`.
    eta : float, optional
        Part of the label only when it matters (not the references' ``REFERENCE_ETA``,
        and not None: each scenario's own).
    feasibility : {"continuous", "waypoints"}
        ``"waypoints"`` (the paper's rule) appends ``-waypoints``.
    beam_width : int, optional
        Part of the label when it is not the method's default width.
    objective : Objective, optional
        ``cost``, ``eta``, ``feasibility`` and the margin in one object (then leave those
        three at their defaults); a margin other than 0 appends ``-margin<deg>``.

    Returns
    -------
    str

    Raises
    ------
    ValueError
        For an unknown method, or an objective's invalid field
        (:class:`~attgym.model.objective.Objective`).
    TypeError
        With ``objective`` and a field that is not at its default.
    """
    objective = Objective.of(
        objective, cost=cost, eta=eta, feasibility=feasibility, defaults=REFERENCE_OBJECTIVE
    )
    cost = objective.cost
    if method != "metric":
        objective.trajectory_cost(f"{method} search")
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
        raise ValueError(f"method={method!r} is not one of {list(METHODS)}")
    if objective.eta is not None and objective.eta != REFERENCE_ETA:
        name += f"-eta{objective.eta:g}"
    if not objective.continuous:
        name += "-waypoints"
    if objective.margin_deg != DEFAULT_MARGIN_DEG:
        name += f"-margin{objective.margin_deg:g}"
    return name

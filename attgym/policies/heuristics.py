"""The built-in heuristics: greedy, rollout, rollout-feasible, random (no learning)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from attgym.constants import ENV_ID_V1
from attgym.policies.base import BoolArray, FloatArray, Policy, PolicyError


class _EpisodeGrid:
    """Per-episode lookups of the built-in heuristics (the environment's grid)."""

    def __init__(self, scenario: Any) -> None:
        from attgym.core.mrp import mrp_distance
        from attgym.model.problem import problem_graph

        self.scenario = scenario
        pg = problem_graph(scenario)
        grid, i_goal = pg.grid, pg.i_goal
        self.grid = grid
        self.d_goal: FloatArray = mrp_distance(grid.sigma, grid.sigma[i_goal])


class GreedyPolicy(Policy):
    """Step to the valid neighbour nearest to the goal by the docs/design.md §3 distance ``d``.

    Neighbours already visited in the episode are avoided while an unvisited valid one
    exists; ties go to the lower action index. Deterministic.
    """

    name = "greedy"

    def __init__(self) -> None:
        super().__init__()
        self._ep: _EpisodeGrid | None = None

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Set up the lookups of the episode's instance."""
        self._ep = _EpisodeGrid(env.scenario)

    def act(self, observation: NDArray[Any], action_mask: BoolArray, env: Any) -> int:
        """The valid action whose target is nearest to the goal (unvisited first)."""
        sc = env.scenario
        if self._ep is None or self._ep.scenario is not sc:
            self._ep = _EpisodeGrid(sc)
        ep = self._ep
        node = int(env.node)
        targets = ep.grid.slot_targets(node)
        mask = np.asarray(action_mask, dtype=bool) & (targets >= 0)
        valid = np.flatnonzero(mask)
        if valid.size == 0:
            raise PolicyError(f"greedy: no valid action at node {node}")
        visited = np.zeros(len(ep.grid), dtype=bool)
        visited[env.node_path] = True
        fresh = valid[~visited[targets[valid]]]
        pick = fresh if fresh.size else valid
        d = ep.d_goal[targets[pick]]
        return int(pick[int(np.argmin(d))])


class RolloutPolicy(Policy):
    """Take the action of least rollout cost: greedy on the ``rollout_features`` block.

    The environment's ``slot_rollout_rank`` (built with ``rollout_features=True`` and
    ``mask_visited=True``) rates each link by the cost of the trajectory that follows it
    and then the metric shortest path to the goal; this picks the least, ties to the
    lower action index. A one-step rollout of the metric planner without learning: the
    baseline that shows what a policy trained on that observation adds. Deterministic.
    """

    name = "rollout"

    def __init__(self) -> None:
        super().__init__()
        self.env_kwargs = {"rollout_features": True, "mask_visited": True}

    def check_env(self, env: Any) -> None:
        """Require ``rollout_features``."""
        if not getattr(env, "rollout_features", False):
            raise PolicyError("rollout: needs an environment with rollout_features=True")

    def act(self, observation: NDArray[Any], action_mask: BoolArray, env: Any) -> int:
        """The valid action with the lowest ``slot_rollout_rank``."""
        from attgym.envs.observation import observation_layout

        lay = observation_layout(env.max_cones, env.turn_features, True)
        mask = np.asarray(action_mask, dtype=bool)
        if not mask.any():
            raise PolicyError("rollout: the action mask allows no action")
        rank = np.where(mask, np.asarray(observation)[lay["slot_rollout_rank"]], np.inf)
        return int(np.argmin(rank))


class FeasibleRolloutPolicy(Policy):
    """Take the least-cost action whose rollout completion is certified feasible (v1).

    Greedy on ``attgym/ConstrainedSlew-v1``'s ``slot_rollout_feasible_best`` block (built
    with ``feasibility_features=True``, which needs ``rollout_features=True``; with
    ``mask_visited=True``): among the marked actions, the one of lowest
    ``slot_rollout_rank`` (ties to the lower action index); where no action is marked (no
    one-link completion is feasible), the :class:`RolloutPolicy` choice. The feasible
    counterpart of ``rollout``: the non-learned baseline of what a v1 policy trained on
    that observation adds. Deterministic.
    """

    name = "rollout-feasible"

    def __init__(self) -> None:
        super().__init__()
        self.env_id = ENV_ID_V1
        self.env_kwargs = {
            "rollout_features": True,
            "mask_visited": True,
            "feasibility_features": True,
        }
        self._layout: tuple[tuple[int, bool], slice, slice] | None = None

    def check_env(self, env: Any) -> None:
        """Require ``feasibility_features`` (``attgym/ConstrainedSlew-v1``)."""
        if not getattr(env, "feasibility_features", False):
            raise PolicyError(
                "rollout-feasible: needs attgym/ConstrainedSlew-v1 with "
                "feasibility_features=True (and rollout_features=True)"
            )

    def act(self, observation: NDArray[Any], action_mask: BoolArray, env: Any) -> int:
        """The marked valid action of lowest rollout rank (the rollout choice if none)."""
        key = (env.max_cones, env.turn_features)
        if self._layout is None or self._layout[0] != key:
            from attgym.envs.observation import observation_layout

            lay = observation_layout(env.max_cones, env.turn_features, True, True)
            self._layout = (key, lay["slot_rollout_feasible_best"], lay["slot_rollout_rank"])
        _, hint, rank_slice = self._layout
        mask = np.asarray(action_mask, dtype=bool)
        if not mask.any():
            raise PolicyError("rollout-feasible: the action mask allows no action")
        obs = np.asarray(observation)
        marked = mask & (obs[hint] > 0.5)
        pick = marked if marked.any() else mask
        rank = np.where(pick, obs[rank_slice], np.inf)
        return int(np.argmin(rank))


class RandomPolicy(Policy):
    """Uniform over the valid actions; seeded per episode by :meth:`reset`.

    Parameters
    ----------
    seed : int
        Seed used when :meth:`act` is called without a :meth:`reset`.
    """

    name = "random"
    deterministic = False

    def __init__(self, seed: int = 0) -> None:
        super().__init__()
        self._rng = np.random.default_rng(seed)

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Reseed (``seed`` None keeps the stream going)."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)

    def act(self, observation: NDArray[Any], action_mask: BoolArray, env: Any) -> int:
        """A uniformly drawn valid action."""
        valid = np.flatnonzero(np.asarray(action_mask, dtype=bool))
        if valid.size == 0:
            raise PolicyError("random: the action mask allows no action")
        return int(valid[int(self._rng.integers(valid.size))])

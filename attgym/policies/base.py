"""The policy interface: :class:`Policy`, planners (:class:`PlannerPolicy`), callables.

A policy maps ``(observation, action_mask, env)`` to an action; a planner solves a whole
instance at once (:meth:`PlannerPolicy.solve`) and follows its path in an environment.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


BoolArray = NDArray[np.bool_]


#: Environment arguments that shape the observation or the mask; a policy carries them
#: from training to evaluation (:attr:`Policy.env_kwargs`).
OBSERVATION_ENV_KWARGS = (
    "max_cones",
    "mask_visited",
    "turn_features",
    "rollout_features",
    "feasibility_features",
    "link_margin_features",
)


class PolicyError(ValueError):
    """A policy that cannot be loaded or cannot act in the given environment."""


class ExternalModelWarning(UserWarning):
    """A model file made outside attgym is being loaded."""


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else "(no message)"


class Policy:
    """Base class of evaluation policies.

    Subclasses implement :meth:`act`; :meth:`reset` is called by
    :func:`attgym.benchmark.runner.run_policy` after every ``env.reset`` with a
    per-instance seed. Calling the policy is :meth:`act`.

    Attributes
    ----------
    name : str
        Label of the solver in results and reports.
    env_kwargs : dict
        Environment arguments the policy needs (keys of :data:`OBSERVATION_ENV_KWARGS`);
        evaluation builds the environment with them.
    deterministic : bool
        Whether the policy's actions depend only on the episode (not on a seed).
    """

    name: str = "policy"
    env_kwargs: dict[str, Any]
    deterministic: bool = True

    def __init__(self) -> None:
        self.env_kwargs = {}

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Start an episode (called after ``env.reset``); default: nothing."""

    def act(self, observation: NDArray[Any], action_mask: BoolArray, env: Any) -> int:
        """Choose an action.

        Parameters
        ----------
        observation : ndarray, shape (obs_dim,)
            The environment's observation.
        action_mask : ndarray of bool, shape (52,)
            Valid actions (``info["action_mask"]``).
        env : ConstrainedSlewEnv
            The environment (the unwrapped one), for policies that read its state.

        Returns
        -------
        int
            An action in ``0..51``.
        """
        raise NotImplementedError

    def check_env(self, env: Any) -> None:
        """Raise :class:`PolicyError` if the policy cannot act in ``env``; default: accept."""

    def __call__(self, observation: NDArray[Any], action_mask: BoolArray, env: Any) -> int:
        """Same as :meth:`act`."""
        return self.act(observation, action_mask, env)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


@dataclass(frozen=True)
class PlannerSolution:
    """A planner's answer for one instance.

    Attributes
    ----------
    waypoints : ndarray, shape (k, 3)
        MRPs from the exact start to the exact goal attitude.
    node_path : ndarray of int64, shape (k,)
        Grid node indices (the environment's node numbering).
    search_time_s : float
        Time of the search itself, s (not the grid set-up, not the final evaluation).
    expansions : int or None
        Node expansions.
    """

    waypoints: FloatArray
    node_path: NDArray[np.int64]
    search_time_s: float
    expansions: int | None


class PlannerPolicy(Policy):
    """A policy that plans the whole path of an instance at once.

    :func:`attgym.benchmark.runner.run_policy` calls :meth:`solve` on each instance
    instead of stepping the environment. In an environment, :meth:`act` follows the
    planned path link by link (planning at the first step of each episode).
    """

    def __init__(self) -> None:
        super().__init__()
        self._path: NDArray[np.int64] | None = None
        self._for: Any = None

    def solve(self, scenario: Any) -> PlannerSolution:
        """Plan the instance; raise :class:`attgym.planning.PlanningError` on failure."""
        raise NotImplementedError

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Forget the path of the previous episode."""
        self._path = None
        self._for = None

    def act(self, observation: NDArray[Any], action_mask: BoolArray, env: Any) -> int:
        """The action that moves along the planned path from the current node."""
        from attgym.model.problem import problem_graph

        scenario = env.scenario
        path = env.node_path
        if self._path is None or self._for is not scenario or len(path) == 1:
            self._path = self.solve(scenario).node_path
            self._for = scenario
        plan_path = self._path
        k = len(path) - 1
        if k + 1 >= len(plan_path) or not np.array_equal(path, plan_path[: k + 1]):
            raise PolicyError(
                f"{self.name}: the episode left the planned path (visited {path.tolist()}, "
                f"planned {plan_path.tolist()}); call policy.reset(env) after env.reset()"
            )
        grid = problem_graph(scenario).grid
        targets = grid.slot_targets(int(plan_path[k]))
        mask = np.asarray(action_mask, dtype=bool)
        hits = np.flatnonzero((targets == int(plan_path[k + 1])) & mask)
        if hits.size == 0:
            raise PolicyError(
                f"{self.name}: no valid action links node {int(plan_path[k])} to the planned "
                f"next node {int(plan_path[k + 1])}"
            )
        return int(hits[0])


class CallablePolicy(Policy):
    """Wrap a function ``f(observation, action_mask, env) -> action``.

    Parameters
    ----------
    fn : callable
    name : str
    deterministic : bool
        Whether ``fn`` is deterministic (recorded; a seed is passed to ``fn.reset``
        when ``fn`` has one).
    """

    def __init__(self, fn: Callable[..., Any], name: str, deterministic: bool = True) -> None:
        super().__init__()
        if not callable(fn):
            raise PolicyError(f"{name}: {fn!r} is not callable")
        self.fn = fn
        self.name = name
        self.deterministic = deterministic

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Call ``fn.reset(env, seed)`` if the function has one."""
        r = getattr(self.fn, "reset", None)
        if callable(r):
            r(env, seed)

    def act(self, observation: NDArray[Any], action_mask: BoolArray, env: Any) -> int:
        """``fn(observation, action_mask, env)``, which must be one integer action."""
        a = self.fn(observation, action_mask, env)
        arr = np.asarray(a) if isinstance(a, np.ndarray | np.generic | int) else None
        if arr is None or arr.size != 1 or arr.dtype.kind not in "iu":
            raise PolicyError(
                f"{self.name}: returned {a!r}, not one integer action (Python or NumPy int)"
            )
        return int(arr.reshape(()))

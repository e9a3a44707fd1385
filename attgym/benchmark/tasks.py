"""Per-instance work of the suite runners: one policy episode, one A* plan, their warm-ups.

The local runners (:mod:`attgym.benchmark.runner`) and the Ray tasks
(:mod:`attgym.benchmark.distributed`) both call these, so a run gives the same results
instance for instance wherever it runs; neither imports the other for them.

A planner (:class:`~attgym.policies.PlannerPolicy`, A* included) solves the instance
at once (:func:`planner_result`); any other policy plays one episode of its environment
(:func:`attgym.rollout.play_episode`). Either way the final path is scored by the same
:func:`attgym.model.costs.evaluate_path`, so equal paths get bit-identical costs.
"""

from __future__ import annotations

import contextlib
import warnings
from collections import OrderedDict
from collections.abc import Mapping
from typing import Any

import numpy as np

from attgym.benchmark.results import InstanceResult
from attgym.constants import (
    DEFAULT_COST,
    DEFAULT_FEASIBILITY,
    ENV_ID_V1,
    ENV_ID_V2,
    REFERENCE_ETA,
)
from attgym.model.objective import Objective
from attgym.policies import AStarPolicy, PlannerPolicy, PolicyError
from attgym.policies.planner import REFERENCE_OBJECTIVE
from attgym.rollout import FirstValidAction, play_episode
from attgym.scenarios.suites import Suite, get_suite

__all__ = [
    "astar_task",
    "error_text",
    "instance_seed",
    "planner_result",
    "policy_env",
    "policy_env_class",
    "policy_episode",
    "run_objective",
    "warm_astar",
    "warm_policy_run",
]

#: What a policy may raise that is recorded as its failure on the instance: any error,
#: and ``SystemExit`` (a policy calling ``sys.exit`` must not end the tool silently).
#: ``KeyboardInterrupt`` still stops the run.
POLICY_FAILURES = (Exception, SystemExit)


def as_suite(suite: Suite | str) -> Suite:
    """``suite`` itself, or the suite of that name (:func:`get_suite`)."""
    if isinstance(suite, Suite):
        return suite
    if isinstance(suite, str):
        return get_suite(suite)
    raise TypeError(f"suite must be a Suite or a suite name, got {type(suite).__name__}")


def _margin(x: float) -> float | None:
    x = float(x)
    return x if np.isfinite(x) else None


def error_text(exc: BaseException) -> str:
    """The ``failure`` text of an exception: ``"error: <Type>: <message>"``."""
    msg = str(exc).strip().replace("\n", " ")
    return f"error: {type(exc).__name__}: {msg}" if msg else f"error: {type(exc).__name__}"


def run_objective(
    objective: Objective | None,
    cost: str = DEFAULT_COST,
    eta: float | None = REFERENCE_ETA,
    feasibility: str = DEFAULT_FEASIBILITY,
) -> Objective:
    """The objective of a run: ``objective``, or that of the run's keywords.

    :meth:`Objective.of` with the runners' defaults
    (:data:`~attgym.policies.planner.REFERENCE_OBJECTIVE`: ``eta`` is the stored
    references'); with ``objective``, the keywords must be left at them.
    """
    return Objective.of(
        objective, cost=cost, eta=eta, feasibility=feasibility, defaults=REFERENCE_OBJECTIVE
    )


def instance_seed(seed: int, index: int) -> int:
    """Seed of instance ``index`` in a run with ``seed`` (independent of the order run).

    Parameters
    ----------
    seed : int
    index : int

    Returns
    -------
    int
        A 32-bit seed from ``numpy.random.SeedSequence([seed, index])``.
    """
    return int(np.random.SeedSequence([int(seed), int(index)]).generate_state(1)[0])


#: Paths scored recently, by scenario hash, eta and the waypoints' bytes: the solvers of
#: one instance often return the same path (the shipped policy and its expert, A* for
#: two costs), and :func:`attgym.evaluate_path` of it is most of a fast solver's work.
_SCORES: OrderedDict[tuple[str, float | None, bytes], tuple[dict[str, float], float | None]] = (
    OrderedDict()
)
_SCORES_SIZE = 64


def _evaluation(
    scenario: Any, eta: float | None, waypoints: np.ndarray
) -> tuple[dict[str, float], float | None]:
    """Costs and margin of a path (:func:`attgym.evaluate_path`), kept for a repeat."""
    from attgym.model.costs import evaluate_path

    key = (scenario.hash, eta, waypoints.shape[0].to_bytes(4, "little") + waypoints.tobytes())
    hit = _SCORES.get(key)
    if hit is not None:
        _SCORES.move_to_end(key)
        return hit
    ev = evaluate_path(scenario if eta is None else scenario.replace(eta=eta), waypoints)
    out = ({k: float(v) for k, v in ev.costs.items()}, _margin(ev.min_margin_deg))
    _SCORES[key] = out
    while len(_SCORES) > _SCORES_SIZE:
        _SCORES.popitem(last=False)
    return out


def _scored(
    base: Mapping[str, Any],
    scenario: Any,
    eta: float | None,
    waypoints: Any,
    wall: float,
    steps: int,
    expansions: int | None,
    store_waypoints: bool,
    timed_failure: bool,
) -> InstanceResult:
    """The result of a path that reached the goal: its costs and margin, or the error."""
    try:
        costs, margin = _evaluation(scenario, eta, np.asarray(waypoints, dtype=np.float64))
    except Exception as exc:
        timing: dict[str, Any] = {"wall_time_s": wall, "steps": steps} if timed_failure else {}
        return InstanceResult(
            **base,
            success=False,
            **timing,
            failure=f"error: evaluating the path: {error_text(exc)[7:]}",
        )
    return InstanceResult(
        **base,
        success=True,
        costs=dict(costs),
        wall_time_s=wall,
        min_margin_deg=margin,
        steps=steps,
        expansions=expansions,
        waypoints=np.asarray(waypoints).tolist() if store_waypoints else None,
    )


def planner_result(
    pol: PlannerPolicy,
    scenario: Any,
    base: Mapping[str, Any],
    eta: float | None,
    store_waypoints: bool,
    timed_failure: bool = True,
) -> InstanceResult:
    """Solve one instance with a planner and score its path (wall time: the search).

    ``eta``: C2's efficiency of the recorded costs (the run objective's; None: the
    scenario's).
    """
    try:
        sol = pol.solve(scenario)
    except POLICY_FAILURES as exc:
        return InstanceResult(**base, success=False, failure=error_text(exc))
    waypoints = np.asarray(sol.waypoints)
    return _scored(
        base,
        scenario,
        eta,
        waypoints,
        float(sol.search_time_s),
        len(waypoints) - 1,
        sol.expansions,
        store_waypoints,
        timed_failure,
    )


def policy_episode(
    pol: Any,
    env: Any,
    suite: Suite,
    i: int,
    seed: int,
    objective: Objective,
    store_waypoints: bool,
) -> InstanceResult:
    """Run ``pol`` on instance ``i`` of ``suite`` and score the path (never raises).

    ``env.reset(seed=instance_seed(seed, i), options={"index": i})``, then
    :func:`~attgym.rollout.play_episode`; the wall time is ``policy.reset`` plus every
    ``act`` + ``step`` (not ``env.reset``). A :class:`~attgym.policies.PlannerPolicy`
    plans instead (:func:`planner_result`). The recorded C2 is at the run
    ``objective``'s ``eta``.
    """
    eta = objective.eta
    h = suite.hash_of(i)
    base = {"suite": suite.name, "index": i, "instance_hash": h, "solver": pol.name}
    s = instance_seed(seed, i)
    sc = suite[i]
    if isinstance(pol, PlannerPolicy):
        return planner_result(pol, sc, base, eta, store_waypoints)
    try:
        ep = play_episode(pol, env, seed=s, options={"index": i}, catch=POLICY_FAILURES)
    except Exception as exc:  # env.reset failed
        return InstanceResult(**base, success=False, failure=error_text(exc))
    failure: str | None = None
    success = False
    if ep.error is not None:  # the policy's failure, recorded on the instance
        failure = error_text(ep.error)
    elif ep.done:
        # reached the goal (v1's is_success also needs feasibility; scores judge
        # feasibility from the recorded margin, docs/design.md 8.4)
        info = ep.info
        success = bool(ep.terminated and info.get("reached_goal", info.get("is_success", False)))
        if not success:
            failure = "dead_end" if ep.dead_end else "truncated"
    steps = len(env.node_path) - 1
    if not success:
        return InstanceResult(
            **base,
            success=False,
            wall_time_s=ep.wall_time_s,
            steps=steps,
            failure=failure or "truncated",
        )
    return _scored(base, sc, eta, env.waypoints, ep.wall_time_s, steps, None, store_waypoints, True)


def warm_policy_run(pol: Any, env: Any, suite: Suite, i: int) -> None:
    """Load the compiled kernels before timing (nothing is recorded).

    A planner solves instance ``i`` once; an environment policy's environment takes a
    few untimed steps (first valid action). The policy itself is not called for
    environment policies (it may keep state).
    """
    with contextlib.suppress(Exception), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if isinstance(pol, PlannerPolicy):
            pol.solve(suite[i])
            return
        play_episode(FirstValidAction(), env, options={"index": i}, max_steps=3)


def policy_env_class(pol: Any) -> type[Any]:
    """The environment class of a policy: that of the version it was trained in.

    A policy whose ``env_id`` is ``attgym/ConstrainedSlew-v1`` or ``-v2`` (an ``.npz``
    trained there, whose observation may hold v1's optional blocks) runs in
    :class:`~attgym.envs.constrained_slew_v1.ConstrainedSlewEnvV1` or
    :class:`~attgym.envs.constrained_slew_v2.ConstrainedSlewEnvV2`; every other policy in
    v0's :class:`~attgym.envs.constrained_slew.ConstrainedSlewEnv` (the episodes, and
    hence the paths, are the same; scores judge feasibility from the path).
    """
    from attgym.envs.constrained_slew import ConstrainedSlewEnv
    from attgym.envs.constrained_slew_v1 import ConstrainedSlewEnvV1
    from attgym.envs.constrained_slew_v2 import ConstrainedSlewEnvV2

    classes: dict[str, type[ConstrainedSlewEnv]] = {
        ENV_ID_V1: ConstrainedSlewEnvV1,
        ENV_ID_V2: ConstrainedSlewEnvV2,
    }
    return classes.get(str(getattr(pol, "env_id", "")), ConstrainedSlewEnv)


def policy_env(
    pol: Any,
    suite: Suite | str,
    *,
    cost: str = DEFAULT_COST,
    eta: float | None = REFERENCE_ETA,
    env_kwargs: Mapping[str, Any] | None = None,
    objective: Objective | None = None,
) -> Any:
    """The environment a policy runs in, checked against the policy.

    Parameters
    ----------
    pol : Policy
    suite : Suite or str
    cost, eta, env_kwargs, objective
        As in :func:`attgym.benchmark.runner.run_policy` (the environment's reward
        cost and ``eta``: its objective); ``env_kwargs`` override the policy's
        :attr:`~attgym.policies.Policy.env_kwargs`.

    Returns
    -------
    ConstrainedSlewEnv

    Raises
    ------
    PolicyError
        If the policy's environment arguments are not valid (e.g. ``max_cones`` out of
        range in an ``.npz``'s ``env_kwargs_json``), or the policy does not fit the
        environment's spaces.
    """
    obj = run_objective(objective, cost, eta)
    kw = {**pol.env_kwargs, **dict(env_kwargs or {})}
    try:
        env = policy_env_class(pol)(suite=as_suite(suite), cost=obj.cost, eta=obj.eta, **kw)
    except (TypeError, ValueError) as exc:
        raise PolicyError(
            f"{pol.name}: cannot build its environment with the arguments {kw}: {exc}"
        ) from None
    pol.check_env(env)
    return env


def astar_task(
    suite: Suite, index: int, method: str, objective: Objective, solver: str
) -> dict[str, Any]:
    """Plan one instance (a worker task; deterministic). Failures become results.

    The same :func:`planner_result` as a policy run's A* (:class:`AStarPolicy` with
    ``objective``), under the stored solver name ``solver``; the recorded C2 is at the
    objective's ``eta``.
    """
    base: dict[str, Any] = {"suite": suite.name, "index": index, "solver": solver}
    try:
        sc = suite[index]
        base["instance_hash"] = suite.hash_of(index)
    except Exception as exc:
        return InstanceResult(
            **base, instance_hash="unavailable", success=False, failure=error_text(exc)
        ).to_dict()
    try:
        pol = AStarPolicy(method, objective=objective)
    except Exception as exc:
        return InstanceResult(**base, success=False, failure=error_text(exc)).to_dict()
    return planner_result(pol, sc, base, objective.eta, True, timed_failure=False).to_dict()


def warm_astar(suite: Suite, method: str, objective: Objective) -> None:
    """Plan instance 0 once, untimed, so compiled kernels are loaded before timing.

    The first call of the compiled hot path in a process loads (or compiles) it, which
    would otherwise be charged to the first instance's search time. Errors are ignored
    here (the timed task reports them).
    """
    with contextlib.suppress(Exception), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        AStarPolicy(method, objective=objective).solve(suite[0])

"""Run policies over a suite, timed side by side (docs/design.md §8).

* :func:`run_side_by_side` - several solvers on every instance of a suite, back to back
  in one process per instance (ABBA order), so their per-instance times may be divided;
  one :class:`~attgym.benchmark.results.RunResult` per solver.
* :func:`run_policy` - one :class:`attgym.policies.Policy` on every instance of a suite,
  stepping ``attgym/ConstrainedSlew-v0`` (or, for planner policies, planning directly);
  one :class:`~attgym.benchmark.results.InstanceResult` per instance.

The A* references (:func:`~attgym.benchmark.references.run_astar`, the stored
references and their resumable partial files) are in :mod:`attgym.benchmark.references`.

What is timed
-------------
``wall_time_s`` is the solver's planning time on the instance. For a policy: every
``policy.act`` call plus every ``env.step`` (which fits the intermediate trajectory
and evaluates its cost), plus ``policy.reset``; not ``env.reset`` (the instance set-up,
cached per instance). For A*: the search (``Plan.timings["search_s"]``, including the
trajectory evaluations of effort A*); not the grid set-up and not the final
evaluation. Neither includes the final :func:`attgym.evaluate_path` that scores the
path, so the two are timed alike.

Costs
-----
All three costs of each final path are :func:`attgym.evaluate_path` of the path (C2 at
``eta``; the stored references use ``eta = 0``), for policies and A* alike: equal paths
give equal costs, bit for bit.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import time
import warnings
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import TYPE_CHECKING, Any

from attgym.benchmark.pools import detach_worker, stop_pool
from attgym.benchmark.results import InstanceResult, RunResult
from attgym.benchmark.tasks import (
    as_suite,
    instance_seed,
    policy_env,
    policy_episode,
    run_objective,
    warm_policy_run,
)
from attgym.constants import DEFAULT_COST, ENV_ID, REFERENCE_ETA
from attgym.io import ctrl_c_deferred, ctrl_c_guard
from attgym.model.limits import is_integer
from attgym.model.objective import Objective
from attgym.scenarios.suites import Suite

if TYPE_CHECKING:
    from attgym.benchmark.distributed import RayOptions

__all__ = [
    "ENV_ID",
    "REFERENCE_ETA",
    "instance_seed",
    "policy_env",
    "run_policy",
    "run_side_by_side",
]


def _as_policy(policy: Any, seed: int) -> Any:
    from attgym.policies import CallablePolicy, Policy, load_policy

    if isinstance(policy, Policy):
        return policy
    if isinstance(policy, str):
        return load_policy(policy, seed=seed)
    if callable(policy):
        return CallablePolicy(policy, name=getattr(policy, "__name__", "callable"))
    raise TypeError(f"policy must be a Policy, a spec string or a callable, got {policy!r}")


#: Instances per task of a :func:`run_side_by_side` worker.
_SIDE_CHUNK = 10

#: A side-by-side worker's policies, environments and suite (set by its initializer).
_SIDE: dict[str, Any] = {}


def _side_by_side_instance(
    pols: Sequence[Any],
    envs: Sequence[Any],
    s: Suite,
    n: int,
    i: int,
    seed: int,
    objective: Objective,
    store_waypoints: bool,
) -> list[InstanceResult]:
    """Every solver on instance ``i``, at position ``n`` of the run (ABBA order).

    Forward on even positions, backward on odd ones.
    """
    out: list[InstanceResult | None] = [None] * len(pols)
    order = range(len(pols)) if n % 2 == 0 else range(len(pols) - 1, -1, -1)
    for k in order:
        out[k] = policy_episode(pols[k], envs[k], s, i, seed, objective, store_waypoints)
    return [r for r in out if r is not None]


def _init_side_worker(
    pols: Sequence[Any],
    s: Suite,
    objective: Objective,
    env_kwargs: Mapping[str, Any] | None,
    first: int,
) -> None:
    """Pool initializer of :func:`run_side_by_side`: the environments, warmed."""
    detach_worker()
    envs = [policy_env(p, s, env_kwargs=env_kwargs, objective=objective) for p in pols]
    for pol, env in zip(pols, envs, strict=True):
        warm_policy_run(pol, env, s, first)
    _SIDE.update(pols=pols, envs=envs, suite=s)


def _side_chunk(
    positions: Sequence[tuple[int, int]], seed: int, objective: Objective, store_waypoints: bool
) -> dict[int, list[InstanceResult]]:
    """One pool task: the instances at these ``(position, index)`` pairs."""
    pols, envs, s = _SIDE["pols"], _SIDE["envs"], _SIDE["suite"]
    return {
        n: _side_by_side_instance(pols, envs, s, n, i, seed, objective, store_waypoints)
        for n, i in positions
    }


class _Progress:
    """A tqdm bar (``mode`` True), a line per tenth of the run on stdout ("lines"), or none."""

    def __init__(self, total: int, desc: str, mode: bool | str) -> None:
        self.total, self.desc, self.done = total, desc, 0
        self.lines = mode == "lines"
        self.bar: Any = None
        if mode is True:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total, desc=desc, unit="inst")
        self.t0 = time.perf_counter()
        self.next = max(1, total // 10)

    def __enter__(self) -> _Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.close()

    def update(self, k: int) -> None:
        self.done += k
        if self.bar is not None:
            self.bar.update(k)
        if self.lines and (self.done >= self.next or self.done == self.total):
            el = time.perf_counter() - self.t0
            left = el / self.done * (self.total - self.done)
            print(
                f"{self.desc}: {self.done}/{self.total} instances, {el:.0f} s elapsed, "
                f"about {left:.0f} s left",
                flush=True,
            )
            while self.next <= self.done:
                self.next += max(1, self.total // 10)


def run_side_by_side(
    policies: Sequence[Any],
    suite: Suite | str,
    *,
    cost: str = DEFAULT_COST,
    seed: int = 0,
    progress: bool | str = True,
    eta: float | None = REFERENCE_ETA,
    env_kwargs: Mapping[str, Any] | None = None,
    store_waypoints: bool = True,
    indices: Iterable[int] | None = None,
    workers: int = 1,
    objective: Objective | None = None,
) -> list[RunResult]:
    """Run several solvers on every instance of a suite, timed side by side.

    The timing protocol (:data:`~attgym.benchmark.results.TIMING_PROTOCOL`,
    docs/design.md §8): one machine, instance by instance; on each instance every
    solver runs once, back to back in one process, in the given order on even positions
    and in the reverse order on odd ones (ABBA), so that a drift of the machine's load
    favours none. The runs share one :attr:`~attgym.benchmark.results.RunResult.timing`
    session, so their per-instance times may be divided into speed-ups; a run from
    another session (a stored reference) never is.

    Each instance ``i`` is one episode per solver: ``env.reset(seed=instance_seed(seed,
    i), options={"index": i})``, ``policy.reset(env, instance_seed(seed, i))``, then
    ``policy.act`` and ``env.step`` until the episode terminates or is truncated. A
    :class:`~attgym.policies.PlannerPolicy` (A*) plans the instance instead
    (:meth:`~attgym.policies.PlannerPolicy.solve`).

    Parameters
    ----------
    policies : sequence of Policy, str or callable
        :class:`~attgym.policies.Policy` objects, :func:`~attgym.policies.load_policy`
        specs (e.g. ``"greedy"``, ``"astar-effort-C1"``), or functions
        ``f(observation, action_mask, env) -> action``; distinct names.
    suite : Suite or str
    cost : {"C1", "C2", "C0", "metric"}
        The environment's reward cost (what the policies see in their observation); all
        three costs of each final path are recorded either way. Default
        :data:`~attgym.constants.DEFAULT_COST`.
    seed : int
        Run seed; instance ``i`` gets :func:`instance_seed` ``(seed, i)``.
    eta : float or None
        C2's regeneration efficiency for the environment and the recorded C2 (default
        :data:`REFERENCE_ETA`, 0, that of the stored references); None: each scenario's
        own.
    env_kwargs : mapping, optional
        Further environment arguments (override each policy's
        :attr:`~attgym.policies.Policy.env_kwargs`).
    store_waypoints : bool
        Record each solved path's waypoints (for the report's example figures).
    indices : iterable of int, optional
        Run only these instances (default all).
    workers : int
        Processes sharing the instances (default 1). Each instance's solvers still run
        back to back in one process, in the order its position in the run gives (ABBA),
        so every per-instance ratio of times compares two timings from one process; the
        results are the same, instance for instance, for any number of workers.
    progress : bool or "lines"
        ``True``: a tqdm bar on stderr; ``"lines"``: a line on stdout at every tenth
        of the run (for logs); ``False``: nothing.
    objective : Objective, optional
        ``cost`` and ``eta`` in one :class:`~attgym.model.objective.Objective` (then
        leave those at their defaults).

    Returns
    -------
    list of RunResult
        One per policy, in order: solver ``policy.name``; ``seed`` recorded for
        non-deterministic policies; the shared ``timing`` session. Failures are results
        with ``success=False`` and a ``failure`` reason: ``"truncated"`` (step limit),
        ``"dead_end"`` (truncated after a dead end) or ``"error: <exception>"`` (the
        policy raised, e.g. a masked action).

    Raises
    ------
    PolicyError
        If a policy's environment arguments are invalid or it does not fit the
        environment's spaces (:func:`policy_env`).
    ValueError
        Without policies, or with two of the same name.
    """
    import uuid

    from attgym.benchmark.results import TIMING_PROTOCOL

    pols = [_as_policy(p, seed) for p in policies]
    if not pols:
        raise ValueError("run_side_by_side needs at least one policy")
    names = [p.name for p in pols]
    if len(set(names)) != len(names):
        raise ValueError(f"the policies' names must be distinct, got {names}")
    s = as_suite(suite)
    obj = run_objective(objective, cost, eta)
    envs = []
    for pol in pols:
        env = policy_env(pol, s, env_kwargs=env_kwargs, objective=obj)
        training_cost = getattr(pol, "training_env_kwargs", {}).get("cost")
        if training_cost is not None and training_cost != obj.cost:
            warnings.warn(
                f"{pol.name} was trained with cost={training_cost!r} and is run with "
                f"cost={obj.cost!r}; its observation's cost_to_date field follows the run's cost",
                stacklevel=2,
            )
        envs.append(env)
    idx = list(range(len(s))) if indices is None else [s.check_index(i) for i in indices]
    if not is_integer(workers, numpy=False) or workers < 1:
        raise ValueError(f"workers={workers!r} must be a positive integer (processes)")
    n_workers = max(1, min(workers, len(idx) // _SIDE_CHUNK))
    desc = f"{s.id}, " + (names[0] if len(names) == 1 else f"{len(names)} solvers")
    bar = _Progress(len(idx), desc, progress)
    rows: dict[int, list[InstanceResult]] = {}
    positions = list(enumerate(idx))
    if n_workers == 1:
        if idx:
            for pol, env in zip(pols, envs, strict=True):
                warm_policy_run(pol, env, s, idx[0])
        with bar, ctrl_c_guard():  # numba would lose a Ctrl-C
            for n, i in positions:
                rows[n] = _side_by_side_instance(pols, envs, s, n, i, seed, obj, store_waypoints)
                bar.update(1)
    else:
        ctx = multiprocessing.get_context("spawn")  # numba's and torch's threads: no fork
        ex = ProcessPoolExecutor(
            max_workers=n_workers,
            mp_context=ctx,
            initializer=_init_side_worker,
            initargs=(pols, s, obj, env_kwargs, idx[0]),
        )
        try:
            chunks = [positions[a : a + _SIDE_CHUNK] for a in range(0, len(idx), _SIDE_CHUNK)]
            futs = {ex.submit(_side_chunk, c, seed, obj, store_waypoints) for c in chunks}
            with bar:
                while futs:
                    with ctrl_c_deferred():  # a Ctrl-C in wait() can leave its locks held
                        fin, futs = wait(futs, timeout=0.1, return_when=FIRST_COMPLETED)
                    for fut in fin:
                        got = fut.result()
                        rows.update(got)
                        bar.update(len(got))
        except BaseException:
            stop_pool(ex)
            raise
        ex.shutdown(wait=True)
    results = [[rows[n][k] for n in range(len(idx))] for k in range(len(pols))]
    timing = {"session": uuid.uuid4().hex, "protocol": TIMING_PROTOCOL, "solvers": names}
    return [
        RunResult.new(
            pol.name,
            s.name,
            s.version,
            res,
            env_id=ENV_ID,
            seed=None if pol.deterministic else int(seed),
            timing=timing,
        )
        for pol, res in zip(pols, results, strict=True)
    ]


def run_policy(
    policy: Any,
    suite: Suite | str,
    *,
    cost: str = DEFAULT_COST,
    seed: int = 0,
    progress: bool = True,
    eta: float | None = REFERENCE_ETA,
    env_kwargs: Mapping[str, Any] | None = None,
    store_waypoints: bool = True,
    indices: Iterable[int] | None = None,
    ray: RayOptions | None = None,
    objective: Objective | None = None,
) -> RunResult:
    """Run one policy on every instance of a suite (:func:`run_side_by_side` of one).

    Parameters and failures as in :func:`run_side_by_side`; ``policy`` is one
    :class:`~attgym.policies.Policy`, spec string or callable.

    ray : RayOptions, optional
        Run the episodes as Ray tasks (:mod:`attgym.benchmark.distributed`): the same
        results, instance for instance; their times come from many workers, so the
        run has no timing session (no speed-up is ever computed from it).

    Returns
    -------
    RunResult
        Its times form a timing session of their own: to compare them with A*'s, run
        both with :func:`run_side_by_side`.

    Raises
    ------
    PolicyError
        If the policy does not fit the environment's spaces.
    """
    obj = run_objective(objective, cost, eta)
    if ray is None:
        return run_side_by_side(
            [policy],
            suite,
            seed=seed,
            progress=progress,
            env_kwargs=env_kwargs,
            store_waypoints=store_waypoints,
            indices=indices,
            objective=obj,
        )[0]
    from attgym.benchmark.distributed import run_policy_tasks

    pol = _as_policy(policy, seed)
    s = as_suite(suite)
    policy_env(pol, s, env_kwargs=env_kwargs, objective=obj)  # checks the policy
    kw = {**pol.env_kwargs, **dict(env_kwargs or {})}
    idx = list(range(len(s))) if indices is None else [s.check_index(i) for i in indices]
    from tqdm.auto import tqdm

    results = []
    with tqdm(total=len(idx), desc=pol.name, unit="inst", disable=not progress) as bar:
        args = (pol, s, idx, obj, seed, kw, store_waypoints)
        with contextlib.closing(run_policy_tasks(ray, *args)) as remote:
            for r in remote:
                results.append(r)
                bar.update(1)
    return RunResult.new(
        pol.name,
        s.name,
        s.version,
        results,
        env_id=ENV_ID,
        seed=None if pol.deterministic else int(seed),
    )

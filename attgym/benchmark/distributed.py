"""The suite runners on a Ray cluster: A* references and policy scoring.

:func:`attgym.benchmark.references.run_astar` and :func:`attgym.benchmark.runner.run_policy`
take ``ray=RayOptions(...)``; the instances then run as Ray tasks instead of in local
processes, and everything else stays in the driver and is unchanged: the same progress
bar, the same resumable partial file (written by the driver only, one fsynced line per
finished instance), the same :class:`~attgym.benchmark.results.RunResult`. Each task
plans a batch of instances with the same per-instance function as the local runner
(``_astar_task``, ``_episode``), so the results are the local run's, instance for
instance (all fields but the measured ``wall_time_s``).

Ray is imported lazily: attgym works without the ``ray`` extra, and asking for Ray
without it raises :class:`RayUnavailableError` (``pip install 'attgym[ray]'``).

Failures
--------
* A worker that dies (killed, out of memory, node lost) has its task retried by Ray,
  at most :attr:`RayOptions.max_retries` times.
* A batch whose task raises, or whose retries are spent, is split: each of its
  instances is run again alone, so one bad instance never takes its batch-mates with it.
  A single-instance task that fails is recorded as that instance's failure, with the
  error's text (``"error: <Type>: <message>"``), as the local runner records a planner
  that raises.
* An address that cannot be reached raises :class:`RayConnectError` naming it, after at
  most :attr:`RayOptions.connect_timeout_s` (a TCP probe of the address before
  ``ray.init``, whose own retries last minutes).
* The driver interrupted (Ctrl-C, kill): the results already written stay in the partial
  file, its tasks in flight are cancelled, and a rerun computes only the missing ones.

Sessions
--------
:func:`ensure_connected` joins or starts Ray once (a command calls it first), and
:func:`connected` is its re-entrant context manager; the runners reuse a running
session. A local Ray started here (``address=None``) has ``num_cpus`` CPUs (default:
all) and listens on the loopback interface only.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import socket
import sys
from collections.abc import Callable, Generator, Iterable, Iterator, Mapping
from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING, Any

from attgym.model.limits import is_integer

if TYPE_CHECKING:
    from attgym.benchmark.results import InstanceResult
    from attgym.model.objective import Objective
    from attgym.scenarios.suites import Suite

__all__ = [
    "RAY_INSTALL_HINT",
    "RayConnectError",
    "RayOptions",
    "RayUnavailableError",
    "add_ray_arguments",
    "batch_size_for",
    "connected",
    "ensure_connected",
    "import_ray",
    "options_from_args",
    "run_astar_tasks",
    "run_batches",
    "run_policy_tasks",
]

#: What to install for the Ray features.
RAY_INSTALL_HINT = "pip install 'attgym[ray]'"

#: Default upper bound on the instances of one task (a lost task loses at most this).
MAX_BATCH = 8

#: Tasks per cluster CPU aimed at by the default batch size (load balance at the tail).
TASKS_PER_CPU = 32


class RayUnavailableError(ImportError):
    """Ray was asked for but is not installed."""


class RayConnectError(ConnectionError):
    """The Ray address cannot be reached."""


@dataclass(frozen=True)
class RayOptions:
    """Where and how to run tasks on Ray.

    Attributes
    ----------
    address : str or None
        ``None``: start a local Ray for this command (loopback only); ``"auto"``: join
        the cluster running on this machine (``ray start --head``, or ``RAY_ADDRESS``);
        ``"host:port"``: join that cluster's head (its GCS port, 6379 by default).
    num_cpus : int or None
        CPUs of a local Ray started here (default: all of the machine's); ignored when
        joining a cluster (its nodes declare their own).
    batch_size : int or None
        Instances per task; default :func:`batch_size_for` (about
        :data:`TASKS_PER_CPU` tasks per cluster CPU, at most :data:`MAX_BATCH`).
    max_retries : int
        Retries of a task whose worker died (Ray's ``max_retries``), >= 0.
    connect_timeout_s : float
        Bound on the reachability probe of ``address``, s.
    log_to_driver : bool
        Forward the workers' stdout and stderr to this process.
    """

    address: str | None = None
    num_cpus: int | None = None
    batch_size: int | None = None
    max_retries: int = 3
    connect_timeout_s: float = 10.0
    log_to_driver: bool = False

    def __post_init__(self) -> None:
        for name in ("num_cpus", "batch_size"):
            v = getattr(self, name)
            if v is not None and (not is_integer(v, numpy=False) or v < 1):
                raise ValueError(f"RayOptions.{name}={v!r} must be a positive integer or None")
        if not is_integer(self.max_retries, numpy=False):
            raise TypeError(f"RayOptions.max_retries={self.max_retries!r} must be an int")
        if self.max_retries < 0:
            raise ValueError(f"RayOptions.max_retries={self.max_retries} must be >= 0")
        if not (self.connect_timeout_s > 0 and math.isfinite(self.connect_timeout_s)):
            raise ValueError(
                f"RayOptions.connect_timeout_s={self.connect_timeout_s!r} must be finite and > 0"
            )
        if self.address is not None and (not isinstance(self.address, str) or not self.address):
            raise ValueError(f"RayOptions.address={self.address!r} must be a non-empty string")


# --------------------------------------------------------------------------- session


def import_ray() -> ModuleType:
    """The ``ray`` module, or :class:`RayUnavailableError` saying what to install."""
    try:
        import ray
    except ImportError as exc:
        raise RayUnavailableError(
            f"Ray is not installed ({exc}); install the extra: {RAY_INSTALL_HINT}"
        ) from None
    return ray


def _host_port(address: str) -> tuple[str, int] | None:
    text = address.split("://", 1)[1] if "://" in address else address
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit():
        return None
    return host.strip("[]") or "127.0.0.1", int(port)


def _resolve(ray: ModuleType, address: str) -> str:
    """``host:port`` that ``ray.init(address=address)`` would connect to."""
    if address != "auto":
        return address
    try:
        from ray._private.services import canonicalize_bootstrap_address
    except ImportError:  # a Ray without this helper: let ray.init look for it
        return address
    try:
        found = canonicalize_bootstrap_address("auto")
    except ConnectionError as exc:
        raise RayConnectError(
            f"--ray auto: no running Ray cluster found on this machine ({exc}); start one "
            "with `ray start --head`, or give the head's address (--ray HOST:6379)"
        ) from None
    return found or address


def _probe(address: str, shown: str, timeout_s: float) -> None:
    hp = _host_port(address)
    if hp is None:
        if address != "auto":
            raise RayConnectError(
                f"Ray address {shown!r} is not HOST:PORT, 'auto' or ray://HOST:PORT"
            )
        return
    try:
        with socket.create_connection(hp, timeout=timeout_s):
            pass
    except OSError as exc:
        via = "" if address == shown else f" (resolved to {address})"
        raise RayConnectError(
            f"cannot reach the Ray cluster at {shown!r}{via} within {timeout_s:g} s: {exc}; "
            "is `ray start --head` running there and the port open?"
        ) from None


def _connect(options: RayOptions) -> tuple[ModuleType, bool]:
    if options.address is None and "ray" not in sys.modules:
        # Ray's documented switch for single-machine use: every server of the local
        # instance then listens on the loopback interface only.
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    ray = import_ray()
    if ray.is_initialized():
        return ray, False
    kwargs: dict[str, Any] = {"log_to_driver": options.log_to_driver}
    if options.address is None:
        kwargs.update(num_cpus=options.num_cpus, include_dashboard=False)
    else:
        _probe(_resolve(ray, options.address), options.address, options.connect_timeout_s)
        kwargs["address"] = options.address
    try:
        ray.init(**kwargs)
    except ConnectionError as exc:
        raise RayConnectError(
            f"cannot join the Ray cluster at {options.address!r}: {exc}"
        ) from None
    return ray, True


def ensure_connected(options: RayOptions) -> ModuleType:
    """Join or start Ray unless it is running in this process; returns ``ray``.

    A session started here lasts until :func:`ray.shutdown` or the end of the process
    (Ray shuts it down at exit): a command calls this once, and every runner after it
    reuses the session.

    Parameters
    ----------
    options : RayOptions

    Returns
    -------
    module
        The ``ray`` module, initialised.

    Raises
    ------
    RayUnavailableError
        If Ray is not installed.
    RayConnectError
        If ``options.address`` cannot be reached.
    """
    return _connect(options)[0]


@contextlib.contextmanager
def connected(options: RayOptions) -> Iterator[ModuleType]:
    """:func:`ensure_connected` for the duration of the block; yields ``ray``.

    A session started here is shut down at the end of the block; one that was running
    already (an outer :func:`connected`, :func:`ensure_connected`, or the caller's own
    ``ray.init``) is used as it is and left running. Parameters and errors as
    :func:`ensure_connected`.
    """
    ray, started = _connect(options)
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()


def _cluster_cpus(ray: ModuleType) -> int:
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def batch_size_for(n_tasks: int, n_cpus: int, requested: int | None = None) -> int:
    """Instances per task: ``requested``, or about :data:`TASKS_PER_CPU` tasks per CPU.

    Parameters
    ----------
    n_tasks : int
        Instances to run.
    n_cpus : int
        CPUs of the cluster.
    requested : int, optional
        An explicit size (returned as it is).

    Returns
    -------
    int
        ``ceil(n_tasks / (TASKS_PER_CPU * n_cpus))`` clipped to ``[1, MAX_BATCH]``.
    """
    if requested is not None:
        return int(requested)
    return max(1, min(MAX_BATCH, math.ceil(n_tasks / (TASKS_PER_CPU * max(1, n_cpus)))))


# --------------------------------------------------------------------------- task loop


def _cause_text(exc: BaseException) -> str:
    from attgym.benchmark.tasks import error_text

    cause = getattr(exc, "cause", None)  # RayTaskError: the exception the task raised
    return error_text(cause if isinstance(cause, BaseException) else exc)


def run_batches(
    options: RayOptions,
    fn: Callable[..., list[Any]],
    indices: Iterable[int],
    args: tuple[Any, ...],
    failed: Callable[[int, str], Any],
) -> Generator[Any, None, None]:
    """Run ``fn(batch, *args)`` as Ray tasks over batches of ``indices``; yield each item.

    ``fn`` returns one item per index of its batch. Items are yielded as their task
    finishes (completion order); at most ``2 * cluster CPUs`` tasks are in flight. A
    failed batch is re-run one instance per task; a failed single instance yields
    ``failed(index, error_text)``. Closing the generator cancels the tasks in flight.

    Parameters
    ----------
    options : RayOptions
    fn : callable
        ``fn(batch: list[int], *args) -> list`` (a module-level function: Ray pickles it).
    indices : iterable of int
    args : tuple
        Further arguments; each is put in the object store once.
    failed : callable
        ``failed(index, text) -> item`` for an instance whose task failed.

    Yields
    ------
    item
        ``len(indices)`` items in all.
    """
    todo = list(indices)
    if not todo:
        return
    with connected(options) as ray:
        cpus = _cluster_cpus(ray)
        size = batch_size_for(len(todo), cpus, options.batch_size)
        remote = ray.remote(fn).options(max_retries=options.max_retries, retry_exceptions=False)
        refs = [ray.put(a) for a in args]
        queue: list[list[int]] = [todo[k : k + size] for k in range(0, len(todo), size)]
        queue.reverse()  # pop() from the end: batches go out in index order
        window = max(4, 2 * cpus)
        pending: dict[Any, list[int]] = {}
        try:
            while queue or pending:
                while queue and len(pending) < window:
                    batch = queue.pop()
                    pending[remote.remote(batch, *refs)] = batch
                ready, _ = ray.wait(list(pending), num_returns=1)
                more, _ = ray.wait(list(pending), num_returns=len(pending), timeout=0)
                for ref in dict.fromkeys([*ready, *more]):
                    batch = pending.pop(ref)
                    try:
                        items = ray.get(ref)
                    except Exception as exc:
                        if len(batch) > 1:
                            queue.extend([i] for i in reversed(batch))
                            continue
                        items = [failed(batch[0], _cause_text(exc))]
                    yield from items
        finally:
            for ref in pending:
                with contextlib.suppress(Exception):
                    ray.cancel(ref, force=True)


# --------------------------------------------------------------------------- A*

_WARMED: set[tuple[Any, ...]] = set()


def _astar_batch(
    batch: list[int], suite: Suite, method: str, objective: Objective, solver: str
) -> list[dict[str, Any]]:
    """Worker task: the local runner's ``_astar_task`` on each index (kernels warmed once)."""
    from attgym.benchmark.tasks import astar_task, warm_astar

    key = ("astar", suite.id, len(suite), method, objective)
    if key not in _WARMED:
        warm_astar(suite, method, objective)
        _WARMED.add(key)
    return [astar_task(suite, i, method, objective, solver) for i in batch]


def _failed_result(suite: Suite, solver: str, index: int, text: str) -> InstanceResult:
    from attgym.benchmark.results import InstanceResult

    try:
        h = suite.hash_of(index)
    except Exception:
        h = "unavailable"
    return InstanceResult(
        suite=suite.name, index=index, instance_hash=h, solver=solver, success=False, failure=text
    )


def run_astar_tasks(
    options: RayOptions,
    suite: Suite,
    indices: Iterable[int],
    method: str,
    objective: Objective,
    solver: str,
) -> Generator[dict[str, Any], None, None]:
    """A* on ``indices`` of ``suite`` as Ray tasks; yields result dicts as they finish.

    The dicts are those of the local runner (``InstanceResult.to_dict()``); the caller
    (:func:`attgym.benchmark.references.run_astar`) writes them to its partial file.
    """
    yield from run_batches(
        options,
        _astar_batch,
        indices,
        (suite, method, objective, solver),
        lambda i, text: _failed_result(suite, solver, i, text).to_dict(),
    )


# --------------------------------------------------------------------------- policies

_ENVS: dict[str, Any] = {}


def _policy_batch(
    batch: list[int],
    pol: Any,
    suite: Suite,
    objective: Objective,
    seed: int,
    env_kwargs: Mapping[str, Any],
    store_waypoints: bool,
) -> list[InstanceResult]:
    """Worker task: the local runner's ``_episode`` on each index, in one cached env."""
    from attgym.benchmark.tasks import policy_env_class, policy_episode, warm_policy_run

    cls = policy_env_class(pol)
    key = repr((cls.__name__, suite.id, len(suite), objective, sorted(env_kwargs.items())))
    env = _ENVS.get(key)
    if env is None:
        _ENVS.clear()  # one environment per worker process
        env = cls(suite=suite, cost=objective.cost, eta=objective.eta, **env_kwargs)
        _ENVS[key] = env
    if (key, pol.name) not in _WARMED:
        warm_policy_run(pol, env, suite, batch[0])
        _WARMED.add((key, pol.name))
    return [policy_episode(pol, env, suite, i, seed, objective, store_waypoints) for i in batch]


def run_policy_tasks(
    options: RayOptions,
    pol: Any,
    suite: Suite,
    indices: Iterable[int],
    objective: Objective,
    seed: int,
    env_kwargs: Mapping[str, Any],
    store_waypoints: bool,
) -> Generator[InstanceResult, None, None]:
    """A policy's episodes on ``indices`` as Ray tasks; yields results as they finish.

    The policy object is pickled once into the object store (a
    :class:`~attgym.policies.CallablePolicy` needs a function importable on the workers).
    """
    yield from run_batches(
        options,
        _policy_batch,
        indices,
        (pol, suite, objective, int(seed), dict(env_kwargs), store_waypoints),
        lambda i, text: _failed_result(suite, pol.name, i, text),
    )


# --------------------------------------------------------------------------- CLI


def add_ray_arguments(parser: argparse.ArgumentParser, what: str = "instances") -> None:
    """Add ``--ray [ADDRESS]`` and ``--ray-batch N`` to a command line."""
    parser.add_argument(
        "--ray",
        nargs="?",
        const="local",
        default=None,
        metavar="ADDRESS",
        help=f"run the {what} as Ray tasks: without ADDRESS on a local Ray started for "
        "this command (--workers CPUs), 'auto' on the cluster of this machine "
        f"(ray start --head), HOST:PORT on that cluster's head ({RAY_INSTALL_HINT})",
    )
    parser.add_argument(
        "--ray-batch",
        type=int,
        default=None,
        metavar="N",
        help=f"instances per Ray task (default: about {TASKS_PER_CPU} tasks per cluster CPU, "
        f"at most {MAX_BATCH})",
    )


def options_from_args(args: argparse.Namespace, workers: int | None = None) -> RayOptions | None:
    """The :class:`RayOptions` of ``--ray`` / ``--ray-batch``, or None without ``--ray``.

    Raises
    ------
    ValueError
        If ``--ray-batch`` is given without ``--ray`` or is not positive.
    """
    if args.ray is None:
        if args.ray_batch is not None:
            raise ValueError("--ray-batch needs --ray")
        return None
    if args.ray_batch is not None and args.ray_batch < 1:
        raise ValueError(f"--ray-batch {args.ray_batch} must be >= 1")
    address = None if args.ray == "local" else args.ray
    return RayOptions(address=address, num_cpus=workers, batch_size=args.ray_batch)

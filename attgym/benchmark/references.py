"""The A* references: stored reference files, resumable A* runs (docs/design.md §8).

* :data:`REFERENCE_SOLVERS`, :data:`WAYPOINT_SOLVERS`, :data:`BEST_KNOWN_SOLVERS` - the
  stored solver settings (:func:`solver_setting`).
* :func:`run_astar` - metric or effort A* over a suite, in parallel over the machine's
  cores, resumable after an interruption.
* :func:`load_reference`, :func:`get_reference` - the stored A* references shipped in
  ``attgym/data/references/<suite>-v<version>/<solver>.json`` (computed by
  ``python -m baselines.run_references``), so a policy is scored without rerunning A*.

Times and costs are recorded as for every run (:mod:`attgym.benchmark.runner`): the
search time, and :func:`attgym.evaluate_path` of the final path.

Resuming (:func:`run_astar` with ``out``)
-----------------------------------------
Each finished instance is appended as one JSON line to ``out + ".partial.jsonl"``
(flushed and fsynced), after a header line recording the attgym version, the
environment id, the suite and its version, and the solver settings. A rerun with the
same ``out`` skips the instances found there (and in ``out`` itself, if it exists);
at the end the full :class:`~attgym.benchmark.results.RunResult` is written to ``out``
atomically and the partial file is removed. Files from another attgym version,
environment version, suite version or solver setting are refused
(:class:`ResultsMismatchError`): delete them or pass ``resume=False`` (``--fresh``).
A partial line that is damaged, lies outside the suite or repeats an index is dropped
with the lines after it (:class:`PartialFileRepairedWarning`), and the final file is
checked before it is written (indices ``0..m-1`` once each, the suite's hashes).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import warnings
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from attgym.benchmark.pools import detach_worker, stop_pool
from attgym.benchmark.results import InstanceResult, RunResult, _package_version
from attgym.benchmark.tasks import as_suite, astar_task, run_objective, warm_astar
from attgym.constants import DEFAULT_COST, DEFAULT_FEASIBILITY, ENV_ID, REFERENCE_ETA
from attgym.io import ctrl_c_deferred, ctrl_c_guard, load_json
from attgym.model.limits import is_bool
from attgym.model.objective import Objective
from attgym.policies.planner import astar_solver_name
from attgym.scenarios.suites import Suite

if TYPE_CHECKING:
    from attgym.benchmark.distributed import RayOptions

__all__ = [
    "BEST_KNOWN_SOLVERS",
    "ENV_ID",
    "PARTIAL_SUFFIX",
    "REFERENCES_ROOT",
    "REFERENCE_ETA",
    "REFERENCE_SOLVERS",
    "WAYPOINT_SOLVERS",
    "PartialFileRepairedWarning",
    "ReferenceNotFoundError",
    "ResultsMismatchError",
    "RunInterrupted",
    "astar_solver_name",
    "get_reference",
    "load_reference",
    "reference_dir",
    "reference_path",
    "run_astar",
    "solver_setting",
]

#: Suffix of the resumable partial-results file of :func:`run_astar`.
PARTIAL_SUFFIX = ".partial.jsonl"

#: Version of the partial file's layout.
_PARTIAL_SCHEMA = 1

#: Where the stored references live (shipped with the package).
REFERENCES_ROOT = Path(__file__).resolve().parents[1] / "data" / "references"

#: The stored reference solvers: name -> (method, cost, eta). They plan with
#: ``feasibility="continuous"``: every success is a feasible trajectory (docs/design.md
#: section 6.5). ``astar-effort-C1`` is the reference of every score.
REFERENCE_SOLVERS: Mapping[str, tuple[str, str, float]] = {
    "astar-metric": ("metric", "C0", REFERENCE_ETA),
    "astar-effort-C0": ("effort", "C0", REFERENCE_ETA),
    "astar-effort-C1": ("effort", "C1", REFERENCE_ETA),
    "astar-effort-C2": ("effort", "C2", REFERENCE_ETA),
}

#: Stored runs of the paper's waypoint-only rule (``feasibility="waypoints"``), for the
#: cost of feasibility (docs/results.md) and to reproduce the paper: name -> (method, cost, eta).
WAYPOINT_SOLVERS: Mapping[str, tuple[str, str, float]] = {
    "astar-effort-C1-waypoints": ("effort", "C1", REFERENCE_ETA),
}


#: The stored best-known costs (:func:`attgym.planning.plan` with ``method="best"``:
#: effort A* and a beam of width 64, each improved locally; the cheapest feasible path):
#: name -> (method, cost, eta). Reports give every solver's gap to them.
BEST_KNOWN_SOLVERS: Mapping[str, tuple[str, str, float]] = {
    "best-known-C1": ("best", "C1", REFERENCE_ETA),
}


def solver_setting(name: str) -> tuple[str, str, float, str]:
    """``(method, cost, eta, feasibility)`` of a stored solver name.

    Raises
    ------
    KeyError
        For a name in none of :data:`REFERENCE_SOLVERS`, :data:`WAYPOINT_SOLVERS` and
        :data:`BEST_KNOWN_SOLVERS`.
    """
    if name in REFERENCE_SOLVERS:
        return (*REFERENCE_SOLVERS[name], "continuous")
    if name in WAYPOINT_SOLVERS:
        return (*WAYPOINT_SOLVERS[name], "waypoints")
    if name in BEST_KNOWN_SOLVERS:
        return (*BEST_KNOWN_SOLVERS[name], "continuous")
    raise KeyError(
        f"{name!r} is not a stored solver; choose from "
        f"{[*REFERENCE_SOLVERS, *WAYPOINT_SOLVERS, *BEST_KNOWN_SOLVERS]}"
    )


class ResultsMismatchError(ValueError):
    """Stored or partial results that were made by another version or setting."""


class ReferenceNotFoundError(FileNotFoundError):
    """No stored A* reference for a suite and solver."""


class RunInterrupted(KeyboardInterrupt):
    """:func:`run_astar` was interrupted; its finished instances are saved for a resume.

    Attributes
    ----------
    partial : Path
        The partial-results file holding them.
    done, total : int
        Instances finished (saved) and in the run.
    """

    def __init__(self, partial: Path, done: int, total: int) -> None:
        self.partial, self.done, self.total = Path(partial), int(done), int(total)
        super().__init__(
            f"{done} of {total} instances are saved in {str(partial)!r}; run the same "
            "command again to resume from there"
        )


def _init_astar_worker(suite: Suite, method: str, objective: Objective) -> None:
    """Pool initializer of :func:`run_astar`: :func:`detach_worker`, then warm the kernels."""
    detach_worker()
    warm_astar(suite, method, objective)


def _header(suite: Suite, solver: str, method: str, objective: Objective) -> dict[str, Any]:
    cost, eta, feasibility = objective.cost, objective.eta, objective.feasibility
    return {
        "attgym_partial": _PARTIAL_SCHEMA,
        "solver": solver,
        "suite": suite.name,
        "suite_version": suite.version,
        "env_id": ENV_ID,
        "package_version": _package_version(),
        "method": method,
        "cost": None if method == "metric" else cost,
        "eta": None if eta is None else float(eta),
        "feasibility": feasibility,
    }


def _fresh_hint(path: Path) -> str:
    return (
        f"results of different versions are never mixed: delete {str(path)!r} or pass "
        "--fresh (resume=False) to start over"
    )


def _check_header(got: Mapping[str, Any], want: Mapping[str, Any], path: Path) -> None:
    diffs = [
        f"{k}: file {got.get(k)!r}, this run {v!r}" for k, v in want.items() if got.get(k) != v
    ]
    if diffs:
        raise ResultsMismatchError(
            f"{str(path)!r} was made by another setting or version ({'; '.join(diffs)}); "
            + _fresh_hint(path)
        )


def _check_run(run: RunResult, suite: Suite, solver: str, path: Path) -> None:
    want = {
        "solver": solver,
        "suite": suite.name,
        "suite_version": suite.version,
        "env_id": ENV_ID,
        "package_version": _package_version(),
    }
    got = {k: getattr(run, k) for k in want}
    _check_header(got, want, path)


def _check_hashes(results: Iterable[InstanceResult], suite: Suite, path: Path) -> None:
    for r in results:
        if r.index < len(suite) and r.instance_hash != suite.hash_of(r.index):
            raise ResultsMismatchError(
                f"{str(path)!r}: instance {suite.name}[{r.index}] has hash {r.instance_hash}, "
                f"the suite's instance has {suite.hash_of(r.index)}; " + _fresh_hint(path)
            )


def _check_complete(run: RunResult, suite: Suite, path: Path) -> None:
    """Check a reference before it is written: indices ``0..m-1`` once each, the suite's hashes.

    ``m`` is at least the suite's size; results beyond it (kept from a stored file of a
    larger run) are checked against the same suite's first ``m`` instances.

    Raises
    ------
    ResultsMismatchError
        Naming the missing indices or the first instance whose hash differs.
    """
    n, idx = len(suite), [r.index for r in run.results]  # sorted and unique (RunResult)
    m = max(n, idx[-1] + 1 if idx else 0)
    missing = sorted(set(range(m)) - set(idx))
    if missing or m > suite.spec.max_size:
        why = (
            f"indices {missing[:5]}{' ...' if len(missing) > 5 else ''} are missing"
            if missing
            else f"suite {suite.id} has at most {suite.spec.max_size} instances"
        )
        raise ResultsMismatchError(
            f"{str(path)!r} not written: a reference holds the results of indices 0..{m - 1}, "
            f"each once, but {why}; " + _fresh_hint(path)
        )
    _check_hashes(run.results, suite, path)
    if m > n:
        _check_hashes(run.results[n:], Suite(suite.spec, m), path)


def _read_partial(
    path: Path, header: Mapping[str, Any], n: int
) -> tuple[dict[int, InstanceResult], int]:
    """Results in a partial file, and the byte length of the valid lines to keep.

    The file is read up to its first line that is not a valid result of the suite of
    ``n`` instances (a torn last line after a kill, bytes that are not UTF-8, garbage,
    an index outside ``0..n-1``, a second line for an index already read): that line
    and the ones after it are dropped, with a :class:`PartialFileRepairedWarning` saying
    which, and their instances are computed again. A file without this solver's header
    line, or with a result of another solver or suite, is refused.
    """
    data = path.read_bytes()
    complete = data.rfind(b"\n") + 1
    raw_lines = data[:complete].split(b"\n")[:-1]
    if not raw_lines:
        if data:
            _warn_dropped(path, 1, 1, "an incomplete header line", 0)
        return {}, 0
    try:
        head = json.loads(raw_lines[0].decode("utf-8"))
    except ValueError:  # JSONDecodeError, UnicodeDecodeError
        head = None
    if not isinstance(head, dict) or "attgym_partial" not in head:
        raise ResultsMismatchError(
            f"{str(path)!r} has no attgym header line; it is not a partial-results file of "
            "this solver. " + _fresh_hint(path)
        )
    _check_header(head, header, path)
    out: dict[int, InstanceResult] = {}
    good = len(raw_lines[0]) + 1
    for line, raw in enumerate(raw_lines[1:], start=2):
        try:
            d = load_json(raw.decode("utf-8"))
            if not isinstance(d, dict):
                raise TypeError(f"a JSON {type(d).__name__}, not an object")
            r = InstanceResult.from_dict(d)
        except (ValueError, TypeError, KeyError) as exc:
            reason = (
                "not UTF-8 text"
                if isinstance(exc, UnicodeDecodeError)
                else f"not a result: {type(exc).__name__}: {str(exc)[:120]}"
            )
        else:
            for field in ("solver", "suite"):
                if getattr(r, field) != header[field]:
                    raise ResultsMismatchError(
                        f"{str(path)!r}, line {line}: result of {field} "
                        f"{getattr(r, field)!r}, not {header[field]!r}; " + _fresh_hint(path)
                    )
            if r.index >= n:
                reason = f"index {r.index} is outside the suite's 0..{n - 1}"
            elif r.index in out:
                reason = f"a second result for index {r.index} (the first is kept)"
            else:
                out[r.index] = r
                good += len(raw) + 1
                continue
        _warn_dropped(
            path, line, len(raw_lines) - line + 1 + (complete < len(data)), reason, len(out)
        )
        return out, good
    if complete < len(data):  # the usual end of a killed run: one incomplete last line
        _warn_dropped(path, len(raw_lines) + 1, 1, "incomplete (no line end)", len(out))
    return out, good


class PartialFileRepairedWarning(UserWarning):
    """Lines of a partial-results file were dropped (their instances are rerun)."""


def _warn_dropped(path: Path, line: int, count: int, reason: str, kept: int) -> None:
    warnings.warn(
        f"{str(path)!r}: kept the {kept} valid result(s) before line {line}; dropped "
        f"{count} line(s) from line {line} on (line {line}: {reason}); those instances "
        "are computed again",
        PartialFileRepairedWarning,
        stacklevel=3,
    )


def _append(fh: IO[str], r: InstanceResult) -> None:
    fh.write(json.dumps(r.to_dict(), allow_nan=False) + "\n")
    fh.flush()
    os.fsync(fh.fileno())


def _subset(run: RunResult, suite: Suite) -> RunResult:
    keep = tuple(r for r in run.results if r.index < len(suite))
    if len(keep) == len(run.results):
        return run
    return dataclasses.replace(run, results=keep)


def run_astar(
    suite: Suite | str,
    method: str = "effort",
    cost: str = DEFAULT_COST,
    eta: float = REFERENCE_ETA,
    *,
    workers: int | None = None,
    progress: bool = True,
    out: str | os.PathLike[str] | None = None,
    resume: bool = True,
    on_result: Callable[[InstanceResult], None] | None = None,
    ray: RayOptions | None = None,
    feasibility: str = DEFAULT_FEASIBILITY,
    objective: Objective | None = None,
) -> RunResult:
    """Run A* on every instance of a suite (the reference of docs/design.md §8).

    Parameters
    ----------
    suite : Suite or str
    method : {"metric", "effort", "beam", "best"}
        :func:`attgym.planning.plan`'s method (``"best"``: the best-known search).
    cost : {"C0", "C1", "C2"}
        The searched priority (ignored by metric A*); default
        :data:`~attgym.constants.DEFAULT_COST`.
    eta : float
        C2's regeneration efficiency, for the search (``cost="C2"``) and the recorded C2
        (default :data:`REFERENCE_ETA`).
    workers : int, optional
        Worker processes (default: the machine's cores). ``1`` plans in this process.
    progress : bool
        A tqdm bar on stderr.
    out : path-like, optional
        Result file. With it the run is resumable (module docstring) and its result is
        written there atomically; an existing compatible ``out`` is reused.
    resume : bool
        Reuse the results found in ``out`` and its partial file (default); False deletes
        both first (``--fresh``).
    on_result : callable, optional
        Called with each newly finished :class:`InstanceResult`, after it is saved.
    ray : RayOptions, optional
        Run the instances as Ray tasks (:mod:`attgym.benchmark.distributed`) instead of
        local processes (``workers`` is then ignored); the same partial file, progress
        bar and results.
    feasibility : {"continuous", "waypoints"}
        The planners' rule (docs/design.md §6.5); ``"waypoints"`` is the paper's.
        An instance where no feasible trajectory is found is a failure.
    objective : Objective, optional
        ``cost``, ``eta``, ``feasibility`` and a margin in one
        :class:`~attgym.model.objective.Objective` (then leave those at their defaults).

    Returns
    -------
    RunResult
        Solver :func:`astar_solver_name` ``(method, cost, eta)``, one result per instance
        in index order. A planner failure (expansion cap, unreachable goal, ...) is a
        result with ``success=False`` and the error text as ``failure``.

    Raises
    ------
    ResultsMismatchError
        If ``out`` or its partial file were made by another attgym version, environment
        version, suite version or solver setting.
    """
    s = as_suite(suite)
    obj = run_objective(objective, cost, eta, feasibility)
    solver = astar_solver_name(method, objective=obj)
    if workers is not None and (is_bool(workers) or int(workers) < 1):
        raise ValueError(f"workers={workers!r} must be a positive integer or None")
    n = len(s)
    header = _header(s, solver, method, obj)
    done: dict[int, InstanceResult] = {}
    stored: list[InstanceResult] = []
    out_p = None if out is None else Path(out)
    partial = None if out_p is None else Path(str(out_p) + PARTIAL_SUFFIX)
    good_bytes = 0
    if out_p is not None and partial is not None:
        if not resume:
            for f in (out_p, partial):
                with contextlib.suppress(FileNotFoundError):
                    f.unlink()
        if out_p.exists():
            run = RunResult.load(out_p)
            _check_run(run, s, solver, out_p)
            _check_hashes(run.results, s, out_p)
            stored = list(run.results)
            done.update({r.index: r for r in stored if r.index < n})
            if len(done) == n and not partial.exists():
                return _subset(run, s)
        if partial.exists():
            got, good_bytes = _read_partial(partial, header, n)
            _check_hashes(got.values(), s, partial)
            done.update(got)
            stored = [r for r in stored if r.index not in got] + list(got.values())
    todo = [i for i in range(n) if i not in done]

    fh: IO[str] | None = None
    if partial is not None and todo:
        partial.parent.mkdir(parents=True, exist_ok=True)
        if partial.exists() and good_bytes > 0:
            with open(partial, "r+b") as fb:  # drop a torn last line before appending
                fb.truncate(good_bytes)
            fh = open(partial, "a", encoding="utf-8")
        else:
            fh = open(partial, "w", encoding="utf-8")
            fh.write(json.dumps(header) + "\n")
            fh.flush()
            os.fsync(fh.fileno())

    new: list[InstanceResult] = []

    def finish(d: dict[str, Any]) -> None:
        r = InstanceResult.from_dict(d)
        if fh is not None:
            _append(fh, r)
        new.append(r)
        done[r.index] = r
        if on_result is not None:
            on_result(r)

    from tqdm.auto import tqdm

    n_workers = (os.cpu_count() or 1) if workers is None else int(workers)
    n_workers = max(1, min(n_workers, len(todo)))
    n_before = n - len(todo)
    try:
        if ray is not None and todo:
            from attgym.benchmark.distributed import run_astar_tasks

            args = (s, todo, method, obj, solver)
            with tqdm(total=n, initial=n - len(todo), desc=solver, disable=not progress) as bar:
                with contextlib.closing(run_astar_tasks(ray, *args)) as remote:
                    for d in remote:
                        finish(d)
                        bar.update(1)
        elif n_workers == 1:
            if todo:
                warm_astar(s, method, obj)
            with (
                tqdm(total=n, initial=n - len(todo), desc=solver, disable=not progress) as bar,
                ctrl_c_guard(),  # numba would lose a Ctrl-C
            ):
                for i in todo:
                    finish(astar_task(s, i, method, obj, solver))
                    bar.update(1)
        elif todo:
            ex = ProcessPoolExecutor(
                max_workers=n_workers,
                initializer=_init_astar_worker,
                initargs=(s, method, obj),
            )
            try:
                futs: set[Future[dict[str, Any]]] = {
                    ex.submit(astar_task, s, i, method, obj, solver) for i in todo
                }
                with tqdm(total=n, initial=n - len(todo), desc=solver, disable=not progress) as bar:
                    while futs:
                        with ctrl_c_deferred():  # a Ctrl-C in wait() can leave its locks held
                            fin, futs = wait(futs, timeout=0.1, return_when=FIRST_COMPLETED)
                        for fut in fin:
                            finish(fut.result())
                            bar.update(1)
            except BaseException:
                stop_pool(ex)
                raise
            ex.shutdown(wait=True)
    except KeyboardInterrupt:
        if partial is None:
            raise
        raise RunInterrupted(partial, n_before + len(new), n) from None
    finally:
        if fh is not None:
            fh.close()

    results = [done[i] for i in range(n)]
    if out_p is None or partial is None:
        return RunResult.new(solver, s.name, s.version, results, env_id=ENV_ID)
    keep = {r.index: r for r in stored}
    keep.update({r.index: r for r in new})
    keep.update({i: done[i] for i in range(n)})
    full = RunResult.new(solver, s.name, s.version, list(keep.values()), env_id=ENV_ID)
    _check_complete(full, s, out_p)
    out_p.parent.mkdir(parents=True, exist_ok=True)
    full.save(out_p)
    with contextlib.suppress(FileNotFoundError):
        partial.unlink()
    return _subset(full, s)


def reference_dir(suite: Suite | str, root: str | os.PathLike[str] | None = None) -> Path:
    """Folder of a suite's stored references: ``<root>/<suite>-v<version>``."""
    s = as_suite(suite)
    return Path(REFERENCES_ROOT if root is None else root) / f"{s.name}-v{s.version}"


def reference_path(
    suite: Suite | str, solver: str = "astar-effort-C1", root: str | os.PathLike[str] | None = None
) -> Path:
    """File of a stored reference: ``<root>/<suite>-v<version>/<solver>.json``."""
    return reference_dir(suite, root) / f"{solver}.json"


def load_reference(
    suite: Suite | str,
    solver: str = "astar-effort-C1",
    *,
    root: str | os.PathLike[str] | None = None,
) -> RunResult:
    """A stored A* reference, checked against the suite and this attgym.

    Parameters
    ----------
    suite : Suite or str
        The instances to score; a suite of size ``n`` gets the reference's first ``n``
        results (a smaller suite is a prefix of the full one).
    solver : str
        One of :data:`REFERENCE_SOLVERS` (or another stored name).
    root : path-like, optional
        Default :data:`REFERENCES_ROOT`.

    Returns
    -------
    RunResult

    Raises
    ------
    ReferenceNotFoundError
        If there is no such file (the message says how to compute it).
    ResultsMismatchError
        If it was made by another attgym version, environment version or suite version,
        lacks instances of the suite, or an instance hash differs.
    """
    s = as_suite(suite)
    path = reference_path(s, solver, root)
    if not path.is_file():
        raise ReferenceNotFoundError(
            f"no stored reference {solver!r} for suite {s.name}-v{s.version} at {str(path)!r}; "
            f"compute it with: python -m baselines.run_references --suite {s.name}"
        )
    run = RunResult.load(path)
    want = {
        "solver": solver,
        "suite": s.name,
        "suite_version": s.version,
        "env_id": ENV_ID,
        "package_version": _package_version(),
    }
    diffs = [f"{k}: stored {getattr(run, k)!r}, needed {v!r}" for k, v in want.items()
             if getattr(run, k) != v]  # fmt: skip
    if diffs:
        raise ResultsMismatchError(
            f"stored reference {str(path)!r} does not match ({'; '.join(diffs)}); regenerate it "
            f"with: python -m baselines.run_references --suite {s.name} --fresh"
        )
    have = run.by_key()
    missing = [i for i in range(len(s)) if (s.name, i) not in have]
    if missing:
        raise ResultsMismatchError(
            f"stored reference {str(path)!r} has {len(run)} instances, the suite "
            f"{s.name}-v{s.version} of size {len(s)} needs indices {missing[:5]}"
            f"{'...' if len(missing) > 5 else ''} too"
        )
    _check_hashes(run.results, s, path)
    return _subset(run, s)


def get_reference(
    suite: Suite | str,
    solver: str = "astar-effort-C1",
    *,
    root: str | os.PathLike[str] | None = None,
    compute_to: str | os.PathLike[str] | None = None,
    workers: int | None = None,
    progress: bool = True,
    ray: RayOptions | None = None,
    announce: Callable[[str, Path | None], None] | None = None,
) -> tuple[RunResult, str]:
    """The stored reference if it fits, else computed (and saved to ``compute_to``).

    Parameters
    ----------
    suite : Suite or str
    solver : str
        A key of :data:`REFERENCE_SOLVERS` or :data:`WAYPOINT_SOLVERS`.
    root : path-like, optional
        Stored references' root (default :data:`REFERENCES_ROOT`).
    compute_to : path-like, optional
        Where a computed reference is written (resumable, :func:`run_astar`).
    workers : int, optional
        Processes for a computation.
    progress : bool
    ray : RayOptions, optional
        Compute on Ray (:func:`run_astar`).
    announce : callable, optional
        ``announce(why, compute_to)`` is called before a computation (default: a
        warning saying why the stored reference does not fit).

    Returns
    -------
    run : RunResult
    source : str
        ``"stored <path>"``, ``"computed now (<compute_to>)"`` or, without
        ``compute_to``, ``"computed (<why>)"``.

    Raises
    ------
    ReferenceNotFoundError
        For a solver that is not a stored A* setting and has no stored file.
    ResultsMismatchError
        If ``compute_to`` holds partial results of another setting.
    """
    s = as_suite(suite)
    try:
        return load_reference(s, solver, root=root), f"stored {reference_path(s, solver, root)}"
    except (ReferenceNotFoundError, ResultsMismatchError) as exc:
        why = str(exc)
    try:
        method, cost, eta, feas = solver_setting(solver)
    except KeyError:
        raise ReferenceNotFoundError(why) from None
    out = None if compute_to is None else Path(compute_to)
    if announce is None:
        warnings.warn(f"computing the A* reference: {why}", stacklevel=2)
    else:
        announce(why, out)
    run = run_astar(
        s, method, cost, eta, workers=workers, progress=progress, out=out, resume=True,
        ray=ray, feasibility=feas,
    )  # fmt: skip
    return run, f"computed ({why})" if out is None else f"computed now ({out})"

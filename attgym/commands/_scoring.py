"""Helpers shared by ``attgym evaluate``, ``report`` and ``benchmark`` (not a command).

Modules of :mod:`attgym.commands` whose name starts with ``_`` are not registered.
"""

from __future__ import annotations

import dataclasses
import re
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from attgym.benchmark.results import InstanceKey, RunResult
from attgym.commands import _common as common
from attgym.constants import COST_NAMES, DEFAULT_COST
from attgym.model.objective import Objective
from attgym.policies.planner import REFERENCE_OBJECTIVE

__all__ = [
    "add_cost_argument",
    "examples_for",
    "objective_from_args",
    "progress_enabled",
    "restrict",
    "safe_name",
    "save_run",
    "strata_for",
    "suite_for_runs",
]


def add_cost_argument(parser: Any) -> None:
    """``--cost``: the cost compared (checked by :func:`objective_from_args`)."""
    parser.add_argument(
        "--cost",
        default=DEFAULT_COST,
        metavar="{" + ",".join(COST_NAMES) + "}",
        help=f"cost compared (default {DEFAULT_COST})",
    )


def objective_from_args(args: Any) -> Objective:
    """The scored objective: ``--cost`` at the stored references' ``eta``.

    Raises
    ------
    CLIError
        For a cost that is not C0, C1 or C2 (the objective's message).
    """
    try:
        objective = REFERENCE_OBJECTIVE.replace(cost=args.cost)
        objective.trajectory_cost("a score")
    except ValueError as exc:
        raise common.CLIError(f"--cost {args.cost}: {exc}") from None
    return objective


def progress_enabled(quiet: bool) -> bool:
    """Progress bars only on a terminal and without ``--quiet``."""
    return not quiet and sys.stderr.isatty()


def suite_from_args(name: str, limit: int | None) -> Any:
    """The suite ``name`` cut to its first ``limit`` instances (``--suite``, ``--limit``)."""
    from attgym.scenarios import get_suite

    if limit is not None and limit < 1:
        raise common.CLIError(f"--limit {limit} must be >= 1")
    try:
        return get_suite(name, limit)
    except ValueError as exc:
        raise common.CLIError(str(exc)) from None


def check_against_stored(run: RunResult, suite: Any) -> list[str]:
    """Notes on how a fresh A* run differs from the stored reference of the same solver.

    Paths are promised node for node on every machine (docs/design.md §6.4), so
    any instance whose fresh waypoints differ from the stored ones is named.
    """
    from attgym.benchmark.references import (
        ReferenceNotFoundError,
        ResultsMismatchError,
        load_reference,
    )

    try:
        stored = load_reference(suite, run.solver)
    except (ReferenceNotFoundError, ResultsMismatchError) as exc:
        return [f"{run.solver}: {exc}; the table uses this run's own paths"]
    have = stored.by_key()
    differ = [
        r.key
        for r in run.results
        if r.key in have
        and (r.success, r.waypoints) != (have[r.key].success, have[r.key].waypoints)
    ]
    if not differ:
        return []
    shown = ", ".join(f"{s}[{i}]" for s, i in differ[:5])
    return [
        f"{run.solver}: the path differs from the stored reference on {len(differ)} "
        f"instance(s) ({shown}{' ...' if len(differ) > 5 else ''})"
    ]


def safe_name(solver: str) -> str:
    """A file-name form of a solver label (``mlp:ppo/1`` -> ``mlp_ppo_1``)."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", solver).strip("_") or "run"


def save_run(run: RunResult, path: Path) -> Path:
    """Write a run atomically (creating the folder)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    return run.save(path)


def restrict(run: RunResult, keys: Iterable[InstanceKey]) -> RunResult:
    """The run's results on ``keys`` only (all must be present)."""
    want = set(keys)
    have = run.by_key()
    missing = sorted(want - set(have))
    if missing:
        shown = ", ".join(f"{k[0]}[{k[1]}]" for k in missing[:5])
        raise common.CLIError(
            f"the reference {run.solver!r} has no result for {shown}"
            + (f" ... ({len(missing)} in all)" if len(missing) > 5 else "")
        )
    return dataclasses.replace(run, results=tuple(have[k] for k in sorted(want)))


def suite_for_runs(runs: Iterable[RunResult]) -> Any:
    """The suite (sized to cover the runs' indices) of runs on one named suite, or None."""
    from attgym.scenarios.suites import SUITE_VERSIONS, get_suite

    runs = list(runs)
    name, version = runs[0].suite, runs[0].suite_version
    if f"{name}-v{version}" not in SUITE_VERSIONS:
        return None
    top = max((r.index for run in runs for r in run.results), default=0)
    if top >= SUITE_VERSIONS[f"{name}-v{version}"].max_size:
        return None
    return get_suite(name, top + 1, version=version)


def strata_for(suite: Any) -> dict[InstanceKey, tuple[int, int]] | None:
    """Bootstrap strata ``(wheels, cones)`` of a suite's instances."""
    from attgym.benchmark.comparison import wheel_cone_strata

    if suite is None:
        return None
    return wheel_cone_strata(suite.name, suite)


def examples_for(suite: Any, keys: Iterable[InstanceKey], k: int) -> dict[InstanceKey, Any] | None:
    """The first ``k`` of ``keys`` with their scenarios, for ``examples.png``."""
    if suite is None or k <= 0:
        return None
    chosen = sorted(keys)[:k]
    return {key: suite[key[1]] for key in chosen if key[1] < len(suite)}


def best_known_for(suite: Any, keys: Iterable[InstanceKey], cost: str) -> RunResult | None:
    """The stored best-known run of ``suite`` on ``keys`` for ``cost``, or None.

    None where the suite is not a stored one, no best-known costs are stored for
    ``cost`` (only C1 is), or the file does not fit this attgym (stale).
    """
    from attgym.benchmark.references import (
        BEST_KNOWN_SOLVERS,
        ReferenceNotFoundError,
        ResultsMismatchError,
        load_reference,
    )

    name = f"best-known-{cost}"
    if suite is None or name not in BEST_KNOWN_SOLVERS:
        return None
    try:
        return restrict(load_reference(suite, name), keys)
    except (ReferenceNotFoundError, ResultsMismatchError, ValueError):
        return None


def report_gaps(doc: dict[str, Any]) -> list[Any] | None:
    """The runs' comparisons against the best known in a report.json, if it has them."""
    if "best_known" not in doc:
        return None
    return [r.get("best_known_compare") for r in doc["runs"]]

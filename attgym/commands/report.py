"""``attgym report``: a benchmark report (Markdown + JSON + PNG) from stored runs.

Reads :class:`~attgym.benchmark.RunResult` files (``attgym evaluate`` writes them) and
an A* reference (``--reference``; default the stored one of the runs' suite and
``--cost``), and writes with :func:`attgym.benchmark.report.write_report` into ``--out``:
``report.md``, ``report.json``, ``performance_profile.png``, ``cost_scatter.png`` and
``examples.png``. The reference is restricted to the runs' instances, so runs on the
first ``N`` instances of a suite (``--limit N``) are scored against the stored full
reference.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from attgym.commands import _common as common
from attgym.commands import _scoring

if TYPE_CHECKING:
    from attgym.benchmark.results import RunResult
    from attgym.model.objective import Objective

ORDER = 40

_DESCRIPTION = """\
Write a benchmark report from stored runs: report.md (summary table, how to read it,
seeds, versions and machines), report.json (every number), and the figures
performance_profile.png, cost_scatter.png and examples.png.

examples:
  attgym report --runs attgym-eval/reference-test-v1.json --out report/
  attgym report --runs a.json b.json --reference ref.json --cost C2 --out report/
"""


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``report`` subcommand."""
    p = subparsers.add_parser(
        "report",
        help="write a Markdown/JSON/PNG report from stored runs",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--runs", nargs="+", required=True, metavar="RUN.json", help="run files")
    p.add_argument(
        "--reference",
        metavar="REF.json",
        default=None,
        help="A* reference run (default: the stored one for the runs' suite and --cost)",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    _scoring.add_cost_argument(p)
    p.add_argument(
        "--examples", type=int, default=3, metavar="K", help="instances drawn (default 3; 0: none)"
    )
    p.add_argument("--no-strata", action="store_true", help="one bootstrap stratum")
    p.add_argument("--seed", type=int, default=0, help="bootstrap seed (default 0)")
    p.set_defaults(func=run)


def _load(path: str, what: str) -> RunResult:
    from attgym.benchmark.results import RunResult

    p = Path(path)
    if not p.is_file():
        raise common.CLIError(f"{what} {path!r} does not exist")
    try:
        return RunResult.load(p)
    except (ValueError, TypeError, KeyError) as exc:
        raise common.CLIError(f"{what} {path!r}: not a run file: {exc}") from None


def write(
    out: Path,
    runs: list[RunResult],
    reference: RunResult,
    objective: Objective,
    *,
    examples: int = 3,
    strata: bool = True,
    seed: int = 0,
    timing_references: Sequence[RunResult] = (),
) -> dict[str, Path]:
    """Write the report of ``runs`` against ``reference`` (restricted to the runs' instances).

    The cost compared is the scored ``objective``'s (:func:`_scoring.objective_from_args`).
    ``timing_references`` are runs of the reference solver timed beside the runs (see
    :func:`attgym.benchmark.report.write_report`). The suite's stored best-known costs,
    where they exist for the cost and fit, add every solver's gap to them.
    """
    from attgym.benchmark.report import write_report

    keys = sorted({r.key for run in runs for r in run.results})
    ref = _scoring.restrict(reference, keys)
    suite = _scoring.suite_for_runs([ref, *runs])
    try:
        return write_report(
            out,
            runs,
            ref,
            objective,
            _scoring.strata_for(suite) if strata else None,
            _scoring.examples_for(suite, keys, examples),
            seed=seed,
            timing_references=timing_references,
            best_known=_scoring.best_known_for(suite, keys, objective.cost),
        )
    except ValueError as exc:
        raise common.CLIError(str(exc)) from None


def run(args: argparse.Namespace) -> int:
    """Execute ``attgym report``; returns the exit code."""
    from attgym.benchmark.references import (
        ReferenceNotFoundError,
        ResultsMismatchError,
        astar_solver_name,
        load_reference,
    )
    from attgym.benchmark.report_text import format_table
    from attgym.scenarios.suites import SUITE_VERSIONS, get_suite

    objective = _scoring.objective_from_args(args)
    if args.examples < 0:
        raise common.CLIError(f"--examples {args.examples} must be >= 0")
    out = common.output_folder(args.out)
    runs = [_load(p, "--runs file") for p in args.runs]
    suites = {(r.suite, r.suite_version) for r in runs}
    if len(suites) > 1:
        raise common.CLIError(
            f"the runs are on different suites {sorted(suites)}; report one suite"
        )
    if args.reference is not None:
        reference = _load(args.reference, "--reference")
    else:
        name, version = runs[0].suite, runs[0].suite_version
        if f"{name}-v{version}" not in SUITE_VERSIONS:
            raise common.CLIError(
                f"no stored reference for suite {name}-v{version}; pass --reference REF.json"
            )
        try:
            reference = load_reference(
                get_suite(name, version=version),
                astar_solver_name("effort", objective=objective),
            )
        except (ReferenceNotFoundError, ResultsMismatchError) as exc:
            raise common.CLIError(f"{exc}; or pass --reference REF.json") from None
    # runs of the reference's own solver that were timed beside the others (the
    # '-timed-' files of attgym evaluate) give the speed-ups; they are not scored
    timing = [r for r in runs if r.solver == reference.solver and r.timing is not None]
    runs = [r for r in runs if not any(r is t for t in timing)]
    if not runs:
        raise common.CLIError("--runs holds only A* timing runs: give the policies' run files too")
    files = write(
        out,
        runs,
        reference,
        objective,
        examples=args.examples,
        strata=not args.no_strata,
        seed=args.seed,
        timing_references=timing,
    )
    doc = json.loads(files["json"].read_text(encoding="utf-8"))
    print(format_table([r["compare"] for r in doc["runs"]], _scoring.report_gaps(doc)))
    print("\nwritten:")
    for p in files.values():
        print(f"  {p}")
    return 0

"""``attgym benchmark``: the benchmark's main job, the baseline table of a suite.

Scores, against effort A* with ``--cost`` (the stored reference):

* the shipped reference policy (``attgym/data/policies/reference.npz``), if present;
* the shipped from-scratch policy (``attgym/data/policies/ppo-scratch.npz``), if present;
* the built-in baselines ``greedy``, ``rollout``, ``rollout-feasible``, ``beam`` (beam
  search of width 16 with effort A*'s priority) and ``random`` (seeded);
* metric A* and effort A* under every cost;
* any further ``--policy`` given.

Costs and paths of the A* reference come from the stored runs in
``attgym/data/references/``; so do the best-known costs (``best-known-C1``), against
which the table gives every solver's gap. Times never do: every solver, A* included, is timed in
this run, side by side and interleaved (:func:`attgym.benchmark.runner.run_side_by_side`),
and every speed-up divides two of those timings (docs/design.md §8). The fresh A*
paths are checked against the stored ones (a note names any instance that differs).

Prints the summary table and writes into ``--out`` (default ``./attgym-benchmark``) the
report (``report.md``, ``report.json``, ``performance_profile.png``,
``cost_scatter.png``, ``examples.png``) and every run under ``runs/``, all together:
they are written into a temporary folder and moved into place at the end
(:func:`attgym.io.staged_folder`), so an interrupted run leaves none of them. ``--limit N``
takes the first ``N`` instances (a quick check, e.g. in CI).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from typing import TYPE_CHECKING

from attgym.commands import _common as common
from attgym.commands import _scoring
from attgym.io import staged_folder

if TYPE_CHECKING:
    from attgym.benchmark.results import RunResult

ORDER = 25

_DESCRIPTION = """\
Run the benchmark on a suite: the shipped policies (the reference clone and the
from-scratch MaskablePPO, where present), the greedy,
rollout, beam and random baselines, and the stored A* runs, each scored against effort
A* with --cost (docs/design.md §8), with their gap to the stored best-known costs (C1).
Prints the summary table and writes the report (Markdown + JSON + PNG) and the runs
into --out.

examples:
  attgym benchmark
  attgym benchmark --suite paper --cost C2
  attgym benchmark --limit 3 --out /tmp/bench      # a quick check
  attgym benchmark --policy runs/ppo.npz           # add your policy to the table
"""


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``benchmark`` subcommand."""
    p = subparsers.add_parser(
        "benchmark",
        help="score the reference policy and the baselines on a suite; write the report",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--suite", default="test", help="suite name (default test)")
    p.add_argument(
        "--limit", type=int, default=None, metavar="N", help="only the first N instances"
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        default="attgym-benchmark",
        help="output folder (default ./attgym-benchmark)",
    )
    _scoring.add_cost_argument(p)
    p.add_argument(
        "--policy",
        action="append",
        default=[],
        metavar="PATH_OR_NAME",
        help="a further policy to score (repeatable; forms as in 'attgym evaluate')",
    )
    p.add_argument(
        "--no-baselines",
        action="store_true",
        help="skip greedy, rollout, rollout-feasible, beam and random (only --policy)",
    )
    p.add_argument("--seed", type=int, default=0, help="run and bootstrap seed (default 0)")
    p.add_argument("--examples", type=int, default=3, metavar="K", help="instances drawn")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="W",
        help="processes sharing the instances (default: the machine's cores); each "
        "instance's solvers run back to back in one of them, so speed-ups compare "
        "timings from one process",
    )
    p.add_argument(
        "--quiet", action="store_true", help="no progress (a bar on a terminal, else lines)"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Execute ``attgym benchmark``; returns the exit code."""
    from attgym.benchmark.references import (
        REFERENCE_SOLVERS,
        ReferenceNotFoundError,
        ResultsMismatchError,
        astar_solver_name,
        load_reference,
        reference_path,
    )
    from attgym.benchmark.report_text import format_table
    from attgym.benchmark.runner import run_side_by_side
    from attgym.commands.report import write
    from attgym.policies import (
        PPO_SCRATCH_POLICY_PATH,
        REFERENCE_POLICY_PATH,
        AStarPolicy,
        PolicyError,
        load_policy,
    )

    t0 = time.perf_counter()
    objective = _scoring.objective_from_args(args)
    suite = _scoring.suite_from_args(args.suite, args.limit)
    progress: bool | str = _scoring.progress_enabled(args.quiet) or (
        "lines" if not args.quiet else False
    )
    workers = (os.cpu_count() or 1) if args.workers is None else args.workers
    if workers < 1:
        raise common.CLIError(f"--workers {workers} must be >= 1")
    out = common.output_folder(args.out)

    ref_name = astar_solver_name("effort", objective=objective)

    specs: list[str] = []
    notes: list[str] = []
    if REFERENCE_POLICY_PATH.is_file():
        specs.append("reference")
    else:
        notes.append(
            f"no shipped reference policy at {REFERENCE_POLICY_PATH} (train one with the tools "
            "in training/ and export it as .npz); scored the baselines only"
        )
    if PPO_SCRATCH_POLICY_PATH.is_file():
        specs.append("ppo-scratch")
    if not args.no_baselines:
        specs += ["greedy", "rollout", "rollout-feasible", "beam", "random"]
    specs += list(args.policy)
    if not specs:
        raise common.CLIError("nothing to score: pass --policy or drop --no-baselines")

    try:
        pols = [load_policy(spec, seed=args.seed) for spec in specs]
    except PolicyError as exc:
        raise common.CLIError(f"--policy: {exc}") from None
    timed_astar = [AStarPolicy(*setting) for setting in REFERENCE_SOLVERS.values()]
    try:
        fresh = run_side_by_side(
            [*pols, *timed_astar],
            suite,
            seed=args.seed,
            progress=progress,
            workers=workers,
            objective=objective,
        )
    except PolicyError as exc:
        raise common.CLIError(f"--policy: {exc}") from None
    runs: list[RunResult] = fresh[: len(pols)]
    timing_reference = next(r for r in fresh[len(pols) :] if r.solver == ref_name)
    for run in fresh[len(pols) :]:
        notes += _scoring.check_against_stored(run, suite)
        if run is not timing_reference:
            runs.append(run)
    try:
        reference = load_reference(suite, ref_name)
        source = f"stored {reference_path(suite, ref_name)} (times from this run)"
    except (ReferenceNotFoundError, ResultsMismatchError):
        reference = timing_reference
        source = "computed in this run (no stored reference fits)"
    names = [r.solver for r in runs]
    if len(set(names)) != len(names):
        raise common.CLIError(f"two runs have the same solver name: {names}")

    try:  # the report and the runs appear together, once all are written
        with staged_folder(out) as stage:
            for r in runs:
                _scoring.save_run(r, stage / "runs" / f"{_scoring.safe_name(r.solver)}.json")
            _scoring.save_run(
                reference, stage / "runs" / f"{_scoring.safe_name(reference.solver)}.json"
            )
            if timing_reference is not reference:
                _scoring.save_run(
                    timing_reference,
                    stage / "runs" / f"{_scoring.safe_name(timing_reference.solver)}-timed.json",
                )
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # matplotlib layout notes
                staged = write(
                    stage,
                    runs,
                    reference,
                    objective,
                    examples=args.examples,
                    seed=args.seed,
                    timing_references=[timing_reference],
                )
            doc = json.loads(staged["json"].read_text(encoding="utf-8"))
    except KeyboardInterrupt:
        raise KeyboardInterrupt(
            f"the report set in {str(out)!r} (report.md, report.json, figures, runs/) is "
            "written whole or not at all; run the same command again"
        ) from None
    files = {k: out / p.relative_to(stage) for k, p in staged.items()}
    print(format_table([r["compare"] for r in doc["runs"]], _scoring.report_gaps(doc)))
    print(f"\nsuite {suite.name}-v{suite.version}, {len(suite)} instances; reference: {source}")
    for n in notes:
        print(f"note: {n}", file=sys.stderr)
    print("written:")
    for p in files.values():
        print(f"  {p}")
    print(f"  {out / 'runs'}/ ({len(runs) + 1} run files)")
    print(f"wall time {time.perf_counter() - t0:.1f} s")
    return 0

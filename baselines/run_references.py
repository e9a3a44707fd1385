"""Compute and store the A* references of benchmark suites (docs/design.md §8).

For each suite, four solvers (:data:`attgym.benchmark.references.REFERENCE_SOLVERS`):
``astar-metric``, ``astar-effort-C0``, ``astar-effort-C1`` and ``astar-effort-C2``
(eta = 0), all with ``feasibility="continuous"`` (every success is a feasible trajectory,
docs/design.md §6.5), and the paper's waypoint-only ``astar-effort-C1-waypoints``
(:data:`~attgym.benchmark.references.WAYPOINT_SOLVERS`, for the cost of feasibility), and
the best-known costs ``best-known-C1`` (:data:`~attgym.benchmark.references.BEST_KNOWN_SOLVERS`:
effort A* and a beam of width 64 over the same graph, each path improved by local
search, the cheapest feasible one; about 10x effort A*'s time). Each is written to
``<root>/<suite>-v<version>/<solver>.json`` (a :class:`attgym.benchmark.RunResult`:
attgym version, environment id, suite version, machine, and per instance its hash,
costs, search time, expansions and waypoints), and
``manifest.json`` beside them records the suite's seeds and instance hashes.

Existing results are reused: a solver whose file matches this attgym, environment and
suite version is not rerun, and an interrupted run resumes from its
``.partial.jsonl`` file. ``--fresh`` discards both and recomputes. A partial file with
a damaged line (a kill mid-write, bytes that are not UTF-8) keeps its valid lines before
it; the rest is dropped with a warning naming the line, and computed again. Ctrl-C stops
the run (exit 130) and says how many instances are saved for the resume; the worker
processes exit with the run, also when it is killed.

Usage::

    python -m baselines.run_references --suite test --workers 2
    python -m baselines.run_references --suite test --suite paper --fresh
    python -m baselines.run_references --suite test --ray           # a local Ray
    python -m baselines.run_references --suite test --ray auto      # this machine's cluster
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from attgym.benchmark import distributed
from attgym.benchmark.references import (
    BEST_KNOWN_SOLVERS,
    ENV_ID,
    PARTIAL_SUFFIX,
    REFERENCE_ETA,
    REFERENCE_SOLVERS,
    REFERENCES_ROOT,
    WAYPOINT_SOLVERS,
    ResultsMismatchError,
    RunInterrupted,
    reference_dir,
    run_astar,
    solver_setting,
)
from attgym.benchmark.results import RunResult, atomic_write_text
from attgym.scenarios import SUITES, get_suite
from attgym.scenarios.suites import SUITE_VERSIONS

#: Every stored solver, references first.
ALL_SOLVERS = (*REFERENCE_SOLVERS, *WAYPOINT_SOLVERS, *BEST_KNOWN_SOLVERS)

#: Layout version of ``manifest.json``.
MANIFEST_SCHEMA = 1


def manifest(suite_name: str, size: int | None, runs: dict[str, RunResult]) -> dict[str, Any]:
    """The content of ``manifest.json`` (deterministic given the stored runs)."""
    s = get_suite(suite_name, size)
    first = next(iter(runs.values()))
    return {
        "schema": MANIFEST_SCHEMA,
        "suite": s.manifest(),
        "env_id": ENV_ID,
        "env_version": int(ENV_ID.rsplit("-v", 1)[1]),
        "package_version": first.package_version,
        "eta": REFERENCE_ETA,
        "solvers": {
            name: {
                "method": solver_setting(name)[0],
                "cost": None if solver_setting(name)[0] == "metric" else solver_setting(name)[1],
                "eta": solver_setting(name)[2],
                "feasibility": solver_setting(name)[3],
                "file": f"{name}.json",
                "instances": len(run),
                "solved": sum(r.success for r in run.results),
                "feasible_solved": sum(
                    r.success and (r.min_margin_deg is None or r.min_margin_deg > 0.0)
                    for r in run.results
                ),
                "search_time_total_s": sum(r.wall_time_s for r in run.results),
                "created": run.created,
                "machine": run.machine,
            }
            for name, run in runs.items()
        },
        "regenerate": f"python -m baselines.run_references --suite {suite_name} --fresh",
    }


def run_suite(
    suite_name: str,
    *,
    solvers: Sequence[str],
    size: int | None = None,
    workers: int | None = None,
    root: Path = REFERENCES_ROOT,
    fresh: bool = False,
    progress: bool = True,
    ray: distributed.RayOptions | None = None,
) -> dict[str, tuple[RunResult, float, bool]]:
    """Compute (or reuse) one suite's references; solver -> (run, seconds, reused)."""
    s = get_suite(suite_name, size)
    folder = reference_dir(s, root)
    folder.mkdir(parents=True, exist_ok=True)
    out: dict[str, tuple[RunResult, float, bool]] = {}
    for name in solvers:
        method, cost, eta, feasibility = solver_setting(name)
        f = folder / f"{name}.json"
        reused = f.is_file() and not Path(str(f) + PARTIAL_SUFFIX).exists() and not fresh
        t0 = time.perf_counter()
        run = run_astar(
            s,
            method,
            cost,
            eta,
            workers=workers,
            progress=progress,
            out=f,
            resume=not fresh,
            ray=ray,
            feasibility=feasibility,
        )
        out[name] = (run, time.perf_counter() - t0, reused)
    # the manifest covers every stored solver of the suite
    stored = {
        name: RunResult.load(folder / f"{name}.json")
        for name in ALL_SOLVERS
        if (folder / f"{name}.json").is_file()
    }
    doc = manifest(suite_name, size, stored)
    text = json.dumps(doc, indent=1, allow_nan=False) + "\n"
    mf = folder / "manifest.json"
    if not mf.is_file() or mf.read_text(encoding="utf-8") != text:
        atomic_write_text(mf, text)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Command line; returns the exit code."""
    ap = argparse.ArgumentParser(
        prog="python -m baselines.run_references",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument(
        "--suite",
        action="append",
        choices=sorted(SUITES) + sorted(SUITE_VERSIONS),
        help="suite to compute (repeatable; default: test and paper)",
    )
    ap.add_argument("--size", type=int, default=None, help="instances (default: the suite's)")
    ap.add_argument(
        "--solvers",
        default=",".join(ALL_SOLVERS),
        help=f"comma-separated subset of {','.join(ALL_SOLVERS)} (default all)",
    )
    ap.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    ap.add_argument(
        "--root",
        type=Path,
        default=REFERENCES_ROOT,
        help=f"output root (default {REFERENCES_ROOT})",
    )
    ap.add_argument("--fresh", action="store_true", help="discard stored and partial results")
    distributed.add_ray_arguments(ap)
    ap.add_argument("--quiet", action="store_true", help="no progress bars")
    args = ap.parse_args(argv)
    solvers = [x.strip() for x in args.solvers.split(",") if x.strip()]
    bad = [x for x in solvers if x not in ALL_SOLVERS]
    if bad:
        ap.error(f"unknown solver(s) {bad}; choose from {list(ALL_SOLVERS)}")
    if args.workers is not None and args.workers < 1:
        ap.error(f"--workers {args.workers} must be >= 1")
    try:
        ray = distributed.options_from_args(args, args.workers)
        if ray is not None:
            distributed.ensure_connected(ray)  # one session for every suite and solver
    except ValueError as exc:
        ap.error(str(exc))
    except (distributed.RayUnavailableError, distributed.RayConnectError) as exc:
        print(f"run_references: {exc}", file=sys.stderr)
        return 2
    suites = args.suite or ["test", "paper"]
    t_all = time.perf_counter()
    for name in suites:
        try:
            done = run_suite(
                name,
                solvers=solvers,
                size=args.size,
                workers=args.workers,
                root=args.root,
                fresh=args.fresh,
                progress=not args.quiet,
                ray=ray,
            )
        except ResultsMismatchError as exc:
            print(f"run_references: {exc}", file=sys.stderr)
            return 2
        except KeyboardInterrupt as exc:
            detail = (
                str(exc)
                if isinstance(exc, RunInterrupted)
                else "the finished instances are saved; run the same command again to resume"
            )
            print(f"run_references: interrupted: {detail}", file=sys.stderr)
            return 130
        folder = reference_dir(get_suite(name, args.size), args.root)
        print(f"{folder}:")
        for solver, (run, secs, reused) in done.items():
            ok = sum(r.success for r in run.results)
            t = sorted(r.wall_time_s for r in run.results)
            print(
                f"  {solver:18s} {ok}/{len(run)} solved  wall {secs:7.1f} s  "
                f"search median {1e3 * t[len(t) // 2]:.1f} ms max {1e3 * t[-1]:.1f} ms"
                + ("  (reused)" if reused else "")
            )
            for r in run.results:
                if not r.success:
                    print(f"    {r.suite}[{r.index}] failed: {r.failure}")
    print(f"total wall time {time.perf_counter() - t_all:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

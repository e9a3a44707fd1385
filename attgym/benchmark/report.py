"""Benchmark reports: Markdown + JSON + PNG from stored runs (docs/design.md §8).

:func:`write_report` scores one or more solver runs against the A* reference with
:func:`attgym.benchmark.comparison.compare` and writes, atomically, into one folder:

==========================  ===========================================================
``report.md``               summary table, how to read it, provenance (seeds, versions,
                            machines)
``report.json``             every number of the report (strict JSON; undefined -> null)
``performance_profile.png``  share of instances within a cost ratio tau of A*
``cost_scatter.png``        policy cost against A* cost per instance (log-log)
``examples.png``            a few instances: each solver's path next to A*'s (optional)
==========================  ===========================================================

The table and ``report.md`` are :mod:`attgym.benchmark.report_text`'s, the figures
:mod:`attgym.benchmark.report_figures`'s; this module scores the runs and writes the set.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from attgym.benchmark.comparison import Comparison, Strata, compare
from attgym.benchmark.metrics import performance_profile
from attgym.benchmark.report_figures import (
    ExamplesArg,
    plot_examples,
    plot_profile,
    plot_scatter,
    profile_taus,
    resolve_examples,
)
from attgym.benchmark.report_text import report_markdown, timing_for
from attgym.benchmark.results import RunResult, atomic_write_text
from attgym.constants import DEFAULT_COST
from attgym.model.objective import Objective, trajectory_cost

__all__ = ["REPORT_SCHEMA_VERSION", "write_report"]

#: Version of the layout of ``report.json``.
REPORT_SCHEMA_VERSION = 1


def write_report(
    out_dir: str | os.PathLike[str],
    runs: Sequence[RunResult],
    reference: RunResult,
    cost: str | Objective = DEFAULT_COST,
    strata: Strata | None = None,
    examples: ExamplesArg | None = None,
    *,
    n_boot: int = 2000,
    alpha: float = 0.05,
    seed: int = 0,
    timing_references: Sequence[RunResult] = (),
    best_known: RunResult | None = None,
) -> dict[str, Path]:
    """Score runs against the reference and write the report files.

    Parameters
    ----------
    out_dir : path-like
        Folder for the files (created if missing). Every file is written atomically.
    runs : sequence of RunResult
        The solvers to score, with distinct ``solver`` names, on the reference's instances.
    reference : RunResult
        The A* reference run.
    cost : {"C0", "C1", "C2"} or Objective
        The cost compared (an objective's cost; default
        :data:`~attgym.constants.DEFAULT_COST`, ``"C1"``).
    strata : mapping or callable, optional
        Bootstrap strata (see :func:`attgym.benchmark.comparison.compare`), e.g.
        :func:`attgym.benchmark.comparison.wheel_cone_strata`.
    examples : sequence of Example, mapping or callable, optional
        Instances to draw in ``examples.png``:
        :class:`~attgym.benchmark.report_figures.Example` objects; a mapping
        ``{(suite, index): scenario or None}`` (paths from the runs' stored waypoints,
        :func:`~attgym.benchmark.report_figures.examples_from_runs`); or a callable
        ``f(runs, reference)`` returning ``Example`` objects. No file without it.
    n_boot, alpha, seed
        Bootstrap settings.
    timing_references : sequence of RunResult
        Runs of the reference solver timed side by side with the scored runs
        (:func:`attgym.benchmark.runner.run_side_by_side`): a run's speed-up divides the
        times of the one that shares its timing session; a run with none shows n/a
        (a stored reference's times are never divided by fresh ones).
    best_known : RunResult, optional
        The stored best-known costs of the instances
        (:data:`attgym.benchmark.references.BEST_KNOWN_SOLVERS`): the table then gives every
        solver's, the reference's included, gap to them, and ``report.json`` each run's
        ``best_known_compare`` (a comparison against them, without the per-instance
        list) and ``reference_best_known_compare``.

    Returns
    -------
    dict of str to Path
        ``"markdown"`` (report.md), ``"json"`` (report.json), ``"performance_profile"``,
        ``"cost_scatter"`` and, with examples, ``"examples"``.

    Raises
    ------
    ValueError
        Without runs, with duplicate solver names, an unknown cost, or runs on other
        instances than the reference (see :func:`attgym.benchmark.metrics.paired_costs`).
    """
    runs = list(runs)
    if not runs:
        raise ValueError("write_report needs at least one run to score")
    cost = trajectory_cost(cost, "a report")
    names = [r.solver for r in runs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"solver names must be distinct, repeated: {dup}")
    if reference.solver in names:
        raise ValueError(f"a run has the reference's solver name {reference.solver!r}")

    compares = [
        compare(
            r,
            reference,
            cost,
            strata,
            n_boot=n_boot,
            alpha=alpha,
            seed=seed,
            timing_reference=timing_for(r, timing_references),
        )
        for r in runs
    ]
    gaps: list[Comparison | None] | None = None
    reference_gap: Comparison | None = None
    if best_known is not None:
        gaps = [compare(r, best_known, cost, n_boot=n_boot, alpha=alpha, seed=seed) for r in runs]
        reference_gap = compare(reference, best_known, cost, n_boot=n_boot, alpha=alpha, seed=seed)
    ratios = {
        c.solver: np.array(
            [np.inf if i.ratio is None else i.ratio for i in c.instances], dtype=float
        )
        for c in compares
    }
    if any(r.size == 0 for r in ratios.values()):
        raise ValueError("the reference solved none of the instances: there is nothing to score")
    example_list = None if examples is None else resolve_examples(examples, runs, reference)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    taus = profile_taus(ratios)
    prof = performance_profile(ratios, taus)
    files: dict[str, Path] = {}
    success = {c.solver: c.success_rate.value for c in compares}
    files["performance_profile"] = plot_profile(
        out / "performance_profile.png", taus, prof, success, cost, reference.solver
    )
    files["cost_scatter"] = plot_scatter(out / "cost_scatter.png", compares, cost, reference.solver)
    if example_list is not None:
        files["examples"] = plot_examples(out / "examples.png", example_list)
    n_strata = compares[0].bootstrap["n_strata"]

    def prov(run: RunResult) -> dict[str, Any]:
        d = run.to_dict()
        d.pop("results")
        return d

    def brief(c: Comparison | None) -> dict[str, Any] | None:
        if c is None:
            return None
        d = c.to_dict()
        d["instances"] = []
        return d

    doc = {
        "schema": REPORT_SCHEMA_VERSION,
        "cost": cost,
        "suite": reference.suite,
        "suite_version": reference.suite_version,
        "reference": prov(reference),
        "timing_references": [prov(t) for t in timing_references],
        "runs": [
            {
                **prov(run),
                "compare": c.to_dict(),
                **({} if gaps is None else {"best_known_compare": brief(gaps[k])}),
            }
            for k, (run, c) in enumerate(zip(runs, compares, strict=True))
        ],
        "performance_profile": {
            "taus": [float(t) for t in taus],
            "rho": {k: [float(x) for x in v] for k, v in prof.items()},
        },
        "files": {k: p.name for k, p in files.items()},
    }
    if best_known is not None:
        doc["best_known"] = prov(best_known)
        doc["reference_best_known_compare"] = brief(reference_gap)
    files["json"] = atomic_write_text(
        out / "report.json", json.dumps(_jsonable(doc), indent=1, allow_nan=False) + "\n"
    )
    files["markdown"] = atomic_write_text(
        out / "report.md",
        report_markdown(
            compares,
            runs,
            reference,
            cost,
            files,
            n_strata,
            timing_references,
            gaps,
            reference_gap,
            best_known,
        ),
    )
    return files


def _jsonable(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x

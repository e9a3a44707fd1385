"""Scoring solvers against the A* reference: results, metrics and reports (docs/design.md §8).

Pure NumPy/SciPy/matplotlib; no RL framework is imported here, so results of any solver
(stable-baselines3 policies, heuristics, other planners) are scored the same way.

* :mod:`.results` - :class:`InstanceResult` (one solver on one instance) and
  :class:`RunResult` (one solver on one suite, with seeds, versions and the machine),
  strict-JSON round trip, atomic :meth:`RunResult.save`.
* :mod:`.runner` - :func:`run_policy` (and ``run_side_by_side``): policies over a suite,
  timed side by side.
* :mod:`.references` - :func:`run_astar` (resumable), :func:`load_reference` and
  :func:`get_reference`: the A* references stored with the package.
* :mod:`.metrics` - per-instance cost ratios C(policy) / C(A*) (:func:`cost_ratios`),
  :func:`iqm`, :func:`summary`, the stratified bootstrap
  (:func:`stratified_bootstrap_ci`) and :func:`performance_profile`.
* :mod:`.comparison` - :func:`compare`, which gathers everything a report shows about
  one policy against the reference into a typed ``Comparison``.
* :mod:`.report` - :func:`write_report` (``report.md``, ``report.json`` and PNG figures);
  :mod:`.report_text` - :func:`format_table` for the console and the text of
  ``report.md``; :mod:`.report_figures` - the figures (:class:`Example`).

Example
-------
>>> from attgym.benchmark import RunResult, compare, format_table, write_report
>>> ref = RunResult.load("baselines/test-astar-effort-C1.json")      # doctest: +SKIP
>>> pol = RunResult.load("runs/maskable_ppo-test.json")              # doctest: +SKIP
>>> print(format_table(compare(pol, ref, "C1")))                     # doctest: +SKIP
>>> write_report("reports/test", [pol], ref, cost="C1")              # doctest: +SKIP
"""

from __future__ import annotations

from attgym.benchmark.comparison import compare, wheel_cone_strata
from attgym.benchmark.metrics import (
    TIE_RTOL,
    PairedCosts,
    cost_ratios,
    feasible_success,
    iqm,
    paired_costs,
    performance_profile,
    stratified_bootstrap_ci,
    stratified_bootstrap_indices,
    summary,
)
from attgym.benchmark.references import (
    REFERENCE_SOLVERS,
    ReferenceNotFoundError,
    ResultsMismatchError,
    get_reference,
    load_reference,
    run_astar,
)
from attgym.benchmark.report import write_report
from attgym.benchmark.report_figures import Example, examples_from_runs
from attgym.benchmark.report_text import format_table
from attgym.benchmark.results import (
    RESULTS_SCHEMA_VERSION,
    InstanceResult,
    RunResult,
    atomic_write_bytes,
    atomic_write_text,
    machine_info,
)
from attgym.benchmark.runner import run_policy

__all__ = [
    "REFERENCE_SOLVERS",
    "RESULTS_SCHEMA_VERSION",
    "TIE_RTOL",
    "Example",
    "InstanceResult",
    "PairedCosts",
    "ReferenceNotFoundError",
    "ResultsMismatchError",
    "RunResult",
    "atomic_write_bytes",
    "atomic_write_text",
    "compare",
    "cost_ratios",
    "examples_from_runs",
    "feasible_success",
    "format_table",
    "get_reference",
    "iqm",
    "load_reference",
    "machine_info",
    "paired_costs",
    "performance_profile",
    "run_astar",
    "run_policy",
    "stratified_bootstrap_ci",
    "stratified_bootstrap_indices",
    "summary",
    "wheel_cone_strata",
    "write_report",
]

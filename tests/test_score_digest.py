"""Digests of what ``attgym benchmark`` scores: A* paths, costs and success flags.

Every solver of the benchmark (metric A*, effort A* on C0, C1 and C2 at two
regeneration efficiencies, the paper's waypoint-only rule, a margin, beam search, the
best-known search, the greedy heuristic and the shipped reference policy through the
environment) runs on the first instances of the ``test`` suite and on a paper case.
Each case hashes the integers (node paths, expansions, steps) exactly and the costs
and margins quantised to 30 mantissa bits (about 1e-9 relative), so the digests are
the same on every CPU. A change to how an objective reaches the searches, the
environment or the runner must leave every one of them unchanged. Run
``python -m tests.test_score_digest`` to print them.
"""

from __future__ import annotations

import hashlib
import sys
import warnings
from typing import Any

import numpy as np
import pytest

from attgym.benchmark.runner import run_side_by_side
from attgym.planning import ConstraintViolationWarning, PlanningError, plan
from attgym.policies import AStarPolicy
from attgym.scenarios import get_suite, paper_case

#: Instances of the ``test`` suite in the runner cases.
N_TEST = 6

#: plan() settings of the direct cases: name -> keyword arguments (every cost explicit;
#: ``"default"`` is metric A*, whose path no cost changes).
PLANS: dict[str, dict[str, Any]] = {
    "default": {},
    "metric": {"method": "metric", "cost": "C0"},
    "metric-waypoints": {"method": "metric", "cost": "C0", "feasibility": "waypoints"},
    "effort-C0": {"method": "effort", "cost": "C0"},
    "effort-C1": {"method": "effort", "cost": "C1"},
    "effort-C2": {"method": "effort", "cost": "C2", "eta": 0.0},
    "effort-C2-eta0.5": {"method": "effort", "cost": "C2", "eta": 0.5},
    "effort-C1-waypoints": {"method": "effort", "cost": "C1", "feasibility": "waypoints"},
    "effort-C1-margin0.5": {"method": "effort", "cost": "C1", "margin_deg": 0.5},
    "beam-C1": {"method": "beam", "cost": "C1"},
    "beam4-C2": {"method": "beam", "cost": "C2", "eta": 0.25, "beam_width": 4},
    "best16-C1": {"method": "best", "cost": "C1", "beam_width": 16},
}

#: Runner solvers of the side-by-side case (A* as policies, a heuristic, the shipped policy).
#: A* solvers search C2 at the run's eta.
RUNNER_SOLVERS: tuple[Any, ...] = (
    ("metric", "C1", "continuous"),
    ("effort", "C0", "continuous"),
    ("effort", "C1", "continuous"),
    ("effort", "C2", "continuous"),
    ("effort", "C1", "waypoints"),
    ("beam", "C1", "continuous"),
    "greedy",
    "reference",
)

#: Runner cases: name -> (the environment's reward cost, the run's eta).
RUNS: dict[str, tuple[str, float]] = {"test-C1": ("C1", 0.0), "test-C2-eta0.5": ("C2", 0.5)}

#: Quantised digests (see the module docstring), recorded before the objective was
#: one object from the command line to the kernels.
DIGESTS: dict[str, str] = {
    "plan/paper-a": "eb310448c121316d",
    "plan/paper-c": "297499a8f82937c4",
    "plan/test": "c991b9aae9112ecb",
    "runner/test-C1": "6dc3acfd325bd412",
    "runner/test-C2-eta0.5": "49e0e0bb72df4443",
}


def _quantised(x: Any, bits: int = 30) -> bytes:
    """Mantissas rounded to ``bits`` bits, with the exponents (``inf``/``nan`` as flags)."""
    a = np.atleast_1d(np.asarray(x, dtype=np.float64))
    finite = np.isfinite(a)
    m, e = np.frexp(np.where(finite & (np.abs(a) >= 1e-9), a, 0.0))
    q = np.stack([np.round(m * 2.0**bits).astype(np.int64), e.astype(np.int64)])
    return (
        q.tobytes()
        + np.where(finite, 0, np.where(np.isnan(a), 1, np.sign(a) + 2)).astype(np.int64).tobytes()
    )


def _feed(h: Any, *values: Any) -> None:
    for v in values:
        if v is None:
            h.update(b"N")
        elif isinstance(v, (bool, np.bool_)):
            h.update(b"T" if v else b"F")
        elif isinstance(v, str):
            h.update(v.encode() + b"\0")
        elif isinstance(v, (int, np.integer)):
            h.update(b"i" + int(v).to_bytes(8, "little", signed=True))
        elif isinstance(v, np.ndarray) and v.dtype.kind in "iu":
            h.update(np.ascontiguousarray(v, dtype=np.int64).tobytes())
        else:
            h.update(_quantised(v))


def _plan_digest(h: Any, sc: Any) -> None:
    for name, kw in PLANS.items():
        _feed(h, name)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ConstraintViolationWarning)
                p = plan(sc, **kw)
        except PlanningError as exc:
            _feed(h, "fail", type(exc).__name__)
            continue
        _feed(h, p.method, p.cost, p.feasibility, p.node_path, p.expansions, p.evaluations)
        _feed(h, *(p.costs[k] for k in ("C0", "C1", "C2")), p.search_cost, p.path_length)
        _feed(h, p.eta, p.margin_deg, p.min_margin_deg, p.compliant, p.feasible)


def _runner_digest(h: Any, run_case: str) -> None:
    cost, eta = RUNS[run_case]
    suite = get_suite("test", N_TEST)
    pols: list[Any] = []
    for s in RUNNER_SOLVERS:
        if isinstance(s, str):
            pols.append(s)
        else:
            method, c, feas = s
            pols.append(AStarPolicy(method, c, eta=eta, feasibility=feas))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        runs = run_side_by_side(pols, suite, cost=cost, progress=False, seed=3, eta=eta)
    for run in runs:
        _feed(h, run.solver, run.suite, run.suite_version)
        for r in run.results:
            _feed(h, r.index, r.instance_hash, r.success, r.failure, r.steps, r.expansions)
            _feed(h, *(r.costs.get(k) for k in ("C0", "C1", "C2")), r.min_margin_deg)
            wp = None if r.waypoints is None else np.asarray(r.waypoints, dtype=np.float64)
            _feed(h, wp)


def digest(case: str) -> str:
    """sha256 (16 hex digits) of one case."""
    h = hashlib.sha256()
    kind, what = case.split("/")
    if kind == "plan":
        if what == "test":
            for sc in get_suite("test", N_TEST):
                _plan_digest(h, sc)
        else:
            _plan_digest(h, paper_case(what.split("-")[1]))
    else:
        _runner_digest(h, what)
    return h.hexdigest()[:16]


@pytest.mark.parametrize("case", sorted(DIGESTS))
def test_scores_unchanged(case: str) -> None:
    """Paths, costs and success flags of every benchmarked solver, as recorded."""
    assert digest(case) == DIGESTS[case]


if __name__ == "__main__":
    for c in DIGESTS:
        print(f'    "{c}": "{digest(c)}",', flush=True)
    sys.exit(0)

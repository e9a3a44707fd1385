"""The suite runners: resumable A* references, version checks, policy episodes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import attgym.benchmark.runner as runner
from attgym.benchmark.references import (
    PARTIAL_SUFFIX,
    REFERENCE_SOLVERS,
    ReferenceNotFoundError,
    ResultsMismatchError,
    load_reference,
    reference_path,
    run_astar,
)
from attgym.benchmark.results import InstanceResult, RunResult
from attgym.benchmark.runner import run_policy
from attgym.policies import AStarPolicy
from attgym.scenarios import get_suite


class Interrupt(Exception):
    """Stands in for a kill after k instances."""


def _strip(run: RunResult) -> list[dict]:
    return [r.to_dict() | {"wall_time_s": None} for r in run.results]


@pytest.fixture(scope="module")
def suite4():
    return get_suite("test", 4)


@pytest.fixture(scope="module")
def uninterrupted(suite4):
    return run_astar(suite4, "effort", "C1", workers=1, progress=False)


def test_interrupted_run_resumes_to_the_same_result(tmp_path, suite4, uninterrupted):
    out = tmp_path / "ref.json"
    partial = Path(str(out) + PARTIAL_SUFFIX)
    seen: list[int] = []

    def kill_after_two(r: InstanceResult) -> None:
        seen.append(r.index)
        if len(seen) == 2:
            raise Interrupt

    with pytest.raises(Interrupt):
        run_astar(
            suite4, "effort", "C1", workers=1, progress=False, out=out, on_result=kill_after_two
        )
    assert not out.exists()
    lines = partial.read_text().splitlines()
    assert len(lines) == 3 and json.loads(lines[0])["attgym_partial"] == 1
    # a torn write (the kill hit mid-line) is dropped, not an error
    with open(partial, "a") as f:
        f.write('{"suite": "test", "ind')
    again: list[int] = []
    res = run_astar(
        suite4,
        "effort",
        "C1",
        workers=1,
        progress=False,
        out=out,
        on_result=lambda r: again.append(r.index),
    )
    assert sorted(again) == [2, 3]  # only the unfinished instances were planned
    assert not partial.exists() and out.exists()
    assert _strip(res) == _strip(uninterrupted)
    assert _strip(RunResult.load(out)) == _strip(uninterrupted)
    # a rerun reuses the final file: nothing is planned
    third: list[int] = []
    res3 = run_astar(
        suite4,
        "effort",
        "C1",
        workers=1,
        progress=False,
        out=out,
        on_result=lambda r: third.append(1),
    )
    assert third == [] and _strip(res3) == _strip(uninterrupted)


def test_parallel_equals_serial(suite4):
    par = run_astar(suite4, "metric", workers=2, progress=False)
    ser = run_astar(suite4, "metric", workers=1, progress=False)
    assert par.solver == "astar-metric"
    assert [r.index for r in par.results] == [0, 1, 2, 3]
    assert _strip(par) == _strip(ser)


def _interrupted_partial(tmp_path: Path, suite) -> tuple[Path, Path]:
    out = tmp_path / "m.json"

    def stop(r: InstanceResult) -> None:
        raise Interrupt

    with pytest.raises(Interrupt):
        run_astar(suite, "metric", workers=1, progress=False, out=out, on_result=stop)
    return out, Path(str(out) + PARTIAL_SUFFIX)


@pytest.mark.parametrize(
    ("field", "value"),
    [("package_version", "0.0.1"), ("env_id", "attgym/ConstrainedSlew-v9"), ("suite_version", 99)],
)
def test_partial_from_another_version_is_refused(tmp_path, suite4, field, value):
    out, partial = _interrupted_partial(tmp_path, suite4)
    lines = partial.read_text().splitlines()
    head = json.loads(lines[0])
    head[field] = value
    partial.write_text("\n".join([json.dumps(head), *lines[1:]]) + "\n")
    with pytest.raises(ResultsMismatchError, match=rf"{field}.*--fresh"):
        run_astar(suite4, "metric", workers=1, progress=False, out=out)
    # --fresh (resume=False) starts over
    res = run_astar(suite4, "metric", workers=1, progress=False, out=out, resume=False)
    assert len(res) == 4 and not partial.exists()


def test_partial_of_another_solver_or_instance_is_refused(tmp_path, suite4):
    out, partial = _interrupted_partial(tmp_path, suite4)
    with pytest.raises(ResultsMismatchError, match="solver"):
        run_astar(suite4, "effort", "C0", workers=1, progress=False, out=out)
    lines = partial.read_text().splitlines()
    rec = json.loads(lines[1])
    rec["instance_hash"] = "0" * 16
    partial.write_text("\n".join([lines[0], json.dumps(rec)]) + "\n")
    with pytest.raises(ResultsMismatchError, match="hash"):
        run_astar(suite4, "metric", workers=1, progress=False, out=out)


def test_final_file_from_another_version_is_refused(tmp_path, suite4):
    out = tmp_path / "m.json"
    run = run_astar(suite4, "metric", workers=1, progress=False, out=out)
    d = run.to_dict()
    d["package_version"] = "9.9.9"
    out.write_text(json.dumps(d))
    with pytest.raises(ResultsMismatchError, match=r"package_version.*9\.9\.9"):
        run_astar(suite4, "metric", workers=1, progress=False, out=out)


def test_planner_failure_is_a_failed_result(monkeypatch, suite4):
    import attgym.planning as planning

    def failing_plan(scenario, **kw):
        raise planning.ExpansionLimitError("hit the expansion cap of 5", 5, 5)

    monkeypatch.setattr(planning, "plan", failing_plan)
    res = run_astar(suite4, "effort", "C1", workers=1, progress=False)
    assert res.success_rate == 0.0
    for r in res.results:
        assert (
            not r.success and r.failure == "error: ExpansionLimitError: hit the expansion cap of 5"
        )


def test_stored_references_ship_and_match():
    for name in ("test", "hard", "val", "paper"):
        s = get_suite(name)
        mf = json.loads((reference_path(s, "x").parent / "manifest.json").read_text())
        assert mf["suite"]["seeds"] == list(s.seeds)
        assert mf["suite"]["hashes"] == list(s.hashes())
        assert mf["env_id"] == "attgym/ConstrainedSlew-v0"
        for solver in REFERENCE_SOLVERS:
            ref = load_reference(s, solver)
            # feasible references: the failures are instances without a feasible trajectory
            assert len(ref) == len(s) and ref.success_rate >= 0.94
            assert all(
                "InfeasibleTrajectoryError" in (r.failure or "")
                for r in ref.results
                if not r.success
            )
            assert mf["solvers"][solver]["instances"] == len(s)
            assert mf["solvers"][solver]["feasibility"] == "continuous"
        wp = load_reference(s, "astar-effort-C1-waypoints")
        assert wp.success_rate == 1.0
        assert mf["solvers"]["astar-effort-C1-waypoints"]["feasibility"] == "waypoints"
    small = load_reference(get_suite("test", 3), "astar-effort-C1")
    assert [r.index for r in small.results] == [0, 1, 2]


def test_load_reference_errors(tmp_path, suite4):
    with pytest.raises(ReferenceNotFoundError, match=r"baselines\.run_references"):
        load_reference(suite4, "astar-effort-C1", root=tmp_path)
    src = reference_path(suite4, "astar-metric")
    d = json.loads(src.read_text())
    d["package_version"] = "0.0.0"
    dst = reference_path(suite4, "astar-metric", tmp_path)
    dst.parent.mkdir(parents=True)
    dst.write_text(json.dumps(d))
    with pytest.raises(ResultsMismatchError, match="package_version"):
        load_reference(suite4, "astar-metric", root=tmp_path)


def test_run_policy_failure_reasons(suite4):
    def masked(obs, mask, env):
        return int(np.flatnonzero(~mask)[0])  # always a masked action

    res = run_policy(masked, suite4, progress=False)
    for r in res.results:
        assert not r.success and r.failure.startswith("error: InvalidActionError")
        assert r.costs == {}

    class BackAndForth:
        def __call__(self, obs, mask, env):
            path = env.node_path
            # from the start go to the first neighbour, then straight back, forever
            if len(path) >= 2 and env.node != path[-2]:
                from attgym.scenarios.sampling import endpoint_grid

                grid, _, _ = endpoint_grid(env.scenario)
                t = grid.slot_targets(env.node)
                return int(np.flatnonzero((t == path[-2]) & mask)[0])
            return int(np.flatnonzero(mask)[0])

    s2 = get_suite("test", 2)
    res = run_policy(BackAndForth(), s2, progress=False)
    assert any(r.failure == "truncated" for r in res.results)
    for r in res.results:
        if not r.success:
            assert r.failure == "truncated" and r.steps == 4 * (s2[r.index].N - 1)


def test_instance_seed_is_order_free():
    assert runner.instance_seed(0, 5) == runner.instance_seed(0, 5)
    assert runner.instance_seed(0, 5) != runner.instance_seed(1, 5)
    assert runner.instance_seed(0, 5) != runner.instance_seed(0, 6)


#: Instances re-planned from every stored suite (spread over each suite).
CURRENT_CHECK = {
    "test": (0, 1, 2, 999, 1999),
    "hard": (0, 150, 299),
    "val": (0, 299),
    "paper": (0, 1, 2, 3),
}


@pytest.mark.parametrize("solver", list(REFERENCE_SOLVERS))
@pytest.mark.parametrize("suite_name", list(CURRENT_CHECK))
def test_stored_references_are_current(solver, suite_name):
    """The shipped references equal what this code computes, node for node.

    Paths and expansions are promised on every machine (docs/design.md §6.4);
    costs to rounding. If this fails after a change to the planner, the costs or the
    sampler, regenerate: python -m baselines.run_references --fresh
    """
    s = get_suite(suite_name)
    stored = load_reference(s, solver).by_key()
    method, cost, eta = REFERENCE_SOLVERS[solver]
    idx = CURRENT_CHECK[suite_name]
    (now,) = runner.run_side_by_side(
        [AStarPolicy(method, cost, eta)], s, progress=False, eta=eta, indices=idx
    )
    assert len(now.results) == len(idx) and now.solver == solver
    for b in now.results:
        a = stored[b.key]
        assert a.waypoints == b.waypoints, "regenerate: python -m baselines.run_references --fresh"
        assert a.expansions == b.expansions
        for k in ("C0", "C1", "C2"):
            assert a.costs[k] == pytest.approx(b.costs[k], rel=1e-9)


def _comparable(run: RunResult) -> list[tuple[object, ...]]:
    return [
        (r.index, r.success, r.costs, r.waypoints, r.min_margin_deg, r.steps, r.failure)
        for r in run.results
    ]


def test_side_by_side_workers_give_the_same_results(capsys: pytest.CaptureFixture[str]) -> None:
    """Two processes sharing the instances: the same results, in order; progress lines."""
    s = get_suite("test", 24)
    pols = ["greedy", "rollout-feasible", AStarPolicy("metric", "C1", 0.0)]
    one = runner.run_side_by_side(pols, s, progress=False, indices=range(4, 24))
    two = runner.run_side_by_side(pols, s, progress="lines", indices=range(4, 24), workers=2)
    assert [r.solver for r in one] == [r.solver for r in two]
    for a, b in zip(one, two, strict=True):
        assert _comparable(a) == _comparable(b)
        assert [r.index for r in b.results] == list(range(4, 24))
    assert two[0].timing["session"] == two[2].timing["session"]
    out = capsys.readouterr().out
    assert "test-v2, 3 solvers: 20/20 instances" in out
    with pytest.raises(ValueError, match="workers=0 must be a positive integer"):
        runner.run_side_by_side(pols, s, workers=0)


def test_scoring_a_repeated_path_reuses_its_costs() -> None:
    """Equal paths of one instance are evaluated once, with the same costs."""
    from attgym.benchmark import tasks

    s = get_suite("test", 3)
    (run,) = runner.run_side_by_side([AStarPolicy("metric", "C1", 0.0)], s, progress=False)
    r = run.results[1]
    wp = np.asarray(r.waypoints)
    tasks._SCORES.clear()
    first = tasks._evaluation(s[1], 0.0, wp)
    assert len(tasks._SCORES) == 1
    assert tasks._evaluation(s[1], 0.0, wp.copy()) is first
    assert first[0] == r.costs
    assert tasks._evaluation(s[1], 0.5, wp) is not first  # another eta: scored anew

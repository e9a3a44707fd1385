"""Benchmark reports: files, table rows, JSON numbers, figures (docs/design.md §8)."""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from attgym.benchmark import (
    Example,
    RunResult,
    compare,
    examples_from_runs,
    format_table,
    write_report,
)
from attgym.scenarios import paper_case
from tests.test_metrics import REF, policy_run, reference_run

PNG = b"\x89PNG\r\n\x1a\n"
FILES = {"report.md", "report.json", "performance_profile.png", "cost_scatter.png", "examples.png"}


@pytest.fixture(scope="module")
def runs() -> tuple[RunResult, RunResult, RunResult]:
    ref = reference_run(30)
    rng = np.random.default_rng(0)
    ppo = policy_run(
        ref,
        "maskable_ppo:reference",
        factor=rng.lognormal(math.log(1.1), 0.05, 30),
        failed=[3, 9],
        speedup=40.0,
        margins={4: -1.5},
    )
    greedy = policy_run(ref, "greedy", factor=1.3, failed=[1, 2, 3, 4], speedup=500.0)
    # the policies and a run of the reference solver timed side by side in one session
    session = {"session": "abc123", "protocol": "interleaved (test)"}
    ppo, greedy = (dataclasses.replace(r, timing=session) for r in (ppo, greedy))
    return ref, ppo, greedy


def timed(ref: RunResult, like: RunResult) -> RunResult:
    """The reference run as if timed in ``like``'s session."""
    return dataclasses.replace(ref, timing=like.timing)


def scenario_example() -> Example:
    sc = paper_case("a")
    s0, s1 = np.array(sc.sigma_start), np.array(sc.sigma_goal)
    paths = {
        REF: np.array([s0, (s0 + s1) / 2, s1]),
        "ppo": np.array([s0, (s0 + s1) / 2 + 0.05, s1]),
    }
    return Example("paper[a]", paths, sc, REF)


@pytest.fixture(scope="module")
def report(tmp_path_factory, runs) -> tuple[dict[str, Path], list[Any]]:
    """One full report (with examples from a callable), written once for several tests."""
    ref, ppo, greedy = runs
    calls: list[Any] = []

    def pick(rs, reference):
        calls.append(([r.solver for r in rs], reference.solver))
        return [*examples_from_runs(rs, reference, {("test", 0): None}), scenario_example()]

    out = tmp_path_factory.mktemp("rep") / "nested" / "dir"
    files = write_report(
        out,
        [ppo, greedy],
        ref,
        cost="C1",
        examples=pick,
        n_boot=200,
        seed=3,
        timing_references=[timed(ref, ppo)],
    )
    return files, calls


def _strict_json(path: os.PathLike[str]) -> dict:
    def bad(c: str) -> None:
        raise AssertionError(f"non-strict JSON token {c}")

    return json.loads(Path(path).read_text(encoding="utf-8"), parse_constant=bad)


def _cells(row: str) -> list[str]:
    return [c.strip() for c in row.strip().strip("|").split("|")]


def test_write_report_produces_all_files(report):
    files, calls = report
    assert set(files) == {"markdown", "json", "performance_profile", "cost_scatter", "examples"}
    assert {p.name for p in files.values()} == FILES
    folder = files["markdown"].parent
    assert set(os.listdir(folder)) == FILES  # nothing else, in particular no temp files
    for key in ("performance_profile", "cost_scatter", "examples"):
        data = files[key].read_bytes()
        assert data.startswith(PNG) and len(data) > 5000
    assert calls == [(["maskable_ppo:reference", "greedy"], REF)]


def test_markdown_has_the_table_rows_and_provenance(report, runs):
    ref, ppo, _ = runs
    md = report[0]["markdown"].read_text()
    rows = [ln for ln in md.splitlines() if ln.startswith("| ")]
    header = rows[0]
    for col in ("success", "mean ratio [95% CI]", "median ratio [95% CI]", "IQM ratio [95% CI]",
                "beats A*", "median planning time", "speed-up vs A*", "violations"):  # fmt: skip
        assert col in header
    c_ppo = compare(ppo, ref, "C1", n_boot=200, seed=3, timing_reference=timed(ref, ppo))
    cells = _cells(next(r for r in rows if r.startswith("| maskable_ppo:reference |")))
    # instance 4 reaches the goal through a curve 1.5 deg into a cone: a failure (feasible
    # success, docs/design.md §8.4), reported with its depth
    assert cells[1] == "90.0% (27/30)"
    assert cells[-1].startswith("1 (") and cells[-1].endswith("-1.5 deg")
    for j, name in ((2, "mean"), (3, "median"), (4, "iqm")):
        blk = c_ppo["ratio"][name]
        assert cells[j] == f"{blk['value']:.3f} [{blk['ci'][0]:.3f}, {blk['ci'][1]:.3f}]"
    assert cells[7] == "40x"
    assert cells[8] == "1 (3.6%), -1.5 deg"  # one violation among 28 reaching the goal
    g = _cells(next(r for r in rows if r.startswith("| greedy |")))
    assert g[1] == "86.7% (26/30)" and g[3] == "1.300 [1.300, 1.300]"
    assert g[5] == "0.0%" and g[7] == "500x"
    assert any(r.startswith(f"| {REF} (reference) |") for r in rows)
    # provenance: seeds, versions, machine
    assert "Bootstrap: 200 resamples, seed 3, alpha 0.05, one stratum" in md
    assert ppo.machine["cpu"] in md and ppo.package_version in md and "test-v1" in md
    prov = [_cells(r) for r in rows if r.startswith("| maskable_ppo:reference | test-v1")]
    assert prov and prov[0][4] == str(ppo.seed) and prov[0][5] == ppo.created
    assert "How to read this" in md
    for name in ("performance_profile.png", "cost_scatter.png", "examples.png"):
        assert f"]({name})" in md
    assert "## Timing" in md and "Session `abc123`" in md and "interleaved (test)" in md


def test_report_without_a_timing_session_shows_no_speedup(tmp_path, runs):
    ref, ppo, greedy = runs
    files = write_report(tmp_path, [ppo, greedy], ref, n_boot=20)
    md = files["markdown"].read_text()
    rows = [_cells(r) for r in md.splitlines() if r.startswith("| ")]
    ppo_row = next(r for r in rows if r[0] == "maskable_ppo:reference")
    ref_row = next(r for r in rows if r[0] == f"{REF} (reference)")
    assert ppo_row[7] == "n/a" and ref_row[6] == "n/a" and ref_row[7] == "n/a"
    assert "Not timed beside A*" in md and "never a fresh time by a stored one" in md


def test_report_json_holds_the_numbers(tmp_path, runs):
    ref, ppo, greedy = runs
    files = write_report(tmp_path, [ppo, greedy], ref, cost="C0", n_boot=200)
    assert "examples" not in files and not (tmp_path / "examples.png").exists()
    doc = _strict_json(files["json"])
    assert doc["cost"] == "C0" and doc["suite"] == "test" and doc["suite_version"] == 1
    assert doc["reference"]["solver"] == REF and "machine" in doc["reference"]
    assert [r["solver"] for r in doc["runs"]] == ["maskable_ppo:reference", "greedy"]
    assert doc["runs"][0]["seed"] == ppo.seed
    expect = compare(ppo, ref, "C0", n_boot=200)
    got = doc["runs"][0]["compare"]
    assert got["ratio"] == expect["ratio"]
    assert got["success_rate"] == expect["success_rate"]
    assert got["instances"][3]["ratio"] is None  # a failure is null, not Infinity
    rho = doc["performance_profile"]["rho"]["greedy"]
    assert len(rho) == len(doc["performance_profile"]["taus"])
    assert max(rho) == pytest.approx(26 / 30) and np.all(np.diff(rho) >= 0)
    md = files["markdown"].read_text()
    assert f"the reference `{REF}` optimises C1, but the ratios compare C0" in md


def test_examples_from_runs_uses_the_stored_waypoints(runs):
    ref, ppo, greedy = runs
    ex = examples_from_runs([ppo, greedy], ref, {("test", 3): None, ("test", 5): "sc"})
    assert [e.title for e in ex] == ["test[3]", "test[5]"]
    assert list(ex[0].paths) == [REF]  # both policies failed test[3]
    assert list(ex[1].paths) == [REF, "maskable_ppo:reference", "greedy"]
    assert ex[1].paths["greedy"] == greedy.by_key()[("test", 5)].waypoints
    assert ex[1].scenario == "sc" and ex[1].reference == REF


def test_format_table(runs):
    ref, ppo, greedy = runs
    t = timed(ref, ppo)
    cs = [
        compare(ppo, ref, "C1", n_boot=100, timing_reference=t),
        compare(greedy, ref, "C1", n_boot=100, timing_reference=t),
    ]
    lines = format_table(cs).splitlines()
    assert lines[0] == f"C1 cost ratio vs {REF} on test-v1"
    assert lines[1].startswith("solver") and "IQM ratio [95% CI]" in lines[1]
    assert lines[3].startswith("maskable_ppo:reference") and lines[4].startswith("greedy")
    assert "1.300 [1.300, 1.300]" in lines[4] and "500x" in lines[4]
    assert len({len(ln) for ln in lines[1:3]}) == 1  # aligned columns
    assert format_table(cs[0]).splitlines()[3].startswith("maskable_ppo:reference")


def test_policy_equal_to_reference_table():
    ref = reference_run(10)
    line = format_table(compare(policy_run(ref, "copy", factor=1.0), ref, "C1", n_boot=50))
    row = line.splitlines()[3].split()
    assert row[0] == "copy" and row.count("1.000") == 3 and "0.0%" in row


def test_write_report_argument_checks(tmp_path, runs):
    ref, ppo, _ = runs
    with pytest.raises(ValueError, match="at least one run"):
        write_report(tmp_path, [], ref)
    with pytest.raises(ValueError, match="distinct"):
        write_report(tmp_path, [ppo, ppo], ref)
    with pytest.raises(ValueError, match="reference's solver name"):
        write_report(tmp_path, [ref], ref)
    with pytest.raises(ValueError, match="cost must be"):
        write_report(tmp_path, [ppo], ref, cost="C4")
    with pytest.raises(ValueError, match="hashes disagree"):
        write_report(tmp_path, [ppo], reference_run(30, seed=9), n_boot=10)
    with pytest.raises(TypeError, match="Example"):
        write_report(tmp_path, [ppo], ref, n_boot=10, examples=lambda rs, r: ["x"])
    assert os.listdir(tmp_path) == []  # nothing written on an error

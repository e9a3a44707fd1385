"""``attgym benchmark``, ``attgym evaluate`` and ``attgym report`` end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest

import attgym.benchmark.references as references
from attgym.cli import main

PNGS = ("performance_profile.png", "cost_scatter.png", "examples.png")


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    rc = main(["benchmark", "--limit", "3", "--out", str(out), "--quiet"])
    return rc, out


def test_benchmark_limit_3_writes_the_report(bench, capsys):
    rc, out = bench
    assert rc == 0
    for f in ("report.md", "report.json", *PNGS):
        assert (out / f).is_file() and (out / f).stat().st_size > 0, f
    for f in PNGS:
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads((out / "report.json").read_text())
    assert doc["suite"] == "test" and doc["cost"] == "C1"
    assert doc["reference"]["solver"] == "astar-effort-C1"
    solvers = [r["solver"] for r in doc["runs"]]
    assert {"greedy", "random", "astar-metric", "astar-effort-C0", "astar-effort-C2"} <= set(
        solvers
    )
    for r in doc["runs"]:
        assert r["compare"]["n_instances"] == 3
    greedy = next(r for r in doc["runs"] if r["solver"] == "greedy")["compare"]
    assert greedy["success_rate"]["value"] == 1.0
    assert (out / "runs" / "greedy.json").is_file()
    md = (out / "report.md").read_text()
    assert "| greedy |" in md and "astar-effort-C1" in md
    # every speed-up divides two timings of this run: A* was timed beside the policies
    timed = json.loads((out / "runs" / "astar-effort-C1-timed.json").read_text())
    session = timed["timing"]["session"]
    assert {r["timing"]["session"] for r in doc["runs"]} == {session}
    assert doc["reference"].get("timing") is None  # the stored reference: costs only
    for r in doc["runs"]:
        assert r["compare"]["wall_time_s"]["speedup_median"] is not None
        assert r["compare"]["wall_time_s"]["timing"]["session"] == session
    assert "## Timing" in md and "ABBA" in md


def test_evaluate_the_reference_itself_scores_ratio_one(tmp_path, capsys):
    rc = main(
        ["evaluate", "--policy", "astar", "--suite", "test", "--limit", "3", "--out", str(tmp_path)]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "astar-effort-C1" in text and "stored" in text
    cmp = json.loads((tmp_path / "astar-effort-C1-test-v2-compare.json").read_text())
    assert cmp["success_rate"]["value"] == 1.0
    # the same paths; costs only to rounding (the stored reference may come from another CPU)
    assert cmp["ratio"]["median"]["value"] == pytest.approx(1.0, abs=1e-12)
    assert cmp["ratio"]["mean"]["value"] == pytest.approx(1.0, abs=1e-12)
    assert cmp["beats"]["value"] == 0.0 and cmp["ties"]["value"] == 1.0
    run = json.loads((tmp_path / "astar-effort-C1-test-v2.json").read_text())
    assert len(run["results"]) == 3
    # A* is its own timing reference: a speed-up of exactly 1, no second A* run
    assert cmp["wall_time_s"]["speedup_median"] == 1.0
    assert not (tmp_path / "astar-effort-C1-timed-test-v2.json").exists()
    assert not (tmp_path / "reference").exists()  # the stored reference was used


def test_evaluate_npz_then_report(tmp_path, bench, capsys):
    rng = np.random.default_rng(0)
    f = tmp_path / "tiny.npz"
    np.savez(
        f,
        W0=rng.normal(size=(8, 229)),
        b0=np.zeros(8),
        Wout=rng.normal(size=(52, 8)),
        bout=np.zeros(52),
        activation=np.array("relu"),
        obs_dim=np.array(229),
        n_actions=np.array(52),
        env_id=np.array("attgym/ConstrainedSlew-v0"),
        env_kwargs_json=np.array("{}"),
        algo=np.array("test"),
        meta_json=np.array("{}"),
    )
    ev = tmp_path / "ev"
    rc = main(["evaluate", "--policy", str(f), "--limit", "3", "--out", str(ev), "--quiet"])
    assert rc == 0
    run_file = ev / "mlp_tiny-test-v2.json"
    timed_file = ev / "astar-effort-C1-timed-test-v2.json"
    assert run_file.is_file() and timed_file.is_file()
    rep = tmp_path / "rep"
    _, bout = bench
    runs = [str(run_file), str(timed_file), str(bout / "runs" / "greedy.json")]
    rc = main(["report", "--runs", *runs, "--out", str(rep)])
    assert rc == 0
    for f in ("report.md", "report.json", *PNGS):
        assert (rep / f).is_file()
    assert "mlp:tiny" in capsys.readouterr().out
    doc = json.loads((rep / "report.json").read_text())
    by = {r["solver"]: r["compare"]["wall_time_s"] for r in doc["runs"]}
    # the npz policy was timed beside its A* run (the timing file is not scored); greedy
    # comes from the benchmark's session, whose A* run was not given: no speed-up
    assert set(by) == {"mlp:tiny", "greedy"}
    assert by["mlp:tiny"]["speedup_median"] is not None and by["greedy"]["speedup_median"] is None


def test_evaluate_computes_a_missing_reference(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(references, "REFERENCES_ROOT", tmp_path / "empty")
    rc = main(["evaluate", "--policy", "greedy", "--limit", "2", "--out", str(tmp_path), "--quiet"])
    assert rc == 0
    cap = capsys.readouterr()
    assert "no stored reference" in cap.err and "computed now" in cap.out
    assert (tmp_path / "reference" / "astar-effort-C1-test-v2.json").is_file()


def test_cli_errors(tmp_path, capsys):
    assert main(["evaluate", "--policy", "nonsense", "--limit", "1", "--out", str(tmp_path)]) == 2
    assert "unknown policy 'nonsense'" in capsys.readouterr().err
    paper_ref = references.reference_path("paper", "astar-effort-C1")
    rc = main(
        [
            "evaluate",
            "--policy",
            "greedy",
            "--limit",
            "1",
            "--reference",
            str(paper_ref),
            "--out",
            str(tmp_path),
        ]
    )
    assert rc == 2 and "paper-v1" in capsys.readouterr().err
    assert main(["report", "--runs", str(tmp_path / "none.json"), "--out", str(tmp_path)]) == 2
    assert main(["benchmark", "--limit", "0"]) == 2

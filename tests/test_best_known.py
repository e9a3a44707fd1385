"""The stored best-known costs (best-known-C1) and the reports' gap to them."""

from __future__ import annotations

import json

import numpy as np
import pytest

from attgym.benchmark import write_report
from attgym.benchmark.references import (
    BEST_KNOWN_SOLVERS,
    ResultsMismatchError,
    load_reference,
    reference_path,
)
from attgym.benchmark.runner import run_side_by_side
from attgym.commands import _scoring
from attgym.policies import AStarPolicy
from attgym.scenarios import get_suite
from tests.test_metrics import policy_run, reference_run

SUITES = ("test", "hard", "val", "paper")


@pytest.mark.parametrize("name", SUITES)
def test_best_known_ships_and_bounds_effort_astar(name):
    s = get_suite(name)
    best = load_reference(s, "best-known-C1")
    astar = load_reference(s, "astar-effort-C1").by_key()
    mf = json.loads((reference_path(s, "x").parent / "manifest.json").read_text())
    assert mf["solvers"]["best-known-C1"]["method"] == "best"
    assert mf["solvers"]["best-known-C1"]["instances"] == len(s) == len(best)
    for b in best.results:
        a = astar[b.key]
        if a.success:  # the best-known search starts from effort A*'s path
            assert b.success, f"{b.key}: effort A* solved it, the best-known search did not"
            assert b.costs["C1"] <= a.costs["C1"] * (1 + 1e-9)
        if b.success:
            assert b.min_margin_deg is not None and b.min_margin_deg > 0.0
        else:
            assert "InfeasibleTrajectoryError" in (b.failure or "")


def test_best_known_is_current():
    """The stored best-known paths are what this code computes, node for node.

    If this fails after a change to the planner, the costs or the sampler, regenerate:
    python -m baselines.run_references --suite test --suite hard --suite val --suite paper
    --solvers best-known-C1 --fresh
    """
    method, cost, eta = BEST_KNOWN_SOLVERS["best-known-C1"]
    for name, idx in (("test", (0, 1999)), ("hard", (0,))):
        s = get_suite(name)
        stored = load_reference(s, "best-known-C1").by_key()
        (now,) = run_side_by_side(
            [AStarPolicy(method, cost, eta)], s, progress=False, eta=eta, indices=idx
        )
        assert now.solver == "best-known-C1"
        for r in now.results:
            assert r.waypoints == stored[r.key].waypoints
            assert r.costs["C1"] == pytest.approx(stored[r.key].costs["C1"], rel=1e-9)


def test_stale_best_known_is_refused(tmp_path):
    s = get_suite("test", 4)
    src = reference_path(s, "best-known-C1")
    for field, value in (("package_version", "0.0.0"), ("suite_version", 1)):
        d = json.loads(src.read_text())
        d[field] = value
        dst = reference_path(s, "best-known-C1", tmp_path)
        dst.parent.mkdir(parents=True, exist_ok=True)
        dst.write_text(json.dumps(d))
        with pytest.raises(ResultsMismatchError, match=field):
            load_reference(s, "best-known-C1", root=tmp_path)
    d = json.loads(src.read_text())
    d["results"][2]["instance_hash"] = "0" * 16
    dst.write_text(json.dumps(d))
    with pytest.raises(ResultsMismatchError, match="hash"):
        load_reference(s, "best-known-C1", root=tmp_path)
    # the commands then leave the gap out instead of scoring against a stale file
    assert _scoring.best_known_for(None, [], "C1") is None
    assert _scoring.best_known_for(s, [("test", 0)], "C2") is None
    assert len(_scoring.best_known_for(s, [("test", 0)], "C1")) == 1


def test_report_gives_the_gap_to_the_best_known(tmp_path):
    ref = reference_run(20)
    best = policy_run(ref, "best-known-C1", factor=0.9, failed=[5])
    pol = policy_run(ref, "ppo", factor=np.linspace(0.95, 1.2, 20), failed=[7])
    files = write_report(tmp_path, [pol], ref, "C1", best_known=best, n_boot=200)
    doc = json.loads(files["json"].read_text())
    gap = doc["runs"][0]["best_known_compare"]
    ratios = np.linspace(0.95, 1.2, 20) / 0.9
    keep = [i for i in range(20) if i not in (5, 7)]
    assert gap["ratio"]["median"]["value"] == pytest.approx(np.median(ratios[keep]))
    assert gap["ratio"]["mean"]["value"] == pytest.approx(np.mean(ratios[keep]))
    ref_gap = doc["reference_best_known_compare"]["ratio"]["median"]["value"]
    assert ref_gap == pytest.approx(1 / 0.9)
    assert doc["best_known"]["solver"] == "best-known-C1"
    md = files["markdown"].read_text()
    assert "gap to best known (median / mean)" in md
    med = 100 * (np.median(ratios[keep]) - 1)
    assert f"{med:+.1f}% / " in md
    assert f"{100 * (1 / 0.9 - 1):+.1f}% / {100 * (1 / 0.9 - 1):+.1f}%" in md  # the reference
    assert "best-known-C1 (best known)" in md
    # without best-known costs there is no such column
    plain = write_report(tmp_path / "plain", [pol], ref, "C1", n_boot=200)
    assert "gap to best known" not in plain["markdown"].read_text()
    assert "best_known" not in json.loads(plain["json"].read_text())

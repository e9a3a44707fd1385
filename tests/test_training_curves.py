"""training.curves: checkpoints scored on a suite, bands over seeds, selection on the suite."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from attgym.policies import SlotPolicy
from tests.test_slot_policy import random_policy
from training import curves

KW = {"max_cones": 8, "turn_features": True, "rollout_features": True, "mask_visited": True}


def _run(tmp_path, name: str, seeds: list[int], steps=lambda s: (1000, 2000)) -> list:
    dirs = []
    for s in seeds:
        d = tmp_path / f"{name}_{s}"
        (d / "eval" / "policies").mkdir(parents=True)
        for step in steps(s):
            p = random_policy(KW, seed=100 * s + step)
            w = SlotPolicy(p.weights, KW, env_id="attgym/ConstrainedSlew-v1")
            w.to_npz(d / "eval" / "policies" / f"policy_{step:09d}.npz")
        dirs.append(d)
    return dirs


def test_curves_score_every_checkpoint_and_band_over_seeds(tmp_path):
    groups = {"a": _run(tmp_path, "a", [0, 1]), "b": _run(tmp_path, "b", [2])}
    doc = curves.build(groups, "val", seed=0, size=3)
    assert doc["suite"].startswith("val-v")
    a = doc["groups"]["a"]
    assert a["curve"]["steps"] == [1000, 2000] and a["n_seeds"] == 2
    for key in curves.STATS:
        for j, step in enumerate(a["curve"]["steps"]):
            vals = [a["runs"][str(d)][str(step)][key] for d in groups["a"]]
            vals = [v for v in vals if v is not None]
            mean = a["curve"][key]["mean"][j]
            if vals:
                assert mean == pytest.approx(np.mean(vals))
            else:
                assert mean is None
                lo, hi = a["curve"][key]["band"][j]
                assert lo <= mean + 1e-12 and mean - 1e-12 <= hi
    # the selected checkpoint has the highest success of its run
    for d, step in a["selected"].items():
        best = max(v["success"] for v in a["runs"][d].values())
        assert a["runs"][d][str(step)]["success"] == best
    # scores are cached beside the checkpoints; a rebuild reads them
    cache = sorted((groups["a"][0] / "eval" / "policies").glob("*.val-v*.json"))
    assert len(cache) == 2
    before = [c.stat().st_mtime_ns for c in cache]
    again = curves.build(groups, "val", seed=0, size=3)
    assert [c.stat().st_mtime_ns for c in cache] == before
    assert again["groups"]["a"]["runs"] == a["runs"]


def test_runs_checkpointed_at_other_steps_are_aligned_in_order(tmp_path):
    # DAgger rounds: each seed's checkpoints at its own steps; the shortest run decides
    groups = {
        "d": _run(tmp_path, "d", [0, 1], steps=lambda s: (900 + s, 1800 + 2 * s, 2700)[: 3 - s])
    }
    doc = curves.build(groups, "val", seed=0, size=3)
    d = doc["groups"]["d"]
    assert d["curve"]["steps"] == [round((900 + 901) / 2), round((1800 + 1802) / 2)]
    runs = [str(x) for x in groups["d"]]
    for j, own in enumerate([(900, 901), (1800, 1802)]):
        vals = [d["runs"][r][str(st)]["success"] for r, st in zip(runs, own, strict=True)]
        assert d["curve"]["success"]["mean"][j] == pytest.approx(np.mean(vals))
    # runs sharing their steps keep them
    assert curves._aligned({"a": {1: 0, 2: 0, 3: 0}, "b": {1: 0, 2: 0}}) == {
        "a": [1, 2],
        "b": [1, 2],
    }


def test_curves_command_writes_table_json_and_png(tmp_path):
    dirs = _run(tmp_path, "x", [0, 1])
    out = tmp_path / "out"
    args = ["--group", "x=" + ",".join(map(str, dirs)), "--suite", "val", "--size", "2",
            "--out", str(out), "--baseline", "greedy=greedy"]  # fmt: skip
    assert curves.main(args) == 0
    md = (out / "curves.md").read_text()
    assert "| x | 2 | 2,000 |" in md
    assert (out / "curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads((out / "curves.json").read_text())
    assert "x" in doc["groups"]
    assert set(doc["baselines"]["greedy"]) == set(curves.STATS)
    assert "| greedy (fixed) | - | - |" in md
    assert (out / "greedy.val-v1.json").is_file()  # the baseline's run, cached
    with pytest.raises(SystemExit):
        curves.main(["--group", "nodir", "--out", str(out)])

"""Benchmark results and metrics: ratios, summaries, bootstrap, profiles (docs/design.md §8)."""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Iterable
from types import SimpleNamespace

import numpy as np
import pytest
from numpy.typing import ArrayLike
from scipy import stats as sps

from attgym.benchmark import (
    TIE_RTOL,
    InstanceResult,
    RunResult,
    compare,
    cost_ratios,
    iqm,
    machine_info,
    paired_costs,
    performance_profile,
    stratified_bootstrap_ci,
    stratified_bootstrap_indices,
    summary,
    wheel_cone_strata,
)

REF = "astar-effort-C1"


# --------------------------------------------------------------------------- synthetic runs


def reference_run(
    n: int = 40, seed: int = 0, suite: str = "test", failed: Iterable[int] = ()
) -> RunResult:
    """A* results with lognormal costs and wall times; ``failed`` instances unsolved."""
    rng = np.random.default_rng(seed)
    failed = set(failed)
    res = []
    for i in range(n):
        h = f"{i:04d}{seed:04d}abcdef01"
        t = float(rng.lognormal(0.0, 0.5))
        if i in failed:
            res.append(
                InstanceResult(
                    suite, i, h, REF, False, {}, t, None, 0, 5000, None, "error: expansion cap"
                )
            )
            continue
        costs = {k: float(rng.lognormal(3.0, 0.6)) for k in ("C0", "C1", "C2")}
        wp = [[0.0, 0.0, 0.0], [0.1 * (i % 3), 0.2, 0.0], [0.5, 0.0, 0.1]]
        res.append(InstanceResult(suite, i, h, REF, True, costs, t, 3.5, 2, 100 + i, wp))
    return RunResult.new(REF, suite, 1, res, seed=None)


def policy_run(
    ref: RunResult,
    name: str = "ppo",
    factor: ArrayLike = 1.0,
    failed: Iterable[int] = (),
    speedup: float = 10.0,
    margins: dict[int, float] | None = None,
) -> RunResult:
    """A policy whose costs are ``factor`` times the reference's (per instance)."""
    failed = set(failed)
    margins = margins or {}
    f = np.broadcast_to(np.asarray(factor, dtype=float), (len(ref),))
    out = []
    for r, fi in zip(ref.results, f, strict=True):
        t = r.wall_time_s / speedup
        if r.index in failed:
            out.append(
                InstanceResult(
                    r.suite,
                    r.index,
                    r.instance_hash,
                    name,
                    False,
                    {},
                    t,
                    None,
                    50,
                    None,
                    None,
                    "truncated",
                )
            )
            continue
        costs = dict.fromkeys(("C0", "C1", "C2"), 7.0)
        if r.success:
            costs = {k: v * float(fi) for k, v in r.costs.items()}
        m = margins.get(r.index, 2.0)
        wp = [[0.0, 0.0, 0.0], [0.3, 0.1, 0.0], [0.5, 0.0, 0.1]]
        out.append(
            InstanceResult(r.suite, r.index, r.instance_hash, name, True, costs, t, m, 2, None, wp)
        )
    return RunResult.new(name, ref.suite, ref.suite_version, out, seed=7)


# --------------------------------------------------------------------------- results


def test_json_round_trip_is_exact_and_strict():
    ref = reference_run(12, failed=[3])
    pol = policy_run(ref, factor=1.0 / 3.0, failed=[5], margins={2: -0.25})
    for run in (ref, pol):
        text = run.to_json()
        back = RunResult.from_json(text)
        assert back == run
        assert back.to_json() == text
        # strict JSON: no NaN / Infinity tokens
        json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict JSON token {c}"))
    r = pol.by_key()[("test", 1)]
    assert r.costs["C1"] == ref.by_key()[("test", 1)].costs["C1"] / 3.0  # bit-exact floats


def test_save_is_atomic_and_leaves_no_temp_files(tmp_path, monkeypatch):
    run = reference_run(5)
    path = tmp_path / "ref.json"
    assert run.save(path) == path
    assert RunResult.load(path) == run
    assert sorted(os.listdir(tmp_path)) == ["ref.json"]
    plain = tmp_path / "plain.txt"
    plain.write_text("x")  # the permissions a newly created file gets (umask)
    assert os.stat(path).st_mode == os.stat(plain).st_mode
    plain.unlink()
    os.chmod(path, 0o640)
    run.save(path)  # replacing keeps the permissions
    assert os.stat(path).st_mode & 0o777 == 0o640
    before = path.read_bytes()

    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        policy_run(run).save(path)
    assert path.read_bytes() == before  # the old file is intact
    assert sorted(os.listdir(tmp_path)) == ["ref.json"]  # and the temp file is gone


def test_instance_result_validation():
    ok = dict(suite="test", index=0, instance_hash="ab", solver="s")
    with pytest.raises(ValueError, match="no costs"):
        InstanceResult(**ok, success=False, costs={"C1": 1.0}, failure="truncated")
    with pytest.raises(ValueError, match="failure reason"):
        InstanceResult(**ok, success=False)
    with pytest.raises(ValueError, match="no failure reason"):
        InstanceResult(**ok, success=True, costs={"C1": 1.0}, failure="dead_end")
    with pytest.raises(ValueError, match="finite"):
        InstanceResult(**ok, success=True, costs={"C1": math.nan})
    with pytest.raises(ValueError, match="unknown cost"):
        InstanceResult(**ok, success=True, costs={"C3": 1.0})
    with pytest.raises(ValueError, match=">= 0"):
        InstanceResult(**ok, success=True, costs={"C1": 1.0}, wall_time_s=-1.0)
    with pytest.raises(ValueError, match="not 3"):
        InstanceResult(**ok, success=True, waypoints=[[0.0, 0.0]])
    r = InstanceResult(
        "test",
        np.int64(0),
        "ab",
        "s",
        np.bool_(True),
        {"C1": np.float64(2.0)},
        waypoints=np.zeros((2, 3)),
    )
    assert type(r.success) is bool and type(r.costs["C1"]) is float
    assert r.waypoints == [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]


def test_run_result_rejects_inconsistent_results():
    ref = reference_run(4)
    other = InstanceResult("test", 9, "h", "greedy", True, {"C1": 1.0})
    with pytest.raises(ValueError, match="from solver 'greedy'"):
        RunResult.new(REF, "test", 1, [*ref.results, other])
    dup = ref.results[0]
    with pytest.raises(ValueError, match="two results"):
        RunResult.new(REF, "test", 1, [*ref.results, dup])
    with pytest.raises(ValueError, match="schema"):
        RunResult.from_dict({**ref.to_dict(), "schema": 99})


def test_machine_info_records_versions():
    m = machine_info()
    assert m["numpy"] == np.__version__
    assert m["python"].count(".") == 2
    assert {"platform", "cpu", "cpu_count", "scipy", "attgym"} <= set(m)
    json.dumps(m, allow_nan=False)


# --------------------------------------------------------------------------- ratios


def test_policy_equal_to_astar_scores_one_and_never_beats():
    ref = reference_run(30)
    pol = policy_run(ref, factor=1.0)
    r = cost_ratios(pol, ref, "C1")
    assert r.shape == (30,)
    np.testing.assert_array_equal(r, 1.0)
    s = summary(r)
    assert s["beats"] == 0.0 and s["ties"] == 1.0 and s["worse"] == 0.0
    assert s["mean"] == s["median"] == s["iqm"] == 1.0
    c = compare(pol, ref, "C1", n_boot=200)
    assert c["beats"]["value"] == 0.0 and c["beats"]["ci"] == [0.0, 0.0]
    assert c["ratio"]["median"]["ci"] == [1.0, 1.0]


def test_uniformly_ten_percent_worse_policy():
    ref = reference_run(30)
    pol = policy_run(ref, factor=1.1)
    for cost in ("C0", "C1", "C2"):
        s = summary(cost_ratios(pol, ref, cost))
        assert s["median"] == pytest.approx(1.1, rel=1e-12)
        assert s["iqm"] == pytest.approx(1.1, rel=1e-12)
        assert s["mean"] == pytest.approx(1.1, rel=1e-12)
        assert s["beats"] == 0.0 and s["ties"] == 0.0 and s["worse"] == 1.0
    s = summary(cost_ratios(policy_run(ref, factor=0.9), ref, "C1"))
    assert s["beats"] == 1.0 and s["median"] == pytest.approx(0.9)


def test_tie_tolerance():
    ref = reference_run(3)
    pol = policy_run(ref, factor=[1.0 - 0.5 * TIE_RTOL, 1.0 - 10 * TIE_RTOL, 1.0 + 10 * TIE_RTOL])
    s = summary(cost_ratios(pol, ref, "C1"))
    assert (s["ties"], s["beats"], s["worse"]) == pytest.approx((1 / 3, 1 / 3, 1 / 3))


def test_failures_are_inf_and_lower_the_success_rate():
    ref = reference_run(20)
    pol = policy_run(ref, factor=1.2, failed=[2, 7, 11, 19])
    r = cost_ratios(pol, ref, "C1")
    assert np.isinf(r[[2, 7, 11, 19]]).all()
    assert np.isfinite(np.delete(r, [2, 7, 11, 19])).all()
    s = summary(r)
    assert s["success_rate"] == pytest.approx(16 / 20)
    assert s["n_solved"] == 16
    assert s["median"] == pytest.approx(1.2) and s["mean"] == pytest.approx(1.2)  # solved only
    c = compare(pol, ref, "C1", n_boot=200)
    assert c["success_rate"]["value"] == pytest.approx(0.8)
    lo, hi = c["success_rate"]["ci"]
    assert lo < 0.8 < hi
    assert c["n_solved"] == 16 and c["n_scored"] == 20
    assert sum(i["ratio"] is None for i in c["instances"]) == 4


def test_reference_failures_are_excluded_and_counted():
    ref = reference_run(10, failed=[1, 4])
    pol = policy_run(ref, factor=1.0, failed=[4])  # solves 1, where A* failed
    pc = paired_costs(pol, ref, "C1")
    assert pc.ratios.size == 8
    assert pc.excluded_keys == (("test", 1), ("test", 4))
    assert pc.policy_only_keys == (("test", 1),)
    c = compare(pol, ref, "C1", n_boot=100)
    assert (c["n_instances"], c["n_reference_failed"], c["n_policy_only"], c["n_scored"]) == (
        10,
        2,
        1,
        8,
    )


def test_mismatched_instance_sets_raise():
    ref = reference_run(10)
    short = RunResult.new("ppo", "test", 1, policy_run(ref).results[:8])
    with pytest.raises(ValueError, match=r"missing from 'ppo': test\[8\], test\[9\]"):
        cost_ratios(short, ref, "C1")
    ref8 = RunResult.new(REF, "test", 1, ref.results[:8])
    with pytest.raises(ValueError, match=r"missing from 'astar-effort-C1': test\[8\], test\[9\]"):
        cost_ratios(policy_run(ref), ref8, "C1")
    other = reference_run(10, seed=5)  # same keys, other instances
    with pytest.raises(ValueError, match=r"hashes disagree on 10 instance\(s\), first test\[0\]"):
        cost_ratios(policy_run(other), ref, "C1")
    v2 = RunResult.new("ppo", "test", 2, policy_run(ref).results)
    with pytest.raises(ValueError, match="suite versions"):
        cost_ratios(v2, ref, "C1")
    with pytest.raises(ValueError, match="cost must be"):
        cost_ratios(policy_run(ref), ref, "C9")


def test_undefined_ratios_raise():
    ref = RunResult.new(REF, "t", 1, [InstanceResult("t", 0, "h", REF, True, {"C1": 0.0})])
    pol = RunResult.new("p", "t", 1, [InstanceResult("t", 0, "h", "p", True, {"C1": 2.0})])
    with pytest.raises(ValueError, match=r"ratio undefined on t\[0\]"):
        cost_ratios(pol, ref, "C1")
    zero = RunResult.new("p", "t", 1, [InstanceResult("t", 0, "h", "p", True, {"C1": 0.0})])
    assert cost_ratios(zero, ref, "C1").tolist() == [1.0]
    with pytest.raises(ValueError, match="recorded no C0"):
        cost_ratios(pol, ref, "C0")


# --------------------------------------------------------------------------- statistics


def test_iqm_is_the_interquartile_trimmed_mean():
    x = np.arange(1.0, 9.0)
    assert iqm(x) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    rng = np.random.default_rng(3)
    y = rng.lognormal(size=(7, 101))
    np.testing.assert_allclose(iqm(y), sps.trim_mean(y, 0.25, axis=1))
    assert iqm(np.r_[np.ones(9), 1e9]) == 1.0  # robust to an outlier


def test_summary_of_empty_and_all_failed():
    assert math.isnan(summary([])["median"])
    s = summary([np.inf, np.inf])
    assert s["success_rate"] == 0.0 and math.isnan(s["mean"]) and s["beats"] == 0.0
    with pytest.raises(ValueError, match="NaN"):
        summary([1.0, math.nan])


def test_bootstrap_is_seeded_and_deterministic():
    rng = np.random.default_rng(0)
    v = rng.lognormal(size=50)
    a = stratified_bootstrap_ci(v, None, "median", n_boot=300, seed=4)
    assert a == stratified_bootstrap_ci(v, None, np.median, n_boot=300, seed=4)
    assert a != stratified_bootstrap_ci(v, None, "median", n_boot=300, seed=5)
    lo, hi = a
    assert lo < np.median(v) < hi


def test_stratified_resampling_keeps_stratum_sizes():
    strata = [(3, 1)] * 5 + [(4, 2)] * 12 + [(3, 2)] * 3
    rng = np.random.default_rng(1)
    perm = rng.permutation(len(strata))
    strata = [strata[i] for i in perm]  # interleaved strata
    idx = stratified_bootstrap_indices(strata, 400, seed=2)
    assert idx.shape == (400, 20)
    lab = np.array([str(s) for s in strata])
    for row in idx:
        # every draw comes from its column's stratum, so the composition is fixed
        np.testing.assert_array_equal(lab[row], lab)
    # resampling happens (not the identity) and covers each stratum's members
    assert not (idx == np.arange(20)).all()
    assert set(idx[:, lab == str((3, 2))].ravel()) == set(np.flatnonzero(lab == str((3, 2))))
    share = (lab == str((4, 2))).astype(float)
    assert stratified_bootstrap_ci(share, strata, "mean", n_boot=400) == (0.6, 0.6)
    lo, hi = stratified_bootstrap_ci(share, None, "mean", n_boot=400)  # plain bootstrap
    assert lo < 0.6 < hi


def _lognormal_iqm(mu: float, s: float) -> float:
    z25, z75 = sps.norm.ppf([0.25, 0.75])
    return float(2.0 * np.exp(mu + s**2 / 2) * (sps.norm.cdf(z75 - s) - sps.norm.cdf(z25 - s)))


def test_intervals_cover_the_truth_on_lognormal_ratios():
    mu, s, n, reps = math.log(1.1), 0.25, 200, 200
    truth = {"median": math.exp(mu), "iqm": _lognormal_iqm(mu, s), "mean": math.exp(mu + s * s / 2)}
    # the IQM formula against a huge sample
    big = np.random.default_rng(99).lognormal(mu, s, 2_000_000)
    assert iqm(big) == pytest.approx(truth["iqm"], rel=2e-3)
    rng = np.random.default_rng(12345)
    data = rng.lognormal(mu, s, size=(reps, n))
    for stat, true in truth.items():
        hits = 0
        for k in range(reps):
            lo, hi = stratified_bootstrap_ci(data[k], None, stat, n_boot=500, seed=k)
            hits += lo <= true <= hi
        assert 0.91 <= hits / reps <= 0.99, (stat, hits / reps)


def test_stratified_intervals_cover_a_mixture_mean():
    # two strata of fixed sizes with different distributions; the target is the mean over
    # the suite's composition
    nA, nB, reps = 60, 40, 200
    muA, sA, muB, sB = math.log(1.05), 0.1, math.log(1.4), 0.3
    true = (nA * math.exp(muA + sA**2 / 2) + nB * math.exp(muB + sB**2 / 2)) / (nA + nB)
    strata = ["A"] * nA + ["B"] * nB
    rng = np.random.default_rng(7)
    hits = 0
    for k in range(reps):
        v = np.r_[rng.lognormal(muA, sA, nA), rng.lognormal(muB, sB, nB)]
        lo, hi = stratified_bootstrap_ci(v, strata, "mean", n_boot=500, seed=k)
        hits += lo <= true <= hi
    assert 0.91 <= hits / reps <= 0.99, hits / reps


def test_bootstrap_argument_checks():
    with pytest.raises(ValueError, match="labels"):
        stratified_bootstrap_ci([1.0, 2.0], ["a"], "mean")
    with pytest.raises(ValueError, match="alpha"):
        stratified_bootstrap_ci([1.0, 2.0], None, "mean", alpha=1.5)
    with pytest.raises(ValueError, match="statistic"):
        stratified_bootstrap_ci([1.0, 2.0], None, "mode")
    with pytest.raises(ValueError, match="reduce the last axis"):
        stratified_bootstrap_ci([1.0, 2.0], None, lambda a, axis: a, n_boot=10)
    assert all(math.isnan(x) for x in stratified_bootstrap_ci([], None, "mean"))
    # infinite values (failures) are allowed where the statistic copes
    assert stratified_bootstrap_ci([np.inf] * 5, None, "median", n_boot=20) == (np.inf, np.inf)


# --------------------------------------------------------------------------- profiles


def test_performance_profile_values_and_monotonicity():
    taus = [0.8, 0.9, 1.0, 1.1, 1.2, 1e300]
    p = performance_profile({"a": [0.9, 1.0, 1.2, np.inf], "b": [np.inf] * 3}, taus)
    np.testing.assert_allclose(p["a"], [0.0, 0.25, 0.5, 0.5, 0.75, 0.75])
    np.testing.assert_array_equal(p["b"], 0.0)  # inf never counts
    rng = np.random.default_rng(0)
    r = np.where(rng.random(300) < 0.1, np.inf, rng.lognormal(0.1, 0.3, 300))
    t = np.geomspace(0.3, 10.0, 200)
    rho = performance_profile({"x": r}, t)["x"]
    assert np.all(np.diff(rho) >= 0.0)
    assert rho.min() >= 0.0 and rho.max() <= 1.0
    assert rho[-1] == pytest.approx(np.isfinite(r).mean())
    with pytest.raises(ValueError, match="no ratios"):
        performance_profile({"x": []}, t)


# --------------------------------------------------------------------------- compare


def test_compare_reports_times_violations_and_strata():
    ref = reference_run(40)
    rng = np.random.default_rng(2)
    f = rng.lognormal(math.log(1.05), 0.05, 40)
    pol = policy_run(ref, factor=f, failed=[0, 1], speedup=25.0, margins={5: -0.5, 6: 0.0})
    strata = wheel_cone_strata(
        "test",
        [
            SimpleNamespace(spacecraft=SimpleNamespace(M=3 + i % 2), constraints=(None,) * (i % 3))
            for i in range(40)
        ],
    )
    assert strata[("test", 5)] == (4, 2)
    # the stored reference's times are never divided by the policy's ...
    c = compare(pol, ref, "C1", strata, n_boot=300, seed=1)
    assert c["wall_time_s"]["speedup_median"] is None
    assert c["wall_time_s"]["reference"]["median"] is None
    # ... nor a timing reference from another session ...
    session = {"session": "s1", "protocol": "test"}
    timed_ref = dataclasses.replace(ref, timing=session)
    with pytest.raises(ValueError, match="same session"):
        compare(pol, ref, "C1", strata, n_boot=10, timing_reference=timed_ref)
    # ... only one timed beside the policy
    pol = dataclasses.replace(pol, timing=session)
    c = compare(pol, ref, "C1", strata, n_boot=300, seed=1, timing_reference=timed_ref)
    assert c["wall_time_s"]["speedup_median"] == pytest.approx(25.0)
    assert c["wall_time_s"]["timing"] == session
    assert c["wall_time_s"]["policy"]["median"] == pytest.approx(
        np.median([r.wall_time_s for r in ref.results]) / 25.0
    )
    v = c["violations"]["policy"]
    assert v["count"] == 2 and v["instances"] == [["test", 5], ["test", 6]]
    assert v["worst_margin_deg"] == -0.5
    assert c["violations"]["reference"]["count"] == 0
    assert c["compliant_success_rate"]["value"] == pytest.approx(36 / 40)
    assert c["bootstrap"]["n_strata"] == 6 and len(c["strata"]) == 6
    assert sum(s["n"] for s in c["strata"].values()) == 40
    for name in ("mean", "median", "iqm"):
        blk = c["ratio"][name]
        assert blk["ci"][0] <= blk["value"] <= blk["ci"][1]
        assert blk["value"] == pytest.approx(summary(cost_ratios(pol, ref, "C1"))[name])
    json.dumps(c.to_dict(), allow_nan=False)  # compare() is typed; its JSON form
    with pytest.raises(ValueError, match="no label"):
        compare(pol, ref, "C1", {("test", 0): "a"}, n_boot=10)
    by_callable = compare(pol, ref, "C1", lambda r: r.index % 2, n_boot=300, seed=1)
    assert set(by_callable["strata"]) == {"0", "1"}

"""Every bad input gets a clear error, every interruption a clean stop.

One test (or one parametrised group) per defect, numbered by topic; each fails on the
code before its fix. The ranges are documented in docs/limits.md; more of these checks
are in tests/test_input_integrity.py.
"""

from __future__ import annotations

import json
import math
import os
import signal
import stat
import subprocess
import sys
import textwrap
import time
import tomllib
import warnings
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded

import attgym.envs  # noqa: F401  (registers the id)
from attgym import cli, policies
from attgym.benchmark import references, runner
from attgym.benchmark import results as results_mod
from attgym.envs import ENV_ID, ConstrainedSlewEnv
from attgym.envs.constrained_slew import SlotSpace
from attgym.model.constraints import KeepOut
from attgym.model.costs import evaluate_path
from attgym.model.scenario import Scenario
from attgym.model.spacecraft import Spacecraft
from attgym.planning import plan
from attgym.scenarios import get_suite
from attgym.scenarios.paper import paper_case

pytestmark = pytest.mark.filterwarnings("ignore::attgym.planning.ConstraintViolationWarning")

ROOT = Path(__file__).resolve().parents[1]


def run_cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    rc = cli.main(args)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


SMALL = Scenario(sigma_BN_goal=(0.0, 0.4, 0.0), N=5)


def small_file(tmp_path: Path, name: str = "s.json") -> Path:
    """A scenario file of a quick slew (no constraints, N = 5)."""
    f = tmp_path / name
    f.write_text(SMALL.to_json())
    return f


def assert_one_line_error(rc: int, err: str, *needles: str) -> None:
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert "error:" in lines[0]
    for n in needles:
        assert n in lines[0], (n, lines[0])


# ------------------------------------------------------------------ 1. scenario file crashes

DIGITS_400 = "9" * 400
DIGITS_5000 = "9" * 5000
DEEP = "[" * 100_000 + "]" * 100_000


@pytest.mark.parametrize(
    ("name", "text", "needle"),
    [
        ("wavg-huge.json", '{"omega_avg": 1e300}', "omega_avg"),
        ("wavg-tiny.json", '{"omega_avg": 1e-300}', "omega_avg"),
        ("sigma-400.json", '{"sigma_BN_start": [' + DIGITS_400 + ", 0, 0]}", "sigma_BN_start"),
        ("n-5000.json", '{"N": ' + DIGITS_5000 + "}", "4300 digits"),
        ("n-5000.toml", "N = " + DIGITS_5000 + "\n", "4300 digits"),
        ("deep.json", '{"name": ' + DEEP + "}", "nested too deeply"),
        ("deep.toml", "name = " + DEEP + "\n", "nested too deeply"),
        ("om-huge.json", '{"Omega_start": [1e300, 0, 0]}', "Omega_start"),
        ("w0-huge.json", '{"omega_BN_B_start": [2.0, 0, 0]}', "omega_BN_B_start"),
        ("nctrl-huge.json", '{"fit": "lsq", "n_ctrl": ' + DIGITS_400 + "}", "n_ctrl"),
    ],
)
def test_1_scenario_files_fail_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str, text: str, needle: str
) -> None:
    f = tmp_path / name
    f.write_text(text)
    rc, _, err = run_cli(["plan", str(f), "--no-plots", "--out", str(tmp_path / "o")], capsys)
    assert_one_line_error(rc, err, needle)
    assert len(err) < 400  # a 5000-digit number is not echoed back


def test_1_api_bounds_every_number() -> None:
    for kw in (
        {"omega_avg": 1e300},
        {"omega_avg": 1e-300},
        {"sigma_BN_start": [10**400, 0, 0]},
        {"N": 10**5000},
        {"Omega_start": (1e300, 0, 0)},
        {"omega_BN_B_goal": (0, 0, 1.5)},
        {"samples": 10**400},
    ):
        with pytest.raises(ValueError, match=next(iter(kw))):
            Scenario(**kw)


# ------------------------------------------------------------------ 2. non-finite results

IDENT_1E300 = [[1e300, 0, 0], [0, 1e300, 0], [0, 0, 1e300]]


def test_2_huge_inertia_is_refused_not_planned(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = tmp_path / "big.json"
    sc = {"I_B": IDENT_1E300, "Gs_B": np.eye(3).tolist(), "I_ws": 0.16, "I_wt": 0.16}
    f.write_text(json.dumps({"spacecraft": sc}))
    out = tmp_path / "o"
    rc, _, err = run_cli(["plan", str(f), "--no-plots", "--out", str(out)], capsys)
    assert_one_line_error(rc, err, "I_B")
    assert not list(out.glob("*.json"))


def test_2_a_non_finite_cost_is_an_error_never_a_result(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Should the arithmetic still overflow, nothing is written and the tool says so."""
    from attgym.model import costs as evaluation

    real = evaluation.CostModel.costs

    def inf_costs(self: Any, waypoints: Any) -> dict[str, float]:
        return {**real(self, waypoints), "C1": math.inf}

    monkeypatch.setattr(evaluation.CostModel, "costs", inf_costs)
    sc = SMALL
    with pytest.raises(ValueError, match="not finite"):
        plan(sc)
    with pytest.raises(ValueError, match="not finite"):
        plan(sc, method="effort", cost="C0")
    f = tmp_path / "s.json"
    f.write_text(sc.to_json())
    out = tmp_path / "o"
    rc, _, err = run_cli(["plan", str(f), "--no-plots", "--out", str(out)], capsys)
    assert_one_line_error(rc, err, "not finite")
    assert not [p for p in out.iterdir() if not p.name.startswith(".")]


def test_2_plan_json_is_strict(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "free.json"  # no constraints: the margin is inf, written as null
    f.write_text(SMALL.to_json())
    out = tmp_path / "o"
    rc, _, _ = run_cli(["plan", str(f), "--no-plots", "--out", str(out)], capsys)
    assert rc == 0

    def refuse(name: str) -> None:
        raise AssertionError(f"non-JSON constant {name} in plan.json")

    doc = json.loads((out / "free_metric_plan.json").read_text(), parse_constant=refuse)
    assert doc["min_margin_deg"] is None and all(math.isfinite(v) for v in doc["costs"].values())


# ------------------------------------------------------------------ 3. --out checked first


@pytest.fixture
def no_work(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail if a command starts its work (planning, running a policy, running A*)."""

    def boom(*a: Any, **k: Any) -> Any:
        raise AssertionError("the work started before the destination was checked")

    import attgym.planning

    monkeypatch.setattr(attgym.planning, "plan", boom)
    monkeypatch.setattr(runner, "run_policy", boom)
    monkeypatch.setattr(references, "run_astar", boom)


@pytest.mark.parametrize("where", ["file", "under-a-file"])
@pytest.mark.parametrize("command", ["plan", "evaluate", "report", "reproduce", "benchmark"])
def test_3_bad_out_is_refused_before_the_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], no_work: None, command: str, where: str
) -> None:
    blocker = tmp_path / "taken"
    blocker.write_text("mine")
    out = blocker if where == "file" else blocker / "sub"
    scen = small_file(tmp_path, "s.json")
    run_file = tmp_path / "run.json"
    run_file.write_text("{}")
    args = {
        "plan": ["plan", str(scen)],
        "evaluate": ["evaluate", "--policy", "greedy", "--limit", "1"],
        "report": ["report", "--runs", str(run_file)],
        "reproduce": ["reproduce", "--quick", "--no-plots"],
        "benchmark": ["benchmark", "--limit", "1"],
    }[command]
    rc, _, err = run_cli([*args, "--out", str(out)], capsys)
    assert_one_line_error(rc, err, "--out", str(out))
    assert blocker.read_text() == "mine"


# ------------------------------------------------------------------ 4. --csv-samples bound


def test_4_csv_samples_is_bounded(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from attgym.model.costs import MAX_SERIES_SAMPLES

    f = small_file(tmp_path, "s.json")
    for bad in (str(MAX_SERIES_SAMPLES + 1), "100000000"):
        rc, _, err = run_cli(
            ["plan", str(f), "--no-plots", "--out", str(tmp_path / "o"), "--csv-samples", bad],
            capsys,
        )
        assert_one_line_error(rc, err, "--csv-samples", str(MAX_SERIES_SAMPLES))
    with pytest.raises(SystemExit):
        cli.build_parser().parse_args(["plan", "--help"])
    assert f"10..{MAX_SERIES_SAMPLES}" in capsys.readouterr().out
    sc = paper_case("a")
    with pytest.raises(ValueError, match="samples"):  # before any allocation
        evaluate_path(sc, [sc.sigma_start, sc.sigma_goal], samples=10**8)


# ------------------------------------------------------------------ 5. umask


def _write_cli(p: Path) -> None:
    cli.atomic_write_text(p, "x")


def _write_results(p: Path) -> None:
    results_mod.atomic_write_text(p, "x")


def _write_training(p: Path) -> None:
    from attgym.io import atomic_write_json  # the training scripts' JSON writer

    atomic_write_json(p, {"x": 1})


def _write_group(p: Path) -> None:
    from attgym.io import AtomicGroup  # the training checkpoints' writer

    with AtomicGroup() as g:
        g.stage(p).write_text("x")


@pytest.mark.parametrize("mask", [0o022, 0o077, 0o002])
@pytest.mark.parametrize("writer", [_write_cli, _write_results, _write_training, _write_group])
def test_5_atomic_writes_honour_the_umask(tmp_path: Path, mask: int, writer: Any) -> None:
    old = os.umask(mask)
    try:
        plain = tmp_path / "plain"
        with open(plain, "w") as fh:
            fh.write("x")
        writer(tmp_path / "atomic.txt")
    finally:
        os.umask(old)
    want = stat.S_IMODE(plain.stat().st_mode)
    assert want == 0o666 & ~mask
    assert stat.S_IMODE((tmp_path / "atomic.txt").stat().st_mode) == want


def test_5_one_atomic_writer_for_all_callers() -> None:
    from attgym import io

    assert cli.atomic_write_text is io.atomic_write_text
    assert cli.atomic_open is io.atomic_open
    assert results_mod.atomic_write_text is io.atomic_write_text
    assert results_mod.atomic_write_bytes is io.atomic_write_bytes
    # the training scripts write through attgym.io too: none moves a file into place itself
    root = Path(__file__).resolve().parent.parent / "training"
    own = [f.name for f in root.glob("*.py") if "os.replace" in f.read_text(encoding="utf-8")]
    assert own == [], f"training modules with their own atomic writes: {own}"


def test_5_plan_files_are_0644_under_umask_022(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = small_file(tmp_path, "s.json")
    old = os.umask(0o022)
    try:
        rc, _, _ = run_cli(["plan", str(f), "--no-plots", "--out", str(tmp_path / "o")], capsys)
    finally:
        os.umask(old)
    assert rc == 0
    modes = {p.name: stat.S_IMODE(p.stat().st_mode) for p in (tmp_path / "o").glob("s_*")}
    assert len(modes) == 2 and set(modes.values()) == {0o644}, modes


# ------------------------------------------------------------------ 6. same attitude


@pytest.mark.parametrize(
    ("start", "goal"),
    [((-1.0, 0.0, 0.0), (1.0, 0.0, 0.0)), ((0.0, 1.0, 0.0), (0.0, -1.0, 0.0)), ((0.3, 0, 0),) * 2],
)
def test_6_equal_attitudes_in_either_set_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], start: Any, goal: Any
) -> None:
    sc = Scenario(sigma_BN_start=start, sigma_BN_goal=goal)
    with pytest.raises(ValueError, match="same attitude"):
        plan(sc)
    with pytest.raises(ValueError, match="same attitude"):
        ConstrainedSlewEnv(scenario=sc)
    f = tmp_path / "same.json"
    f.write_text(sc.to_json())
    rc, _, err = run_cli(["plan", str(f), "--no-plots", "--out", str(tmp_path / "o")], capsys)
    assert_one_line_error(rc, err, "same attitude")


# ------------------------------------------------------------------ 7. huge boresight


def _through_cone(boresight: Any) -> Scenario:
    """A slew about n_z from -60 to +60 deg: the direct path sweeps b_x across n_x."""
    t = math.tan(math.radians(60.0) / 4.0)
    return Scenario(
        constraints=(KeepOut(boresight, (1.0, 0.0, 0.0), 20.0),),
        sigma_BN_start=(0.0, 0.0, -t),
        sigma_BN_goal=(0.0, 0.0, t),
        N=5,
    )


@pytest.mark.parametrize("scale", [1e200, 1e-300, 5e-324, 1.0])
def test_7_boresight_of_any_size_is_kept(scale: float) -> None:
    ko = KeepOut([scale, 0.0, 0.0], [1.0, 0.0, 0.0], 20.0)
    assert ko.boresight_B == (1.0, 0.0, 0.0)
    sc = _through_cone([scale, 0.0, 0.0])
    assert Scenario.from_dict(sc.to_dict()) == sc
    assert sc.hash == _through_cone([1.0, 0.0, 0.0]).hash
    direct = evaluate_path(sc, [sc.sigma_start, sc.sigma_goal])
    assert direct.min_margin_deg == pytest.approx(-20.0, abs=0.05) and not direct.compliant
    p = plan(sc)
    assert p.compliant and p.min_margin_deg < 40.0  # routed around the cone, not "70 deg"


def test_7_what_cannot_be_handled_is_refused_by_name() -> None:
    for bad in ([10**400, 0, 0], [0.0, 0.0, 0.0], [math.nan, 1, 0], ["1", 0, 0, 0]):
        with pytest.raises(ValueError, match="boresight_B"):
            KeepOut(bad, [1.0, 0.0, 0.0], 20.0)
    with pytest.raises(ValueError, match="half_angle_deg"):
        KeepOut([1, 0, 0], [0, 1, 0], 10**400)


# ------------------------------------------------------------------ 8. check_samples


def test_8_check_samples_is_validated_and_cannot_miss_a_cone() -> None:
    from attgym.model.costs import MIN_CHECK_SAMPLES_PER_SEGMENT

    sc = _through_cone([1.0, 0.0, 0.0])
    wp = [sc.sigma_start, sc.sigma_goal]
    for bad in (0, 1, MIN_CHECK_SAMPLES_PER_SEGMENT):
        with pytest.raises(ValueError, match="check_samples"):
            evaluate_path(sc, wp, check_samples=bad)
    with pytest.raises(TypeError, match="check_samples"):
        evaluate_path(sc, wp, check_samples=2.5)  # type: ignore[arg-type]
    # the fewest samples accepted still see the violation between the waypoints
    at_min = evaluate_path(sc, wp, check_samples=MIN_CHECK_SAMPLES_PER_SEGMENT + 1)
    dense = evaluate_path(sc, wp, check_samples=20001)
    assert not at_min.compliant and at_min.min_margin_deg == pytest.approx(
        dense.min_margin_deg, abs=1.0
    )
    # a planned path: the minimum grows with the waypoints
    p = plan(paper_case("a"), method="effort", cost="C1")
    k = len(p.waypoints)
    with pytest.raises(ValueError, match=f"{MIN_CHECK_SAMPLES_PER_SEGMENT * (k - 1) + 1}"):
        evaluate_path(p.scenario, p.waypoints, check_samples=MIN_CHECK_SAMPLES_PER_SEGMENT * k - 30)
    lo = evaluate_path(
        p.scenario, p.waypoints, check_samples=MIN_CHECK_SAMPLES_PER_SEGMENT * (k - 1) + 1
    )
    hi = evaluate_path(p.scenario, p.waypoints, check_samples=100_001)
    assert lo.min_margin_deg == pytest.approx(hi.min_margin_deg, abs=0.5)
    assert evaluate_path(p.scenario, p.waypoints).min_margin_deg == p.min_margin_deg


# ------------------------------------------------------------------ 9. stepping past the end


def _first_valid(info: dict[str, Any]) -> int:
    return int(np.flatnonzero(info["action_mask"])[0])


def _to_goal(env: Any, info: dict[str, Any]) -> tuple[bool, bool, dict[str, Any]]:
    """Greedy on the distance to the goal until the episode ends."""
    base = env.unwrapped
    while True:
        inst = base._inst
        mask = info["action_mask"]
        acts = np.flatnonzero(mask)
        d = inst.d_goal[base._targets_row[acts]]
        _, _, term, trunc, info = env.step(int(acts[int(np.argmin(d))]))
        if term or trunc:
            return term, trunc, info


@pytest.mark.parametrize("made", [False, True])
def test_9_step_after_the_end_needs_a_reset(made: bool) -> None:
    sc = SMALL
    env = gym.make(ENV_ID, scenario=sc) if made else ConstrainedSlewEnv(scenario=sc)
    if not made:  # gym.make's OrderEnforcing says the same before the first reset
        with pytest.raises(ResetNeeded, match="reset"):
            env.step(0)
    _, info = env.reset(seed=0)
    term, trunc, info = _to_goal(env, info)
    assert term and not trunc and info["is_success"]
    with pytest.raises(ResetNeeded, match=r"reset\(\)"):
        env.step(_first_valid(info))
    # truncated
    env = (
        gym.make(ENV_ID, scenario=sc, max_steps=1)
        if made
        else ConstrainedSlewEnv(scenario=sc, max_steps=1)
    )
    _, info = env.reset(seed=0)
    acts = np.flatnonzero(info["action_mask"])
    away = int(acts[np.argmax(env.unwrapped._inst.d_goal[env.unwrapped._targets_row[acts]])])
    _, _, term, trunc, info = env.step(away)
    assert trunc and not term
    with pytest.raises(ResetNeeded):
        env.step(_first_valid(info))
    _, info = env.reset(seed=0)  # and a reset starts again
    env.step(_first_valid(info))


def test_9_vector_env_autoresets_and_never_steps_past_the_end() -> None:
    sc = SMALL
    venv = gym.vector.SyncVectorEnv([lambda: ConstrainedSlewEnv(scenario=sc, max_steps=2)] * 2)
    _, info = venv.reset(seed=0)
    for _ in range(7):  # several episode ends, all followed by the automatic reset
        acts = [int(np.flatnonzero(m)[0]) for m in info["action_mask"]]
        _, _, _, _, info = venv.step(np.array(acts))


# ------------------------------------------------------------------ 10. integer actions


@pytest.mark.parametrize("bad", [0.7, 3.0, "3", True, np.bool_(True), np.float64(3.0), None,
                                 np.array([3]), np.array(3.0), [3]])  # fmt: skip
def test_10_non_integer_actions_raise_type_error(bad: Any) -> None:
    env = ConstrainedSlewEnv(scenario=SMALL)
    _, info = env.reset(seed=0)
    with pytest.raises(TypeError, match="integer"):
        env.step(bad)
    env.step(_first_valid(info))  # the episode goes on


def test_10_python_and_numpy_integers_are_actions() -> None:
    sc = SMALL
    env = ConstrainedSlewEnv(scenario=sc, max_steps=50)
    _, info = env.reset(seed=0)
    a = _first_valid(info)
    space = SlotSpace(seed=0)
    space._live_mask = env.action_space._live_mask
    for act in (a, np.int64(a), np.int32(a), np.uint8(a), np.array(a), space.sample()):
        _, info = env.reset(seed=0)
        _, _, _, _, info2 = env.step(act)
        assert not info2["invalid_action"]


def test_10_a_policy_function_must_return_an_integer() -> None:
    pol = policies.CallablePolicy(lambda o, m, e: 0.7, name="floaty")
    with pytest.raises(policies.PolicyError, match="not one integer action"):
        pol.act(np.zeros(3), np.ones(52, bool), None)
    assert (
        policies.CallablePolicy(lambda o, m, e: np.int64(4), name="ok").act(
            np.zeros(3), np.ones(52, bool), None
        )
        == 4
    )


# ------------------------------------------------------------------ 11. fuzzer

_GOOD: dict[str, list[Any]] = {
    "sigma_BN_start": [(0.0, 0.0, 0.0), (1e200, 0.0, 0.0), (-3.0, 2.0, 1e-300), (0.9, 0.1, 0.0)],
    "sigma_BN_goal": [(0.0, -0.6, 0.2), (0.2, 0.3, -0.4), (0.0, 0.0, 1.0)],
    "omega_BN_B_start": [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.5, -0.5, 0.5), (0, 0, -1e-300)],
    "omega_BN_B_goal": [(0.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.3, 0.3, 0.3)],
    "Omega_start": [None, (1000.0, -1000.0, 0.0), (1e-300, 500.0, -999.9)],
    "N": [2, 3, 5, 7, np.int64(4)],
    "omega_avg": [1e-4, 1.0, 0.03, np.float32(0.5)],
    "fit": ["interp", "lsq"],
    "n_ctrl": [None, 5, 6, 200],
    "time_law": ["chord", "rate"],
    "samples": [10, 37, 100, 10000],
    "wheel_method": ["exact", "rk4"],
    "eta": [0.0, 0.5, 0.99],
}
_BAD: dict[str, list[Any]] = {
    "sigma_BN_start": [(math.nan, 0, 0), (0, math.inf, 0), (10**400, 0, 0), (0.1, 0.2), "abc",
                       ("1", "2", "3"), (True, 0, 0), None],
    "sigma_BN_goal": [(0, 0, -math.inf), 0.5, [[0.1, 0.2, 0.3]]],
    "omega_BN_B_start": [(1.01, 0, 0), (0.6, 0.6, 0.6), (1e300, 0, 0), (math.nan, 0, 0)],
    "omega_BN_B_goal": [(0, 0, -2.0), (0, 10**400, 0), ()],
    "Omega_start": [(1000.1, 0, 0), (1e300, 0, 0), (0, math.nan, 0), (0.0, 0.0), ("1", 0, 0)],
    "N": [1, 21, 10**5000, 7.0, True, "7", None],
    "omega_avg": [0.0, -0.03, 9.9e-5, 1.0001, 1e300, 1e-300, math.nan, math.inf, "0.03", True,
                  10**400],
    "fit": ["spline", None, 1],
    "n_ctrl": [4, 0, 201, 10**400, 6.0, True],
    "time_law": ["linear", None],
    "samples": [9, 10001, 10**400, 100.0, True],
    "wheel_method": ["euler", None],
    "eta": [-0.01, 1.01, math.nan, math.inf, "0", None],
}  # fmt: skip
_SPACECRAFT_GOOD = [
    {"I_B": np.diag([1e-5, 1e-5, 1e-5])},
    {"I_B": np.diag([1e9, 1e9, 1e9])},
    {"I_B": np.diag([1e-5, 1e9, 1e9])},
    {"I_ws": 1e-9, "I_wt": 1e3},
    {"I_ws": 1e3, "I_wt": 1e-9},
]
_SPACECRAFT_BAD = [
    {"I_B": IDENT_1E300},
    {"I_B": np.diag([1e-6, 1.0, 1.0])},
    {"I_B": np.diag([1.0, 1.0, 2e9])},
    {"I_B": [[10**400, 0, 0], [0, 1, 0], [0, 0, 1]]},
    {"I_ws": 0.0},
    {"I_ws": 1e300},
    {"I_wt": math.nan},
    {"I_wt": "0.1"},
]


def draw_fields(
    rng: np.random.Generator,
    good: dict[str, list[Any]],
    bad: dict[str, list[Any]],
    most: int,
    p_bad: float,
) -> tuple[dict[str, Any], bool]:
    """A fuzzer's draw: 1 to ``most`` fields of ``good``, each given a value of its ``good``
    pool or, with probability ``p_bad``, of its ``bad`` one; and whether any is bad."""
    fields = rng.choice(sorted(good), size=int(rng.integers(1, most + 1)), replace=False)
    values: dict[str, Any] = {}
    any_bad = False
    for f in fields:
        pool = bad[f] if rng.random() < p_bad else good[f]
        any_bad = any_bad or pool is bad[f]
        values[f] = pool[int(rng.integers(len(pool)))]
    return values, any_bad


def _spacecraft(kw: dict[str, Any]) -> Spacecraft:
    base: dict[str, Any] = {"I_B": np.diag([1700.0, 1700.0, 1800.0]), "I_ws": 0.16, "I_wt": 0.16}
    base.update(kw)
    return Spacecraft.three_wheel(**base)


def test_11_fuzz_scenario_fields_finite_or_refused() -> None:
    """Seeded fuzzer: in-range values step finitely, out-of-range values raise.

    Each draw changes 1-4 fields of the default scenario (and sometimes the spacecraft)
    to values from the ends of their ranges or beyond them. A draw with a bad value must
    raise ValueError or TypeError when the scenario is built; a draw without must build,
    and its environment must give finite rewards and observations (every cost) and its
    trajectory finite costs. Bounded: about 3 s.
    """
    rng = np.random.default_rng(20240610)
    t_end = time.perf_counter() + 12.0  # a hard bound; the draws take about 3 s
    good_runs = bad_runs = 0
    for draw in range(160):
        if time.perf_counter() > t_end:
            break
        kw, bad = draw_fields(rng, _GOOD, _BAD, 4, 0.35)
        r = rng.random()
        if r < 0.15:
            kw["spacecraft"] = _SPACECRAFT_BAD[int(rng.integers(len(_SPACECRAFT_BAD)))]
            bad = True
        elif r < 0.35:
            kw["spacecraft"] = _SPACECRAFT_GOOD[int(rng.integers(len(_SPACECRAFT_GOOD)))]
        if bad:
            with pytest.raises((ValueError, TypeError)):
                if "spacecraft" in kw:
                    kw["spacecraft"] = _spacecraft(kw["spacecraft"])
                Scenario(**kw)
            bad_runs += 1
            continue
        if "spacecraft" in kw:
            kw["spacecraft"] = _spacecraft(kw["spacecraft"])
        try:
            sc = Scenario(**kw)
        except ValueError as exc:  # only the start == goal attitude may be refused
            raise AssertionError(f"draw {draw}: in-range {kw} refused: {exc}") from exc
        if float(np.linalg.norm(np.subtract(sc.sigma_start, sc.sigma_goal))) < 0.3:
            continue  # one grid node: a planning error by design (item 6)
        cost = ("C0", "C1", "C2", "metric")[draw % 4]
        try:
            env = ConstrainedSlewEnv(scenario=sc, cost=cost, turn_features=True, max_steps=6)
        except ValueError as exc:  # a coarse grid can put both on one node (item 6)
            assert "same grid node" in str(exc), (draw, kw, exc)
            continue
        obs, info = env.reset(seed=draw)
        assert np.all(np.isfinite(obs)), (draw, kw)
        for _ in range(6):
            acts = np.flatnonzero(info["action_mask"])
            obs, reward, term, trunc, info = env.step(int(acts[int(rng.integers(acts.size))]))
            assert np.all(np.isfinite(obs)) and math.isfinite(float(reward)), (draw, kw, cost)
            if term or trunc:
                break
        ev = evaluate_path(sc, [sc.sigma_start, sc.sigma_goal])
        assert all(math.isfinite(v) for v in ev.costs.values()), (draw, kw)
        good_runs += 1
    assert good_runs >= 30 and bad_runs >= 30, (good_runs, bad_runs)


@pytest.mark.parametrize("n_ctrl", [5, 6, 200])
def test_11_lsq_n_ctrl_above_a_short_path_is_finite_and_agrees(n_ctrl: int) -> None:
    """``n_ctrl`` is at most ``q + 2``: the env's short paths gave NaN costs before."""
    from attgym.model.costs import CostModel

    sc = Scenario(fit="lsq", n_ctrl=n_ctrl, sigma_BN_goal=(0.3, 0.3, 0.0))
    mid = [[0.1, 0.0, 0.0], [0.2, 0.1, 0.0], [0.25, 0.2, 0.0]]
    for wp in ([sc.sigma_start, sc.sigma_goal], [sc.sigma_start, *mid, sc.sigma_goal]):
        wp_a = np.ascontiguousarray(wp, dtype=float)
        ref, fast = evaluate_path(sc, wp_a).costs, CostModel(sc).costs(wp_a)
        for c in ("C0", "C1", "C2"):
            assert math.isfinite(fast[c]) and fast[c] == pytest.approx(ref[c], rel=1e-9)


def test_11_limits_are_documented() -> None:
    doc = (ROOT / "docs" / "limits.md").read_text()
    help_text = cli.SCENARIO_EPILOG
    for text in (doc, help_text):
        for needle in ("1e-4", "2..20" if text is help_text else "[2, 20]", "1000", "1e-5",
                       "1e9", "1e-9", "1e3", "200"):  # fmt: skip
            assert needle in text, needle
    from attgym.model import limits

    assert (limits.OMEGA_AVG_MIN, limits.OMEGA_AVG_MAX) == (1e-4, 1.0)
    assert limits.OMEGA_WHEEL_MAX == 1000.0 and limits.OMEGA_BODY_MAX == 1.0
    assert "docs/limits.md" in (Scenario.__doc__ or "") or "limits" in (Scenario.__doc__ or "")


# ------------------------------------------------------------------ 12. evaluate's policies


def _npz_with_env_kwargs(path: Path, env_kwargs: dict[str, Any]) -> Path:
    pol = policies.load_policy("reference")
    pol.to_npz(path)
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["env_kwargs_json"] = np.array(json.dumps(env_kwargs))
    np.savez(path, **arrays)
    return path


def test_12_npz_with_bad_env_kwargs_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], no_work: None
) -> None:
    f = _npz_with_env_kwargs(tmp_path / "p.npz", {"max_cones": 1000})
    rc, _, err = run_cli(
        ["evaluate", "--policy", str(f), "--limit", "1", "--out", str(tmp_path / "o")], capsys
    )
    assert_one_line_error(rc, err, "max_cones", "1000")


@pytest.mark.parametrize(
    ("source", "needle"),
    [
        ("raise RuntimeError('no GPU here')\n", "RuntimeError: no GPU here"),
        ("def act(o, m, e)\n    return 0\n", "syntax error"),
        ("import sys\nsys.exit(3)\n", "SystemExit"),
    ],
)
def test_12_policy_module_failing_at_import_is_one_line(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    no_work: None,
    source: str,
    needle: str,
) -> None:
    name = f"broken_{abs(hash(source)) % 10**8}"
    (tmp_path / f"{name}.py").write_text(source)
    monkeypatch.syspath_prepend(str(tmp_path))
    rc, _, err = run_cli(
        ["evaluate", "--policy", f"{name}:act", "--limit", "1", "--out", str(tmp_path / "o")],
        capsys,
    )
    assert_one_line_error(rc, err, needle)


def test_12_policy_raising_system_exit_fails_its_instances(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "quitter.py").write_text("import sys\ndef act(o, m, e):\n    sys.exit(0)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "o"
    rc, printed, _ = run_cli(
        ["evaluate", "--policy", "quitter:act", "--limit", "2", "--out", str(out), "--quiet"],
        capsys,
    )
    assert rc == 0 and "failures: error 2" in printed
    run = results_mod.RunResult.load(next(out.glob("quitter_act-*v*[0-9].json")))
    assert [r.failure for r in run.results] == ["error: SystemExit: 0"] * 2


@pytest.mark.filterwarnings("ignore::attgym.policies.ExternalModelWarning")
def test_12_trusted_malformed_zip_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], no_work: None
) -> None:
    pytest.importorskip("sb3_contrib")
    f = tmp_path / "model.zip"
    with zipfile.ZipFile(f, "w") as zf:
        zf.writestr("data", "not json at all")
        zf.writestr("policy.pth", b"\x00garbage")
    rc, _, err = run_cli(
        ["evaluate", "--policy", str(f), "--trust", "--limit", "1", "--out", str(tmp_path / "o")],
        capsys,
    )
    assert_one_line_error(rc, err, "MaskablePPO.load failed")


# ------------------------------------------------------------------ 13. run_references


def _partial_run(tmp_path: Path, stop_after: int) -> tuple[Path, Any]:
    suite = get_suite("test", 4)
    out = tmp_path / "ref.json"

    def stop(r: Any) -> None:
        if (
            len(out.with_name(out.name + references.PARTIAL_SUFFIX).read_text().splitlines())
            > stop_after
        ):
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt, match="run the same command again"):
        references.run_astar(suite, "metric", workers=1, progress=False, out=out, on_result=stop)
    return out, suite


@pytest.mark.parametrize(
    ("damage", "line"),
    [
        (b'{"suite": "test", "index": 2, \xff\xfe\xfa not utf-8}\n', 4),
        (b"garbage that is not JSON\n", 4),
        (b'{"suite": "test"}\n', 4),
        (b'{"suite": "te', 4),  # torn by a kill: no line end
    ],
)
def test_13_damaged_partial_keeps_the_valid_prefix(
    tmp_path: Path, damage: bytes, line: int
) -> None:
    out, suite = _partial_run(tmp_path, stop_after=2)  # header + 2 results
    partial = out.with_name(out.name + references.PARTIAL_SUFFIX)
    with open(partial, "ab") as fh:
        fh.write(damage)
    with pytest.warns(references.PartialFileRepairedWarning, match=f"before line {line}") as rec:
        run = references.run_astar(suite, "metric", workers=1, progress=False, out=out)
    assert "kept the 2 valid result(s)" in str(rec[0].message)
    fresh = references.run_astar(suite, "metric", workers=1, progress=False)
    assert [r.waypoints for r in run.results] == [r.waypoints for r in fresh.results]
    assert not partial.exists()


def _children(pid: int) -> list[int]:
    kids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                kids.append(int(d.name))
    return kids


def _alive(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _ctrl_c_as_at_a_terminal() -> None:
    """Give the child the default SIGINT action of a terminal's foreground job.

    A shell starts a background job (``cmd &``) with SIGINT ignored, and Python then keeps
    it ignored: the run would not see the test's Ctrl-C when the suite itself runs in the
    background.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start_references(tmp_path: Path, workers: int) -> tuple[subprocess.Popen[str], Path]:
    root = tmp_path / "refs"
    cmd = [sys.executable, "-m", "baselines.run_references", "--suite", "test", "--size", "2000",
           "--solvers", "astar-effort-C1", "--workers", str(workers), "--root", str(root),
           "--quiet"]  # fmt: skip
    proc = subprocess.Popen(
        cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True, preexec_fn=_ctrl_c_as_at_a_terminal,
    )  # fmt: skip
    partial = root / get_suite("test").id / f"astar-effort-C1.json{references.PARTIAL_SUFFIX}"
    t_end = time.monotonic() + 60.0
    while time.monotonic() < t_end:  # until a result is saved (the workers are running)
        if partial.exists() and len(partial.read_text().splitlines()) >= 2:
            return proc, partial
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    proc.kill()
    raise AssertionError(f"no result appeared: {proc.communicate()}")


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_13_sigkill_of_the_parent_leaves_no_orphan_workers(tmp_path: Path) -> None:
    proc, _ = _start_references(tmp_path, workers=2)
    workers = _children(proc.pid)
    assert len(workers) >= 2, workers
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    t_end = time.monotonic() + 10.0
    while any(_alive(w) for w in workers) and time.monotonic() < t_end:
        time.sleep(0.05)
    left = [w for w in workers if _alive(w)]
    for w in left:  # clean up before failing
        os.kill(w, signal.SIGKILL)
    assert not left, f"orphan workers {left} outlived the killed parent"


@pytest.mark.parametrize("workers", [1, 2])
def test_13_ctrl_c_says_how_to_resume(tmp_path: Path, workers: int) -> None:
    proc, partial = _start_references(tmp_path, workers=workers)
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C: the whole process group
    _, err = proc.communicate(timeout=120)  # a bound, not a speed: loaded CI machines are slow
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert "run the same command again to resume" in err and str(partial) in err, err
    assert partial.exists()


# ------------------------------------------------------------------ 14. a run owns --out


def test_14_two_plan_runs_never_mix_in_one_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = small_file(tmp_path, "s.json")
    out = tmp_path / "o"
    rc, _, _ = run_cli(["plan", str(f), "--out", str(out), "--csv-samples", "20"], capsys)
    assert rc == 0 and len(list(out.glob("*.png"))) == 3
    rc, _, err = run_cli(["plan", str(f), "--out", str(out), "--no-plots", "--cost", "C1"], capsys)
    assert_one_line_error(rc, err, "not empty", "--overwrite")
    rc, _, _ = run_cli(
        ["plan", str(f), "--out", str(out), "--no-plots", "--cost", "C1", "--overwrite"], capsys
    )
    assert rc == 0
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "s_effort-C1_plan.json",
        "s_effort-C1_trajectory.csv",
    ]  # the first run's PNGs, JSON and CSV are gone: one run's whole set


def test_14_a_foreign_folder_needs_overwrite_and_keeps_its_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = small_file(tmp_path, "s.json")
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    rc, _, err = run_cli(["plan", str(f), "--out", str(out), "--no-plots"], capsys)
    assert_one_line_error(rc, err, "not empty", "notes.txt")
    rc, _, _ = run_cli(["plan", str(f), "--out", str(out), "--no-plots", "--overwrite"], capsys)
    assert rc == 0 and (out / "notes.txt").read_text() == "keep me"
    assert (out / "s_metric_plan.json").is_file()


def test_14_a_folder_another_run_writes_into_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], no_work: None
) -> None:
    f = small_file(tmp_path, "s.json")
    from attgym import io

    with io.OutputFolder(tmp_path / "o", "attgym plan"):
        rc, _, err = run_cli(["plan", str(f), "--out", str(tmp_path / "o")], capsys)
    assert_one_line_error(rc, err, "another attgym plan run is writing into this folder")


# ------------------------------------------------------------------ 15. npz size guard


def test_15_large_npz_is_refused_before_decompressing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    f = tmp_path / "big.npz"
    pol = policies.load_policy("reference")
    pol.to_npz(f)
    with np.load(f) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["payload"] = np.zeros(4 << 20, dtype=np.uint8)  # 4 MiB, a few KiB compressed
    np.savez_compressed(f, **arrays)
    assert f.stat().st_size < 1 << 20
    # the guard lives with the one .npz reader (attgym.policies.npz)
    monkeypatch.setattr(policies.npz, "_MAX_NPZ_BYTES", 2 << 20)  # 2 MiB here

    def no_decompress(*a: Any, **k: Any) -> Any:
        raise AssertionError("np.load ran: the arrays were decompressed")

    monkeypatch.setattr(policies.npz.np, "load", no_decompress)
    with pytest.raises(policies.PolicyError, match="bytes uncompressed"):
        policies.MLPPolicy.from_npz(f)
    monkeypatch.undo()
    assert policies.npz._MAX_NPZ_BYTES == 1 << 30  # the shipped guard: 1 GiB, as for .zip
    assert policies.MLPPolicy.from_npz(f).obs_dim == pol.obs_dim  # 4 MiB is fine


# ------------------------------------------------------------------ torch pin


def test_torch_pin_is_safe_for_weights_only_loading(monkeypatch: pytest.MonkeyPatch) -> None:
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    train = meta["project"]["optional-dependencies"]["train"]
    (torch_req,) = [r for r in train if r.startswith("torch")]
    assert torch_req == "torch>=2.6"
    assert policies.MIN_SAFE_TORCH == (2, 6)
    assert not policies.torch_is_safe("2.5.1+cpu") and not policies.torch_is_safe("garbage")
    assert policies.torch_is_safe("2.6.0") and policies.torch_is_safe("2.13.0+cpu")
    torch = pytest.importorskip("torch")
    monkeypatch.setattr(torch, "__version__", "2.5.1")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", policies.ExternalModelWarning)
        f = ROOT / "pyproject.toml"  # the version is checked before the file is read
        with pytest.raises(policies.PolicyError, match="CVE-2025-32434"):
            policies.load_sb3_zip_weights(f)


def test_docs_page_lists_every_item() -> None:
    text = (ROOT / "docs" / "limits.md").read_text()
    needles = ("--csv-samples", "--overwrite", "ResetNeeded", "1 GiB", "torch >= 2.6",
               "check_samples", "PartialFileRepairedWarning", "umask", "allow_nan")  # fmt: skip
    for needle in needles:
        assert needle in text, needle
    assert textwrap.dedent(text).startswith("# Input ranges and limits")

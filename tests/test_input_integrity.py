"""No wrong result reaches a stored file, and every bad value gets a one-line error.

One test (or one parametrised group) per defect; each fails on the code before its fix.
The ranges are documented in docs/limits.md. Helpers come from tests/test_input_limits.py.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import time
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from attgym.benchmark import references, runner
from attgym.benchmark.results import RunResult
from attgym.constants import ENV_ID_V1
from attgym.envs import ENV_ID, ConstrainedSlewEnv
from attgym.envs.constrained_slew import MAX_STEPS, clear_instance_cache
from attgym.model.objective import Objective
from attgym.model.scenario import Scenario
from attgym.scenarios import get_suite
from tests.test_input_limits import (
    SMALL,
    _partial_run,
    assert_one_line_error,
    draw_fields,
    run_cli,
    small_file,
)

pytestmark = pytest.mark.filterwarnings("ignore::attgym.planning.ConstraintViolationWarning")

ROOT = Path(__file__).resolve().parents[1]


def _stripped(run: RunResult) -> list[dict[str, Any]]:
    """The results without their wall times (which differ between two runs)."""
    return [r.to_dict() | {"wall_time_s": None} for r in run.results]


@pytest.fixture(scope="module")
def metric4() -> RunResult:
    """Metric A* on the first 4 instances of ``test``, without a file."""
    return references.run_astar(get_suite("test", 4), "metric", workers=1, progress=False)


# ------------------------------------------------------------------ partial-result lines


def _forge(tmp_path: Path, **changes: Any) -> tuple[Path, Any]:
    """An interrupted run (results 0 and 1 saved) with a copy of line 1 appended, changed."""
    out, suite = _partial_run(tmp_path, stop_after=2)
    partial = out.with_name(out.name + references.PARTIAL_SUFFIX)
    lines = partial.read_text().splitlines()
    rec = json.loads(lines[2])
    assert rec["index"] == 1
    with open(partial, "a") as fh:
        fh.write(json.dumps(rec | changes) + "\n")
    return out, suite


@pytest.mark.parametrize("index", [4, 999, 10**6])
def test_partial_line_outside_the_suite_is_never_merged(
    tmp_path: Path, metric4: RunResult, index: int
) -> None:
    out, suite = _forge(tmp_path, index=index)
    with pytest.warns(references.PartialFileRepairedWarning, match=f"index {index} is outside"):
        run = references.run_astar(suite, "metric", workers=1, progress=False, out=out)
    stored = RunResult.load(out)
    assert [r.index for r in stored.results] == [0, 1, 2, 3]
    assert _stripped(stored) == _stripped(run) == _stripped(metric4)


def test_a_second_line_for_an_index_never_replaces_the_first(
    tmp_path: Path, metric4: RunResult
) -> None:
    out, suite = _forge(tmp_path, costs={"C0": 1, "C1": 1, "C2": 1})
    with pytest.warns(references.PartialFileRepairedWarning, match="second result for index 1"):
        references.run_astar(suite, "metric", workers=1, progress=False, out=out)
    stored = RunResult.load(out)
    assert stored.results[1].costs == metric4.results[1].costs != {"C0": 1, "C1": 1, "C2": 1}
    assert _stripped(stored) == _stripped(metric4)


def test_partial_line_of_another_suite_is_refused(tmp_path: Path) -> None:
    out, suite = _forge(tmp_path, suite="hard", index=2)
    with pytest.raises(references.ResultsMismatchError, match="suite 'hard'"):
        references.run_astar(suite, "metric", workers=1, progress=False, out=out)


def _with_header_only_partial(out: Path, suite: Any) -> None:
    """A partial file holding only its header (a run that saved nothing yet)."""
    head = references._header(
        suite, "astar-metric", "metric", Objective(eta=references.REFERENCE_ETA)
    )
    out.with_name(out.name + references.PARTIAL_SUFFIX).write_text(json.dumps(head) + "\n")


@pytest.mark.parametrize(
    ("index", "own_hash", "needle"),
    [
        (4, False, "has hash"),  # a copy of instance 1 as instance 4
        (6, True, r"indices \[4, 5\] are missing"),  # a gap
    ],
)
def test_every_reference_is_checked_when_written(
    tmp_path: Path, metric4: RunResult, index: int, own_hash: bool, needle: str
) -> None:
    suite = get_suite("test", 4)
    out = tmp_path / "ref.json"
    forged = dataclasses.replace(metric4.results[1], index=index)
    if own_hash:
        forged = dataclasses.replace(forged, instance_hash=get_suite("test", 7).hash_of(6))
    dataclasses.replace(metric4, results=(*metric4.results, forged)).save(out)
    before = out.read_bytes()
    _with_header_only_partial(out, suite)
    with pytest.raises(references.ResultsMismatchError, match=needle):
        references.run_astar(suite, "metric", workers=1, progress=False, out=out)
    assert out.read_bytes() == before


def test_a_larger_stored_reference_is_kept_whole(tmp_path: Path) -> None:
    out = tmp_path / "ref.json"
    six = references.run_astar(get_suite("test", 6), "metric", workers=1, progress=False, out=out)
    _with_header_only_partial(out, get_suite("test", 4))
    references.run_astar(get_suite("test", 4), "metric", workers=1, progress=False, out=out)
    assert _stripped(RunResult.load(out)) == _stripped(six)


# ------------------------------------------------------------------ evaluate --reference


@pytest.mark.parametrize("bad", [0.0, -1.0])
def test_evaluate_refuses_a_reference_cost_that_is_not_positive(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    bad: float,
) -> None:
    def boom(*a: Any, **k: Any) -> Any:
        raise AssertionError("the policy ran before the reference was checked")

    monkeypatch.setattr(runner, "run_side_by_side", boom)
    ref = references.load_reference(get_suite("test", 2), "astar-effort-C1")
    r0 = ref.results[0]
    assert r0.success
    broken = dataclasses.replace(r0, costs={**r0.costs, "C1": bad})
    f = dataclasses.replace(ref, results=(broken, *ref.results[1:])).save(tmp_path / "ref.json")
    rc, _, err = run_cli(
        ["evaluate", "--policy", "greedy", "--limit", "2", "--reference", str(f),
         "--out", str(tmp_path / "o"), "--quiet"],
        capsys,
    )  # fmt: skip
    assert_one_line_error(rc, err, "--reference", "C1 of test[0]", repr(bad), "positive")


# ------------------------------------------------------------------ scenario names


def _files(folder: Path) -> list[str]:
    """The files a run left in ``folder`` (hidden bookkeeping files aside)."""
    if not folder.exists():
        return []
    return sorted(q.name for q in folder.iterdir() if not q.name.startswith("."))


def test_a_name_that_is_not_utf8_text_is_refused_by_name(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(ValueError, match=r"name must be text that encodes as UTF-8.*\\ud800"):
        Scenario(name="bad\ud800name")
    f = tmp_path / "s.json"
    f.write_text(json.dumps(SMALL.to_dict() | {"name": "bad\ud800name"}))
    out = tmp_path / "o"
    rc, _, err = run_cli(["plan", str(f), "--no-plots", "--out", str(out)], capsys)
    assert_one_line_error(rc, err, "name", "UTF-8")
    assert _files(out) == []
    # a scenario file whose own name is not UTF-8 is named after its bytes
    g = tmp_path / os.fsdecode(b"\xff.json")
    g.write_text(SMALL.to_json())
    rc, printed, err = run_cli(["plan", str(g), "--no-plots", "--out", str(out)], capsys)
    assert rc == 0, err
    assert "\\udcff" in printed


def test_a_plan_that_fails_before_its_files_appear_leaves_none(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from attgym.commands import plan as plan_cmd

    def fail(*a: Any, **k: Any) -> str:
        raise UnicodeEncodeError("ascii", "\u00e9", 0, 1, "the terminal cannot show it")

    monkeypatch.setattr(plan_cmd, "summary", fail)
    out = tmp_path / "o"
    with pytest.raises(UnicodeEncodeError):
        run_cli(["plan", str(small_file(tmp_path)), "--out", str(out)], capsys)
    assert _files(out) == []


# ------------------------------------------------------------------ max_steps


@pytest.mark.parametrize("bad", [0, MAX_STEPS + 1, 2**62, 2**63, 10**30, np.int64(2**62)])
def test_max_steps_has_a_documented_upper_bound(bad: Any) -> None:
    rule = rf"max_steps=.* must be None or an integer in \[1, {MAX_STEPS}\]"
    with pytest.raises(ValueError, match=rule):
        ConstrainedSlewEnv(scenario=SMALL, max_steps=bad)
    with pytest.raises(ValueError, match=rule):
        gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", max_steps=bad)
    assert MAX_STEPS == 100_000
    assert (
        f"`max_steps` | `None` or an integer in `[1, {MAX_STEPS}]`"
        in (ROOT / "docs" / "limits.md").read_text()
    )


def test_the_largest_max_steps_resets_and_steps() -> None:
    env = ConstrainedSlewEnv(scenario=SMALL, max_steps=MAX_STEPS)
    _, info = env.reset(seed=0)
    assert info["max_steps"] == MAX_STEPS
    env.step(int(np.flatnonzero(info["action_mask"])[0]))


# ------------------------------------------------------------------ policy .npz fields


def reference_arrays() -> dict[str, np.ndarray]:
    """The arrays of the shipped policy's ``.npz``."""
    with np.load(ROOT / "attgym" / "data" / "policies" / "reference.npz") as z:
        return {k: z[k] for k in z.files}


D = int(reference_arrays()["obs_dim"])
NORM = {"obs_mean": np.zeros(D, np.float32), "obs_var": np.ones(D, np.float32)}


def _npz(tmp_path: Path, changes: dict[str, Any], name: str = "p.npz") -> Path:
    arrays = reference_arrays() | changes
    f = tmp_path / name
    np.savez(f, **{k: v for k, v in arrays.items() if v is not None})
    return f


@pytest.mark.parametrize(
    ("changes", "needle"),
    [
        ({"obs_clip": np.array([5.0, 5.0])}, r"'obs_clip' must be one number.*shape \(2,\)"),
        ({"obs_clip": np.array("10")}, "'obs_clip' must be one number"),
        ({"obs_clip": np.array(True)}, "'obs_clip' must be one number"),
        ({"obs_clip": np.array(np.nan)}, r"obs_clip must be .* in \(0, 1e\+06\], got nan"),
        ({"obs_clip": np.array(0.0)}, r"obs_clip must be .* in \(0, 1e\+06\]"),
        ({"obs_clip": np.array(-1.0)}, "obs_clip must be"),
        ({"obs_clip": np.array(np.inf)}, "obs_clip must be"),
        ({"obs_clip": np.array(1e30)}, "obs_clip must be"),
        ({"obs_epsilon": np.array(-1e-8)}, r"obs_epsilon must be .* in \[0, 1\]"),
        ({"obs_epsilon": np.array(np.nan)}, "obs_epsilon must be"),
        ({"obs_epsilon": np.zeros(3)}, "'obs_epsilon' must be one number"),
        ({"obs_mean": np.full(D, np.nan, np.float32)}, "obs_mean must be finite, entry 0"),
        ({"obs_mean": np.zeros(3, np.float32)}, rf"obs_mean must have shape \({D},\)"),
        ({"obs_mean": np.zeros(D, np.float16)}, "obs_mean must be float32 or float64.*float16"),
        ({"obs_var": -NORM["obs_var"]}, "obs_var must be >= 0"),
        ({"obs_var": np.zeros(D, np.float32), "obs_epsilon": np.array(0.0)},
         r"obs_var \+ obs_epsilon > 0"),
        ({"obs_var": np.full(D, np.inf, np.float32)}, "obs_var must be finite"),
        ({"obs_var": None}, "give both obs_mean and obs_var"),
    ],
)  # fmt: skip
def test_every_normaliser_field_is_checked_at_load(
    tmp_path: Path, changes: dict[str, Any], needle: str
) -> None:
    from attgym.policies import MLPPolicy, PolicyError

    f = _npz(tmp_path, NORM | changes)
    with pytest.raises(PolicyError, match=needle):
        MLPPolicy.from_npz(f)


def test_in_range_normaliser_fields_load_and_act_finitely(tmp_path: Path) -> None:
    from attgym.policies import MLPPolicy

    rng = np.random.default_rng(5)
    for clip, eps, var in ((1e6, 0.0, 0.5), (1e-3, 1.0, 0.0), (5.0, 1e-8, 1e30)):
        changes = {"obs_clip": np.array(clip), "obs_epsilon": np.array(eps),
                   "obs_var": np.full(D, var, np.float32)}  # fmt: skip
        pol = MLPPolicy.from_npz(_npz(tmp_path, NORM | changes))
        z = pol.logits(rng.uniform(-1, 1, size=(8, D)))
        assert np.all(np.isfinite(z)), (clip, eps, var)


@pytest.mark.parametrize("dtype", [np.float16, np.longdouble, np.int32, np.complex64])
def test_weights_of_another_dtype_are_refused_at_load_naming_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], dtype: Any
) -> None:
    from attgym.policies import MLPPolicy, PolicyError

    w0 = reference_arrays()["W0"].astype(dtype)
    f = _npz(tmp_path, {"W0": w0}, "low.npz")
    name = np.dtype(dtype).name
    with pytest.raises(PolicyError, match=f"W must be float32 or float64, got dtype {name}"):
        MLPPolicy.from_npz(f)
    rc, _, err = run_cli(
        ["evaluate", "--policy", str(f), "--limit", "1", "--out", str(tmp_path / "o"), "--quiet"],
        capsys,
    )
    assert_one_line_error(rc, err, name)


def test_slot_policy_weights_must_be_finite_float32_or_float64(tmp_path: Path) -> None:
    from attgym.policies import PolicyError, SlotPolicy
    from tests.test_slot_policy import random_policy

    pol = random_policy()
    pol.to_npz(tmp_path / "s.npz")
    with np.load(tmp_path / "s.npz") as z:
        arrays = {k: z[k] for k in z.files}
    for changes, needle in (
        ({"W1": arrays["W1"].astype(np.float16)}, "W1 must be float32 or float64.*float16"),
        ({"bo": np.array([np.nan])}, "bo must be finite"),
        ({"env_kwargs_json": np.array("[1, 2]")}, "env_kwargs_json must be a JSON object"),
    ):
        np.savez(tmp_path / "bad.npz", **(arrays | changes))
        with pytest.raises(PolicyError, match=needle):
            SlotPolicy.from_npz(tmp_path / "bad.npz")
    np.savez(tmp_path / "f32.npz", **(arrays | {"W1": arrays["W1"].astype(np.float32)}))
    assert SlotPolicy.from_npz(tmp_path / "f32.npz").weights["W1"].dtype == np.float64


# ------------------------------------------------------------------ training.train


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--seed", "-1"], "--seed: -1 is outside 0..4294967295"),
        (["--seed", str(2**32)], "--seed: 4294967296 is outside"),
        (["--seed", "1.5"], "--seed: '1.5' is not an integer"),
        (["-n", "1e30"], "'1e30' is not a whole number in 0..1e12"),
        (["-n", "0"], "the budget must be >= 1"),
        (["-n", "2.5"], "'2.5' is not a whole number"),
        (["-n", "-5"], "'-5' is not a whole number"),
        (["--save-freq", "1e13"], "'1e13' is not a whole number"),
    ],
)
def test_training_seed_and_budget_are_checked_before_anything_is_created(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    args: list[str],
    needle: str,
) -> None:
    pytest.importorskip("sb3_contrib")
    from training import train

    def no_run(*a: Any, **k: Any) -> Any:
        raise AssertionError("the run started before its arguments were checked")

    monkeypatch.setattr(train, "_Session", no_run)
    monkeypatch.chdir(tmp_path)  # the default run directory is runs/<algo>_<seed>
    with pytest.raises(SystemExit) as exc:
        train.main([*args, "--no-progress"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err, err
    assert list(tmp_path.iterdir()) == []


def test_training_ranges_are_the_documented_ones() -> None:
    pytest.importorskip("sb3_contrib")
    from training import train

    ns = train.parse_args(["--seed", str(2**32 - 1), "-n", "1e12", "--save-freq", "0"])
    assert (ns.seed, ns.n_timesteps, ns.save_freq) == (2**32 - 1, 10**12, 0)
    assert (train.SEED_MAX, train.MAX_TIMESTEPS) == (2**32 - 1, 10**12)
    doc = (ROOT / "docs" / "limits.md").read_text()
    assert "`--seed` | integer in `[0, 4294967295]`" in doc
    assert "`-n`, `--n-timesteps` | whole number in `[1, 1e12]`" in doc


# ------------------------------------------------------------------ duplicate JSON keys


@pytest.mark.parametrize(
    "text",
    [
        '{"N": 999, "N": 5}',
        '{"name": "a", "sigma_BN_goal": [0, 0.4, 0], "name": "b"}',
        '{"spacecraft": {"I_ws": 0.16, "I_wt": 0.16, "I_ws": 0.2}}',
    ],
)
def test_a_json_scenario_with_a_key_twice_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str
) -> None:
    f = tmp_path / "dup.json"
    f.write_text(text)
    rc, _, err = run_cli(["plan", str(f), "--no-plots", "--out", str(tmp_path / "o")], capsys)
    assert_one_line_error(rc, err, "invalid JSON", "duplicate key")
    with pytest.raises(ValueError, match="duplicate key"):
        Scenario.from_json(text)


def test_run_files_partial_lines_and_policy_json_refuse_a_key_twice(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], metric4: RunResult
) -> None:
    from attgym.policies import MLPPolicy, PolicyError

    text = metric4.to_json()
    dup = text.replace('"solver": "astar-metric",', '"solver": "astar-metric", "solver": "x",', 1)
    assert dup != text
    with pytest.raises(ValueError, match="duplicate key 'solver'"):
        RunResult.from_json(dup)
    (tmp_path / "run.json").write_text(dup)
    rc, _, err = run_cli(["report", "--runs", str(tmp_path / "run.json"),
                          "--out", str(tmp_path / "r")], capsys)  # fmt: skip
    assert_one_line_error(rc, err, "duplicate key 'solver'")
    # a partial line with a key twice is a damaged line
    out, suite = _partial_run(tmp_path, stop_after=2)
    partial = out.with_name(out.name + references.PARTIAL_SUFFIX)
    lines = partial.read_text().splitlines()
    rec = json.loads(lines[2])
    lines[2] = json.dumps(rec)[:-1] + ', "index": 3}'
    partial.write_text("\n".join(lines) + "\n")
    with pytest.warns(references.PartialFileRepairedWarning, match="duplicate key 'index'"):
        run = references.run_astar(suite, "metric", workers=1, progress=False, out=out)
    assert _stripped(run) == _stripped(metric4)
    # a policy's env_kwargs_json
    f = _npz(tmp_path, {"env_kwargs_json": np.array('{"max_cones": 8, "max_cones": 1000}')})
    with pytest.raises(PolicyError, match="env_kwargs_json is not valid JSON: duplicate key"):
        MLPPolicy.from_npz(f)


# ------------------------------------------------------------------ batched env copies


def _drive(venvs: list[Any], rng: np.random.Generator, steps: int) -> None:
    """Step every copy with the same random valid actions; all must agree bit for bit."""
    for _ in range(steps):
        masks = venvs[0].action_masks()
        acts = np.array([rng.choice(np.flatnonzero(m)) for m in masks])
        outs = [v.step(acts) for v in venvs]
        for out in outs[1:]:
            for a, b in zip(outs[0][:4], out[:4], strict=True):
                np.testing.assert_array_equal(a, b)
            np.testing.assert_array_equal(outs[0][4]["action_mask"], out[4]["action_mask"])
        for v in venvs[1:]:
            np.testing.assert_array_equal(v.action_masks(), venvs[0].action_masks())


@pytest.mark.parametrize("env_id", [ENV_ID, ENV_ID_V1])
def test_the_batched_env_pickles_and_copies_and_continues_bit_identically(env_id: str) -> None:
    import copy
    import pickle

    kw = {"suite": "train", "suite_size": 6, "rollout_features": True, "max_steps": 6}
    venv = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point", **kw)
    fresh = pickle.loads(pickle.dumps(venv))  # before the first reset
    with pytest.raises(gym.error.ResetNeeded):
        fresh.step(np.zeros(3, dtype=np.int64))
    venv.reset(seed=3)
    rng = np.random.default_rng(0)
    _drive([venv], rng, 4)  # mid-episode, some sub-environments already reset
    blob = pickle.dumps(venv)
    clear_instance_cache()  # as in another process: the instances are built again
    copies = [venv, pickle.loads(blob), copy.deepcopy(venv), pickle.loads(pickle.dumps(venv))]
    _drive(copies, rng, 25)  # through episode ends and new instances
    again = [fresh, copy.deepcopy(fresh)]
    for v in again:
        v.reset(seed=3)
    _drive(again, np.random.default_rng(1), 10)


# ------------------------------------------------------------------ benchmark report set


def test_an_interrupted_benchmark_leaves_no_part_of_its_report_set(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from attgym.benchmark import report

    def ctrl_c(*a: Any, **k: Any) -> Any:  # Ctrl-C while the last figure is drawn
        raise KeyboardInterrupt

    monkeypatch.setattr(report, "plot_examples", ctrl_c)
    out = tmp_path / "b"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    args = ["benchmark", "--limit", "1", "--no-baselines", "--policy", "greedy", "--out",
            str(out), "--quiet"]  # fmt: skip
    rc, _, err = run_cli(args, capsys)
    assert rc == 130, err
    assert "interrupted" in err and "written whole or not at all" in err, err
    assert sorted(q.name for q in out.iterdir()) == ["notes.txt"]  # no temporary folder either
    monkeypatch.undo()
    rc, printed, err = run_cli(args, capsys)
    assert rc == 0, err
    names = sorted(q.name for q in out.iterdir())
    assert names == ["cost_scatter.png", "examples.png", "notes.txt", "performance_profile.png",
                     "report.json", "report.md", "runs"], names  # fmt: skip
    assert len(list((out / "runs").glob("*.json"))) >= 5
    assert str(out / "report.md") in printed


def test_a_staged_folder_appears_whole_even_if_ctrl_c_comes_while_it_moves(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import signal

    from attgym import io

    real = os.replace
    moved: list[str] = []

    def replace(src: Any, dst: Any) -> None:
        if not moved:
            signal.raise_signal(signal.SIGINT)  # Ctrl-C after the first file's move began
        real(src, dst)
        moved.append(Path(dst).name)

    dest = tmp_path / "d"
    before = signal.signal(signal.SIGINT, signal.default_int_handler)  # Python's own
    try:
        with pytest.raises(KeyboardInterrupt):
            with io.staged_folder(dest) as stage:
                (stage / "a.txt").write_text("a")
                (stage / "sub").mkdir()
                (stage / "sub" / "b.txt").write_text("b")
                monkeypatch.setattr(io.os, "replace", replace)
    finally:
        signal.signal(signal.SIGINT, before)
    monkeypatch.undo()
    assert moved == ["a.txt", "b.txt"]
    assert (dest / "a.txt").read_text() == "a" and (dest / "sub" / "b.txt").read_text() == "b"
    assert sorted(q.name for q in dest.iterdir()) == ["a.txt", "sub"]


def test_ctrl_c_guard_sends_again_a_ctrl_c_that_lands_in_numbas_callback() -> None:
    """Inside numba's unpickling the guard does not raise; the Ctrl-C comes back later."""
    import signal

    from attgym import io

    ns: dict[str, Any] = {"__name__": "numba.core.serialize", "signal": signal}
    exec("def _numba_unpickle():\n    signal.raise_signal(signal.SIGINT)\n    return 1\n", ns)
    before = signal.signal(signal.SIGINT, signal.default_int_handler)  # Python's own
    try:
        with io.ctrl_c_guard():
            assert ns["_numba_unpickle"]() == 1  # no KeyboardInterrupt inside it
            with pytest.raises(KeyboardInterrupt):
                t_end = time.monotonic() + 10.0
                while time.monotonic() < t_end:
                    time.sleep(0.001)
        with pytest.raises(KeyboardInterrupt):  # outside numba: at once
            with io.ctrl_c_guard():
                signal.raise_signal(signal.SIGINT)
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        with io.ctrl_c_guard():  # an ignored Ctrl-C stays ignored
            signal.raise_signal(signal.SIGINT)
    finally:
        signal.signal(signal.SIGINT, before)


def test_a_ctrl_c_during_compiled_calls_always_raises_keyboard_interrupt() -> None:
    """Real numba: a loop over a compiled function that returns a tuple with a new array.

    Unguarded, numba drops some of these interrupts or leaves them under its result (a
    ``SystemError``); guarded, every one is a ``KeyboardInterrupt``.
    """
    import signal
    import threading

    from numba import njit

    from attgym import io

    @njit(cache=False)
    def fresh(n: int) -> tuple[int, np.ndarray]:
        out = np.empty(n)
        for i in range(n):
            out[i] = i * 0.5
        return n, out  # a tuple: numba loses an interrupt raised while it boxes the array

    fresh(8)
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        for k in range(20):
            timer = threading.Timer(0.02 + 0.001 * k, signal.raise_signal, (signal.SIGINT,))
            with pytest.raises(KeyboardInterrupt), io.ctrl_c_guard():
                timer.start()
                t_end = time.monotonic() + 10.0
                while time.monotonic() < t_end:
                    fresh(20_000)
            timer.join()
    finally:
        signal.signal(signal.SIGINT, before)


# ------------------------------------------------------------------ fuzzers


def _lines_of(run: RunResult) -> list[str]:
    """The partial file of a run that saved all of ``run``'s results: header, then one a line."""
    head = references._header(
        get_suite("test", len(run)), run.solver, "metric", Objective(eta=references.REFERENCE_ETA)
    )
    return [json.dumps(head)] + [json.dumps(r.to_dict()) for r in run.results]


_BAD_INDEX = [4, 5, 999, 10**6, -1, True, 1.5, "2", None]
_BAD_COSTS = ["NaN", "Infinity", "-Infinity", "1e400", '"abc"', "null", '"nan"']


def test_fuzz_partial_lines_never_reach_a_stored_reference(
    tmp_path: Path, metric4: RunResult
) -> None:
    """Seeded fuzzer over partial-result lines: no forged or damaged line is ever stored.

    Each draw takes the partial file of a run that saved all 4 results and makes 1-3
    changes: a line's index (outside the suite, negative, not an integer, or another
    line's), a cost (NaN, infinite, too large for a float, a string, null), a second line
    for an index with other costs, a line for an index outside the suite with other
    costs, garbage, a torn last line. (The first line for an index, hash right, is the
    run's own record and trusted: the forged copies come after it.) The run then
    resumes. It must either finish, the stored file holding indices 0..3 once each and
    every result the fresh run's (but for its time), or, only where a line was given
    another instance's index (its hash then differs), refuse with ResultsMismatchError.
    Bounded: about 5 s.
    """
    rng = np.random.default_rng(20250301)
    suite = get_suite("test", 4)
    base = _lines_of(metric4)
    want = _stripped(metric4)
    t_end = time.perf_counter() + 30.0  # a hard bound; the draws take about 10 s
    finished = refused = 0
    for draw in range(60):
        if time.perf_counter() > t_end:
            break
        lines = list(base)
        relabelled = False
        for _ in range(int(rng.integers(1, 4))):
            k = int(rng.integers(1, len(lines)))
            kind = int(rng.integers(7))
            if kind == 0:  # a line's index: another instance's
                try:
                    rec = json.loads(lines[k])
                except ValueError:  # torn already
                    continue
                if isinstance(rec, dict) and type(rec.get("index")) is int:
                    j = int(rng.choice([i for i in range(4) if i != rec["index"]]))
                    lines[k] = json.dumps(rec | {"index": j})
                    relabelled = True
            elif kind == 6:  # a line's index: no index of the suite
                bad = _BAD_INDEX[int(rng.integers(len(_BAD_INDEX)))]
                lines[k] = re.sub(r'"index": [^,]+', f'"index": {json.dumps(bad)}', lines[k])
            elif kind == 1:  # a cost
                c = ("C0", "C1", "C2")[int(rng.integers(3))]
                bad = _BAD_COSTS[int(rng.integers(len(_BAD_COSTS)))]
                lines[k] = re.sub(rf'"{c}": [^,}}]+', f'"{c}": {bad}', lines[k])
            elif kind in (2, 3):  # a forged copy: a second line, or outside the suite
                src = base[int(rng.integers(1, len(base)))]
                if src not in lines:  # a second line needs its first, intact
                    continue
                costs = {c: float(rng.uniform(-10, 10)) for c in ("C0", "C1", "C2")}
                forged = json.loads(src) | ({"costs": costs} if '"success": true' in src else {})
                if kind == 3:
                    forged = forged | {"index": int(rng.integers(4, 10**6))}
                at = int(rng.integers(lines.index(src) + 1, len(lines) + 1))
                lines.insert(at, json.dumps(forged))
            elif kind == 4:  # garbage
                lines[k] = ("garbage", '{"suite": "test"}', "[1, 2]")[int(rng.integers(3))]
            else:  # torn: the last line cut short
                lines[-1] = lines[-1][: int(rng.integers(1, len(lines[-1])))]
        out = tmp_path / f"d{draw}" / "ref.json"
        out.parent.mkdir()
        torn = not lines[-1].endswith("}")
        out.with_name(out.name + references.PARTIAL_SUFFIX).write_text(
            "\n".join(lines) + ("" if torn else "\n")
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", references.PartialFileRepairedWarning)
            try:
                run = references.run_astar(suite, "metric", workers=1, progress=False, out=out)
            except references.ResultsMismatchError as exc:
                assert relabelled, (draw, lines, exc)
                assert not out.exists()
                refused += 1
                continue
        stored = RunResult.load(out)
        assert [r.index for r in stored.results] == [0, 1, 2, 3], (draw, lines)
        assert _stripped(stored) == _stripped(run) == want, (draw, lines)
        finished += 1
    assert finished >= 15 and refused >= 1, (finished, refused)


_NPZ_GOOD: dict[str, list[Any]] = {
    "obs_clip": [np.array(10.0), np.array(1e6), np.array(1e-3), np.array(3), np.array([5.0]),
                 np.float32(5.0)],
    "obs_epsilon": [np.array(0.0), np.array(1e-8), np.array(1.0), np.float32(1e-8)],
    "obs_mean": [np.zeros(D, np.float32), np.linspace(-1e3, 1e3, D), np.full(D, -0.5)],
    "obs_var": [np.ones(D, np.float32), np.linspace(0.1, 10.0, D), np.full(D, 1e6, np.float32)],
    "W0": [reference_arrays()["W0"], reference_arrays()["W0"].astype(np.float64)],
    "bout": [reference_arrays()["bout"], reference_arrays()["bout"].astype(np.float64)],
}  # fmt: skip
_NPZ_BAD: dict[str, list[Any]] = {
    "obs_clip": [np.array(np.nan), np.array(np.inf), np.array(0.0), np.array(-1.0),
                 np.array(1e30), np.array([5.0, 5.0]), np.array("10"), np.array(True)],
    "obs_epsilon": [np.array(-1e-8), np.array(np.nan), np.array(2.0), np.full(2, 1e-8)],
    "obs_mean": [np.r_[np.nan, np.zeros(D - 1)], np.full(D, np.inf), np.zeros(3),
                 np.zeros(D, np.float16), np.zeros(D, np.int64), np.array(["0"] * D), None],
    "obs_var": [np.r_[-1.0, np.ones(D - 1)], np.full(D, np.nan), np.ones(D + 1),
                np.ones(D, np.float16), None],
    "W0": [reference_arrays()["W0"].astype(np.float16), reference_arrays()["W0"].astype(np.int32),
           reference_arrays()["W0"].astype(np.complex64), np.full((D, 64), np.nan, np.float32),
           np.zeros((D + 1, 64), np.float32)],
    "bout": [np.full(52, np.inf, np.float32), reference_arrays()["bout"].astype(np.longdouble)],
}  # fmt: skip


def test_fuzz_policy_npz_fields_act_finitely_or_are_refused(tmp_path: Path) -> None:
    """Seeded fuzzer over a policy file's fields: in range, it acts; out of range, PolicyError.

    Each draw changes 1-3 fields of the shipped policy with observation normalisation:
    the normaliser's arrays and scalars and the weights' dtypes and values, from the
    ends of their ranges or beyond them. A draw with a bad value must raise PolicyError
    at load (never another exception); a draw without must load, give finite outputs
    and pick a valid action. Bounded: about 1 s.
    """
    from attgym.policies import MLPPolicy, PolicyError

    rng = np.random.default_rng(20250302)
    t_end = time.perf_counter() + 15.0
    good = bad_runs = 0
    for draw in range(80):
        if time.perf_counter() > t_end:
            break
        changes, bad = draw_fields(rng, _NPZ_GOOD, _NPZ_BAD, 3, 0.4)
        path = _npz(tmp_path, NORM | changes, f"p{draw}.npz")
        if bad:
            with pytest.raises(PolicyError):
                MLPPolicy.from_npz(path)
            bad_runs += 1
            continue
        pol = MLPPolicy.from_npz(path)
        x = rng.uniform(-1.0, 1.0, size=(4, D)).astype(np.float32)
        assert np.all(np.isfinite(pol.logits(x))), (draw, sorted(changes))
        mask = rng.random(52) < 0.3
        mask[int(rng.integers(52))] = True
        assert mask[pol.act(x[0], mask, None)], (draw, sorted(changes))
        good += 1
    assert good >= 15 and bad_runs >= 15, (good, bad_runs)


def test_docs_page_lists_the_new_ranges() -> None:
    text = (ROOT / "docs" / "limits.md").read_text()
    for needle in (
        "`[1, 100000]`",  # max_steps
        "`[0, 4294967295]`",  # seeds
        "`[1, 1e12]`",  # budgets
        "encodes as UTF-8",  # names
        "`obs_clip`: one number in `(0, 1e6]`",
        "`obs_epsilon`: one number in `[0, 1]`",
        "`float16`",
        "outside the suite",
        "each once",
        "a key twice",
        "staged_folder",
        "deepcopy",
        "tests/test_input_integrity.py",
    ):
        assert needle in text, needle

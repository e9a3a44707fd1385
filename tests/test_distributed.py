"""The suite runners on Ray (attgym.benchmark.distributed): same results as locally.

One local Ray for the module: 2 CPUs, every server on the loopback interface only
(``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0`` makes Ray take 127.0.0.1 as the node address),
no dashboard; shut down at the end. Skipped only when Ray is not installed.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")  # before Ray is imported
ray = pytest.importorskip("ray")

from attgym.benchmark import distributed  # noqa: E402
from attgym.benchmark.references import PARTIAL_SUFFIX, run_astar  # noqa: E402
from attgym.benchmark.results import InstanceResult, RunResult  # noqa: E402
from attgym.benchmark.runner import run_policy  # noqa: E402
from attgym.scenarios import get_suite  # noqa: E402
from baselines import run_references  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
N = 24  # instances of the `test` suite used here (3-20 ms each for effort A*)


class Interrupt(Exception):
    """Stands in for a Ctrl-C of the driver."""


@pytest.fixture(scope="module")
def cluster():
    t0 = time.monotonic()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        assert time.monotonic() - t0 < 120
        host = ray.get_runtime_context().gcs_address.rsplit(":", 1)[0]
        assert host == "127.0.0.1", f"the test cluster must be loopback only, got {host}"
        yield ray
    finally:
        ray.shutdown()


@pytest.fixture(scope="module")
def suite():
    return get_suite("test", N)


@pytest.fixture(scope="module")
def local(suite):
    return run_astar(suite, "effort", "C1", workers=1, progress=False)


def _strip(results) -> list[dict]:
    return [r.to_dict() | {"wall_time_s": None} for r in results]


def _is_descendant(pid: int, ancestor: int) -> bool:
    while pid > 1:
        if pid == ancestor:
            return True
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
        except OSError:
            return False
        pid = int(stat.rsplit(")", 1)[1].split()[1])  # field 4: the parent's pid
    return False


def _ray_task_pids(name: str) -> list[int]:
    """Workers of this test's Ray (descendants of this process) running task ``name``.

    Ray sets a worker's process title to ``ray::<function>`` while it runs a task; other
    Ray instances on the machine are never touched.
    """
    pids = []
    for p in Path("/proc").iterdir():
        if not p.name.isdigit():
            continue
        try:
            cmd = (p / "cmdline").read_bytes()
        except OSError:
            continue
        if cmd.startswith(f"ray::{name}".encode()) and _is_descendant(int(p.name), os.getpid()):
            pids.append(int(p.name))
    return pids


def test_references_equal_the_local_run(cluster, suite, local, tmp_path):
    out = tmp_path / "ref.json"
    opts = distributed.RayOptions(batch_size=3)
    got = run_astar(suite, "effort", "C1", progress=False, out=out, ray=opts)
    assert _strip(got.results) == _strip(local.results)
    assert all(r.wall_time_s > 0 for r in got.results if r.success)
    assert not Path(str(out) + PARTIAL_SUFFIX).exists()
    assert _strip(RunResult.load(out).results) == _strip(local.results)
    # the command line, with the default batch size
    rc = run_references.main(
        ["--suite", "test", "--size", "6", "--solvers", "astar-effort-C1",
         "--root", str(tmp_path / "refs"), "--ray", "--quiet"]
    )  # fmt: skip
    assert rc == 0
    cli = RunResult.load(tmp_path / "refs" / "test-v2" / "astar-effort-C1.json")
    assert _strip(cli.results) == _strip(local.results[:6])


def test_a_killed_worker_loses_nothing(cluster, suite, local, tmp_path):
    out = tmp_path / "ref.json"
    killed: list[int] = []

    def kill_one_worker(r: InstanceResult) -> None:
        deadline = time.monotonic() + 5.0
        while not killed and time.monotonic() < deadline:
            pids = _ray_task_pids("_astar_batch")
            if pids:
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])

    opts = distributed.RayOptions(batch_size=4, max_retries=3)
    got = run_astar(
        suite, "effort", "C1", progress=False, out=out, ray=opts, on_result=kill_one_worker
    )
    assert killed, "no worker was found running a task"
    assert _strip(got.results) == _strip(local.results)
    assert all(r.failure is None or "Worker" not in r.failure for r in got.results)


def test_an_interrupted_driver_resumes_with_only_the_missing(cluster, suite, local, tmp_path):
    out = tmp_path / "ref.json"
    partial = Path(str(out) + PARTIAL_SUFFIX)
    opts = distributed.RayOptions(batch_size=2)
    seen: list[int] = []

    def interrupt_after_five(r: InstanceResult) -> None:
        seen.append(r.index)
        if len(seen) == 5:
            raise Interrupt

    with pytest.raises(Interrupt):
        run_astar(
            suite, "effort", "C1", progress=False, out=out, ray=opts,
            on_result=interrupt_after_five,
        )  # fmt: skip
    assert not out.exists()
    lines = partial.read_text().splitlines()
    assert len(lines) == 1 + 5 and json.loads(lines[0])["attgym_partial"] == 1
    again: list[int] = []
    got = run_astar(
        suite, "effort", "C1", progress=False, out=out, ray=opts,
        on_result=lambda r: again.append(r.index),
    )  # fmt: skip
    assert sorted(again) == sorted(set(range(N)) - set(seen))
    assert _strip(got.results) == _strip(local.results)


def _raise_on(batch: list[int], bad: int) -> list[int]:
    if bad in batch:
        raise ValueError(f"instance {bad} is bad")
    return list(batch)


def _die_on(batch: list[int], bad: int) -> list[int]:
    if bad in batch:
        os._exit(3)
    return list(batch)


def test_a_failing_task_fails_only_its_instance(cluster):
    opts = distributed.RayOptions(batch_size=4, max_retries=0)
    got = list(distributed.run_batches(opts, _raise_on, range(10), (6,), lambda i, t: (i, t)))
    assert sorted(x for x in got if isinstance(x, int)) == [0, 1, 2, 3, 4, 5, 7, 8, 9]
    assert [x for x in got if isinstance(x, tuple)] == [(6, "error: ValueError: instance 6 is bad")]
    # a worker that dies on every retry: its instance is recorded as a failure, alone
    got = list(distributed.run_batches(opts, _die_on, range(6), (2,), lambda i, t: (i, t)))
    fails = [x for x in got if isinstance(x, tuple)]
    assert sorted(x for x in got if isinstance(x, int)) == [0, 1, 3, 4, 5]
    assert len(fails) == 1 and fails[0][0] == 2 and fails[0][1].startswith("error: ")


def test_evaluate_on_ray_equals_the_local_run(cluster, tmp_path):
    s = get_suite("test", 8)
    want = run_policy("greedy", s, progress=False)
    got = run_policy("greedy", s, progress=False, ray=distributed.RayOptions(batch_size=3))
    assert _strip(got.results) == _strip(want.results)
    from attgym.cli import main

    for name, extra in (("local", []), ("ray", ["--ray"])):
        rc = main(["evaluate", "--policy", "greedy", "--suite", "test", "--limit", "5",
                   "--quiet", "--out", str(tmp_path / name), *extra])  # fmt: skip
        assert rc == 0
    a, b = (RunResult.load(tmp_path / n / "greedy-test-v2.json") for n in ("local", "ray"))
    assert _strip(a.results) == _strip(b.results)


def test_unreachable_address_is_a_clear_bounded_error():
    t0 = time.monotonic()
    p = subprocess.run(
        [sys.executable, "-m", "baselines.run_references", "--suite", "test", "--size", "2",
         "--quiet", "--ray", "127.0.0.1:1"],
        cwd=ROOT, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert time.monotonic() - t0 < 30
    assert p.returncode == 2, p.stderr
    msg = p.stderr.strip().splitlines()
    assert len(msg) == 1 and "127.0.0.1:1" in msg[0] and "Traceback" not in p.stderr


def test_ray_not_installed_says_what_to_install(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    with pytest.raises(distributed.RayUnavailableError, match=r"pip install 'attgym\[ray\]'"):
        distributed.ensure_connected(distributed.RayOptions())
    rc = run_references.main(["--suite", "test", "--size", "2", "--quiet", "--ray"])
    assert rc == 2
    assert "pip install 'attgym[ray]'" in capsys.readouterr().err
    with pytest.raises(ValueError, match="batch_size"):
        distributed.RayOptions(batch_size=0)


TINY_TRAIN = [
    "-n", "256", "--n-envs", "2", "--vec", "dummy",
    "--hyperparams", "n_steps:128", "batch_size:64", "n_epochs:2",
    "policy_kwargs:dict(net_arch=[32, 32])",
    "--env-kwargs", "suite_size:16", "--eval-episodes", "4",
    "--save-freq", "0", "--eval-freq", "0", "--no-progress", "-v", "0",
]  # fmt: skip


@pytest.mark.training
def test_tune_sweep_of_two_trials_selects_on_val_and_resumes(cluster, tmp_path):
    pytest.importorskip("sb3_contrib")
    from training import sweep

    out = tmp_path / "sweep"
    argv = ["--out", str(out), "--seeds", "0", "1", "--", *TINY_TRAIN]
    assert sweep.main(argv) == 0
    doc = json.loads((out / "summary.json").read_text())
    trials = doc["trials"]
    assert doc["selection_suite"] == "val" and len(trials) == 2
    assert sorted(t["seed"] for t in trials) == [0, 1]
    scores = {t["name"]: t["val_mean_return"] for t in trials}
    assert doc["best"] == max(scores, key=lambda k: scores[k])
    md = (out / "summary.md").read_text()
    for t in trials:
        run = json.loads((Path(t["run_dir"]) / "run.json").read_text())
        assert run["eval"]["suite"] == "val" and run["seed"] == t["seed"]
        assert run["final_eval"]["mean_return"] == t["val_mean_return"]
        assert (Path(t["run_dir"]) / "tb").is_dir()
        assert t["name"] in md and f"{t['val_mean_return']:.4f}" in md
    # a rerun restores the Tune experiment; finished trials are not trained again
    stamp = {t["name"]: (Path(t["run_dir"]) / "run.json").stat().st_mtime_ns for t in trials}
    assert sweep.main(argv) == 0
    again = json.loads((out / "summary.json").read_text())
    assert again["best"] == doc["best"]
    for t in trials:
        assert (Path(t["run_dir"]) / "run.json").stat().st_mtime_ns == stamp[t["name"]]
    # other settings in the same --out are refused; an unfinished run resumes
    assert sweep.main(["--out", str(out), "--seeds", "0", "--", *TINY_TRAIN]) == 2
    settings = json.loads((out / "sweep.json").read_text())
    half = tmp_path / "half"
    half.mkdir()
    (half / "state.json").write_text("{}")
    args = sweep.trial_argv(settings, {"seed": 0, "hp": {}}, half)
    assert args[:3] == ["--log-dir", str(half), "--resume"] and "--hyperparams" not in args


def test_sweep_arguments_are_checked():
    sweep = pytest.importorskip("training.sweep")
    assert sweep.parse_grid([["lr:1e-4", "3e-4"]]) == {"lr": ["1e-4", "3e-4"]}
    assert sweep.parse_random(["ent_coef:loguniform(1e-4, 0.1)"]) == {
        "ent_coef": ("loguniform", 1e-4, 0.1)
    }
    for bad in (["x:normal(0, 1)"], ["x:uniform(2, 1)"], ["x:loguniform(0, 1)"], ["nokey"]):
        with pytest.raises(ValueError):
            sweep.parse_random(bad)
    with pytest.raises(ValueError, match="distinct"):
        sweep.parse_grid([["lr:1", "1"]])
    assert sweep.trial_name(0, {"a": 0.1}) == sweep.trial_name(0, {"a": "0.1"})

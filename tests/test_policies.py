"""Policies: the .npz MLP, the SB3 .zip weights-only path, built-ins, load_policy."""

from __future__ import annotations

import io
import json
import pickle
import subprocess
import sys
import textwrap
import zipfile
from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest

from attgym.benchmark.references import load_reference
from attgym.benchmark.runner import run_policy
from attgym.envs import ConstrainedSlewEnv
from attgym.policies import (
    AStarPolicy,
    ExternalModelWarning,
    GreedyPolicy,
    MLPPolicy,
    PolicyError,
    RandomPolicy,
    load_policy,
    load_sb3_zip_weights,
)
from attgym.scenarios import get_suite

OBS, NA = 229, 52


@pytest.fixture(scope="module")
def suite3():
    return get_suite("test", 3)


def _tiny_mlp(path: Path, seed: int = 0, hidden=(16, 8), activation="tanh", **extra) -> dict:
    rng = np.random.default_rng(seed)
    sizes = [OBS, *hidden, NA]
    arrays: dict = {}
    for m in range(len(hidden)):
        arrays[f"W{m}"] = rng.normal(size=(sizes[m + 1], sizes[m])).astype(np.float32)
        arrays[f"b{m}"] = rng.normal(size=sizes[m + 1]).astype(np.float32)
    arrays["Wout"] = rng.normal(size=(NA, sizes[-2])).astype(np.float32)
    arrays["bout"] = rng.normal(size=NA).astype(np.float32)
    arrays["activation"] = np.array(activation)
    arrays["obs_dim"] = np.array(OBS)
    arrays["n_actions"] = np.array(NA)
    arrays["env_id"] = np.array("attgym/ConstrainedSlew-v0")
    arrays["env_kwargs_json"] = np.array(json.dumps({"cost": "C1", "max_cones": 8}))
    arrays["algo"] = np.array("MaskablePPO")
    arrays["meta_json"] = np.array(json.dumps({"seed": seed}))
    arrays.update(extra)
    np.savez(path, **arrays)
    return arrays


def _forward(arrays: dict, obs: np.ndarray, act=np.tanh) -> np.ndarray:
    x = obs.astype(np.float64)
    m = 0
    while f"W{m}" in arrays:
        x = act(arrays[f"W{m}"].astype(np.float64) @ x + arrays[f"b{m}"])
        m += 1
    return arrays["Wout"].astype(np.float64) @ x + arrays["bout"]


# --------------------------------------------------------------------------- npz


def test_npz_round_trip_actions_valid_and_masked(tmp_path, suite3):
    f = tmp_path / "pol.npz"
    arrays = _tiny_mlp(f)
    pol = MLPPolicy.from_npz(f)
    assert (pol.obs_dim, pol.n_actions, pol.activations) == (OBS, NA, ["tanh", "tanh"])
    assert pol.name == "mlp:pol" and pol.algo == "MaskablePPO" and pol.meta == {"seed": 0}
    env = ConstrainedSlewEnv(suite=suite3, cost="C1")
    pol.check_env(env)
    obs, info = env.reset(options={"index": 0})
    masked_mattered = False
    for _ in range(6):
        mask = info["action_mask"]
        a = pol.act(obs, mask, env)
        z = _forward(arrays, obs)
        np.testing.assert_allclose(pol.logits(obs), z, rtol=1e-4, atol=1e-4)
        assert mask[a]
        assert a == int(np.argmax(np.where(mask, pol.logits(obs), -np.inf)))
        masked_mattered |= not mask[int(np.argmax(z))]
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            break
    assert masked_mattered  # the unmasked argmax was a masked action at some step
    # writing (attgym-mlp-policy, (in, out) layout) and reading again: the same network
    g = pol.to_npz(tmp_path / "again.npz")
    with np.load(g, allow_pickle=False) as z:
        assert str(z["format"]) == "attgym-mlp-policy" and z["W0"].shape == (OBS, 16)
    pol2 = MLPPolicy.from_npz(g)
    x = np.random.default_rng(1).uniform(-1, 1, size=OBS)
    np.testing.assert_array_equal(pol.logits(x), pol2.logits(x))


def test_npz_training_layout_equals_torch_layout(tmp_path):
    """training/export.py's (in, out) file and the (out, in) file give the same outputs."""
    a = _tiny_mlp(tmp_path / "oi.npz", seed=4)
    io_arrays = dict(a)
    for k in ("W0", "W1", "Wout"):
        io_arrays[k] = np.ascontiguousarray(a[k].T)
    io_arrays.update(
        format=np.array("attgym-mlp-policy"), format_version=np.array(1), n_hidden=np.array(2)
    )
    np.savez(tmp_path / "io.npz", **io_arrays)
    p1 = MLPPolicy.from_npz(tmp_path / "oi.npz")
    p2 = MLPPolicy.from_npz(tmp_path / "io.npz")
    x = np.random.default_rng(2).uniform(-1, 1, size=(7, OBS)).astype(np.float32)
    np.testing.assert_array_equal(p1.logits(x), p2.logits(x))
    assert p2.logits(x).dtype == np.float32
    # a layout that can not be told apart is refused
    sq = {
        "W0": np.zeros((4, 4), np.float32),
        "b0": np.zeros(4, np.float32),
        "Wout": np.zeros((4, 4), np.float32),
        "bout": np.zeros(4, np.float32),
        "activation": np.array("tanh"),
        "obs_dim": np.array(4),
        "n_actions": np.array(4),
    }
    np.savez(tmp_path / "sq.npz", **sq)
    with pytest.raises(PolicyError, match="fit both"):
        MLPPolicy.from_npz(tmp_path / "sq.npz")
    io_arrays["format_version"] = np.array(2)
    np.savez(tmp_path / "v2.npz", **io_arrays)
    with pytest.raises(PolicyError, match="version 2"):
        MLPPolicy.from_npz(tmp_path / "v2.npz")


ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize(
    "rel",
    [
        "attgym/data/policies/reference.npz",
        "docs/results/learning/scratch-default/policies/seed_0.npz",
        "docs/results/learning/scratch-turn/policies/seed_1.npz",
    ],
)
def test_a_stored_policy_read_and_written_again_has_the_same_bytes(tmp_path, rel):
    """The one writer (``write_policy_npz``) keeps the entry order, so a rewrite is exact."""
    src = ROOT / rel
    if not src.is_file():
        pytest.skip(f"{rel} is not in this checkout")
    out = MLPPolicy.from_npz(src).to_npz(tmp_path / "again.npz")
    assert out.read_bytes() == src.read_bytes()


def test_the_mlp_writer_gives_the_bytes_of_its_layout(tmp_path):
    """``write_npz``: the layers, then the header entries in the format's order."""
    from attgym.policies.npz import write_npz

    rng = np.random.default_rng(0)
    layers = [
        (rng.normal(size=(OBS, 8)).astype(np.float32), rng.normal(size=8).astype(np.float32)),
        (rng.normal(size=(8, NA)).astype(np.float32), rng.normal(size=NA).astype(np.float32)),
    ]
    meta = {"seed": 1, "when": np.float64(2.5)}  # a value JSON has no type for: its str
    norm = {"obs_mean": np.zeros(OBS, np.float32), "obs_var": np.ones(OBS, np.float32)}
    want = {
        "W0": layers[0][0], "b0": layers[0][1], "Wout": layers[1][0], "bout": layers[1][1],
        "activation": np.array("relu"), "n_hidden": np.array(1, dtype=np.int64),
        "obs_dim": np.array(OBS, dtype=np.int64), "n_actions": np.array(NA, dtype=np.int64),
        "output": np.array("logits"), "algo": np.array("ppo"),
        "env_id": np.array("attgym/ConstrainedSlew-v1"),
        "env_kwargs_json": np.array(json.dumps({"mask_visited": True}, sort_keys=True)),
        "meta_json": np.array(json.dumps(meta, sort_keys=True, default=str)),
        "format": np.array("attgym-mlp-policy"), "format_version": np.array(1, dtype=np.int64),
        **norm,
    }  # fmt: skip
    buf = io.BytesIO()
    np.savez(buf, **want)
    got = write_npz(
        tmp_path / "p.npz", layers, activation="relu", output="logits", algo="ppo",
        env_id="attgym/ConstrainedSlew-v1", env_kwargs={"mask_visited": True}, meta=meta,
        normalisation=norm,
    )  # fmt: skip
    assert got.read_bytes() == buf.getvalue()
    with pytest.raises(TypeError, match=r"env_kwargs\[bad\]"):
        write_npz(
            tmp_path / "q.npz", layers, activation="relu", output="logits", algo="ppo",
            env_id="x", env_kwargs={"bad": object()}, meta={},
        )  # fmt: skip
    assert not (tmp_path / "q.npz").exists()


def test_training_export_matches(tmp_path, suite3):
    """A MaskablePPO exported by training/export.py acts as model.predict does."""
    pytest.importorskip("torch")
    sb3c = pytest.importorskip("sb3_contrib")
    export = pytest.importorskip("training.export")
    env = ConstrainedSlewEnv(suite=suite3, cost="C1")
    model = sb3c.MaskablePPO("MlpPolicy", env, n_steps=16, batch_size=16, seed=1, device="cpu")
    f = export.export_npz(model, tmp_path / "policy.npz", env_kwargs={"cost": "C1"})
    pol = MLPPolicy.from_npz(f)
    ref = export.NpzPolicy(f)
    obs, info = env.reset(options={"index": 0})
    for _ in range(8):
        m = info["action_mask"]
        np.testing.assert_array_equal(pol.logits(obs), ref.forward(obs))
        a = pol.act(obs, m, env)
        b, _ = model.predict(obs, action_masks=m, deterministic=True)
        assert a == int(b) == int(ref.predict(obs, m))
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            break


def test_masked_argmax_never_picks_masked_action(tmp_path):
    f = tmp_path / "p.npz"
    arrays = _tiny_mlp(f)
    arrays["bout"] = np.zeros(NA, dtype=np.float32)
    arrays["bout"][5] = 1e6  # action 5 dominates the logits
    np.savez(f, **arrays)
    pol = MLPPolicy.from_npz(f)
    x = np.zeros(OBS)
    mask = np.ones(NA, dtype=bool)
    assert pol.act(x, mask, None) == 5
    mask[5] = False
    a = pol.act(x, mask, None)
    assert a != 5 and mask[a]
    with pytest.raises(PolicyError, match="allows no action"):
        pol.act(x, np.zeros(NA, dtype=bool), None)


def test_npz_relu_and_normalisation(tmp_path):
    f = tmp_path / "relu.npz"
    mean = np.full(OBS, 0.5)
    var = np.full(OBS, 4.0)
    arrays = _tiny_mlp(f, activation="relu", obs_mean=mean, obs_var=var)
    pol = MLPPolicy.from_npz(f)
    x = np.random.default_rng(3).uniform(-1, 1, size=OBS)
    xn = np.clip((x - mean) / np.sqrt(var + 1e-8), -10, 10)
    np.testing.assert_allclose(
        pol.logits(x), _forward(arrays, xn, lambda v: np.maximum(v, 0)), rtol=1e-4, atol=1e-4
    )
    # without the normalisation the outputs differ
    assert not np.allclose(pol.logits(x), _forward(arrays, x, lambda v: np.maximum(v, 0)))


def test_npz_errors(tmp_path, suite3):
    # pickled object arrays are refused (allow_pickle=False)
    f = tmp_path / "obj.npz"
    _tiny_mlp(f, meta_json=np.array([{"x": 1}], dtype=object))
    with pytest.raises(PolicyError, match="unpickling"):
        MLPPolicy.from_npz(f)
    # a missing array is named
    g = tmp_path / "missing.npz"
    arrays = _tiny_mlp(g)
    del arrays["Wout"]
    np.savez(g, **arrays)
    with pytest.raises(PolicyError, match="'Wout'"):
        MLPPolicy.from_npz(g)
    # layers that do not chain
    h = tmp_path / "chain.npz"
    arrays = _tiny_mlp(h)
    arrays["W1"] = np.zeros((8, 7), dtype=np.float32)
    np.savez(h, **arrays)
    with pytest.raises(PolicyError, match="do not chain"):
        MLPPolicy.from_npz(h)
    # unknown activation
    k = tmp_path / "act.npz"
    _tiny_mlp(k, activation="gelu")
    with pytest.raises(PolicyError, match="activation 'gelu'"):
        MLPPolicy.from_npz(k)
    # wrong observation size for the environment
    pol = MLPPolicy([np.zeros((4, 159)), np.zeros((NA, 4))], [np.zeros(4), np.zeros(NA)])
    env = ConstrainedSlewEnv(suite=suite3)
    with pytest.raises(PolicyError, match=r"size 159.*gives 229.*max_cones=1"):
        pol.check_env(env)
    assert pol.env_kwargs == {"max_cones": 1}  # inferred, so run_policy builds a fitting env
    bad_actions = MLPPolicy([np.zeros((10, OBS))], [np.zeros(10)])
    with pytest.raises(PolicyError, match="10 actions"):
        bad_actions.check_env(env)
    with pytest.raises(PolicyError, match="does not exist"):
        MLPPolicy.from_npz(tmp_path / "nope.npz")


def test_policy_with_fewer_cones_runs_in_matching_env(tmp_path):
    # a network for max_cones=4 (obs 189) is evaluated in an environment with max_cones=4
    rng = np.random.default_rng(0)
    pol = MLPPolicy([rng.normal(size=(NA, 189))], [np.zeros(NA)], name="small")
    res = run_policy(pol, get_suite("paper", 1), progress=False)
    assert len(res) == 1 and res.solver == "small"


# --------------------------------------------------------------------------- SB3 zip


UNPICKLED: list[str] = []


class _Boom:
    """Unpickling this runs code (which the weights-only path must never do)."""

    def __reduce__(self):
        return (_explode, ("unpickled",))


def _explode(msg):  # pragma: no cover - must never run
    UNPICKLED.append(msg)
    return 0


def _fake_sb3_zip(path: Path, torch, hidden=(64, 64), seed=0):
    torch.manual_seed(seed)
    sizes = [OBS, *hidden]
    sd = {}
    for m in range(len(hidden)):
        lin = torch.nn.Linear(sizes[m], sizes[m + 1])
        sd[f"mlp_extractor.policy_net.{2 * m}.weight"] = lin.weight.detach().clone()
        sd[f"mlp_extractor.policy_net.{2 * m}.bias"] = lin.bias.detach().clone()
        v = torch.nn.Linear(sizes[m], sizes[m + 1])
        sd[f"mlp_extractor.value_net.{2 * m}.weight"] = v.weight.detach().clone()
        sd[f"mlp_extractor.value_net.{2 * m}.bias"] = v.bias.detach().clone()
    head = torch.nn.Linear(sizes[-1], NA)
    sd["action_net.weight"] = head.weight.detach().clone()
    sd["action_net.bias"] = head.bias.detach().clone()
    vh = torch.nn.Linear(sizes[-1], 1)
    sd["value_net.weight"], sd["value_net.bias"] = vh.weight.detach(), vh.bias.detach()
    buf = io.BytesIO()
    torch.save(sd, buf)
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("data", pickle.dumps(_Boom()))
        zf.writestr("policy.pth", buf.getvalue())
        zf.writestr("_stable_baselines3_version", "2.3.0")
    return sd


def test_sb3_zip_reads_weights_only(tmp_path, monkeypatch):
    torch = pytest.importorskip("torch")
    UNPICKLED.clear()
    f = tmp_path / "model.zip"
    sd = _fake_sb3_zip(f, torch)
    read: list[str] = []
    orig = zipfile.ZipFile.read

    def spy(self, name, pwd=None):
        read.append(name if isinstance(name, str) else name.filename)
        return orig(self, name, pwd)

    monkeypatch.setattr(zipfile.ZipFile, "read", spy)
    with pytest.warns(ExternalModelWarning, match="only its actor weights"):
        pol = load_policy(str(f))
    assert read == ["policy.pth"]  # the pickled 'data' entry is never read
    assert UNPICKLED == []
    assert pol.obs_dim == OBS and pol.n_actions == NA and pol.name == "sb3:model"
    # the numpy forward pass equals torch's (tanh, SB3's default)
    x = torch.rand(5, OBS) * 2 - 1
    h = x
    for m in range(2):
        lin_w, lin_b = (
            sd[f"mlp_extractor.policy_net.{2 * m}.weight"],
            sd[f"mlp_extractor.policy_net.{2 * m}.bias"],
        )
        h = torch.tanh(h @ lin_w.T + lin_b)
    z = (h @ sd["action_net.weight"].T + sd["action_net.bias"]).detach().numpy()
    np.testing.assert_allclose(pol.logits(x.numpy()), z, rtol=1e-5, atol=1e-5)
    # relu is an option
    with pytest.warns(ExternalModelWarning):
        relu = load_policy(str(f), activation="relu")
    assert relu.activations == ["relu", "relu"]


def test_sb3_zip_refuses_pickled_objects_in_weights(tmp_path):
    torch = pytest.importorskip("torch")
    f = tmp_path / "evil.zip"
    buf = io.BytesIO()
    torch.save({"action_net.weight": _Boom()}, buf)
    with zipfile.ZipFile(f, "w") as zf:
        zf.writestr("policy.pth", buf.getvalue())
    UNPICKLED.clear()
    with pytest.warns(ExternalModelWarning), pytest.raises(PolicyError):
        load_sb3_zip_weights(f)
    assert UNPICKLED == []  # torch.load(weights_only=True) refused to run the object
    g = tmp_path / "nopth.zip"
    with zipfile.ZipFile(g, "w") as zf:
        zf.writestr("data", b"{}")
    with pytest.warns(ExternalModelWarning), pytest.raises(PolicyError, match=r"policy\.pth"):
        load_sb3_zip_weights(g)


def test_sb3_zip_matches_maskable_ppo(tmp_path, suite3):
    """A real MaskablePPO file: the weights-only policy acts like SB3's own predict."""
    pytest.importorskip("torch")
    sb3c = pytest.importorskip("sb3_contrib")
    env = ConstrainedSlewEnv(suite=suite3, cost="C1")
    model = sb3c.MaskablePPO("MlpPolicy", env, n_steps=16, batch_size=16, seed=0, device="cpu")
    f = tmp_path / "ppo.zip"
    model.save(f)
    with pytest.warns(ExternalModelWarning):
        safe = load_policy(str(f))
    with pytest.warns(ExternalModelWarning, match="UNPICKLES"):
        trusted = load_policy(str(f), trust=True)
    obs, info = env.reset(options={"index": 1})
    for _ in range(8):
        m = info["action_mask"]
        a = safe.act(obs, m, env)
        assert a == trusted.act(obs, m, env)
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            break


# --------------------------------------------------------------------------- built-ins


def test_builtins_end_to_end(suite3):
    ref = load_reference(suite3, "astar-effort-C1")
    g = run_policy("greedy", suite3, progress=False)
    assert g.solver == "greedy" and g.seed is None and g.success_rate == 1.0
    for r in g.results:
        assert r.success and set(r.costs) == {"C0", "C1", "C2"} and r.steps >= 1
        assert r.wall_time_s > 0 and r.waypoints is not None
    r1 = run_policy("random", suite3, seed=7, progress=False)
    r2 = run_policy(RandomPolicy(), suite3, seed=7, progress=False)
    assert r1.seed == 7
    assert [x.to_dict() | {"wall_time_s": 0} for x in r1.results] == [
        x.to_dict() | {"wall_time_s": 0} for x in r2.results
    ]
    for r in r1.results:
        assert r.success or r.failure in ("truncated", "dead_end")
    a = run_policy("astar", suite3, progress=False)
    assert a.solver == "astar-effort-C1"
    for x, y in zip(a.results, ref.results, strict=True):
        # paths and expansions are promised node for node on every machine; costs only
        # to rounding (the stored reference may come from another CPU)
        assert x.success and x.waypoints == y.waypoints and x.expansions == y.expansions
        assert x.costs == pytest.approx(y.costs, rel=1e-12)


def test_astar_policy_acts_in_env_along_its_plan(suite3):
    from attgym.planning import plan

    pol = AStarPolicy("effort", "C1")
    env = ConstrainedSlewEnv(suite=suite3, cost="C1")
    obs, info = env.reset(options={"index": 2})
    pol.reset(env)
    done = False
    while not done:
        obs, _, term, trunc, info = env.step(pol(obs, info["action_mask"], env))
        done = term or trunc
    assert info["is_success"]
    p = plan(suite3[2], method="effort", cost="C1")
    np.testing.assert_array_equal(info["node_path"], p.node_path)


def test_greedy_avoids_revisits(suite3):
    env = ConstrainedSlewEnv(suite=suite3)
    obs, info = env.reset(options={"index": 0})
    pol = GreedyPolicy()
    pol.reset(env)
    seen = [env.node]
    done = False
    while not done:
        obs, _, term, trunc, info = env.step(pol.act(obs, info["action_mask"], env))
        seen.append(env.node)
        done = term or trunc
    assert info["is_success"] and len(set(seen)) == len(seen)


def test_load_policy_specs(tmp_path, monkeypatch, suite3):
    import attgym.policies as P

    monkeypatch.setattr(P, "REFERENCE_POLICY_PATH", tmp_path / "none" / "reference.npz")
    with pytest.raises(PolicyError, match="Train one"):
        load_policy("reference")
    _tiny_mlp(tmp_path / "reference.npz")
    monkeypatch.setattr(P, "REFERENCE_POLICY_PATH", tmp_path / "reference.npz")
    assert load_policy("reference").name == "reference"
    with pytest.raises(PolicyError, match="unknown policy 'nonsense'"):
        load_policy("nonsense")
    with pytest.raises(PolicyError, match="cannot import module"):
        load_policy("no_such_module_xyz:act")
    mod = tmp_path / "my_agent_mod.py"
    mod.write_text(
        textwrap.dedent(
            """
            import numpy as np

            def first_valid(obs, mask, env):
                return int(np.flatnonzero(mask)[0])
            """
        )
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    pol = load_policy("my_agent_mod:first_valid")
    assert pol.name == "my_agent_mod:first_valid"
    res = run_policy(pol, suite3, progress=False)
    assert len(res) == 3
    with pytest.raises(PolicyError, match="has no 'missing'"):
        load_policy("my_agent_mod:missing")
    assert isinstance(load_policy("astar-metric"), AStarPolicy)


def test_no_rl_framework_imported_at_module_level():
    code = (
        "import sys, attgym, attgym.policies, attgym.cli\n"
        "import attgym.benchmark.runner, attgym.benchmark.references\n"
        "import attgym.commands.evaluate, attgym.commands.benchmark, attgym.commands.report\n"
        "attgym.cli.build_parser()\n"
        "bad = [m for m in ('torch', 'stable_baselines3', 'sb3_contrib') if m in sys.modules]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_rollout_policy_is_greedy_on_the_rollout_rank():
    from attgym.envs import ConstrainedSlewEnv
    from attgym.envs.constrained_slew import observation_layout
    from attgym.policies import PolicyError, RolloutPolicy, load_policy

    pol = load_policy("rollout")
    assert isinstance(pol, RolloutPolicy) and pol.env_kwargs["rollout_features"]
    with pytest.raises(PolicyError, match="rollout_features"):
        pol.check_env(ConstrainedSlewEnv(suite="test", suite_size=1))
    env = ConstrainedSlewEnv(suite="test", suite_size=3, **pol.env_kwargs)
    pol.check_env(env)
    lay = observation_layout(env.max_cones, False, True)
    for i in range(3):
        obs, info = env.reset(options={"index": i})
        while True:
            a = pol.act(obs, info["action_mask"], env)
            rank = obs[lay["slot_rollout_rank"]]
            valid = np.flatnonzero(info["action_mask"])
            assert info["action_mask"][a] and rank[a] == rank[valid].min()
            assert obs[lay["slot_rollout_best"]][a] == 1.0
            obs, _, term, trunc, info = env.step(a)
            if term or trunc:
                break
        assert term


def test_rollout_feasible_policy_follows_the_feasibility_hint():
    from attgym.benchmark.runner import policy_env
    from attgym.envs.constrained_slew import observation_layout
    from attgym.envs.constrained_slew_v1 import ConstrainedSlewEnvV1
    from attgym.policies import FeasibleRolloutPolicy, PolicyError, load_policy

    pol = load_policy("rollout-feasible")
    assert isinstance(pol, FeasibleRolloutPolicy)
    with pytest.raises(PolicyError, match="feasibility_features"):
        pol.check_env(ConstrainedSlewEnvV1(suite="test", suite_size=1, rollout_features=True))
    env = policy_env(pol, "test")
    assert isinstance(env, ConstrainedSlewEnvV1) and env.feasibility_features
    lay = observation_layout(env.max_cones, False, True, True)
    n_hint = n_feasible = 0
    for i in range(6):
        obs, info = env.reset(options={"index": i})
        while True:
            a = pol.act(obs, info["action_mask"], env)
            mask = info["action_mask"]
            hint = (obs[lay["slot_rollout_feasible_best"]] > 0.5) & mask
            rank = obs[lay["slot_rollout_rank"]]
            assert mask[a]
            if hint.any():
                n_hint += 1
                assert hint[a] and rank[a] == rank[hint].min()
            else:
                assert rank[a] == rank[mask].min()
            obs, _, term, trunc, info = env.step(a)
            if term or trunc:
                break
        n_feasible += bool(info["is_success"])
    assert n_hint > 0 and n_feasible >= 5


def test_v1_policy_with_feasibility_features_runs_in_v1(tmp_path, suite3):
    """An ``.npz`` trained in v1 (env_id, feasibility_features) is run in v1, not v0."""
    from attgym.benchmark.runner import policy_env
    from attgym.envs.constrained_slew import observation_layout
    from attgym.envs.constrained_slew_v1 import ConstrainedSlewEnvV1

    kw = {"rollout_features": True, "mask_visited": True, "feasibility_features": True}
    n_obs = observation_layout(8, False, True, True)["slot_rollout_feasible_best"].stop
    rng = np.random.default_rng(1)
    f = tmp_path / "v1.npz"
    np.savez(
        f,
        W0=rng.normal(size=(8, n_obs)).astype(np.float32),
        b0=np.zeros(8, np.float32),
        Wout=rng.normal(size=(NA, 8)).astype(np.float32),
        bout=np.zeros(NA, np.float32),
        activation=np.array("tanh"),
        obs_dim=np.array(n_obs),
        n_actions=np.array(NA),
        env_id=np.array("attgym/ConstrainedSlew-v1"),
        env_kwargs_json=np.array(json.dumps(kw)),
        algo=np.array("maskable_ppo"),
    )
    pol = MLPPolicy.from_npz(f)
    env = policy_env(pol, suite3)
    assert isinstance(env, ConstrainedSlewEnvV1) and env.feasibility_features
    assert env.observation_space.shape == (n_obs,)
    run = run_policy(pol, suite3, progress=False)
    assert len(run.results) == 3
    # a v0 environment cannot host it (nor its observation, which lacks the v1 block)
    with pytest.raises(PolicyError, match="trained in environment"):
        pol.check_env(ConstrainedSlewEnv(suite=suite3, rollout_features=True, mask_visited=True))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("activation", ["tanh", "relu", ["relu", "tanh", "tanh"]])
def test_compiled_forward_matches_its_numpy_definition(dtype, activation):
    """The compiled forward pass is act(h @ W.T + b) per layer; a batch row is one call."""
    rng = np.random.default_rng(7)
    sizes = [OBS, 32, 16, 8, NA]
    Ws = [(rng.normal(size=(o, i)) / np.sqrt(i)).astype(dtype) for i, o in pairwise(sizes)]
    bs = [rng.normal(size=o).astype(dtype) for o in sizes[1:]]
    pol = MLPPolicy(Ws, bs, activation)
    acts = [activation] * 3 if isinstance(activation, str) else activation
    fns = {"tanh": np.tanh, "relu": lambda v: np.maximum(v, 0)}
    x = rng.normal(size=(20, OBS)).astype(dtype)
    x[rng.random(x.shape) < 0.5] = 0.0  # sparse, as the observations are
    h = x
    for W, b, a in zip(Ws[:-1], bs[:-1], acts, strict=True):
        h = fns[a](h @ W.T + b)
    want = h @ Ws[-1].T + bs[-1]
    got = pol.logits(x)
    assert got.dtype == dtype and got.shape == (20, NA)
    tol = 1e-5 if dtype == np.float32 else 1e-12
    np.testing.assert_allclose(got, want, rtol=tol, atol=tol)
    for r in (0, 7, 19):  # a batch row has the bits of the single observation
        np.testing.assert_array_equal(pol.logits(x[r]), got[r])
    assert pol.logits(x.reshape(4, 5, OBS)).shape == (4, 5, NA)

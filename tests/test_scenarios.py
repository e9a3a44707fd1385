"""Instance generator and benchmark suites (docs/design.md §7 and §8)."""

from __future__ import annotations

import importlib.util
import inspect
import json
import os
import pickle
import subprocess
import sys

import numpy as np
import pytest
import scipy.sparse.csgraph

from attgym.model.constraints import KeepIn, KeepOut, is_compliant
from attgym.model.mrp_grid import MRPGrid
from attgym.model.scenario import Scenario
from attgym.model.trajectory import Trajectory
from attgym.scenarios import SUITES, Suite, get_suite, sample
from attgym.scenarios.sampling import SAMPLE_DEFAULTS, InfeasibleError, hops
from attgym.scenarios.suites import HARD_KWARGS, TRAIN_KWARGS

HAVE_PAPER = importlib.util.find_spec("attgym.scenarios.paper") is not None


def connected(sc: Scenario) -> bool:
    grid, i0, i1 = MRPGrid(sc.N, sc.constraints).with_endpoints(sc.sigma_start, sc.sigma_goal)
    _, lab = scipy.sparse.csgraph.connected_components(grid.adjacency(), directed=False)
    return bool(lab[i0] == lab[i1])


# -- the generator ----------------------------------------------------------------------------


def test_sample_is_a_function_of_the_seed():
    a, b = sample(5), sample(5)
    assert a == b and a.hash == b.hash and a.to_json() == b.to_json()
    assert sample(6).hash != a.hash
    assert sample(5, name="x").hash == a.hash  # the name is not part of the identity


def test_samples_are_feasible_and_in_range():
    seen_wheels: set[int] = set()
    seen_rest: set[bool] = set()
    for seed in range(12):
        sc = sample(seed)
        assert 5 <= sc.N <= 7 and 1 <= len(sc.constraints) <= 4
        assert sum(isinstance(c, KeepIn) for c in sc.constraints) <= 1
        assert bool(is_compliant(sc.constraints, sc.sigma_start))
        assert bool(is_compliant(sc.constraints, sc.sigma_goal))
        assert connected(sc)
        assert hops(sc) >= SAMPLE_DEFAULTS["min_hops"]
        for c in sc.constraints:
            lo, hi = SAMPLE_DEFAULTS["keep_in_deg" if isinstance(c, KeepIn) else "keep_out_deg"]
            assert lo <= c.half_angle_deg <= hi
        I_B = np.array(sc.spacecraft.I_B)
        assert np.all((np.diag(I_B) >= 1500.0) & (np.diag(I_B) <= 2000.0))
        rest = (
            not any(sc.omega_BN_B_start) and not any(sc.Omega_start) and not any(sc.omega_BN_B_goal)
        )
        if not rest:
            assert (
                np.linalg.norm(sc.omega_BN_B_start) <= 0.03
                and max(map(abs, sc.Omega_start)) <= 500.0
            )
        seen_rest.add(rest)
        seen_wheels.add(sc.spacecraft.M)
    assert seen_wheels == {3, 4} and seen_rest == {True, False}


def test_active_instances_block_the_direct_slew():
    for seed in range(4):
        sc = sample(seed, active_prob=1.0, n_cones=(2, 4))
        tr = Trajectory.fit(
            np.array([sc.sigma_BN_start, sc.sigma_BN_goal]), sc.omega_BN_B_start,
            sc.omega_BN_B_goal, sc.omega_avg,
        )  # fmt: skip
        assert tr.worst_margin(sc.constraints, 201)[0] < 0.0


def test_sample_options_are_honoured():
    sc = sample(1, n_cones=5, N=8, wheels=4, rest_to_rest_prob=1.0, keep_in_prob=0.0,
                inertia=(300.0, 400.0), inertia_tilt=True, min_hops=4)  # fmt: skip
    assert len(sc.constraints) == 5 and all(isinstance(c, KeepOut) for c in sc.constraints)
    assert sc.N == 8 and sc.spacecraft.M == 4 and hops(sc) >= 4
    assert not any(sc.Omega_start) and not any(sc.omega_BN_B_start)
    I_B = np.array(sc.spacecraft.I_B)
    assert np.abs(I_B - np.diag(np.diag(I_B))).max() > 1.0  # tilted principal axes
    ev = np.linalg.eigvalsh(I_B)
    assert np.all((ev > 300.0 - 1e-6) & (ev < 400.0 + 1e-6))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_cones": 0}, "n_cones"),
        ({"n_cones": (3, 2)}, "n_cones"),
        ({"N": 2}, "N="),
        ({"wheels": (3, 5)}, "wheels"),
        ({"keep_in_prob": 1.5}, "keep_in_prob"),
        ({"inertia": (100.0, 300.0)}, "triangle"),
        ({"keep_out_deg": (10.0, 190.0)}, "keep_out_deg"),
        ({"rate_max": -1.0}, "rate_max"),
        ({"omega_avg": 0.0}, "omega_avg"),
        ({"min_slew_deg": 180.0}, "min_slew_deg"),
        ({"min_hops": 0}, "min_hops"),
        ({"max_attempts": 0}, "max_attempts"),
    ],
)
def test_sample_rejects_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        sample(0, **kwargs)


def test_sample_rejects_bad_seeds_and_reports_infeasibility():
    for bad in (-1, 1.5, "3", True):
        with pytest.raises(ValueError, match="seed"):
            sample(bad)  # type: ignore[arg-type]
    with pytest.raises(InfeasibleError, match="no feasible instance"):
        sample(0, n_cones=16, keep_out_deg=(80.0, 85.0), keep_in_prob=0.0, max_attempts=2)


def test_sample_defaults_match_the_train_distribution():
    sig = inspect.signature(sample)
    assert SAMPLE_DEFAULTS == {
        k: p.default for k, p in sig.parameters.items() if p.kind is p.KEYWORD_ONLY and k != "name"
    }
    assert set(TRAIN_KWARGS) <= set(SAMPLE_DEFAULTS) and set(HARD_KWARGS) == set(TRAIN_KWARGS)


# -- serialisation and hash stability -----------------------------------------------------------


def _instances() -> list[Scenario]:
    out = [sample(2), get_suite("train", 2)[1], get_suite("test", 2)[0], get_suite("hard", 1)[0]]
    if HAVE_PAPER:
        out += list(get_suite("paper"))
    return out


def test_json_round_trip_is_exact():
    for sc in _instances():
        text = sc.to_json()
        back = Scenario.from_json(text)
        assert back == sc and back.to_json() == text and back.hash == sc.hash
        assert Scenario.from_dict(json.loads(json.dumps(sc.to_dict()))) == sc


_HASH_SCRIPT = """
import json
from attgym.scenarios import get_suite, sample
print(json.dumps({"sample": [sample(s).hash for s in (0, 1)],
                  "test": list(get_suite("test", 3).hashes()),
                  "hard": list(get_suite("hard", 1).hashes())}))
"""


def test_hashes_are_stable_across_processes():
    here = {
        "sample": [sample(s).hash for s in (0, 1)],
        "test": list(get_suite("test", 3).hashes()),
        "hard": list(get_suite("hard", 1).hashes()),
    }
    env = dict(os.environ, PYTHONHASHSEED="12345")
    out = subprocess.run(
        [sys.executable, "-c", _HASH_SCRIPT],
        capture_output=True,
        text=True,
        env=env,
        check=True,
        timeout=120,
    )
    assert json.loads(out.stdout.strip().splitlines()[-1]) == here


# -- suites -----------------------------------------------------------------------------------


def test_suite_seed_ranges_are_disjoint():
    names = ("train", "val", "test", "hard")
    ranges = [
        (s.seed_base, s.seed_base + s.max_size) for s in SUITES.values() if s.seed_base is not None
    ]
    assert len(ranges) == len(names)
    for i, (a0, a1) in enumerate(ranges):
        for b0, b1 in ranges[i + 1 :]:
            assert a1 <= b0 or b1 <= a0
    seeds = [set(get_suite(n).seeds) for n in names]
    h = [set(get_suite(n, 3).hashes()) for n in names]
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            assert not (seeds[i] & seeds[j]) and not (h[i] & h[j]), (names[i], names[j])


def test_suite_versions_stay_loadable_and_extend_the_old_ones():
    v1, v2 = get_suite("test-v1"), get_suite("test")
    assert (v1.id, len(v1), v2.id, len(v2)) == ("test-v1", 100, "test-v2", 2000)
    assert get_suite("test", version=1) is v1 and get_suite("test-v2") is v2
    assert len(get_suite("hard")) >= 300 and len(get_suite("val")) >= 200
    # v2 grew v1: the same seeds and instances, only the names differ
    assert v2.seeds[:100] == v1.seeds
    assert v2.hash_of(7) == v1.hash_of(7) and v2[7].replace(name="x") == v1[7].replace(name="x")
    assert pickle.loads(pickle.dumps(get_suite("hard-v1", 4))) is get_suite("hard-v1", 4)
    with pytest.raises(ValueError, match="no version 9"):
        get_suite("test", version=9)
    with pytest.raises(ValueError, match="unknown suite"):
        get_suite("test-v")


def test_suite_object():
    s = get_suite("test", 5)
    assert isinstance(s, Suite) and len(s) == 5 and s.name == "test" and s.version >= 1
    assert s.id == f"test-v{s.version}" and s is get_suite("test", 5)
    assert s[-1] == s[4] and s[0].name == f"{s.id}/0"
    assert get_suite("test", 3)[2] == s[2]  # a smaller suite is a prefix of a larger one
    assert len(s.hashes()) == 5 and len(set(s.hashes())) == 5
    m = s.manifest()
    assert (
        m["hashes"] == list(s.hashes())
        and m["seeds"] == list(s.seeds)
        and m["digest"] == s.digest()
    )
    json.dumps(m)
    assert pickle.loads(pickle.dumps(s)) is s
    assert [len(get_suite(n)) for n in ("train", "val", "test", "hard")] == [200, 300, 2000, 300]
    with pytest.raises(IndexError, match="out of range"):
        s[5]
    with pytest.raises(TypeError):
        s["0"]  # type: ignore[index]


@pytest.mark.parametrize(
    ("name", "size", "match"),
    [
        ("nope", None, "unknown suite"),
        ("test", 0, "size"),
        ("train", 10**7, "size"),
        ("paper", 5, "size"),
    ],
)
def test_get_suite_rejects_bad_arguments(name, size, match):
    with pytest.raises(ValueError, match=match):
        get_suite(name, size)


def test_hard_is_out_of_distribution():
    sc = get_suite("hard", 1)[0]
    assert sc.N >= 8 and len(sc.constraints) >= 3
    assert np.linalg.eigvalsh(np.array(sc.spacecraft.I_B)).max() <= 550.0 + 1e-9
    assert hops(sc) >= HARD_KWARGS["min_hops"]


@pytest.mark.skipif(not HAVE_PAPER, reason="attgym.scenarios.paper not written yet")
def test_paper_suite():
    from attgym.scenarios import paper_case

    s = get_suite("paper")
    assert len(s) == 4 and s.seeds == () and s.labels == ("a", "b", "c", "d")
    for i, case in enumerate("abcd"):
        assert s[i].hash == paper_case(case).hash
        assert s[i].name == f"paper-v{s.version}/{i}"

"""Scenario: validation, JSON round trip, stable hash, pickling (docs/design.md §9)."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import pickle
import subprocess
import sys
from typing import Any

import numpy as np
import pytest

from attgym.core.mrp import mrp_shadow, mrp_to_dcm
from attgym.model.constraints import KeepIn, KeepOut
from attgym.model.scenario import SCHEMA_VERSION, Scenario
from attgym.model.spacecraft import Spacecraft

KO = KeepOut((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), 20.0)
KI = KeepIn([(0.0, 0.0, 1.0), (0.0, 1.0, 0.0)], (0.0, 0.0, 1.0), 60.0)
# A passive 90 deg turn about z points the body x axis at +n_y (into KO's cone).
SIGMA_X_AT_Y = (0.0, 0.0, math.tan(math.pi / 8.0))


def rich() -> Scenario:
    """A scenario with every field away from its default."""
    return Scenario(
        spacecraft=Spacecraft.four_wheel(I_wt=0.12),
        constraints=(KO, KI),
        sigma_BN_start=(0.1, -0.2, 0.05),
        omega_BN_B_start=(1e-3, -2e-3, 5e-4),
        sigma_BN_goal=(-0.15, 0.1, 0.2),
        omega_BN_B_goal=(0.0, 1e-3, 0.0),
        Omega_start=(1.0, -2.0, 0.5, 3.0),
        N=9,
        omega_avg=0.02,
        fit="lsq",
        n_ctrl=8,
        time_law="rate",
        samples=250,
        wheel_method="rk4",
        eta=0.35,
        name="rich",
    )


# -- construction --------------------------------------------------------------------------


def test_defaults() -> None:
    sc = Scenario()
    assert sc.spacecraft == Spacecraft.three_wheel()
    assert sc.constraints == ()
    assert sc.N == 7 and sc.omega_avg == 0.03 and sc.samples == 100 and sc.eta == 0.0
    assert (sc.fit, sc.time_law, sc.wheel_method) == ("interp", "chord", "exact")
    assert sc.Omega_start == (0.0, 0.0, 0.0)
    assert Scenario(spacecraft=Spacecraft.four_wheel()).Omega_start == (0.0,) * 4
    np.testing.assert_array_equal(sc.sigma_start, [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(sc.sigma_goal, [0.5, 0.0, 0.0])


def test_fields_are_plain_python_values() -> None:
    sc = Scenario(
        sigma_BN_start=np.array([0.1, 0.2, 0.3]),
        omega_BN_B_start=[0, 0, 0],
        Omega_start=np.zeros(3),
        N=np.int64(5),
        samples=np.int32(50),
        omega_avg=np.float32(0.05),
        constraints=[KO],
    )
    assert isinstance(sc.constraints, tuple)
    for nm in ("sigma_BN_start", "omega_BN_B_start", "Omega_start"):
        v = getattr(sc, nm)
        assert isinstance(v, tuple) and all(type(x) is float for x in v), nm
    assert type(sc.N) is int and type(sc.samples) is int and type(sc.omega_avg) is float
    json.dumps(sc.to_dict())  # all JSON types


def test_frozen_and_replace_validates() -> None:
    sc = Scenario()
    with pytest.raises(dataclasses.FrozenInstanceError):
        sc.N = 5  # type: ignore[misc]
    assert sc.replace(N=5).N == 5
    with pytest.raises(ValueError, match="N"):
        sc.replace(N=1)


@pytest.mark.parametrize("field", ["sigma_BN_start", "sigma_BN_goal"])
def test_long_sigma_is_stored_as_short_set(field: str) -> None:
    long = np.array([0.6, -1.2, 0.9])
    sc = Scenario(**{field: tuple(long)})
    s = np.array(getattr(sc, field))
    assert np.linalg.norm(s) <= 1.0
    np.testing.assert_allclose(s, mrp_shadow(long), rtol=1e-15)
    np.testing.assert_allclose(mrp_to_dcm(s), mrp_to_dcm(long), atol=1e-14)
    # a short set and |sigma| = 1 are stored as given
    short = (0.3, -0.4, 0.5)
    assert getattr(Scenario(**{field: short}), field) == short
    assert getattr(Scenario(**{field: (0.0, -1.0, 0.0)}), field) == (0.0, -1.0, 0.0)


def test_long_and_short_sets_make_equal_scenarios() -> None:
    long = (0.0, 2.0, 0.0)
    assert Scenario(sigma_BN_start=long) == Scenario(sigma_BN_start=(0.0, -0.5, 0.0))


# -- validation ------------------------------------------------------------------------------

NAN, INF = float("nan"), float("inf")

INVALID: list[Any] = [
    pytest.param({"sigma_BN_start": (NAN, 0, 0)}, "sigma_BN_start must be finite", id="s0-nan"),
    pytest.param({"sigma_BN_start": (0, INF, 0)}, "sigma_BN_start must be finite", id="s0-inf"),
    pytest.param({"sigma_BN_goal": (0, 0, -INF)}, "sigma_BN_goal must be finite", id="sg-inf"),
    pytest.param({"sigma_BN_goal": (0.1, 0.2)}, r"sigma_BN_goal must be a 3-vector", id="sg-2"),
    pytest.param({"sigma_BN_start": np.zeros((3, 1))}, r"sigma_BN_start.*3-vector", id="s0-31"),
    pytest.param({"sigma_BN_start": 0.1}, r"sigma_BN_start.*3-vector", id="s0-scalar"),
    pytest.param({"omega_BN_B_start": (NAN, 0, 0)}, "omega_BN_B_start must be finite", id="w0-nan"),
    pytest.param({"omega_BN_B_goal": (0, INF, 0)}, "omega_BN_B_goal must be finite", id="wg-inf"),
    pytest.param({"omega_BN_B_goal": (0, 0, 0, 0)}, "omega_BN_B_goal.*3-vector", id="wg-4"),
    pytest.param({"omega_BN_B_start": ()}, "omega_BN_B_start.*3-vector", id="w0-empty"),
    pytest.param({"Omega_start": (0.0, 0.0)}, r"Omega_start.*M=3.*\(2,\)", id="Om-2"),
    pytest.param({"Omega_start": (0.0,) * 4}, r"Omega_start.*M=3.*\(4,\)", id="Om-4"),
    pytest.param(
        {"spacecraft": Spacecraft.four_wheel(), "Omega_start": (0.0,) * 3},
        r"Omega_start.*M=4.*\(3,\)",
        id="Om-3-for-4-wheels",
    ),
    pytest.param({"Omega_start": (0.0, NAN, 0.0)}, "Omega_start must be finite", id="Om-nan"),
    pytest.param({"Omega_start": (0.0, 0.0, INF)}, "Omega_start must be finite", id="Om-inf"),
    pytest.param({"N": 1}, r"N .*\[2, 20\].*1", id="N-1"),
    pytest.param({"N": 21}, r"N .*\[2, 20\].*21", id="N-21"),
    pytest.param({"N": 0}, r"N .*\[2, 20\]", id="N-0"),
    pytest.param({"N": -7}, r"N .*\[2, 20\]", id="N-negative"),
    pytest.param({"N": 7.0}, r"N .*integer.*7\.0", id="N-float"),
    pytest.param({"N": True}, r"N .*integer.*True", id="N-bool"),
    pytest.param({"N": "7"}, r"N .*integer.*'7'", id="N-str"),
    pytest.param({"omega_avg": 0.0}, r"omega_avg must be a positive.*0\.0", id="wavg-0"),
    pytest.param({"omega_avg": -0.03}, r"omega_avg must be a positive.*-0\.03", id="wavg-neg"),
    pytest.param({"omega_avg": NAN}, r"omega_avg must be a positive finite.*nan", id="wavg-nan"),
    pytest.param({"omega_avg": INF}, r"omega_avg must be a positive finite.*inf", id="wavg-inf"),
    pytest.param({"eta": -0.01}, r"eta .*\[0, 1\].*-0\.01", id="eta-neg"),
    pytest.param({"eta": 1.01}, r"eta .*\[0, 1\].*1\.01", id="eta-big"),
    pytest.param({"eta": NAN}, r"eta .*\[0, 1\].*nan", id="eta-nan"),
    pytest.param({"fit": "spline"}, r"fit must be 'interp' or 'lsq'.*'spline'", id="fit"),
    pytest.param({"fit": "LSQ"}, r"fit must be.*'LSQ'", id="fit-case"),
    pytest.param({"time_law": "linear"}, r"time_law must be 'chord' or 'rate'.*'linear'", id="tl"),
    pytest.param({"wheel_method": "euler"}, r"wheel_method must be 'exact' or 'rk4'", id="wm"),
    pytest.param({"wheel_method": None}, r"wheel_method must be.*None", id="wm-none"),
    pytest.param({"samples": 9}, r"samples .*\[10, 10000\].*9", id="samples-9"),
    pytest.param({"samples": 10001}, r"samples .*\[10, 10000\].*10001", id="samples-10001"),
    pytest.param({"samples": 100.0}, r"samples must be an integer", id="samples-float"),
    pytest.param({"samples": True}, r"samples must be an integer", id="samples-bool"),
    pytest.param({"n_ctrl": 4}, r"n_ctrl must be None or an integer >= 5.*4", id="nctrl-4"),
    pytest.param({"n_ctrl": 0}, r"n_ctrl .*>= 5", id="nctrl-0"),
    pytest.param({"n_ctrl": 6.0}, r"n_ctrl .*integer.*6\.0", id="nctrl-float"),
    pytest.param({"n_ctrl": True}, r"n_ctrl .*integer", id="nctrl-bool"),
    pytest.param(
        {"constraints": (KeepOut((1, 0, 0), (1, 0, 0), 20.0),)},
        r"start attitude.*violates KeepOut",
        id="start-in-keepout",
    ),
    pytest.param(
        {"constraints": (KO,), "sigma_BN_goal": SIGMA_X_AT_Y},
        r"goal attitude.*violates KeepOut",
        id="goal-in-keepout",
    ),
    pytest.param(
        {"constraints": (KeepIn((1, 0, 0), (0, 1, 0), 20.0),)},
        r"start attitude.*violates KeepIn",
        id="start-outside-keepin",
    ),
    pytest.param(
        {
            "constraints": (KeepIn([(1, 0, 0), (0, 0, 1)], (0, 1, 0), 30.0),),
            "sigma_BN_start": SIGMA_X_AT_Y,
            "sigma_BN_goal": (0.0, 0.0, 0.0),
        },
        r"goal attitude.*violates KeepIn",
        id="goal-outside-every-keepin",
    ),
]


@pytest.mark.parametrize(("kw", "match"), INVALID)
def test_invalid_scenario_raises(kw: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Scenario(**kw)


def test_keep_in_with_one_of_two_boresights_inside_is_fine() -> None:
    # body -y is 180 deg from +n_y at identity (outside), body +y is at 0 deg (inside)
    ki = KeepIn([(0, -1, 0), (0, 1, 0)], (0, 1, 0), 30.0)
    Scenario(constraints=(ki,), sigma_BN_goal=(0.0, 0.1, 0.0))


def test_constraint_check_uses_the_attitude_not_the_set() -> None:
    """A long start set is checked as the attitude it describes."""
    ko = KeepOut((1, 0, 0), (1, 0, 0), 20.0)  # violated at the identity
    long_identityish = mrp_shadow(np.array([1e-3, 0.0, 0.0]))  # ~identity, |sigma| = 1000
    with pytest.raises(ValueError, match="start attitude"):
        Scenario(constraints=(ko,), sigma_BN_start=tuple(long_identityish))


@pytest.mark.parametrize(
    ("kw", "exc"),
    [
        ({"spacecraft": {"I_B": 1}}, TypeError),
        ({"constraints": ("keep_out",)}, TypeError),
        ({"constraints": (KO.to_dict(),)}, TypeError),
    ],
)
def test_wrong_types_raise_type_error(kw: dict[str, Any], exc: type[Exception]) -> None:
    with pytest.raises(exc):
        Scenario(**kw)


@pytest.mark.parametrize(
    "kw",
    [
        {"N": 2},
        {"N": 20},
        {"samples": 10},
        {"samples": 10000},
        {"n_ctrl": 5},
        {"n_ctrl": None},
        {"eta": 0.0},
        {"eta": 1.0},
        {"eta": 1},
        {"omega_avg": 1e-4},
        {"omega_avg": 1.0},
    ],
)
def test_boundary_values_are_accepted(kw: dict[str, Any]) -> None:
    sc = Scenario(**kw)
    assert Scenario.from_json(sc.to_json()) == sc


# -- serialisation -----------------------------------------------------------------------------


def test_to_dict_from_dict_round_trip() -> None:
    sc = rich()
    d = sc.to_dict()
    assert d["schema"] == SCHEMA_VERSION
    assert {f.name for f in dataclasses.fields(Scenario)} | {"schema"} == set(d)
    back = Scenario.from_dict(d)
    assert back == sc
    assert back.to_dict() == d
    assert back.constraints == (KO, KI)
    assert isinstance(back.constraints[0], KeepOut) and isinstance(back.constraints[1], KeepIn)
    assert back.spacecraft.M == 4
    assert back.name == "rich"


@pytest.mark.parametrize("make", [rich, Scenario], ids=["rich", "default"])
def test_json_round_trip_is_unchanged(make: Any) -> None:
    sc = make()
    text = sc.to_json()
    assert json.loads(text) == json.loads(json.dumps(sc.to_dict()))
    back = Scenario.from_json(text)
    assert back == sc
    assert back.to_json() == text  # byte-identical
    assert back.hash == sc.hash
    # every float survives exactly
    np.testing.assert_array_equal(back.spacecraft.Gs_B_array, sc.spacecraft.Gs_B_array)
    assert back.sigma_BN_start == sc.sigma_BN_start and back.Omega_start == sc.Omega_start


def test_json_round_trip_of_long_set_input() -> None:
    sc = Scenario(sigma_BN_start=(0.3, 1.1, -0.7), sigma_BN_goal=(1.0, 1.0, 1.0))
    back = Scenario.from_json(sc.to_json())
    assert back == sc and back.to_json() == sc.to_json()


def test_to_json_is_canonical() -> None:
    text = rich().to_json()
    assert text == json.dumps(json.loads(text), sort_keys=True, separators=(",", ":"))


def test_from_dict_unknown_fields_are_named() -> None:
    d = Scenario().to_dict()
    d["colour"] = "red"
    d["Nn"] = 5
    with pytest.raises(ValueError, match=r"unknown scenario field.*'Nn'.*'colour'"):
        Scenario.from_dict(d)


def test_from_dict_unknown_constraint_field_raises() -> None:
    d = rich().to_dict()
    d["constraints"][0]["colour"] = "red"
    with pytest.raises(ValueError, match="colour"):
        Scenario.from_dict(d)


@pytest.mark.parametrize("schema", [0, 2, "1", None])
def test_from_dict_unsupported_schema(schema: Any) -> None:
    d = Scenario().to_dict()
    d["schema"] = schema
    with pytest.raises(ValueError, match="unsupported scenario schema"):
        Scenario.from_dict(d)


def test_from_dict_partial_dict_uses_defaults() -> None:
    assert Scenario.from_dict({"N": 5}) == Scenario(N=5)  # no schema: the current one


def test_from_dict_validates() -> None:
    d = Scenario().to_dict()
    d["eta"] = 2.0
    with pytest.raises(ValueError, match="eta"):
        Scenario.from_dict(d)


def test_from_dict_does_not_mutate_input() -> None:
    d = rich().to_dict()
    snapshot = json.dumps(d, sort_keys=True)
    Scenario.from_dict(d)
    assert json.dumps(d, sort_keys=True) == snapshot


def test_numpy_integer_n_ctrl_serialises() -> None:
    sc = Scenario(n_ctrl=np.int64(6))
    assert type(sc.n_ctrl) is int
    assert Scenario.from_json(sc.to_json()) == sc


def test_pickle_round_trip() -> None:
    sc = rich()
    back = pickle.loads(pickle.dumps(sc))
    assert back == sc
    assert back.hash == sc.hash
    assert hash(back) == hash(sc)


# -- identity hash -----------------------------------------------------------------------------


def test_hash_is_stable_and_ignores_name() -> None:
    a, b = rich(), rich()
    assert a.hash == b.hash
    assert len(a.hash) == 16 and int(a.hash, 16) >= 0
    assert a.replace(name="something else").hash == a.hash
    assert a.replace(name="").hash == a.hash
    assert hash(a) == hash(b) and len({a, b}) == 1


@pytest.mark.parametrize(
    "changes",
    [
        {"N": 8},
        {"eta": 0.36},
        {"omega_avg": 0.021},
        {"samples": 251},
        {"fit": "interp"},
        {"n_ctrl": 9},
        {"time_law": "chord"},
        {"wheel_method": "exact"},
        {"sigma_BN_goal": (-0.15, 0.1, 0.2000001)},
        {"sigma_BN_start": (0.1, -0.2, 0.06)},
        {"omega_BN_B_start": (1e-3, -2e-3, 6e-4)},
        {"omega_BN_B_goal": (0.0, 0.0, 0.0)},
        {"Omega_start": (1.0, -2.0, 0.5, 3.5)},
        {"constraints": (KI, KO)},
        {"constraints": (KO,)},
        {"constraints": (KO, KeepIn([(0.0, 0.0, 1.0), (0.0, 1.0, 0.0)], (0.0, 0.0, 1.0), 61.0))},
        {"spacecraft": Spacecraft.four_wheel(I_wt=0.13)},
        {"spacecraft": Spacecraft.four_wheel(I_wt=0.12, tilt_deg=31.0)},
    ],
    ids=lambda c: next(iter(c)),
)
def test_hash_changes_with_every_field(changes: dict[str, Any]) -> None:
    a = rich()
    b = a.replace(**changes)
    assert b != a
    assert b.hash != a.hash


_HASH_SNIPPET = (
    "import sys; from attgym.model.scenario import Scenario; "
    "print(Scenario.from_json(sys.stdin.read()).hash, Scenario().hash)"
)


def test_hash_is_stable_across_processes() -> None:
    sc = rich()
    seen = set()
    for seed in ("0", "12345"):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        out = subprocess.run(
            [sys.executable, "-c", _HASH_SNIPPET],
            input=sc.to_json(),
            capture_output=True,
            text=True,
            env=env,
            check=True,
            timeout=60,
        ).stdout.split()
        assert out == [sc.hash, Scenario().hash], (seed, out)
        seen.add(tuple(out))
    assert len(seen) == 1


def test_equal_scenarios_have_equal_hashes() -> None:
    a = Scenario(sigma_BN_start=(2.0, 0.0, 0.0))
    b = Scenario(sigma_BN_start=(-0.5, 0.0, 0.0))
    assert a == b
    assert a.hash == b.hash
    c = Scenario(omega_BN_B_goal=(-0.0, 0.0, 0.0))
    assert c == Scenario()
    assert c.hash == Scenario().hash

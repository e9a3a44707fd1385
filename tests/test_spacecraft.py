"""Spacecraft: presets, paper values, eq. 17, minimum-norm map, validation (docs/design.md §5)."""

from __future__ import annotations

import dataclasses
import json
import math
import pickle
from typing import Any

import numpy as np
import pytest

from attgym.model.spacecraft import Spacecraft

SEED = 20221019
PAPER_I_B = np.diag([1700.0, 1700.0, 1800.0])


def random_spacecraft(rng: np.random.Generator, M: int) -> Spacecraft:
    A = rng.normal(size=(3, 3))
    I_B = A @ A.T + 3.0 * np.eye(3)
    I_B = 0.5 * (I_B + I_B.T)
    G = rng.normal(size=(3, M))
    G /= np.linalg.norm(G, axis=0)
    return Spacecraft(
        I_B=I_B, Gs_B=G, I_ws=float(rng.uniform(0.05, 0.5)), I_wt=float(rng.uniform(0.05, 0.5))
    )


def I_RW_eq17(I_B: np.ndarray, Gs: np.ndarray, I_wt: float) -> np.ndarray:
    """Eq. 17 built literally: a frame (g_s, g_t, g_g) per wheel, transverse terms summed."""
    out = np.array(I_B, dtype=float).copy()
    for g_s in Gs.T:
        helper = np.eye(3)[int(np.argmin(np.abs(g_s)))]
        g_t = np.cross(g_s, helper)
        g_t /= np.linalg.norm(g_t)
        g_g = np.cross(g_s, g_t)
        frame = np.column_stack([g_s, g_t, g_g])
        assert np.allclose(frame.T @ frame, np.eye(3), atol=1e-14)
        assert np.isclose(np.linalg.det(frame), 1.0)
        out += I_wt * (np.outer(g_t, g_t) + np.outer(g_g, g_g))
    return out


# -- presets and paper values ------------------------------------------------------------


def test_paper_defaults() -> None:
    for sc in (Spacecraft(), Spacecraft.three_wheel(), Spacecraft.four_wheel()):
        np.testing.assert_array_equal(sc.I_B_array, PAPER_I_B)
        assert sc.I_ws == 0.16
        assert sc.I_wt == 0.16
    assert Spacecraft() == Spacecraft.three_wheel()


def test_three_wheel_preset_is_identity_axes() -> None:
    sc = Spacecraft.three_wheel()
    assert sc.M == 3
    np.testing.assert_array_equal(sc.Gs_B_array, np.eye(3))
    np.testing.assert_allclose(sc.Gs_pinv, np.eye(3), atol=1e-15)


def test_four_wheel_preset_geometry() -> None:
    sc = Spacecraft.four_wheel()
    G = sc.Gs_B_array
    assert sc.M == 4
    assert G.shape == (3, 4)
    np.testing.assert_allclose(np.linalg.norm(G, axis=0), 1.0, atol=1e-15)
    np.testing.assert_allclose(G[2], np.sin(np.radians(30.0)), atol=1e-15)
    np.testing.assert_allclose(G[2], 0.5, atol=1e-15)
    assert np.linalg.matrix_rank(G) == 3
    # wheel order +x, -x, +y, -y, each tilted 30 deg towards +b_z
    c = math.cos(math.radians(30.0))
    np.testing.assert_allclose(G[:2].T, [[c, 0.0], [-c, 0.0], [0.0, c], [0.0, -c]], atol=1e-15)
    tilt = np.degrees(np.arcsin(G[2]))
    np.testing.assert_allclose(tilt, 30.0, atol=1e-12)


def test_four_wheel_other_tilt() -> None:
    G = Spacecraft.four_wheel(tilt_deg=45.0).Gs_B_array
    np.testing.assert_allclose(G[2], math.sqrt(0.5), atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(G, axis=0), 1.0, atol=1e-15)


def test_presets_take_custom_inertias() -> None:
    I_B = np.diag([10.0, 20.0, 30.0])
    sc = Spacecraft.four_wheel(I_B=I_B, I_ws=0.2, I_wt=0.1)
    np.testing.assert_array_equal(sc.I_B_array, I_B)
    assert (sc.I_ws, sc.I_wt) == (0.2, 0.1)


# -- derived arrays ----------------------------------------------------------------------


@pytest.mark.parametrize("which", ["three", "four", "random5", "random3"])
def test_I_RW_matches_eq17(which: str) -> None:
    rng = np.random.default_rng(SEED)
    sc = {
        "three": Spacecraft.three_wheel,
        "four": Spacecraft.four_wheel,
        "random5": lambda: random_spacecraft(rng, 5),
        "random3": lambda: random_spacecraft(rng, 3),
    }[which]()
    ref = I_RW_eq17(sc.I_B_array, sc.Gs_B_array, sc.I_wt)
    np.testing.assert_allclose(sc.I_RW, ref, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(sc.I_RW, sc.I_RW.T, atol=0.0)
    assert np.linalg.eigvalsh(sc.I_RW).min() > 0.0


def test_I_RW_paper_values() -> None:
    # 3 wheels on the axes: each axis gets 2 transverse wheels -> + 2 I_wt on the diagonal
    np.testing.assert_allclose(
        Spacecraft.three_wheel().I_RW, PAPER_I_B + 2 * 0.16 * np.eye(3), rtol=1e-15
    )
    # 4 wheels tilted 30 deg: I_RW = I_B + I_wt (4 I - Gs Gs^T); Gs Gs^T = diag(1.5, 1.5, 1)
    np.testing.assert_allclose(
        Spacecraft.four_wheel().I_RW,
        PAPER_I_B + 0.16 * np.diag([2.5, 2.5, 3.0]),
        rtol=1e-15,
        atol=1e-12,
    )


@pytest.mark.parametrize("M", [3, 4, 6])
def test_Gs_pinv_is_minimum_norm_right_inverse(M: int) -> None:
    rng = np.random.default_rng(SEED + M)
    sc = random_spacecraft(rng, M) if M != 4 else Spacecraft.four_wheel()
    G, P = sc.Gs_B_array, sc.Gs_pinv
    assert P.shape == (M, 3)
    np.testing.assert_allclose(G @ P, np.eye(3), atol=1e-13)
    np.testing.assert_allclose(P, np.linalg.pinv(G), atol=1e-13)
    # null space of Gs (dimension M - 3)
    _, _, Vt = np.linalg.svd(G)
    N = Vt[3:].T
    for _ in range(20):
        x = rng.normal(size=3)
        u = P @ x
        np.testing.assert_allclose(G @ u, x, atol=1e-13)
        u_lstsq = np.linalg.lstsq(G, x, rcond=None)[0]  # numpy's minimum-norm solution
        np.testing.assert_allclose(u, u_lstsq, atol=1e-13)
        np.testing.assert_allclose(N.T @ u, 0.0, atol=1e-13)  # orthogonal to the null space
        for _ in range(5):
            other = u + N @ rng.normal(size=M - 3)
            np.testing.assert_allclose(G @ other, x, atol=1e-12)
            assert np.linalg.norm(other) >= np.linalg.norm(u) - 1e-14


def test_derived_arrays_are_read_only() -> None:
    sc = Spacecraft.four_wheel()
    for arr in (sc.I_B_array, sc.Gs_B_array, sc.I_RW, sc.Gs_pinv):
        with pytest.raises(ValueError, match="read-only"):
            arr[0, 0] = 1.0
    np.testing.assert_array_equal(sc.I_B_array, PAPER_I_B)


def test_frozen() -> None:
    sc = Spacecraft()
    with pytest.raises(dataclasses.FrozenInstanceError):
        sc.I_ws = 1.0  # type: ignore[misc]


def test_inputs_are_normalised_to_float_tuples() -> None:
    sc = Spacecraft(I_B=np.diag([1, 2, 3]), Gs_B=np.eye(3, dtype=int), I_ws=1, I_wt=2)
    assert isinstance(sc.I_B, tuple) and all(isinstance(r, tuple) for r in sc.I_B)
    assert all(type(x) is float for r in sc.I_B for x in r)
    assert all(type(x) is float for r in sc.Gs_B for x in r)
    assert type(sc.I_ws) is float and type(sc.I_wt) is float
    assert sc == Spacecraft(I_B=((1.0, 0, 0), (0, 2.0, 0), (0, 0, 3.0)), I_ws=1.0, I_wt=2.0)


# -- validation ----------------------------------------------------------------------------

_NONSYM = [[1700.0, 5.0, 0.0], [0.0, 1700.0, 0.0], [0.0, 0.0, 1800.0]]
_INDEF = [[1700.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1800.0]]
_SING = [[1700.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1800.0]]
_NAN_IB = [[np.nan, 0.0, 0.0], [0.0, 1700.0, 0.0], [0.0, 0.0, 1800.0]]
_INF_IB = [[1700.0, 0.0, 0.0], [0.0, np.inf, 0.0], [0.0, 0.0, 1800.0]]
_G_COPLANAR = [[1.0, 0.0, 0.6, -0.8], [0.0, 1.0, 0.8, 0.6], [0.0, 0.0, 0.0, 0.0]]
_G_NONUNIT = [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 1.0]]
_G_NAN = [[1.0, 0.0, 0.0], [0.0, np.nan, 0.0], [0.0, 0.0, 1.0]]

INVALID: list[Any] = [
    pytest.param({"I_B": _NONSYM}, r"I_B must be symmetric.*5\.0", id="I_B-nonsymmetric"),
    pytest.param({"I_B": _INDEF}, r"I_B must be positive definite.*-1\.0", id="I_B-indefinite"),
    pytest.param({"I_B": _SING}, r"I_B must be positive definite.*0\.0", id="I_B-singular"),
    pytest.param({"I_B": -PAPER_I_B}, r"positive definite.*-1800", id="I_B-negative"),
    pytest.param({"I_B": _NAN_IB}, r"I_B must be finite.*nan", id="I_B-nan"),
    pytest.param({"I_B": _INF_IB}, r"I_B must be finite.*inf", id="I_B-inf"),
    pytest.param({"I_B": np.eye(2)}, r"I_B must have shape \(3, 3\).*\(2, 2\)", id="I_B-2x2"),
    pytest.param({"I_B": np.ones(3)}, r"I_B must have shape \(3, 3\).*\(3,\)", id="I_B-vector"),
    pytest.param({"Gs_B": np.eye(3)[:, :2]}, r"M >= 3.*\(3, 2\)", id="Gs-M2"),
    pytest.param({"Gs_B": np.eye(4)}, r"Gs_B must have shape \(3, M\).*\(4, 4\)", id="Gs-4rows"),
    pytest.param({"Gs_B": np.ones(3)}, r"Gs_B must have shape.*\(3,\)", id="Gs-1d"),
    pytest.param({"Gs_B": np.ones((3, 4, 1))}, r"Gs_B must have shape", id="Gs-3d"),
    pytest.param({"Gs_B": _G_NONUNIT}, r"unit vectors.*2\.0", id="Gs-nonunit"),
    pytest.param({"Gs_B": _G_NAN}, r"Gs_B must be finite.*nan", id="Gs-nan"),
    pytest.param({"Gs_B": _G_COPLANAR}, r"Gs_B must span.*rank 3", id="Gs-rank2"),
    pytest.param({"Gs_B": np.eye(3)[:, [0, 1, 1]]}, r"rank 3", id="Gs-repeated-axis"),
    pytest.param({"I_ws": 0.0}, r"I_ws must be a positive.*0\.0", id="I_ws-zero"),
    pytest.param({"I_ws": -0.1}, r"I_ws must be a positive.*-0\.1", id="I_ws-negative"),
    pytest.param({"I_ws": np.nan}, r"I_ws must be a positive finite.*nan", id="I_ws-nan"),
    pytest.param({"I_wt": 0.0}, r"I_wt must be a positive.*0\.0", id="I_wt-zero"),
    pytest.param({"I_wt": -2.0}, r"I_wt must be a positive.*-2\.0", id="I_wt-negative"),
    pytest.param({"I_wt": np.inf}, r"I_wt must be a positive finite.*inf", id="I_wt-inf"),
]


@pytest.mark.parametrize(("kw", "match"), INVALID)
def test_invalid_spacecraft_raises_naming_value_and_rule(kw: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Spacecraft(**kw)


def test_tiny_asymmetry_is_accepted() -> None:
    I_B = PAPER_I_B.copy()
    I_B[0, 1] = 1e-13
    Spacecraft(I_B=I_B)  # relative asymmetry below 1e-12 of max|I_B|: accepted


def test_rank_error_names_the_rank_found() -> None:
    with pytest.raises(ValueError, match=r"rank 3.*(rank|got)\D*2"):
        Spacecraft(Gs_B=_G_COPLANAR)


@pytest.mark.parametrize("M", [3, 4])
def test_unit_tolerance_accepts_rounded_axes(M: int) -> None:
    G = Spacecraft.four_wheel().Gs_B_array if M == 4 else np.eye(3)
    Spacecraft(Gs_B=np.round(G, 15))  # a round-off away from unit length: fine


# -- serialisation, pickling, hashing ---------------------------------------------------------


@pytest.mark.parametrize("which", ["three", "four", "random5"])
def test_dict_round_trip(which: str) -> None:
    rng = np.random.default_rng(SEED + 7)
    sc = {
        "three": Spacecraft.three_wheel,
        "four": Spacecraft.four_wheel,
        "random5": lambda: random_spacecraft(rng, 5),
    }[which]()
    d = sc.to_dict()
    assert set(d) == {"I_B", "Gs_B", "I_ws", "I_wt"}
    back = Spacecraft.from_dict(d)
    assert back == sc
    np.testing.assert_array_equal(back.Gs_B_array, sc.Gs_B_array)
    # through JSON text, bit for bit
    text = json.dumps(d)
    back2 = Spacecraft.from_dict(json.loads(text))
    assert back2 == sc
    assert json.dumps(back2.to_dict()) == text


def test_to_dict_layout() -> None:
    d = Spacecraft.four_wheel().to_dict()
    assert np.shape(d["Gs_B"]) == (3, 4)  # rows of the 3 x M matrix
    assert np.shape(d["I_B"]) == (3, 3)
    assert d["I_ws"] == 0.16 and d["I_wt"] == 0.16


def test_from_dict_rejects_unknown_keys() -> None:
    d = Spacecraft().to_dict()
    d["bogus"] = 1
    with pytest.raises(ValueError, match="bogus"):
        Spacecraft.from_dict(d)


def test_from_dict_missing_key_is_value_error() -> None:
    d = Spacecraft().to_dict()
    del d["I_wt"]
    with pytest.raises(ValueError, match="I_wt"):
        Spacecraft.from_dict(d)


def test_from_dict_validates() -> None:
    d = Spacecraft().to_dict()
    d["I_ws"] = -1.0
    with pytest.raises(ValueError, match="I_ws"):
        Spacecraft.from_dict(d)


@pytest.mark.parametrize("which", ["three", "four"])
def test_pickle_round_trip(which: str) -> None:
    sc = Spacecraft.three_wheel() if which == "three" else Spacecraft.four_wheel()
    _ = sc.I_RW, sc.Gs_pinv  # populate the caches before pickling
    back = pickle.loads(pickle.dumps(sc))
    assert back == sc
    assert hash(back) == hash(sc)
    np.testing.assert_array_equal(back.I_RW, sc.I_RW)
    np.testing.assert_array_equal(back.Gs_pinv, sc.Gs_pinv)
    assert not back.I_RW.flags.writeable
    with pytest.raises(dataclasses.FrozenInstanceError):
        back.I_wt = 1.0  # type: ignore[misc]


def test_hashable_and_equality() -> None:
    a, b = Spacecraft.four_wheel(), Spacecraft.four_wheel()
    assert a == b and hash(a) == hash(b)
    _ = a.I_RW  # a populated cache must not affect equality or hashing
    assert a == b and hash(a) == hash(b)
    c = Spacecraft.four_wheel(I_wt=0.17)
    d = Spacecraft.four_wheel(tilt_deg=31.0)
    e = Spacecraft.three_wheel()
    assert len({a, b, c, d, e}) == 4
    assert a != c and a != d and a != e
    assert {a: 1}[b] == 1

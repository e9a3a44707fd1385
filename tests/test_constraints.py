"""Keep-out / keep-in constraints: cosine rules, margins, validation, serialisation."""

from __future__ import annotations

import dataclasses
import json
import math
import pickle

import numpy as np
import pytest

from attgym.core import cones
from attgym.core.mrp import mrp_shadow
from attgym.model.constraints import (
    KeepIn,
    KeepOut,
    as_constraints,
    constraint_from_dict,
    is_compliant,
    margins_deg,
    require_compliant,
)

RNG_SEED = 20220918


def random_unit(rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    v = rng.normal(size=(3,) if n is None else (n, 3))
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def random_attitudes(rng: np.random.Generator, n: int) -> np.ndarray:
    """Random MRPs: inside the ball, on the unit sphere, and shadow sets (|sigma| > 1)."""
    inner = random_unit(rng, n) * rng.uniform(0.0, 1.0, size=(n, 1))
    sphere = random_unit(rng, n)
    shadow = mrp_shadow(random_unit(rng, n) * rng.uniform(0.05, 1.0, size=(n, 1)))
    return np.concatenate([inner, sphere, shadow, np.zeros((1, 3))])


def dcm_brute(sigma: np.ndarray) -> np.ndarray:
    """[BN] from the principal rotation (e, Phi = 4 atan|sigma|), independent of mrp_to_dcm."""
    n = float(np.linalg.norm(sigma))
    if n == 0.0:
        return np.eye(3)
    e = sigma / n
    phi = 4.0 * math.atan(n)
    ex = np.array([[0.0, -e[2], e[1]], [e[2], 0.0, -e[0]], [-e[1], e[0], 0.0]])
    return math.cos(phi) * np.eye(3) + (1.0 - math.cos(phi)) * np.outer(e, e) - math.sin(phi) * ex


def angle_brute_deg(sigma: np.ndarray, b_B: np.ndarray, d_N: np.ndarray) -> float:
    b_N = dcm_brute(sigma).T @ (b_B / np.linalg.norm(b_B))
    c = float(b_N @ (d_N / np.linalg.norm(d_N)))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


# ------------------------------------------------------------------------------------------
# Agreement with a brute-force angle computation
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("trial", range(4))
def test_keep_out_agrees_with_brute_force(trial: int) -> None:
    rng = np.random.default_rng(RNG_SEED + trial)
    b, d = random_unit(rng), random_unit(rng)
    beta = float(rng.uniform(5.0, 120.0))
    c = KeepOut(b, d, beta)
    sig = random_attitudes(rng, 300)
    ok = c.is_satisfied(sig)
    margin = c.margin_deg(sig)
    assert ok.shape == margin.shape == (len(sig),)
    angles = np.array([angle_brute_deg(s, b, d) for s in sig])
    np.testing.assert_allclose(margin, angles - beta, atol=1e-7)
    clear = np.abs(angles - beta) > 1e-6
    assert clear.sum() > 0.99 * len(sig)
    np.testing.assert_array_equal(ok[clear], (angles > beta)[clear])
    assert ok.any() and not ok.all()


@pytest.mark.parametrize("trial", range(4))
def test_keep_in_agrees_with_brute_force(trial: int) -> None:
    rng = np.random.default_rng(RNG_SEED + 100 + trial)
    bs = random_unit(rng, 1 + trial)
    d = random_unit(rng)
    beta = float(rng.uniform(20.0, 90.0))
    c = KeepIn(bs, d, beta)
    sig = random_attitudes(rng, 300)
    ok = c.is_satisfied(sig)
    margin = c.margin_deg(sig)
    angles = np.array([[angle_brute_deg(s, b, d) for b in bs] for s in sig])
    best = angles.min(axis=1)
    np.testing.assert_allclose(margin, beta - best, atol=1e-7)
    clear = np.all(np.abs(angles - beta) > 1e-6, axis=1)
    np.testing.assert_array_equal(ok[clear], np.any(angles <= beta, axis=1)[clear])
    assert ok.any() and not ok.all()


def test_shadow_sets_and_antipodal_sphere_points_agree() -> None:
    rng = np.random.default_rng(RNG_SEED + 7)
    cs = [
        KeepOut(random_unit(rng), random_unit(rng), 40.0),
        KeepIn(random_unit(rng, 2), random_unit(rng), 70.0),
    ]
    sig = random_unit(rng, 400) * rng.uniform(0.05, 1.0, size=(400, 1))
    sph = random_unit(rng, 400)
    for c in cs:
        np.testing.assert_array_equal(c.is_satisfied(sig), c.is_satisfied(mrp_shadow(sig)))
        np.testing.assert_allclose(c.margin_deg(sig), c.margin_deg(mrp_shadow(sig)), atol=1e-8)
        # On |sigma| = 1 the shadow set is -sigma: the same attitude.
        np.testing.assert_allclose(c.margin_deg(sph), c.margin_deg(-sph), atol=1e-8)
        m = c.margin_deg(sph)
        clear = np.abs(m) > 1e-8
        np.testing.assert_array_equal(c.is_satisfied(sph)[clear], c.is_satisfied(-sph)[clear])


def test_cosines_match_rotated_boresight() -> None:
    rng = np.random.default_rng(RNG_SEED + 8)
    sig = random_attitudes(rng, 50)
    bs = random_unit(rng, 3)
    d = random_unit(rng)
    cos = cones.boresight_cosines(sig, bs, d)
    assert cos.shape == (len(sig), 3)
    ref = np.array([[(dcm_brute(s).T @ b) @ d for b in bs] for s in sig])
    np.testing.assert_allclose(cos, ref, atol=1e-12)
    # Leading axes broadcast.
    assert cones.boresight_cosines(sig.reshape(-1, 1, 3)[:50], bs, d).shape == (50, 1, 3)


# ------------------------------------------------------------------------------------------
# The cone edge, margins and their sign
# ------------------------------------------------------------------------------------------
def test_cone_edge_is_inclusive() -> None:
    beta = math.radians(20.0)
    C = np.eye(3)
    on_edge = np.array([np.cos(beta), math.sqrt(1.0 - np.cos(beta) ** 2), 0.0])
    b = np.array([1.0, 0.0, 0.0])
    # cos == cos(beta) exactly: keep-out violated, keep-in satisfied (both inclusive).
    assert cones.keep_out_violated(None, b, on_edge, beta, C_BN=C)
    assert cones.keep_in_satisfied(None, b[None], on_edge, beta, C_BN=C)
    outside = on_edge.copy()
    outside[0] = np.nextafter(outside[0], 0.0)
    assert not cones.keep_out_violated(None, b, outside, beta, C_BN=C)
    assert not cones.keep_in_satisfied(None, b[None], outside, beta, C_BN=C)


def test_margin_sign_and_values_at_known_attitudes() -> None:
    # At sigma = 0, B = N: boresight x_B points along x_N.
    ko = KeepOut((1, 0, 0), (1, 0, 0), 20.0)
    assert ko.margin_deg([0.0, 0.0, 0.0]) == pytest.approx(-20.0)
    assert not ko.is_satisfied([0.0, 0.0, 0.0])
    # 90 deg about z: x_B -> y_N, 90 deg from x_N.
    s90 = [0.0, 0.0, math.tan(math.radians(90.0) / 4.0)]
    assert ko.margin_deg(s90) == pytest.approx(70.0)
    assert ko.is_satisfied(s90)
    ki = KeepIn([(0, 1, 0), (1, 0, 0)], (1, 0, 0), 30.0)
    assert ki.margin_deg([0.0, 0.0, 0.0]) == pytest.approx(30.0)
    assert ki.is_satisfied([0.0, 0.0, 0.0])
    # 180 deg about z: x_B -> -x_N and y_B -> -y_N: both boresights 90 deg or more away.
    assert ki.margin_deg([0.0, 0.0, 1.0]) == pytest.approx(30.0 - 90.0)
    assert not ki.is_satisfied([0.0, 0.0, 1.0])


def test_margin_sign_matches_cosine_rule_on_random_attitudes() -> None:
    rng = np.random.default_rng(RNG_SEED + 9)
    sig = random_attitudes(rng, 500)
    for c in (
        KeepOut(random_unit(rng), random_unit(rng), 35.0),
        KeepIn(random_unit(rng, 2), random_unit(rng), 50.0),
    ):
        m = c.margin_deg(sig)
        assert np.all(np.isfinite(m))
        clear = np.abs(m) > 1e-9
        np.testing.assert_array_equal(c.is_satisfied(sig)[clear], (m > 0)[clear])


def test_margins_never_nan_when_cosines_round_past_one() -> None:
    # Rounding may push |cos| slightly above 1; the margins are clipped first.
    assert np.isfinite(cones.cone_angles(np.array([1.0 + 1e-15, -1.0 - 1e-15]))).all()
    ko = KeepOut((1, 1, 1), (1, 1, 1), 10.0)
    assert np.isfinite(ko.margin_deg(np.zeros(3)))
    assert ko.margin_deg(np.zeros(3)) == pytest.approx(-10.0, abs=1e-6)


def test_module_functions_shapes_and_all_rule() -> None:
    rng = np.random.default_rng(RNG_SEED + 10)
    cs = (
        KeepOut(random_unit(rng), random_unit(rng), 30.0),
        KeepOut(random_unit(rng), random_unit(rng), 25.0),
        KeepIn(random_unit(rng, 2), random_unit(rng), 80.0),
    )
    sig = random_attitudes(rng, 40).reshape(11, 11, 3)[:10]
    m = margins_deg(cs, sig)
    assert m.shape == (10, 11, 3)
    for k, c in enumerate(cs):
        np.testing.assert_array_equal(m[..., k], c.margin_deg(sig))
    ok = is_compliant(cs, sig)
    assert ok.shape == (10, 11)
    np.testing.assert_array_equal(ok, np.all([c.is_satisfied(sig) for c in cs], axis=0))
    assert margins_deg((), sig).shape == (10, 11, 0)
    assert is_compliant([], sig).all() and is_compliant([], sig).shape == (10, 11)
    assert is_compliant(cs[0], sig).shape == (10, 11)  # a single constraint is accepted


# ------------------------------------------------------------------------------------------
# require_compliant
# ------------------------------------------------------------------------------------------
def test_require_compliant_names_value_and_rule() -> None:
    ko = KeepOut((1, 0, 0), (1, 0, 0), 20.0)
    sigma = [0.0, 0.0, math.tan(math.radians(12.3) / 4.0)]  # x_B is 12.3 deg from x_N
    with pytest.raises(ValueError) as err:
        require_compliant([ko], sigma, "start attitude")
    msg = str(err.value)
    assert msg.startswith("start attitude sigma_BN=[0, 0, 0.0")
    assert "KeepOut(boresight_B=[1, 0, 0], direction_N=[1, 0, 0], half_angle_deg=20)" in msg
    assert "12.3 deg from the object, inside the 20 deg cone" in msg
    assert msg.endswith("choose a compliant attitude")

    ki = KeepIn([(0, 1, 0), (0, 0, 1)], (1, 0, 0), 30.0)
    with pytest.raises(ValueError, match=r"goal attitude .* KeepIn\(.*closest boresight is 90 deg"):
        require_compliant([ki], [0.0, 0.0, 0.0], "goal attitude")
    with pytest.raises(ValueError, match=r"KeepOut.*; KeepIn"):  # every violation is named
        require_compliant([ko, ki], [0.0, 0.0, 0.0], "goal attitude")
    require_compliant([ko], [0.0, 0.0, 1.0], "start attitude")  # compliant: no error
    require_compliant([], [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        require_compliant([ko], np.zeros((2, 3)), "start attitude")
    with pytest.raises(ValueError, match="finite"):
        require_compliant([ko], [np.nan, 0.0, 0.0], "start attitude")


# ------------------------------------------------------------------------------------------
# Construction and validation
# ------------------------------------------------------------------------------------------
def test_vectors_are_normalised_tuples() -> None:
    ko = KeepOut(np.array([3.0, 0.0, 4.0]), [0, 2, 0], 20)
    assert ko.boresight_B == (0.6, 0.0, 0.8)
    assert ko.direction_N == (0.0, 1.0, 0.0)
    assert isinstance(ko.half_angle_deg, float) and ko.half_angle == pytest.approx(math.pi / 9)
    assert all(type(x) is float for x in ko.boresight_B + ko.direction_N)
    ki = KeepIn((0, 0, 2), (1, 1, 0), 45.0)
    assert ki.boresights_B == ((0.0, 0.0, 1.0),)
    ki2 = KeepIn([(0, 0, 2), np.array([0.0, 5.0, 0.0])], (1, 0, 0), 45.0)
    assert ki2.boresights_B == ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0))
    assert np.linalg.norm(ki.direction_N) == pytest.approx(1.0, abs=1e-15)
    # Frozen, hashable, equal by value.
    with pytest.raises(dataclasses.FrozenInstanceError):
        ko.half_angle_deg = 30.0  # type: ignore[misc]
    assert ko == KeepOut((0.6, 0.0, 0.8), (0, 1, 0), 20.0) and hash(ko) == hash(
        KeepOut((0.6, 0.0, 0.8), (0, 1, 0), 20.0)
    )
    assert pickle.loads(pickle.dumps(ki2)) == ki2


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"boresight_B": (np.nan, 0, 0)}, "boresight_B=.*finite"),
        ({"boresight_B": (np.inf, 0, 0)}, "boresight_B=.*finite"),
        ({"direction_N": (0, -np.inf, 0)}, "direction_N=.*finite"),
        ({"boresight_B": (0, 0, 0)}, "boresight_B=.*non-zero"),
        ({"direction_N": np.zeros(3)}, "direction_N=.*non-zero"),
        ({"boresight_B": (1, 0)}, "boresight_B=.*3 real numbers"),
        ({"direction_N": "x"}, "direction_N=.*3 real numbers"),
        ({"half_angle_deg": 0.0}, r"half_angle_deg=0.0 .*\(0, 180\)"),
        ({"half_angle_deg": 180.0}, r"half_angle_deg=180.0 .*\(0, 180\)"),
        ({"half_angle_deg": -5}, r"\(0, 180\)"),
        ({"half_angle_deg": 200.0}, r"\(0, 180\)"),
        ({"half_angle_deg": np.nan}, "half_angle_deg=nan must be finite"),
        ({"half_angle_deg": np.inf}, "finite"),
        ({"half_angle_deg": "20"}, "real number of degrees"),
        ({"half_angle_deg": True}, "real number of degrees"),
    ],
)
def test_keep_out_validation(kwargs: dict, match: str) -> None:
    args = {"boresight_B": (1, 0, 0), "direction_N": (0, 1, 0), "half_angle_deg": 20.0}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        KeepOut(**args)


@pytest.mark.parametrize(
    "boresights, match",
    [
        ([], "non-empty"),
        ([(1, 0, 0), (0, 0, 0)], r"boresights_B\[1\]=.*non-zero"),
        ([(1, 0, 0), (0, np.nan, 0)], r"boresights_B\[1\]=.*finite"),
        ([(1, 0)], "3-vectors"),
        (np.zeros((2, 2, 3)), "3-vectors"),
        ("abc", "3-vector"),
    ],
)
def test_keep_in_validation(boresights: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        KeepIn(boresights, (1, 0, 0), 30.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"\(0, 180\)"):
        KeepIn((1, 0, 0), (1, 0, 0), 0.0)


def test_as_constraints_rejects_other_objects() -> None:
    with pytest.raises(TypeError, match=r"constraints\[1\]=.*not a KeepOut or KeepIn"):
        as_constraints([KeepOut((1, 0, 0), (1, 0, 0), 10.0), {"type": "keep_out"}])


def test_attitude_validation() -> None:
    ko = KeepOut((1, 0, 0), (1, 0, 0), 10.0)
    with pytest.raises(ValueError, match="finite"):
        ko.margin_deg([0.0, np.inf, 0.0])
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
        ko.is_satisfied([0.0, 0.0])


# ------------------------------------------------------------------------------------------
# Serialisation
# ------------------------------------------------------------------------------------------
def test_dict_round_trip_is_exact_through_json() -> None:
    rng = np.random.default_rng(RNG_SEED + 11)
    for _ in range(50):
        cs = [
            KeepOut(rng.normal(size=3) * 7.0, rng.normal(size=3), float(rng.uniform(1, 179))),
            KeepIn(rng.normal(size=(3, 3)), rng.normal(size=3) * 1e-3, float(rng.uniform(1, 179))),
        ]
        for c in cs:
            d = json.loads(json.dumps(c.to_dict()))
            assert d["type"] == c.kind
            back = constraint_from_dict(d)
            assert type(back) is type(c) and back == c
            assert type(c).from_dict(d) == c
            assert back.to_dict() == c.to_dict()


def test_from_dict_errors() -> None:
    d = KeepOut((1, 0, 0), (0, 1, 0), 20.0).to_dict()
    with pytest.raises(ValueError, match="unknown constraint type 'cone'"):
        constraint_from_dict({**d, "type": "cone"})
    with pytest.raises(ValueError, match="'type' field"):
        constraint_from_dict({k: v for k, v in d.items() if k != "type"})
    with pytest.raises(ValueError, match="expected 'keep_in'"):
        KeepIn.from_dict(d)
    with pytest.raises(ValueError, match=r"lacks the field\(s\) \['half_angle_deg'\]"):
        KeepOut.from_dict({k: v for k, v in d.items() if k != "half_angle_deg"})
    with pytest.raises(ValueError, match="unknown field"):
        KeepOut.from_dict({**d, "fov": 3})
    assert KeepOut.from_dict({k: v for k, v in d.items() if k != "type"}) == KeepOut.from_dict(d)

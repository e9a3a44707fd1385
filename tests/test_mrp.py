"""MRP conversions and kinematics (attgym.core.mrp; paper eqs. 1-9, docs/design.md §2)."""

from __future__ import annotations

import numpy as np
import pytest

from attgym.core.mrp import (
    SHADOW_EPS,
    B_dot,
    B_inverse,
    B_matrix,
    dcm_to_mrp,
    dcm_to_quat,
    mrp_distance,
    mrp_shadow,
    mrp_switch,
    mrp_to_dcm,
    mrp_to_prv,
    mrp_to_quat,
    omega_dot_to_sigma_ddot,
    omega_to_sigma_dot,
    pair_distances,
    prv_to_mrp,
    quat_to_mrp,
    sigma_ddot_to_omega_dot,
    sigma_dot_to_omega,
    skew,
)

SEED = 20221018
I3 = np.eye(3)


# -- helpers ------------------------------------------------------------------------


def unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def random_mrps(
    rng: np.random.Generator, shape: tuple[int, ...], lo: float = 0.0, hi: float = 3.0
) -> np.ndarray:
    """MRPs with random axes and norms uniform in [lo, hi] (inside and outside |s| = 1)."""
    e = unit(rng.normal(size=(*shape, 3)))
    return e * rng.uniform(lo, hi, size=(*shape, 1))


def random_quats(rng: np.random.Generator, n: int) -> np.ndarray:
    return unit(rng.normal(size=(n, 4)))


def dcm_rodrigues(e: np.ndarray, phi: float) -> np.ndarray:
    """[BN] of a principal rotation, built independently of the MRP formula.

    The passive (frame) rotation: [BN] = cos(phi) I + (1 - cos(phi)) e e^T - sin(phi) [e~].
    """
    e = unit(e)
    ex = np.array([[0.0, -e[2], e[1]], [e[2], 0.0, -e[0]], [-e[1], e[0], 0.0]])
    return np.cos(phi) * I3 + (1.0 - np.cos(phi)) * np.outer(e, e) - np.sin(phi) * ex


def same_quat(q1: np.ndarray, q2: np.ndarray, atol: float) -> bool:
    """Equal up to the sign ambiguity q ~ -q."""
    return bool(np.allclose(q1, q2, atol=atol) or np.allclose(q1, -q2, atol=atol))


def vee(W: np.ndarray) -> np.ndarray:
    """Vector of a skew-symmetric matrix (..., 3, 3) -> (..., 3)."""
    return np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], axis=-1)


# An analytic curve sigma(t) that leaves the unit sphere for large t (|sigma(8)| ~ 1.27).
def curve(t: np.ndarray) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    return 0.3 * np.stack([np.sin(t), np.cos(2 * t), 0.5 * t], axis=-1)


def curve_dot(t: np.ndarray) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    return 0.3 * np.stack([np.cos(t), -2 * np.sin(2 * t), 0.5 * np.ones_like(t)], axis=-1)


def curve_ddot(t: np.ndarray) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    return 0.3 * np.stack([-np.sin(t), -4 * np.cos(2 * t), np.zeros_like(t)], axis=-1)


T_CURVE = np.linspace(0.1, 8.0, 17)


# -- skew and DCM -------------------------------------------------------------------


def test_skew_is_cross_product() -> None:
    rng = np.random.default_rng(SEED)
    v, w = rng.normal(size=(2, 50, 3))
    S = skew(v)
    assert S.shape == (50, 3, 3)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", S, w), np.cross(v, w), atol=1e-14)
    np.testing.assert_array_equal(S, -np.swapaxes(S, -1, -2))


@pytest.mark.parametrize("shape", [(1000,), (4, 5)])
def test_dcm_orthonormal_det_one(shape: tuple[int, ...]) -> None:
    rng = np.random.default_rng(SEED)
    s = random_mrps(rng, shape, 0.0, 5.0)
    C = mrp_to_dcm(s)
    assert C.shape == (*shape, 3, 3)
    np.testing.assert_allclose(C @ np.swapaxes(C, -1, -2), np.broadcast_to(I3, C.shape), atol=1e-13)
    np.testing.assert_allclose(np.linalg.det(C), 1.0, atol=1e-13)
    # vectorisation: every element equals the single-set call
    flat_s = s.reshape(-1, 3)
    flat_C = C.reshape(-1, 3, 3)
    for k in range(0, flat_s.shape[0], max(1, flat_s.shape[0] // 20)):
        np.testing.assert_array_equal(mrp_to_dcm(flat_s[k]), flat_C[k])


def test_dcm_matches_principal_rotation() -> None:
    """[BN] of sigma = e tan(phi/4) is the rotation by phi about e (eq. 1, docs/design.md §2)."""
    rng = np.random.default_rng(SEED + 1)
    for _ in range(50):
        e = unit(rng.normal(size=3))
        phi = rng.uniform(0.0, 2.0 * np.pi - 0.1)
        np.testing.assert_allclose(
            mrp_to_dcm(e * np.tan(phi / 4.0)), dcm_rodrigues(e, phi), atol=1e-13
        )
    # a concrete passive rotation: 90 deg about z maps n_x to -b_y ... i.e. [BN] n_x = (0, -1, 0)
    C = mrp_to_dcm([0.0, 0.0, np.tan(np.pi / 8.0)])
    np.testing.assert_allclose(C @ [1.0, 0.0, 0.0], [0.0, -1.0, 0.0], atol=1e-15)


def test_dcm_identity_at_origin() -> None:
    np.testing.assert_array_equal(mrp_to_dcm(np.zeros(3)), I3)


# -- MRP <-> DCM --------------------------------------------------------------------


def test_mrp_dcm_round_trip_gives_short_set() -> None:
    rng = np.random.default_rng(SEED + 2)
    s = random_mrps(rng, (2000,), 0.0, 4.0)
    back = dcm_to_mrp(mrp_to_dcm(s))
    assert back.shape == s.shape
    assert np.all(np.linalg.norm(back, axis=-1) <= 1.0 + 1e-12)
    np.testing.assert_allclose(back, mrp_switch(s), atol=1e-11)
    np.testing.assert_allclose(mrp_to_dcm(back), mrp_to_dcm(s), atol=1e-13)


def test_mrp_dcm_round_trip_nested_axes() -> None:
    rng = np.random.default_rng(SEED + 3)
    s = random_mrps(rng, (4, 5), 0.0, 1.0)
    back = dcm_to_mrp(mrp_to_dcm(s))
    assert back.shape == (4, 5, 3)
    np.testing.assert_allclose(back, s, atol=1e-12)


# Sheppard's method: each of the four branches, selected by the largest |beta_k|.
_E = unit(np.array([1.0, 0.2, -0.1]))


def _axis(k: int) -> np.ndarray:
    """A generic axis dominated by component k (0: x, 1: y, 2: z)."""
    return np.roll(_E, k)


SHEPPARD_CASES = [
    pytest.param(unit(np.array([0.3, -0.5, 0.8])), 1e-3, 0, id="near-identity"),
    pytest.param(unit(np.array([0.3, -0.5, 0.8])), 0.0, 0, id="identity"),
    pytest.param(_axis(0), np.pi - 1e-9, 1, id="near-180-x"),
    pytest.param(_axis(1), np.pi - 1e-9, 2, id="near-180-y"),
    pytest.param(_axis(2), np.pi - 1e-9, 3, id="near-180-z"),
    pytest.param(_axis(0), np.pi, 1, id="180-x"),
    pytest.param(_axis(1), np.pi, 2, id="180-y"),
    pytest.param(_axis(2), np.pi, 3, id="180-z"),
    pytest.param(np.array([1.0, 0.0, 0.0]), np.pi, 1, id="180-exact-x"),
    pytest.param(np.array([0.0, 1.0, 0.0]), np.pi, 2, id="180-exact-y"),
    pytest.param(np.array([0.0, 0.0, 1.0]), np.pi, 3, id="180-exact-z"),
]


@pytest.mark.parametrize(("e", "phi", "largest"), SHEPPARD_CASES)
def test_dcm_quat_sheppard_branches(e: np.ndarray, phi: float, largest: int) -> None:
    C = dcm_rodrigues(e, phi)  # independent of mrp_to_dcm
    q = dcm_to_quat(C)
    q_ref = np.concatenate([[np.cos(phi / 2.0)], np.sin(phi / 2.0) * e])
    assert np.all(np.isfinite(q))
    assert int(np.argmax(np.abs(q))) == largest
    assert q[0] >= 0.0
    np.testing.assert_allclose(np.linalg.norm(q), 1.0, atol=1e-15)
    assert same_quat(q, q_ref, atol=1e-14), (q, q_ref)
    # and back to the same DCM through the MRP
    sigma = dcm_to_mrp(C)
    assert np.linalg.norm(sigma) <= 1.0 + 1e-14
    np.testing.assert_allclose(mrp_to_dcm(sigma), C, atol=1e-14)
    np.testing.assert_allclose(mrp_to_dcm(quat_to_mrp(q)), C, atol=1e-14)


def test_dcm_quat_batch_mixes_branches() -> None:
    """A batch with every branch: each element equals the single-matrix answer."""
    Cs = np.stack([dcm_rodrigues(p.values[0], p.values[1]) for p in SHEPPARD_CASES])
    rng = np.random.default_rng(SEED + 4)
    Cs = np.concatenate([Cs, mrp_to_dcm(random_mrps(rng, (30,), 0.0, 1.0))])
    Q = dcm_to_quat(Cs)
    assert Q.shape == (len(Cs), 4)
    for C, q in zip(Cs, Q, strict=True):
        np.testing.assert_array_equal(q, dcm_to_quat(C))
    np.testing.assert_allclose(mrp_to_dcm(quat_to_mrp(Q)), Cs, atol=1e-13)


def test_dcm_quat_round_trip_random() -> None:
    rng = np.random.default_rng(SEED + 5)
    q = random_quats(rng, 1000)
    C = mrp_to_dcm(quat_to_mrp(q))
    q2 = dcm_to_quat(C)
    assert np.all(q2[:, 0] >= 0.0)
    sign = np.where(q[:, :1] < 0.0, -1.0, 1.0)
    np.testing.assert_allclose(q2, q * sign, atol=1e-12)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_unit_norm_mrp_180_deg(axis: int) -> None:
    """|sigma| = 1 exactly: a 180 deg rotation; sigma and -sigma (its shadow) agree."""
    rng = np.random.default_rng(SEED + 6 + axis)
    for e in [np.eye(3)[axis], unit(np.eye(3)[axis] + 0.3 * rng.normal(size=3))]:
        C = mrp_to_dcm(e)
        np.testing.assert_allclose(C, dcm_rodrigues(e, np.pi), atol=1e-15)
        np.testing.assert_allclose(mrp_to_dcm(-e), C, atol=1e-15)
        np.testing.assert_allclose(mrp_shadow(e), -e, atol=1e-15)
        back = dcm_to_mrp(C)
        np.testing.assert_allclose(np.linalg.norm(back), 1.0, atol=1e-14)
        assert np.allclose(back, e, atol=1e-14) or np.allclose(back, -e, atol=1e-14)
        np.testing.assert_allclose(mrp_switch(e), e)  # |sigma| = 1 is not switched
        np.testing.assert_allclose(mrp_to_quat(e), np.concatenate([[0.0], e]), atol=1e-15)


# -- MRP <-> quaternion -------------------------------------------------------------


def test_mrp_quat_round_trip() -> None:
    rng = np.random.default_rng(SEED + 10)
    s = random_mrps(rng, (1000,), 0.0, 4.0)
    q = mrp_to_quat(s)
    assert q.shape == (1000, 4)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-14)
    assert np.all(q[:, 0] >= 0.0)
    np.testing.assert_allclose(quat_to_mrp(q), mrp_switch(s), atol=1e-12)
    # the quaternion describes the same attitude: compare with the independent DCM
    e, phi = unit(s), 4.0 * np.arctan(np.linalg.norm(s, axis=-1))
    for k in range(0, 1000, 97):
        np.testing.assert_allclose(mrp_to_dcm(s[k]), dcm_rodrigues(e[k], phi[k]), atol=1e-13)
        q_ref = np.concatenate([[np.cos(phi[k] / 2)], np.sin(phi[k] / 2) * e[k]])
        assert same_quat(q[k], q_ref, atol=1e-13)


def test_quat_to_mrp_formula_and_normalisation() -> None:
    rng = np.random.default_rng(SEED + 11)
    q = random_quats(rng, 200)
    q[:, 0] = np.abs(q[:, 0])
    s = quat_to_mrp(q)
    np.testing.assert_allclose(s, q[:, 1:] / (1.0 + q[:, :1]), atol=1e-15)
    np.testing.assert_allclose(quat_to_mrp(3.7 * q), s, atol=1e-15)  # normalised here
    assert np.all(np.linalg.norm(s, axis=-1) <= 1.0 + 1e-15)


def test_quat_sign_ambiguity() -> None:
    """q and -q are the same attitude and give the same (short) MRP."""
    rng = np.random.default_rng(SEED + 12)
    q = random_quats(rng, 500)
    np.testing.assert_allclose(quat_to_mrp(-q), quat_to_mrp(q), atol=1e-15)
    # beta_0 = 0 (180 deg): sigma = +-e, both the same DCM
    q0 = np.array([0.0, 0.6, 0.0, 0.8])
    np.testing.assert_allclose(
        mrp_to_dcm(quat_to_mrp(-q0)), mrp_to_dcm(quat_to_mrp(q0)), atol=1e-15
    )


# -- MRP <-> PRV ----------------------------------------------------------------------


def test_mrp_prv_round_trip() -> None:
    rng = np.random.default_rng(SEED + 20)
    s = random_mrps(rng, (1000,), 1e-6, 6.0)
    e, phi = mrp_to_prv(s)
    assert e.shape == (1000, 3) and phi.shape == (1000,)
    np.testing.assert_allclose(np.linalg.norm(e, axis=-1), 1.0, atol=1e-14)
    assert np.all((phi >= 0.0) & (phi < 2.0 * np.pi))
    np.testing.assert_allclose(prv_to_mrp(e, phi), s, rtol=1e-12, atol=1e-15)
    # inside the unit sphere phi <= pi (short rotations), outside phi > pi (long ones)
    n = np.linalg.norm(s, axis=-1)
    assert np.all((phi <= np.pi) == (n <= 1.0))


def test_prv_mrp_round_trip_and_eq1() -> None:
    rng = np.random.default_rng(SEED + 21)
    e = unit(rng.normal(size=(300, 3)))
    phi = rng.uniform(1e-3, 2.0 * np.pi - 1e-3, size=300)
    s = prv_to_mrp(5.0 * e, phi)  # the axis is normalised
    np.testing.assert_allclose(s, e * np.tan(phi / 4.0)[:, None], rtol=1e-14)
    e2, phi2 = mrp_to_prv(s)
    np.testing.assert_allclose(e2, e, atol=1e-12)
    np.testing.assert_allclose(phi2, phi, atol=1e-12)
    # the PRV's DCM is the MRP's DCM
    for k in range(0, 300, 37):
        np.testing.assert_allclose(mrp_to_dcm(s[k]), dcm_rodrigues(e[k], phi[k]), atol=1e-12)


def test_mrp_to_prv_identity() -> None:
    e, phi = mrp_to_prv(np.zeros((2, 3)))
    np.testing.assert_array_equal(e, [[1.0, 0.0, 0.0]] * 2)
    np.testing.assert_array_equal(phi, [0.0, 0.0])


@pytest.mark.parametrize("e", [np.zeros(3), np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])])
def test_prv_to_mrp_zero_axis_raises(e: np.ndarray) -> None:
    with pytest.raises(ValueError, match="axis"):
        prv_to_mrp(e, np.full(e.shape[:-1], 0.5))


# -- shadow sets ----------------------------------------------------------------------


def test_shadow_twice_is_identity_and_same_dcm() -> None:
    rng = np.random.default_rng(SEED + 30)
    s = random_mrps(rng, (1000,), 1e-3, 5.0)
    sS = mrp_shadow(s)
    np.testing.assert_allclose(sS, -s / np.sum(s * s, axis=-1, keepdims=True), rtol=1e-15)
    np.testing.assert_allclose(mrp_shadow(sS), s, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(sS, axis=-1) * np.linalg.norm(s, axis=-1), 1.0)
    np.testing.assert_allclose(mrp_to_dcm(sS), mrp_to_dcm(s), atol=1e-12)


def test_switch_short_set_same_dcm() -> None:
    rng = np.random.default_rng(SEED + 31)
    s = random_mrps(rng, (10, 100), 0.0, 5.0)
    sw = mrp_switch(s)
    assert sw.shape == s.shape
    n, nw = np.linalg.norm(s, axis=-1), np.linalg.norm(sw, axis=-1)
    assert np.all(nw <= 1.0)
    np.testing.assert_array_equal(sw[n <= 1.0], s[n <= 1.0])  # inside: untouched
    np.testing.assert_allclose(sw[n > 1.0], mrp_shadow(s[n > 1.0]), rtol=1e-15)
    np.testing.assert_allclose(mrp_to_dcm(sw), mrp_to_dcm(s), atol=1e-12)
    np.testing.assert_array_equal(mrp_switch(sw), sw)  # idempotent
    np.testing.assert_array_equal(mrp_switch(np.zeros(3)), np.zeros(3))


def test_switch_idempotent_near_unit_sphere() -> None:
    """Rounding near |sigma| = 1 must not make the switch flip back and forth."""
    rng = np.random.default_rng(SEED + 32)
    e = unit(rng.normal(size=(20000, 3)))
    s = e * (1.0 + rng.integers(-20, 21, size=(20000, 1)) * np.finfo(float).eps)
    sw = mrp_switch(s)
    assert np.all(np.sum(sw * sw, axis=-1) <= 1.0)
    np.testing.assert_array_equal(mrp_switch(sw), sw)


def test_switch_threshold() -> None:
    s = np.array([[1.5, 0.0, 0.0], [0.0, 2.5, 0.0]])
    sw = mrp_switch(s, threshold=2.0)
    np.testing.assert_array_equal(sw[0], s[0])
    np.testing.assert_allclose(sw[1], [0.0, -0.4, 0.0])


@pytest.mark.parametrize(
    "s", [np.zeros(3), np.array([[0.5, 0.0, 0.0], [0.0, 0.0, 0.0]]), np.array([1e-9, 0.0, 0.0])]
)
def test_shadow_of_origin_raises(s: np.ndarray) -> None:
    with pytest.raises(ValueError, match="origin"):
        mrp_shadow(s)


# -- kinematic matrix B (eqs. 5, 6, 9) ------------------------------------------------


def test_B_inverse_and_orthogonality() -> None:
    rng = np.random.default_rng(SEED + 40)
    s = random_mrps(rng, (6, 50), 0.0, 4.0)
    B, Binv = B_matrix(s), B_inverse(s)
    assert B.shape == Binv.shape == (6, 50, 3, 3)
    eye = np.broadcast_to(I3, B.shape)
    np.testing.assert_allclose(Binv @ B, eye, atol=1e-13)
    np.testing.assert_allclose(B @ Binv, eye, atol=1e-13)
    s2 = np.sum(s * s, axis=-1)[..., None, None]
    np.testing.assert_allclose(np.swapaxes(B, -1, -2) @ B / (1.0 + s2) ** 2, eye, atol=1e-13)
    # eq. 5 written out for one set
    x = np.array([0.1, -0.2, 0.3])
    x1, x2, x3 = x
    q = x @ x
    B_ref = np.array(
        [
            [1 - q + 2 * x1**2, 2 * (x1 * x2 - x3), 2 * (x1 * x3 + x2)],
            [2 * (x2 * x1 + x3), 1 - q + 2 * x2**2, 2 * (x2 * x3 - x1)],
            [2 * (x3 * x1 - x2), 2 * (x3 * x2 + x1), 1 - q + 2 * x3**2],
        ]
    )
    np.testing.assert_allclose(B_matrix(x), B_ref, atol=1e-15)


def test_B_dot_is_derivative_of_B_along_curve() -> None:
    h = 1e-6
    t = T_CURVE
    fd = (B_matrix(curve(t + h)) - B_matrix(curve(t - h))) / (2 * h)
    Bd = B_dot(curve(t), curve_dot(t))
    assert Bd.shape == (len(t), 3, 3)
    np.testing.assert_allclose(Bd, fd, atol=1e-8)
    assert np.max(np.abs(Bd)) > 0.1  # not trivially zero


# -- rates (eqs. 3, 4, 7, 8) --------------------------------------------------------


def test_omega_sigma_dot_round_trip() -> None:
    rng = np.random.default_rng(SEED + 50)
    s = random_mrps(rng, (500,), 0.0, 3.0)
    w = rng.normal(scale=0.1, size=(500, 3))
    sd = omega_to_sigma_dot(s, w)
    np.testing.assert_allclose(sd, 0.25 * np.einsum("nij,nj->ni", B_matrix(s), w), atol=1e-16)
    np.testing.assert_allclose(sigma_dot_to_omega(s, sd), w, atol=1e-14)
    sd2 = rng.normal(size=(500, 3))
    np.testing.assert_allclose(omega_to_sigma_dot(s, sigma_dot_to_omega(s, sd2)), sd2, atol=1e-13)


def test_omega_dot_sigma_ddot_round_trip() -> None:
    rng = np.random.default_rng(SEED + 51)
    s = random_mrps(rng, (5, 100), 0.0, 3.0)
    w = rng.normal(scale=0.1, size=(5, 100, 3))
    wd = rng.normal(scale=0.01, size=(5, 100, 3))
    sd = omega_to_sigma_dot(s, w)
    sdd = omega_dot_to_sigma_ddot(s, w, wd)
    assert sdd.shape == (5, 100, 3)
    np.testing.assert_allclose(sigma_ddot_to_omega_dot(s, sd, sdd), wd, atol=1e-14)
    sdd2 = rng.normal(size=(5, 100, 3))
    wd2 = sigma_ddot_to_omega_dot(s, sd, sdd2)
    np.testing.assert_allclose(omega_dot_to_sigma_ddot(s, w, wd2), sdd2, atol=1e-12)


def test_omega_agrees_with_dcm_rate() -> None:
    """Independent check: [BN]' = -[omega~] [BN], so [omega~] = -[BN]' [BN]^T."""
    h = 1e-5
    t = T_CURVE
    assert np.max(np.linalg.norm(curve(t), axis=-1)) > 1.0  # the long sets are covered too
    C = mrp_to_dcm(curve(t))
    Cd = (mrp_to_dcm(curve(t + h)) - mrp_to_dcm(curve(t - h))) / (2 * h)
    W = -Cd @ np.swapaxes(C, -1, -2)
    np.testing.assert_allclose(W, -np.swapaxes(W, -1, -2), atol=1e-8)  # skew
    w_dcm = vee(W)
    w = sigma_dot_to_omega(curve(t), curve_dot(t))
    np.testing.assert_allclose(w, w_dcm, atol=1e-8)
    assert np.min(np.linalg.norm(w, axis=-1)) > 0.1


def test_omega_dot_agrees_with_rate_derivative() -> None:
    h = 1e-5
    t = T_CURVE

    def omega(tt: np.ndarray) -> np.ndarray:
        return sigma_dot_to_omega(curve(tt), curve_dot(tt))

    fd = (omega(t + h) - omega(t - h)) / (2 * h)
    wd = sigma_ddot_to_omega_dot(curve(t), curve_dot(t), curve_ddot(t))
    np.testing.assert_allclose(wd, fd, atol=1e-8)
    assert np.min(np.linalg.norm(wd, axis=-1)) > 0.05
    # and the forward map reproduces the analytic sigma''
    np.testing.assert_allclose(
        omega_dot_to_sigma_ddot(curve(t), omega(t), wd), curve_ddot(t), atol=1e-13
    )


# -- distance (docs/design.md §3) --------------------------------------------------------


def test_distance_symmetric_and_broadcasts() -> None:
    rng = np.random.default_rng(SEED + 60)
    a = random_mrps(rng, (500,), 0.0, 3.0)
    b = random_mrps(rng, (500,), 0.0, 3.0)
    d = mrp_distance(a, b)
    assert d.shape == (500,)
    np.testing.assert_array_equal(d, mrp_distance(b, a))
    assert np.all(d >= 0.0)
    np.testing.assert_array_equal(mrp_distance(a[:, None, :], b[None, :5, :]).shape, (500, 5))
    np.testing.assert_array_equal(
        mrp_distance(a[:, None, :], b[None, :5, :])[:, 2], mrp_distance(a, b[2])
    )


def test_distance_shadow_invariance() -> None:
    rng = np.random.default_rng(SEED + 61)
    a = random_mrps(rng, (500,), 1e-3, 3.0)
    b = random_mrps(rng, (500,), 1e-3, 3.0)
    np.testing.assert_allclose(mrp_distance(a, mrp_shadow(a)), 0.0, atol=1e-14)
    d = mrp_distance(a, b)
    np.testing.assert_allclose(mrp_distance(mrp_shadow(a), b), d, rtol=1e-12)
    np.testing.assert_allclose(mrp_distance(a, mrp_shadow(b)), d, rtol=1e-12)
    np.testing.assert_allclose(mrp_distance(mrp_shadow(a), mrp_shadow(b)), d, rtol=1e-12)


def test_distance_is_euclidean_for_close_inside_points() -> None:
    rng = np.random.default_rng(SEED + 62)
    a = random_mrps(rng, (500,), 0.0, 0.5)
    b = a + rng.normal(scale=0.05, size=a.shape)
    np.testing.assert_array_equal(mrp_distance(a, b), np.linalg.norm(a - b, axis=-1))


def test_distance_uses_shadow_across_the_unit_sphere() -> None:
    a = np.array([0.99, 0.0, 0.0])
    b = np.array([-0.99, 0.0, 0.0])  # nearly the same attitude (both ~180 deg about x)
    np.testing.assert_allclose(mrp_distance(a, b), abs(1.0 / 0.99 - 0.99), rtol=1e-14)


def test_distance_at_origin_skips_shadow_terms() -> None:
    with np.errstate(all="raise"):
        z = np.zeros(3)
        assert mrp_distance(z, z) == 0.0
        b = np.array([[0.3, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 1e-9]])
        d = mrp_distance(z, b)
        assert np.all(np.isfinite(d))
        np.testing.assert_allclose(d, [0.3, 0.5, 1e-9], rtol=1e-14)
        np.testing.assert_array_equal(mrp_distance(b, z), d)


def test_distance_triangle_inequality_where_shadows_do_not_matter() -> None:
    """For |sigma| <= 0.5 the direct term always wins, so d is Euclidean and a metric."""
    rng = np.random.default_rng(SEED + 63)
    a, b, c = (random_mrps(rng, (20000,), 0.0, 0.5) for _ in range(3))
    lhs = mrp_distance(a, c)
    np.testing.assert_array_equal(lhs, np.linalg.norm(a - c, axis=-1))
    assert np.all(lhs <= mrp_distance(a, b) + mrp_distance(b, c) + 1e-12)


@pytest.mark.xfail(
    strict=True,
    reason=(
        "docs/design.md §3 distance min(|a-b|, |a-b^S|, |a^S-b|, |a^S-b^S|) is not a metric: "
        "a=(-0.3,-0.5,0.3), b=(0.6,0.6,-0.1), c=(0.5,0.4,0) give d(a,c)=1.0525 > "
        "d(a,b)+d(b,c)=0.6345+0.2449; an A* heuristic built on d is then not consistent"
    ),
)
def test_distance_triangle_inequality_random_triples() -> None:
    rng = np.random.default_rng(SEED + 64)
    a, b, c = (random_mrps(rng, (20000,), 0.0, 1.0) for _ in range(3))
    assert np.all(mrp_distance(a, c) <= mrp_distance(a, b) + mrp_distance(b, c) + 1e-12)


def test_distance_triangle_counterexample_values() -> None:
    """Pins the counterexample quoted above (so the xfail reason stays true)."""
    a, b, c = np.array([-0.3, -0.5, 0.3]), np.array([0.6, 0.6, -0.1]), np.array([0.5, 0.4, 0.0])

    def four_terms(x: np.ndarray, y: np.ndarray) -> float:
        xs, ys = mrp_shadow(x), mrp_shadow(y)
        return min(np.linalg.norm(u - v) for u in (x, xs) for v in (y, ys))

    for x, y in [(a, b), (b, c), (a, c)]:
        np.testing.assert_allclose(mrp_distance(x, y), four_terms(x, y), rtol=1e-14)
    np.testing.assert_allclose(mrp_distance(a, b), np.linalg.norm(a - mrp_shadow(b)))
    np.testing.assert_allclose(mrp_distance(b, c), np.linalg.norm(b - c))
    assert mrp_distance(a, c) > mrp_distance(a, b) + mrp_distance(b, c) + 0.17


# -- shape errors -------------------------------------------------------------------

V3, V2, V4 = np.zeros(3) + 0.1, np.zeros(2), np.zeros(4)
M33, M34 = np.eye(3), np.zeros((3, 4))

SHAPE_ERRORS = [
    ("skew", lambda: skew(V2)),
    ("skew-scalar", lambda: skew(1.0)),
    ("mrp_to_dcm", lambda: mrp_to_dcm(V4)),
    ("mrp_to_dcm-2d", lambda: mrp_to_dcm(np.zeros((3, 2)))),
    ("dcm_to_quat", lambda: dcm_to_quat(M34)),
    ("dcm_to_quat-1d", lambda: dcm_to_quat(V3)),
    ("dcm_to_mrp", lambda: dcm_to_mrp(np.zeros((2, 2)))),
    ("quat_to_mrp", lambda: quat_to_mrp(V3)),
    ("mrp_to_quat", lambda: mrp_to_quat(V4)),
    ("prv_to_mrp", lambda: prv_to_mrp(V2, 0.1)),
    ("mrp_to_prv", lambda: mrp_to_prv(V2)),
    ("mrp_shadow", lambda: mrp_shadow(V4)),
    ("mrp_switch", lambda: mrp_switch(V2)),
    ("B_matrix", lambda: B_matrix(V4)),
    ("B_inverse", lambda: B_inverse(V2)),
    ("B_dot-sigma", lambda: B_dot(V2, V3)),
    ("B_dot-sigma_dot", lambda: B_dot(V3, V4)),
    ("omega_to_sigma_dot", lambda: omega_to_sigma_dot(V3, V2)),
    ("sigma_dot_to_omega", lambda: sigma_dot_to_omega(V4, V3)),
    ("omega_dot_to_sigma_ddot", lambda: omega_dot_to_sigma_ddot(V3, V3, V2)),
    ("sigma_ddot_to_omega_dot", lambda: sigma_ddot_to_omega_dot(V3, V3, V4)),
    ("mrp_distance", lambda: mrp_distance(V3, V2)),
]


@pytest.mark.parametrize("call", [c for _, c in SHAPE_ERRORS], ids=[n for n, _ in SHAPE_ERRORS])
def test_shape_errors_raise(call) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match="shape"):
        call()


def _mrp_distance_numpy(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """:func:`mrp_distance`'s NumPy formula (the broadcasting path), for the compiled one."""
    a2 = np.sum(a * a, axis=-1, keepdims=True)
    b2 = np.sum(b * b, axis=-1, keepdims=True)
    ta, tb = a2 > SHADOW_EPS**2, b2 > SHADOW_EPS**2
    aS = np.where(ta, -a / np.where(ta, a2, 1.0), a)
    bS = np.where(tb, -b / np.where(tb, b2, 1.0), b)
    d = np.linalg.norm(a - b, axis=-1)
    for x, y in ((a, bS), (aS, b), (aS, bS)):
        d = np.minimum(d, np.linalg.norm(x - y, axis=-1))
    return np.asarray(d)


def test_mrp_distance_of_pairs_gives_the_numpy_formulas_bits() -> None:
    """(k, 3) pairs take the compiled loop: the NumPy formula's bits, on grid nodes, random
    and tiny MRPs (the shadow threshold), antipodes, huge values (overflow to inf) and
    the origin; a NaN keeps NumPy's propagation."""
    from attgym.model.mrp_grid import MRPGrid

    rng = np.random.default_rng(5)
    s = np.ascontiguousarray(MRPGrid(9).sigma)
    i, j = rng.integers(len(s), size=(2, 20000))
    u = rng.normal(size=(500, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    pairs = [
        (s[i], s[j]),
        (rng.normal(size=(20000, 3)), 3.0 * rng.normal(size=(20000, 3))),
        (1e-8 * rng.normal(size=(5000, 3)), 1e-8 * rng.normal(size=(5000, 3))),
        (1e-8 * u, u * (1.0 + 1e-16)),
        (u, -u),
        (1e160 * rng.normal(size=(500, 3)), 1e-160 * rng.normal(size=(500, 3))),
        (np.zeros((4, 3)), u[:4]),
    ]
    for a, b in pairs:
        a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
        np.testing.assert_array_equal(mrp_distance(a, b), _mrp_distance_numpy(a, b))
    a = u[:3].copy()
    a[1, 0] = np.nan
    np.testing.assert_array_equal(mrp_distance(a, u[3:6]), _mrp_distance_numpy(a, u[3:6]))


def test_compiled_pair_distances_give_mrp_distance_bit_for_bit() -> None:
    """``pair_distances`` (the env's path length) is ``mrp_distance``, last bit
    included: the same operations in the same order (shadow sets, sums of three squares,
    sqrt of the least), on grid nodes across ``|sigma| = 1`` and on random MRPs."""
    from attgym.model.mrp_grid import MRPGrid

    rng = np.random.default_rng(0)
    s = np.ascontiguousarray(MRPGrid(9).sigma)
    i, j = rng.integers(len(s), size=(2, 5000))
    pairs = [(s[i], s[j]), (rng.normal(size=(5000, 3)), 3.0 * rng.normal(size=(5000, 3)))]
    for a, b in pairs:
        a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
        d = np.empty(len(a))
        pair_distances(a, b, d)
        np.testing.assert_array_equal(d, mrp_distance(a, b))

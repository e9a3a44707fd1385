"""B-spline trajectory: interpolation, end rates, shadow continuity, kernel vs scipy."""

from __future__ import annotations

import numpy as np
import pytest

from attgym.core import bspline
from attgym.core.mrp import mrp_distance, mrp_shadow, mrp_to_dcm, omega_to_sigma_dot
from attgym.model.trajectory import Trajectory
from tests.paths import crossing, origin_flip, walk

W0 = np.array([0.0, 0.0, 0.03])
WQ = np.array([0.01, -0.02, 0.0])


def _paths():
    rng = np.random.default_rng(7)
    return {
        "walk10": walk(rng, 10),
        "walk3": walk(rng, 3),
        "walk4": walk(rng, 4),
        "walk25": walk(rng, 25),
        "two": np.array([[0.1, 0.0, 0.0], [0.3, 0.2, -0.1]]),
        "cross_shadow_end": crossing(True),
        "cross_plain_end": crossing(False),
        "origin_flip": origin_flip(),
    }


PATHS = _paths()


@pytest.mark.parametrize("name", sorted(PATHS))
@pytest.mark.parametrize("law", ["chord", "rate"])
def test_interpolates_waypoints_and_end_rates(name: str, law: str) -> None:
    wp = PATHS[name]
    tr = Trajectory.fit(wp, W0, WQ, 0.03, time_law=law)
    s, sd, _, w, _ = tr.states(tr.t_waypoints)
    np.testing.assert_allclose(s, tr.stored, atol=1e-10, rtol=0)
    # the stored sets are the same attitudes as the given waypoints
    np.testing.assert_allclose(mrp_distance(tr.stored, wp), 0.0, atol=1e-12)
    np.testing.assert_allclose(w[0], W0, atol=1e-10, rtol=0)
    np.testing.assert_allclose(w[-1], WQ, atol=1e-10, rtol=0)
    np.testing.assert_allclose(sd[0], omega_to_sigma_dot(tr.stored[0], W0), atol=1e-10, rtol=0)
    np.testing.assert_allclose(sd[-1], omega_to_sigma_dot(tr.stored[-1], WQ), atol=1e-10, rtol=0)


def test_shadow_end_uses_shadow_rate() -> None:
    """docs/design.md §4.4: a shadow-set end gets B(sigma^S); the authors' rate would be wrong."""
    wp = crossing(True)
    tr = Trajectory.fit(wp, W0, WQ, 0.03)
    assert np.linalg.norm(tr.stored[-1]) > 1.0
    np.testing.assert_allclose(tr.omega(tr.T)[0], WQ, atol=1e-10)
    wrong = omega_to_sigma_dot(wp[-1], WQ)  # non-shadow rate, as Basilisk does
    right = omega_to_sigma_dot(tr.stored[-1], WQ)
    assert np.linalg.norm(wrong - right) > 1e-3


def test_stored_sequence_is_continuous() -> None:
    for name in ("cross_shadow_end", "origin_flip"):
        tr = Trajectory.fit(PATHS[name], W0, WQ, 0.03)
        steps = np.linalg.norm(np.diff(tr.stored, axis=0), axis=1)
        raw_steps = np.linalg.norm(np.diff(PATHS[name], axis=0), axis=1)
        assert raw_steps.max() > 1.0
        assert steps.max() < 1.0
        dense = tr.sigma(np.linspace(0, tr.T, 4001))
        assert np.linalg.norm(np.diff(dense, axis=0), axis=1).max() < 0.01


def test_origin_flip_flips_earlier_waypoints() -> None:
    wp = origin_flip()
    st = bspline.store_waypoints(wp)
    np.testing.assert_allclose(
        st[:5], mrp_shadow(np.array([[0.7, 0, 0], [1, 0, 0], [1.25, 0, 0], [2, 0, 0], [4, 0, 0]]))
    )
    np.testing.assert_array_equal(st[5:], wp[5:])


def test_omega_matches_dcm_finite_difference() -> None:
    """Independent check of eq. 4 along the curve: [w~] = -dC/dt C^T."""
    for name in ("walk10", "cross_shadow_end", "origin_flip"):
        tr = Trajectory.fit(PATHS[name], W0, WQ, 0.03)
        t = np.linspace(0.05 * tr.T, 0.95 * tr.T, 40)
        h = 1e-3
        C = mrp_to_dcm(tr.sigma(t))
        dC = (mrp_to_dcm(tr.sigma(t + h)) - mrp_to_dcm(tr.sigma(t - h))) / (2 * h)
        W = -dC @ np.swapaxes(C, -1, -2)
        w_fd = np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], axis=1)
        w = tr.omega(t)
        np.testing.assert_allclose(w_fd, w, atol=1e-7 * np.abs(w).max() + 1e-9)
        wd_fd = (tr.omega(t + h) - tr.omega(t - h)) / (2 * h)
        np.testing.assert_allclose(
            wd_fd, tr.omega_dot(t), atol=1e-6 * np.abs(tr.omega_dot(t)).max() + 1e-10
        )


def test_two_waypoints_is_cubic_hermite() -> None:
    tr = Trajectory.fit(PATHS["two"], W0, WQ, 0.03)
    assert tr.degree == 3
    assert tr.ctrl.shape == (4, 3)


def test_lsq_fewer_control_points_exact_ends() -> None:
    wp = PATHS["walk10"]
    tr = Trajectory.fit(wp, W0, WQ, 0.03, mode="lsq")
    assert tr.ctrl.shape[0] == wp.shape[0] + 1
    s, _, _, w, _ = tr.states(np.array([0.0, tr.T]))
    np.testing.assert_allclose(s, wp[[0, -1]], atol=1e-12)
    np.testing.assert_allclose(w, np.stack([W0, WQ]), atol=1e-10)
    # interior waypoints are approximated, not interpolated
    assert np.abs(tr.sigma(tr.t_waypoints[1:-1]) - wp[1:-1]).max() > 1e-6
    tr7 = Trajectory.fit(wp, W0, WQ, 0.03, mode="lsq", n_ctrl=7)
    assert tr7.ctrl.shape[0] == 7


def test_rate_law_matches_mean_rate_better_near_boundary() -> None:
    wp = np.array(
        [[0.8, 0.0, 0.0], [0.9, 0.1, 0.0], [0.95, 0.2, 0.1], [0.85, 0.35, 0.2], [0.75, 0.5, 0.3]]
    )
    wp[2] /= np.linalg.norm(wp[2]) / 0.99
    err = {}
    for law in ("chord", "rate"):
        tr = Trajectory.fit(wp, np.zeros(3), np.zeros(3), 0.03, time_law=law)
        t = np.linspace(0, tr.T, 4001)
        mean_w = np.trapezoid(np.linalg.norm(tr.omega(t), axis=1), t) / tr.T
        err[law] = abs(mean_w - 0.03)
    assert err["rate"] < err["chord"]


@pytest.mark.parametrize("name", sorted(PATHS))
@pytest.mark.parametrize("lsq", [0, 1])
@pytest.mark.parametrize("law", [0, 1])
def test_kernel_fit_equals_scipy(name: str, lsq: int, law: int) -> None:
    wp = PATHS[name]
    st_ref = bspline.store_waypoints(wp)
    st = np.empty_like(wp)
    bspline.store_waypoints_into(np.ascontiguousarray(wp), st)
    np.testing.assert_array_equal(st, st_ref)
    t_ref = bspline.waypoint_times(st_ref, 0.03, "chord" if law == 0 else "rate")
    t = np.empty(wp.shape[0])
    bspline.waypoint_times_into(st, 0.03, law, t)
    np.testing.assert_allclose(t, t_ref, rtol=1e-13)
    sd0 = omega_to_sigma_dot(st[0], W0)
    sdq = omega_to_sigma_dot(st[-1], WQ)
    U_ref, c_ref, p_ref = bspline.fit_control_points(
        st_ref, t_ref, sd0, sdq, "lsq" if lsq else "interp"
    )
    U, c, p = bspline.fit(st, t, sd0, sdq, lsq, -1)
    assert p == p_ref
    np.testing.assert_allclose(U, U_ref, atol=1e-14)
    np.testing.assert_allclose(c, c_ref, atol=1e-12)


def test_pp_form_equals_scipy() -> None:
    tr = Trajectory.fit(PATHS["walk25"], W0, WQ, 0.03)
    brk, coef = bspline.to_pp(tr.knots, tr.ctrl, tr.degree)
    out = np.empty(9)
    t = np.linspace(0, tr.T, 57)
    s, _, _, w, wd = tr.states(t)
    for k, tk in enumerate(t):
        bspline._point(brk, coef, tr.degree, tr.T, tk / tr.T, out)
        np.testing.assert_allclose(out[0:3], s[k], atol=1e-13)
        np.testing.assert_allclose(out[3:6], w[k], atol=1e-13)
        np.testing.assert_allclose(out[6:9], wd[k], atol=1e-13)


@pytest.mark.parametrize("name", ["walk25", "walk3", "two"])
def test_points_into_gives_the_bits_of_point(name: str) -> None:
    """The column-wise evaluation equals :func:`bspline._point` bit for bit: at nodes
    inside one span (the vectorised loops) and at points spread over several spans."""
    tr = Trajectory.fit(PATHS[name], W0, WQ, 0.03)
    brk, coef = bspline.to_pp(tr.knots, tr.ctrl, tr.degree)
    rng = np.random.default_rng(3)
    spread = np.sort(rng.uniform(0.0, 1.0, 40))
    k = brk.size // 2 - 1
    inside = brk[k] + (brk[k + 1] - brk[k]) * np.sort(rng.uniform(0.0, 1.0, 33))
    ends = np.array([0.0, 1.0, brk[k], brk[-1], -0.01, 1.01])
    out = np.empty(9)
    for u in (spread, inside, inside[:1], ends, ends[3:4]):
        P = np.empty((2 * bspline.N_POINT_ROWS, u.size))
        bspline.points_into(brk, coef, tr.degree, tr.T, u, u.size, P)
        for e, ue in enumerate(u):
            bspline._point(brk, coef, tr.degree, tr.T, ue, out)
            np.testing.assert_array_equal(P[: bspline.N_POINT_ROWS, e], out)


def test_knots_are_averaged() -> None:
    uk = np.array([0.0, 0.1, 0.3, 0.6, 0.8, 1.0])
    U = bspline.interp_knots(uk)
    assert U.size == uk.size + 2 + 5
    np.testing.assert_allclose(U[5], np.mean(uk[0:4]))
    np.testing.assert_allclose(U[6], np.mean(uk[1:5]))
    np.testing.assert_allclose(U[7], np.mean(uk[[2, 3, 4, 5]]))
    assert np.all(np.diff(U) >= 0)


@pytest.mark.parametrize(
    ("wp", "match"),
    [
        (np.zeros((1, 3)), "at least two waypoints"),
        (np.array([[0.1, 0, 0], [np.nan, 0, 0]]), "finite"),
        (np.array([[0.1, 0, 0], [0.1, 0, 0]]), "same attitude"),
        (np.zeros((3, 2)), "shape"),
    ],
)
def test_bad_waypoints(wp: np.ndarray, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Trajectory.fit(wp, W0, WQ, 0.03)


def test_bad_settings() -> None:
    wp = PATHS["walk10"]
    with pytest.raises(ValueError, match="omega_avg"):
        Trajectory.fit(wp, W0, WQ, -1.0)
    with pytest.raises(ValueError, match="n_ctrl"):
        Trajectory.fit(wp, W0, WQ, 0.03, mode="lsq", n_ctrl=30)
    with pytest.raises(ValueError, match="end rates"):
        Trajectory.fit(wp, [np.inf, 0, 0], WQ, 0.03)


def test_worst_margin_sees_violation_between_waypoints() -> None:
    from attgym.model.constraints import KeepOut

    wp = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.3], [0.0, 0.0, 0.6]])
    tr = Trajectory.fit(wp, np.zeros(3), np.zeros(3), 0.03)
    # the boresight b_x sweeps about z; put an object near its mid-way direction
    t_mid = 0.5 * tr.t_waypoints[1]
    mid = mrp_to_dcm(tr.sigma(t_mid))[0].T @ np.array([1.0, 0, 0])
    cone = KeepOut(boresight_B=(1.0, 0, 0), direction_N=tuple(mid), half_angle_deg=5.0)
    assert cone.is_satisfied(wp).all()
    m, t_worst, which = tr.worst_margin([cone])
    assert m < -4.0
    assert which == 0
    assert abs(t_worst - t_mid) < 0.05 * tr.T


def test_origin_revisited_after_a_crossing_stays_finite() -> None:
    """A walk (an agent may take one) through the origin, across |sigma| = 1 and back to
    the origin: the flip stops at the first origin visit, nothing is infinite, and the
    compiled path agrees with the reference."""
    wp = np.vstack([[[0.0, 0.0, 0.0]], origin_flip()])
    st = bspline.store_waypoints(wp)
    assert np.all(np.isfinite(st))
    np.testing.assert_array_equal(st[0], 0.0)
    st_k = np.empty_like(wp)
    bspline.store_waypoints_into(np.ascontiguousarray(wp), st_k)
    np.testing.assert_array_equal(st_k, st)
    tr = Trajectory.fit(wp, W0, WQ, 0.03)
    assert np.all(np.isfinite(tr.ctrl))

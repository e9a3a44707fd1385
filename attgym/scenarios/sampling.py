"""Seeded generator of feasible maneuver instances (docs/design.md §7 and §8).

:func:`sample` turns one integer seed into one :class:`~attgym.model.scenario.Scenario`: a
spacecraft (3 or 4 wheels, a random hub inertia), 1-4 conical constraints (keep-out cones
around random bright objects, optionally one keep-in cone), start and goal attitudes,
rates and wheel speeds, and a grid density ``N``. An instance is *feasible* when start
and goal satisfy every constraint and are connected in the constrained grid graph
(:func:`attgym.model.problem.problem_graph`, the one problem graph of a scenario);
infeasible draws are redrawn from
the same random stream, so the seed alone decides the instance.

Reproducibility
---------------
The stream is ``numpy.random.Generator(PCG64(SeedSequence(seed)))`` and only its
uniform doubles (:meth:`numpy.random.Generator.random`, a fixed function of the bit
generator) are used. Every random quantity is built from them with IEEE-754 arithmetic
that is correctly rounded (``+ - * /`` and square roots in Python floats; no
transcendental functions, no BLAS, no dict or set ordering, no ``hash()``), so the same
seed gives bit-identical instances, and so the same :attr:`Scenario.hash`, on every
machine. Uniform directions and attitudes come from rejection sampling in the cube and
the 4-cube. Changing this module changes instances: bump the suite versions in
:mod:`attgym.scenarios.suites` when you do.
"""

from __future__ import annotations

import inspect
import math
import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np

from attgym.model.constraints import KeepIn, KeepOut, is_compliant
from attgym.model.limits import is_bool, is_integer, is_real
from attgym.model.mrp_grid import MRPGrid
from attgym.model.problem import link_graph, problem_graph
from attgym.model.scenario import Scenario
from attgym.model.spacecraft import Spacecraft

__all__ = [
    "SAMPLE_DEFAULTS",
    "InfeasibleError",
    "endpoint_grid",
    "hops",
    "is_feasible",
    "link_graph",
    "sample",
]

Vec3 = tuple[float, float, float]


class InfeasibleError(RuntimeError):
    """No feasible instance was drawn within ``max_attempts``."""


class _Draws:
    """Uniform doubles of one seeded PCG64 stream and exact-arithmetic derived draws."""

    def __init__(self, seed: int) -> None:
        self._rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))

    def u(self) -> float:
        """Uniform double in [0, 1)."""
        return float(self._rng.random())

    def uniform(self, lo: float, hi: float) -> float:
        """Uniform in [lo, hi) (``lo`` when ``lo == hi``)."""
        return lo + (hi - lo) * self.u()

    def integer(self, lo: int, hi: int) -> int:
        """Uniform integer in [lo, hi] (inclusive)."""
        return lo + min(int(self.u() * (hi - lo + 1)), hi - lo)

    def chance(self, p: float) -> bool:
        """True with probability ``p``."""
        return self.u() < p

    def unit_vector(self) -> Vec3:
        """Uniform direction on the unit sphere (rejection sampling in the cube)."""
        while True:
            x, y, z = 2.0 * self.u() - 1.0, 2.0 * self.u() - 1.0, 2.0 * self.u() - 1.0
            r2 = x * x + y * y + z * z
            if 1e-6 < r2 <= 1.0:
                r = math.sqrt(r2)
                return (x / r, y / r, z / r)

    def quaternion(self) -> tuple[float, float, float, float]:
        """Uniform unit quaternion, scalar first and ``beta_0 >= 0`` (4-cube rejection)."""
        while True:
            q = [2.0 * self.u() - 1.0 for _ in range(4)]
            r2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]
            if 1e-6 < r2 <= 1.0:
                r = math.sqrt(r2) * (1.0 if q[0] >= 0.0 else -1.0)
                return (q[0] / r, q[1] / r, q[2] / r, q[3] / r)

    def ball(self, radius: float) -> Vec3:
        """Uniform point in the ball of ``radius`` (rejection sampling in the cube)."""
        while True:
            x, y, z = 2.0 * self.u() - 1.0, 2.0 * self.u() - 1.0, 2.0 * self.u() - 1.0
            if x * x + y * y + z * z <= 1.0:
                return (radius * x, radius * y, radius * z)


def _quat_to_mrp(q: tuple[float, float, float, float]) -> Vec3:
    """Short MRP set of a unit quaternion with ``beta_0 >= 0``: ``beta_1:3 / (1 + beta_0)``."""
    d = 1.0 + q[0]
    return (q[1] / d, q[2] / d, q[3] / d)


def _quat_to_dcm(q: tuple[float, float, float, float]) -> list[list[float]]:
    """DCM of a unit quaternion (Schaub & Junkins eq. 3.98), plain Python floats."""
    b0, b1, b2, b3 = q
    return [
        [
            b0 * b0 + b1 * b1 - b2 * b2 - b3 * b3,
            2.0 * (b1 * b2 + b0 * b3),
            2.0 * (b1 * b3 - b0 * b2),
        ],
        [
            2.0 * (b1 * b2 - b0 * b3),
            b0 * b0 - b1 * b1 + b2 * b2 - b3 * b3,
            2.0 * (b2 * b3 + b0 * b1),
        ],
        [
            2.0 * (b1 * b3 + b0 * b2),
            2.0 * (b2 * b3 - b0 * b1),
            b0 * b0 - b1 * b1 - b2 * b2 + b3 * b3,
        ],
    ]


def _inertia(draw: _Draws, lo: float, hi: float, tilt: bool) -> tuple[Vec3, Vec3, Vec3]:
    """Hub inertia: principal moments uniform in [lo, hi], principal axes random if ``tilt``.

    With ``hi <= 2 lo`` every triple satisfies the triangle inequality of a rigid body.
    """
    d = [draw.uniform(lo, hi) for _ in range(3)]
    if not tilt:
        return ((d[0], 0.0, 0.0), (0.0, d[1], 0.0), (0.0, 0.0, d[2]))
    R = _quat_to_dcm(draw.quaternion())
    I = [[0.0] * 3 for _ in range(3)]
    for i in range(3):
        for j in range(i, 3):
            v = R[0][i] * d[0] * R[0][j] + R[1][i] * d[1] * R[1][j] + R[2][i] * d[2] * R[2][j]
            I[i][j] = I[j][i] = v
    return (tuple(I[0]), tuple(I[1]), tuple(I[2]))  # type: ignore[return-value]


def _slew_cos_half(qa: tuple[float, ...], qb: tuple[float, ...]) -> float:
    """``cos(Phi/2)`` of the principal angle between two attitudes, ``|qa . qb|``."""
    return abs(qa[0] * qb[0] + qa[1] * qb[1] + qa[2] * qb[2] + qa[3] * qb[3])


def _range(name: str, v: Any, kind: type, lo: float, hi: float) -> tuple[Any, Any]:
    """Validate a scalar or a (lo, hi) pair within [lo, hi]; return the pair."""
    pair = tuple(v) if isinstance(v, Sequence) and not isinstance(v, str) else (v, v)
    ok = is_integer if kind is int else is_real
    if len(pair) != 2 or not all(ok(x) for x in pair):
        raise ValueError(
            f"{name}={v!r} must be a {kind.__name__} or a ({kind.__name__}, {kind.__name__}) range"
        )
    a, b = kind(pair[0]), kind(pair[1])
    if not (lo <= a <= b <= hi) or not (math.isfinite(a) and math.isfinite(b)):
        raise ValueError(f"{name}={v!r} must satisfy {lo} <= low <= high <= {hi}")
    return a, b


def _prob(name: str, v: Any) -> float:
    if not is_real(v) or not 0.0 <= float(v) <= 1.0:
        raise ValueError(f"{name}={v!r} must be a probability in [0, 1]")
    return float(v)


def _positive(name: str, v: Any, allow_zero: bool = False) -> float:
    if not is_real(v):
        raise ValueError(f"{name}={v!r} must be a real number")
    x = float(v)
    if not math.isfinite(x) or x < 0.0 or (x == 0.0 and not allow_zero):
        raise ValueError(
            f"{name}={v!r} must be {'non-negative' if allow_zero else 'positive'} and finite"
        )
    return x


def endpoint_grid(scenario: Scenario) -> tuple[MRPGrid, int, int]:
    """The grid with exact start and goal nodes (:func:`~attgym.model.problem.problem_graph`).

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    grid : MRPGrid
    i_start, i_goal : int

    Raises
    ------
    ValueError
        If start and goal map to the same grid node.
    """
    pg = problem_graph(scenario)
    return pg.grid, pg.i_start, pg.i_goal


def hops(scenario: Scenario) -> int:
    """Fewest grid links from the start node to the goal node, -1 if not connected.

    :meth:`attgym.model.problem.ProblemGraph.hops` of the scenario's problem graph.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    int
        0 never occurs (start and goal are distinct nodes); -1 when the goal is not
        reachable, or when start and goal map to the same node.
    """
    try:
        return problem_graph(scenario).hops()
    except ValueError:
        return -1


def is_feasible(scenario: Scenario, min_hops: int = 1) -> bool:
    """Whether start and goal are distinct grid nodes, connected by ``>= min_hops`` links.

    Start and goal compliance is already guaranteed by :class:`Scenario`.

    Parameters
    ----------
    scenario : Scenario
    min_hops : int
        Fewest links a start-goal path must have.

    Returns
    -------
    bool
        False if start and goal map to the same node, lie in different connected
        components of ``MRPGrid(scenario.N, scenario.constraints)``, or are fewer than
        ``min_hops`` links apart.
    """
    return hops(scenario) >= max(1, int(min_hops))


def _direct_is_blocked(scenario: Scenario) -> bool:
    """Whether the direct start-goal trajectory violates a constraint (constraints active)."""
    from attgym.model.trajectory import Trajectory

    wp = np.array([scenario.sigma_BN_start, scenario.sigma_BN_goal])
    traj = Trajectory.for_scenario(scenario, wp)
    return traj.worst_margin(scenario.constraints, 201)[0] < 0.0


def sample(
    seed: int,
    *,
    n_cones: int | tuple[int, int] = (1, 4),
    keep_in_prob: float = 0.25,
    N: int | tuple[int, int] = (5, 7),
    wheels: int | Sequence[int] = (3, 4),
    rest_to_rest_prob: float = 0.5,
    inertia: float | tuple[float, float] = (1500.0, 2000.0),
    inertia_tilt: bool = False,
    keep_out_deg: float | tuple[float, float] = (10.0, 35.0),
    keep_in_deg: float | tuple[float, float] = (70.0, 110.0),
    rate_max: float = 0.03,
    wheel_speed_max: float = 500.0,
    omega_avg: float = 0.03,
    min_slew_deg: float = 30.0,
    min_hops: int = 2,
    active_prob: float = 0.75,
    max_attempts: int = 500,
    name: str | None = None,
) -> Scenario:
    """Draw one feasible maneuver instance from an integer seed (docs/design.md §7).

    One attempt draws, in this order: ``N``; the wheel set; the hub inertia; whether the
    instance is rest-to-rest; whether its constraints must be *active*; the constraints;
    the start and goal attitudes (up to 50 compliant draws each); rates and wheel speeds.
    It is kept when start and goal are compliant, at least ``min_slew_deg`` apart, the
    direct start-goal trajectory violates a constraint (only if the attempt must be
    active) and start and goal are connected in the grid by at least ``min_hops``
    links (:func:`is_feasible`).
    Otherwise the next attempt continues the same random stream.

    Parameters
    ----------
    seed : int
        Non-negative seed of the PCG64 stream; the instance is a pure function of it and
        of the other arguments.
    n_cones : int or (int, int)
        Number of constraints, uniform in the inclusive range; 1..16.
    keep_in_prob : float
        Probability that one of them (at most one) is a keep-in cone.
    N : int or (int, int)
        Grid nodes per semi-axis, uniform in the inclusive range; 3..20.
    wheels : int or sequence of int
        Wheel sets to choose from uniformly: 3 (:meth:`Spacecraft.three_wheel`, principal
        axes) or 4 (:meth:`Spacecraft.four_wheel`, the paper's tilted set).
    rest_to_rest_prob : float
        Probability of a rest-to-rest maneuver from wheels at rest (all rates and wheel
        speeds zero); otherwise the start and goal rates are uniform in the ball of
        radius ``rate_max`` and the initial wheel speeds uniform in
        ``[-wheel_speed_max, wheel_speed_max]``.
    inertia : float or (float, float)
        Range of the hub's principal moments of inertia, kg m^2; ``high <= 2 low`` keeps
        every draw physical (triangle inequality).
    inertia_tilt : bool
        Rotate the principal axes by a uniform random rotation (products of inertia).
    keep_out_deg, keep_in_deg : float or (float, float)
        Ranges of the keep-out and keep-in half-angles, deg, within (0, 180).
    rate_max : float
        Largest start / goal body rate, rad/s.
    wheel_speed_max : float
        Largest initial wheel speed, rad/s.
    omega_avg : float
        Mean rate of the time law, rad/s (:attr:`Scenario.omega_avg`).
    min_slew_deg : float
        Smallest principal angle between start and goal attitudes, deg, in [0, 180).
    min_hops : int
        Fewest grid links between the start and goal nodes (:func:`hops`), >= 1.
    active_prob : float
        Probability that the attempt requires the direct start-goal trajectory to
        violate a constraint (so that the constraints shape the path).
    max_attempts : int
        Attempts before :class:`InfeasibleError`.
    name : str, optional
        :attr:`Scenario.name`; default ``"sample:<seed>"``.

    Returns
    -------
    Scenario
        ``samples``, ``fit``, ``time_law``, ``wheel_method`` and ``eta`` at their defaults.

    Raises
    ------
    ValueError
        On an invalid argument, naming it.
    InfeasibleError
        If no feasible instance is found within ``max_attempts`` attempts.

    Notes
    -----
    Keep-out cones: each instance has one or two instrument boresights (uniform random
    body directions); every keep-out cone pairs one of them with a uniform random object
    direction. A keep-in cone has one or two boresights (uniform random) around a uniform
    random direction. Attitudes are uniform on SO(3) (short MRP sets).

    Examples
    --------
    >>> s = sample(7)
    >>> s == sample(7) and s.hash == sample(7).hash
    True
    """
    if not is_integer(seed) or int(seed) < 0:
        raise ValueError(f"seed={seed!r} must be a non-negative integer")
    nc_lo, nc_hi = _range("n_cones", n_cones, int, 1, 16)
    n_lo, n_hi = _range("N", N, int, 3, 20)
    wl = (wheels,) if isinstance(wheels, int | numbers.Integral) else tuple(wheels)
    if not wl or any(is_bool(w) or w not in (3, 4) for w in wl):
        raise ValueError(f"wheels={wheels!r} must be 3, 4 or a non-empty sequence of them")
    p_in = _prob("keep_in_prob", keep_in_prob)
    p_rest = _prob("rest_to_rest_prob", rest_to_rest_prob)
    p_act = _prob("active_prob", active_prob)
    i_lo, i_hi = _range("inertia", inertia, float, 1e-9, math.inf)
    if i_hi > 2.0 * i_lo:
        raise ValueError(
            f"inertia={inertia!r}: the high principal moment must be <= 2x the low one so that "
            "every draw satisfies the triangle inequality of a rigid body"
        )
    ko_lo, ko_hi = _range("keep_out_deg", keep_out_deg, float, 1e-6, 180.0 - 1e-6)
    ki_lo, ki_hi = _range("keep_in_deg", keep_in_deg, float, 1e-6, 180.0 - 1e-6)
    w_max = _positive("rate_max", rate_max, allow_zero=True)
    om_max = _positive("wheel_speed_max", wheel_speed_max, allow_zero=True)
    w_avg = _positive("omega_avg", omega_avg)
    slew = _positive("min_slew_deg", min_slew_deg, allow_zero=True)
    if slew >= 180.0:
        raise ValueError(f"min_slew_deg={min_slew_deg!r} must be below 180 deg")
    if not is_integer(min_hops) or min_hops < 1:
        raise ValueError(f"min_hops={min_hops!r} must be a positive integer")
    if not is_integer(max_attempts) or max_attempts < 1:
        raise ValueError(f"max_attempts={max_attempts!r} must be a positive integer")
    cos_half_max = math.cos(math.radians(slew) / 2.0)
    label = f"sample:{int(seed)}" if name is None else str(name)

    draw = _Draws(int(seed))
    for _ in range(int(max_attempts)):
        n = draw.integer(n_lo, n_hi)
        m = wl[draw.integer(0, len(wl) - 1)]
        I_B = _inertia(draw, i_lo, i_hi, bool(inertia_tilt))
        sc = Spacecraft.three_wheel(I_B) if m == 3 else Spacecraft.four_wheel(I_B)
        rest = draw.chance(p_rest)
        active = draw.chance(p_act)

        k = draw.integer(nc_lo, nc_hi)
        has_keep_in = draw.chance(p_in)
        instruments = [draw.unit_vector() for _ in range(draw.integer(1, 2))]
        cons: list[KeepOut | KeepIn] = []
        for c in range(k):
            if has_keep_in and c == k - 1:
                bs = [draw.unit_vector() for _ in range(draw.integer(1, 2))]
                cons.append(KeepIn(bs, draw.unit_vector(), draw.uniform(ki_lo, ki_hi)))
            else:
                b = instruments[draw.integer(0, len(instruments) - 1)]
                cons.append(KeepOut(b, draw.unit_vector(), draw.uniform(ko_lo, ko_hi)))

        q_start = q_goal = None
        for _ in range(50):
            q = draw.quaternion()
            if bool(is_compliant(cons, np.array(_quat_to_mrp(q)))):
                q_start = q
                break
        for _ in range(50):
            q = draw.quaternion()
            if bool(is_compliant(cons, np.array(_quat_to_mrp(q)))):
                q_goal = q
                break
        if rest:
            w0: Vec3 = (0.0, 0.0, 0.0)
            wq: Vec3 = (0.0, 0.0, 0.0)
            Om = tuple(0.0 for _ in range(m))
        else:
            w0 = draw.ball(w_max)
            wq = draw.ball(w_max)
            Om = tuple(draw.uniform(-om_max, om_max) for _ in range(m))
        if q_start is None or q_goal is None or _slew_cos_half(q_start, q_goal) > cos_half_max:
            continue
        scen = Scenario(
            spacecraft=sc, constraints=tuple(cons),
            sigma_BN_start=_quat_to_mrp(q_start), omega_BN_B_start=w0,
            sigma_BN_goal=_quat_to_mrp(q_goal), omega_BN_B_goal=wq,
            Omega_start=Om, N=n, omega_avg=w_avg, name=label,
        )  # fmt: skip
        if active and not _direct_is_blocked(scen):
            continue
        if is_feasible(scen, int(min_hops)):
            return scen
    raise InfeasibleError(
        f"no feasible instance for seed={seed} in {max_attempts} attempts (start and goal "
        "compliant, apart, and connected in the grid); widen the ranges or raise max_attempts"
    )


#: Default keyword arguments of :func:`sample` (the ``train`` distribution).
SAMPLE_DEFAULTS: dict[str, Any] = {
    k: p.default
    for k, p in inspect.signature(sample).parameters.items()
    if p.kind is inspect.Parameter.KEYWORD_ONLY and k != "name"
}

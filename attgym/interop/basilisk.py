"""Run Basilisk's ``constrainedAttitudeManeuver`` planner and read back what it computed.

Basilisk (``pip install bsk``, or ``pip install attgym[basilisk]``) holds the authors' own
earlier C++ implementation of the C0 planner (Calaon & Schaub, refs. 10/11 of the IAC-22
paper). This module drives it from Python, without a simulation container, and returns the
grid, the path, the spline and the cost so that attgym can be cross-checked against it. It
imports Basilisk lazily: importing :mod:`attgym.interop.basilisk` works without it, and the
functions raise :class:`ImportError` when it is missing.

How the module is driven (Basilisk 2.12)
----------------------------------------
* ``ConstrainedAttitudeManeuver(N)``; the members ``sigma_BN_goal``, ``omega_BN_B_goal``,
  ``avgOmega``, ``BSplineType`` (0 interpolation, 1 least squares) and ``costFcnType``
  (0 metric A*, 1 effort A*) are *not* initialised by the C++ constructor and are always set
  here, as are ``constraints.keepOut`` / ``constraints.keepIn`` (otherwise left to
  whatever memory held: a stray ``keepIn = true`` with no keep-in boresight blocks every node).
* Boresights: ``appendKeepOutDirection(b_B, half_angle)`` and
  ``appendKeepInDirection(b_B, half_angle)``, at most 10 of each (fixed C arrays).
* Messages: ``SCStatesMsg`` (``sigma_BN``, ``omega_BN_B``, ``r_BN_N``), ``VehicleConfigMsg``
  (``ISCPntB_B``, row-major 3x3), and one ``SpicePlanetStateMsg`` per constraint body: the
  module takes the inertial direction as ``normalise(PositionVector - r_BN_N)``. Here
  ``r_BN_N = 0`` and ``PositionVector = d_N``. Both body readers must be connected (an
  unconnected reader raises in ``Reset``); an absent constraint gets a message that is never
  written, which leaves its flag false.
* ``Reset(0)`` reads the messages, builds the grid, runs A*, fits the spline and evaluates
  the C0 cost, all at once; it is called directly (``SelfInit`` and ``UpdateState`` are not
  needed for planning). ``Reset`` does not clear the node map or the path, so every call
  here builds a fresh module.
* Read-back: ``returnNodeCoord(key, c)`` (1000 for a missing key), ``returnNodeState(key)``,
  ``path.N`` with ``returnPathCoord(i, c)``, ``keyS``/``keyG``, ``pathCost``, and the swig
  wrappers of the spline structures ``Input`` (waypoints ``X1..X3`` as stored for the fit,
  time tags ``T``) and ``Output`` (knots ``U``, control points ``C1..C3``, degree ``P``, and
  the 100 samples ``T``, ``X*``, ``XD*``, ``XDD*``); Eigen vectors come back as lists of
  one-element lists.

``Basilisk.architecture.BSpline`` exposes ``InputDataSet``, ``OutputDataSet``,
``interpolate`` and ``approximate`` to Python; :func:`basilisk_spline` uses them.

Where Basilisk differs from attgym (docs/design.md)
---------------------------------------------------
Observed with bsk 2.12.1 or read in its source; cross-checks must allow for them.

* One keep-out and one keep-in *direction* (a single body each), with up to 10 boresights
  per kind, each with its own half angle.
* A start or goal that violates a constraint only logs a warning; Basilisk plans anyway.
* Expansion caps: ``4 N^2`` for metric A*, 100 for effort A*. When the cap is hit, or the
  goal is unreachable, the path to the best open node is returned with a finite cost and no
  warning (see :attr:`BasiliskResult.reached_goal`).
* A path of two waypoints (start and goal on adjacent nodes) cannot be fitted: the degree-4
  interpolation needs three waypoints (least squares four) and gives NaN. Metric A* then
  returns ``path_cost = nan``; effort A* gives the direct candidate a NaN priority, never
  picks it, and returns a detour. If start and goal replace the same node, the goal
  overwrites the start and the path is the goal alone (cost NaN).
* NaN priorities, and priorities of 1e5 or more, break the open-list selection sort (it uses
  1e5 as its initial minimum and then swaps with the slot past the end).
* Links from a boundary node to the neighbours of its antipodal key are one-way (the
  neighbour does not link back), so the graph is not undirected as docs/design.md §3 states.
* The goal's neighbours get a second link to a copy of the goal that lives on the stack of
  ``Reset`` (a dangling pointer after ``GenerateGrid`` returns); the goal node in the map has
  no outgoing links.
* The end rate of a path whose last waypoint is stored as a shadow set uses ``B(sigma_goal)``
  with the non-shadow goal, not the shadow-set rate (docs/design.md §4 corrects this).
* In shadow mode, reaching the origin node flips the earlier waypoints and then still applies
  ``MRPshadow`` to the origin itself, which gives NaN (0 / 0).
* C0 by the trapezoid rule over 100 samples, not Gauss-Legendre.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from attgym.model.constraints import KeepIn, KeepOut
from attgym.model.limits import is_bool
from attgym.model.scenario import Scenario
from attgym.model.spacecraft import Spacecraft

__all__ = [
    "BasiliskProblem",
    "BasiliskResult",
    "basilisk_spline",
    "run_basilisk",
    "unit_test_problem",
]

FloatArray = NDArray[np.float64]

_INSTALL_HINT = (
    "Basilisk is required for attgym.interop.basilisk; install it with "
    "`pip install attgym[basilisk]` (or `pip install bsk`)."
)

#: Sentinel returned by ``returnNodeCoord`` / ``returnPathCoord`` for a missing entry.
_MISSING = 1000.0
#: Basilisk stores the axis values in ``double u[20]``: larger N overflows it.
_N_MAX = 20
#: Fixed size of Basilisk's boresight arrays (``keepOutBoresight_B[10][3]`` etc.).
_MAX_BORESIGHTS = 10
#: Number of spline samples Basilisk's module uses (``interpolate(Input, 100, 4, ...)``).
_NUM_SAMPLES = 100
#: Spline degree Basilisk's module uses.
_DEGREE = 4


def _import_cam() -> tuple[Any, Any]:
    """Import Basilisk's planner module and messaging, or raise a helpful ImportError."""
    try:
        from Basilisk.architecture import messaging
        from Basilisk.fswAlgorithms import constrainedAttitudeManeuver
    except ImportError as exc:  # pragma: no cover - exercised only without bsk
        raise ImportError(_INSTALL_HINT) from exc
    return constrainedAttitudeManeuver, messaging


def _import_bspline() -> Any:
    """Import ``Basilisk.architecture.BSpline``, or raise a helpful ImportError."""
    try:
        from Basilisk.architecture import BSpline
    except ImportError as exc:  # pragma: no cover - exercised only without bsk
        raise ImportError(_INSTALL_HINT) from exc
    return BSpline


# --------------------------------------------------------------------------- helpers


def _vec3(x: ArrayLike, name: str) -> tuple[float, float, float]:
    a = np.asarray(x, dtype=np.float64)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be 3 finite numbers, got {x!r}")
    return (float(a[0]), float(a[1]), float(a[2]))


def _unit3(x: ArrayLike, name: str) -> tuple[float, float, float]:
    v = np.asarray(_vec3(x, name))
    n = float(np.linalg.norm(v))
    if n == 0.0:
        raise ValueError(f"{name} must be a nonzero direction")
    return _vec3(v / n, name)


def _column(values: Any) -> FloatArray:
    """Flatten a swig-returned Eigen vector (a list of one-element lists) to shape (n,)."""
    return np.asarray(values, dtype=np.float64).reshape(-1)


@contextlib.contextmanager
def _quiet_stdout(enabled: bool = True) -> Iterator[None]:
    """Send file descriptor 1 to ``/dev/null`` while C++ code may print to ``std::cout``.

    Some Basilisk builds print from the B-spline code ("interpolation has begun") and the
    logger prints warnings with ``printf``; both go to fd 1, not through :data:`sys.stdout`.
    Python's and C's buffers are flushed before and after so that nothing leaks across.
    Falls back to doing nothing when fd 1 cannot be duplicated.
    """
    if not enabled:
        yield
        return
    libc: Any = None
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(None)

    def _flush() -> None:
        with contextlib.suppress(Exception):
            sys.stdout.flush()
        if libc is not None:
            with contextlib.suppress(Exception):
                libc.fflush(None)

    try:
        saved = os.dup(1)
    except OSError:
        yield
        return
    try:
        _flush()
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, 1)
        finally:
            os.close(devnull)
        try:
            yield
        finally:
            _flush()
            os.dup2(saved, 1)
    finally:
        os.close(saved)


# --------------------------------------------------------------------------- data classes


@dataclass(frozen=True)
class BasiliskProblem:
    """One planning problem in the form Basilisk's ``constrainedAttitudeManeuver`` takes.

    Vectors and matrices are stored as (nested) tuples of floats, so instances are hashable;
    lists and arrays are accepted and converted.

    Parameters
    ----------
    N : int
        Nodes per semi-axis, including 0 and 1 (``2 <= N <= 20``; Basilisk's axis buffer
        holds 20 values).
    I_B : tuple, shape (3, 3)
        Hub inertia in kg m^2 (sent as ``VehicleConfigMsg.ISCPntB_B``, row-major).
    sigma_BN_start, omega_BN_B_start : tuple, shape (3,)
        Initial MRP set and body rate (rad/s), sent in ``SCStatesMsg``.
    sigma_BN_goal, omega_BN_B_goal : tuple, shape (3,)
        Target MRP set and body rate (rad/s), module members of the same names.
    omega_avg : float
        Average angular rate in rad/s (Basilisk's ``avgOmega``): waypoint times are
        ``t_k = (4 / omega_avg) * sum_{m<k} d(sigma_m, sigma_m+1)``.
    keep_out_dir_N : tuple, shape (3,), or None
        Inertial direction of the single keep-out body (normalised here); None for no
        keep-out constraint.
    keep_out_boresights_B : tuple of tuple, shape (m, 3)
        Body-frame boresights subject to the keep-out cone (normalised by Basilisk), m <= 10.
    keep_out_half_angles_rad : tuple, shape (m,)
        Keep-out half angles (rad), one per boresight.
    keep_in_dir_N : tuple, shape (3,), or None
        Inertial direction of the single keep-in body; None for no keep-in constraint.
    keep_in_boresights_B : tuple of tuple, shape (k, 3)
        Body-frame boresights of which at least one must lie in the keep-in cone, k <= 10.
    keep_in_half_angles_rad : tuple, shape (k,)
        Keep-in half angles (rad), one per boresight.
    effort : bool
        False: metric A* (``costFcnType = 0``); True: effort A* with cost C0
        (``costFcnType = 1``).
    lsq : bool
        False: B-spline interpolation (``BSplineType = 0``); True: least-squares
        approximation (``BSplineType = 1``).
    """

    N: int
    I_B: tuple
    sigma_BN_start: tuple
    omega_BN_B_start: tuple
    sigma_BN_goal: tuple
    omega_BN_B_goal: tuple
    omega_avg: float
    keep_out_dir_N: tuple | None
    keep_out_boresights_B: tuple = ()
    keep_out_half_angles_rad: tuple = ()
    keep_in_dir_N: tuple | None = None
    keep_in_boresights_B: tuple = ()
    keep_in_half_angles_rad: tuple = ()
    effort: bool = False
    lsq: bool = False

    def __post_init__(self) -> None:
        if is_bool(self.N) or int(self.N) != self.N or not 2 <= self.N <= _N_MAX:
            raise ValueError(f"N must be an integer in [2, {_N_MAX}], got {self.N!r}")
        inertia = np.asarray(self.I_B, dtype=np.float64)
        if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)):
            raise ValueError(f"I_B must be a finite 3x3 matrix, got {self.I_B!r}")
        if not np.allclose(inertia, inertia.T, rtol=1e-12, atol=0.0) or np.any(
            np.linalg.eigvalsh(0.5 * (inertia + inertia.T)) <= 0.0
        ):
            raise ValueError("I_B must be symmetric positive definite")
        omega_avg = float(self.omega_avg)
        if not np.isfinite(omega_avg) or omega_avg <= 0.0:
            raise ValueError(f"omega_avg must be a positive rate in rad/s, got {self.omega_avg!r}")
        set_ = object.__setattr__
        set_(self, "N", int(self.N))
        set_(self, "I_B", tuple(tuple(float(v) for v in row) for row in inertia))
        for name in ("sigma_BN_start", "omega_BN_B_start", "sigma_BN_goal", "omega_BN_B_goal"):
            set_(self, name, _vec3(getattr(self, name), name))
        set_(self, "omega_avg", omega_avg)
        for kind in ("keep_out", "keep_in"):
            d = getattr(self, f"{kind}_dir_N")
            bores = tuple(
                _vec3(b, f"{kind}_boresights_B[{i}]")
                for i, b in enumerate(getattr(self, f"{kind}_boresights_B"))
            )
            angles = tuple(float(a) for a in getattr(self, f"{kind}_half_angles_rad"))
            if len(bores) != len(angles):
                raise ValueError(f"{kind}: {len(bores)} boresights but {len(angles)} half angles")
            if len(bores) > _MAX_BORESIGHTS:
                raise ValueError(f"{kind}: Basilisk holds at most {_MAX_BORESIGHTS} boresights")
            for i, b in enumerate(bores):
                if np.linalg.norm(b) == 0.0:
                    raise ValueError(f"{kind}_boresights_B[{i}] must be nonzero")
            if any(not (0.0 < a < np.pi) for a in angles):
                raise ValueError(f"{kind}: half angles must lie in (0, pi) rad, got {angles}")
            if d is not None:
                d = _unit3(d, f"{kind}_dir_N")
            elif bores:
                raise ValueError(f"{kind}: boresights given but {kind}_dir_N is None")
            set_(self, f"{kind}_dir_N", d)
            set_(self, f"{kind}_boresights_B", bores)
            set_(self, f"{kind}_half_angles_rad", angles)
        set_(self, "effort", bool(self.effort))
        set_(self, "lsq", bool(self.lsq))


@dataclass(frozen=True)
class BasiliskResult:
    """What Basilisk's planner computed for one :class:`BasiliskProblem`.

    Attributes
    ----------
    nodes : dict
        ``(i, j, k) -> (sigma (3,), free)`` for every key present in Basilisk's node map
        after planning, keys in ``[-(N-1), N-1]^3``. The start and goal keys hold the exact
        start and goal attitudes (Basilisk overwrites the nearest free nodes with them).
    path : ndarray, shape (k, 3)
        The waypoints of Basilisk's path, start ... last node, as stored in its path list
        (raw node ``sigma_BN``, not the shadow-switched copies the spline is fitted to).
    knots : ndarray, shape (m,), or None
        Knot vector ``U`` of the fitted spline (normalised parameter in [0, 1]).
    control_points : ndarray, shape (n + 1, 3), or None
        Control points ``(C1, C2, C3)`` of the fitted spline.
    path_cost : float
        ``module.pathCost``: C0 = int |I omega_dot + omega x I omega| dt by the trapezoid
        rule over the 100 spline samples; NaN when the spline could not be fitted (fewer
        than 3 waypoints, or 4 with least squares).
    wall_time_s : float
        Wall time of the module's ``Reset()`` alone (grid + search + spline + cost).
    reached_goal : bool
        Whether the last path node is the goal. Basilisk returns a partial path, silently,
        when its expansion cap (``4 N^2`` metric, 100 effort) is hit first.
    key_start, key_goal : tuple of int
        Basilisk's ``keyS`` and ``keyG``: the node keys replaced by start and goal.
    start_free, goal_free : bool or None
        Whether Basilisk found start and goal constraint-compliant (it only logs a warning
        when they are not, and plans anyway). ``start_free`` is None when start and goal
        replaced the same node (``key_start == key_goal``): the goal then overwrote the start,
        and the path is the goal alone.
    spline_waypoints : ndarray, shape (k, 3)
        The waypoints as fed to the spline (``Input.X1..X3``): after a boundary crossing they
        are shadow sets, so the curve is continuous in R^3.
    waypoint_times : ndarray, shape (k,)
        Their time tags ``Input.T`` in seconds.
    degree : int
        Spline degree ``Output.P`` (4).
    sample_t : ndarray, shape (100,)
        Times of Basilisk's spline samples (s), uniform in [0, T].
    sample_sigma, sample_sigma_dot, sample_sigma_ddot : ndarray, shape (100, 3)
        The spline and its first two time derivatives at ``sample_t``.
    """

    nodes: dict[tuple[int, int, int], tuple[FloatArray, bool]]
    path: FloatArray
    knots: FloatArray | None
    control_points: FloatArray | None
    path_cost: float
    wall_time_s: float
    reached_goal: bool
    key_start: tuple[int, int, int] = (0, 0, 0)
    key_goal: tuple[int, int, int] = (0, 0, 0)
    start_free: bool | None = None
    goal_free: bool | None = None
    spline_waypoints: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    waypoint_times: FloatArray = field(default_factory=lambda: np.zeros(0))
    degree: int = _DEGREE
    sample_t: FloatArray = field(default_factory=lambda: np.zeros(0))
    sample_sigma: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    sample_sigma_dot: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    sample_sigma_ddot: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))

    @property
    def node_count(self) -> int:
        """Number of nodes in Basilisk's map."""
        return len(self.nodes)

    @property
    def boundary_node_count(self) -> int:
        """Number of nodes with ``abs(|sigma| - 1) < 1e-5`` (Basilisk's boundary test)."""
        return sum(abs(float(np.linalg.norm(s)) - 1.0) < 1e-5 for s, _ in self.nodes.values())

    @property
    def free_node_count(self) -> int:
        """Number of constraint-compliant nodes."""
        return sum(free for _, free in self.nodes.values())

    @property
    def duration_s(self) -> float:
        """Maneuver time T (s), the last waypoint time tag."""
        return float(self.waypoint_times[-1]) if self.waypoint_times.size else 0.0


# --------------------------------------------------------------------------- the planner


def _build_module(problem: BasiliskProblem) -> tuple[Any, list[Any]]:
    """Create and configure a fresh module; return it with the messages it reads.

    The message objects must outlive ``Reset`` (the module holds pointers into them), so
    they are returned for the caller to keep.
    """
    cam, messaging = _import_cam()
    module = cam.ConstrainedAttitudeManeuver(problem.N)
    module.ModelTag = "attgymCAM"
    module.sigma_BN_goal = list(problem.sigma_BN_goal)
    module.omega_BN_B_goal = list(problem.omega_BN_B_goal)
    module.avgOmega = problem.omega_avg
    module.BSplineType = 1 if problem.lsq else 0
    module.costFcnType = 1 if problem.effort else 0
    # Uninitialised in the C++ constructor; ReadInputs only ever sets them to true.
    module.constraints.keepOut = False
    module.constraints.keepIn = False
    module.boresights.keepOutBoresightCount = 0
    module.boresights.keepInBoresightCount = 0
    for b, beta in zip(
        problem.keep_out_boresights_B, problem.keep_out_half_angles_rad, strict=True
    ):
        module.appendKeepOutDirection(list(b), beta)
    for b, beta in zip(problem.keep_in_boresights_B, problem.keep_in_half_angles_rad, strict=True):
        module.appendKeepInDirection(list(b), beta)

    keep: list[Any] = []
    sc = messaging.SCStatesMsgPayload()
    sc.r_BN_N = [0.0, 0.0, 0.0]
    sc.sigma_BN = list(problem.sigma_BN_start)
    sc.omega_BN_B = list(problem.omega_BN_B_start)
    sc_msg = messaging.SCStatesMsg().write(sc)
    module.scStateInMsg.subscribeTo(sc_msg)
    keep += [sc, sc_msg]

    vc = messaging.VehicleConfigMsgPayload()
    vc.ISCPntB_B = [v for row in problem.I_B for v in row]
    vc_msg = messaging.VehicleConfigMsg().write(vc)
    module.vehicleConfigInMsg.subscribeTo(vc_msg)
    keep += [vc, vc_msg]

    for direction, reader in (
        (problem.keep_out_dir_N, module.keepOutCelBodyInMsg),
        (problem.keep_in_dir_N, module.keepInCelBodyInMsg),
    ):
        # Basilisk raises on ``isWritten()`` of an unconnected reader, so a constraint that
        # is absent gets a connected message that is never written.
        body_msg = messaging.SpicePlanetStateMsg()
        if direction is not None:
            body = messaging.SpicePlanetStateMsgPayload()
            body.PositionVector = list(direction)
            body_msg.write(body)
            keep.append(body)
        reader.subscribeTo(body_msg)
        keep.append(body_msg)
    return module, keep


def _read_nodes(module: Any, N: int) -> dict[tuple[int, int, int], tuple[FloatArray, bool]]:
    nodes: dict[tuple[int, int, int], tuple[FloatArray, bool]] = {}
    r = range(-(N - 1), N)
    for i in r:
        for j in r:
            for k in r:
                key = [i, j, k]
                x = module.returnNodeCoord(key, 0)
                if x == _MISSING:
                    continue
                sigma = np.array(
                    [x, module.returnNodeCoord(key, 1), module.returnNodeCoord(key, 2)],
                    dtype=np.float64,
                )
                nodes[(i, j, k)] = (sigma, bool(module.returnNodeState(key)))
    return nodes


def _read_path(module: Any) -> FloatArray:
    count = int(module.path.N)
    path = np.empty((count, 3))
    for n in range(count):
        for c in range(3):
            path[n, c] = module.returnPathCoord(n, c)
    return path


def run_basilisk(problem: BasiliskProblem, *, quiet: bool = True) -> BasiliskResult:
    """Plan with Basilisk's ``constrainedAttitudeManeuver`` and read back its results.

    A fresh module is built for every call (Basilisk's ``Reset`` does not clear its node
    map or path). Only ``Reset(0)`` is timed.

    Parameters
    ----------
    problem : BasiliskProblem
        The planning problem.
    quiet : bool, optional
        Redirect file descriptor 1 to ``/dev/null`` during ``Reset`` (Basilisk's C++ code
        and logger print there). Default True.

    Returns
    -------
    BasiliskResult

    Raises
    ------
    ImportError
        If Basilisk is not installed.
    """
    module, keep = _build_module(problem)
    with _quiet_stdout(quiet):
        t0 = time.perf_counter()
        module.Reset(0)
        wall = time.perf_counter() - t0
    nodes = _read_nodes(module, problem.N)
    path = _read_path(module)
    key_start = tuple(int(v) for v in module.keyS)
    key_goal = tuple(int(v) for v in module.keyG)
    goal_sigma = nodes[key_goal][0] if key_goal in nodes else np.asarray(problem.sigma_BN_goal)
    reached = bool(path.shape[0] > 0 and np.array_equal(path[-1], goal_sigma))

    inp, out = module.Input, module.Output
    spline_waypoints = np.column_stack([_column(inp.X1), _column(inp.X2), _column(inp.X3)])
    knots = _column(out.U)
    control_points = np.column_stack([_column(out.C1), _column(out.C2), _column(out.C3)])
    result = BasiliskResult(
        nodes=nodes,
        path=path,
        knots=knots if knots.size else None,
        control_points=control_points if control_points.size else None,
        path_cost=float(module.pathCost),
        wall_time_s=wall,
        reached_goal=reached,
        key_start=(key_start[0], key_start[1], key_start[2]),
        key_goal=(key_goal[0], key_goal[1], key_goal[2]),
        start_free=(
            bool(nodes[key_start][1]) if key_start in nodes and key_start != key_goal else None
        ),
        goal_free=bool(nodes[key_goal][1]) if key_goal in nodes else None,
        spline_waypoints=spline_waypoints,
        waypoint_times=_column(inp.T),
        degree=int(out.P),
        sample_t=_column(out.T),
        sample_sigma=np.column_stack([_column(out.X1), _column(out.X2), _column(out.X3)]),
        sample_sigma_dot=np.column_stack([_column(out.XD1), _column(out.XD2), _column(out.XD3)]),
        sample_sigma_ddot=np.column_stack(
            [_column(out.XDD1), _column(out.XDD2), _column(out.XDD3)]
        ),
    )
    del keep  # the messages were needed until Reset and the read-back were done
    return result


# --------------------------------------------------------------------------- B-spline


def basilisk_spline(
    waypoints: ArrayLike,
    times: ArrayLike,
    sigma_dot_0: ArrayLike,
    sigma_dot_q: ArrayLike,
    lsq: bool = False,
    *,
    degree: int = _DEGREE,
    quiet: bool = True,
) -> tuple[FloatArray, FloatArray]:
    """Fit Basilisk's B-spline (``Basilisk.architecture.BSpline``) through waypoints.

    Calls ``interpolate(Input, 100, degree, Output)`` or, with ``lsq``,
    ``approximate(Input, 100, q + 1, degree, Output)`` (q + 2 control points), exactly as
    the planner module does, with the time tags and both end rates imposed.

    Parameters
    ----------
    waypoints : array_like, shape (q + 1, 3)
        Waypoints, already shadow-switched as they should be fitted.
    times : array_like, shape (q + 1,)
        Time tags in seconds, increasing, starting at 0.
    sigma_dot_0, sigma_dot_q : array_like, shape (3,)
        MRP rates d sigma / dt at the ends (1/s).
    lsq : bool, optional
        Least-squares approximation instead of interpolation.
    degree : int, optional
        Spline degree (the module uses 4). Interpolation needs ``degree <= q + 2``.
    quiet : bool, optional
        Silence fd 1 while the C++ code runs.

    Returns
    -------
    knots : ndarray, shape (m,)
        Knot vector in the normalised parameter u = t / T.
    control_points : ndarray, shape (n + 1, 3)
        Control points (q + 3 for interpolation, q + 2 for least squares).

    Raises
    ------
    ImportError
        If Basilisk is not installed.
    ValueError
        On malformed input.
    """
    bs = _import_bspline()
    X = np.asarray(waypoints, dtype=np.float64)
    T = np.asarray(times, dtype=np.float64).reshape(-1)
    if X.ndim != 2 or X.shape[1] != 3 or X.shape[0] < 2:
        raise ValueError(f"waypoints must have shape (q + 1, 3) with q >= 1, got {X.shape}")
    if T.shape != (X.shape[0],):
        raise ValueError(f"times must have shape ({X.shape[0]},), got {T.shape}")
    if not np.all(np.diff(T) > 0.0):
        raise ValueError("times must be strictly increasing")
    d0 = _vec3(sigma_dot_0, "sigma_dot_0")
    dq = _vec3(sigma_dot_q, "sigma_dot_q")
    inp = bs.InputDataSet(X[:, 0].tolist(), X[:, 1].tolist(), X[:, 2].tolist())
    inp.setT(T.tolist())
    inp.setXDot_0(list(d0))
    inp.setXDot_N(list(dq))
    out = bs.OutputDataSet()
    with _quiet_stdout(quiet):
        if lsq:
            bs.approximate(inp, _NUM_SAMPLES, int(X.shape[0]), int(degree), out)
        else:
            bs.interpolate(inp, _NUM_SAMPLES, int(degree), out)
    knots = _column(out.U)
    control_points = np.column_stack([_column(out.C1), _column(out.C2), _column(out.C3)])
    return knots, control_points


# --------------------------------------------------------------------------- scenarios


def unit_test_problem(N: int = 5, effort: bool = False) -> BasiliskProblem:
    """Build the scenario of Basilisk's own ``test_ConstrainedAttitudeManeuver.py``.

    Inertia ``diag(0.02, 0.1256, 0.1256) / 3`` kg m^2; rest to rest from
    ``sigma = (0, 0, -0.5)`` to ``(0, 0.5, 0)`` at ``avgOmega = 0.03`` rad/s; one body at
    ``(10, 0, 0)`` seen from the spacecraft at ``(1, 0, 0)``, i.e. ``d_N = (1, 0, 0)``, which
    is both the keep-out body (boresight ``b_x``, 20 deg) and the keep-in body (boresights
    ``b_y`` and ``b_z``, 70 deg each); interpolation. Basilisk's test runs ``N`` in
    {5, 6} and ``costFcnType`` in {0, 1}; its ``__main__`` uses N = 5 with effort A*.

    Parameters
    ----------
    N : int, optional
        Grid size (default 5).
    effort : bool, optional
        Effort A* (``costFcnType = 1``) instead of metric A* (default False).

    Returns
    -------
    BasiliskProblem
    """
    body_dir = np.array([10.0, 0.0, 0.0]) - np.array([1.0, 0.0, 0.0])
    body_dir = body_dir / np.linalg.norm(body_dir)
    keep_out_fov = np.deg2rad(20.0)
    keep_in_fov = np.deg2rad(70.0)
    return BasiliskProblem(
        N=N,
        I_B=((0.02 / 3, 0.0, 0.0), (0.0, 0.1256 / 3, 0.0), (0.0, 0.0, 0.1256 / 3)),
        sigma_BN_start=(0.0, 0.0, -0.5),
        omega_BN_B_start=(0.0, 0.0, 0.0),
        sigma_BN_goal=(0.0, 0.5, 0.0),
        omega_BN_B_goal=(0.0, 0.0, 0.0),
        omega_avg=0.03,
        keep_out_dir_N=tuple(body_dir),
        keep_out_boresights_B=((1.0, 0.0, 0.0),),
        keep_out_half_angles_rad=(keep_out_fov,),
        keep_in_dir_N=tuple(body_dir),
        keep_in_boresights_B=((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
        keep_in_half_angles_rad=(keep_in_fov, keep_in_fov),
        effort=effort,
        lsq=False,
    )


def constraints_from_problem(p: BasiliskProblem) -> tuple[KeepOut | KeepIn, ...]:
    """Attgym constraints equivalent to a Basilisk problem's boresights and bodies.

    One :class:`KeepOut` per keep-out boresight (each with its own half angle) and one
    :class:`KeepIn` holding all keep-in boresights (which must then share a half angle).
    """
    cons: list[KeepOut | KeepIn] = []
    if p.keep_out_dir_N is not None:
        cons += [
            KeepOut(b, p.keep_out_dir_N, float(np.rad2deg(a)))
            for b, a in zip(p.keep_out_boresights_B, p.keep_out_half_angles_rad, strict=True)
        ]
    if p.keep_in_dir_N is not None and p.keep_in_boresights_B:
        angles = set(p.keep_in_half_angles_rad)
        if len(angles) != 1:
            raise ValueError("attgym's KeepIn has one half angle for all its boresights")
        cons.append(KeepIn(p.keep_in_boresights_B, p.keep_in_dir_N, float(np.rad2deg(*angles))))
    return tuple(cons)


def scenario_from_problem(p: BasiliskProblem) -> Scenario:
    """The attgym :class:`Scenario` of a Basilisk problem (3 wheels; C0 does not see them)."""
    return Scenario(
        spacecraft=Spacecraft.three_wheel(I_B=p.I_B),
        constraints=constraints_from_problem(p),
        sigma_BN_start=p.sigma_BN_start,
        omega_BN_B_start=p.omega_BN_B_start,
        sigma_BN_goal=p.sigma_BN_goal,
        omega_BN_B_goal=p.omega_BN_B_goal,
        N=p.N,
        omega_avg=p.omega_avg,
        fit="lsq" if p.lsq else "interp",
    )

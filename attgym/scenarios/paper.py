"""The paper's numerical cases (a)-(d) (Calaon & Schaub, IAC-22, section 5 and Table 1).

What the paper fixes
    * Hub inertia ``I_B = diag(1700, 1700, 1800)`` kg m^2 and wheel inertias
      ``I_ws = I_wt = 0.16`` kg m^2 (eqs. 31-32).
    * Three wheels on the principal axes in cases (a) and (b); four wheels along
      ``+-b_x``, ``+-b_y`` tilted 30 deg towards ``+b_z`` in cases (c) and (d) (Fig. 4b;
      :meth:`attgym.Spacecraft.four_wheel`, wheel order ``+x, -x, +y, -y``).
    * Initial body rates and wheel speeds (Table 1, rad/s):

      ====  ==================  =========================
      case  omega_BN_B_start    Omega_start
      ====  ==================  =========================
      (a)   (0, 0, 0.03)        (0, 0, 0)
      (b)   (0, 0, 0.03)        (500, 0, 0)
      (c)   (0, 0, 0.03)        (100, -200, 0, 400)
      (d)   (0.03, 0, 0)        (500, -200, -300, 400)
      ====  ==================  =========================

    * A star tracker along ``b_x`` with a 20 deg half-angle field of view that must not
      see two bright, inertially fixed objects: two keep-out cones with the same
      boresight ``b_B = (1, 0, 0)``; ``N = 7``, ``omega_avg = 0.03`` rad/s, goal at rest.

What attgym chooses (the paper gives neither the attitudes nor the objects' directions)
    * Start: ``sigma_BN = (0, 0, 0)``, the body frame on the inertial frame, so the star
      tracker points along ``n_x``.
    * Goal: ``sigma_BN = (0, -0.22, 0.735)``, a rotation of about 150 deg about
      ``e = (0, -0.287, 0.958)``, close to ``b_z`` like the initial rate of cases
      (a)-(c); the star tracker ends near ``(-0.866, 0.479, 0.143)``.
    * Objects: ``d_1 = (0.309, 0.911, 0.273)`` and ``d_2 = (-0.182, 0.942, 0.283)``
      (normalised), on either side of the star tracker's track during the direct
      eigenaxis slew, at 40 % and 75 % of it and 12 deg off it on opposite sides. They
      are 28.5 deg apart, so their 20 deg cones overlap into one wall across the direct
      slew (which enters a cone by 16.6 deg): every path must bend around it.
    * With these choices every plan of the paper's set (metric A*, effort A* under C0, C1,
      C2(0) in all four cases) is compliant along the continuous curve (worst margin
      about 1.3 deg), and the paper's qualitative findings show: the C0 optimum is the
      same path in (a)-(c), C1 of the C1 optimum is below C1 of the C0 optimum in every
      case, and the C1 and C2 optima coincide in case (a).

The choices are fixed: changing them changes the ``paper`` suite, whose version must then
be bumped.
"""

from __future__ import annotations

from typing import Any

from attgym.model.constraints import KeepOut
from attgym.model.scenario import Scenario
from attgym.model.spacecraft import Spacecraft

__all__ = [
    "PAPER_BORESIGHT_B",
    "PAPER_HALF_ANGLE_DEG",
    "PAPER_OBJECTS_N",
    "PAPER_SIGMA_BN_GOAL",
    "PAPER_SIGMA_BN_START",
    "PAPER_TABLE1",
    "paper_case",
    "paper_constraints",
]

#: Star tracker boresight in B (paper section 3, Fig. 3).
PAPER_BORESIGHT_B = (1.0, 0.0, 0.0)
#: Star tracker field of view, half-angle, deg.
PAPER_HALF_ANGLE_DEG = 20.0
#: Inertial directions of the two bright objects (attgym's choice; normalised by KeepOut).
PAPER_OBJECTS_N = ((0.309, 0.911, 0.273), (-0.182, 0.942, 0.283))
#: Start and goal attitudes (attgym's choice).
PAPER_SIGMA_BN_START = (0.0, 0.0, 0.0)
PAPER_SIGMA_BN_GOAL = (0.0, -0.22, 0.735)

#: Table 1 of the paper: initial states and, for the C0-, C1- and C2-optimal paths of
#: effort A* (eta = 0), the three costs of each (C0, C1 in N m s, C2 in J). The paper's
#: start/goal attitudes and objects are unknown, so these numbers are a reference of
#: magnitude and pattern, not a target for attgym's cases.
PAPER_TABLE1: dict[str, dict[str, Any]] = {
    "a": {
        "omega_BN_B_start": (0.0, 0.0, 0.03),
        "Omega_start": (0.0, 0.0, 0.0),
        "C0-optimal": {"C0": 168.26, "C1": 210.51, "C2": 20297.77},
        "C1-optimal": {"C0": 233.43, "C1": 195.68, "C2": 18857.63},
        "C2-optimal": {"C0": 233.43, "C1": 195.68, "C2": 18857.63},
    },
    "b": {
        "omega_BN_B_start": (0.0, 0.0, 0.03),
        "Omega_start": (500.0, 0.0, 0.0),
        "C0-optimal": {"C0": 168.26, "C1": 387.88, "C2": 75831.74},
        "C1-optimal": {"C0": 239.39, "C1": 260.73, "C2": 51244.46},
        "C2-optimal": {"C0": 256.60, "C1": 333.95, "C2": 49957.61},
    },
    "c": {
        "omega_BN_B_start": (0.0, 0.0, 0.03),
        "Omega_start": (100.0, -200.0, 0.0, 400.0),
        "C0-optimal": {"C0": 168.26, "C1": 207.82, "C2": 27733.80},
        "C1-optimal": {"C0": 168.26, "C1": 194.27, "C2": 27116.57},
        "C2-optimal": {"C0": 233.43, "C1": 245.10, "C2": 27458.55},
    },
    "d": {
        "omega_BN_B_start": (0.03, 0.0, 0.0),
        "Omega_start": (500.0, -200.0, -300.0, 400.0),
        "C0-optimal": {"C0": 179.31, "C1": 692.16, "C2": 188392.80},
        "C1-optimal": {"C0": 274.19, "C1": 497.47, "C2": 132997.65},
        "C2-optimal": {"C0": 275.68, "C1": 503.94, "C2": 121433.82},
    },
}

_WHEELS = {"a": 3, "b": 3, "c": 4, "d": 4}


def paper_constraints() -> tuple[KeepOut, KeepOut]:
    """The star tracker's two keep-out cones (module docstring).

    Returns
    -------
    tuple of KeepOut
        Boresight :data:`PAPER_BORESIGHT_B`, directions :data:`PAPER_OBJECTS_N`,
        half-angle :data:`PAPER_HALF_ANGLE_DEG`.
    """
    d1, d2 = PAPER_OBJECTS_N
    return (
        KeepOut(PAPER_BORESIGHT_B, d1, PAPER_HALF_ANGLE_DEG),
        KeepOut(PAPER_BORESIGHT_B, d2, PAPER_HALF_ANGLE_DEG),
    )


def paper_case(case: str) -> Scenario:
    """The paper's case ``"a"``, ``"b"``, ``"c"`` or ``"d"`` (section 5, Table 1).

    Parameters
    ----------
    case : {"a", "b", "c", "d"}
        (a), (b): three wheels on the principal axes; (c), (d): four tilted wheels.
        Initial rates and wheel speeds from Table 1 (:data:`PAPER_TABLE1`).

    Returns
    -------
    Scenario
        Named ``"paper-<case>"``; ``N = 7``, ``omega_avg = 0.03`` rad/s, goal at rest,
        ``eta = 0``, the scenario defaults otherwise (interpolating fit, chord time law,
        100 samples, exact wheel speeds). Attitudes and constraints: module docstring.

    Raises
    ------
    ValueError
        If ``case`` is not one of ``"a"``..``"d"``.
    """
    if not isinstance(case, str) or case not in PAPER_TABLE1:
        raise ValueError(f"case={case!r} is not one of the paper's cases {sorted(PAPER_TABLE1)}")
    row = PAPER_TABLE1[case]
    spacecraft = Spacecraft.three_wheel() if _WHEELS[case] == 3 else Spacecraft.four_wheel()
    return Scenario(
        spacecraft=spacecraft,
        constraints=paper_constraints(),
        sigma_BN_start=PAPER_SIGMA_BN_START,
        omega_BN_B_start=row["omega_BN_B_start"],
        sigma_BN_goal=PAPER_SIGMA_BN_GOAL,
        omega_BN_B_goal=(0.0, 0.0, 0.0),
        Omega_start=row["Omega_start"],
        N=7,
        omega_avg=0.03,
        eta=0.0,
        name=f"paper-{case}",
    )

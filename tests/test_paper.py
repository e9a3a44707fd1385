"""The paper's cases (a)-(d) (section 5, Table 1): attgym's fixed choices."""

from __future__ import annotations

import numpy as np
import pytest

from attgym.model.constraints import KeepOut, is_compliant
from attgym.model.costs import evaluate_path
from attgym.model.mrp_grid import MRPGrid
from attgym.scenarios.paper import PAPER_TABLE1, paper_case

TABLE1_STATES = {
    "a": ((0, 0, 0.03), (0, 0, 0), 3),
    "b": ((0, 0, 0.03), (500, 0, 0), 3),
    "c": ((0, 0, 0.03), (100, -200, 0, 400), 4),
    "d": ((0.03, 0, 0), (500, -200, -300, 400), 4),
}


@pytest.mark.parametrize("case", ["a", "b", "c", "d"])
def test_paper_case_states_and_wheels(case: str) -> None:
    sc = paper_case(case)
    omega0, Omega0, M = TABLE1_STATES[case]
    assert sc.spacecraft.M == M
    assert sc.omega_BN_B_start == pytest.approx(omega0)
    assert sc.Omega_start == pytest.approx(Omega0)
    assert sc.omega_BN_B_goal == (0.0, 0.0, 0.0)
    assert (sc.N, sc.omega_avg, sc.eta) == (7, 0.03, 0.0)
    assert sc.name == f"paper-{case}"
    np.testing.assert_allclose(sc.spacecraft.I_B_array, np.diag([1700.0, 1700.0, 1800.0]))
    assert sc.spacecraft.I_ws == sc.spacecraft.I_wt == 0.16
    if M == 4:  # +x, -x, +y, -y tilted 30 deg towards +b_z
        Gs = sc.spacecraft.Gs_B_array
        np.testing.assert_allclose(Gs[2], [0.5, 0.5, 0.5, 0.5], atol=1e-15)
        np.testing.assert_allclose(Gs[0], [np.sqrt(3) / 2, -np.sqrt(3) / 2, 0.0, 0.0], atol=1e-15)
    else:
        np.testing.assert_array_equal(sc.spacecraft.Gs_B_array, np.eye(3))
    assert PAPER_TABLE1[case]["omega_BN_B_start"] == pytest.approx(omega0)
    assert PAPER_TABLE1[case]["Omega_start"] == pytest.approx(Omega0)


@pytest.mark.parametrize("case", ["a", "b", "c", "d"])
def test_paper_case_geometry(case: str) -> None:
    sc = paper_case(case)
    cons = sc.constraints
    assert len(cons) == 2
    for c in cons:
        assert isinstance(c, KeepOut)
        assert c.boresight_B == (1.0, 0.0, 0.0) and c.half_angle_deg == 20.0
    assert cons[0].direction_N != cons[1].direction_N
    ends = np.array([sc.sigma_start, sc.sigma_goal])
    assert np.all(is_compliant(cons, ends))
    # the cones are in the way: the direct slew enters one, the grid loses nodes
    direct = evaluate_path(sc, ends)
    assert direct.min_margin_deg < -5.0
    grid = MRPGrid(sc.N, cons)
    assert 0 < int(np.count_nonzero(~grid.free)) < len(grid) // 4
    assert paper_case(case) == sc  # fixed


def test_paper_table1_numbers() -> None:
    assert PAPER_TABLE1["a"]["C1-optimal"] == {"C0": 233.43, "C1": 195.68, "C2": 18857.63}
    assert PAPER_TABLE1["d"]["C2-optimal"]["C2"] == 121433.82
    for row in PAPER_TABLE1.values():
        assert set(row) == {
            "omega_BN_B_start",
            "Omega_start",
            "C0-optimal",
            "C1-optimal",
            "C2-optimal",
        }
        # the paper's own claim: the C1 optimum is cheaper in C1 than the C0 optimum
        assert row["C1-optimal"]["C1"] <= row["C0-optimal"]["C1"]


def test_unknown_case_is_an_error() -> None:
    with pytest.raises(ValueError, match="case='e'"):
        paper_case("e")

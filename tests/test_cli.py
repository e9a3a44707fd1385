"""The ``attgym`` command-line tool: plan, reproduce, scenario files, figures."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from attgym import cli, plotting
from attgym.scenarios.paper import paper_case

pytestmark = pytest.mark.filterwarnings("ignore::attgym.planning.ConstraintViolationWarning")

PNG = b"\x89PNG\r\n\x1a\n"

TOML = """
name = "toml-demo"
spacecraft = "four_wheel"
sigma_BN_start = [0.0, 0.0, 0.0]
sigma_BN_goal = [0.0, -0.22, 0.735]
omega_BN_B_start = [0.0, 0.0, 0.03]
Omega_start = [100.0, -200.0, 0.0, 400.0]
N = 5

[[constraints]]
type = "keep_out"
boresight_B = [1.0, 0.0, 0.0]
direction_N = [0.309, 0.911, 0.273]
half_angle_deg = 20.0
"""


def test_plan_json_writes_csv_json_png(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "case_a.json"
    f.write_text(json.dumps(paper_case("a").to_dict()))
    out = tmp_path / "out"
    assert cli.main(["plan", str(f), "--cost", "C1", "--out", str(out), "--csv-samples", "50"]) == 0
    printed = capsys.readouterr().out
    assert "effort A* (C1)" in printed and "C1 [N m s]" in printed
    stem = "case_a_effort-C1"
    with open(out / f"{stem}_trajectory.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    assert header[:4] == ["t [s]", "sigma1 [-]", "sigma2 [-]", "sigma3 [-]"]
    assert "Omega3 [rad/s]" in header and "u_s3 [N m]" in header and "W3 [W]" in header
    assert "Omega4 [rad/s]" not in header and len(header) == 10 + 3 * 3
    data = np.array(rows[1:], dtype=float)
    assert data.shape == (50, len(header)) and data[0, 0] == 0.0
    doc = json.loads((out / f"{stem}_plan.json").read_text())
    assert doc["method"] == "effort" and doc["cost"] == "C1"
    assert set(doc["costs"]) == {"C0", "C1", "C2"}
    assert doc["costs"]["C1"] == pytest.approx(
        float(printed.split("C1 [N m s]")[1].split()[0]), rel=1e-5
    )
    for kind in ("boresight", "wheels", "grid"):
        assert (out / f"{stem}_{kind}.png").read_bytes()[:8] == PNG
    assert not list(out.glob(".*tmp"))  # atomic writes leave no temporaries


@pytest.mark.parametrize(("method", "title"), [("beam", "beam"), ("best", "best-known")])
def test_plan_beam_and_best(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], method: str, title: str
) -> None:
    """``--method beam|best``: the search's files, no more costly than effort A*'s path."""
    from attgym.planning import plan

    f = tmp_path / "case_a.json"
    f.write_text(json.dumps(paper_case("a").to_dict()))
    out = tmp_path / method
    args = ["plan", str(f), "--method", method, "--cost", "C1", "--beam-width", "8", "--out",
            str(out), "--no-plots"]  # fmt: skip
    assert cli.main(args) == 0
    assert f"{title} search (C1)" in capsys.readouterr().out
    doc = json.loads((out / f"case_a_{method}-C1_plan.json").read_text())
    assert doc["method"] == method
    direct = plan(paper_case("a"), method=method, cost="C1", beam_width=8)
    assert doc["costs"]["C1"] == pytest.approx(direct.costs["C1"], rel=1e-12)
    if method == "best":
        effort = plan(paper_case("a"), method="effort", cost="C1")
        assert doc["costs"]["C1"] <= effort.costs["C1"] * (1 + 1e-12)


def test_plan_toml_metric_no_plots(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "demo.toml"
    f.write_text(TOML)
    out = tmp_path / "o"
    assert cli.main(["plan", str(f), "--out", str(out), "--no-plots"]) == 0
    assert "metric A*" in capsys.readouterr().out
    names = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert names == ["demo_metric_plan.json", "demo_metric_trajectory.csv"]
    manifest = json.loads((out / ".attgym-output.json").read_text())  # the run's own set
    assert sorted(manifest["files"]) == names
    doc = json.loads((out / "demo_metric_plan.json").read_text())
    assert doc["scenario"]["name"] == "toml-demo" and doc["scenario"]["N"] == 5
    header = (out / "demo_metric_trajectory.csv").read_text().splitlines()[0].split(",")
    assert "Omega4 [rad/s]" in header  # four wheels from the preset


@pytest.mark.parametrize(
    ("content", "suffix", "needle"),
    [
        ('{"N": 30}', ".json", "N (grid nodes per semi-axis) must be an integer in [2, 20]"),
        ('{"N": "seven"}', ".json", "field 'N': must be an integer"),
        ('{"omega_avg": "fast"}', ".json", "field 'omega_avg'"),
        ('{"sigma_BN_goal": [0.1, 0.2]}', ".json", "field 'sigma_BN_goal': must be a list of 3"),
        ('{"colour": 1}', ".json", "unknown field(s) ['colour']"),
        ('{"spacecraft": "five_wheel"}', ".json", "field 'spacecraft': unknown preset"),
        ('{"fit": "cubic"}', ".json", "field 'fit': must be one of"),
        (
            '{"constraints": [{"type": "keep_out", "boresight_B": [1, 0, 0], '
            '"direction_N": [1, 0, 0]}]}',
            ".json",
            "field 'constraints[0]'",
        ),
        (
            '{"constraints": [{"type": "keep_out", "boresight_B": [1, 0, 0], '
            '"direction_N": [1, 0, 0], "half_angle_deg": 20}]}',
            ".json",
            "field 'sigma_BN_start'",
        ),
        ("{N: 3", ".json", "invalid JSON"),
        ("N = = 3", ".toml", "invalid TOML"),
        ("N = 5\nOmega_start = [1.0, 2.0]\n", ".toml", "Omega_start must have one speed per wheel"),
        ("N: 5", ".yaml", "use a .json or .toml file"),
    ],
)
def test_bad_scenario_files_exit_2_naming_the_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str, suffix: str, needle: str
) -> None:
    f = tmp_path / f"bad{suffix}"
    f.write_text(content)
    assert cli.main(["plan", str(f), "--out", str(tmp_path / "o"), "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert needle in err, err
    assert "Traceback" not in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_missing_file_and_bad_options_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.main(["plan", str(tmp_path / "nope.json")]) == 2
    assert "does not exist" in capsys.readouterr().err
    f = tmp_path / "s.json"
    f.write_text("{}")
    assert cli.main(["plan", str(f), "--method", "metric", "--cost", "C1"]) == 2
    assert "--cost applies to --method effort" in capsys.readouterr().err
    assert cli.main(["plan", str(f), "--eta", "2"]) == 2
    assert cli.main(["plan", str(f), "--method", "astar"]) == 2  # argparse choice
    assert cli.main(["plan", str(f), "--method", "effort", "--beam-width", "8"]) == 2
    assert "--beam-width 8" in capsys.readouterr().err


def test_help_documents_the_schema(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["--help"]) == 0
    top = capsys.readouterr().out
    assert "plan" in top and "reproduce" in top
    assert cli.main(["plan", "--help"]) == 0
    text = capsys.readouterr().out
    for word in (
        "sigma_BN_start",
        "keep_out",
        "half_angle_deg",
        "three_wheel",
        "--cost",
        "examples",
    ):
        assert word in text


def test_commands_are_discovered_by_module() -> None:
    from attgym.commands import plan as plan_cmd
    from attgym.commands import reproduce as repro_cmd

    assert callable(plan_cmd.register) and callable(repro_cmd.register)
    sub = cli.build_parser()._subparsers
    assert sub is not None
    choices = sub._group_actions[0].choices
    assert choices is not None and list(choices)[:2] == ["plan", "reproduce"]


def test_reproduce_quick_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "repro"
    assert cli.main(["reproduce", "--quick", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "FAILS" not in printed and printed.count("**holds**") == 5
    doc = json.loads((out / "table1.json").read_text())
    assert doc["setting"]["quick"] is True and set(doc["cases"]) == {"a", "c"}
    assert all(c["holds"] for c in doc["claims"]), doc["claims"]
    for case in ("a", "c"):
        optima = doc["cases"][case]["optima"]
        assert set(optima) == {"C0-optimal", "C1-optimal", "C2-optimal"}
        # claim 1, checked here on the numbers themselves
        assert optima["C1-optimal"]["costs"]["C1"] <= optima["C0-optimal"]["costs"]["C1"]
        for o in optima.values():
            assert o["costs"]["C2"] >= 0 and o["expansions"] >= 1
    # claim 2 (3 wheels: same C2 path for every eta < 1)
    a = doc["cases"]["a"]
    keys = a["optima"]["C2-optimal"]["node_keys"]
    assert all(r["node_keys"] == keys for r in a["eta_runs"].values())
    md = (out / "table1.md").read_text()
    assert "| C1-optimal |" in md and "195.68" in md  # the paper's value beside ours
    figs = sorted(p.name for p in out.glob("*.png"))
    assert figs == [
        "fig1_grid_paths.png", "fig2_mrp_obstacles.png", "fig3_boresight_metric.png",
        "fig4a_wheels_3.png", "fig4b_wheels_4.png", "fig5_boresight_a.png", "fig5_boresight_c.png",
    ]  # fmt: skip
    assert all((out / n).read_bytes()[:8] == PNG for n in figs)


def test_boresight_sphere_renders_to_rgb() -> None:
    from attgym.planning import plan

    sc = paper_case("a")
    p = plan(sc)
    fig = plotting.plot_boresight_sphere({"metric": p}, sc.constraints, figsize=(2.0, 1.5), dpi=50)
    img = plotting.figure_to_rgb(fig)
    assert img.shape == (75, 100, 3) and img.dtype == np.uint8
    assert img.min() < 128 < img.max()  # something was drawn
    # the boresight starts along n_x (sigma_BN_start = 0) and ends at the goal's direction
    b = plotting.boresight_directions(
        p.trajectory.sigma(np.array([0.0, p.trajectory.T])), (1, 0, 0)
    )
    np.testing.assert_allclose(b[0], [1.0, 0.0, 0.0], atol=1e-12)

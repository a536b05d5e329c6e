"""The bridge-analyze command: subcommands, JSON keys, one-line errors with exit code 2."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bridge_bringup.analyze_cli import main


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    try:
        rc = main(list(argv))
    except SystemExit as exc:  # argparse errors
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


def test_flutter_json(capsys) -> None:
    rc, out, _ = _run(capsys, "flutter", "--bridge", "flexible", "--json")
    assert rc == 0
    d = json.loads(out)
    for key in ("flutter_speed_mps", "flutter_frequency_radps", "reduced_velocity", "within_data"):
        assert key in d
    assert d["flutter_speed_mps"] == pytest.approx(46.02, abs=0.05)
    assert d["within_data"] is True


def test_flutter_table_and_no_flutter_case(capsys) -> None:
    rc, out, _ = _run(capsys, "flutter", "--sensor", "acceleration", "--eps", "0.1", "--tau", "10")
    assert rc == 0 and "flutter speed" in out and "no flutter up to" in out
    rc, out, _ = _run(
        capsys, "flutter", "--sensor", "acceleration", "--eps", "0.1", "--tau", "10", "--json"
    )
    assert json.loads(out)["flutter_speed_mps"] is None


def test_response_json(capsys) -> None:
    rc, out, _ = _run(
        capsys,
        "response",
        "--sensor",
        "acceleration",
        "--eps",
        "0.1",
        "--tau",
        "10",
        "--wind",
        "45",
        "--json",
    )
    assert rc == 0
    d = json.loads(out)
    for key in ("sigma_z_m", "mean_power_w", "rms_power_w"):
        assert isinstance(d[key], float)
    assert d["sigma_z_m"] > 0 and d["mean_power_w"] > 0
    rc, out, _ = _run(capsys, "response", "--wind", "80", "--json")
    d = json.loads(out)
    assert d["stable"] is False and d["sigma_z_m"] is None  # NaN -> null, valid JSON


def test_sweep(capsys) -> None:
    rc, out, _ = _run(capsys, "sweep", "--wind", "20,40", "--json")
    assert rc == 0
    d = json.loads(out)
    assert [p["u_mps"] for p in d["points"]] == [20.0, 40.0]
    assert d["points"][1]["sigma_z_m"] > d["points"][0]["sigma_z_m"]
    rc, out, _ = _run(capsys, "sweep", "--wind", "10:30:10")
    assert rc == 0 and out.count("yes") == 3


@pytest.mark.parametrize(
    "argv",
    [
        ("flutter", "--eps", "abc"),
        ("flutter", "--sensor", "laser"),
        ("flutter", "--bridge", "no_such_bridge"),
        ("response", "--wind", "-3"),
        ("response", "--station", "1000"),
        ("sweep", "--wind", "30:10:5"),
        ("bogus",),
        (),
    ],
)
def test_user_errors_are_one_line_exit_2(capsys, argv) -> None:
    rc, out, err = _run(capsys, *argv)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bridge-analyze: error:")
    assert "Traceback" not in err


def test_invalid_user_preset(capsys, tmp_path: Path) -> None:
    p = tmp_path / "b.yaml"
    p.write_text("name: x\nparameters: {}\n")
    rc, _, err = _run(capsys, "flutter", "--bridge", str(p))
    assert rc == 2 and "missing key 'parameters.mass_per_length_kgpm'" in err


def test_figures_quick(capsys, tmp_path: Path) -> None:
    rc, out, err = _run(capsys, "figures", str(tmp_path / "figs"), "--quick", "--progress")
    assert rc == 0
    pngs = sorted(p.name for p in (tmp_path / "figs").glob("fig*.png"))
    assert pngs == [f"fig{n:02d}.png" for n in range(7, 27)]
    table = json.loads((tmp_path / "figs" / "comparison.json").read_text())
    row = next(r for r in table["rows"] if r["quantity"] == "uncontrolled flutter speed")
    assert row["thesis"] == 69.52 and abs(row["rel_diff"]) < 1e-3
    assert (tmp_path / "figs" / "comparison.md").read_text().startswith("| quantity")
    assert "[ 1/" in err  # progress shown


@pytest.mark.parametrize(
    "argv, needle",
    [
        (("sweep", "--wind", "0:80:1e-9"), "would make 8e+10 wind speeds; at most 10000"),
        (("response", "--wind", "1e9"), "wind speed must be in [0, 150] m/s"),
        (("sweep", "--wind", "10,1e9"), "wind speeds must be in [0, 150] m/s"),
        (("flutter", "--u-max", "1e9"), "must be in (0, 1000] m/s"),
    ],
)
def test_unbounded_grids_and_winds_are_refused_before_any_work(capsys, argv, needle) -> None:
    rc, out, err = _run(capsys, *argv)
    assert rc == 2 and out == ""
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err

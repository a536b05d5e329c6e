"""`bridge-sim`, the in-process simulator's command line: JSON output, sensor noise, and user
errors answered in one line with exit code 2."""

from __future__ import annotations

import json

import pytest

from bridge_bringup.sim_cli import main as sim_main


def test_cli_json(capsys, tmp_path):
    sched = tmp_path / "storm.csv"
    sched.write_text("time_s,speed_mps\n0,20\n30,40\n")
    rc = sim_main(
        [
            "--bridge",
            "flexible",
            "--wind-schedule",
            str(sched),
            "--duration",
            "40",
            "--seed",
            "3",
            "--rate",
            "100",
            "--json",
        ]
    )
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("sigma_z_m", "mean_power_w", "simulated_s", "steps", "wall_s", "diverged"):
        assert key in out
    assert out["steps"] == 4000 and out["simulated_s"] == pytest.approx(40.0)
    assert out["wind_end_mps"] == 40.0 and out["diverged"] is False
    rc = sim_main(
        [
            "--wind",
            "45",
            "--duration",
            "5",
            "--sensor",
            "velocity",
            "--eps",
            "0.5",
            "--tau",
            "8",
            "--json",
        ]
    )
    assert rc == 0 and json.loads(capsys.readouterr().out)["mean_power_w"] != 0.0


@pytest.mark.parametrize(
    "args,msg",
    [
        (["--bridge", "nosuch"], "nosuch"),
        (["--wind-schedule", "/nonexistent.csv"], "no such file"),
        (["--duration", "-1"], "positive"),
        (["--duration", "10", "--warmup", "20"], "warmup"),
        (["--wind", "10", "--wind-schedule", "x.csv"], "not allowed"),
        (["--sensor", "laser"], "invalid choice"),
    ],
)
def test_cli_user_errors_exit_2_with_one_line(capsys, args, msg):
    with pytest.raises(SystemExit) as ei:
        rc = sim_main(args)
        raise SystemExit(rc)
    assert ei.value.code == 2
    err = capsys.readouterr().err.strip()
    assert msg in err and "\n" not in err and "Traceback" not in err


def test_cli_sensor_noise(capsys):
    args = [
        "--bridge",
        "flexible",
        "--wind",
        "40",
        "--duration",
        "5",
        "--rate",
        "50",
        "--seed",
        "2",
        "--json",
    ]
    assert sim_main([*args, "--sensor-noise", "typical"]) == 0
    on = json.loads(capsys.readouterr().out)
    assert sim_main(args) == 0
    off = json.loads(capsys.readouterr().out)
    assert (on["sensor_noise"], off["sensor_noise"]) == ("typical", "off")
    assert on["sigma_z_m"] == off["sigma_z_m"]  # passive: the true response
    with pytest.raises(SystemExit) as exc:
        sim_main([*args, "--sensor-noise", "loud"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--sensor-noise" in err


@pytest.mark.parametrize(
    "args, needle",
    [
        (
            ["--duration", "1e12", "--rate", "1e9"],
            "--rate: plant: rate_hz=1000000000.0: expected a number in [1, 5000]",
        ),
        (
            ["--duration", "1e12"],
            "--duration: plant: duration_s=1000000000000.0: expected a number in [0, 1e+07]",
        ),
        (["--wind", "1e9"], "--wind: plant: wind_mps=1000000000.0: expected a number in [0, 150]"),
    ],
)
def test_runs_beyond_the_plant_ranges_are_refused_before_anything_is_allocated(
    capsys, args, needle
) -> None:
    assert sim_main(args) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and "\n" not in err and "Traceback" not in err


def test_cli_engines_with_the_controller_tendons(capsys):
    """The default (auto) and --engine block run the controlled block engine, --engine step
    the per-sample loop; they agree to rounding."""
    args = ["--bridge", "flexible", "--wind", "45", "--duration", "5", "--sensor", "acceleration"]
    runs = {}
    for engine in ("auto", "block", "step"):
        assert sim_main([*args, "--engine", engine, "--json"]) == 0
        runs[engine] = json.loads(capsys.readouterr().out)
    assert runs["auto"]["engine"] == runs["block"]["engine"] == "block"
    assert runs["step"]["engine"] == "step" and runs["step"]["block_samples"] == 0
    assert runs["block"]["block_samples"] > 0.9 * runs["block"]["steps"]
    for key in ("sigma_z_m", "mean_power_w"):
        assert runs["block"][key] == pytest.approx(runs["step"][key], rel=1e-9)

"""`bridge-analyze design` on the command line and the scenario it writes: infeasible and bad
inputs are answered in one line, the JSON and the scenario carry the chosen law, and the chosen
law, run through the written scenario's tendon parameters in the simulator, performs as
predicted."""

from __future__ import annotations

import json
import math

import pytest

from bridge_bringup import design_scenario as ds
from bridge_bringup.analyze_cli import main
from bridge_bringup.scenario import load_scenario
from bridge_controller.params import config_from_params, simulator_tendons
from bridge_plant import design as dz
from bridge_plant.bridge import load_bridge
from bridge_plant.response import estimator_spreads, power_sd_w
from bridge_plant.simulator import run_simulation

#: A small search: Bridge 2, an RMS-power limit so that the optimum is not on the grid's edge.
SMALL = dz.DesignGrid(n_eps=5, n_tau=6, eps_range=(0.05, 1.5), tau_range=(0.3, 20.0))
SMALL_C = dz.Constraints(max_rms_power_hp=60.0)


@pytest.fixture(scope="module")
def b2():
    return load_bridge("flexible")


@pytest.fixture(scope="module")
def small_result(b2):
    return dz.search(
        b2, SMALL_C, ("acceleration", "velocity"), SMALL, dz.UncertaintyBox(samples=2), robust=True
    )


def test_infeasible_answer_names_the_binding_constraint(capsys) -> None:
    rc, out, err = _run(
        capsys,
        "design",
        "--bridge",
        "flexible",
        "--sensors",
        "acceleration",
        "--n-eps",
        "3",
        "--n-tau",
        "3",
        "--min-reduction",
        "0.99",
    )
    assert rc == 1
    answer = [ln for ln in out.splitlines() if ln.startswith("answer: ")]
    assert len(answer) == 1 and "reduction is binding" in answer[0]


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    try:
        rc = main(list(argv))
    except SystemExit as exc:
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize(
    "argv",
    [
        ("--min-reduction", "1.5"),
        ("--wind", "-1"),
        ("--sensors", "none"),
        ("--max-power-hp", "0"),
        ("--peak-factor", "0.5"),
        ("--min-flutter-speed", "-5"),
        ("--eps-range", "2:1"),
        ("--n-eps", "2.5"),
        ("--jf-range", "0:0.1"),
        ("--max-sigma-dt-ratio", "2"),
        ("--wind", "60"),
        ("--bridge", "nosuch"),
    ],
)
def test_bad_constraint_values_refused_in_one_line(capsys, argv) -> None:
    rc, out, err = _run(
        capsys, "design", "--bridge", "flexible", "--n-eps", "2", "--n-tau", "2", *argv
    )
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith("bridge-analyze: error: ")
    assert "Traceback" not in err and out == ""


def test_design_json_and_scenario(capsys, tmp_path) -> None:
    path = tmp_path / "law.yaml"
    fig = tmp_path / "front.png"
    rc, out, _ = _run(
        capsys,
        "design",
        "--bridge",
        "flexible",
        "--n-eps",
        "4",
        "--n-tau",
        "4",
        "--sensors",
        "acceleration,velocity",
        "--json",
        "--write-scenario",
        str(path),
        "--figure",
        str(fig),
        "--box-samples",
        "1",
    )
    assert rc == 0
    d = json.loads(out)
    law = d["design"]
    for key in (
        "sensor",
        "eps",
        "tau",
        "sigma_z_m",
        "reduction",
        "flutter_speed_mps",
        "mean_power_w",
    ):
        assert key in law
    assert set(d["fronts"]) == {"acceleration", "velocity"}
    assert fig.stat().st_size > 10000
    sc = load_scenario(str(path))
    assert "supervisor" not in [n.name for n in sc.nodes]
    params = ds.scenario_tendon_parameters(path)
    assert (params["sensor"], params["eps"], params["tau"]) == (
        law["sensor"],
        law["eps"],
        law["tau"],
    )
    cfg = config_from_params(params)  # the tendon's own validation (ranges, eq 135)
    assert cfg.stroke_m == d["constraints"]["stroke_m"]
    plant = next(n for n in sc.nodes if n.name == "plant")
    assert plant.parameters["wind_mps"] == 45.0 and "wind_schedule" not in plant.parameters


# ---- from design to run ----
RATE = 200.0
RECORD_S = 1800.0


def test_chosen_law_runs_as_predicted_in_the_simulator(b2, small_result, tmp_path) -> None:
    """The chosen law, through the written scenario's tendon parameters, in the in-process
    simulator (one seed, the bridge_controller tendons at 200 Hz): sigma_Z and mean power
    within 4 standard deviations of the prediction's statistical error for a RECORD_S record
    (response.estimator_spreads; about 5 % for sigma_Z and 4 % for power here: the closed loop
    has slow real poles near -0.1 1/s, so sigma_Z converges slowly)."""
    c = SMALL_C.resolved()
    d = small_result.chosen
    path = ds.write_scenario(tmp_path / "law.yaml", ds.design_scenario("flexible", b2, d, c))
    params = ds.scenario_tendon_parameters(path)
    st = estimator_spreads(b2, c.wind_mps, d.sensor, d.eps, d.tau)
    assert st["sigma_z_m"] == pytest.approx(d.sigma_z_m, rel=0.05)  # Z1 vs max(Z1, Z2)
    warm = min(200.0, 10.0 / st["slowest_decay"])
    tendons = simulator_tendons(params)
    res, _ = run_simulation(
        b2,
        c.wind_mps,
        warm + RECORD_S,
        d.sensor,
        d.eps,
        d.tau,
        seed=18,
        rate_hz=RATE,
        warmup_s=warm,
        tendons=tendons,
    )
    assert not res.diverged
    assert sum(t.controller.stats.limited["slack"] for t in tendons) == 0
    rel_sd = st["rel_sd_sigma_1s"] / math.sqrt(res.window_s)
    err = res.sigma_z_left_m / st["sigma_z_m"] - 1.0
    assert abs(err) < 4 * rel_sd, f"sigma_Z {err:+.2%} (sd {rel_sd:.2%})"
    psd = power_sd_w(st, b2.dead_load_tension_n, res.window_s)
    assert abs(res.mean_power_w - d.mean_power_w) < 4 * psd, (
        f"power {res.mean_power_w:.1f} W vs {d.mean_power_w:.1f} W (sd {psd:.1f} W)"
    )

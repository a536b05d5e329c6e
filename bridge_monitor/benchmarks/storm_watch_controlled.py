"""The hour-long storm under control, in process: does the monitor see the open-loop flutter?

The scenario `storm_watch_controlled` in process: Bridge 2 in its storm (20 to 50 m/s over an
hour, storm_watch_wind.csv), the four tendons under its law (the main job's acceleration
feedback, eps 0.1, tau 10) with its probe dither from the start, at 100 Hz, with the typical
sensor noise. The law, the dither, the wind, the seed and the monitor's window and period are
read from the scenario file, so this measures what the scenario ships. The in-process simulator
feeds bridge_monitor's MonitorCore as the monitor node does. Prints, against the analysis
(uncontrolled flutter at 46.02 m/s):

- the control-lost predicted flutter speed when the window-mean wind reaches 90 % of it, and
  the first time a prediction is within 10 %;
- when the control-lost diagnostic first goes ERROR, against the time the window-mean wind
  passes 46.02 m/s;
- whether the controlled deck stayed stable (no divergence), and sigma_Z and power.

A measurement, not a test. Run (about 3-6 minutes):

    source ros_ws/activate
    python bridge_monitor/benchmarks/storm_watch_controlled.py [--seed 1] [--period 10]
        [--torsion-dither-scale 0.5] [--torsion-gain-scale 3] [--scenario FILE]

`--torsion-dither-scale K` multiplies the scenario's torsion dither amplitude in its resonance
band by K, and `--torsion-gain-scale K` that in its gain band: the trade between the
information on the torsion mode and the dither's cost in sigma_Z and power.

`--save FILE.npz` keeps the statuses and every window fit offered to the control-lost trend,
which `control_lost_alarm.py --replay` reads.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import blas_threads  # noqa: F401  (pins BLAS threads before numpy is imported)
import numpy as np

from bridge_bringup.scenario import load_scenario
from bridge_graph.contract import CABLES
from bridge_monitor.monitor_core import ERROR, MonitorConfig, MonitorCore
from bridge_monitor.sim_experiment import controlled_record
from bridge_plant import flutter
from bridge_plant.bridge import load_bridge
from bridge_plant.derived import mode_frequencies_hz
from bridge_plant.wind import WindSchedule


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scenario", default="storm_watch_controlled", help="name or YAML file")
    p.add_argument("--seed", type=int, default=None, help="the plant's seed (the scenario's)")
    p.add_argument("--duration", type=float, default=3700.0, help="simulated s")
    p.add_argument(
        "--period", type=float, default=None, help="identification period, s (the scenario's)"
    )
    p.add_argument("--blas-threads", type=int, default=1, help="BLAS threads (0: keep)")
    p.add_argument(
        "--torsion-dither-scale",
        type=float,
        default=1.0,
        help="times the default torsion dither amplitude in its resonance band (1)",
    )
    p.add_argument(
        "--torsion-gain-scale",
        type=float,
        default=1.0,
        help="times the default torsion dither amplitude in its gain band (1)",
    )
    p.add_argument(
        "--save",
        type=Path,
        default=None,
        help="write the statuses and the control-lost trend's points to this .npz",
    )
    args = p.parse_args()
    nodes = {n.name: n.parameters for n in load_scenario(args.scenario).nodes}
    plant, tendon, monitor = nodes["plant"], nodes["tendon_a_left"], nodes["monitor"]
    b = load_bridge(plant["preset"])
    u_f = flutter.flutter(b).flutter_speed_mps
    wind = WindSchedule.from_file(plant["wind_schedule"])
    seed = plant["seed"] if args.seed is None else args.seed
    period = monitor["identify_period_s"] if args.period is None else args.period
    t0 = time.perf_counter()
    dither = {k: v for k, v in tendon.items() if k.startswith("dither_")}
    dither["dither_torsion_rms_m"] *= args.torsion_dither_scale
    dither["dither_torsion_gain_rms_m"] *= args.torsion_gain_scale
    print(
        f"torsion dither {1e3 * dither['dither_torsion_rms_m']:.1f} mm RMS in its resonance "
        f"band, {1e3 * dither['dither_torsion_gain_rms_m']:.1f} mm in its gain band, "
        f"period {dither['dither_period_s']:g} s; seed {seed}"
    )
    law = (tendon["sensor"], tendon["eps"], tendon["tau"])
    rec = controlled_record(b, wind, args.duration, *law, seed, dither=dither)
    t_sim = time.perf_counter() - t0
    core = MonitorCore(
        MonitorConfig(
            expected_hz=mode_frequencies_hz(b),
            deck_rate_hz=100.0,
            window_s=monitor["window_s"],
            identify_period_s=period,
        )
    )
    for c in CABLES:
        core.set_law(c, rec.laws[c], rec.dither)
    rows = []
    next_status = 10.0
    for k, t in enumerate(rec.t_s):
        y, s = rec.anchorage_m[k], rec.rams_m[k]
        for j, c in enumerate(CABLES):
            core.add_anchorage(c, t, b.dead_load_tension_n, False, y[j])
        core.add_deck(t, y[0], y[1])  # a_left / a_right stand in for the midspan edges
        core.add_wind(t, rec.wind_mps[k])
        for j, c in enumerate(CABLES):
            core.add_command(c, t, 0.0, s[j], 1)
        if t >= next_status:
            next_status += 10.0
            st = core.status()
            lost = next(d for d in core.diagnostics() if d.name == "control-lost margin")
            rows.append(
                (
                    t,
                    st["mean_wind_mps"],
                    st["control_lost_flutter_speed_mps"],
                    st["control_lost_flutter_speed_std_mps"],
                    lost.level,
                    st["control_on_hurwitz_margin"],
                    st["control_on_flutter_speed_mps"],
                )
            )
    t_all = time.perf_counter() - t0
    a = np.array(rows, dtype=float)
    if args.save is not None:
        # rows: t, window-mean wind, U_f, std, level, control-on Hurwitz, control-on U_f;
        # history: every window fit offered to the trend (t_end, U, decay rate, std)
        pr = core.ol_predictor
        np.savez(args.save, rows=a, history=pr.history(), chain=pr.points())
    res = rec.result
    print(
        f"simulated {res.simulated_s:.0f} s in {t_sim:.0f} s, monitor {t_all - t_sim:.0f} s; "
        f"diverged: {res.diverged}; sigma_Z {res.sigma_z_m:.4f} m, "
        f"mean power {res.mean_power_hp:.2f} hp"
    )
    print(f"uncontrolled flutter speed (theory) {u_f:.2f} m/s")
    i90 = int(np.argmax(a[:, 1] >= 0.9 * u_f))
    print(
        f"window-mean wind reaches 90 % ({0.9 * u_f:.2f} m/s) at t = {a[i90, 0]:.0f} s: "
        f"control-lost prediction {a[i90, 2]:.2f} +- {a[i90, 3]:.2f} m/s "
        f"({100 * (a[i90, 2] / u_f - 1):+.1f} %)"
    )
    ok = np.abs(a[:, 2] / u_f - 1) <= 0.10
    if ok.any():
        print(
            f"first prediction within 10 %: t = {a[np.argmax(ok), 0]:.0f} s, "
            f"wind {a[np.argmax(ok), 1]:.2f} m/s"
        )
    after = a[i90:]
    fin = np.isfinite(after[:, 2])
    if fin.any():
        within = np.abs(after[fin, 2] / u_f - 1) <= 0.10
        print(
            f"from 90 % on: a prediction in {100 * fin.mean():.0f} % of the statuses, "
            f"{100 * within.mean():.0f} % of them within 10 %"
        )
    cross = a[np.argmax(a[:, 1] >= u_f), 0] if (a[:, 1] >= u_f).any() else None
    err = a[a[:, 4] == ERROR]
    first_err = err[0, 0] if err.size else None
    print(
        f"window-mean wind passes {u_f:.2f} m/s at t = {cross} s; first control-lost ERROR at "
        f"t = {first_err} s" + (f" ({first_err - cross:+.0f} s)" if cross and first_err else "")
    )
    on = a[np.isfinite(a[:, 5]), 5]
    if on.size:
        print(
            f"control-on Hurwitz margin: min {on.min():.3f}, final {on[-1]:.3f}; control-on "
            f"flutter speed (final) {a[-1, 6]:.1f} m/s"
        )


if __name__ == "__main__":
    main()

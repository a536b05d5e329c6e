"""`bridge-report BAG [-o DIR] [--json] [--window S] [--force]`: plots and a summary of a run.

    bridge-report run/bag                 # -> run/bag_report/ (a fresh folder if it exists)
    ros2 run bridge_monitor report BAG -o DIR

BAG is a rosbag2 bag (folder with metadata.yaml, MCAP or sqlite3 storage) of the graph's
topics (bridge_graph.contract), recorded from a graph run or written by `bridge-sim --bag`.
Written to DIR:

  *.png             the plots of report_plots (wind, deck, sigma_z, power, flutter,
                    margins_vs_wind, tendon_modes, latency); sigma_Z and power are computed over
                    --window s windows when the bag has no /bridge/monitor/status
  summary.json, summary.md
                    duration, samples per topic, wind range, max sigma_Z, peak and mean power
                    (W and hp), slack samples, final margins and prediction, divergence (the
                    plant's /diagnostics ERROR, or the per-sample topics ending early),
                    run events (every WARN/ERROR status with its times, lost tendons,
                    messages lost in transport, what the recorder missed), the plant's
                    sensor-to-ram latency (or one line saying the bag has none)

The output folder is never overwritten silently: an explicit -o DIR that holds files needs
--force; the default folder <BAG>_report gets a numbered sibling (<BAG>_report_2, ...) if it
exists. Reading shows progress on a terminal. A missing or corrupt bag, or a user mistake, is one
line on stderr and exit code 2.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bridge_graph import contract
from bridge_monitor import bag_cli
from bridge_monitor.report_data import (
    DEFAULT_WINDOW_S,
    ReportError,
    build_summary,
    json_safe,
    read_bag,
)
from bridge_monitor.report_plots import PNG_FILES, write_plots
from bridge_plant.plant_status import DIVERGED_PREFIX

PROG = "bridge-report"


def _f(x: Any, spec: str = ".4g") -> str:
    return "no data" if x is None else format(x, spec)


def _pm(x: Any, std: Any) -> str:
    """x +- its std (the std left out where it is not known)."""
    return _f(x) if x is None or std is None else f"{_f(x)} +- {_f(std, '.2g')}"


def summary_markdown(s: dict[str, Any]) -> str:
    """The summary as a short markdown page."""
    lines = [f"# Run report: {s['bag']}", ""]
    if s.get("namespace", "/") != "/":
        lines.append(f"- the graph's namespace: {s['namespace']} (its topics lie beneath it)")
    lines += [
        f"- duration: {_f(s['duration_s'], '.3f')} s (stamps {_f(s['start_s'], '.3f')} to "
        f"{_f(s['end_s'], '.3f')} s), deck rate {_f(s['deck_rate_hz'], '.5g')} Hz"
    ]
    w = s["wind"]
    if w:
        lines.append(
            f"- mean wind {w['mean_min_mps']:.2f} to {w['mean_max_mps']:.2f} m/s "
            f"(with u': {w['total_min_mps']:.2f} to {w['total_max_mps']:.2f} m/s)"
        )
    sz = s["sigma_z"]
    if sz:
        lines.append(
            f"- max sigma_Z {sz['max_m']:.5g} m at t = {sz['max_t_s']:.1f} s "
            f"(left {sz['max_left_m']:.5g}, right {sz['max_right_m']:.5g}; "
            f"{sz['source']})"
        )
    p = s["power"]
    if p:
        lines.append(
            f"- control power over the record: mean {p['total_mean_w']:.5g} W "
            f"({p['total_mean_hp']:.4g} hp), RMS {p['total_rms_w']:.5g} W, peak "
            f"{p['total_peak_w']:.5g} W ({p['total_peak_hp']:.4g} hp)"
        )
    else:
        lines.append("- control power: no data")
    sl = s["slack"]
    lines.append(f"- slack samples (|dT| >= T0): {sl['total']} {sl['samples']}")
    modes = s["tendon_modes"]
    if modes:
        lines.append(
            "- tendon modes (final): " + ", ".join(f"{c} {m['final']}" for c, m in modes.items())
        )
    fs = s["final_status"]
    if fs:
        pred = (
            f"{_f(fs['predicted_flutter_speed_mps'])} +- "
            f"{_f(fs['predicted_flutter_speed_std_mps'])} m/s"
            if fs["prediction_valid"]
            else "no valid prediction"
        )
        lines.append(
            f"- final monitor status (t = {fs['t_s']:.1f} s): ZW margin "
            f"{_pm(fs['zw_margin'], fs['zw_margin_std'])}, Hurwitz margin "
            f"{_pm(fs['hurwitz_margin'], fs['hurwitz_margin_std'])}, "
            f"predicted flutter speed {pred}; {fs['level']}: {fs['message']}"
        )
        for side, label in (("control_lost", "control lost"), ("control_on", "control on")):
            c = fs[side]
            speed = (
                f"{_f(c['flutter_speed_mps'])} +- {_f(c['flutter_speed_std_mps'])} m/s"
                if c["flutter_speed_mps"] is not None
                else f"n/a ({c['reason']})"
            )
            lines.append(
                f"- {label}: Hurwitz margin {_pm(c['hurwitz_margin'], c['hurwitz_margin_std'])}, "
                f"ZW margin {_pm(c['zw_margin'], c['zw_margin_std'])}, predicted flutter speed "
                f"{speed}"
            )
    else:
        lines.append(f"- monitor status: no data (no {contract.MONITOR_STATUS_TOPIC})")
    dv = s["divergence"]
    diverged = [e for e in dv["plant_errors"] if e["message"].startswith(DIVERGED_PREFIX)]
    faults = [e for e in dv["plant_errors"] if e not in diverged]
    if diverged:
        lines.append("- **DIVERGED**: " + "; ".join(e["message"] for e in diverged))
    if faults:
        lines.append(
            "- plant errors: " + "; ".join(f"{e['message']} (t = {e['t_s']:.3f} s)" for e in faults)
        )
    if dv["topics_ended_early"]:
        lines.append(
            "- topics ending early: "
            + ", ".join(
                f"{t} (last stamp {dv['topics_ended_at_s'][t]:.3f} s)"
                for t in dv["topics_ended_early"]
            )
        )
    if dv["deck_gaps"]:
        lines.append(f"- gaps in the deck samples: {dv['deck_gaps']}")
    if not (dv["diverged"] or faults or dv["topics_ended_early"] or dv["deck_gaps"]):
        lines.append("- no divergence, no early end")
    lines.append(_latency_markdown(s["command_age"]))
    lines += _events_markdown(s["events"])
    lines += ["", "| topic | messages |", "|---|---|"]
    lines += [f"| `{t}` | {n} |" for t, n in s["samples_per_topic"].items()]
    lines += ["", "Plots: " + ", ".join(f"[{n}]({n})" for n in PNG_FILES), ""]
    return "\n".join(lines)


def _latency_markdown(lat: dict[str, Any]) -> str:
    """One line: the plant's sensor-to-ram latency (command ages), or why there is none."""
    if not lat["available"]:
        return f"- {lat['reason']}"
    parts = []
    if "p50_ms" in lat:
        parts.append(
            f"p50 {lat['p50_ms']:.3g} ms, p99 {lat['p99_ms']:.3g} ms (last status, t = "
            f"{lat['last_t_s']:.1f} s; worst p99 {lat['p99_ms_max']:.3g} ms), max "
            f"{lat['max_ms']:.3g} ms"
        )
    if "histogram" in lat:
        parts.append(f"histogram of {lat['histogram']['total']} commands (latency.png)")
    return "- sensor-to-ram latency (the plant's command ages): " + "; ".join(parts)


def _events_markdown(ev: dict[str, Any]) -> list[str]:
    """The run's events: dead tendons, every WARN/ERROR status with its times, losses."""
    lines = ["", "## Run events", "", "t: the graph's clock (sim time in a simulated run).", ""]
    for lost in ev["tendons_lost"]:
        lines.append(f"- tendons lost (sim time): {lost}")
    for p in ev["problems"]:
        lines.append(
            f"- {p['level']} {p['name']}: from t = {p['first_s']:.3f} s to "
            f"{p['last_s']:.3f} s; last: {p['last_message']}"
        )
    if ev["lost_in_transport"]:
        lines.append(
            "- lost in transport (final counters): "
            + ", ".join(f"{k} {n}" for k, n in ev["lost_in_transport"].items())
        )
    if ev["recorder_missed"]:
        lines.append(
            "- the recorder missed: "
            + ", ".join(f"{n} on {t}" for t, n in sorted(ev["recorder_missed"].items()))
        )
    elif ev["recorder_counted"]:
        lines.append("- the recorder missed nothing (publication sequence numbers)")
    if len(lines) == 5:
        lines.append("- none: no warning, no error, nothing lost")
    return lines


def output_dir(bag: Path, out: str | None, force: bool) -> Path:
    """The folder to write (created). Never overwrites files silently (see module docstring)."""
    if out is not None:
        p = Path(out)
        if p.exists() and not p.is_dir():
            raise ReportError(f"output {p} exists and is not a folder")
        if p.is_dir() and any(p.iterdir()) and not force:
            raise ReportError(
                f"output folder {p} exists and is not empty (use --force to "
                "overwrite the report files in it, or another -o)"
            )
        p.mkdir(parents=True, exist_ok=True)
        return p
    base = bag.resolve().parent / f"{bag.resolve().name}_report"
    p, n = base, 1
    while p.exists() and not force:
        n += 1
        p = base.with_name(f"{base.name}_{n}")
    p.mkdir(parents=True, exist_ok=True)
    return p


def make_report(
    bag: str | Path,
    out: str | None = None,
    window_s: float = DEFAULT_WINDOW_S,
    force: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[dict[str, Any], Path, list[Path]]:
    """Read bag, write the plots and summaries; return (summary, folder, files written)."""
    if not (window_s > 0 and math.isfinite(window_s)):
        raise ReportError(f"--window must be a positive number of seconds, got {window_s}")
    bag = Path(bag)
    data = read_bag(bag, progress)
    folder = output_dir(bag, out, force)
    summary, series = build_summary(data, window_s)
    summary = json_safe(summary)
    files = write_plots(data, summary, series, folder)
    (folder / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (folder / "summary.md").write_text(summary_markdown(summary))
    files += [folder / "summary.json", folder / "summary.md"]
    return summary, folder, files


def _tty_progress(stream: Any = sys.stderr) -> Callable[[int, int], None] | None:
    if not (hasattr(stream, "isatty") and stream.isatty()):
        return None
    last = [0.0]

    def show(done: int, total: int) -> None:
        now = time.monotonic()
        if done < total and now - last[0] < 0.1:
            return
        last[0] = now
        frac = done / total if total else 1.0
        n = int(frac * 30)
        stream.write(f"\rreading bag [{'#' * n}{'.' * (30 - n)}] {done}/{total} messages")
        if done >= total:
            stream.write("\n")
        stream.flush()

    return show


def build_parser() -> bag_cli.ArgumentParser:
    """The bridge-report argument parser (usage errors: one line, exit 2)."""
    p = bag_cli.ArgumentParser(
        prog=PROG,
        description=("Plots (PNG) and a summary (JSON, markdown) of a recorded bridge run."),
    )
    p.add_argument("bag", help="rosbag2 bag folder")
    p.add_argument(
        "-o",
        "--output",
        default=None,
        metavar="DIR",
        help="output folder (default: <BAG>_report, numbered if it exists)",
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    p.add_argument(
        "--window",
        type=float,
        default=DEFAULT_WINDOW_S,
        metavar="S",
        help="window of sigma_Z and power computed from the raw topics when the bag "
        f"has no monitor status, s (default {DEFAULT_WINDOW_S:g})",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="write into an existing output folder, overwriting the report files",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of bridge-report / `ros2 run bridge_monitor report`."""
    args = build_parser().parse_args(argv)
    try:
        summary, folder, files = make_report(
            args.bag, args.output, args.window, args.force, _tty_progress()
        )
    except ReportError as exc:
        sys.stderr.write(f"{PROG}: error: {exc}\n")
        return 2
    except OSError as exc:
        sys.stderr.write(f"{PROG}: error: {exc}\n")
        return 2
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(summary_markdown(summary).split("\n| topic")[0].rstrip())
        print(f"report: {folder} ({len(files)} files)")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

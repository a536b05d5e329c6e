"""`bridge-identify`: offline identification over a recorded storm.

    bridge-identify BAG [--window 600] [--step 60] [--json] [--bridge flexible]

BAG is a rosbag2 folder (or .mcap file) with the graph's topics (bridge_graph.contract), or a
.npz file with the arrays of `Record` (t_s, z_left_m, z_right_m, wind_mps and optionally
tension_n, ram_velocity_mps of shape (n, 4)). For each window ending at t_end (every --step
seconds) it prints the mean wind, sigma_Z at midspan, the identified bending and torsion
frequencies and damping ratios with their uncertainties, the Zimmerman-Weissenburger and
normalized Hurwitz margins and the predicted flutter speed. The per-window work
(`analyze_record`) takes numpy arrays; `read_bag` is the thin part that turns a bag into them
(graph_arrays reads it).

The algorithms are those of the monitor node: the same causal decimator, SSI-COV identifier
and flutter predictor; the window statistics are computed in batch (equal to the node's
running statistics to 1e-9, tested).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bridge_graph import contract
from bridge_graph.contract import CABLES
from bridge_monitor.bag_types import BagError
from bridge_monitor.closed_loop_id import (
    ClosedLoopIdentifier,
    TendonLaw,
    law_fields,
    law_from_fields,
)
from bridge_monitor.control_margins import closed_loop_identified, control_view
from bridge_monitor.graph_arrays import TopicArrays, read_graph_bag
from bridge_monitor.identification import (
    Decimator,
    SSIConfig,
    decimation_factor,
    deck_channels,
    identify,
)
from bridge_monitor.monitor_core import CONTROLLING
from bridge_monitor.power import power_summary
from bridge_monitor.prediction import FlutterPredictor
from bridge_plant.bridge import load_bridge
from bridge_plant.derived import derive


class UserError(Exception):
    """A mistake of the user (bad file, bad option): reported in one line, exit code 2."""


@dataclass
class Record:
    """Time series of a storm (SI units, REP-103 signs).

    t_s: sample times (s), uniformly spaced; z_left_m, z_right_m: midspan edge deflections
    (m, up); wind_mps: wind speed at deck height (m/s); tension_n, ram_velocity_mps: per tendon
    (n, 4) in the order of `contract.CABLES`, or None when not recorded.
    """

    t_s: np.ndarray
    z_left_m: np.ndarray
    z_right_m: np.ndarray
    wind_mps: np.ndarray
    tension_n: np.ndarray | None = None
    ram_velocity_mps: np.ndarray | None = None
    #: closed-loop identification inputs: ram displacements and anchorage displacements (m),
    #: (n, 4) on the deck time base, the tendons' modes (n, 4), and each tendon's law
    rams_m: np.ndarray | None = None
    anchorage_m: np.ndarray | None = None
    tendon_modes: np.ndarray | None = None
    laws: dict[str, Any] = field(default_factory=dict)

    def validate(self) -> None:
        """Raise UserError on inconsistent shapes or too few samples."""
        n = self.t_s.size
        for name in ("z_left_m", "z_right_m", "wind_mps"):
            if getattr(self, name).shape != (n,):
                raise UserError(f"{name} has shape {getattr(self, name).shape}, expected ({n},)")
        for name in ("tension_n", "ram_velocity_mps"):
            v = getattr(self, name)
            if v is not None and v.shape != (n, len(CABLES)):
                raise UserError(f"{name} has shape {v.shape}, expected ({n}, {len(CABLES)})")
        if n < 100:
            raise UserError(f"record too short: {n} samples")
        if np.any(np.diff(self.t_s) <= 0):
            raise UserError("sample times are not increasing")


def expected_frequencies_hz(bridge_name: str) -> dict[str, float]:
    """Mode-1 bending and torsion frequencies (Hz) of a bridge preset (name or YAML path)."""
    return derive(load_bridge(bridge_name), bridge_name).expected_hz


def _finite_or_none(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def analyze_record(
    rec: Record,
    expected_hz: dict[str, float],
    window_s: float = 600.0,
    step_s: float = 60.0,
    target_fs_hz: float = 10.0,
    ssi: SSIConfig | None = None,
    predictor: FlutterPredictor | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Run the monitor's algorithms over a record, one result per window; JSON-ready dict.

    Windows are (t_end - window_s, t_end] for t_end = t_last, t_last - step_s, ... as long as
    the window lies within the record (reported oldest first). The flutter predictor takes a
    point from windows spaced by at least a window length (independent data), and each window
    reports the prediction available at its end.
    """
    rec.validate()
    if not window_s > 0 or not step_s > 0:
        raise UserError("--window and --step must be positive (s)")
    t = rec.t_s
    dt = float(np.median(np.diff(t)))
    fs = 1.0 / dt
    if t[-1] - t[0] + dt < window_s - 1e-9 * dt:
        raise UserError(f"record ({t[-1] - t[0]:.1f} s) shorter than the window ({window_s} s)")
    cfg = ssi or SSIConfig(expected_hz=dict(expected_hz))
    pred = predictor or FlutterPredictor(min_spacing_s=window_s)
    # cross-check: the same extrapolation of the Zimmerman-Weissenburger margin F
    pred_zw = FlutterPredictor(min_spacing_s=window_s, sigma_floor=1e-6)
    y = deck_channels(rec.z_left_m, rec.z_right_m)
    q = decimation_factor(fs, target_fs_hz)
    yd = Decimator(fs, q, y.shape[1]).process(y)
    td = t[::q][: yd.shape[0]]
    fs_d = fs / q

    closed = _ClosedLoopWindows(rec, expected_hz, fs, window_s)
    windows = []
    # window ends step back from the last sample; the first window starts at the record's start
    # (the first sample stands for the interval (t_0 - dt, t_0])
    n_win = int(np.floor((t[-1] - (t[0] - dt) - window_s) / step_s + 1e-9)) + 1
    t_ends = t[-1] - step_s * np.arange(n_win)[::-1]
    for k, t_end in enumerate(t_ends):
        lo, hi = np.searchsorted(t, [t_end - window_s, t_end], side="right")
        sz = np.std(np.column_stack([rec.z_left_m[lo:hi], rec.z_right_m[lo:hi]]), axis=0)
        u_mean = float(np.mean(rec.wind_mps[lo:hi]))
        dlo, dhi = np.searchsorted(td, [t_end - window_s, t_end], side="right")
        entry: dict[str, Any] = {
            "t_end_s": float(t_end),
            "mean_wind_mps": u_mean,
            "sigma_z_m": float(sz.max()),
            "sigma_z_left_m": float(sz[0]),
            "sigma_z_right_m": float(sz[1]),
        }
        try:
            res = identify(yd[dlo:dhi], fs_d, cfg)
        except ValueError:
            res = None
        if res is not None:
            entry["modes"] = [
                res.modes[kd].as_dict() for kd in ("bending", "torsion") if kd in res.modes
            ]
            entry["zw_margin"] = _finite_or_none(res.zw_margin)
            entry["zw_margin_std"] = _finite_or_none(res.zw_margin_std)
            entry["hurwitz_margin"] = _finite_or_none(res.hurwitz_margin)
            entry["hurwitz_margin_std"] = _finite_or_none(res.hurwitz_margin_std)
            entry["polynomial"] = None if res.polynomial is None else res.polynomial.tolist()
            if res.torsion_decay_rate is not None and res.torsion_decay_rate_std is not None:
                pred.add(float(t_end), u_mean, res.torsion_decay_rate, res.torsion_decay_rate_std)
            if res.zw_margin is not None and res.zw_margin_std is not None:
                pred_zw.add(float(t_end), u_mean, res.zw_margin, res.zw_margin_std)
        else:
            entry.update(modes=[], zw_margin=None, zw_margin_std=None, hurwitz_margin=None)
            entry.update(hurwitz_margin_std=None, polynomial=None)
        for m in entry["modes"]:
            for key, v in m.items():
                if isinstance(v, float) and not math.isfinite(v):
                    m[key] = None
        p = pred.predict()
        entry["predicted_flutter_speed_mps"] = p.speed_mps
        entry["predicted_flutter_speed_std_mps"] = p.speed_std_mps
        entry["prediction_reason"] = p.reason
        pz = pred_zw.predict()
        entry["zw_predicted_flutter_speed_mps"] = pz.speed_mps
        entry["zw_predicted_flutter_speed_std_mps"] = pz.speed_std_mps
        if rec.tension_n is not None and rec.ram_velocity_mps is not None:
            ps = power_summary(rec.tension_n[lo:hi], rec.ram_velocity_mps[lo:hi])
            entry["total_mean_power_w"] = ps.total_mean_w
            entry["total_mean_power_hp"] = ps.total_mean_hp
            entry["total_rms_power_w"] = ps.total_rms_w
            entry["total_peak_power_w"] = ps.total_peak_w
        if closed.enabled:
            entry.update(closed.window(lo, hi, float(t_end), u_mean))
        windows.append(entry)
        if progress:
            print(f"\rwindow {k + 1}/{t_ends.size}", end="", file=sys.stderr, flush=True)
    if progress:
        print(file=sys.stderr)
    return {
        "window_s": float(window_s),
        "step_s": float(step_s),
        "sample_rate_hz": fs,
        "decimated_rate_hz": fs_d,
        "expected_hz": dict(expected_hz),
        "windows": windows,
    }


class _ClosedLoopWindows:
    """The control-lost (open_loop) and control-on (closed_loop) results of each window, from
    the rams and anchorages when the bag holds tendon commands with a dither and the laws."""

    def __init__(
        self, rec: Record, expected_hz: dict[str, float], fs_hz: float, window_s: float
    ) -> None:
        self.rec = rec
        self.expected_hz = dict(expected_hz)
        self.fs_hz = fs_hz
        self.window_s = window_s
        specs = [d for _, d in rec.laws.values() if d is not None]
        self.spec = specs[0] if specs else None
        self.enabled = (
            rec.rams_m is not None and rec.anchorage_m is not None and self.spec is not None
        )
        self.predictor = FlutterPredictor(min_spacing_s=window_s)

    def window(self, lo: int, hi: int, t_end: float, u_mean: float) -> dict[str, Any]:
        """{"open_loop": {...}, "closed_loop": {...}} of the samples lo:hi."""
        rec = self.rec
        assert rec.rams_m is not None and rec.anchorage_m is not None
        ident = ClosedLoopIdentifier(CABLES, self.fs_hz, self.window_s, self.expected_hz)
        ident.set_dither(self.spec)
        ident.add_many(rec.t_s[lo:hi], rec.rams_m[lo:hi], rec.anchorage_m[lo:hi])
        res = ident.update()
        modes_now = rec.tendon_modes[hi - 1] if rec.tendon_modes is not None else None
        laws = {
            c: TendonLaw(
                law.sensor,
                law.r1_per_s,
                law.r0,
                modes_now is None or int(modes_now[j]) in CONTROLLING,
            )
            for j, c in enumerate(CABLES)
            if c in rec.laws
            for law in [rec.laws[c][0]]
        }
        any_active = any(law.active for law in laws.values())
        view, gains = closed_loop_identified(res, self.predictor, t_end, u_mean)
        v = control_view(
            view,
            gains,
            laws,
            CABLES,
            self.predictor.predict(),
            u_mean,
            self.predictor.max_extrapolation,
            any_active,
        ).fields()
        open_modes = [
            {
                "name": n,
                "frequency_hz": f,
                "damping_ratio": z,
                "frequency_std_hz": fs,
                "damping_ratio_std": zs,
            }
            for n, f, z, fs, zs in zip(
                v["open_loop_mode_names"],
                v["open_loop_mode_frequency_hz"],
                v["open_loop_mode_damping_ratio"],
                v["open_loop_mode_frequency_std_hz"],
                v["open_loop_mode_damping_ratio_std"],
                strict=True,
            )
        ]
        closed_modes = [
            {"frequency_hz": f, "damping_ratio": z}
            for f, z in zip(
                v["closed_loop_mode_frequency_hz"], v["closed_loop_mode_damping_ratio"], strict=True
            )
        ]

        def side(key: str, modes: list[Any]) -> dict[str, Any]:
            valid = v[f"control_{key}_prediction_valid"]
            return {
                "modes": modes,
                "zw_margin": _finite_or_none(v[f"control_{key}_zw_margin"]),
                "zw_margin_std": _finite_or_none(v[f"control_{key}_zw_margin_std"]),
                "hurwitz_margin": _finite_or_none(v[f"control_{key}_hurwitz_margin"]),
                "hurwitz_margin_std": _finite_or_none(v[f"control_{key}_hurwitz_margin_std"]),
                "predicted_flutter_speed_mps": _finite_or_none(
                    v[f"control_{key}_flutter_speed_mps"]
                )
                if valid
                else None,
                "predicted_flutter_speed_std_mps": _finite_or_none(
                    v[f"control_{key}_flutter_speed_std_mps"]
                )
                if valid
                else None,
                "reason": v[f"control_{key}_reason"],
            }

        return {"open_loop": side("lost", open_modes), "closed_loop": side("on", closed_modes)}


# ----------------------------------------------------------------------------------------------
# input files
# ----------------------------------------------------------------------------------------------
def read_npz(path: Path) -> Record:
    """Record from a .npz file with arrays named as the fields of `Record`."""
    try:
        with np.load(path) as d:

            def optional(k: str) -> np.ndarray | None:
                return np.asarray(d[k], dtype=float) if k in d else None

            def get(k: str) -> np.ndarray:
                a = optional(k)
                if a is None:
                    raise UserError(f"{path}: missing array {k!r}")
                return a

            return Record(
                t_s=get("t_s"),
                z_left_m=get("z_left_m"),
                z_right_m=get("z_right_m"),
                wind_mps=get("wind_mps"),
                tension_n=optional("tension_n"),
                ram_velocity_mps=optional("ram_velocity_mps"),
            )
    except (OSError, ValueError) as exc:
        raise UserError(f"{path}: cannot read ({exc})") from None


def read_bag(path: Path) -> Record:
    """Record from a rosbag2 bag of the graph's topics (bridge_graph.contract), read with
    graph_arrays.

    Deck samples define the time base; wind, stay tensions (AnchorageState) and ram velocities
    (TendonCommand, stamped with the sample they answer) are interpolated onto it.
    """
    try:
        graph = read_graph_bag(path)
    except BagError as exc:
        raise UserError(f"{path}: cannot read bag ({type(exc).__name__}: {exc})") from None
    deck, wind = graph.topic(contract.DECK_TOPIC), graph.topic(contract.WIND_TOPIC)
    if len(deck) < 100:
        raise UserError(f"{path}: fewer than 100 {contract.DECK_TOPIC} messages")
    if not len(wind):
        raise UserError(f"{path}: no {contract.WIND_TOPIC} messages")
    anch = {c: graph.topic(contract.anchorage_topic(c)) for c in CABLES}
    cmd = {c: graph.topic(contract.command_topic(c)) for c in CABLES}
    d = _sorted_rows(deck.t_s, deck.col("z_left_m"), deck.col("z_right_m"))
    t = d[:, 0]

    def on_t(topic: TopicArrays, values: np.ndarray) -> np.ndarray:
        a = _sorted_rows(topic.t_s, values)
        result: np.ndarray = np.interp(t, a[:, 0], a[:, 1])
        return result

    w = on_t(wind, wind.col("mean_speed_mps") + wind.col("u_fluctuation_mps"))
    tension = velocity = rams = anchorage = modes = None
    if all(len(anch[c]) and len(cmd[c]) for c in CABLES):
        tension = np.column_stack([on_t(anch[c], anch[c].col("stay_tension_n")) for c in CABLES])
        velocity = np.column_stack([on_t(cmd[c], cmd[c].col("ram_velocity_mps")) for c in CABLES])
        # the closed-loop path needs the samples themselves at the deck stamps (no interpolation)
        ram_s = {
            c: _sorted_rows(cmd[c].t_s, cmd[c].col("ram_displacement_m"), cmd[c].col("mode"))
            for c in CABLES
        }
        anch_s = {c: _sorted_rows(anch[c].t_s, anch[c].col("displacement_m")) for c in CABLES}
        rams = np.column_stack([_at_stamps(t, ram_s[c], 1) for c in CABLES])
        modes = np.column_stack([_at_stamps(t, ram_s[c], 2) for c in CABLES])
        anchorage = np.column_stack([_at_stamps(t, anch_s[c], 1) for c in CABLES])
        if not (np.all(np.isfinite(rams)) and np.all(np.isfinite(anchorage))):
            rams = anchorage = modes = None
    # each tendon's last law, in the order the bag first has them (the windows take the first
    # law's dither)
    law_msgs = {c: graph.topic(contract.law_topic(c)) for c in CABLES}
    laws = {
        c: law_from_fields(law_fields(law_msgs[c].messages[-1]))
        for c in sorted(
            (c for c in CABLES if len(law_msgs[c])), key=lambda c: law_msgs[c].log_ns[0]
        )
    }
    return Record(t, d[:, 1], d[:, 2], w, tension, velocity, rams, anchorage, modes, laws)


def _sorted_rows(*columns: np.ndarray) -> np.ndarray:
    """The columns side by side (n, k), rows in ascending order (first column first)."""
    a = np.column_stack(columns)
    return a[np.lexsort(a.T[::-1])]


def _at_stamps(t: np.ndarray, a: np.ndarray, col: int) -> np.ndarray:
    """Column col of the rows of a (sorted, stamps in s in column 0) whose stamps equal t (NaN
    where a stamp has none)."""
    idx = np.searchsorted(a[:, 0], t)
    idx = np.clip(idx, 0, a.shape[0] - 1)
    out: np.ndarray = a[idx, col]
    out[np.abs(a[idx, 0] - t) > 1e-6] = np.nan
    return out


def read_input(path_str: str) -> Record:
    """Record from a .npz file or a rosbag2 bag (folder or .mcap)."""
    path = Path(path_str)
    if not path.exists():
        raise UserError(f"{path}: no such file or directory")
    if path.suffix == ".npz":
        return read_npz(path)
    return read_bag(path)


# ----------------------------------------------------------------------------------------------
# command line
# ----------------------------------------------------------------------------------------------
def _fmt(x: float | None, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def format_table(result: dict[str, Any]) -> str:
    """Human-readable table, one line per window."""
    lines = [
        "  t_end_s  wind_m/s  sigmaZ_m   f_b_Hz   zeta_b (std)      f_t_Hz   zeta_t (std)"
        "        ZW_margin  Hurwitz  U_flutter_m/s"
    ]
    for w in result["windows"]:
        modes = {m["kind"]: m for m in w["modes"]}
        cols = [f"{w['t_end_s']:9.1f}", f"{w['mean_wind_mps']:9.2f}", f"{w['sigma_z_m']:9.4f}"]
        for kd in ("bending", "torsion"):
            m = modes.get(kd)
            if m is None:
                cols.append(f"{'-':>8} {'-':>17}")
            else:
                cols.append(
                    f"{_fmt(m['frequency_hz'], '8.4f')} {_fmt(m['damping_ratio'], '7.4f')} "
                    f"({_fmt(m['damping_ratio_std'], '.4f')})"
                )
        cols.append(f"{_fmt(w['zw_margin'], '13.4g')}")
        cols.append(f"{_fmt(w['hurwitz_margin'], '8.4f')}")
        if w["predicted_flutter_speed_mps"] is None:
            cols.append(f"none ({w['prediction_reason']})")
        else:
            u_f = w["predicted_flutter_speed_mps"]
            cols.append(f"{u_f:.2f} +- {w['predicted_flutter_speed_std_mps']:.2f}")
        lines.append(" ".join(cols))
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    """Argument parser of bridge-identify."""
    p = argparse.ArgumentParser(
        prog="bridge-identify",
        description="Identify bending/torsion modes, flutter margins and the predicted flutter "
        "speed over sliding windows of a recorded storm (rosbag2 bag or .npz arrays).",
    )
    p.add_argument("bag", help="rosbag2 folder, .mcap file, or .npz file of arrays")
    p.add_argument("--window", type=float, default=600.0, help="window length, s (default 600)")
    p.add_argument("--step", type=float, default=60.0, help="window step, s (default 60)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument(
        "--bridge",
        default="flexible",
        help="bridge preset (sitka, flexible or a YAML path) giving the expected frequencies",
    )
    p.add_argument(
        "--rate", type=float, default=10.0, help="decimated sample rate, Hz (default 10)"
    )
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code (2 for user errors)."""
    args = build_parser().parse_args(argv)
    try:
        if not args.window > 0 or not args.step > 0 or not args.rate > 0:
            raise UserError("--window, --step and --rate must be positive")
        try:
            expected = expected_frequencies_hz(args.bridge)
        except (ValueError, OSError) as exc:
            raise UserError(f"--bridge {args.bridge}: {exc}") from None
        rec = read_input(args.bag)
        result = analyze_record(
            rec,
            expected,
            window_s=args.window,
            step_s=args.step,
            target_fs_hz=args.rate,
            progress=sys.stderr.isatty() and not os.environ.get("BRIDGE_NO_PROGRESS"),
        )
    except UserError as exc:
        print(f"bridge-identify: error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(result, indent=1, allow_nan=False))
    else:
        print(format_table(result))
    return 0


def cli() -> None:
    """console_scripts wrapper."""
    sys.exit(main())


if __name__ == "__main__":  # pragma: no cover
    cli()

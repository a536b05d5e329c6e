"""`bridge-sim` (also `ros2 run bridge_bringup sim`): batch runs of the plant, no ROS.

Examples:
  bridge-sim --bridge sitka --wind 45 --duration 600 --json
  bridge-sim --bridge flexible --wind-schedule storm.csv --sensor acceleration --eps 0.1 --tau 10
  bridge-sim --bridge flexible --wind 40 --duration 60 --sensor acceleration --bag run1
    (--bag writes the run as a rosbag2 MCAP bag of the lockstep graph's topics: sim_bag)

User mistakes give one line on stderr and exit code 2.
"""

from __future__ import annotations

import os

# One BLAS thread, set before numpy loads: with --bag the monitor's identification runs here,
# its matrices are small, and threads only contend (bridge_monitor/README.md; measured: a
# 1200 s --bag run at 200 Hz took 60 s with one thread and was unfinished after 358 s with
# the default two on a loaded 2-core machine). An OPENBLAS_NUM_THREADS already set wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import signal  # noqa: E402
import sys  # noqa: E402
import threading  # noqa: E402
from collections.abc import Callable  # noqa: E402
from types import FrameType  # noqa: E402
from typing import Any, NoReturn  # noqa: E402

from bridge_graph.schema import SchemaError  # noqa: E402
from bridge_monitor.offload import PREFETCH_WORKERS  # noqa: E402
from bridge_plant.bridge import PresetError, load_bridge  # noqa: E402
from bridge_plant.schema import PLANT  # noqa: E402
from bridge_plant.sensors import PRESETS, SensorNoiseConfig  # noqa: E402
from bridge_plant.simulator import run_simulation, tty_progress  # noqa: E402
from bridge_plant.wind import WindSchedule, WindScheduleError  # noqa: E402


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def _checked(convert: Callable[[str], Any], ok: Callable[[Any], bool], need: str) -> Any:
    """An argparse type: `convert` the text (float or int), then check it with `ok`; a one-line
    error saying what is needed otherwise."""
    what = "whole number" if convert is int else "number"

    def parse(text: str) -> Any:
        try:
            v = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a {what}: {text!r}") from None
        if not ok(v):
            raise argparse.ArgumentTypeError(f"must be {need}, got {text}")
        return v

    return parse


_positive = _checked(float, lambda v: v > 0 and math.isfinite(v), "a positive number")
_nonneg = _checked(float, lambda v: v >= 0 and math.isfinite(v), "a number >= 0")
_nonneg_int = _checked(int, lambda v: v >= 0, "a whole number >= 0")
_finite = _checked(float, math.isfinite, "finite")


def _stop(signum: int, frame: FrameType | None) -> NoReturn:
    raise KeyboardInterrupt


def build_parser() -> argparse.ArgumentParser:
    """The bridge-sim argument parser."""
    p = _Parser(
        prog="bridge-sim",
        description="Simulate the cable-stayed bridge in buffeting wind (time domain, no ROS).",
    )
    p.add_argument(
        "--bridge",
        default="sitka",
        help="preset name (sitka = thesis Bridge 1, flexible = Bridge 2) or YAML path",
    )
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--wind",
        type=_nonneg,
        default=None,
        help="constant mean wind at deck height, m/s (default 45)",
    )
    g.add_argument(
        "--wind-schedule",
        metavar="FILE",
        default=None,
        help="CSV or YAML of (time_s, speed_mps), linearly interpolated",
    )
    p.add_argument(
        "--sensor",
        default="none",
        choices=("none", "displacement", "velocity", "acceleration"),
        help="tendon feedback sensor (none = passive stays)",
    )
    p.add_argument(
        "--tendon",
        choices=("controller", "ideal"),
        default="controller",
        help="controller = bridge_controller's TendonController (with its safety "
        "limits); ideal = linear servo law only (what the theory assumes)",
    )
    p.add_argument("--eps", type=_nonneg, default=0.1, help="loop gain eps = R1/w_f (eq 134)")
    p.add_argument("--tau", type=_finite, default=10.0, help="feedback gain tau = R0 w_f^2")
    p.add_argument(
        "--dither",
        action="store_true",
        help="the tendons add the default probe dither (bending 3 mm, torsion 6 mm "
        "RMS multisines around the bridge's mode-1 frequencies, and gain bands of 8 and 4 mm "
        "above them; needs --sensor)",
    )
    p.add_argument("--duration", type=_positive, default=600.0, help="simulated seconds")
    p.add_argument(
        "--warmup",
        type=_nonneg,
        default=0.0,
        help="seconds excluded from the statistics (transient)",
    )
    p.add_argument("--seed", type=int, default=0, help="random seed of the buffeting")
    p.add_argument("--rate", type=_positive, default=200.0, help="sample rate, Hz")
    p.add_argument(
        "--engine",
        choices=("auto", "step", "block"),
        default="auto",
        help="step = per-sample (bit-exact with the lockstep node); block = fast, equal "
        "to rounding: passive rams, or the controller tendons in blocks while linear "
        "(else it runs as step); auto = block",
    )
    p.add_argument(
        "--sensor-noise",
        choices=PRESETS,
        default="off",
        help="noise of the plant's sensors (what the tendons see and the bag "
        "records; sigma_z is the true response): off, or typical structural "
        "instruments (bridge_plant.sensors; default off)",
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    p.add_argument(
        "--bag",
        metavar="DIR",
        default=None,
        help="also write the run as a rosbag2 (MCAP) bag folder DIR (must not exist) "
        "with the lockstep graph's topics, types and stamps (step engine)",
    )
    p.add_argument(
        "--bag-monitor-period",
        type=_nonneg,
        default=1.0,
        metavar="S",
        help="with --bag: period of /bridge/monitor/status, s of sample time "
        "(0 = no status topic; default 1)",
    )
    p.add_argument(
        "--bag-workers",
        type=_nonneg_int,
        default=PREFETCH_WORKERS,
        metavar="N",
        help="with --bag: worker processes that run the monitor's identification updates "
        "ahead of the bag (0 = inline; the bag is the same; default "
        f"{PREFETCH_WORKERS})",
    )
    p.add_argument(
        "--bag-monitor-window",
        type=_positive,
        default=600.0,
        metavar="S",
        help="with --bag: the monitor's sliding window, s (default 600)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code (0, or 2 for user mistakes)."""
    args = build_parser().parse_args(argv)
    prog = "bridge-sim"
    try:
        bridge = load_bridge(args.bridge)
        if args.wind_schedule is not None:
            wind = WindSchedule.from_file(args.wind_schedule)
        else:
            wind = WindSchedule.constant(45.0 if args.wind is None else args.wind)
    except (PresetError, WindScheduleError) as exc:
        sys.stderr.write(f"{prog}: error: {exc}\n")
        return 2
    for option, name, value in (
        ("--rate", "rate_hz", args.rate),
        ("--duration", "duration_s", args.duration),
        ("--wind", "wind_mps", args.wind),
    ):
        if value is not None:  # the plant node's ranges: one schema for both
            try:
                PLANT.check(name, value)
            except SchemaError as exc:
                sys.stderr.write(f"{prog}: error: {option}: {exc}\n")
                return 2
    if args.warmup >= args.duration:
        sys.stderr.write(f"{prog}: error: --warmup ({args.warmup} s) must be < --duration\n")
        return 2
    if args.dither and (args.sensor == "none" or args.tendon != "controller"):
        sys.stderr.write(f"{prog}: error: --dither needs --sensor and the controller tendons\n")
        return 2
    if args.bag is not None and args.engine == "block":
        sys.stderr.write(f"{prog}: error: --bag needs the step engine (every sample)\n")
        return 2
    noise = SensorNoiseConfig.preset(args.sensor_noise)
    bag = None
    previous = signal.signal(signal.SIGTERM, _stop)  # a clean end, the bag closed
    try:
        if args.bag is not None:
            from bridge_bringup.sim_bag import SimBagError, run_to_bag

            # Ctrl-C and SIGTERM end the run at the next sample, the bag written to there
            stop = threading.Event()
            previous_int = signal.signal(signal.SIGINT, lambda signum, frame: stop.set())
            signal.signal(signal.SIGTERM, lambda signum, frame: stop.set())
            try:
                res, bag = run_to_bag(
                    bridge,
                    wind,
                    args.duration,
                    args.bag,
                    sensor=args.sensor,
                    eps=args.eps,
                    tau=args.tau,
                    seed=args.seed,
                    rate_hz=args.rate,
                    warmup_s=args.warmup,
                    tendon_kind=args.tendon,
                    dither=args.dither,
                    monitor_period_s=args.bag_monitor_period,
                    monitor_window_s=args.bag_monitor_window,
                    identify_workers=args.bag_workers,
                    progress=tty_progress(sys.stderr),
                    sensor_noise=noise,
                    stop=stop,
                )
            except SimBagError as exc:
                sys.stderr.write(f"{prog}: error: {exc}\n")
                return 2
            finally:
                signal.signal(signal.SIGINT, previous_int)
        else:
            res, _ = run_simulation(
                bridge,
                wind,
                args.duration,
                sensor=args.sensor,
                eps=args.eps,
                tau=args.tau,
                seed=args.seed,
                rate_hz=args.rate,
                warmup_s=args.warmup,
                engine=args.engine,
                tendon_kind=args.tendon,
                progress=tty_progress(sys.stderr),
                dither=args.dither,
                sensor_noise=noise,
            )
    except ValueError as exc:
        sys.stderr.write(f"{prog}: error: {exc}\n")
        return 2
    except KeyboardInterrupt:  # Ctrl-C, or SIGTERM (_stop)
        where = "" if args.bag is None else f"; the bag {args.bag} holds the samples simulated"
        sys.stderr.write(f"\n{prog}: interrupted{where}\n")
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    if args.json:
        out = res.to_dict()
        if bag is not None:
            out["bag"] = {
                "path": str(bag.path),
                "message_count": bag.message_count,
                "size_bytes": bag.size_bytes,
                "counts": bag.counts,
            }
        print(json.dumps(out, indent=2))
    else:
        ctl = (
            "passive"
            if res.sensor == "none"
            else f"{res.sensor} eps={res.eps} tau={res.tau} ({res.tendon} tendons)"
        )
        print(
            f"bridge {res.bridge}, {ctl}, wind {res.wind_start_mps:g}->{res.wind_end_mps:g} m/s, "
            f"{res.simulated_s:g} s at {res.rate_hz:g} Hz ({res.engine} engine), "
            f"sensor noise {res.sensor_noise}"
        )
        print(
            f"sigma_z(l/2) = {res.sigma_z_m:.5g} m (left {res.sigma_z_left_m:.5g}, right "
            f"{res.sigma_z_right_m:.5g}) over {res.window_s:g} s"
        )
        print(
            f"mean ram power = {res.mean_power_w:.5g} W ({res.mean_power_hp:.4g} hp); "
            f"rms {res.rms_power_w:.5g} W, peak {res.peak_power_w:.5g} W"
        )
        print(f"slack events (|dT| >= T0): {res.slack_events} {res.slack_count}")
        if res.diverged:
            print(
                f"DIVERGED at t = {res.divergence_t_s:.3f} s, wind "
                f"{res.divergence_wind_mps:.3f} m/s: {res.divergence_reason}"
            )
        print(
            f"wall {res.wall_s:.3f} s ({res.simulated_s / max(res.wall_s, 1e-9):.0f} "
            "simulated s per wall s)"
        )
        if bag is not None:
            print(
                f"bag {bag.path}: {bag.message_count} messages, {bag.size_bytes / 1e6:.1f} MB "
                f"({bag.samples} samples)"
            )
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

"""`bridge-analyze` (also `ros2 run bridge_plant analyze`): the thesis's frequency-domain analysis.

Subcommands:
  flutter   flutter speed and frequency (chapter IV iteration) for one sensor and gain pair
  response  sigma_Z, sigma_W, sigma_theta and control power at one wind speed
  sweep     response and stability over a range of wind speeds
  figures   the thesis's figures 7-26 as PNG files plus the chapter-VII comparison table

User mistakes (bad option, unknown preset, invalid preset value) print one line and exit 2.
Plain module: no ROS import.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any, NoReturn

from bridge_plant.bridge import PresetError, load_bridge
from bridge_plant.flutter import SENSORS, flutter
from bridge_plant.response import HORSEPOWER_W, response

PROG = "bridge-analyze"


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line and exit code 2 (no usage dump)."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{PROG}: error: {message}\n")
        raise SystemExit(2)


def _finite(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def _wind(text: str) -> float:
    v = _finite(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"wind speed must be >= 0 m/s, got {text}")
    return v


def _wind_list(text: str) -> list[float]:
    """'10,20,30' or 'start:stop:step' (stop included) in m/s."""
    try:
        if ":" in text:
            a, b, c = (float(p) for p in text.split(":"))
            if c <= 0 or b < a:
                raise ValueError
            n = int(math.floor((b - a) / c + 1e-9)) + 1
            vals = [a + i * c for i in range(n)]
        else:
            vals = [float(p) for p in text.split(",") if p.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected 'u1,u2,...' or 'start:stop:step' in m/s, got {text!r}") from None
    if not vals or any(v < 0 or not math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"wind speeds must be finite and >= 0, got {text!r}")
    return vals


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for tests and docs)."""
    common = _Parser(add_help=False)
    common.add_argument("--bridge", default="sitka",
                        help="preset name (sitka = thesis Bridge 1, flexible = Bridge 2) or a "
                             "YAML path (default sitka)")
    common.add_argument("--sensor", default="none", choices=SENSORS,
                        help="feedback sensor of the four tendons (default none)")
    common.add_argument("--eps", type=_finite, default=0.1,
                        help="nondimensional loop gain eps = R1/w_f (eq 134; default 0.1)")
    common.add_argument("--tau", type=_finite, default=10.0,
                        help="nondimensional feedback gain tau = R0 w_f^2 (eq 134; default 10)")
    common.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p = _Parser(prog=PROG, description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    f = sub.add_parser("flutter", parents=[common], help="flutter speed and frequency")
    f.add_argument("--u-max", type=_wind, default=300.0,
                   help="highest wind searched, m/s (default 300)")
    r = sub.add_parser("response", parents=[common], help="response statistics at one wind")
    r.add_argument("--wind", type=_wind, default=45.0,
                   help="mean wind at deck height, m/s (default 45)")
    r.add_argument("--station", type=_finite, default=None,
                   help="station x along the span, m (default midspan l/2)")
    s = sub.add_parser("sweep", parents=[common], help="response over wind speeds")
    s.add_argument("--wind", type=_wind_list, default=_wind_list("5:80:5"),
                   help="winds, 'u1,u2,..' or 'start:stop:step' m/s (default 5:80:5)")
    g = sub.add_parser("figures", help="thesis figures 7-26 and the comparison table")
    g.add_argument("dir", help="output directory (created if missing)")
    g.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="show progress (default: when stderr is a terminal)")
    g.add_argument("--quick", action="store_true",
                   help="coarse grids: a fast smoke run, not the figures")
    return p


def _clean(obj: Any) -> Any:
    """NaN/inf -> null/'inf' so that the output is valid JSON."""
    if isinstance(obj, float):
        if math.isnan(obj):
            return None
        if math.isinf(obj):
            return "inf" if obj > 0 else "-inf"
        return obj
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    return obj


def _fmt(v: float | None, spec: str = ".4g") -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return format(v, spec)


def _gains(args: argparse.Namespace) -> tuple[float, float]:
    return (0.0, 0.0) if args.sensor == "none" else (args.eps, args.tau)


def _cmd_flutter(args: argparse.Namespace) -> int:
    b = load_bridge(args.bridge)
    eps, tau = _gains(args)
    r = flutter(b, args.sensor, eps, tau, u_max_mps=args.u_max)
    d = {"bridge": b.name, **r.to_dict()}
    if args.json:
        print(json.dumps(_clean(d), indent=2))
        return 0
    print(f"bridge {b.name}: w_g = {b.omega_g_radps:g} rad/s, w_f = {b.omega_f_radps:g} rad/s")
    print(f"sensor {args.sensor}" + ("" if args.sensor == "none" else f", eps = {eps:g}, "
                                     f"tau = {tau:g}"))
    print(f"  flutter speed      {_fmt(r.flutter_speed_mps, '.3f')} m/s")
    print(f"  flutter frequency  {_fmt(r.flutter_frequency_radps, '.4f')} rad/s")
    print(f"  reduced velocity   {_fmt(r.reduced_velocity, '.3f')}"
          f"  ({'within' if r.within_data else 'BEYOND'} the flutter-derivative data)")
    print(f"  iterations         {r.iterations} ({r.message})")
    return 0


def _resp_dict(r: Any) -> dict:
    d = r.to_dict()
    d["mean_power_hp"] = r.mean_power_w / HORSEPOWER_W
    return d


def _print_response_table(rows: list[Any]) -> None:
    print(f"{'u m/s':>6} {'stable':>6} {'sigma_Z m':>10} {'sigma_W m':>10} {'sig_th rad':>10} "
          f"{'mean P W':>10} {'mean hp':>8} {'rms P W':>10} {'peak P W':>10} {'sdT/T0':>7}")
    for r in rows:
        print(f"{r.u_mps:6.1f} {('yes' if r.stable else 'NO'):>6} {_fmt(r.sigma_z_m):>10} "
              f"{_fmt(r.sigma_w_m):>10} {_fmt(r.sigma_theta_rad):>10} "
              f"{_fmt(r.mean_power_w):>10} {_fmt(r.mean_power_w / HORSEPOWER_W, '.3f'):>8} "
              f"{_fmt(r.rms_power_w):>10} {_fmt(r.peak_power_w):>10} "
              f"{_fmt(r.max_sigma_dT_over_T0, '.3f'):>7}")


def _cmd_response(args: argparse.Namespace) -> int:
    b = load_bridge(args.bridge)
    eps, tau = _gains(args)
    if args.station is not None and not 0.0 <= args.station <= b.span_m:
        raise ValueError(f"--station must lie in [0, {b.span_m:g}] m, got {args.station:g}")
    r = response(b, args.wind, args.sensor, eps, tau, x_m=args.station)
    if args.json:
        print(json.dumps(_clean(_resp_dict(r)), indent=2))
        return 0
    print(f"bridge {b.name}, sensor {args.sensor}"
          + ("" if args.sensor == "none" else f" (eps = {eps:g}, tau = {tau:g})")
          + f", station x = {r.x_m:g} m")
    _print_response_table([r])
    if not r.stable:
        print("unstable at this wind (above flutter): no stationary response")
    elif r.max_sigma_dT_over_T0 > 1 / 3:
        print("warning: sigma of the stay-tension change exceeds T0/3: slack stays likely "
              "(the linear analysis requires |dT| < T0, appendix 1 eq 1-7)")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    b = load_bridge(args.bridge)
    eps, tau = _gains(args)
    fl = flutter(b, args.sensor, eps, tau)
    rows = []
    tty = sys.stderr.isatty()
    for i, u in enumerate(args.wind, start=1):
        if tty:
            sys.stderr.write(f"\r{PROG}: sweep {i}/{len(args.wind)} (u = {u:g} m/s)")
            sys.stderr.flush()
        rows.append(response(b, u, args.sensor, eps, tau))
    if tty:
        sys.stderr.write("\n")
    if args.json:
        out = {"bridge": b.name, "sensor": args.sensor, "eps": eps, "tau": tau,
               "flutter_speed_mps": fl.flutter_speed_mps,
               "flutter_frequency_radps": fl.flutter_frequency_radps,
               "reduced_velocity": fl.reduced_velocity, "within_data": fl.within_data,
               "points": [_resp_dict(r) for r in rows]}
        print(json.dumps(_clean(out), indent=2))
        return 0
    print(f"bridge {b.name}, sensor {args.sensor}"
          + ("" if args.sensor == "none" else f" (eps = {eps:g}, tau = {tau:g})")
          + f": flutter speed {_fmt(fl.flutter_speed_mps, '.2f')} m/s ({fl.message})")
    _print_response_table(rows)
    return 0


def _cmd_figures(args: argparse.Namespace) -> int:
    from bridge_plant.figures import make_figures

    show = sys.stderr.isatty() if args.progress is None else args.progress

    def progress(msg: str) -> None:
        if show:
            sys.stderr.write(f"{PROG}: {msg}\n")
            sys.stderr.flush()

    table = make_figures(args.dir, progress, quick=args.quick)
    print(f"wrote figures 7-26, comparison.md and comparison.json to {args.dir} "
          f"({len(table['rows'])} compared numbers)")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code (0 ok, 2 user error)."""
    args = build_parser().parse_args(argv)
    handlers = {"flutter": _cmd_flutter, "response": _cmd_response, "sweep": _cmd_sweep,
                "figures": _cmd_figures}
    try:
        return handlers[args.command](args)
    except (PresetError, ValueError) as exc:
        sys.stderr.write(f"{PROG}: error: {exc}\n")
        return 2
    except OSError as exc:
        sys.stderr.write(f"{PROG}: error: {exc.strerror or exc}: {exc.filename or ''}\n")
        return 2


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

"""`bridge-analyze` (also `ros2 run bridge_bringup analyze`): the thesis's frequency-domain
analysis.

Subcommands:
  flutter   flutter speed and frequency (chapter IV iteration) for one sensor and gain pair
  response  sigma_Z, sigma_W, sigma_theta and control power at one wind speed
  sweep     response and stability over a range of wind speeds
  figures   the thesis's figures 7-26 as PNG files plus the chapter-VII comparison table
  design    the control law (sensor, eps, tau) of least mean power that meets a reduction of
            sigma_Z, a flutter speed and ram, stay and power limits; its Pareto front, the
            thesis's gains on it and its worst case over the reconstruction's uncertainty

User mistakes (bad option, unknown preset, invalid preset value) print one line and exit 2.
design exits 1 when no law meets the constraints (the answer line names the binding one).
Plain module: no ROS import.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any, NoReturn

from bridge_bringup import design_scenario as ds
from bridge_graph.contract import watts_to_hp
from bridge_plant.bridge import PresetError, load_bridge
from bridge_plant.flutter import SENSORS, flutter
from bridge_plant.response import response
from bridge_plant.schema import PLANT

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


#: The mean winds the analysis takes, m/s: the plant's range (bridge_plant.schema).
WIND_RANGE_MPS = PLANT.spec("wind_mps").range or (0.0, math.inf)
#: The most wind speeds one sweep evaluates (bounded before the list is made).
MAX_WIND_POINTS = 10_000


def _wind(text: str) -> float:
    v = _finite(text)
    lo, hi = WIND_RANGE_MPS
    if not lo <= v <= hi:
        raise argparse.ArgumentTypeError(
            f"wind speed must be in [{lo:g}, {hi:g}] m/s (the plant's range), got {text}"
        )
    return v


#: The highest wind a flutter search may go to, m/s (far above any bridge's flutter speed).
U_MAX_LIMIT_MPS = 1000.0


def _u_max(text: str) -> float:
    v = _finite(text)
    if not 0 < v <= U_MAX_LIMIT_MPS:
        raise argparse.ArgumentTypeError(
            f"the highest wind searched must be in (0, {U_MAX_LIMIT_MPS:g}] m/s, got {text}"
        )
    return v


def _wind_list(text: str) -> list[float]:
    """'10,20,30' or 'start:stop:step' (stop included) in m/s."""
    try:
        if ":" in text:
            a, b, c = (float(p) for p in text.split(":"))
            if c <= 0 or b < a or not all(map(math.isfinite, (a, b, c))):
                raise ValueError
            n = int(math.floor((b - a) / c + 1e-9)) + 1
            if n > MAX_WIND_POINTS:
                raise argparse.ArgumentTypeError(
                    f"{text!r} would make {n:.3g} wind speeds; at most {MAX_WIND_POINTS} "
                    "(take a larger step)"
                )
            vals = [a + i * c for i in range(n)]
        else:
            vals = [float(p) for p in text.split(",") if p.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected 'u1,u2,...' or 'start:stop:step' in m/s, got {text!r}"
        ) from None
    lo, hi = WIND_RANGE_MPS
    if not vals or any(not (math.isfinite(v) and lo <= v <= hi) for v in vals):
        raise argparse.ArgumentTypeError(
            f"wind speeds must be in [{lo:g}, {hi:g}] m/s (the plant's range), got {text!r}"
        )
    if len(vals) > MAX_WIND_POINTS:
        raise argparse.ArgumentTypeError(f"{len(vals)} wind speeds; at most {MAX_WIND_POINTS}")
    return vals


def _fraction(text: str) -> float:
    v = _finite(text)
    if not 0.0 <= v < 1.0:
        raise argparse.ArgumentTypeError(f"expected a fraction in [0, 1), got {text}")
    return v


def _positive(text: str) -> float:
    v = _finite(text)
    if v <= 0.0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text}")
    return v


def _count(text: str) -> int:
    v = _finite(text)
    if v < 0 or v != int(v):
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text}")
    return int(v)


def _span(text: str) -> tuple[float, float]:
    """'lo:hi' with 0 < lo <= hi."""
    try:
        lo, hi = (float(p) for p in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected 'lo:hi', got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
        raise argparse.ArgumentTypeError(f"expected 0 < lo <= hi, got {text!r}")
    return lo, hi


def _sensor_list(text: str) -> tuple[str, ...]:
    from bridge_plant.design import DESIGN_SENSORS

    names = tuple(p.strip() for p in text.split(",") if p.strip())
    bad = [n for n in names if n not in DESIGN_SENSORS]
    if not names or bad:
        raise argparse.ArgumentTypeError(
            f"expected a comma list of {', '.join(DESIGN_SENSORS)}, got {text!r}"
        )
    return names


def _add_design_parser(sub: Any) -> None:
    d = sub.add_parser(
        "design",
        help="least-power control law meeting response and flutter "
        "targets, its Pareto front and robustness",
    )
    d.add_argument(
        "--bridge",
        default="sitka",
        help="preset name (sitka = thesis Bridge 1, flexible = Bridge 2) or a YAML "
        "path (default sitka)",
    )
    for flag, kind, default, text in (
        ("--wind", _positive, 45.0, "design wind, mean at deck height, m/s (default 45)"),
        (
            "--min-reduction",
            _fraction,
            0.5,
            "least reduction of sigma_Z(l/2) against no control, a fraction (default 0.5)",
        ),
        ("--min-flutter-speed", _finite, 70.0, "least controlled flutter speed, m/s (default 70)"),
        (
            "--max-power-hp",
            _positive,
            20.0,
            "largest mean control power (eq 132, four cables), hp (default 20)",
        ),
        (
            "--max-rms-power-hp",
            _positive,
            None,
            "largest RMS of the instantaneous power (sizes the pump), hp (default: no limit)",
        ),
        (
            "--stroke-m",
            _positive,
            None,
            "ram stroke limit |S|, m (default: the tendon parameter file's, 0.3)",
        ),
        (
            "--ram-velocity-mps",
            _positive,
            None,
            "ram velocity limit, m/s (default: the tendon parameter file's, 0.5)",
        ),
        (
            "--peak-factor",
            _finite,
            4.0,
            "peak / RMS applied to ram stroke and velocity (default 4)",
        ),
        (
            "--max-sigma-dt-ratio",
            _positive,
            None,
            "largest sigma_dT / T0 of a stay (default: the tendons' slack_fraction 0.8 / peak "
            "factor)",
        ),
        ("--u-max", _positive, 300.0, "highest wind of the flutter search, m/s (default 300)"),
    ):
        d.add_argument(flag, type=kind, default=default, help=text)
    d.add_argument(
        "--sensors",
        type=_sensor_list,
        default=("acceleration", "velocity", "displacement"),
        help="comma list of sensor types to search (default all three)",
    )
    d.add_argument("--n-eps", type=_count, default=40, help="eps values (default 40)")
    d.add_argument("--n-tau", type=_count, default=50, help="tau values (default 50)")
    d.add_argument(
        "--eps-range",
        type=_span,
        default=(0.01, 2.0),
        help="eps range lo:hi, geometric (default 0.01:2)",
    )
    d.add_argument(
        "--tau-range",
        type=_span,
        default=(1e-3, 30.0),
        help="|tau| range lo:hi, geometric; tau's sign per eq 135 (default 0.001:30)",
    )
    d.add_argument(
        "--robust",
        action="store_true",
        help="pick the least worst-case-power law that meets the constraints over "
        "the whole uncertainty box",
    )
    d.add_argument(
        "--jf-range",
        type=_span,
        default=(0.005, 0.02),
        help="uncertainty box: torsional damping ratio J_f lo:hi (default 0.005:0.02)",
    )
    d.add_argument(
        "--a2-slope-range",
        type=_span,
        default=(0.75, 1.25),
        help="uncertainty box: factor on the slope of A2* lo:hi (default 0.75:1.25)",
    )
    d.add_argument(
        "--stay-stiffness-range",
        type=_span,
        default=(0.9, 1.1),
        help="uncertainty box: factor on the stay stiffness E0 A0/l0 lo:hi (default 0.9:1.1)",
    )
    d.add_argument(
        "--box-samples",
        type=_count,
        default=8,
        help="interior points of the box besides its 8 corners (default 8)",
    )
    d.add_argument(
        "--figure", metavar="FILE", default=None, help="write the Pareto-front figure (PNG)"
    )
    d.add_argument(
        "--write-scenario",
        metavar="FILE",
        default=None,
        help="write a bridge-run scenario with the chosen law (the robust one with "
        "--robust) at the design wind",
    )
    d.add_argument(
        "--scenario-duration",
        type=_positive,
        default=600.0,
        help="simulated duration of the written scenario, s (default 600)",
    )
    d.add_argument("--json", action="store_true", help="print JSON instead of text")
    d.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="show progress on stderr (default: when stderr is a terminal)",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for tests and docs)."""
    common = _Parser(add_help=False)
    common.add_argument(
        "--bridge",
        default="sitka",
        help="preset name (sitka = thesis Bridge 1, flexible = Bridge 2) or a "
        "YAML path (default sitka)",
    )
    common.add_argument(
        "--sensor",
        default="none",
        choices=SENSORS,
        help="feedback sensor of the four tendons (default none)",
    )
    common.add_argument(
        "--eps",
        type=_finite,
        default=0.1,
        help="nondimensional loop gain eps = R1/w_f (eq 134; default 0.1)",
    )
    common.add_argument(
        "--tau",
        type=_finite,
        default=10.0,
        help="nondimensional feedback gain tau = R0 w_f^2 (eq 134; default 10)",
    )
    common.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p = _Parser(prog=PROG, description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    f = sub.add_parser("flutter", parents=[common], help="flutter speed and frequency")
    f.add_argument(
        "--u-max", type=_u_max, default=300.0, help="highest wind searched, m/s (default 300)"
    )
    r = sub.add_parser("response", parents=[common], help="response statistics at one wind")
    r.add_argument(
        "--wind", type=_wind, default=45.0, help="mean wind at deck height, m/s (default 45)"
    )
    r.add_argument(
        "--station",
        type=_finite,
        default=None,
        help="station x along the span, m (default midspan l/2)",
    )
    s = sub.add_parser("sweep", parents=[common], help="response over wind speeds")
    s.add_argument(
        "--wind",
        type=_wind_list,
        default=_wind_list("5:80:5"),
        help="winds, 'u1,u2,..' or 'start:stop:step' m/s (default 5:80:5)",
    )
    g = sub.add_parser("figures", help="thesis figures 7-26 and the comparison table")
    g.add_argument("dir", help="output directory (created if missing)")
    g.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="show progress (default: when stderr is a terminal)",
    )
    g.add_argument(
        "--quick", action="store_true", help="coarse grids: a fast smoke run, not the figures"
    )
    _add_design_parser(sub)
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
    print(
        f"sensor {args.sensor}"
        + ("" if args.sensor == "none" else f", eps = {eps:g}, tau = {tau:g}")
    )
    print(f"  flutter speed      {_fmt(r.flutter_speed_mps, '.3f')} m/s")
    print(f"  flutter frequency  {_fmt(r.flutter_frequency_radps, '.4f')} rad/s")
    print(
        f"  reduced velocity   {_fmt(r.reduced_velocity, '.3f')}"
        f"  ({'within' if r.within_data else 'BEYOND'} the flutter-derivative data)"
    )
    print(f"  iterations         {r.iterations} ({r.message})")
    return 0


def _resp_dict(r: Any) -> dict[str, Any]:
    d: dict[str, Any] = r.to_dict()
    d["mean_power_hp"] = watts_to_hp(r.mean_power_w)
    return d


def _print_response_table(rows: list[Any]) -> None:
    print(
        f"{'u m/s':>6} {'stable':>6} {'sigma_Z m':>10} {'sigma_W m':>10} {'sig_th rad':>10} "
        f"{'mean P W':>10} {'mean hp':>8} {'rms P W':>10} {'peak P W':>10} {'sdT/T0':>7}"
    )
    for r in rows:
        print(
            f"{r.u_mps:6.1f} {('yes' if r.stable else 'NO'):>6} {_fmt(r.sigma_z_m):>10} "
            f"{_fmt(r.sigma_w_m):>10} {_fmt(r.sigma_theta_rad):>10} "
            f"{_fmt(r.mean_power_w):>10} {_fmt(watts_to_hp(r.mean_power_w), '.3f'):>8} "
            f"{_fmt(r.rms_power_w):>10} {_fmt(r.peak_power_w):>10} "
            f"{_fmt(r.max_sigma_dT_over_T0, '.3f'):>7}"
        )


def _cmd_response(args: argparse.Namespace) -> int:
    b = load_bridge(args.bridge)
    eps, tau = _gains(args)
    if args.station is not None and not 0.0 <= args.station <= b.span_m:
        raise ValueError(f"--station must lie in [0, {b.span_m:g}] m, got {args.station:g}")
    r = response(b, args.wind, args.sensor, eps, tau, x_m=args.station)
    if args.json:
        print(json.dumps(_clean(_resp_dict(r)), indent=2))
        return 0
    print(
        f"bridge {b.name}, sensor {args.sensor}"
        + ("" if args.sensor == "none" else f" (eps = {eps:g}, tau = {tau:g})")
        + f", station x = {r.x_m:g} m"
    )
    _print_response_table([r])
    if not r.stable:
        print("unstable at this wind (above flutter): no stationary response")
    elif r.max_sigma_dT_over_T0 > 1 / 3:
        print(
            "warning: sigma of the stay-tension change exceeds T0/3: slack stays likely "
            "(the linear analysis requires |dT| < T0, appendix 1 eq 1-7)"
        )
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
        out = {
            "bridge": b.name,
            "sensor": args.sensor,
            "eps": eps,
            "tau": tau,
            "flutter_speed_mps": fl.flutter_speed_mps,
            "flutter_frequency_radps": fl.flutter_frequency_radps,
            "reduced_velocity": fl.reduced_velocity,
            "within_data": fl.within_data,
            "points": [_resp_dict(r) for r in rows],
        }
        print(json.dumps(_clean(out), indent=2))
        return 0
    print(
        f"bridge {b.name}, sensor {args.sensor}"
        + ("" if args.sensor == "none" else f" (eps = {eps:g}, tau = {tau:g})")
        + f": flutter speed {_fmt(fl.flutter_speed_mps, '.2f')} m/s ({fl.message})"
    )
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
    print(
        f"wrote figures 7-26, comparison.md and comparison.json to {args.dir} "
        f"({len(table['rows'])} compared numbers)"
    )
    return 0


def _cmd_design(args: argparse.Namespace) -> int:
    from bridge_plant import design as dz

    b = load_bridge(args.bridge)
    show = sys.stderr.isatty() if args.progress is None else args.progress

    def progress(msg: str) -> None:
        if show:
            sys.stderr.write(f"{PROG}: {msg}\n")
            sys.stderr.flush()

    c = dz.Constraints(
        wind_mps=args.wind,
        min_reduction=args.min_reduction,
        min_flutter_speed_mps=args.min_flutter_speed,
        max_power_hp=args.max_power_hp,
        max_rms_power_hp=args.max_rms_power_hp,
        stroke_m=args.stroke_m,
        velocity_mps=args.ram_velocity_mps,
        peak_factor=args.peak_factor,
        max_sigma_dt_over_t0=args.max_sigma_dt_ratio,
        u_max_mps=args.u_max,
    )
    grid = dz.DesignGrid(args.n_eps, args.n_tau, args.eps_range, args.tau_range)
    box = dz.UncertaintyBox(
        args.jf_range, args.a2_slope_range, args.stay_stiffness_range, args.box_samples
    )
    res = dz.search(b, c, args.sensors, grid, box, robust=args.robust, progress=progress)
    rep = res.report
    law = res.robust if args.robust else res.chosen
    if args.figure:
        rep["figure"] = str(dz.front_figure(res, args.figure))
    if args.write_scenario and law is not None:
        cr = c.resolved()
        sc = ds.design_scenario(args.bridge, b, law, cr, duration_s=args.scenario_duration)
        rep["scenario"] = str(ds.write_scenario(args.write_scenario, sc))
    if args.json:
        print(json.dumps(_clean(rep), indent=2))
        return 0 if law is not None else 1
    _print_design(rep, args)
    return 0 if law is not None else 1


def _print_design(rep: dict[str, Any], args: argparse.Namespace) -> None:
    c, base, tm = rep["constraints"], rep["uncontrolled"], rep["timing"]
    print(
        f"bridge {rep['bridge']} at {c['wind_mps']:g} m/s: sigma_Z0 = "
        f"{base['sigma_z_m']:.4g} m, uncontrolled flutter at "
        f"{_fmt(base['flutter_speed_mps'], '.2f')} m/s"
    )
    print(
        f"searched {tm['laws']} laws ({', '.join(rep['sensors'])}) in {tm['evaluate_s']:.1f} s "
        f"({tm['laws_per_s']:.0f} laws/s): {rep['feasible_count']} feasible, "
        f"{rep['admissible_count']} admissible for the front"
    )
    head = "design" if rep["design"] is not None else "answer"
    print(f"{head}: {rep['message']}")
    if rep["design"] is not None:
        m = rep["design"]["margins"]
        print(
            f"  nearest its limit at the optimum: {rep['binding_constraint']} "
            f"(margins: {', '.join(f'{k} {v:+.3g}' for k, v in m.items() if v != math.inf)})"
        )
    for s, f in rep["fronts"].items():
        if f:
            print(
                f"front {s}: {len(f)} laws, reduction {100 * f[0]['reduction']:.1f}-"
                f"{100 * f[-1]['reduction']:.1f} % for {f[0]['mean_power_hp']:.3g}-"
                f"{f[-1]['mean_power_hp']:.3g} hp"
            )
        else:
            print(f"front {s}: no admissible law")
    for mk in rep["thesis_gains"]:
        print(
            f"thesis {mk['sensor']} eps = {mk['eps']:g}, tau = {mk['tau']:g}: reduction "
            f"{100 * mk['reduction']:.1f} %, {watts_to_hp(mk['mean_power_w']):.3g} hp: "
            f"{mk['position']}"
        )
    unc = rep["uncertainty"]
    if "message" in unc:
        state = "meets" if unc["design_robust"] else "does NOT meet"
        print(
            f"uncertainty box ({unc['points']} points): the design {state} the constraints "
            f"everywhere; {unc['message']}"
        )
    if "robust_search" in unc:
        print(unc["robust_search"]["message"])
    if "figure" in rep:
        print(f"figure: {rep['figure']}")
    if "scenario" in rep:
        print(f"scenario: {rep['scenario']} (run it with: bridge-run {rep['scenario']})")
    elif args.write_scenario:
        print("no scenario written: no law to write")


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code (0 ok, 2 user error)."""
    args = build_parser().parse_args(argv)
    handlers = {
        "flutter": _cmd_flutter,
        "response": _cmd_response,
        "sweep": _cmd_sweep,
        "figures": _cmd_figures,
        "design": _cmd_design,
    }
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

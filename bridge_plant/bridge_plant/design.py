"""Control design: the tendon law of least mean power that meets response and flutter targets.

The thesis's chapter VII sweeps eps and tau per sensor type and reads reductions of sigma_Z and
raised flutter speeds against power off figures 7-26. This module answers the designer's
question directly: for a bridge, a design wind and constraints, it searches sensor type, eps and
tau on a grid (eq 135's stable signs only) and returns the feasible law of least mean power
(eq 132), the Pareto front of reduction against mean power per sensor type with the thesis's own
gains placed on it, and the law's worst case over an uncertainty box of the reconstructed data.

Constraints (all at the design wind u, mean wind at deck height):

- reduction 1 - sigma_Z(l/2) / sigma_Z0(l/2) >= min_reduction (sigma_Z0: no control);
- controlled flutter speed (chapter-IV iteration) >= min_flutter_speed_mps, or no flutter up to
  the search limit u_max_mps;
- mean power (eq 132, four cables) <= max_power_hp; optionally the RMS of the instantaneous
  power (what sizes the pump: the dead-load tension times the ram rate) <= max_rms_power_hp;
- ram stroke and velocity: peak_factor * RMS <= stroke_m and <= velocity_mps;
- stays off slack: sigma_dT / T0 <= max_sigma_dt_over_t0 (default: the tendons' slack
  protection bound slack_fraction divided by peak_factor, so that a peak_factor-sigma tension
  change stays inside it);
- eq 135: the gains' signs (bridge_controller.safety.check_gains_stable) and a stable closed
  loop at the design wind.

Evaluation is vectorized over the grid (flutter.flutter_batch, response.response_batch, equal
to the scalar functions to rounding); the chosen law is re-evaluated with the scalar
`flutter` and `response` and its numbers are theirs.

Plain module: no ROS import.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, TypeGuard

import numpy as np

from bridge_controller.params import config_from_params, load_tendon_yaml
from bridge_controller.safety import check_gains_stable
from bridge_controller.schema import TENDON
from bridge_graph.contract import hp_to_watts, watts_to_hp
from bridge_plant.aero import DERIVATIVE_NAMES, FlutterDerivatives
from bridge_plant.bridge import Bridge
from bridge_plant.derived import derive, node_parameters
from bridge_plant.figures import FIG15_GAINS
from bridge_plant.flutter import flutter, flutter_batch, servo_gains
from bridge_plant.response import response, response_batch

#: Controlled sensor types, in the order the search reports them.
DESIGN_SENSORS: tuple[str, ...] = ("acceleration", "velocity", "displacement")
#: Constraint names, as the reports and the JSON name them.
CONSTRAINTS: tuple[str, ...] = (
    "stability",
    "reduction",
    "flutter",
    "power",
    "rms_power",
    "stroke",
    "velocity",
    "slack",
)
#: The constraints that define the Pareto front's admissible set (all but the two traded).
ADMISSIBLE: tuple[str, ...] = ("stability", "flutter", "stroke", "velocity", "slack")

Progress = Callable[[str], None]


def _tendon_defaults() -> dict[str, Any]:
    """What a tendon runs with from the packaged parameter file: the schema's defaults and the
    file's shared values."""
    return {**TENDON.defaults(), **load_tendon_yaml()["a_left"]}


@dataclass(frozen=True)
class Constraints:
    """Design targets and limits (units in the names); see the module docstring.

    stroke_m, velocity_mps and slack_fraction default to what the packaged tendon parameter
    file gives a tendon (bridge_controller: schema.py and config/tendons.yaml; 0.3 m, 0.5 m/s,
    0.8). peak_factor 4: a Gaussian
    exceeds 4 sigma with probability 6e-5, and Davenport's expected peak over 10 minutes at
    about 1 Hz is 3.7 sigma. max_sigma_dt_over_t0 None = slack_fraction / peak_factor.
    """

    wind_mps: float = 45.0
    min_reduction: float = 0.5
    min_flutter_speed_mps: float = 70.0
    max_power_hp: float = 20.0
    max_rms_power_hp: float | None = None
    stroke_m: float | None = None
    velocity_mps: float | None = None
    peak_factor: float = 4.0
    max_sigma_dt_over_t0: float | None = None
    u_max_mps: float = 300.0

    def resolved(self) -> Constraints:
        """A copy with the defaults taken from the tendon parameter file, validated."""
        td = _tendon_defaults()
        c = replace(
            self,
            stroke_m=float(td["stroke_m"]) if self.stroke_m is None else self.stroke_m,
            velocity_mps=float(td["velocity_mps"])
            if self.velocity_mps is None
            else self.velocity_mps,
        )
        if c.max_sigma_dt_over_t0 is None and _positive(c.peak_factor):
            c = replace(c, max_sigma_dt_over_t0=float(td["slack_fraction"]) / c.peak_factor)
        c.validate()
        return c

    def validate(self) -> None:
        """Raise ValueError (one line naming the value) for a meaningless constraint."""
        checks = (
            ("wind_mps", "design wind (m/s) must be > 0", _positive(self.wind_mps)),
            (
                "min_reduction",
                "minimum reduction must be a fraction in [0, 1)",
                _finite(self.min_reduction) and 0.0 <= self.min_reduction < 1.0,
            ),
            (
                "min_flutter_speed_mps",
                "minimum flutter speed (m/s) must be >= 0 and below the "
                f"flutter search limit {self.u_max_mps:g} m/s",
                _finite(self.min_flutter_speed_mps)
                and 0.0 <= self.min_flutter_speed_mps < self.u_max_mps,
            ),
            ("max_power_hp", "maximum mean power (hp) must be > 0", _positive(self.max_power_hp)),
            (
                "max_rms_power_hp",
                "maximum RMS power (hp) must be > 0",
                self.max_rms_power_hp is None or _positive(self.max_rms_power_hp),
            ),
            ("stroke_m", "ram stroke limit (m) must be > 0", _positive(self.stroke_m)),
            ("velocity_mps", "ram velocity limit (m/s) must be > 0", _positive(self.velocity_mps)),
            (
                "peak_factor",
                "peak factor must be >= 1",
                _finite(self.peak_factor) and self.peak_factor >= 1.0,
            ),
            (
                "max_sigma_dt_over_t0",
                "sigma_dT / T0 limit must be in (0, 1]",
                _positive(self.max_sigma_dt_over_t0) and self.max_sigma_dt_over_t0 <= 1.0,
            ),
            ("u_max_mps", "flutter search limit (m/s) must be > 0", _positive(self.u_max_mps)),
        )
        for name, what, ok in checks:
            if not ok:
                raise ValueError(f"{what}, got {name} = {getattr(self, name)!r}")


def _finite(v: Any) -> TypeGuard[float]:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _positive(v: Any) -> TypeGuard[float]:
    return _finite(v) and v > 0.0


@dataclass(frozen=True)
class DesignGrid:
    """The searched gains: eps geometric in eps_range, |tau| geometric in tau_range (tau's
    sign per eq 135: >= 0 for acceleration and velocity, <= 0 for displacement)."""

    n_eps: int = 40
    n_tau: int = 50
    eps_range: tuple[float, float] = (0.01, 2.0)
    tau_range: tuple[float, float] = (1e-3, 30.0)

    def validate(self) -> None:
        """Raise ValueError (one line) for an empty or non-positive grid."""
        if self.n_eps < 1 or self.n_tau < 1:
            raise ValueError(f"grid needs n_eps, n_tau >= 1, got {self.n_eps}, {self.n_tau}")
        for name, (lo, hi) in (("eps", self.eps_range), ("|tau|", self.tau_range)):
            if not (_positive(lo) and _positive(hi) and lo <= hi):
                raise ValueError(f"{name} range must be 0 < lo <= hi, got {lo}:{hi}")

    def gains(self, sensor: str) -> tuple[np.ndarray, np.ndarray]:
        """Flattened (eps, tau) arrays of the grid for `sensor`."""
        e = np.geomspace(*self.eps_range, self.n_eps)
        t = np.geomspace(*self.tau_range, self.n_tau)
        if sensor == "displacement":
            t = -t
        E, T = np.meshgrid(e, t, indexing="ij")
        return E.ravel(), T.ravel()


# ---- evaluation ----
def uncontrolled(bridge: Bridge, c: Constraints) -> dict[str, Any]:
    """sigma_Z0 at the design wind and the uncontrolled flutter speed (m, m/s)."""
    r0 = response(bridge, c.wind_mps)
    f0 = flutter(bridge, u_max_mps=c.u_max_mps)
    return {
        "sigma_z_m": r0.sigma_z_m,
        "flutter_speed_mps": f0.flutter_speed_mps,
        "stable": r0.stable,
    }


def evaluate(
    bridge: Bridge,
    sensor: str,
    eps: np.ndarray,
    tau: np.ndarray,
    c: Constraints,
    sigma_z0_m: float,
) -> dict[str, np.ndarray]:
    """Every grid law's metrics and constraint margins (vectorized).

    Margins are >= 0 where a constraint holds, as fractions of its limit; 'flutter' is +inf
    when there is no flutter up to u_max_mps. reduction is against sigma_z0_m (m).
    """
    eps = np.asarray(eps, dtype=float)
    tau = np.asarray(tau, dtype=float)
    rb = response_batch(bridge, c.wind_mps, sensor, eps, tau)
    fb = flutter_batch(bridge, sensor, eps, tau, u_max_mps=c.u_max_mps)
    out: dict[str, np.ndarray] = {k: v for k, v in rb.items()}
    out.update(sensor=np.full(eps.size, sensor), eps=eps, tau=tau)
    speed = np.where(np.isnan(fb.flutter_speed_mps), np.inf, fb.flutter_speed_mps)
    out["flutter_speed_mps"] = speed
    out["flutter_within_data"] = fb.within_data
    out["reduction"] = 1.0 - rb["sigma_z_m"] / sigma_z0_m
    out["eq135"] = np.array(
        [_eq135(bridge, sensor, e, t) for e, t in zip(eps, tau, strict=True)], dtype=bool
    )
    margins(out, c)
    return out


def _eq135(bridge: Bridge, sensor: str, eps: float, tau: float) -> bool:
    """eq 135 by the tendon controller's own check (bridge_controller.safety)."""
    r1, r0 = servo_gains(bridge, sensor, eps, tau)
    try:
        check_gains_stable(sensor, r1, r0, bridge.omega_f_radps)
    except ValueError:
        return False
    return True


def margins(d: dict[str, np.ndarray], c: Constraints) -> None:
    """Add 'margin_<constraint>' arrays and 'feasible', 'admissible' to the metrics d."""
    slack = c.max_sigma_dt_over_t0
    assert c.stroke_m is not None and c.velocity_mps is not None and slack is not None, (
        "margins needs resolved constraints (Constraints.resolved)"
    )
    with np.errstate(invalid="ignore"):
        k = c.peak_factor
        m = {
            # pass/fail: +inf or -inf (an unstable law has no other metric: NaN -> -inf)
            "stability": np.where(d["eq135"] & d["stable"], np.inf, -np.inf),
            "reduction": d["reduction"] - c.min_reduction,
            "flutter": (d["flutter_speed_mps"] - c.min_flutter_speed_mps)
            / max(c.min_flutter_speed_mps, 1e-9),
            "power": 1.0 - d["mean_power_w"] / hp_to_watts(c.max_power_hp),
            "rms_power": np.full(d["mean_power_w"].shape, np.inf)
            if c.max_rms_power_hp is None
            else 1.0 - d["rms_power_w"] / hp_to_watts(c.max_rms_power_hp),
            "stroke": 1.0 - k * d["sigma_ram_m"] / c.stroke_m,
            "velocity": 1.0 - k * d["sigma_ram_rate_mps"] / c.velocity_mps,
            "slack": 1.0 - d["max_sigma_dT_over_T0"] / slack,
        }
        for name, v in m.items():
            v = np.asarray(v, dtype=float)
            d[f"margin_{name}"] = np.where(np.isnan(v), -np.inf, v)  # NaN: unstable
        d["feasible"] = np.all([d[f"margin_{n}"] >= 0.0 for n in CONSTRAINTS], axis=0)
        d["admissible"] = np.all([d[f"margin_{n}"] >= 0.0 for n in ADMISSIBLE], axis=0)


def _concat(tables: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {k: np.concatenate([t[k] for t in tables]) for k in tables[0]}


def pareto_front(reduction: np.ndarray, power_w: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated points (max reduction, min power), by increasing power."""
    order = np.lexsort((-reduction, power_w))
    best = -np.inf
    keep = []
    for i in order:
        if reduction[i] > best:
            keep.append(int(i))
            best = reduction[i]
    return np.array(keep, dtype=int)


def binding_constraint(d: dict[str, np.ndarray]) -> tuple[str, str]:
    """(name, one-line reason) of the constraint that leaves nothing feasible.

    The constraint whose relaxation alone admits a law, the one closest to its limit among
    those; else the constraint that the most laws violate.
    """
    names = list(CONSTRAINTS)
    ok = {n: d[f"margin_{n}"] >= 0.0 for n in names}
    best: tuple[float, str, int] | None = None
    for n in names:
        others = np.all([ok[o] for o in names if o != n], axis=0)
        if others.any():
            idx = np.nonzero(others)[0]
            j = int(idx[np.argmax(d[f"margin_{n}"][idx])])
            cand = (float(d[f"margin_{n}"][j]), n, j)
            if best is None or cand[0] > best[0]:
                best = cand
    if best is not None:
        _, n, j = best
        return n, f"{n} is binding: {_describe_violation(d, n, j)}"
    counts = {n: int((~ok[n]).sum()) for n in names}
    n = max(counts, key=counts.__getitem__)
    return n, (
        f"no law meets even all but one constraint; {n} is violated by "
        f"{counts[n]} of {d['eps'].size} laws"
    )


def _describe_violation(d: dict[str, np.ndarray], n: str, j: int) -> str:
    s = f"{d['sensor'][j]} eps={d['eps'][j]:.4g} tau={d['tau'][j]:.4g}"
    v = {
        "stability": "is unstable at the design wind",
        "reduction": f"reduces sigma_Z by only {100 * d['reduction'][j]:.1f} %",
        "flutter": f"flutters at {d['flutter_speed_mps'][j]:.1f} m/s",
        "power": f"needs {watts_to_hp(d['mean_power_w'][j]):.3g} hp",
        "rms_power": f"has RMS power {watts_to_hp(d['rms_power_w'][j]):.3g} hp",
        "stroke": f"has ram RMS {1000 * d['sigma_ram_m'][j]:.1f} mm",
        "velocity": f"has ram velocity RMS {d['sigma_ram_rate_mps'][j]:.3g} m/s",
        "slack": f"has sigma_dT/T0 = {d['max_sigma_dT_over_T0'][j]:.3f}",
    }[n]
    return f"the best law meeting all the others ({s}) {v}"


# ---- the chosen law, checked by the scalar analysis ---------------------------------------------
@dataclass
class Design:
    """One control law and its analysis at the design wind (units in the names)."""

    sensor: str
    eps: float
    tau: float
    sigma_z_m: float
    reduction: float
    flutter_speed_mps: float | None  # None: no flutter up to the search limit
    flutter_within_data: bool
    mean_power_w: float
    mean_power_hp: float
    rms_power_w: float
    peak_power_w: float
    sigma_ram_m: float
    sigma_ram_rate_mps: float
    max_sigma_dT_over_T0: float
    margins: dict[str, float] = field(default_factory=dict)
    feasible: bool = False

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return asdict(self)


def analyse_design(
    bridge: Bridge, sensor: str, eps: float, tau: float, c: Constraints, sigma_z0_m: float
) -> Design:
    """A law's metrics from the scalar `response` and `flutter` (not the batch)."""
    r = response(bridge, c.wind_mps, sensor, eps, tau)
    f = flutter(bridge, sensor, eps, tau, u_max_mps=c.u_max_mps)
    speed = f.flutter_speed_mps
    d = {
        k: np.array([getattr(r, k)])
        for k in (
            "sigma_z_m",
            "mean_power_w",
            "rms_power_w",
            "sigma_ram_m",
            "sigma_ram_rate_mps",
            "max_sigma_dT_over_T0",
        )
    }
    d.update(
        stable=np.array([r.stable]),
        eq135=np.array([_eq135(bridge, sensor, eps, tau)]),
        reduction=np.array([1.0 - r.sigma_z_m / sigma_z0_m]),
        flutter_speed_mps=np.array([math.inf if speed is None else speed]),
    )
    margins(d, c)
    return Design(
        sensor=sensor,
        eps=float(eps),
        tau=float(tau),
        sigma_z_m=r.sigma_z_m,
        reduction=float(d["reduction"][0]),
        flutter_speed_mps=speed,
        flutter_within_data=f.within_data,
        mean_power_w=r.mean_power_w,
        mean_power_hp=watts_to_hp(r.mean_power_w),
        rms_power_w=r.rms_power_w,
        peak_power_w=r.peak_power_w,
        sigma_ram_m=r.sigma_ram_m,
        sigma_ram_rate_mps=r.sigma_ram_rate_mps,
        max_sigma_dT_over_T0=r.max_sigma_dT_over_T0,
        margins={n: float(d[f"margin_{n}"][0]) for n in CONSTRAINTS},
        feasible=bool(d["feasible"][0]),
    )


# ---- uncertainty box ----
#: Why the box's default ranges are what they are.
BOX_REASONS: dict[str, str] = {
    "zeta_f": "J_f is reconstructed (lost in the OCR; 0.01 'a usual damping ratio'): measured "
    "torsional damping of steel decks spans about 0.5-2 %",
    "a2_slope_factor": "A2*(Ur) is reconstructed as a line through one point (the flutter "
    "point) with an assumed zero at Ur = 2.5; its slope is +-25 %",
    "stay_stiffness_factor": "E0 A0 / l0 uses a reconstructed l0 and phi (public geometry) and "
    "the bare-steel modulus, which sag lowers: +-10 %",
}


@dataclass(frozen=True)
class UncertaintyBox:
    """Ranges of the reconstructed quantities (BOX_REASONS): J_f, a factor on the A2* column
    of the flutter-derivative table (the reconstruction's slope, its zero at Ur = 2.5 kept)
    and a factor on the stays' axial stiffness E0 A0 / l0 (the with-stays frequencies w_g, w_f
    are the thesis's and are kept; the control coupling Gamma and dT change). samples:
    interior points (Latin hypercube, fixed seed) besides the 8 corners."""

    zeta_f: tuple[float, float] = (0.005, 0.02)
    a2_slope_factor: tuple[float, float] = (0.75, 1.25)
    stay_stiffness_factor: tuple[float, float] = (0.9, 1.1)
    samples: int = 8
    seed: int = 18

    def validate(self) -> None:
        """Raise ValueError (one line) for an empty or non-physical range."""
        for name in ("zeta_f", "a2_slope_factor", "stay_stiffness_factor"):
            lo, hi = getattr(self, name)
            if not (_positive(lo) and _finite(hi) and lo <= hi):
                raise ValueError(f"uncertainty range {name} must be 0 < lo <= hi, got {lo}:{hi}")
        if self.zeta_f[1] >= 1.0:
            raise ValueError(f"uncertainty range zeta_f must lie below 1, got {self.zeta_f}")
        if self.samples < 0:
            raise ValueError(f"interior samples must be >= 0, got {self.samples}")

    def points(self) -> list[dict[str, float]]:
        """Corners first (the extremes), then the interior samples."""
        names = ("zeta_f", "a2_slope_factor", "stay_stiffness_factor")
        out = []
        for k in range(8):
            out.append({n: getattr(self, n)[(k >> i) & 1] for i, n in enumerate(names)})
        rng = np.random.default_rng(self.seed)
        n = self.samples
        strata = {name: rng.permutation(n) for name in names}  # Latin hypercube
        for i in range(n):
            p = {}
            for name in names:
                lo, hi = getattr(self, name)
                p[name] = lo + (hi - lo) * (strata[name][i] + float(rng.random())) / n
            out.append(p)
        return out


def perturbed(bridge: Bridge, point: dict[str, float]) -> Bridge:
    """The bridge at a box point (J_f set, the A2* column and the stay modulus scaled)."""
    fd = bridge.flutter_derivatives
    vals = np.asarray(fd.values, dtype=float).copy()
    vals[:, DERIVATIVE_NAMES.index("A2")] *= point["a2_slope_factor"]
    table = FlutterDerivatives(
        fd.ur, tuple(map(tuple, vals)), f"{fd.source} (A2* x {point['a2_slope_factor']:g})"
    )
    return replace(
        bridge,
        zeta_f=point["zeta_f"],
        stay_modulus_pa=bridge.stay_modulus_pa * point["stay_stiffness_factor"],
        flutter_derivatives=table,
    )


def box_worst_case(
    bridge: Bridge,
    table: dict[str, np.ndarray],
    c: Constraints,
    box: UncertaintyBox,
    sigma_z0_m: float,
    prune: bool = False,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Worst case of the laws in `table` (arrays sensor, eps, tau) over the box's points.

    Reduction is measured against the NOMINAL sigma_z0_m (m): the target is an absolute
    sigma_Z, and at some box points the uncontrolled bridge itself flutters below the design
    wind. Returns per law: worst margin per constraint ('worst_margin_<n>'), the box point
    index where it occurs ('worst_point_<n>'), 'worst_mean_power_w', 'robust' (feasible at
    every point) and, with prune=True (laws dropped at their first infeasible point, for the
    robust search), 'first_failure' (the constraint of most negative margin there, '' if none).
    """
    pts = box.points()
    n = table["eps"].size
    worst = {f"worst_margin_{k}": np.full(n, np.inf) for k in CONSTRAINTS}
    where = {f"worst_point_{k}": np.full(n, -1, dtype=int) for k in CONSTRAINTS}
    worst_power = np.full(n, -np.inf)
    alive = np.ones(n, dtype=bool)
    first = np.full(n, "", dtype=object)
    for ip, pt in enumerate(pts):
        if progress is not None:
            progress(
                f"uncertainty box point {ip + 1}/{len(pts)}: {alive.sum()} laws "
                f"(J_f {pt['zeta_f']:.4g}, A2* x {pt['a2_slope_factor']:.3g}, "
                f"stays x {pt['stay_stiffness_factor']:.3g})"
            )
        pb = perturbed(bridge, pt)
        for sensor in np.unique(table["sensor"][alive]):
            idx = np.nonzero(alive & (table["sensor"] == sensor))[0]
            ev = evaluate(pb, str(sensor), table["eps"][idx], table["tau"][idx], c, sigma_z0_m)
            for k in CONSTRAINTS:
                m = ev[f"margin_{k}"]
                wm, wp = worst[f"worst_margin_{k}"], where[f"worst_point_{k}"]
                lower = m < wm[idx]
                wm[idx] = np.where(lower, m, wm[idx])
                wp[idx] = np.where(lower, ip, wp[idx])
            worst_power[idx] = np.maximum(
                worst_power[idx], np.where(np.isnan(ev["mean_power_w"]), np.inf, ev["mean_power_w"])
            )
            if prune:
                bad = ~ev["feasible"]
                ms = np.stack([ev[f"margin_{k}"] for k in CONSTRAINTS])
                first[idx[bad]] = np.array(CONSTRAINTS)[np.argmin(ms[:, bad], axis=0)]
                alive[idx[bad]] = False
    robust = np.all([worst[f"worst_margin_{k}"] >= 0.0 for k in CONSTRAINTS], axis=0) & alive
    return {
        **worst,
        **where,
        "worst_mean_power_w": worst_power,
        "robust": robust,
        "first_failure": first,
        "points": pts,
    }


def _worst_summary(wc: dict[str, Any], j: int) -> dict[str, Any]:
    """The worst margin per constraint of law j, with the box point where it occurs."""
    pts = wc["points"]
    return {
        k: {
            "worst_margin": float(wc[f"worst_margin_{k}"][j]),
            "at": pts[int(wc[f"worst_point_{k}"][j])] if wc[f"worst_point_{k}"][j] >= 0 else None,
        }
        for k in CONSTRAINTS
    }


def _binding_under_uncertainty(summary: dict[str, Any]) -> tuple[str, str]:
    """(constraint, sentence): the most violated over the box, else the nearest its limit."""
    name = min(summary, key=lambda k: summary[k]["worst_margin"])
    m = summary[name]["worst_margin"]
    at = summary[name]["at"] or {}
    where = ", ".join(f"{k} = {v:.4g}" for k, v in at.items())
    if m < 0:
        return name, f"the uncertainty makes {name} binding: violated (margin {m:+.3g}) at {where}"
    return name, f"{name} is the binding constraint over the box (worst margin {m:+.3g} at {where})"


# ---- the search ----
@dataclass
class DesignResult:
    """Outcome of `search`: the JSON-ready report and the evaluated grid (for the figure)."""

    report: dict[str, Any]
    table: dict[str, np.ndarray]
    chosen: Design | None
    robust: Design | None


def _front_points(table: dict[str, np.ndarray], sensor: str) -> list[int]:
    idx = np.nonzero(table["admissible"] & (table["sensor"] == sensor))[0]
    if idx.size == 0:
        return []
    f = pareto_front(table["reduction"][idx], table["mean_power_w"][idx])
    return [int(i) for i in idx[f]]


def _row(table: dict[str, np.ndarray], i: int) -> dict[str, Any]:
    keys = (
        "eps",
        "tau",
        "reduction",
        "sigma_z_m",
        "mean_power_w",
        "rms_power_w",
        "flutter_speed_mps",
        "sigma_ram_m",
        "sigma_ram_rate_mps",
        "max_sigma_dT_over_T0",
    )
    d: dict[str, Any] = {k: float(table[k][i]) for k in keys}
    d["mean_power_hp"] = watts_to_hp(d["mean_power_w"])
    if math.isinf(d["flutter_speed_mps"]):
        d["flutter_speed_mps"] = None
    return d


def thesis_marks(
    bridge: Bridge,
    table: dict[str, np.ndarray],
    fronts: dict[str, list[int]],
    c: Constraints,
    sigma_z0_m: float,
    sensors: tuple[str, ...],
) -> list[dict[str, Any]]:
    """The thesis's gains (figures 15-18 legends) against each sensor's front."""
    out = []
    for sensor, eps, tau in FIG15_GAINS.get(bridge.name, ()):
        if sensor not in sensors:
            continue
        d = analyse_design(bridge, sensor, eps, tau, c, sigma_z0_m)
        entry: dict[str, Any] = {
            "sensor": sensor,
            "eps": eps,
            "tau": tau,
            "reduction": d.reduction,
            "mean_power_w": d.mean_power_w,
            "flutter_speed_mps": d.flutter_speed_mps,
            "violates": [k for k, m in d.margins.items() if m < 0],
        }
        f = fronts.get(sensor, [])
        r_f = table["reduction"][f] if f else np.zeros(0)
        p_f = table["mean_power_w"][f] if f else np.zeros(0)
        reach = r_f >= d.reduction
        entry["power_excess_w"] = float(d.mean_power_w - p_f[reach].min()) if reach.any() else None
        cheaper = p_f <= d.mean_power_w
        entry["reduction_shortfall"] = (
            float(r_f[cheaper].max() - d.reduction) if cheaper.any() else None
        )
        dominated = bool(np.any(reach & cheaper & ((r_f > d.reduction) | (p_f < d.mean_power_w))))
        entry["on_front"] = not dominated if f else None
        if not f:
            entry["position"] = f"no admissible {sensor} law on the grid to compare with"
        elif dominated:
            entry["position"] = (
                f"dominated: the front reaches its reduction for "
                f"{entry['power_excess_w']:.4g} W less "
                f"({100 * entry['power_excess_w'] / d.mean_power_w:.0f} % of its "
                f"{d.mean_power_w:.4g} W), or {100 * entry['reduction_shortfall']:.1f} "
                "points more reduction for its power"
            )
        else:
            entry["position"] = "on the front (no admissible grid law is better in both)"
        if entry["violates"]:
            entry["position"] += f"; violates {', '.join(entry['violates'])}"
        out.append(entry)
    return out


def grid_edge(grid: DesignGrid, d: Design) -> list[str]:
    """Which ends of the searched ranges the law sits on (e.g. ['|tau| = 30 (upper end)'])."""
    out = []
    for name, v, (lo, hi), n in (
        ("eps", d.eps, grid.eps_range, grid.n_eps),
        ("|tau|", abs(d.tau), grid.tau_range, grid.n_tau),
    ):
        if n > 1 and math.isclose(v, hi, rel_tol=1e-9):
            out.append(f"{name} = {hi:g} (upper end)")
        elif n > 1 and math.isclose(v, lo, rel_tol=1e-9):
            out.append(f"{name} = {lo:g} (lower end)")
    return out


def search(
    bridge: Bridge,
    constraints: Constraints,
    sensors: tuple[str, ...] = DESIGN_SENSORS,
    grid: DesignGrid | None = None,
    box: UncertaintyBox | None = None,
    robust: bool = False,
    progress: Progress | None = None,
) -> DesignResult:
    """Search sensor, eps and tau for the feasible law of least mean power (see module doc).

    Raises ValueError (one line) for bad constraints, sensors or grid, and when the
    uncontrolled bridge is unstable at the design wind (no sigma_Z0 to reduce).
    """
    say = progress or (lambda _m: None)
    c = constraints.resolved()
    grid = grid or DesignGrid()
    grid.validate()
    box = box or UncertaintyBox()
    box.validate()
    if not sensors:
        raise ValueError("no sensor given: name at least one of " + ", ".join(DESIGN_SENSORS))
    for s in sensors:
        if s not in DESIGN_SENSORS:
            raise ValueError(f"unknown sensor {s!r}: expected some of {', '.join(DESIGN_SENSORS)}")
    base = uncontrolled(bridge, c)
    if not base["stable"]:
        raise ValueError(
            f"the uncontrolled bridge is unstable at the design wind {c.wind_mps:g} m/s "
            f"(it flutters at {base['flutter_speed_mps']:.2f} m/s): no sigma_Z0 to reduce; "
            "choose a lower --wind"
        )
    s0 = base["sigma_z_m"]
    t_start = time.perf_counter()
    tables = []
    for s in sensors:
        eps, tau = grid.gains(s)
        say(f"evaluating {eps.size} {s} laws at {c.wind_mps:g} m/s")
        tables.append(evaluate(bridge, s, eps, tau, c, s0))
    t_eval = time.perf_counter() - t_start
    table = _concat(tables)
    n = table["eps"].size
    fronts = {s: _front_points(table, s) for s in sensors}
    chosen = None
    feas = np.nonzero(table["feasible"])[0]
    for i in feas[np.argsort(table["mean_power_w"][feas])]:
        d = analyse_design(
            bridge, str(table["sensor"][i]), float(table["eps"][i]), float(table["tau"][i]), c, s0
        )
        if d.feasible:  # the scalar analysis agrees (it may not within rounding of a limit)
            chosen = d
            break
    report: dict[str, Any] = {
        "bridge": bridge.name,
        "constraints": asdict(c),
        "sensors": list(sensors),
        "grid": {**asdict(grid), "laws_per_sensor": grid.n_eps * grid.n_tau},
        "uncontrolled": base,
        "timing": {"laws": n, "evaluate_s": t_eval, "laws_per_s": n / t_eval},
        "feasible_count": int(feas.size),
        "admissible_count": int(table["admissible"].sum()),
    }
    if chosen is not None:
        report["design"] = chosen.to_dict()
        bind = min(chosen.margins, key=chosen.margins.__getitem__)
        report["binding_constraint"] = bind
        report["message"] = one_line_summary(chosen, c)
        edge = grid_edge(grid, chosen)
        report["grid_edge"] = edge
        if edge:
            report["message"] += (
                f"; on the grid's edge ({', '.join(edge)}): the optimum may lie beyond "
                "the searched range"
            )
    else:
        report["design"] = None
        name, why = binding_constraint(table)
        report["binding_constraint"] = name
        report["message"] = f"no feasible law among {n}: {why}"
    report["fronts"] = {s: [_row(table, i) for i in f] for s, f in fronts.items()}
    report["thesis_gains"] = thesis_marks(bridge, table, fronts, c, s0, tuple(sensors))
    unc: dict[str, Any] = {
        "box": {k: v for k, v in asdict(box).items()},
        "reasons": BOX_REASONS,
        "points": len(box.points()),
        "reduction_reference": "nominal sigma_Z0",
    }
    robust_design = None
    if chosen is not None:
        say("worst case of the chosen law over the uncertainty box")
        one = {
            "sensor": np.array([chosen.sensor]),
            "eps": np.array([chosen.eps]),
            "tau": np.array([chosen.tau]),
        }
        wc = box_worst_case(bridge, one, c, box, s0)
        summ = _worst_summary(wc, 0)
        name, why = _binding_under_uncertainty(summ)
        unc.update(
            design_worst_case=summ,
            design_robust=bool(wc["robust"][0]),
            design_worst_mean_power_w=float(wc["worst_mean_power_w"][0]),
            binding=name,
            message=why,
        )
    if robust:
        robust_design, rob = _robust_search(bridge, table, c, box, s0, say)
        unc["robust_search"] = rob
    report["uncertainty"] = unc
    return DesignResult(report, table, chosen, robust_design)


def _robust_search(
    bridge: Bridge,
    table: dict[str, np.ndarray],
    c: Constraints,
    box: UncertaintyBox,
    s0: float,
    say: Progress,
) -> tuple[Design | None, dict[str, Any]]:
    """Least worst-case-power law feasible at every box point (candidates: the nominal
    feasible laws, since the nominal bridge is inside the box)."""
    idx = np.nonzero(table["feasible"])[0]
    out: dict[str, Any] = {"candidates": int(idx.size)}
    if idx.size == 0:
        out.update(design=None, message="no nominal feasible law to test over the box")
        return None, out
    sub = {k: table[k][idx] for k in ("sensor", "eps", "tau")}
    t0 = time.perf_counter()
    wc = box_worst_case(bridge, sub, c, box, s0, prune=True, progress=say)
    out["evaluate_s"] = time.perf_counter() - t0
    ok = np.nonzero(wc["robust"])[0]
    out["robust_count"] = int(ok.size)
    if ok.size == 0:
        fails = [f for f in wc["first_failure"] if f]
        name = max(set(fails), key=fails.count)
        out.update(
            design=None,
            binding=name,
            message=f"no law meets the constraints over the whole box: the uncertainty "
            f"makes {name} binding ({fails.count(name)} of {idx.size} nominal "
            "feasible laws fail it first)",
        )
        return None, out
    j = int(ok[np.argmin(wc["worst_mean_power_w"][ok])])
    d = analyse_design(
        bridge, str(sub["sensor"][j]), float(sub["eps"][j]), float(sub["tau"][j]), c, s0
    )
    summ = _worst_summary(wc, j)
    name, why = _binding_under_uncertainty(summ)
    out.update(
        design=d.to_dict(),
        worst_case=summ,
        worst_mean_power_w=float(wc["worst_mean_power_w"][j]),
        binding=name,
        message=f"robust: {one_line_summary(d, c)}; {why}",
    )
    return d, out


def one_line_summary(d: Design, c: Constraints) -> str:
    fl = (
        f"no flutter up to {c.u_max_mps:g} m/s"
        if d.flutter_speed_mps is None
        else f"flutter at {d.flutter_speed_mps:.1f} m/s"
        + ("" if d.flutter_within_data else " (beyond the derivative data, extrapolated)")
    )
    return (
        f"{d.sensor} eps = {d.eps:.4g}, tau = {d.tau:.4g}: sigma_Z {d.sigma_z_m:.4g} m "
        f"({100 * d.reduction:.1f} % less) at {c.wind_mps:g} m/s, {fl}, mean power "
        f"{d.mean_power_w:.4g} W ({d.mean_power_hp:.3g} hp, RMS {d.rms_power_w:.4g} W), "
        f"ram RMS {1000 * d.sigma_ram_m:.2f} mm"
    )


# ---- from design to run ----
def law_parameters(d: Design, c: Constraints) -> dict[str, Any]:
    """The tendon node parameters of the law itself (bridge_controller.schema names): sensor,
    gains, the hardware limits it was designed for, active from the start."""
    assert c.stroke_m is not None and c.velocity_mps is not None, "constraints not resolved"
    return {
        "sensor": d.sensor,
        "gain_form": "nondimensional",
        "eps": float(d.eps),
        "tau": float(d.tau),
        "stroke_m": float(c.stroke_m),
        "velocity_mps": float(c.velocity_mps),
        "auto_activate": True,
    }


def tendon_parameters(bridge: Bridge, d: Design, c: Constraints) -> dict[str, Any]:
    """The law's tendon parameters on `bridge` (its derived w_f and stay data added), validated
    by bridge_controller.params.config_from_params (ranges and eq 135)."""
    values = {**node_parameters(TENDON, derive(bridge)), **law_parameters(d, c)}
    config_from_params(values)
    return values


# ---- the figure ----
def front_figure(result: DesignResult, path: str | Path) -> Path:
    """PNG of reduction against mean power per sensor: admissible laws, fronts, the thesis's
    gains, the chosen (and robust) law and the two constraint lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rep, t = result.report, result.table
    c = rep["constraints"]
    colors = {"acceleration": "tab:blue", "velocity": "tab:orange", "displacement": "tab:green"}
    fig, ax = plt.subplots(figsize=(7.5, 5.2))
    for s in rep["sensors"]:
        m = t["admissible"] & (t["sensor"] == s)
        ax.scatter(
            100 * t["reduction"][m],
            watts_to_hp(t["mean_power_w"][m]),
            s=3,
            color=colors[s],
            alpha=0.15,
        )
        f = rep["fronts"][s]
        ax.plot(
            [100 * p["reduction"] for p in f],
            [p["mean_power_hp"] for p in f],
            color=colors[s],
            lw=1.6,
            label=f"{s} front ({len(f)} laws)",
        )
    for mk in rep["thesis_gains"]:
        ax.scatter(
            100 * mk["reduction"],
            watts_to_hp(mk["mean_power_w"]),
            marker="*",
            s=160,
            color=colors[mk["sensor"]],
            edgecolor="k",
            zorder=5,
        )
        ax.annotate(
            f"thesis {mk['sensor'][:4]}. eps={mk['eps']:g} tau={mk['tau']:g}",
            (100 * mk["reduction"], watts_to_hp(mk["mean_power_w"])),
            fontsize=7,
            xytext=(4, 4),
            textcoords="offset points",
        )
    for d, mark, lab in ((result.chosen, "o", "chosen"), (result.robust, "s", "robust")):
        if d is not None:
            ax.scatter(
                100 * d.reduction,
                d.mean_power_hp,
                marker=mark,
                s=120,
                facecolor="none",
                edgecolor="k",
                lw=2,
                zorder=6,
                label=f"{lab}: {d.sensor} eps={d.eps:.3g} tau={d.tau:.3g}",
            )
    ax.axvline(100 * c["min_reduction"], color="k", ls="--", lw=0.8)
    ax.axhline(c["max_power_hp"], color="k", ls=":", lw=0.8)
    ax.set_yscale("symlog", linthresh=1e-2)
    ax.set_xlabel(f"reduction of sigma_Z(l/2) at {c['wind_mps']:g} m/s (%)")
    ax.set_ylabel("mean power, 4 cables (hp)")
    ax.set_title(
        f"{rep['bridge']}: reduction against mean power (flutter >= "
        f"{c['min_flutter_speed_mps']:g} m/s, rams and stays within limits)",
        fontsize=9,
    )
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p

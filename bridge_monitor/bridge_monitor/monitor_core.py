"""The monitor's logic without ROS: inputs in, status and diagnostics out (issue 6 item 4).

`MonitorCore` holds the running statistics (sigma_Z both sides, mean wind), the tendon power
monitor, the streaming SSI identifier and the flutter predictor, and turns them into a status
record (the fields of bridge_msgs/MonitorStatus, as a dict) and diagnostic entries (name,
level, message, key values) with the levels of diagnostic_msgs/DiagnosticStatus: OK, WARN,
ERROR, STALE. The monitor node only converts messages to these calls and back.

Signs: inputs are REP-103 (z up) as in the messages; the statistics do not depend on the sign.
Times are the samples' stamps (s), so replaying a bag gives the same result as the live run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bridge_monitor.identification import IdentificationResult, SSIConfig, StreamingIdentifier
from bridge_monitor.power import CABLES, PowerMonitor
from bridge_monitor.prediction import FlutterPrediction, FlutterPredictor
from bridge_monitor.running_stats import SlidingWindowStats

OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR", STALE: "STALE"}


@dataclass
class MonitorConfig:
    """Monitor settings (SI units).

    Attributes:
        expected_hz: expected bending / torsion natural frequencies (Hz), from the preset.
        deck_rate_hz: sample rate of the deck topic (Hz), the identifier's input rate.
        window_s: sliding window of statistics and identification (s).
        identify_period_s: time between identification updates (s of sample time).
        target_fs_hz: decimated rate of the identification (Hz).
        sigma_z_warn_m, sigma_z_error_m: limits on max(sigma_z_left, sigma_z_right) (m).
        hurwitz_warn: WARN below this normalized Hurwitz margin (ERROR at <= 0).
        flutter_warn_fraction: WARN when the mean wind exceeds this fraction of the
            predicted flutter speed (ERROR above 1).
        stale_timeout_s: an input older than this (wall or sample time of the caller) is STALE.
        min_fill_fraction: identification starts when this fraction of the window is filled.
    """

    expected_hz: dict[str, float]
    deck_rate_hz: float = 200.0
    window_s: float = 600.0
    identify_period_s: float = 1.0
    target_fs_hz: float = 10.0
    sigma_z_warn_m: float = 0.3
    sigma_z_error_m: float = 0.6
    hurwitz_warn: float = 0.02
    flutter_warn_fraction: float = 0.85
    stale_timeout_s: float = 2.0
    min_fill_fraction: float = 0.5

    def validate(self) -> None:
        """Raise ValueError naming the first inconsistent setting."""
        checks = [
            (self.deck_rate_hz > 0, "deck_rate_hz must be > 0"),
            (self.window_s > 0, "window_s must be > 0"),
            (self.identify_period_s > 0, "identify_period_s must be > 0"),
            (0 < self.target_fs_hz <= self.deck_rate_hz, "target_fs_hz must be in (0, deck rate]"),
            (0 < self.sigma_z_warn_m <= self.sigma_z_error_m, "need 0 < sigma_z_warn <= error"),
            (0 < self.flutter_warn_fraction <= 1, "flutter_warn_fraction must be in (0, 1]"),
            (self.stale_timeout_s > 0, "stale_timeout_s must be > 0"),
            (0 < self.min_fill_fraction <= 1, "min_fill_fraction must be in (0, 1]"),
            (all(v > 0 for v in self.expected_hz.values()), "expected frequencies must be > 0"),
        ]
        for ok, msg in checks:
            if not ok:
                raise ValueError(msg)


@dataclass
class Diagnostic:
    """One diagnostic entry (diagnostic_msgs/DiagnosticStatus without the ROS types)."""

    name: str
    level: int
    message: str
    values: dict[str, str] = field(default_factory=dict)


class MonitorCore:
    """Running monitor state; feed samples, then call `status()` and `diagnostics()`."""

    def __init__(self, cfg: MonitorConfig) -> None:
        cfg.validate()
        self.cfg = cfg
        self.deck = SlidingWindowStats(cfg.window_s, 2)
        self.wind = SlidingWindowStats(cfg.window_s, 1)
        self.power = PowerMonitor(cfg.window_s, len(CABLES))
        self.ident = StreamingIdentifier(
            cfg.deck_rate_hz,
            SSIConfig(expected_hz=dict(cfg.expected_hz)),
            window_s=cfg.window_s,
            target_fs_hz=cfg.target_fs_hz,
        )
        self.predictor = FlutterPredictor(min_spacing_s=cfg.window_s)
        self.result: IdentificationResult | None = None
        self.prediction: FlutterPrediction = self.predictor.predict()
        self._t_ident = -math.inf
        self._t_first_deck: float | None = None
        self._tension = dict.fromkeys(CABLES, math.nan)
        self._slack_now = dict.fromkeys(CABLES, False)
        self._slack_seen_t = dict.fromkeys(CABLES, -math.inf)
        self._pending: dict[float, dict[str, float]] = {}
        self.last_seen: dict[str, float] = {}

    # -- inputs ----------------------------------------------------------------------------
    def add_deck(self, t_s: float, z_left_m: float, z_right_m: float, now_s: float | None = None):
        """Midspan edge deflections (m) at stamp t_s; runs identification when it is due."""
        self.last_seen["deck"] = t_s if now_s is None else now_s
        self.deck.add(t_s, np.array([z_left_m, z_right_m]))
        if self._t_first_deck is None:
            self._t_first_deck = t_s
        self.ident.add(t_s, np.array([[0.5 * (z_left_m + z_right_m), z_left_m - z_right_m]]))
        if t_s - self._t_ident >= self.cfg.identify_period_s - 1e-9:
            self._t_ident = t_s
            self._identify(t_s)

    def add_wind(self, t_s: float, speed_mps: float, now_s: float | None = None) -> None:
        """Wind speed at deck height (m/s: mean + along-wind fluctuation) at stamp t_s."""
        self.last_seen["wind"] = t_s if now_s is None else now_s
        self.wind.add(t_s, speed_mps)

    def add_anchorage(
        self, cable: str, t_s: float, tension_n: float, slack: bool, now_s: float | None = None
    ) -> None:
        """Stay tension (N) and slack flag of one cable at stamp t_s."""
        self.last_seen[f"anchorage/{cable}"] = t_s if now_s is None else now_s
        self._tension[cable] = tension_n
        self._slack_now[cable] = bool(slack)
        if slack:
            self._slack_seen_t[cable] = t_s

    def add_command(
        self, cable: str, t_s: float, ram_velocity_mps: float, now_s: float | None = None
    ) -> None:
        """Ram velocity (m/s) commanded for the sample stamped t_s; power when all four are in."""
        self.last_seen[f"command/{cable}"] = t_s if now_s is None else now_s
        key = round(t_s, 9)
        row = self._pending.setdefault(key, {})
        row[cable] = ram_velocity_mps
        if len(row) == len(CABLES):
            del self._pending[key]
            tension = np.array([self._tension[c] for c in CABLES])
            if np.all(np.isfinite(tension)):
                vel = np.array([row[c] for c in CABLES])
                self.power.add(t_s, tension, vel)
        # drop rows that will never complete (a missing command, e.g. in realtime mode)
        if len(self._pending) > 64:
            for k in sorted(self._pending)[: len(self._pending) - 64]:
                del self._pending[k]

    def _identify(self, t_s: float) -> None:
        filled = self.ident.n_available / max(1.0, self.cfg.window_s * self.ident.fs_hz)
        if filled < self.cfg.min_fill_fraction:
            return
        try:
            res = self.ident.update()
        except (ValueError, np.linalg.LinAlgError):
            res = None
        self.result = res
        if res is not None and res.torsion_decay_rate is not None and self.wind.count:
            beta_std = res.torsion_decay_rate_std
            if beta_std is not None and math.isfinite(beta_std):
                u = float(self.wind.mean()[0])
                self.predictor.add(t_s, u, res.torsion_decay_rate, beta_std)
        self.prediction = self.predictor.predict()

    # -- outputs ---------------------------------------------------------------------------
    def status(self) -> dict:
        """Fields of bridge_msgs/MonitorStatus (NaN where not computable yet)."""
        nan = math.nan
        sz = self.deck.std() if self.deck.count else np.array([nan, nan])
        ps = self.power.stats()
        r = self.result
        names, f, z, fs, zs = [], [], [], [], []
        if r is not None:
            for kind in ("bending", "torsion"):
                if kind in r.modes:
                    m = r.modes[kind]
                    names.append(kind)
                    f.append(m.frequency_hz)
                    z.append(m.damping_ratio)
                    fs.append(m.frequency_std_hz)
                    zs.append(m.damping_ratio_std)
        p = self.prediction
        filled = 0.0
        if self._t_first_deck is not None:
            filled = self.deck.span_s() + 1.0 / self.cfg.deck_rate_hz
        diags = self.diagnostics()
        # an ERROR outranks STALE (e.g. a slack stay while the window is still filling)
        errors = [d for d in diags if d.level == ERROR]
        worst = errors[0] if errors else max(diags, key=lambda d: d.level)
        return {
            "window_s": self.cfg.window_s,
            "window_filled_s": min(self.cfg.window_s, filled),
            "mean_wind_mps": float(self.wind.mean()[0]) if self.wind.count else nan,
            "sigma_z_left_m": float(sz[0]),
            "sigma_z_right_m": float(sz[1]),
            "cable_ids": list(CABLES),
            "tendon_mean_power_w": ps.mean_w.tolist(),
            "tendon_rms_power_w": ps.rms_w.tolist(),
            "tendon_peak_power_w": ps.peak_w.tolist(),
            "total_mean_power_w": ps.total_mean_w,
            "total_mean_power_hp": ps.total_mean_hp,
            "total_rms_power_w": ps.total_rms_w,
            "total_peak_power_w": ps.total_peak_w,
            "mode_names": names,
            "mode_frequency_hz": f,
            "mode_damping_ratio": z,
            "mode_frequency_std_hz": fs,
            "mode_damping_ratio_std": zs,
            "polynomial_coefficients": [] if r is None or r.polynomial is None
            else r.polynomial.tolist(),
            "zw_margin": nan if r is None or r.zw_margin is None else r.zw_margin,
            "hurwitz_margin": nan if r is None or r.hurwitz_margin is None else r.hurwitz_margin,
            "prediction_valid": p.available,
            "predicted_flutter_speed_mps": p.speed_mps if p.available else nan,
            "predicted_flutter_speed_std_mps": p.speed_std_mps if p.available else nan,
            "level": worst.level,
            "message": f"{worst.name}: {worst.message}",
        }

    def diagnostics(self, now_s: float | None = None) -> list[Diagnostic]:
        """Diagnostic entries: inputs, deck motion, stays, flutter margin.

        now_s: the caller's clock in the unit of the `now_s` given to the inputs (or of the
        stamps); None uses the newest deck stamp.
        """
        cfg = self.cfg
        now = now_s if now_s is not None else self.last_seen.get("deck", -math.inf)
        out = []
        # inputs
        expected = ["deck", "wind"] + [f"anchorage/{c}" for c in CABLES]
        expected += [f"command/{c}" for c in CABLES]
        missing = [k for k in expected if k not in self.last_seen]
        stale = [k for k in expected if k in self.last_seen
                 and now - self.last_seen[k] > cfg.stale_timeout_s]
        if "deck" in missing or "deck" in stale:
            out.append(Diagnostic("inputs", STALE, "no recent deck samples"))
        elif stale:
            out.append(Diagnostic("inputs", STALE, "stale: " + ", ".join(stale)))
        elif missing:
            # commands are absent while the tendons are inactive: say so, not an error
            lvl = WARN if any(not k.startswith("command/") for k in missing) else OK
            out.append(Diagnostic("inputs", lvl, "missing: " + ", ".join(missing)))
        else:
            out.append(Diagnostic("inputs", OK, "all inputs fresh"))
        # deck motion
        if self.deck.count < 2:
            out.append(Diagnostic("deck motion", STALE, "no data"))
        else:
            s = float(np.max(self.deck.std()))
            lvl = ERROR if s > cfg.sigma_z_error_m else WARN if s > cfg.sigma_z_warn_m else OK
            out.append(Diagnostic("deck motion", lvl, f"sigma_Z {s:.4f} m",
                                  {"sigma_z_m": f"{s:.6g}"}))
        # stays
        t_last = self.deck.t_last_s
        now_slack = [c for c in CABLES if self._slack_now[c]]
        recent = [c for c in CABLES if self._slack_seen_t[c] > t_last - cfg.window_s]
        if now_slack:
            out.append(Diagnostic("stays", ERROR, "slack: " + ", ".join(now_slack)))
        elif recent:
            out.append(Diagnostic("stays", WARN, "slack in window: " + ", ".join(recent)))
        else:
            out.append(Diagnostic("stays", OK, "no slack"))
        # flutter margin
        r, p = self.result, self.prediction
        if r is None or r.hurwitz_margin is None:
            out.append(Diagnostic("flutter margin", STALE, "no identification yet"))
        else:
            u = float(self.wind.mean()[0]) if self.wind.count else math.nan
            vals = {"zw_margin": f"{r.zw_margin:.6g}", "hurwitz_margin": f"{r.hurwitz_margin:.6g}"}
            if p.available:
                vals["predicted_flutter_speed_mps"] = f"{p.speed_mps:.4g}"
            if r.hurwitz_margin <= 0 or r.zw_margin <= 0 or (p.available and u >= p.speed_mps):
                out.append(Diagnostic("flutter margin", ERROR, "identified unstable", vals))
            elif r.hurwitz_margin < cfg.hurwitz_warn or (
                p.available and u >= cfg.flutter_warn_fraction * p.speed_mps
            ):
                out.append(Diagnostic("flutter margin", WARN, "close to flutter", vals))
            else:
                msg = "ok" if p.available else f"ok (no prediction: {p.reason})"
                out.append(Diagnostic("flutter margin", OK, msg, vals))
        return out

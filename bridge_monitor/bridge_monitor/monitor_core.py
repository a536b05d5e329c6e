"""The monitor's logic without ROS: inputs in, status and diagnostics out.

`MonitorCore` holds the running statistics (sigma_Z both sides, mean wind), the tendon power
monitor, the streaming SSI identifier and the flutter predictor, and turns them into a status
record (the fields of bridge_msgs/MonitorStatus, as a dict) and diagnostic entries (name,
level, message, key values) with the levels of diagnostic_msgs/DiagnosticStatus: OK, WARN,
ERROR, STALE. The monitor node only converts messages to these calls and back.

Signs: inputs are REP-103 (z up) as in the messages; the statistics do not depend on the sign.
Times are the samples' stamps (s), so replaying a bag gives the same result as the live run.

Determinism: samples of one stamp arrive on ten topics in an order the
middleware does not fix. `StampOrderedFeed` buffers them and applies them to the core in stamp
order (ties: anchorages, deck, wind, commands, cables in CABLES order, as the in-process
simulator feeds the core) once the newest deck stamp is `reorder_lag_s` past them, and yields a
status record whenever a deck stamp enters a new publish period. The status records then depend
only on the samples, not on their arrival order or the receiver's clock: a bag replayed into a
fresh monitor gives the same MonitorStatus messages as the live run.
"""

from __future__ import annotations

import copy
import heapq
import math
from collections import deque
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from bridge_controller.tendon import Mode
from bridge_graph.contract import CABLES, ERROR, OK, STALE, WARN, s_to_stamp_ns, stamp_to_s
from bridge_monitor.closed_loop_check import CrossCheck, compare, remove_periodic
from bridge_monitor.closed_loop_id import (
    ClosedLoopIdentifier,
    DitherSpec,
    OpenLoopResult,
    TendonLaw,
    fit_periods,
)
from bridge_monitor.control_margins import ControlView, closed_loop_identified, control_view
from bridge_monitor.identification import (
    IdentificationResult,
    SSIConfig,
    StreamingIdentifier,
    deck_channels,
    identify,
)
from bridge_monitor.offload import IDENTIFY_LAG_S, Offload, Pending, known
from bridge_monitor.power import PowerMonitor
from bridge_monitor.prediction import FlutterPrediction, FlutterPredictor
from bridge_monitor.running_stats import SlidingWindowStats

#: Tendon modes in which the tendon's law acts on the deck (HOLD keeps the ram still, briefly).
CONTROLLING = (Mode.ACTIVE, Mode.HOLD)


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
        control_lost_warn_hurwitz: WARN when the control-lost (open-loop) normalized Hurwitz
            margin is below this (ERROR at or below zero: the deck would flutter if control
            were lost).
        identify_lag_s: sample time (s) from an identification's window end to the first
            status that carries its result; the update runs beside the samples meanwhile
            (MonitorCore's offload) and is waited for only if it is not done by then. 0: the
            result is taken at once (the update then holds up the caller).
        control_lost_error_sigmas: how many standard deviations (dimensionless) the newest
            window's open-loop torsional damping must lie below zero for the control-lost
            ERROR (with a margin <= 0); WARN when it is within as many of zero. One-sided
            normal tail per look: 2.3 % at 2; over a storm the looks add up (BENCHMARKS.md,
            "The monitor under control": 8-12 % of synthetic storms held at 90-95 % of the
            flutter speed get a false ERROR at 2, 0.5-0.8 % at 3).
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
    control_lost_warn_hurwitz: float = 0.02
    identify_lag_s: float = IDENTIFY_LAG_S
    control_lost_error_sigmas: float = 2.0

    def validate(self) -> None:
        """Raise ValueError naming the first inconsistent setting."""
        checks = [
            (self.deck_rate_hz > 0, "deck_rate_hz must be > 0"),
            (self.window_s > 0, "window_s must be > 0"),
            (self.identify_period_s > 0, "identify_period_s must be > 0"),
            (self.identify_lag_s >= 0, "identify_lag_s must be >= 0"),
            (0 < self.target_fs_hz <= self.deck_rate_hz, "target_fs_hz must be in (0, deck rate]"),
            (0 < self.sigma_z_warn_m <= self.sigma_z_error_m, "need 0 < sigma_z_warn <= error"),
            (0 < self.flutter_warn_fraction <= 1, "flutter_warn_fraction must be in (0, 1]"),
            (self.stale_timeout_s > 0, "stale_timeout_s must be > 0"),
            (0 < self.min_fill_fraction <= 1, "min_fill_fraction must be in (0, 1]"),
            (self.control_lost_error_sigmas > 0, "control_lost_error_sigmas must be > 0"),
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


@dataclass
class SampleBlock:
    """n consecutive samples of every input of the monitor (MonitorCore.add_samples).

    t_s (n,) stamps (s, increasing); arrays (n, 4) per cable in CABLES order: stay tension
    (N), slack flag (bool), anchorage displacement (m), ram velocity (m/s), ram displacement
    (m), mode (int, TendonCommand.MODE_*); z_m (n, 2) the deck's z_left, z_right (m, up);
    wind_mps (n,) mean + along-wind fluctuation at deck height (m/s)."""

    t_s: np.ndarray
    tension_n: np.ndarray
    slack: np.ndarray
    displacement_m: np.ndarray
    z_m: np.ndarray
    wind_mps: np.ndarray
    ram_velocity_mps: np.ndarray
    ram_displacement_m: np.ndarray
    mode: np.ndarray

    def rows(self, a: int, b: int) -> SampleBlock:
        """Samples a .. b - 1."""
        return SampleBlock(*(getattr(self, f.name)[a:b] for f in fields(self)))


@dataclass
class _Update:
    """One identification update submitted at a deck stamp, with what it saw there: taken at
    t_s + identify_lag_s (see MonitorConfig)."""

    t_s: float
    due_s: float
    u_mps: float
    any_active: bool
    laws: dict[str, TendonLaw]
    output_only: Pending | None
    closed_loop: tuple[tuple[Any, ...], Pending] | None
    #: output-only identification of the closed loop (the cross-check), or why there is none
    closed_check: Pending | None = None
    closed_check_reason: str = ""


class MonitorCore:
    """Running monitor state; feed samples, then call `status()` and `diagnostics()`.

    offload: where the identification updates run (bridge_monitor.offload; default inline).
    Where they run changes nothing in what is reported, only whom they hold up."""

    def __init__(self, cfg: MonitorConfig, offload: Offload | None = None) -> None:
        cfg.validate()
        self.cfg = cfg
        self.offload = offload if offload is not None else Offload("inline")
        self._updates: deque[_Update] = deque()
        self._cl_inflight: tuple[tuple[Any, ...], Pending] | None = None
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
        # lookahead: the identifier fed ahead of self.ident, and its last identification's time
        self._ahead: StreamingIdentifier | None = None
        self._ahead_t_ident = -math.inf
        self._t_first_deck: float | None = None
        self._tension = dict.fromkeys(CABLES, math.nan)
        self._slack_now = dict.fromkeys(CABLES, False)
        self._slack_seen_t = dict.fromkeys(CABLES, -math.inf)
        self._pending: dict[float, dict[str, float]] = {}
        # control lost / control on
        self.cl_ident = ClosedLoopIdentifier(
            CABLES, cfg.deck_rate_hz, cfg.window_s, cfg.expected_hz
        )
        self.ol_predictor = FlutterPredictor(min_spacing_s=cfg.window_s)
        self.ol_prediction: FlutterPrediction = self.ol_predictor.predict()
        self.laws: dict[str, TendonLaw] = {}
        self.dither: dict[str, DitherSpec] = {}
        self.tendon_mode: dict[str, int] = {}
        self._cl_rows: dict[float, dict[str, tuple[float, float]]] = {}
        #: first stamp (s) of the current run of all four tendons controlling, None if not
        self._controlling_since: float | None = None
        self._disp = dict.fromkeys(CABLES, math.nan)
        self.control = ControlView()
        #: the control-on model against output-only identification of the closed loop
        self.closed_check = CrossCheck(None, "n/a (no identification yet)")
        self._check_inflight: tuple[tuple[int, int], Pending] | None = None
        #: newest arrival per input in the caller's clock (now_s; the stamp if none given)
        self.last_seen: dict[str, float] = {}
        #: newest sample stamp per input (s)
        self.last_stamp: dict[str, float] = {}

    def _seen(self, key: str, t_s: float, now_s: float | None) -> None:
        self.last_stamp[key] = t_s
        if not self.arrivals_recorded_by_caller:
            self.touch(key, t_s if now_s is None else now_s)

    #: True while a StampOrderedFeed applies buffered samples: it recorded their arrival
    #: (touch) when they came in, so add_* leave last_seen alone.
    arrivals_recorded_by_caller = False

    def touch(self, key: str, now_s: float) -> None:
        """Record that input `key` (e.g. 'deck', 'command/a_left') arrived at now_s."""
        self.last_seen[key] = now_s

    # -- inputs ----------------------------------------------------------------------------
    def add_deck(
        self, t_s: float, z_left_m: float, z_right_m: float, now_s: float | None = None
    ) -> None:
        """Midspan edge deflections (m) at stamp t_s; runs identification when it is due."""
        self._seen("deck", t_s, now_s)
        self.deck.add(t_s, np.array([z_left_m, z_right_m]))
        if self._t_first_deck is None:
            self._t_first_deck = t_s
        self.ident.add(t_s, np.array([[0.5 * (z_left_m + z_right_m), z_left_m - z_right_m]]))
        if self._ident_due(t_s, self._t_ident):
            self._t_ident = t_s
            self._identify(t_s)
        while self._updates and self._updates[0].due_s <= t_s + 1e-9:
            self._apply(self._updates.popleft())

    def add_wind(self, t_s: float, speed_mps: float, now_s: float | None = None) -> None:
        """Wind speed at deck height (m/s: mean + along-wind fluctuation) at stamp t_s."""
        self._seen("wind", t_s, now_s)
        self.wind.add(t_s, speed_mps)

    def add_anchorage(
        self,
        cable: str,
        t_s: float,
        tension_n: float,
        slack: bool,
        displacement_m: float = math.nan,
        now_s: float | None = None,
    ) -> None:
        """Stay tension (N), slack flag and anchorage displacement (m, up) at stamp t_s."""
        self._seen(f"anchorage/{cable}", t_s, now_s)
        self._disp[cable] = displacement_m
        self._tension[cable] = tension_n
        self._slack_now[cable] = bool(slack)
        if slack:
            self._slack_seen_t[cable] = t_s

    def add_command(
        self,
        cable: str,
        t_s: float,
        ram_velocity_mps: float,
        ram_displacement_m: float = math.nan,
        mode: int = -1,
        now_s: float | None = None,
    ) -> None:
        """Ram velocity (m/s), displacement (m) and mode (TendonCommand.MODE_*, -1 unknown)
        commanded for the sample stamped t_s; power when all four are in."""
        self._seen(f"command/{cable}", t_s, now_s)
        if mode >= 0:
            self.tendon_mode[cable] = int(mode)
        self._add_closed_loop_sample(cable, t_s, ram_displacement_m)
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

    def add_samples(self, block: SampleBlock) -> None:
        """n consecutive samples at once, each one's inputs in the order the in-process
        simulator gives them one by one (the four anchorages, the deck, the wind, the four
        commands): the state those calls leave, bit for bit, at a fraction of their cost.
        Samples on which the identification is due or an update's result is taken (its
        identify_lag_s after), and every sample while the closed-loop
        identifier takes samples (a dither is set) or a command row is incomplete, go
        through the one-by-one calls."""
        t = block.t_s
        n = t.size
        scalar = self.cl_ident.spec is not None or bool(self._pending) or np.any(block.mode < 0)
        a = 0
        while a < n:
            if scalar:
                due = n
            else:  # the next sample whose deck sample runs the identification or takes an
                # update's result
                late = self._ident_due(t[a:], self._t_ident)
                if self._updates:
                    late |= t[a:] >= self._updates[0].due_s - 1e-9
                due = a + int(np.argmax(late)) if late.any() else n
            if due > a:
                if scalar:
                    for i in range(a, n):
                        self._add_one(block, i)
                else:
                    self._add_run(block.rows(a, due))
            if due < n:
                self._add_one(block, due)
            a = due + 1

    def _add_one(self, b: SampleBlock, i: int) -> None:
        """Sample i of a block through the one-by-one calls."""
        ti = float(b.t_s[i])
        for c, cable in enumerate(CABLES):
            self.add_anchorage(
                cable,
                ti,
                float(b.tension_n[i, c]),
                bool(b.slack[i, c]),
                float(b.displacement_m[i, c]),
            )
        self.add_deck(ti, float(b.z_m[i, 0]), float(b.z_m[i, 1]))
        self.add_wind(ti, float(b.wind_mps[i]))
        for c, cable in enumerate(CABLES):
            self.add_command(
                cable,
                ti,
                float(b.ram_velocity_mps[i, c]),
                float(b.ram_displacement_m[i, c]),
                int(b.mode[i, c]),
            )

    def _add_run(self, b: SampleBlock) -> None:
        """Samples none of which runs the identification, no dither set, no command row
        pending: add_samples' vectorized path."""
        t = b.t_s
        t_last = float(t[-1])
        keys = ["deck", "wind"]
        keys += [f"anchorage/{c}" for c in CABLES] + [f"command/{c}" for c in CABLES]
        for key in keys:
            self._seen(key, t_last, None)
        # anchorages: the latest values; the latest slack sample's time
        for c, cable in enumerate(CABLES):
            self._disp[cable] = float(b.displacement_m[-1, c])
            self._tension[cable] = float(b.tension_n[-1, c])
            self._slack_now[cable] = bool(b.slack[-1, c])
            hit = np.flatnonzero(b.slack[:, c])
            if hit.size:
                self._slack_seen_t[cable] = float(t[hit[-1]])
        # deck
        z = b.z_m
        self.deck.add_block(t, z)
        if self._t_first_deck is None:
            self._t_first_deck = float(t[0])
        self.ident.add(float(t[0]), deck_channels(z[:, 0], z[:, 1]))
        # wind
        self.wind.add_block(t, b.wind_mps.reshape(-1, 1))
        # commands: modes, then the power of each sample whose four tensions are known
        for c, cable in enumerate(CABLES):
            self.tendon_mode[cable] = int(b.mode[-1, c])
        ok = np.all(np.isfinite(b.tension_n), axis=1)
        if ok.any():
            self.power.add_block(t[ok], b.tension_n[ok], b.ram_velocity_mps[ok])

    def _ident_due(self, t_s: Any, t_ident_s: float) -> Any:
        """Whether a deck sample at t_s (s; a float or an array) runs the identification, the
        last one having run at t_ident_s."""
        return t_s - t_ident_s >= self.cfg.identify_period_s - 1e-9

    def _filled(self, ident: StreamingIdentifier) -> bool:
        """Whether `ident` holds enough of the window for an identification."""
        filled = ident.n_available / max(1.0, self.cfg.window_s * ident.fs_hz)
        return bool(filled >= self.cfg.min_fill_fraction)

    def lookahead(self, t_s: np.ndarray, z_m: np.ndarray) -> None:
        """Deck samples that the core will be given later (stamps t_s s, (n, 2) edge
        deflections z_m m), in order, each once, and after every deck sample given here or
        to the add calls before: the output-only identifications they will run are started now
        (Offload.prefetch), so that their results are ready when those samples come. Nothing
        reported changes: a submit takes a prefetched result only for the same window, bit for
        bit. Does nothing inline, or with a closed-loop identifier set up (its dither turns the
        output-only updates off while the tendons control)."""
        if self.offload.kind == "inline" or self.cl_ident.spec is not None:
            return
        if self._ahead is None:
            self._ahead = copy.deepcopy(self.ident)
            self._ahead_t_ident = self._t_ident
        ident = self._ahead
        t = np.asarray(t_s, dtype=float)
        y = deck_channels(z_m[:, 0], z_m[:, 1])
        a, n = 0, t.size
        while a < n:
            late = self._ident_due(t[a:], self._ahead_t_ident)
            if not late.any():
                ident.add(float(t[a]), y[a:])
                return
            due = a + int(np.argmax(late))
            ident.add(float(t[a]), y[a : due + 1])
            self._ahead_t_ident = float(t[due])
            args = ident.update_args() if self._filled(ident) else None
            if args is not None:
                self.offload.prefetch(identify, *args)
            a = due + 1

    def _identify(self, t_s: float) -> None:
        """Submit the update of the window ending at t_s (its result is taken at t_s +
        identify_lag_s)."""
        if not self._filled(self.ident):
            return
        output_only = closed_check = None
        check_reason = "control off or no dither"
        if self.dithering:
            closed_check, check_reason = self._closed_check_submit()
        else:
            args = self.ident.update_args()
            output_only = None if args is None else self.offload.submit(identify, *args)
        any_active = any(m in CONTROLLING for m in self.tendon_mode.values())
        closed_loop = None
        if any_active and self.cl_ident.spec is not None:
            key, req = self.cl_ident.fit_request()
            if isinstance(req, OpenLoopResult):
                closed_loop = (key, known(req))
            elif self._cl_inflight is not None and self._cl_inflight[0] == key:
                closed_loop = self._cl_inflight  # the same periods: the fit under way
            else:
                closed_loop = self._cl_inflight = (key, self.offload.submit(fit_periods, req))
        self._updates.append(
            _Update(
                t_s,
                t_s + self.cfg.identify_lag_s,
                self.mean_wind_mps(),
                any_active,
                self.active_laws(),
                output_only,
                closed_loop,
                closed_check,
                check_reason,
            )
        )

    def _closed_check_submit(self) -> tuple[Pending | None, str]:
        """Submit (or reuse) the output-only identification of the closed loop over the whole
        dither periods of steady dither in the window (closed_loop_check); or why not."""
        spec = self.cl_ident.spec
        ident = self.ident
        if spec is None or self._controlling_since is None:
            return None, "no steady dither yet"
        period = spec.period_s * ident.fs_hz
        p = int(round(period))
        if abs(period - p) > 1e-6 or p < 2:
            return None, "the dither period is not a whole number of decimated samples"
        k0 = ident.index_at(self._controlling_since + spec.period_s)
        n_total = ident.n_total
        if k0 is None:
            return None, "no steady dither yet"
        oldest = n_total - ident.n_available
        first = k0 + p * max(0, math.ceil((oldest - k0) / p))  # the oldest whole period held
        m = max(0, (n_total - first) // p)
        cfg = ident.cfg
        need = max(4 * cfg.block_rows * max(1, cfg.n_blocks), 2 * p)
        if m * p < need:
            have_s = max(0, n_total - first) / ident.fs_hz
            return None, f"{have_s:.0f} s of steady dither, need {need / ident.fs_hz:.0f} s"
        key = (first, first + m * p)
        if self._check_inflight is not None and self._check_inflight[0] == key:
            return self._check_inflight[1], ""  # the same periods: the update under way
        y = ident.samples(*key)
        if y is None:
            return None, "its periods left the window"
        pending = self.offload.submit(identify, remove_periodic(y, p), ident.fs_hz, cfg)
        self._check_inflight = (key, pending)
        return pending, ""

    def _apply(self, up: _Update) -> None:
        """Take one update's results (waiting for them if they are not done)."""
        res = None
        if up.output_only is not None:
            try:
                res = up.output_only.result()
            except (ValueError, np.linalg.LinAlgError):
                res = None
        self.result = res
        if res is not None and res.torsion_decay_rate is not None and math.isfinite(up.u_mps):
            beta_std = res.torsion_decay_rate_std
            if beta_std is not None and math.isfinite(beta_std):
                self.predictor.add(up.t_s, up.u_mps, res.torsion_decay_rate, beta_std)
        self.prediction = self.predictor.predict()
        cl = None
        if up.closed_loop is not None:
            key, pending = up.closed_loop
            cl = pending.result()
            self.cl_ident.remember(key, cl)
        self._identify_open_loop(up, cl)
        check, reason = None, up.closed_check_reason
        if up.closed_check is not None:
            try:
                check = up.closed_check.result()
            except (ValueError, np.linalg.LinAlgError) as exc:
                reason = f"identification failed: {exc}"
        self.closed_check = compare(check, self.control.closed_modes, reason)

    # -- control lost / control on ---------------------------------------------------------
    def set_law(self, cable: str, law: TendonLaw, dither: DitherSpec | None) -> None:
        """A tendon's control law and dither (from its TendonLaw topic)."""
        self.laws[cable] = law
        if dither is not None:
            self.dither[cable] = dither
        else:
            self.dither.pop(cable, None)
        specs = [self.dither[c] for c in CABLES if c in self.dither]
        spec = specs[0] if specs else None
        if spec != self.cl_ident.spec:
            self._cl_inflight = None  # its periods are gone with the old dither
        self.cl_ident.set_dither(spec)

    def _add_closed_loop_sample(self, cable: str, t_s: float, ram_m: float) -> None:
        if self.cl_ident.spec is None or not math.isfinite(ram_m):
            return
        key = round(t_s, 9)
        row = self._cl_rows.setdefault(key, {})
        row[cable] = (ram_m, self._disp[cable])
        if len(row) == len(CABLES):
            del self._cl_rows[key]
            rams = [row[c][0] for c in CABLES]
            disp = [row[c][1] for c in CABLES]
            if all(math.isfinite(d) for d in disp) and self._steady_dither(t_s):
                self.cl_ident.add(t_s, rams, disp)
        if len(self._cl_rows) > 64:
            for k in sorted(self._cl_rows)[: len(self._cl_rows) - 64]:
                del self._cl_rows[k]

    def _steady_dither(self, t_s: float) -> bool:
        """Whether the rams carry the steady dither at t_s: all four tendons controlling for at
        least one whole dither period. Before that the rams carry no dither (inactive) or a
        growing one (the fade-in after activation, 10 s by default, shorter than a period),
        which the per-period fit, built on a periodic excitation, would take for response: in
        the main job the first fit after activation, over a period with the fade-in, put the
        controlled deck's margin at -1.5 where the later ones gave +0.06. A sample that is not
        taken leaves its period incomplete, and PeriodDFT drops incomplete periods."""
        spec = self.cl_ident.spec
        if spec is None or not all(self.tendon_mode.get(c) in CONTROLLING for c in CABLES):
            self._controlling_since = None
            return False
        if self._controlling_since is None:
            self._controlling_since = t_s
        return t_s >= self._controlling_since + spec.period_s

    def mean_wind_mps(self) -> float:
        """The window's mean wind (m/s); NaN before the first wind sample."""
        return float(self.wind.mean()[0]) if self.wind.count else math.nan

    @property
    def dithering(self) -> bool:
        """True while a tendon controls the deck with the probe dither on: its multisine
        lines are deterministic excitation, which output-only identification would take for
        lightly damped modes, so that path is off then (the closed-loop path replaces it)."""
        return self.cl_ident.spec is not None and any(
            m in CONTROLLING for m in self.tendon_mode.values()
        )

    def active_laws(self) -> dict[str, TendonLaw]:
        """Each known law with its active flag from the latest command mode (ACTIVE, HOLD)."""
        out = {}
        for c, law in self.laws.items():
            on = self.tendon_mode.get(c, Mode.INACTIVE) in CONTROLLING
            out[c] = TendonLaw(law.sensor, law.r1_per_s, law.r0, on)
        return out

    def _identify_open_loop(self, up: _Update, cl: OpenLoopResult | None) -> None:
        """The control views from one update (cl: its closed-loop fit, where it made one)."""
        laws, t_s, u = up.laws, up.t_s, up.u_mps
        # from the commands' modes (stamp-ordered), not from which laws have arrived
        any_active = up.any_active
        view = ControlView()
        if cl is not None:
            view, gains = closed_loop_identified(cl, self.ol_predictor, t_s, u)
        elif not any_active:
            r = self.result
            view.source = "output-only identification (control off)"
            gains = {}
            if r is not None:
                view.modes = {
                    k: (m.frequency_hz, m.damping_ratio, m.frequency_std_hz, m.damping_ratio_std)
                    for k, m in r.modes.items()
                }
                view.lost_reason = "ok" if len(r.modes) == 2 else "a mode is missing"
                # the SSI's jackknife stds of the same margins (they include the correlations)
                view.lost_zw_std = _or_nan(r.zw_margin_std)
                view.lost_hurwitz_std = _or_nan(r.hurwitz_margin_std)
                if (
                    r.torsion_decay_rate is not None
                    and r.torsion_decay_rate_std is not None
                    and math.isfinite(u)
                ):
                    self.ol_predictor.add(t_s, u, r.torsion_decay_rate, r.torsion_decay_rate_std)
            else:
                view.lost_reason = "no identification yet"
            view.on_reason = "control off"
        else:
            view.source = "none"
            view.lost_reason = "tendons active without a dither: the open loop is not observable"
            view.on_reason = view.lost_reason
            gains = {}
        self.ol_prediction = self.ol_predictor.predict()
        self.control = control_view(
            view,
            gains,
            laws,
            CABLES,
            self.ol_prediction,
            u,
            self.ol_predictor.max_extrapolation,
            any_active,
        )

    # -- outputs ---------------------------------------------------------------------------
    def status(self) -> dict[str, Any]:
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
            "mean_wind_mps": self.mean_wind_mps(),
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
            "polynomial_coefficients": []
            if r is None or r.polynomial is None
            else r.polynomial.tolist(),
            "zw_margin": nan if r is None or r.zw_margin is None else r.zw_margin,
            "zw_margin_std": nan if r is None else _or_nan(r.zw_margin_std),
            "hurwitz_margin": nan if r is None or r.hurwitz_margin is None else r.hurwitz_margin,
            "hurwitz_margin_std": nan if r is None else _or_nan(r.hurwitz_margin_std),
            "prediction_valid": p.available,
            "predicted_flutter_speed_mps": p.speed_mps if p.available else nan,
            "predicted_flutter_speed_std_mps": p.speed_std_mps if p.available else nan,
            **self.control.fields(),
            "level": worst.level,
            "message": f"{worst.name}: {worst.message}",
        }

    def diagnostics(self, now_s: float | None = None) -> list[Diagnostic]:
        """Diagnostic entries: inputs, deck motion, stays, flutter margin.

        now_s: the caller's clock in the unit of the `now_s` given to the inputs (or of the
        stamps): input ages are arrival ages in that clock. None: ages in sample time, the
        newest deck stamp minus each input's newest stamp (what status() uses, so that its
        level does not depend on when the samples arrived).
        """
        cfg = self.cfg
        if now_s is not None:
            now, seen = now_s, self.last_seen
        else:
            seen = self.last_stamp
            now = seen.get("deck", -math.inf)
        out = []
        # inputs
        expected = ["deck", "wind"] + [f"anchorage/{c}" for c in CABLES]
        expected += [f"command/{c}" for c in CABLES]
        missing = [k for k in expected if k not in seen]
        stale = [k for k in expected if k in seen and now - seen[k] > cfg.stale_timeout_s]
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
            out.append(
                Diagnostic("deck motion", lvl, f"sigma_Z {s:.4f} m", {"sigma_z_m": f"{s:.6g}"})
            )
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
        u_now = self.mean_wind_mps()
        if self.dithering:
            out.append(
                Diagnostic(
                    "flutter margin",
                    OK,
                    "output-only identification off while "
                    "the tendons dither (see the control-lost margin)",
                )
            )
        elif r is None or r.hurwitz_margin is None or r.zw_margin is None:
            out.append(Diagnostic("flutter margin", STALE, "no identification yet"))
        else:
            vals = _margin_values(
                r.zw_margin,
                _or_nan(r.zw_margin_std),
                r.hurwitz_margin,
                _or_nan(r.hurwitz_margin_std),
            )
            if p.available:
                vals["predicted_flutter_speed_mps"] = f"{p.speed_mps:.4g}"
            if (
                r.hurwitz_margin <= 0
                or r.zw_margin <= 0
                or (p.speed_mps is not None and u_now >= p.speed_mps)
            ):
                out.append(Diagnostic("flutter margin", ERROR, "identified unstable", vals))
            elif r.hurwitz_margin < cfg.hurwitz_warn or (
                p.speed_mps is not None and u_now >= cfg.flutter_warn_fraction * p.speed_mps
            ):
                out.append(Diagnostic("flutter margin", WARN, "close to flutter", vals))
            else:
                msg = "ok" if p.available else f"ok (no prediction: {p.reason})"
                out.append(Diagnostic("flutter margin", OK, msg, vals))
        out.append(self._control_lost_diagnostic(u_now))
        out.append(self._control_on_diagnostic(u_now))
        chk = self.closed_check
        out.append(
            Diagnostic(
                "closed-loop cross-check",
                WARN if chk.agree is False else OK,
                chk.message,
                chk.values,
            )
        )
        return out

    def _control_on_diagnostic(self, u_now: float) -> Diagnostic:
        """The closed loop's margins: OK while control is off, STALE until they are known,
        WARN below hurwitz_warn (the controlled deck identified close to flutter or unstable;
        the ERROR for a deck that moves unstably is the divergence check's)."""
        v = self.control
        wind = _wind_text(u_now)
        if v.on_reason == "control off":
            return Diagnostic("control-on margin", OK, "control off")
        vals = _margin_values(v.on_zw, v.on_zw_std, v.on_hurwitz, v.on_hurwitz_std)
        if math.isfinite(v.on_speed):
            vals["predicted_flutter_speed_mps"] = f"{v.on_speed:.4g}"
        if not math.isfinite(v.on_hurwitz):
            return Diagnostic("control-on margin", STALE, v.on_reason or "no data", vals)
        if v.on_hurwitz < self.cfg.hurwitz_warn or v.on_zw <= 0.0:
            return Diagnostic(
                "control-on margin", WARN, f"the controlled deck is close to flutter ({wind})", vals
            )
        return Diagnostic("control-on margin", OK, f"ok ({wind})", vals)

    def _control_lost_diagnostic(self, u_now: float) -> Diagnostic:
        v = self.control
        wind = _wind_text(u_now)
        vals = {
            "source": v.source,
            **_margin_values(v.lost_zw, v.lost_zw_std, v.lost_hurwitz, v.lost_hurwitz_std),
        }
        p = v.lost_prediction
        if p is not None and p.available:
            vals["predicted_flutter_speed_mps"] = f"{p.speed_mps:.4g}"
        if not math.isfinite(v.lost_hurwitz):
            return Diagnostic("control-lost margin", STALE, v.lost_reason or "no data", vals)
        # the newest window's torsion damping and its std say whether a negative margin is
        # significant. The trend line's decay rate at the mean wind is shown beside it, not
        # used: in the controlled storm it raised a premature ERROR at 2 std (BENCHMARKS.md)
        k = self.cfg.control_lost_error_sigmas
        zeta, zeta_std = v.modes.get("torsion", (0.0, 0.0, 0.0, 0.0))[1::2]
        vals["torsion_damping_ratio"] = f"{zeta:.4g} +- {zeta_std:.2g}"
        trend = p.decay_rate_at(u_now) if p is not None and math.isfinite(u_now) else None
        if trend is not None:
            vals["trend_decay_rate_per_s"] = f"{trend[0]:.4g} +- {trend[1]:.2g}"
        if (v.lost_hurwitz <= 0.0 or v.lost_zw <= 0.0) and zeta + k * zeta_std < 0.0:
            return Diagnostic(
                "control-lost margin",
                ERROR,
                f"the deck would flutter if control were lost ({wind})",
                vals,
            )
        if v.lost_hurwitz < self.cfg.control_lost_warn_hurwitz or zeta - k * zeta_std <= 0.0:
            return Diagnostic(
                "control-lost margin", WARN, f"close to flutter if control were lost ({wind})", vals
            )
        return Diagnostic("control-lost margin", OK, f"ok ({wind})", vals)


def _or_nan(v: float | None) -> float:
    """v, or NaN for None."""
    return math.nan if v is None else float(v)


def _margin_values(zw: float, zw_std: float, hurwitz: float, hurwitz_std: float) -> dict[str, str]:
    """The key values of a margins diagnostic: ZW and Hurwitz margins with their stds."""
    return {
        "zw_margin": f"{zw:.6g}",
        "zw_margin_std": f"{zw_std:.3g}",
        "hurwitz_margin": f"{hurwitz:.6g}",
        "hurwitz_margin_std": f"{hurwitz_std:.3g}",
    }


def _wind_text(u_mps: float) -> str:
    """The mean wind as a diagnostic message names it."""
    return f"mean wind {u_mps:.1f} m/s" if math.isfinite(u_mps) else "mean wind unknown"


#: Order of the inputs of one stamp when they are applied (the in-process simulator's order).
INPUT_RANK = {"anchorage": 0, "deck": 1, "wind": 2, "command": 3}
_CABLE_RANK: dict[str | None, int] = {c: i for i, c in enumerate(CABLES)}


class StampOrderedFeed:
    """Deterministic front end of a MonitorCore: samples in any order, statuses by the data.

    ``add(kind, stamp_ns, values, cable, now_s)`` buffers one sample (kind: anchorage, deck,
    wind, command; values: the arguments of the core's add_<kind> after the stamp) and returns
    the status records that became due, as ``(stamp_ns, status dict)``. A sample is applied
    to the core when the newest deck stamp is at least ``reorder_lag_s`` later (so samples of
    one stamp on different topics are all in, whatever their arrival order), in the order
    (stamp, INPUT_RANK, CABLES). After the last sample of a stamp that holds a deck sample in a
    new publish period (stamp_ns // period_ns grew; the first deck sample only starts the
    count), the core's status is taken, stamped with that deck sample's stamp.
    A sample older than what was already applied ("late": the lag was too short, or a
    publisher sent a stale or repeated stamp) is dropped and counted in ``late``: the core's
    windows take time forward only, and applying it would raise inside the node's callback.
    ``flush()`` applies everything still buffered.
    """

    def __init__(
        self, core: MonitorCore, publish_period_s: float, reorder_lag_s: float = 0.1
    ) -> None:
        if not (publish_period_s > 0 and reorder_lag_s >= 0):
            raise ValueError("publish period must be > 0 and reorder lag >= 0")
        self.core = core
        self.period_ns = max(1, s_to_stamp_ns(publish_period_s))
        self.lag_ns = s_to_stamp_ns(reorder_lag_s)
        self._heap: list[tuple[Any, ...]] = []
        self._seq = 0
        self._newest_deck_ns: int | None = None
        self._applied_ns: int | None = None  # stamp of the newest applied sample
        self._group_ns: int | None = None  # stamp of the group being applied
        self._group_deck = False
        self._period_index: int | None = None
        self.late = 0
        #: samples given to add()
        self.received = 0

    def add(
        self,
        kind: str,
        stamp_ns: int,
        values: tuple[Any, ...],
        cable: str | None = None,
        now_s: float | None = None,
    ) -> list[tuple[int, dict[str, Any]]]:
        """Buffer one sample; return the statuses that became due (stamp_ns, fields)."""
        self.received += 1
        key = kind if cable is None else f"{kind}/{cable}"
        self.core.touch(key, stamp_to_s(stamp_ns) if now_s is None else now_s)
        item = (
            stamp_ns,
            INPUT_RANK[kind],
            _CABLE_RANK.get(cable, -1),
            self._seq,
            kind,
            cable,
            values,
        )
        self._seq += 1
        out: list[tuple[int, dict[str, Any]]] = []
        if self.is_late(stamp_ns):
            self.late += 1
            return out
        heapq.heappush(self._heap, item)
        if kind == "deck" and (self._newest_deck_ns is None or stamp_ns > self._newest_deck_ns):
            self._newest_deck_ns = stamp_ns
        if self._newest_deck_ns is not None:
            self._release(self._newest_deck_ns - self.lag_ns, out)
        return out

    def is_late(self, stamp_ns: int) -> bool:
        """True for a stamp before what was already applied: `add` drops such a sample."""
        return self._applied_ns is not None and stamp_ns < self._applied_ns

    def flush(self) -> list[tuple[int, dict[str, Any]]]:
        """Apply every buffered sample (end of data); return the statuses that became due."""
        out: list[tuple[int, dict[str, Any]]] = []
        if self._heap:
            self._release(max(i[0] for i in self._heap), out)
        self._close_group(out)
        return out

    def _release(self, watermark_ns: int, out: list[Any]) -> None:
        while self._heap and self._heap[0][0] <= watermark_ns:
            item = heapq.heappop(self._heap)
            if self._group_ns is not None and item[0] != self._group_ns:
                self._close_group(out)
            self._apply(item, out)
        # every sample of the current group is in once the watermark has passed its stamp
        if self._group_ns is not None and self._group_ns < watermark_ns:
            self._close_group(out)

    def _apply(self, item: tuple[Any, ...], out: list[Any]) -> None:
        self._apply_to_core(item)
        stamp_ns, kind = item[0], item[4]
        self._applied_ns = stamp_ns if self._applied_ns is None else max(self._applied_ns, stamp_ns)
        if self._group_ns != stamp_ns:
            self._group_ns, self._group_deck = stamp_ns, False
        self._group_deck = self._group_deck or kind == "deck"

    def _apply_to_core(self, item: tuple[Any, ...]) -> None:
        stamp_ns, _, _, _, kind, cable, values = item
        t_s = stamp_to_s(stamp_ns)
        core = self.core
        core.arrivals_recorded_by_caller = True
        try:
            if kind == "deck":
                core.add_deck(t_s, *values)
            elif kind == "wind":
                core.add_wind(t_s, *values)
            elif kind == "anchorage":
                core.add_anchorage(cable, t_s, *values)
            else:
                core.add_command(cable, t_s, *values)
        finally:
            core.arrivals_recorded_by_caller = False

    def _close_group(self, out: list[Any]) -> None:
        if self._group_ns is None:
            return
        stamp_ns, deck = self._group_ns, self._group_deck
        self._group_ns, self._group_deck = None, False
        if not deck:
            return
        index = stamp_ns // self.period_ns
        if self._period_index is None:
            self._period_index = index
        elif index > self._period_index:
            self._period_index = index
            out.append((stamp_ns, self.core.status()))

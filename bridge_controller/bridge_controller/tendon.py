"""One active tendon: sensor operator + hydraulic servo + safety, sample by sample.

Sign conventions (the one place they are converted):

- Inputs follow REP-103: anchorage displacement, velocity and acceleration are vertical, z UP
  (m, m/s, m/s^2). The thesis's nu is positive DOWN (it stretches the stay), so the controller
  uses nu = -z_up internally.
- Output: the ram displacement S (m) is the thesis's S, the additional stay elongation the ram
  imposes (eq 12, appendix 1 eq 1-4): a positive S ADDS tension (dT = k (nu sin(phi) + S),
  eq 106). dS/dt in m/s.

Timing convention (deterministic lockstep, equal to the in-process simulator): the plant
publishes sample k at t_k; ``update(t_k, ...)`` answers with the command for the interval
[t_k, t_{k+1}), stamped t_k. The servo state S_k is the exact solution of
dS/dt + R1 S = R1 R0i L_i[nu] from t_{k-1} to t_k for L_i[nu] linear between samples k-1 and k
(first-order hold; ``hold="zoh"`` holds sample k-1 instead), then limited. The command carries

- ``ram_displacement_m``: the value the ram is to HOLD over [t_k, t_{k+1}) (zero-order hold, as
  bridge_msgs/TendonCommand says and the plant does). With ``ram_output="interval_mean"``
  (default) it is the mean of the servo's S(t) over the coming interval, S(t) continuing from
  S_k with L_i[nu] held at sample k and the interval taken equal to the last one:
  R0i u_k + (S_k - R0i u_k)(1 - e^{-x})/x, x = R1 dt, i.e. S at mid-interval to O(dt^2), which
  removes the half-sample lag a held end value would add; then limited like S_k. With
  ``ram_output="state"`` it is S_k itself. The first sample after a (re)start carries S_k.
- ``ram_velocity_mps`` = dS/dt at t_k+ = R1 (R0i L_i[nu]_k - S_k), limited: the servo's rate,
  for a ram with velocity feed-forward and for power estimates.

Because the ram holds the command, the tension measured at t_k is taken to include the previous
command's held value; the slack protection relates measured tension to ram position that way.

Modes: INACTIVE (ram at neutral, S = 0, or ramping there), ACTIVE (servo), HOLD (the latest
sample was rejected: the ram holds still) and FAULT (no valid sample within the watchdog
timeout: the ram returns smoothly to neutral; valid data brings it back). Samples stamped more
than max_stamp_lead_s ahead of the receipt clock for the watchdog timeout are a FAULT of
their own, whose reason names the lead ("clock: samples stamped 2.000 s ahead ..."): the
sensor's host and this one disagree on the time. Samples stamped behind the receipt clock
are accepted: a lag cannot tell a late sample from a clock behind (`stamp_lag_s` shows it;
the ram's guard refuses commands too old for it).

Plain Python: no rclpy, no messages.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from bridge_graph.contract import NS_PER_S, s_to_stamp_ns, stamp_to_s

from .dither import DitherConfig, Multisine, fade, fades
from .linear import (
    BlockSamples,
    BlockStart,
    LinearLaw,
    first_nonlinear,
    slack_range,
    velocity_limited,
)
from .safety import (
    NeutralRamp,
    RamLimits,
    SampleCounters,
    SampleValidator,
    SlackModel,
    check_gains_stable,
)
from .schema import TENDON
from .sensor import SensorOperator
from .servo import (
    HOLDS,
    DiscreteServo,
    gains_from_nondimensional,
    interval_mean_factor,
    sensor_order,
)

#: What ram_displacement_m carries (see the module docstring).
RAM_OUTPUTS = ("interval_mean", "state")


class Mode(enum.IntEnum):
    """Operating mode of a tendon controller (values used on the wire)."""

    INACTIVE = 0
    ACTIVE = 1
    HOLD = 2
    FAULT = 3


@dataclass(frozen=True)
class Command:
    """A ram command answering the sample stamped stamp_s (s).

    ram_displacement_m: S at stamp_s (m, positive adds tension); ram_velocity_mps: dS/dt (m/s).
    accepted: the sample was valid; reject_reason: why not ('nonfinite', 'missing',
    'duplicate', 'out_of_order'). limited: the limits that acted ('stroke', 'velocity',
    'slack'). tension_delta_n: dT of the stay at stamp_s (measured or modelled, N), None if
    unknown. slack_warning: |dT| exceeded the configured fraction of T0. dither_m: the part of
    ram_displacement_m that is the probe dither (m, after the limits; 0 when off).
    """

    stamp_s: float
    ram_displacement_m: float
    ram_velocity_mps: float
    mode: Mode
    accepted: bool = True
    reject_reason: str | None = None
    limited: frozenset[str] = frozenset()
    tension_delta_n: float | None = None
    slack_warning: bool = False
    dither_m: float = 0.0


@dataclass(frozen=True)
class Transition:
    """A mode change: at stamp t_s (s), from -> to, with the reason."""

    t_s: float
    old: Mode
    new: Mode
    reason: str


#: The tendon schema's defaults (one set of defaults for every route).
_D = TENDON.defaults()


@dataclass
class TendonConfig:
    """Configuration of one tendon controller (units in the names).

    Gains: either eps and tau with omega_f_radps (eq 134: R1 = eps w_f, R0i = tau / w_f^2), or
    r1_per_s and r0 directly; not both. sensor: displacement | velocity | acceleration.
    hold: "foh" (default) or "zoh" (see servo.DiscreteServo). ram_output: "interval_mean"
    (default) or "state" (see the module docstring). derive_from: None to use the
    sensor's own measured quantity, or a lower quantity to differentiate through a filtered
    derivative (time constant derivative_filter_s) when the sensor lacks its own.
    Safety: stroke_m, velocity_mps; slack protection from t0_n (T0, N), stay_stiffness_npm
    (E0 A0 / l0, N/m), sin_phi and slack_fraction (the ram never takes |dT| past fraction
    T0; disabled if t0_n or stay_stiffness_npm is 0); watchdog_timeout_s; neutral_ramp_s
    (shortest return to neutral); recovery_samples (valid samples that end a FAULT). dither:
    the probe excitation added to the command while ACTIVE (dither.py; off by default). The
    defaults are bridge_controller.schema.TENDON's (Bridge 1's stays).
    """

    sensor: str = _D["sensor"]
    eps: float | None = None
    tau: float | None = None
    omega_f_radps: float | None = None
    r1_per_s: float | None = None
    r0: float | None = None
    hold: str = _D["hold"]
    ram_output: str = _D["ram_output"]
    derive_from: str | None = _D["derive_from"] or None
    derivative_filter_s: float = _D["derivative_filter_s"]
    stroke_m: float = _D["stroke_m"]
    velocity_mps: float = _D["velocity_mps"]
    t0_n: float = _D["t0_n"]
    stay_stiffness_npm: float = _D["stay_stiffness_npm"]
    sin_phi: float = _D["sin_phi"]
    slack_fraction: float = _D["slack_fraction"]
    watchdog_timeout_s: float = _D["watchdog_timeout_s"]
    neutral_ramp_s: float = _D["neutral_ramp_s"]
    recovery_samples: int = _D["recovery_samples"]
    max_stamp_lead_s: float = _D["max_stamp_lead_s"]
    resync_samples: int = _D["resync_samples"]
    input_rate_hz: float = _D["input_rate_hz"]
    dither: DitherConfig = field(default_factory=DitherConfig)

    def gains(self) -> tuple[float, float]:
        """(R1 in 1/s, R0i) from whichever form was given; ValueError if none or both."""
        nondim = self.eps is not None or self.tau is not None
        direct = self.r1_per_s is not None or self.r0 is not None
        if nondim and direct:
            raise ValueError("give the gains either as eps/tau or as r1_per_s/r0, not both")
        if nondim:
            if self.eps is None or self.tau is None or self.omega_f_radps is None:
                raise ValueError("eps/tau gains need eps, tau and omega_f_radps")
            return gains_from_nondimensional(self.eps, self.tau, self.omega_f_radps)
        if self.r1_per_s is None or self.r0 is None:
            raise ValueError("gains missing: give eps, tau and omega_f_radps, or r1_per_s and r0")
        return float(self.r1_per_s), float(self.r0)

    def validate(self) -> tuple[float, float]:
        """Check everything; return (R1, R0i). Raises ValueError (UnstableGainsError for eq 135)."""
        sensor_order(self.sensor)
        if self.hold not in HOLDS:
            raise ValueError(f"unknown hold {self.hold!r}: expected one of {', '.join(HOLDS)}")
        if self.ram_output not in RAM_OUTPUTS:
            raise ValueError(
                f"unknown ram_output {self.ram_output!r}: expected one of {', '.join(RAM_OUTPUTS)}"
            )
        r1, r0 = self.gains()
        check_gains_stable(self.sensor, r1, r0, self.omega_f_radps)
        for name in ("watchdog_timeout_s", "neutral_ramp_s", "stroke_m", "velocity_mps"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a positive number, got {value}")
        for name in ("t0_n", "stay_stiffness_npm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be >= 0, got {value}")
        if not 0.0 < self.sin_phi <= 1.0:
            raise ValueError(f"sin_phi must be in (0, 1], got {self.sin_phi}")
        if self.recovery_samples < 1:
            raise ValueError(f"recovery_samples must be >= 1, got {self.recovery_samples}")
        SensorOperator(self.sensor, self.derive_from, self.derivative_filter_s)
        self.dither.validate()
        return r1, r0


@dataclass
class _RamState:
    """The commanded ram at the latest command stamp."""

    stamp_s: float | None = None
    s_m: float = 0.0
    v_mps: float = 0.0

    def held(self, stroke_m: float) -> float:
        """Ram position from stamp_s on: the command is held (zero-order hold, TendonCommand)."""
        return min(max(self.s_m, -stroke_m), stroke_m)


@dataclass
class _Stats:
    """Running counts for diagnostics."""

    limited: dict[str, int] = field(
        default_factory=lambda: {"stroke": 0, "velocity": 0, "slack": 0}
    )
    slack_warnings: int = 0
    faults: int = 0
    max_abs_tension_delta_n: float = 0.0


class TendonController:
    """One tendon (one stay cable): update per anchorage sample, command per sample.

    ``update(t_s, displacement_m, velocity_mps, acceleration_mps2, tension_n=None)`` takes one
    sample (z up, REP-103; None for a quantity the sensor does not provide; tension in N, None
    if not measured) and returns a Command. ``check(now_s)`` is the watchdog (call it from a
    timer); ``activate()``/``deactivate()`` switch between ACTIVE and INACTIVE.
    ``received_s`` (the receipt time in the caller's clock) lets the watchdog measure age in
    the caller's clock while the servo works in sample stamps; it defaults to t_s.
    """

    def __init__(
        self,
        config: TendonConfig,
        name: str = "",
        on_transition: Callable[[Transition], None] | None = None,
    ) -> None:
        r1, r0 = config.validate()
        self.config = config
        self.name = name
        self.on_transition = on_transition
        self.servo = DiscreteServo(r1, r0, config.hold)
        self.operator = SensorOperator(
            config.sensor, config.derive_from, config.derivative_filter_s
        )
        self.limits = RamLimits(
            config.stroke_m,
            config.velocity_mps,
            SlackModel(
                config.t0_n, config.stay_stiffness_npm, config.sin_phi, config.slack_fraction
            ),
        )
        self.validator = SampleValidator(
            config.max_stamp_lead_s, config.resync_samples, config.input_rate_hz
        )
        self.dither = Multisine(config.dither, name or "a_left")
        self._dither_t0: float | None = None
        self.transitions: deque[Transition] = deque(maxlen=100)
        self.stats = _Stats()
        self.last_command: Command | None = None
        self._mode = Mode.INACTIVE
        self._active_requested = False
        self._ram = _RamState()
        self._ramp: NeutralRamp | None = None
        self._servo_running = False
        self._last_valid_stamp: float | None = None
        self._last_valid_rx: float | None = None
        self._activated_rx: float | None = None
        self._recovery = 0
        self._u_last: float | None = None
        self._dt_last: float | None = None

    # -- public state ---------------------------------------------------------------------
    @property
    def mode(self) -> Mode:
        """Current mode."""
        return self._mode

    @property
    def counters(self) -> SampleCounters:
        """Sample counts (accepted, rejected by reason)."""
        return self.validator.counters

    @property
    def gains(self) -> tuple[float, float]:
        """Current (R1 in 1/s, R0i)."""
        return self.servo.r1, self.servo.r0

    @property
    def stamp_lag_s(self) -> float | None:
        """Receipt time minus stamp of the latest valid sample (s, this node's clock; None
        before the first): the latency plus the offset between the sensor's clock and this
        one. A sample stamped behind this clock is accepted (a lag cannot tell a late sample
        from a clock behind); the ram's guard refuses commands older than its limit."""
        if self._last_valid_stamp is None or self._last_valid_rx is None:
            return None
        return self._last_valid_rx - self._last_valid_stamp

    @property
    def awaiting_first_sample(self) -> bool:
        """True while no valid sample has arrived yet: the watchdog waits for the first."""
        return self._last_valid_rx is None

    @property
    def active_requested(self) -> bool:
        """True between activate() and deactivate() (the mode may still be FAULT)."""
        return self._active_requested

    def set_gains(self, r1: float, r0: float) -> None:
        """Change (R1, R0i) at run time; refused (UnstableGainsError) outside eq 135's region."""
        check_gains_stable(self.config.sensor, r1, r0, self.config.omega_f_radps)
        self.servo.set_gains(r1, r0)

    def set_nondimensional_gains(self, eps: float, tau: float, omega_f_radps: float) -> None:
        """Change the gains as eps, tau (eq 134) at run time; same check as set_gains."""
        r1, r0 = gains_from_nondimensional(eps, tau, omega_f_radps)
        check_gains_stable(self.config.sensor, r1, r0, omega_f_radps)
        self.config.omega_f_radps = omega_f_radps
        self.servo.set_gains(r1, r0)

    def reconfigure(self, config: TendonConfig) -> None:
        """Apply a changed configuration at run time, keeping the ram and servo state.

        Gains, limits, slack model, watchdog and ramp settings may change; the sensor, hold and
        derivative source may not (they define the signal path). Raises ValueError
        (UnstableGainsError for eq 135) and leaves the controller unchanged on failure.
        """
        r1, r0 = config.validate()
        fixed = ("sensor", "hold", "derive_from", "derivative_filter_s")
        changed = [n for n in fixed if getattr(config, n) != getattr(self.config, n)]
        if changed:
            raise ValueError(f"cannot change {', '.join(changed)} at run time (reconfigure)")
        limits = RamLimits(
            config.stroke_m,
            config.velocity_mps,
            SlackModel(
                config.t0_n, config.stay_stiffness_npm, config.sin_phi, config.slack_fraction
            ),
        )
        self.servo.set_gains(r1, r0)
        self.limits = limits
        if config.dither != self.config.dither:
            self.dither = Multisine(config.dither, self.name or "a_left")
            if self._dither_t0 is not None:
                self._dither_t0 = self._now_stamp()  # fade the new dither in
        self.config = config

    # -- block engines (linear.py) --------------------------------------------------------
    def linear_law(self, dt_s: float) -> LinearLaw | None:
        """This tendon's law over the next samples at the regular step dt_s (s) as a linear
        map (linear.py), or None when it is not one now: not ACTIVE, servo not running (the
        next sample starts it), returning to neutral, a filtered derivative in the signal
        path, or a dither with ``ram_output="state"``."""
        if (
            self._mode != Mode.ACTIVE
            or not self._servo_running
            or self._ramp is not None
            or self.servo.u_prev is None
            or self._dt_last is None
            or self.last_command is None
            or self.operator.derivative_order
            or (self.config.dither.enabled and self.config.ram_output != "interval_mean")
        ):
            return None
        a, c_prev, c_now = self.servo.linear_step(dt_s)
        if self.config.ram_output == "interval_mean":
            held_s = interval_mean_factor(self.servo.r1 * dt_s)
            held_u = self.servo.r0 * (1.0 - held_s)
        else:
            held_s, held_u = 1.0, 0.0
        return LinearLaw(
            self.operator.required(),
            dt_s,
            a,
            c_prev,
            c_now,
            held_s,
            held_u,
            self.servo.r1,
            self.servo.r0,
        )

    def block_start(self) -> BlockStart:
        """The state a block starts from (linear.BlockStart); only while `linear_law` is one."""
        u_prev = self.servo.u_prev
        assert u_prev is not None and self.last_command is not None
        return BlockStart(self.servo.s, u_prev, self._ram.s_m, self.last_command.dither_m)

    @property
    def dither_key(self) -> tuple[object, ...]:
        """Equal for tendons whose `dither_offsets` are equal: the same dither settings, side
        of the deck and start (the left cables share theirs, and the right ones)."""
        return (self.config.dither, self.dither.sign, self._dither_t0)

    def dither_offsets(self, stamps_s: np.ndarray, dt_s: float) -> np.ndarray:
        """The dither's part D_k (m) of the commands at the sample stamps stamps_s (s) of a
        block, interval means over dt_s (s), faded in from activation; zeros when off."""
        if not self.config.dither.enabled or self._dither_t0 is None:
            return np.zeros(len(stamps_s))
        g = fades(np.asarray(stamps_s) - self._dither_t0, self.config.dither.fade_s)
        offsets: np.ndarray = g * self.dither.interval_means(stamps_s, dt_s)
        return offsets

    def first_nonlinear(self, law: LinearLaw, start: BlockStart, b: BlockSamples) -> int:
        """linear.first_nonlinear with this tendon's limits and settings."""
        return first_nonlinear(
            law,
            self.limits,
            start,
            self.config.ram_output == "interval_mean",
            self.config.dither.enabled,
            b,
        )

    def continue_block(self, start: BlockStart, b: BlockSamples) -> Command:
        """Take block b's samples (up to and excluding its first nonlinear sample) as if
        `update` had answered each: servo state, sample counters, stamps, slack and
        velocity-limit statistics and the last command, which is returned. No position
        limit acted, no mode changed."""
        u, s = b.u, b.s
        n = int(b.stamps_ns.shape[0])
        assert n > 0 and self.last_command is not None
        t_prev = self._last_valid_stamp
        stamps: list[int] = b.stamps_ns.tolist()
        t_last = stamp_to_s(stamps[-1])
        c = self.validator.counters
        c.accepted += n
        steps = np.diff(b.stamps_ns)
        c.lost += self.validator.gaps.observe_run(
            stamps, (int(steps.min()), int(steps.max())) if n > 1 else None
        )
        self.validator.last_stamp_s = t_last
        self.validator.resynced = False
        self.validator.future_since_s = None
        self._dt_last = t_last - (stamp_to_s(stamps[-2]) if n > 1 else t_prev or 0.0)
        self._last_valid_stamp = self._last_valid_rx = t_last
        self._u_last = float(u[-1])
        self.servo.restore(float(s[-1]), float(u[-1]))
        stroke = self.limits.stroke_m
        ram = np.clip(b.ram_before(start), -stroke, stroke)
        lo, hi, dts = slack_range(self.limits, b.tension_n, b.nu_m, ram)
        dT, warn = None, False
        if dts is not None:
            abs_dt = np.abs(dts)
            limit = self.limits.slack.slack_fraction * self.limits.slack.t0_n
            self.stats.max_abs_tension_delta_n = max(
                self.stats.max_abs_tension_delta_n, float(abs_dt.max())
            )
            self.stats.slack_warnings += int(np.count_nonzero(abs_dt > limit))
            dT, warn = float(dts[-1]), bool(abs_dt[-1] > limit)
        v_limited = velocity_limited(self.servo.r1, self.servo.r0, self.limits, u, s)
        self.stats.limited["velocity"] += int(np.count_nonzero(v_limited))
        v, _ = self.limits.clamp_velocity(
            self.servo.velocity(float(u[-1])), float(s[-1]), float(lo[-1]), float(hi[-1])
        )
        if self.config.dither.enabled and self._dither_t0 is not None:
            v = self._dithered_velocity(
                t_last, fade(t_last - self._dither_t0, self.config.dither.fade_s), v
            )
        limited = frozenset(("velocity",)) if v_limited[-1] else frozenset()
        cmd = Command(
            t_last, float(b.h[-1]), v, Mode.ACTIVE, True, None, limited, dT, warn, float(b.d[-1])
        )
        # as _emit, with the block's velocity-limit count already in the statistics
        self._ram = _RamState(cmd.stamp_s, cmd.ram_displacement_m, cmd.ram_velocity_mps)
        self.last_command = cmd
        return cmd

    # -- lifecycle ------------------------------------------------------------------------
    def activate(self, now_s: float | None = None) -> None:
        """Start controlling: the servo starts from the ram's present position at the next sample.

        now_s: receipt-clock time of the activation (starts the watchdog), default: none yet.
        """
        self._active_requested = True
        self._activated_rx = now_s
        if self._mode == Mode.INACTIVE:
            self._servo_running = False
            self._set_mode(Mode.ACTIVE, "activated", self._now_stamp())

    def deactivate(self) -> None:
        """Stop controlling: the ram returns smoothly to neutral (mode INACTIVE)."""
        self._active_requested = False
        if self._mode != Mode.INACTIVE:
            self._start_ramp(self._now_stamp())
            self._set_mode(Mode.INACTIVE, "deactivated", self._now_stamp())

    # -- per sample -----------------------------------------------------------------------
    def update(
        self,
        t_s: float,
        displacement_m: float | None,
        velocity_mps: float | None,
        acceleration_mps2: float | None,
        tension_n: float | None = None,
        received_s: float | None = None,
    ) -> Command:
        """Take one anchorage sample (REP-103, z up) and return the ram command stamped t_s."""
        rx = t_s if received_s is None else received_s
        measured = {
            "displacement": displacement_m,
            "velocity": velocity_mps,
            "acceleration": acceleration_mps2,
        }
        source = self.operator.required()
        used: dict[str, float | None] = {source: measured[source], "tension": tension_n}
        if self.limits.slack.enabled and tension_n is None:
            used["displacement"] = displacement_m
        reason = self.validator.check(t_s, used, source, received_s)
        if reason is not None:
            return self._rejected(t_s, rx, reason)
        if self.validator.resynced:  # the stream's clock moved: restart as after a gap
            self._last_valid_stamp = None
            self._servo_running = False
            self.operator.reset()

        dt = None if self._last_valid_stamp is None else t_s - self._last_valid_stamp
        gap = dt is not None and dt > self.config.watchdog_timeout_s
        if gap and self._mode in (Mode.ACTIVE, Mode.HOLD):
            # The watchdog would have fired during the gap: fault now, as check() would have,
            # with the ram's return to neutral starting now (it held still meanwhile).
            assert dt is not None and self._last_valid_stamp is not None  # a gap has both
            self._fault(self._last_valid_stamp + self.config.watchdog_timeout_s, dt, t_s)
        if gap or dt is None:
            self.operator.reset()
            self._servo_running = False
            dt = None
        self._last_valid_stamp = t_s
        self._last_valid_rx = rx

        if dt is not None:
            self._dt_last = dt  # predicted length of the coming interval
        value = measured[source]
        assert value is not None  # the validator rejects a missing source
        u = self.operator(dt, -value)  # L_i[nu] with nu = -z_up (thesis sign)
        self._u_last = u
        nu = None if displacement_m is None else -displacement_m
        s_meas = (
            self._ramp(t_s)[0] if self._ramp is not None else self._ram.held(self.limits.stroke_m)
        )

        if self._mode == Mode.FAULT:
            self._recovery += 1
            if self._recovery >= self.config.recovery_samples:
                target = Mode.ACTIVE if self._active_requested else Mode.INACTIVE
                self._set_mode(target, f"recovered after {self._recovery} valid samples", t_s)
                self._servo_running = False
        elif self._mode == Mode.HOLD:
            self._set_mode(Mode.ACTIVE, "valid sample", t_s)

        bounds = self.limits.slack.bounds(tension_n, s_meas, nu)
        dT = None if bounds is None else bounds[2]
        limited: set[str] = set()
        if self._mode == Mode.ACTIVE:
            if self._ramp is not None:  # activated or recovered while returning to neutral
                s_start = s_meas
                self._ramp = None
            else:
                s_start = self._ram.s_m
            if self._servo_running and dt is not None:
                s_prev = self.servo.s
                s_cand = self.servo.step(dt, u)
            else:
                self.servo.reset(s_start)
                s_cand = self.servo.start(u)
                s_prev, dt = None, None
                self._servo_running = True
                self._dither_t0 = t_s
            s, limited, lo, hi = self.limits.clamp(
                s_cand, s_prev, dt, None if bounds is None else (bounds[0], bounds[1])
            )
            self.servo.set_state(s)  # anti-windup: the servo continues from the real ram
            v, v_limited = self.limits.clamp_velocity(self.servo.velocity(u), s, lo, hi)
            if v_limited:
                limited.add("velocity")
            if self.config.ram_output == "interval_mean" and s_prev is not None:
                s = self._held_value(s, u, lo, hi)
            s, v, dither = self._add_dither(t_s, s, v, lo, hi)
        else:
            s, v = self._neutral(t_s)
            dither = 0.0
        return self._emit(
            Command(
                t_s, s, v, self._mode, True, None, frozenset(limited), dT, self._slack(dT), dither
            )
        )

    def check(self, now_s: float) -> Command | None:
        """Watchdog, in the receipt clock: FAULT if no valid sample for watchdog_timeout_s.

        Returns the command the ram should follow now (stamped in the sample clock,
        extrapolated) when the watchdog has just fired and while the ram returns to neutral
        without samples; None otherwise (the latest sample's command stands).
        """
        ref = self._watch_reference()
        if ref is None or now_s - ref <= self.config.watchdog_timeout_s:
            return None
        offset = self._clock_offset()
        t_equiv = now_s + offset
        just_faulted = self._mode in (Mode.ACTIVE, Mode.HOLD)
        if just_faulted:
            self._fault(ref + self.config.watchdog_timeout_s + offset, now_s - ref)
        if just_faulted or self._ramp is not None:
            s, v = self._neutral(t_equiv)
            return self._emit(Command(t_equiv, s, v, self._mode, False, "stale"))
        return None

    # -- internals ------------------------------------------------------------------------
    def _watch_reference(self) -> float | None:
        """Receipt time the watchdog measures from; None (no watch) until the first valid
        sample: a tendon activated before its stream starts waits for it at rest instead of
        faulting, and its times stay on the sample clock."""
        if self._last_valid_rx is None:
            return None
        refs = [x for x in (self._last_valid_rx, self._activated_rx) if x is not None]
        return max(refs)

    def _clock_offset(self) -> float:
        """Sample-stamp clock minus receipt clock, from the latest valid sample."""
        if self._last_valid_stamp is None or self._last_valid_rx is None:
            return 0.0
        return self._last_valid_stamp - self._last_valid_rx

    def _now_stamp(self) -> float:
        return self._ram.stamp_s if self._ram.stamp_s is not None else 0.0

    def _set_mode(self, new: Mode, reason: str, t_s: float) -> None:
        if new == self._mode:
            return
        tr = Transition(t_s, self._mode, new, reason)
        self._mode = new
        self.transitions.append(tr)
        if self.on_transition is not None:
            self.on_transition(tr)

    def _start_ramp(self, t_s: float) -> None:
        s0 = self._ramp(t_s)[0] if self._ramp is not None else self._ram.held(self.limits.stroke_m)
        self._ramp = NeutralRamp(t_s, s0, self.limits.velocity_mps, self.config.neutral_ramp_s)
        self._servo_running = False

    def _fault(self, t_fault_s: float, age_s: float, ramp_from_s: float | None = None) -> None:
        self.stats.faults += 1
        self._recovery = 0
        self._start_ramp(t_fault_s if ramp_from_s is None else ramp_from_s)
        self._set_mode(Mode.FAULT, self._no_valid_sample(age_s), t_fault_s)

    def _no_valid_sample(self, age_s: float) -> str:
        """Why there has been no valid sample for age_s: the clocks, while the samples are
        stamped ahead of this one, else the watchdog's plain reason."""
        lead = self.validator.last_lead_s
        if self.validator.future_since_s is not None and lead is not None:
            return (
                f"clock: samples stamped {lead:.3f} s ahead of this node's clock (more than "
                f"max_stamp_lead_s {self.config.max_stamp_lead_s:g} s) for {age_s:.3f} s: the "
                "sensor's host and this one disagree on the time; synchronize their clocks "
                "(chrony or PTP)"
            )
        return f"watchdog: no valid sample for {age_s:.3f} s"

    def _clock_fault(self, rx: float) -> None:
        """FAULT once samples have been stamped ahead for watchdog_timeout_s in a row (receipt
        clock), also before any valid sample (the watchdog waits for a first one)."""
        since = self.validator.future_since_s
        if since is None or rx - since <= self.config.watchdog_timeout_s:
            return
        if self._mode in (Mode.ACTIVE, Mode.HOLD):
            self._fault(self._now_stamp(), rx - since)

    def _held_value(self, s_m: float, u: float, lo: float, hi: float) -> float:
        """Mean of the servo's S over the coming interval (length = the last interval), with
        L_i[nu] held at u: R0i u + (S_k - R0i u) (1 - e^{-x})/x, x = R1 dt; limited."""
        dt = self._dt_last
        assert dt is not None  # held only after a first interval
        target = self.servo.r0 * u
        mean = target + (s_m - target) * interval_mean_factor(self.servo.r1 * dt)
        mean = min(max(mean, lo), hi)
        if self._ram.stamp_s is not None:
            # the rate limit from the servo's own part of the last command (the dither is
            # added, and limited, after this)
            prev = self._ram.s_m - (self.last_command.dither_m if self.last_command else 0.0)
            step = self.limits.velocity_mps * dt
            mean = min(max(mean, prev - step), prev + step)
        return min(max(mean, -self.limits.stroke_m), self.limits.stroke_m)

    def _add_dither(
        self, t_s: float, s_m: float, v_mps: float, lo: float, hi: float
    ) -> tuple[float, float, float]:
        """(S, dS/dt, dither part of S) with the faded-in dither added to the servo's S and
        limited like it (stroke, slack bounds, velocity step from the ram's last command)."""
        if not self.config.dither.enabled or self._dither_t0 is None:
            return s_m, v_mps, 0.0
        g = fade(t_s - self._dither_t0, self.config.dither.fade_s)
        dt = self._dt_last
        held_dt = dt if self.config.ram_output == "interval_mean" else None
        held, rate = self.dither.held_and_velocity(t_s, held_dt)
        d = g * held
        total = min(max(s_m + d, lo, -self.limits.stroke_m), hi, self.limits.stroke_m)
        if self._ram.stamp_s is not None and dt is not None:
            step = self.limits.velocity_mps * dt
            total = min(max(total, self._ram.s_m - step), self._ram.s_m + step)
        return total, self._within_velocity(v_mps + g * rate), total - s_m

    def _dithered_velocity(self, t_s: float, g: float, v_mps: float) -> float:
        """dS/dt (m/s) with the dither's rate (faded by g) added, within the velocity limit."""
        return self._within_velocity(v_mps + g * self.dither.velocity(t_s))

    def _within_velocity(self, v_mps: float) -> float:
        return min(max(v_mps, -self.limits.velocity_mps), self.limits.velocity_mps)

    def _neutral(self, t_s: float) -> tuple[float, float]:
        if self._ramp is None:
            return 0.0, 0.0
        s, v = self._ramp(t_s)
        if self._ramp.done(t_s):
            self._ramp = None
        return s, v

    def _rejected(self, t_s: float, rx: float, reason: str) -> Command:
        # a stamp ahead of this clock is no time to act on: the ram state stays as it is
        trusted = math.isfinite(t_s) and reason != "future"
        stamp = t_s if trusted else self._now_stamp()
        if self._mode == Mode.ACTIVE and reason in ("nonfinite", "missing", "future"):
            self._set_mode(Mode.HOLD, f"rejected sample ({reason})", stamp)
        ref = self._watch_reference()
        if ref is not None and math.isfinite(rx):
            age = rx - ref
            if age > self.config.watchdog_timeout_s and self._mode in (Mode.ACTIVE, Mode.HOLD):
                self._fault(ref + self.config.watchdog_timeout_s + self._clock_offset(), age)
        if reason == "future" and math.isfinite(rx):
            self._clock_fault(rx)
        if self._mode in (Mode.FAULT, Mode.INACTIVE) and trusted and self._ramp is not None:
            s, v = self._neutral(t_s)
        elif self._mode in (Mode.FAULT, Mode.INACTIVE):
            s, v = (0.0, 0.0) if self._ramp is None else (self._ram.s_m, 0.0)
        else:  # HOLD: the ram stays where the last command put it
            s, v = self._ram.s_m, 0.0
        cmd = Command(stamp, s, v, self._mode, False, reason)
        if reason in ("nonfinite", "missing") and math.isfinite(t_s):
            return self._emit(cmd)
        return cmd  # duplicate, out-of-order and future samples leave the ram state alone

    def _slack(self, dT: float | None) -> bool:
        if dT is None:
            return False
        self.stats.max_abs_tension_delta_n = max(self.stats.max_abs_tension_delta_n, abs(dT))
        warn = abs(dT) > self.limits.slack.slack_fraction * self.limits.slack.t0_n
        if warn:
            self.stats.slack_warnings += 1
        return warn

    def _emit(self, cmd: Command) -> Command:
        # the ram follows the latest command, whatever its stamp
        self._ram = _RamState(cmd.stamp_s, cmd.ram_displacement_m, cmd.ram_velocity_mps)
        for key in cmd.limited:
            self.stats.limited[key] += 1
        self.last_command = cmd
        return cmd


class SimulatorTendon:
    """Adapter to the in-process simulator's protocol: update(...) -> ram displacement (m).

    Wraps a TendonController; the full Command of the latest call is ``last_command``.
    Inputs are REP-103 (z up) like the messages, so the simulator and the ROS graph feed the
    controller the same numbers.
    """

    passive = False  # the simulator's hint: this tendon moves its ram

    def __init__(self, controller: TendonController, active: bool = True) -> None:
        self.controller = controller
        if active:
            controller.activate()
        self.last_command: Command | None = None

    def update(
        self,
        t_s: float,
        displacement_m: float | None,
        velocity_mps: float | None,
        acceleration_mps2: float | None,
        tension_n: float | None = None,
    ) -> float:
        """Return the ram displacement S (m, positive adds tension) for the interval from t_s.

        t_s goes through the header-stamp round trip first (nearest integer nanosecond, then
        seconds, as the tendon node converts stamps), so that the controller sees the numbers of
        the ROS graph, whose plant stamps sample k with bridge_graph.contract.sample_stamp_ns.
        """
        t_msg = stamp_to_s(s_to_stamp_ns(t_s))
        self.last_command = self.controller.update(
            t_msg, displacement_m, velocity_mps, acceleration_mps2, tension_n
        )
        return self.last_command.ram_displacement_m

    @staticmethod
    def stamps_ns(t_s: np.ndarray) -> np.ndarray:
        """The header stamps (ns, int64) that `update` hands the controller for sample times
        t_s (s): the nearest integer nanosecond, as bridge_graph.contract.s_to_stamp_ns."""
        stamps: np.ndarray = np.rint(np.asarray(t_s, dtype=float) * NS_PER_S).astype(np.int64)
        return stamps

    def continue_block(self, start: BlockStart, b: BlockSamples) -> None:
        """TendonController.continue_block; the last command becomes `last_command`."""
        self.last_command = self.controller.continue_block(start, b)

    @property
    def ram_velocity_mps(self) -> float:
        """dS/dt (m/s) of the latest command."""
        return 0.0 if self.last_command is None else self.last_command.ram_velocity_mps

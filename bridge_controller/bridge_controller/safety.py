"""Safety layer of a tendon controller: gain check, sample validation, limits, neutral ramp.

- ``check_gains_stable``: eq 135's stable region per sensor type (eps >= 0 always; tau >= 0 for
  acceleration and velocity sensors, tau <= 0 for the displacement sensor), raised as
  ``UnstableGainsError`` (a ValueError) with a message naming the rule.
- ``SampleValidator``: rejects and counts non-finite, future, out-of-order and duplicate samples;
  re-synchronizes after consecutive stamp rejections; counts the samples lost before an
  accepted one from the gap in its stamps (bridge_graph.loss).
- ``RamLimits``: stroke (m), velocity (m/s) and stay-slack limits on the ram command. The slack
  limit keeps the ram from taking the predicted tension change past |dT| = slack_fraction T0
  (appendix 1, eq 1-7: the analysis holds only while the stay stays in tension). Its range
  always holds the neutral ram S = 0: where the deck's motion alone has |dT| past the bound,
  the ram may stay at neutral or relieve the stay, and is never driven against the deck to
  restore the bound (that fed a limit cycle under velocity feedback). dT comes from the
  measured tension when the sample has it, otherwise from the stay model
  dT = k (nu sin(phi) + S) (eq 106).
- ``NeutralRamp``: a smooth, finite-duration return of the ram to S = 0 (half-cosine in time,
  zero velocity at both ends, peak velocity within the velocity limit).

Plain Python: no rclpy, no messages.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bridge_graph.contract import s_to_stamp_ns
from bridge_graph.loss import StampGaps

from .servo import nondimensional_from_gains, sensor_order

FloatArray = float | np.ndarray
"""A value or an array of them, one per sample."""


class UnstableGainsError(ValueError):
    """Gains outside the stable region of thesis eq 135 for the sensor type."""


def check_gains_stable(
    sensor: str, r1: float, r0: float, omega_f_radps: float | None = None
) -> None:
    """Raise UnstableGainsError unless (R1, R0i) lie in eq 135's stable region for `sensor`.

    Eq 135: eps >= 0 and tau >= 0 for acceleration and velocity sensors; eps >= 0 and tau <= 0
    for the displacement sensor. eps = R1/w_f and tau = R0i w_f^2 (eq 134) have the signs of R1
    and R0i, so the test needs no w_f; when w_f is given the message quotes eps and tau.
    """
    sensor_order(sensor)  # unknown sensor -> ValueError naming the valid ones
    if not (math.isfinite(r1) and math.isfinite(r0)):
        raise UnstableGainsError(f"gains must be finite, got R1={r1}, R0i={r0}")
    if omega_f_radps:
        eps, tau = nondimensional_from_gains(r1, r0, omega_f_radps)
        quoted = f"eps={eps:g}, tau={tau:g} (R1={r1:g} 1/s, R0i={r0:g})"
    else:
        quoted = f"R1={r1:g} 1/s, R0i={r0:g}"
    if r1 < 0.0:
        raise UnstableGainsError(
            f"unstable gains for the {sensor} sensor: {quoted}; eq 135 needs eps >= 0"
        )
    if sensor == "displacement" and r0 > 0.0:
        raise UnstableGainsError(
            f"unstable gains for the displacement sensor: {quoted}; eq 135 needs tau <= 0"
        )
    if sensor != "displacement" and r0 < 0.0:
        raise UnstableGainsError(
            f"unstable gains for the {sensor} sensor: {quoted}; eq 135 needs tau >= 0"
        )


@dataclass
class SampleCounters:
    """Counts of samples seen by a tendon controller."""

    accepted: int = 0
    nonfinite: int = 0
    out_of_order: int = 0
    duplicate: int = 0
    missing: int = 0  # the sensor's required quantity was absent (None)
    future: int = 0  # stamped beyond the tolerance ahead of the receiver's clock
    resyncs: int = 0  # re-synchronizations after consecutive stamp rejections
    lost: int = 0  # never received: the gaps in the accepted samples' stamps

    @property
    def rejected(self) -> int:
        """All rejected samples."""
        return self.nonfinite + self.out_of_order + self.duplicate + self.missing + self.future


class SampleValidator:
    """Accept a sample only if its stamp is finite, later than the last accepted one and not
    beyond `max_lead_s` ahead of the receiver's clock, and its used values are finite; count
    every rejection by reason.

    A rejected stamp never becomes the reference (a sample stamped an hour ahead cannot make the
    following valid samples look out of order). After `resync_after` consecutive duplicate or
    out-of-order stamps (0 = never) the validator re-synchronizes: it accepts that sample as
    the new reference and sets `resynced`, so that the caller restarts its filters as after a
    gap (a sensor that restarted its stamps). Samples stamped ahead of the receiver's clock are
    never followed so: the stream and the receiver disagree on the time, and every following
    sample would be ahead again (following them accepted one sample in 21 and held the ram
    between). `future_since_s` is the receipt time of the first of the samples rejected as
    future in a row (None after an accepted one), `last_lead_s` the lead of the latest, s.
    Samples lost in transport (a full keep-last queue, best-effort delivery) are counted from
    the gaps in the accepted stamps of a stream of `rate_hz` samples per second (0: its
    smallest stamp step).
    """

    def __init__(
        self, max_lead_s: float = math.inf, resync_after: int = 0, rate_hz: float = 0.0
    ) -> None:
        self.counters = SampleCounters()
        self.gaps = StampGaps(rate_hz)
        self.last_stamp_s: float | None = None
        self.max_lead_s = max_lead_s
        self.resync_after = resync_after
        self.resynced = False  # the last accepted sample re-synchronized the stamps
        self.future_since_s: float | None = None
        self.last_lead_s: float | None = None
        self._stamp_rejections = 0  # consecutive

    def reset(self) -> None:
        """Forget the last stamp (counters are kept)."""
        self.last_stamp_s = None
        self.gaps.restart()

    def check(
        self,
        t_s: float,
        values: dict[str, float | None],
        required: str,
        received_s: float | None = None,
    ) -> str | None:
        """Return None if the sample is valid (and record its stamp) or the rejection reason.

        values maps quantity names to values (None = not provided); `required` must be present.
        Every provided value must be finite. received_s: the receiver's clock at receipt (s;
        None: no lead check).
        """
        c = self.counters
        self.resynced = False
        if values.get(required) is None:
            c.missing += 1
            return "missing"
        if not math.isfinite(t_s) or any(
            v is not None and not math.isfinite(v) for v in values.values()
        ):
            c.nonfinite += 1
            return "nonfinite"
        reason = None
        if received_s is not None and t_s > received_s + self.max_lead_s:
            c.future += 1
            self.last_lead_s = t_s - received_s
            if self.future_since_s is None:
                self.future_since_s = received_s
            return "future"
        if self.last_stamp_s is not None and t_s == self.last_stamp_s:
            reason = "duplicate"
        elif self.last_stamp_s is not None and t_s < self.last_stamp_s:
            reason = "out_of_order"
        if reason is not None:
            self._stamp_rejections += 1
            if not (self.resync_after and self._stamp_rejections >= self.resync_after):
                setattr(c, reason, getattr(c, reason) + 1)
                return reason
            c.resyncs += 1  # so many in a row: the stream's clock moved, follow it
            self.resynced = True
            self.gaps.restart()
        self._stamp_rejections = 0
        self.future_since_s = None
        self.last_stamp_s = t_s
        c.accepted += 1
        c.lost += self.gaps.observe(s_to_stamp_ns(t_s))
        return None


@dataclass
class SlackModel:
    """The stay's tension model for slack protection (appendix 1, eqs 1-1 to 1-7, 106).

    t0_n: dead-load tension T0 (N); stiffness_npm: axial stiffness E0 A0 / l0 (N/m);
    sin_phi: sine of the stay angle; slack_fraction: the ram never takes |dT| past
    slack_fraction T0.
    Disabled when t0_n or stiffness_npm is not positive.
    """

    t0_n: float = 0.0
    stiffness_npm: float = 0.0
    sin_phi: float = 1.0
    slack_fraction: float = 0.8

    @property
    def enabled(self) -> bool:
        """True when T0 and the stay stiffness are configured."""
        return self.t0_n > 0.0 and self.stiffness_npm > 0.0

    def bounds(
        self, tension_n: float | None, ram_at_measurement_m: float, nu_m: float | None
    ) -> tuple[float, float, float] | None:
        """Ram displacement range (S_lo, S_hi) in m, and dT now (N), for one sample: `ranges`.

        Returns None when disabled or when neither tension nor nu is available.
        """
        r = self.ranges(tension_n, ram_at_measurement_m, nu_m)
        return None if r is None else (float(r[0]), float(r[1]), float(r[2]))

    def ranges(
        self,
        tension_n: FloatArray | None,
        ram_at_measurement_m: FloatArray,
        nu_m: FloatArray | None,
    ) -> tuple[FloatArray, FloatArray, FloatArray] | None:
        """The ram displacement range (S_lo, S_hi) in m and dT now (N): floats for one
        sample, arrays for one per sample.

        The range keeps |dT| <= fraction T0, widened to hold S = 0: where the neutral ram
        already has |dT| past the bound, the range runs from neutral to the bound, so the ram
        can relieve the stay but is never forced past neutral against the deck's motion.
        With a measured tension T: dT(S) = (T - T0) + k (S - S_meas), S_meas being the ram
        position when T was measured. Without: dT(S) = k (nu sin(phi) + S). Returns None when
        disabled or when neither tension nor nu is available.
        """
        if not self.enabled:
            return None
        k = self.stiffness_npm
        if tension_n is not None:
            dt_now = tension_n - self.t0_n
            base = dt_now - k * ram_at_measurement_m  # dT(S) = base + k S
        elif nu_m is not None:
            base = k * nu_m * self.sin_phi
            dt_now = base + k * ram_at_measurement_m
        else:
            return None
        limit = self.slack_fraction * self.t0_n
        return _through_zero((-limit - base) / k, (limit - base) / k) + (dt_now,)


def _through_zero(lo: FloatArray, hi: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(min(lo, 0), max(hi, 0)), elementwise for arrays (builtins for floats: the per-sample
    path, where numpy's scalar calls would cost more than the rest of the check)."""
    if isinstance(lo, np.ndarray) or isinstance(hi, np.ndarray):
        return np.minimum(lo, 0.0), np.maximum(hi, 0.0)
    return min(lo, 0.0), max(hi, 0.0)


@dataclass
class RamLimits:
    """Hardware limits of the ram: |S| <= stroke_m (m), |dS/dt| <= velocity_mps (m/s)."""

    stroke_m: float = 0.5
    velocity_mps: float = 0.5
    slack: SlackModel = field(default_factory=SlackModel)

    def __post_init__(self) -> None:
        if not (self.stroke_m > 0.0 and self.velocity_mps > 0.0):
            raise ValueError(
                f"ram limits must be positive: stroke {self.stroke_m} m, "
                f"velocity {self.velocity_mps} m/s"
            )
        if not 0.0 < self.slack.slack_fraction <= 1.0:
            raise ValueError(f"slack_fraction must be in (0, 1], got {self.slack.slack_fraction}")

    def clamp(
        self,
        s_m: float,
        s_prev_m: float | None,
        dt_s: float | None,
        slack_bounds: tuple[float, float] | None,
    ) -> tuple[float, set[str], float, float]:
        """Limit a candidate ram position; return (S, reasons, lo, hi).

        Priority (lowest first, each later one overrides): slack range, then the rate limit from
        the previous position, then the stroke (the hard end stops). lo/hi are the final
        admissible range used (for zeroing an outward velocity at a bound).
        """
        reasons: set[str] = set()
        lo, hi = -self.stroke_m, self.stroke_m
        lo_why = hi_why = "stroke"
        if slack_bounds is not None:
            if slack_bounds[0] > lo:
                lo, lo_why = min(slack_bounds[0], self.stroke_m), "slack"
            if slack_bounds[1] < hi:
                hi, hi_why = max(slack_bounds[1], -self.stroke_m), "slack"
        if s_m > hi:
            reasons.add(hi_why)
        elif s_m < lo:
            reasons.add(lo_why)
        s = min(max(s_m, lo), hi)
        if s_prev_m is not None and dt_s is not None:
            step = self.velocity_mps * dt_s
            if abs(s - s_prev_m) > step:
                reasons.add("velocity")
                s = s_prev_m + math.copysign(step, s - s_prev_m)
        if abs(s) > self.stroke_m:  # only if the limits were tightened while beyond them
            reasons.add("stroke")
            s = math.copysign(self.stroke_m, s)
        return s, reasons, lo, hi

    def clamp_velocity(self, v_mps: float, s_m: float, lo: float, hi: float) -> tuple[float, bool]:
        """Limit the ram velocity to the velocity limit and to zero outward at a bound."""
        limited = False
        if abs(v_mps) > self.velocity_mps:
            v_mps = math.copysign(self.velocity_mps, v_mps)
            limited = True
        if (s_m >= hi and v_mps > 0.0) or (s_m <= lo and v_mps < 0.0):
            v_mps, limited = 0.0, True
        return v_mps, limited


class NeutralRamp:
    """Half-cosine return of the ram from S0 to 0 over D = max(min_duration, pi |S0| / (2 vmax)).

    S(t) = S0 (1 + cos(pi (t - t0)/D)) / 2 and dS/dt = -S0 pi sin(pi (t - t0)/D) / (2 D): the
    position is continuous, the velocity starts and ends at zero and never exceeds vmax.
    """

    def __init__(
        self, t0_s: float, s0_m: float, velocity_limit_mps: float, min_duration_s: float
    ) -> None:
        self.t0_s = t0_s
        self.s0_m = s0_m
        self.duration_s = max(
            min_duration_s, math.pi * abs(s0_m) / (2.0 * velocity_limit_mps), 1e-9
        )

    def done(self, t_s: float) -> bool:
        """True once the ram has reached neutral."""
        return t_s - self.t0_s >= self.duration_s

    def __call__(self, t_s: float) -> tuple[float, float]:
        """(S in m, dS/dt in m/s) at time t_s (s)."""
        x = (t_s - self.t0_s) / self.duration_s
        if x >= 1.0:
            return 0.0, 0.0
        x = max(x, 0.0)
        s = self.s0_m * 0.5 * (1.0 + math.cos(math.pi * x))
        v = -self.s0_m * math.pi * math.sin(math.pi * x) / (2.0 * self.duration_s)
        return s, v

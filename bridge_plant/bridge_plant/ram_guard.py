"""The ram's own guard, at the actuator: what a ram accepts, and its safe state when it refuses.

The tendon controller limits its command (stroke, velocity, slack), but the ram must not trust
the network: a second publisher on its command topic, a command for another cable, a non-finite
value, or one beyond the ram's stroke or velocity limits could otherwise take it over. The plant
applies every command through a RamGuard (on a real bridge the hardware interface does the
same), which

- FOLLOWs valid commands exactly (the applied position is the commanded number, bit for bit);
  where several valid commands came between two samples (a burst, as a realtime plant gets
  after a network partition), the ram slews to the latest at the velocity limit;
- never applies a command older than `max_command_age_s`: its age is the plant's latest sample
  time minus the command's stamp (the stamp of the sample it answers), both on the plant's own
  sample clock, so no other host's clock enters it. A command older than that (a backlog that
  reliable delivery brings after a partition, or a loop slowed down) or stamped that far ahead
  (not an answer to one of the plant's samples) is refused and counted (`stale`); and when the
  command the ram follows grows that old with nothing newer (a tendon alive but silent), the
  ram leaves it too;
- on any invalid or stale command or more than one publisher, HOLDs the last valid position
  for `hold_s`, then returns to neutral (S = 0) along a raised cosine over `neutral_ramp_s`,
  never faster than the velocity limit;
- RECOVERs once exactly one publisher remains and `recovery_commands` consecutive valid commands
  have arrived: the position slews to the command at the velocity limit, then follows again.

Every transition is continuous and rate-limited. Units SI; positions in m (S > 0 adds tension).

Why 0.1 s (MAX_COMMAND_AGE_S): the main job's law (acceleration feedback, eps 0.1, tau 10) on
Bridge 2 at 40 m/s, typical sensor noise, seed 5, its commands delayed by a fixed number of
samples at 100 Hz (the in-process simulator, 120 s): sigma_Z 0.021 m with no delay and up to
60 ms, 0.027 m at 80 ms, 0.039 m at 100 ms (and the stays slack now and then), 0.13 m at
150 ms, more than the uncontrolled deck's 0.073 m, 0.73 m at 300 ms, flutter at 500 ms. Commands
older than about 0.1 s harm the deck more than no control at all (below the uncontrolled
flutter speed; above it no safe state is safe), so the ram refuses them.
Plain Python: no rclpy.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

#: Default of the age beyond which a command is refused (s; see the module docstring).
MAX_COMMAND_AGE_S = 0.1
#: Relative and absolute slack on the limits for rounding (a command exactly at the limit passes).
_REL_TOL = 1e-6
_ABS_TOL_M = 1e-12


class GuardMode(enum.Enum):
    FOLLOW = "follow"
    HOLD = "hold"
    NEUTRAL = "neutral"
    RECOVER = "recover"


@dataclass(frozen=True)
class RamLimits:
    """Limits and safe-state timing of one ram (m, m/s, s)."""

    stroke_m: float
    velocity_mps: float
    hold_s: float = 0.5
    neutral_ramp_s: float = 2.0
    recovery_commands: int = 3
    max_command_age_s: float = MAX_COMMAND_AGE_S

    def validate(self) -> None:
        for name in ("stroke_m", "velocity_mps", "neutral_ramp_s", "max_command_age_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"ram guard: {name} must be a positive number, got {v!r}")
        if not (math.isfinite(self.hold_s) and self.hold_s >= 0):
            raise ValueError(f"ram guard: hold_s must be >= 0, got {self.hold_s!r}")
        if self.recovery_commands < 1:
            raise ValueError("ram guard: recovery_commands must be >= 1")


class RamGuard:
    """The guard of one ram (see the module docstring); dt_s is the plant's sample interval."""

    def __init__(self, cable: str, limits: RamLimits, dt_s: float) -> None:
        limits.validate()
        self.cable = cable
        self.limits = limits
        self.dt_s = dt_s
        self.mode = GuardMode.FOLLOW
        self.position_m = 0.0  # applied over the coming interval
        self.rejected = 0  # invalid commands
        self.stale = 0  # commands refused for their age
        self.trips = 0  # transitions out of FOLLOW
        self.reason = ""  # why the guard last left FOLLOW
        self._accepted_m = 0.0  # the last valid command
        self._accepted_stamp_s: float | None = None  # and the sample it answers (None: unknown)
        self._good = 0  # consecutive valid commands while not following
        self._t_s = 0.0  # time in the current safe-state phase
        self._ramp_from_m = 0.0
        self._publishers_ok = True

    @property
    def max_step_m(self) -> float:
        """The largest position change over one interval the velocity limit allows (m)."""
        return self.limits.velocity_mps * self.dt_s * (1 + _REL_TOL) + _ABS_TOL_M

    @property
    def accepted_stamp_s(self) -> float | None:
        """The stamp (s) of the sample the last valid command answers (None: not known)."""
        return self._accepted_stamp_s

    def too_old(self, age_s: float | None) -> bool:
        """True for a command age (s; negative: stamped ahead) beyond max_command_age_s."""
        limit = self.limits.max_command_age_s * (1 + _REL_TOL)
        return age_s is not None and not abs(age_s) <= limit

    def check(
        self, cable_id: str, s_m: float, v_mps: float, age_s: float | None = None
    ) -> str | None:
        """Why a command is invalid for this ram, or None when it is valid. age_s: the plant's
        latest sample time minus the command's stamp (s), None when not known."""
        lim = self.limits
        if cable_id != self.cable:
            return f"a command for cable {cable_id!r} on {self.cable}'s command topic"
        if not (math.isfinite(s_m) and math.isfinite(v_mps)):
            return f"non-finite command (S = {s_m!r} m, dS/dt = {v_mps!r} m/s)"
        if self.too_old(age_s):
            assert age_s is not None  # too_old says so
            if age_s > 0:
                return (
                    f"a stale command: it answers a sample {age_s:.3f} s before the latest "
                    f"(max_command_age_s {lim.max_command_age_s:g} s)"
                )
            return (
                f"a command stamped {-age_s:.3f} s after the latest sample (more than "
                f"max_command_age_s {lim.max_command_age_s:g} s ahead: not an answer to one "
                "of this plant's samples; its sender's clock is off?)"
            )
        if abs(s_m) > lim.stroke_m * (1 + _REL_TOL) + _ABS_TOL_M:
            return f"S = {s_m:.4g} m beyond the stroke limit {lim.stroke_m:g} m"
        if abs(v_mps) > lim.velocity_mps * (1 + _REL_TOL) + _ABS_TOL_M:
            return f"dS/dt = {v_mps:.4g} m/s beyond the velocity limit {lim.velocity_mps:g} m/s"
        if self.mode is GuardMode.FOLLOW and abs(s_m - self._accepted_m) > self.max_step_m:
            step = s_m - self._accepted_m
            return (
                f"a step of {step:.4g} m in one sample (more than the velocity limit "
                f"{lim.velocity_mps:g} m/s allows in {self.dt_s:g} s)"
            )
        return None

    def publishers(self, count: int, names: str = "") -> None:
        """The number of publishers on the command topic now (more than one trips the guard)."""
        self._publishers_ok = count == 1 or (count == 0 and self.mode is GuardMode.FOLLOW)
        if count > 1:
            who = f": {names}" if names else ""
            self._trip(f"{count} publishers on {self.cable}'s command topic{who}")

    def lost(self, reason: str) -> None:
        """The ram's controller is gone (its liveliness lost): safe state until it is back."""
        self._publishers_ok = False
        self._trip(reason)

    def command(
        self,
        cable_id: str,
        s_m: float,
        v_mps: float,
        stamp_s: float | None = None,
        now_s: float | None = None,
    ) -> str | None:
        """Offer one command; returns the reason when it is refused (the guard trips).
        stamp_s: the stamp of the sample it answers; now_s: the plant's latest sample time (s,
        the plant's sample clock); the age check needs both."""
        age = None if stamp_s is None or now_s is None else now_s - stamp_s
        reason = self.check(cable_id, s_m, v_mps, age)
        if reason is not None:
            if self.too_old(age) and self.check(cable_id, s_m, v_mps) is None:
                self.stale += 1
            else:
                self.rejected += 1
            self._good = 0
            self._trip(reason)
            return reason
        self._accepted_m = s_m
        self._accepted_stamp_s = stamp_s
        if self.mode is not GuardMode.FOLLOW and self._publishers_ok:
            self._good += 1
            if self._good >= self.limits.recovery_commands and self.mode is not GuardMode.RECOVER:
                self.mode = GuardMode.RECOVER
        return None

    def step(self, now_s: float | None = None) -> float:
        """The position (m) to apply over the coming interval; advances the safe state.
        now_s: the plant's sample time at the interval's start (s): the command followed must
        not be older than max_command_age_s then (None: not checked)."""
        lim = self.limits
        stamp = self._accepted_stamp_s
        if (
            self.mode in (GuardMode.FOLLOW, GuardMode.RECOVER)
            and now_s is not None
            and stamp is not None
            and now_s - stamp > lim.max_command_age_s * (1 + _REL_TOL)
        ):
            self._trip(
                f"no fresh command: the latest answers a sample {now_s - stamp:.3f} s before "
                f"this one (max_command_age_s {lim.max_command_age_s:g} s)"
            )
        if self.mode is GuardMode.FOLLOW:
            # one command a sample (lockstep) passes as it is; several valid commands between
            # two samples (a realtime burst, e.g. a backlog delivered after a partition) are
            # each within one sample's step of the one before, not of the ram: it slews
            # toward the latest at the velocity limit
            if abs(self._accepted_m - self.position_m) <= self.max_step_m:
                self.position_m = self._accepted_m
            else:
                self.position_m = self._slew(self._accepted_m)
        elif self.mode is GuardMode.HOLD:
            self._t_s += self.dt_s
            if self._t_s >= lim.hold_s:
                self.mode, self._t_s, self._ramp_from_m = GuardMode.NEUTRAL, 0.0, self.position_m
        elif self.mode is GuardMode.NEUTRAL:
            self._t_s += self.dt_s
            x = min(self._t_s / lim.neutral_ramp_s, 1.0)
            target = self._ramp_from_m * 0.5 * (1.0 + math.cos(math.pi * x))
            self.position_m = self._slew(target)
        else:  # RECOVER: slew to the command, then follow it
            self.position_m = self._slew(self._accepted_m)
            if self.position_m == self._accepted_m:
                self.mode = GuardMode.FOLLOW
        return self.position_m

    def _slew(self, target_m: float) -> float:
        """One interval's move toward target_m at the nominal velocity limit (below the check's
        tolerance, so that a slewing ram never trips its own step check)."""
        nominal = self.limits.velocity_mps * self.dt_s
        diff = target_m - self.position_m
        if abs(diff) <= nominal:
            return target_m
        return self.position_m + math.copysign(nominal, diff)

    def _trip(self, reason: str) -> None:
        self.reason = reason
        if self.mode in (GuardMode.FOLLOW, GuardMode.RECOVER):
            self.trips += 1
            self.mode, self._t_s = GuardMode.HOLD, 0.0
        self._good = 0

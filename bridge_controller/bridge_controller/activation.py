"""When to switch the tendons on: wind hysteresis and operator override (plain Python).

The thesis activates the control only in severe storms. ActivationPolicy keeps a sliding mean
of the reported mean wind speed (m/s) over ``window_s`` seconds of sample stamps and wants the
tendons active once that mean rises above ``activate_above_mps``; it wants them inactive again
only when it falls below ``deactivate_below_mps`` (< activate_above_mps: hysteresis, so a
wind hovering at one threshold does not toggle the rams). An operator's command ("on" or "off")
overrides the wind; "auto" hands control back to it.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

OPERATOR_MODES = ("auto", "on", "off")


@dataclass(frozen=True)
class Decision:
    """A change of the wanted state at stamp t_s (s): active or not, and why."""

    t_s: float
    active: bool
    reason: str


class ActivationPolicy:
    """Hysteresis on the windowed mean wind plus operator override (see module docstring)."""

    def __init__(
        self, activate_above_mps: float, deactivate_below_mps: float, window_s: float = 10.0
    ) -> None:
        self.set_thresholds(activate_above_mps, deactivate_below_mps, window_s)
        self.operator = "auto"
        self.wind_active = False
        self.active = False
        self.decisions: list[Decision] = []
        self.rejected = 0
        self._samples: deque[tuple[float, float]] = deque()
        self._sum = 0.0
        self._last_t: float | None = None

    def set_thresholds(self, above_mps: float, below_mps: float, window_s: float) -> None:
        """Change the thresholds (m/s) and the window (s); ValueError if inconsistent."""
        if not (math.isfinite(above_mps) and math.isfinite(below_mps) and below_mps >= 0.0):
            raise ValueError(f"thresholds must be finite and >= 0, got {above_mps}, {below_mps}")
        if not below_mps < above_mps:
            raise ValueError(
                f"deactivate_below_mps ({below_mps}) must be below activate_above_mps "
                f"({above_mps}) for hysteresis"
            )
        if not (math.isfinite(window_s) and window_s >= 0.0):
            raise ValueError(f"window_s must be >= 0 s, got {window_s}")
        self.activate_above_mps = float(above_mps)
        self.deactivate_below_mps = float(below_mps)
        self.window_s = float(window_s)

    @property
    def mean_mps(self) -> float | None:
        """Mean wind over the window (m/s), None before the first sample."""
        return self._sum / len(self._samples) if self._samples else None

    def set_operator(self, mode: str, t_s: float) -> Decision | None:
        """Operator command: "on", "off" or "auto"; returns the decision if the state changes."""
        if mode not in OPERATOR_MODES:
            raise ValueError(f"operator mode {mode!r}: expected one of {', '.join(OPERATOR_MODES)}")
        self.operator = mode
        return self._decide(t_s, f"operator: {mode}")

    def update(self, t_s: float, mean_speed_mps: float) -> Decision | None:
        """Take one wind sample; return the decision if the wanted state changes."""
        if not (math.isfinite(t_s) and math.isfinite(mean_speed_mps)) or (
            self._last_t is not None and t_s <= self._last_t
        ):
            self.rejected += 1
            return None
        self._last_t = t_s
        self._samples.append((t_s, mean_speed_mps))
        self._sum += mean_speed_mps
        while self._samples and self._samples[0][0] < t_s - self.window_s:
            self._sum -= self._samples.popleft()[1]
        mean = self.mean_mps
        assert mean is not None  # a sample was just taken
        if not self.wind_active and mean > self.activate_above_mps:
            self.wind_active = True
            why = f"mean wind {mean:.2f} m/s above {self.activate_above_mps:g} m/s"
        elif self.wind_active and mean < self.deactivate_below_mps:
            self.wind_active = False
            why = f"mean wind {mean:.2f} m/s below {self.deactivate_below_mps:g} m/s"
        else:
            return None
        return self._decide(t_s, why)

    def _decide(self, t_s: float, reason: str) -> Decision | None:
        wanted = {"on": True, "off": False}.get(self.operator, self.wind_active)
        if wanted == self.active:
            return None
        self.active = wanted
        d = Decision(t_s, wanted, reason)
        self.decisions.append(d)
        return d

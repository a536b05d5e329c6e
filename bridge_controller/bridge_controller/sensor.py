"""Sensor operators L_i of the tendon controllers (thesis eqs 10-11, 42).

The feedback signal of tendon i is L_i[nu]: nu itself (displacement sensor, L_1 = 1), its rate
(velocity sensor, L_2 = d/dt) or its second rate (acceleration sensor, L_3 = d^2/dt^2), where nu
is the vertical motion of the stay's anchorage in the thesis's sign: positive DOWN, the direction
that stretches the stay. Messages follow REP-103 (z up), so the conversion nu = -z_up is made once,
here, by ``thesis_sign``.

A sensor supplies its own quantity: an accelerometer's acceleration is used as measured, never
obtained by differentiating a displacement. Only when a sensor is configured to lack the
quantity (``derive_from``) is it obtained from a lower one through a filtered derivative
s/(1 + Tf s), applied once per missing order and discretized exactly between irregular stamps
(its lag is ``servo.derivative_filter_transfer``, which the analysis can include).

Plain Python: no rclpy, no messages.
"""

from __future__ import annotations

import math

from .servo import DiscreteServo, sensor_order

#: Measured quantities, indexed by their order of derivative of nu.
QUANTITIES = ("displacement", "velocity", "acceleration")


def thesis_sign(z_up: float | None) -> float | None:
    """Convert a REP-103 (z up) anchorage quantity to the thesis's nu sign (positive down)."""
    return None if z_up is None else -z_up


class DerivativeFilter:
    """Filtered derivative y = s/(1 + Tf s) x with exact steps over irregular intervals.

    Written as y = (x - x_f)/Tf with the low-pass dx_f/dt = (x - x_f)/Tf, which is a
    DiscreteServo with R1 = 1/Tf and R0 = 1 (first-order hold on x), so the same exact
    discretization serves the servo and the filter. Units: y is x's unit per second.
    """

    def __init__(self, tf_s: float) -> None:
        if not (math.isfinite(tf_s) and tf_s > 0.0):
            raise ValueError(f"derivative filter time constant must be > 0 s, got {tf_s}")
        self.tf_s = float(tf_s)
        self._lag = DiscreteServo(1.0 / tf_s, 1.0, hold="foh")
        self._started = False

    def reset(self) -> None:
        """Forget the history (the next sample restarts the filter with zero output)."""
        self._started = False

    def update(self, dt_s: float | None, x: float) -> float:
        """Take sample x after dt_s seconds (None for the first sample); return dx/dt (filtered)."""
        if not self._started or dt_s is None:
            # Start at rest on the first sample: zero derivative, no start-up kick.
            self._lag.reset(x)
            self._lag.start(x)
            self._started = True
            return 0.0
        self._lag.step(dt_s, x)
        return (x - self._lag.s) / self.tf_s


class SensorOperator:
    """L_i[nu] for one sensor type, from the measured quantities of one anchorage sample.

    sensor: "displacement" | "velocity" | "acceleration" (what L_i the servo applies).
    derive_from: None (default: the sensor measures its quantity and it is used as is), or a
    lower quantity ("displacement" or "velocity") to differentiate through a filtered derivative
    of time constant derivative_filter_s when the sensor lacks its own quantity.
    """

    def __init__(
        self, sensor: str, derive_from: str | None = None, derivative_filter_s: float = 0.05
    ) -> None:
        self.sensor = sensor
        self.order = sensor_order(sensor)
        self.derive_from = derive_from
        self.derivative_filter_s = float(derivative_filter_s)
        if derive_from is None:
            self.source = sensor
            self.derivative_order = 0
            self._filters: list[DerivativeFilter] = []
        else:
            source_order = sensor_order(derive_from)
            if source_order >= self.order:
                raise ValueError(
                    f"derive_from={derive_from!r} must be a lower quantity than the {sensor} "
                    f"sensor's own (choose from {', '.join(QUANTITIES[: self.order]) or 'none'})"
                )
            self.source = derive_from
            self.derivative_order = self.order - source_order
            self._filters = [
                DerivativeFilter(derivative_filter_s) for _ in range(self.derivative_order)
            ]

    def reset(self) -> None:
        """Forget the derivative-filter history (after a gap or a fault)."""
        for f in self._filters:
            f.reset()

    def required(self) -> str:
        """Name of the measured quantity this operator reads ('displacement', ...)."""
        return self.source

    def __call__(self, dt_s: float | None, value: float) -> float:
        """Return L_i[nu] from the source quantity's value (thesis sign), dt_s since last sample."""
        y = value
        for f in self._filters:
            y = f.update(dt_s, y)
        return y

"""Hydraulic servomechanism of one active tendon (thesis eqs 10-15, 38, 134).

The ram displacement S (m, positive = stay elongation added by the ram, i.e. more tension)
obeys the first-order servo law

    dS/dt + R1 S = R1 R0i L_i[nu],

where nu is the sensed anchorage motion (m, thesis sign: positive stretches the stay) and
L_i is the sensor operator: L_1 = 1 (displacement), L_2 = d/dt (velocity), L_3 = d^2/dt^2
(acceleration). Its transfer function is G(s) = R1 R0i L_i(s) / (R1 + s) (eq 38).

This module is plain Python (no rclpy): the frequency-domain analysis (bridge_plant) and the
tendon controllers both take the servo from here, so there is one implementation.
"""

from __future__ import annotations

import math
from typing import Literal, TypeVar

import numpy as np

Sensor = Literal["displacement", "velocity", "acceleration"]

#: Power of s in L_i(s) for each sensor type (eq 42).
SENSOR_ORDER: dict[str, int] = {"displacement": 0, "velocity": 1, "acceleration": 2}


def sensor_order(sensor: str) -> int:
    """Return k such that L_i(s) = s**k; raise ValueError naming the valid sensors."""
    try:
        return SENSOR_ORDER[sensor]
    except KeyError:
        valid = ", ".join(SENSOR_ORDER)
        raise ValueError(f"unknown sensor {sensor!r}: expected one of {valid}") from None


#: A gain, or an array of gains (the conversions below work elementwise).
Gain = TypeVar("Gain", float, np.ndarray)


def gains_from_nondimensional(eps: Gain, tau: Gain, omega_f_radps: float) -> tuple[Gain, Gain]:
    """Convert the thesis's nondimensional gains to (R1 in 1/s, R0i).

    Eq 134 as printed: eps = R1 / w_f and tau = R0i w_f**2 for every sensor type, so
    R1 = eps w_f and R0i = tau / w_f**2. R0i's unit depends on the sensor: dimensionless for
    displacement, s for velocity, s**2 for acceleration (it multiplies L_i[nu]); only for the
    acceleration sensor is tau itself dimensionless (bridge_controller/README.md, "The law").
    """
    if omega_f_radps <= 0.0:
        raise ValueError(f"omega_f must be positive (rad/s), got {omega_f_radps}")
    return eps * omega_f_radps, tau / omega_f_radps**2


def nondimensional_from_gains(r1: float, r0: float, omega_f_radps: float) -> tuple[float, float]:
    """Inverse of gains_from_nondimensional: (R1, R0i) -> (eps, tau)."""
    return r1 / omega_f_radps, r0 * omega_f_radps**2


def servo_polynomials(
    r1: float | np.ndarray, r0: float | np.ndarray, sensor: str
) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator of G(s) = R1 R0i s**k / (s + R1), highest power first.

    Coefficient arrays follow numpy.polynomial's *poly1d* ordering (as numpy.polyval and
    scipy.signal use): num = [R1 R0i, 0, ..., 0] (k zeros), den = [1, R1]. r1 (1/s) and r0
    may be arrays (broadcast together): the coefficients are then the last axis, shapes
    (..., k + 1) and (..., 2), one row per gain pair.
    """
    k = sensor_order(sensor)
    gain = np.asarray(r1, dtype=float) * np.asarray(r0, dtype=float)
    r1b = np.broadcast_to(np.asarray(r1, dtype=float), gain.shape)
    num = np.zeros(gain.shape + (k + 1,))
    num[..., 0] = gain
    den = np.stack([np.ones(gain.shape), r1b], axis=-1)
    return num, den


def servo_transfer(
    s: np.ndarray | complex, r1: float | np.ndarray, r0: float | np.ndarray, sensor: str
) -> np.ndarray:
    """Evaluate G(s) = R1 R0i L_i(s) / (R1 + s) at complex s (rad/s); eq 38 and eq 129.

    With s = j w this is n1(w) + j n2(w) of eqs 71-73 (the algebra, not the printed text).
    """
    k = sensor_order(sensor)
    s = np.asarray(s, dtype=complex)
    return r1 * r0 * s**k / (r1 + s)


# ---------------------------------------------------------------------------------------------
# Discrete-time servo: the same law, integrated exactly over each actual sample interval.
# ---------------------------------------------------------------------------------------------

#: Input holds supported by the discrete servo (see DiscreteServo).
HOLDS = ("foh", "zoh")


def _exp_coefficients(x: float) -> tuple[float, float, float]:
    """Return (a, b_now, b_prev) for the exact first-order-lag step with x = R1 dt >= 0.

    a = exp(-x) is the state decay over the interval. For an input u that is linear between the
    previous sample u_prev and the current one u_now (first-order hold),
    S_now = a S_prev + R0 (b_prev u_prev + b_now u_now) with
    b_now = 1 - (1 - a)/x and b_prev = (1 - a)/x - a (b_now + b_prev = 1 - a). Series are used
    for small x, where the closed forms lose digits to cancellation.
    """
    if x < 1e-3:
        # b_now = sum_{n>=1} (-1)^(n+1) x^n/(n+1)!, b_prev = sum_{n>=1} (-1)^(n+1) n x^n/(n+1)!
        b_now = x / 2 - x**2 / 6 + x**3 / 24 - x**4 / 120 + x**5 / 720
        b_prev = x / 2 - x**2 / 3 + x**3 / 8 - x**4 / 30 + x**5 / 144
        return float(np.exp(-x)), b_now, b_prev
    one_minus_a = -np.expm1(-x)
    a = 1.0 - one_minus_a
    return float(a), float(1.0 - one_minus_a / x), float(one_minus_a / x - a)


def interval_mean_factor(x: float) -> float:
    """(1 - e^{-x}) / x for x = R1 dt >= 0 (1 at x = 0): the weight of S_k in the mean of
    S(t) over an interval of length dt when the input is held (the rest is R0i u's)."""
    return -math.expm1(-x) / x if x > 0.0 else 1.0


class DiscreteServo:
    """dS/dt + R1 S = R1 R0i u, integrated exactly between irregular sample stamps.

    u is the sensor signal L_i[nu] (m, m/s or m/s^2 in thesis sign), S the ram displacement (m).
    The step from stamp t_{k-1} to t_k uses the actual interval dt = t_k - t_{k-1}, so jitter
    and irregular sampling need no special handling:

    - ``hold="foh"`` (default): u is taken linear between u_{k-1} and u_k over the interval
      (first-order hold). S_k is then the exact continuous response at t_k, with no half-sample
      lag; the frequency response of the discrete servo approaches G(jw) with O(dt^2) error.
    - ``hold="zoh"``: u is held at u_{k-1} over the interval (zero-order hold);
      S_k = e^{-R1 dt} S_{k-1} + (1 - e^{-R1 dt}) R0i u_{k-1}; O(dt) error (half-sample lag).

    ``velocity(u)`` returns dS/dt at the current stamp from the differential equation itself,
    R1 (R0i u_k - S_k), which is exact at t_k whatever the hold. The state can be overwritten
    with ``set_state`` (anti-windup: after a limiter, the servo continues from the real ram
    position).
    """

    def __init__(self, r1: float, r0: float, hold: str = "foh") -> None:
        if hold not in HOLDS:
            raise ValueError(f"unknown hold {hold!r}: expected one of {', '.join(HOLDS)}")
        if not (np.isfinite(r1) and np.isfinite(r0)) or r1 < 0.0:
            raise ValueError(f"servo needs finite R1 >= 0 (1/s) and finite R0i, got {r1}, {r0}")
        self.r1 = float(r1)
        self.r0 = float(r0)
        self.hold = hold
        self.s = 0.0
        self._u_prev: float | None = None
        self._x_cached = math.nan
        self._coef_cached = (1.0, 0.0, 0.0)

    def set_gains(self, r1: float, r0: float) -> None:
        """Change R1 (1/s) and R0i; the ram state is kept (bumpless)."""
        if not (np.isfinite(r1) and np.isfinite(r0)) or r1 < 0.0:
            raise ValueError(f"servo needs finite R1 >= 0 (1/s) and finite R0i, got {r1}, {r0}")
        self.r1, self.r0 = float(r1), float(r0)

    def reset(self, s: float = 0.0) -> None:
        """Set the ram state to s (m) and forget the previous input sample."""
        self.s = float(s)
        self._u_prev = None

    def set_state(self, s: float) -> None:
        """Overwrite the ram state (m), keeping the previous input (used after limiting)."""
        self.s = float(s)

    def start(self, u: float) -> float:
        """Begin at the current state with first input u (no interval to integrate yet)."""
        self._u_prev = float(u)
        return self.s

    def step(self, dt_s: float, u: float) -> float:
        """Advance by dt_s > 0 seconds to the new sample u; return the new ram state S (m)."""
        if not dt_s > 0.0:
            raise ValueError(f"servo step needs dt > 0 s, got {dt_s}")
        if self._u_prev is None:
            return self.start(u)
        a, b_now, b_prev = self.coefficients(dt_s)
        if self.hold == "foh":
            forcing = b_prev * self._u_prev + b_now * u
        else:
            forcing = (b_prev + b_now) * self._u_prev
        self.s = a * self.s + self.r0 * forcing
        self._u_prev = float(u)
        return self.s

    def velocity(self, u: float) -> float:
        """dS/dt (m/s) at the current stamp for current input u: R1 (R0i u - S)."""
        return self.r1 * (self.r0 * u - self.s)

    def coefficients(self, dt_s: float) -> tuple[float, float, float]:
        """(a, b_now, b_prev) of the step over dt_s seconds (see `_exp_coefficients`)."""
        x = self.r1 * dt_s
        if x != self._x_cached:  # regular sampling: computed once
            self._coef_cached = _exp_coefficients(x)
            self._x_cached = x
        return self._coef_cached

    def linear_step(self, dt_s: float) -> tuple[float, float, float]:
        """(a, c_prev, c_now) with S_k = a S_{k-1} + c_prev u_{k-1} + c_now u_k: `step` over
        dt_s seconds as a linear map (c in S per unit of u), for either hold."""
        a, b_now, b_prev = self.coefficients(dt_s)
        if self.hold == "foh":
            return a, self.r0 * b_prev, self.r0 * b_now
        return a, self.r0 * (b_prev + b_now), 0.0

    @property
    def u_prev(self) -> float | None:
        """The previous input sample (None before `start`)."""
        return self._u_prev

    def restore(self, s: float, u_prev: float) -> None:
        """Continue from ram state s (m) with previous input u_prev, as after a step to them."""
        self.s = float(s)
        self._u_prev = float(u_prev)


def discrete_servo_frequency_response(
    omega_radps: np.ndarray, dt_s: float, r1: float, r0: float, hold: str = "foh"
) -> np.ndarray:
    """Frequency response S/u of DiscreteServo at a uniform step dt_s (z = e^{j w dt}).

    foh: R0i (b_now + b_prev z^-1) / (1 - a z^-1); zoh: R0i (1 - a) z^-1 / (1 - a z^-1).
    Multiply by L_i(jw) to compare with servo_transfer(jw) (the input is L_i[nu]).
    """
    a, b_now, b_prev = _exp_coefficients(r1 * dt_s)
    zinv = np.exp(-1j * np.asarray(omega_radps, dtype=float) * dt_s)
    num = b_now + b_prev * zinv if hold == "foh" else (b_now + b_prev) * zinv
    return r0 * num / (1.0 - a * zinv)


def derivative_filter_transfer(s: np.ndarray | complex, tf_s: float, order: int) -> np.ndarray:
    """(1/(1 + Tf s))**order: the lag a filtered derivative adds (s/(1 + Tf s) instead of s).

    A sensor that lacks the quantity L_i needs, configured to differentiate a lower one
    ``order`` times through the filter of time constant tf_s (s), feeds the servo with
    L_i(s)/(1 + Tf s)**order times nu; the analysis multiplies servo_transfer by this.
    """
    s = np.asarray(s, dtype=complex)
    return 1.0 / (1.0 + tf_s * s) ** order


def loop_transfer(
    s: np.ndarray | complex,
    r1: float,
    r0: float,
    sensor: str,
    derivative_filter_s: float = 0.0,
    derivative_order: int = 0,
) -> np.ndarray:
    """S(s)/nu(s) of a tendon controller: servo_transfer times any derivative-filter lag."""
    g = servo_transfer(s, r1, r0, sensor)
    if derivative_order:
        g = g * derivative_filter_transfer(s, derivative_filter_s, derivative_order)
    return g

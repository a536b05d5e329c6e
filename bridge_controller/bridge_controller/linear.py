"""A tendon's per-sample law as a linear map, for engines that propagate many samples at once.

While a `TendonController` is ACTIVE with its servo running, no limit acting and its samples
accepted at a regular step dt, each sample k is the linear map (`TendonController.linear_law`)

    u_k = -m_k                                      (m_k: the measured source quantity, z up)
    S_k = a S_{k-1} + c_prev u_{k-1} + c_now u_k    (DiscreteServo.step, DiscreteServo.linear_step)
    H_k = held_s S_k + held_u u_k + D_k             (the command held over [t_k, t_k+1))

u in the thesis's sign (m, m/s or m/s^2), S and H in m. held_s = (1 - e^{-x})/x and
held_u = R0i (1 - held_s) with x = R1 dt for ``ram_output="interval_mean"`` (the mean of the
servo's S over the coming interval, servo.interval_mean_factor), held_s = 1 and held_u = 0 for
``"state"``. D_k is the probe dither's part: the fade-in times the dither's interval mean at t_k,
a known function of time (`TendonController.dither_offsets`). The coefficients come from the
controller's own servo, so a block engine and the per-sample controller run one law.

`first_nonlinear` finds the first sample of such a block where the controller would not have
been linear: a stroke, slack-range or ram-rate limit on the servo state, the held value or the
dithered command. The velocity limit on the reported rate dS/dt = R1 (R0i u - S) changes no
position: it is counted (`velocity_limited`), not a reason to stop, unless dS/dt lies within
the margin of it. A margin (`MARGIN_M`, `MARGIN_MPS`) makes it
conservative, so a sample that rounding could put on either side of a limit is left to the
per-sample controller. `TendonController.continue_block` then takes the block's samples before
it as if `update` had been called for each (servo state, stamps, counters, statistics, last
command), so that the controller continues exactly from there.

Plain Python + numpy: no rclpy, no messages.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .safety import RamLimits

#: Distance (m) from a position limit, and from a ram step's limit, inside which a block's
#: sample counts as limited (the block and the per-sample controller differ by rounding).
MARGIN_M = 1e-9
#: The same for the velocity limit on dS/dt (m/s).
MARGIN_MPS = 1e-9


@dataclass(frozen=True)
class LinearLaw:
    """One tendon's per-sample law at a regular step (module docstring; units there).

    source: the measured quantity the law reads ('displacement', 'velocity',
    'acceleration'); u = -(that quantity, z up). dt_s: the step (s) the coefficients are for.
    r1_per_s, r0: the servo's gains (for its rate dS/dt = R1 (R0i u - S)).
    """

    source: str
    dt_s: float
    a: float
    c_prev: float
    c_now: float
    held_s: float
    held_u: float
    r1_per_s: float
    r0: float


@dataclass(frozen=True)
class BlockStart:
    """The tendon's state before a block's first sample k: servo S_{k-1} (m), its input
    u_{k-1}, the command in effect H_{k-1} (m) and the dither's part of it D_{k-1} (m)."""

    s_m: float
    u_prev: float
    ram_m: float
    dither_m: float


@dataclass(frozen=True)
class BlockSamples:
    """One tendon's samples j = 0..n-1 of a block, as the linear law gives them (arrays of n).

    stamps_ns: the sample stamps (ns, regular); u: the servo's input; s: its state S_j (m);
    h: the command H_j (m); d: its dither part D_j (m); tension_n: the measured stay tension
    (N) and displacement_m: the anchorage displacement (m, z up), as `update` gets them (None
    if it gets none).
    """

    stamps_ns: np.ndarray
    u: np.ndarray
    s: np.ndarray
    h: np.ndarray
    d: np.ndarray
    tension_n: np.ndarray | None
    displacement_m: np.ndarray | None

    def head(self, n: int) -> BlockSamples:
        """The first n samples."""
        return BlockSamples(
            self.stamps_ns[:n],
            self.u[:n],
            self.s[:n],
            self.h[:n],
            self.d[:n],
            None if self.tension_n is None else self.tension_n[:n],
            None if self.displacement_m is None else self.displacement_m[:n],
        )

    @property
    def nu_m(self) -> np.ndarray | None:
        """The thesis-sign anchorage displacement nu = -z_up (m), or None."""
        return None if self.displacement_m is None else -self.displacement_m

    def ram_before(self, start: BlockStart) -> np.ndarray:
        """The command in effect at each sample, H_{j-1} (m)."""
        return np.concatenate(([start.ram_m], self.h[:-1]))


def slack_range(
    limits: RamLimits,
    tension_n: np.ndarray | None,
    nu_m: np.ndarray | None,
    ram_at_measurement_m: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(lo, hi, dT) per sample: the admissible ram range (m) that `RamLimits.clamp` uses
    (stroke, narrowed by `SlackModel.bounds`, whose range always holds S = 0) and the tension
    change dT (N; None when the slack protection is off or has neither tension nor nu)."""
    stroke = limits.stroke_m
    n = ram_at_measurement_m.shape[0]
    lo, hi = np.full(n, -stroke), np.full(n, stroke)
    r = limits.slack.ranges(tension_n, ram_at_measurement_m, nu_m)
    if r is None:
        return lo, hi, None
    lo_sl, hi_sl, dt_now = (np.asarray(v) for v in r)
    lo = np.where(lo_sl > -stroke, np.minimum(lo_sl, stroke), lo)
    hi = np.where(hi_sl < stroke, np.maximum(hi_sl, -stroke), hi)
    return lo, hi, dt_now


def velocity_limited(
    r1_per_s: float, r0: float, limits: RamLimits, u: np.ndarray, s: np.ndarray
) -> np.ndarray:
    """Per sample, whether `RamLimits.clamp_velocity` limits the rate dS/dt = R1 (R0i u - S)
    (m/s) of a linear block's sample (its positions are inside the range, so only the
    velocity limit can)."""
    limited: np.ndarray = np.abs(r1_per_s * (r0 * u - s)) > limits.velocity_mps
    return limited


def first_nonlinear(
    law: LinearLaw,
    limits: RamLimits,
    start: BlockStart,
    interval_mean: bool,
    dithered: bool,
    b: BlockSamples,
) -> int:
    """Index of the first sample of block b where a limit would act (n if none).

    interval_mean: the controller's ram_output is "interval_mean"; dithered: its dither is
    on. The checks are `TendonController.update`'s limits in its order: the servo state
    against the slack range and stroke, its step against the rate limit, dS/dt within the
    margin of the velocity limit, then the held value and the dithered command against the
    range and the rate limit from the previous command.
    """
    s, h, d = b.s, b.h, b.d
    s_prev = np.concatenate(([start.s_m], s[:-1]))
    h_prev = b.ram_before(start)
    d_prev = np.concatenate(([start.dither_m], d[:-1]))
    stroke = limits.stroke_m
    lo, hi, _ = slack_range(limits, b.tension_n, b.nu_m, np.clip(h_prev, -stroke, stroke))
    lo, hi = lo + MARGIN_M, hi - MARGIN_M
    step = limits.velocity_mps * law.dt_s - MARGIN_M
    v = law.r1_per_s * (law.r0 * b.u - s)
    bad = (s > hi) | (s < lo) | (np.abs(s - s_prev) > step)
    bad |= np.abs(np.abs(v) - limits.velocity_mps) < MARGIN_MPS  # on either side: unsure
    if interval_mean:
        held = h - d
        bad |= (held > hi) | (held < lo) | (np.abs(held - (h_prev - d_prev)) > step)
    if dithered:
        bad |= (h > hi) | (h < lo) | (np.abs(h - h_prev) > step)
    return int(np.argmax(bad)) if bad.any() else int(s.shape[0])

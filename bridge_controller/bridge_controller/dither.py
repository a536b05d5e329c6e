"""Probe excitation: a known, periodic dither added to the tendons' ram commands.

Why: under the tendons' feedback the deck's ram-to-motion path cannot be identified from the
closed loop's own signals (a noise-free, low-order feedback law makes the data
uninformative; Ljung, System Identification, 2nd ed., ch. 13). A known external excitation at
the actuators makes it informative, as in the NASA AFW / S4T flutter-suppression tests and the
X-56A's orthogonal multisines (Grauer & Boucher, Aerospace 6(2):24, 2019).

Signal: two multisines of period `period_s`, one per deck mode of the first sine mode shape,
each on the cable pattern that moves only that mode:

- bending: all four rams in phase (W at both stations, no rotation);
- torsion: left rams +, right rams - (rotation, no net W).

Both stations a and b get the same value, the pattern of mode 1 (sin(pi x/l) is the same at
l/3 and 2l/3); mode 2 (opposite at the two stations) and mode 3 (zero at both) are not
excited. The lines are the harmonics k / period_s inside each band. The two multisines are
orthogonal in space (the modal combinations of the rams separate them exactly), so their bands
may overlap. Phases are Schroeder's, phi_k = -pi k (k - 1) / K, for a low crest factor; every
line of a band has the same amplitude, sqrt(2 / K) times the band's RMS, so that each band has
the stated RMS (m).

Each pattern has two bands with their own RMS. The resonance band (around the mode) informs
the frequency and damping. The gain band (`gain_band`: from just above the torsion band to an
octave above the torsion frequency) informs the modal gain c of c / (s^2 + 2 zeta w s + w^2),
hence the static compliance c / w^2 on which the closed loop's slow poles depend under
acceleration feedback. Above the resonances the loop cancels little of the dither and the
deck's buffeting response, against which the lines are measured, falls steeply while the cost
in deck motion per line falls as 1 / w^2 only: per unit of sigma_Z such a line carries
hundreds of times the information on c of a line below the resonance
(bridge_monitor/benchmarks/dither_design.py gives the figures).

The dither fades in with a raised cosine over `fade_s` from the tendon's activation, so that
switching it on is smooth. A window of any whole number of periods holds every line in whole
cycles: its DFT at the lines separates them without leakage.

Plain Python + numpy: no rclpy.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from bridge_graph.contract import side_sign

from .schema import TENDON

#: The tendon schema's defaults (one set of defaults for every route).
_D = TENDON.defaults()

#: The patterns, in the order of `Multisine.channels`.
PATTERNS: tuple[str, ...] = ("bending", "torsion")


def band_lines(period_s: float, band_hz: tuple[float, float]) -> np.ndarray:
    """Harmonic numbers k with k / period_s inside [lo, hi] Hz (k >= 1)."""
    lo, hi = band_hz
    k0 = max(1, math.ceil(lo * period_s - 1e-9))
    k1 = math.floor(hi * period_s + 1e-9)
    return np.arange(k0, k1 + 1, dtype=int)


@dataclass(frozen=True)
class DitherConfig:
    """Settings of the probe dither (SI units; amplitude 0 = off).

    Attributes:
        bending_rms_m, torsion_rms_m: RMS of each resonance band at one ram (m).
        period_s: period of both multisines (s); the line spacing is 1 / period_s (Hz).
        bending_band_hz, torsion_band_hz: (lo, hi) resonance band of each pattern (Hz).
        fade_s: raised-cosine fade-in from activation (s).
        bending_gain_rms_m, torsion_gain_rms_m: RMS of each gain band at one ram (m).
        bending_gain_band_hz, torsion_gain_band_hz: (lo, hi) gain band of each pattern (Hz).
    """

    bending_rms_m: float = _D["dither_bending_rms_m"]
    torsion_rms_m: float = _D["dither_torsion_rms_m"]
    period_s: float = _D["dither_period_s"]
    bending_band_hz: tuple[float, float] = (_D["dither_bending_lo_hz"], _D["dither_bending_hi_hz"])
    torsion_band_hz: tuple[float, float] = (_D["dither_torsion_lo_hz"], _D["dither_torsion_hi_hz"])
    fade_s: float = _D["dither_fade_s"]
    bending_gain_rms_m: float = _D["dither_bending_gain_rms_m"]
    torsion_gain_rms_m: float = _D["dither_torsion_gain_rms_m"]
    bending_gain_band_hz: tuple[float, float] = (
        _D["dither_bending_gain_lo_hz"],
        _D["dither_bending_gain_hi_hz"],
    )
    torsion_gain_band_hz: tuple[float, float] = (
        _D["dither_torsion_gain_lo_hz"],
        _D["dither_torsion_gain_hi_hz"],
    )

    def bands(self) -> list[tuple[str, str, float, tuple[float, float]]]:
        """(pattern, band name, RMS m, (lo, hi) Hz) of every band, resonance then gain."""
        return [
            (p, kind, getattr(self, f"{p}{suffix}_rms_m"), getattr(self, f"{p}{suffix}_band_hz"))
            for kind, suffix in (("resonance", ""), ("gain", "_gain"))
            for p in PATTERNS
        ]

    @functools.cached_property
    def enabled(self) -> bool:
        """True when any band has a positive amplitude (the config is frozen: found once)."""
        return any(rms > 0.0 for _, _, rms, _ in self.bands())

    def validate(self) -> None:
        """Raise ValueError naming the first bad setting."""
        for name in (
            "bending_rms_m",
            "torsion_rms_m",
            "bending_gain_rms_m",
            "torsion_gain_rms_m",
            "fade_s",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"dither {name} must be >= 0, got {v}")
        if not self.enabled:
            return
        if not (math.isfinite(self.period_s) and self.period_s > 0.0):
            raise ValueError(f"dither period_s must be > 0, got {self.period_s}")
        for pattern, kind, rms, (lo, hi) in self.bands():
            if rms <= 0.0:
                continue
            name = pattern if kind == "resonance" else f"{pattern} gain"
            if not (0.0 < lo <= hi):
                raise ValueError(f"dither {name} band must satisfy 0 < lo <= hi Hz")
            if band_lines(self.period_s, (lo, hi)).size == 0:
                raise ValueError(
                    f"dither {name} band [{lo:g}, {hi:g}] Hz holds no harmonic of "
                    f"1/{self.period_s:g} s: widen it or lengthen period_s"
                )


class Multisine:
    """The two multisines of a DitherConfig, evaluated for one cable (m, m/s)."""

    def __init__(self, config: DitherConfig, cable: str) -> None:
        config.validate()
        self.config = config
        self.sign = side_sign(cable)
        freqs, amps, phases, weights = [], [], [], []
        for pattern, _, rms, band in config.bands():
            if rms <= 0.0:
                continue
            w = 1.0 if pattern == "bending" else self.sign
            k = band_lines(config.period_s, band)
            n = k.size
            j = np.arange(1, n + 1)
            freqs.append(k / config.period_s)
            amps.append(np.full(n, rms * math.sqrt(2.0 / n)))
            phases.append(-math.pi * j * (j - 1) / n)
            weights.append(np.full(n, w))
        cat = (lambda xs: np.concatenate(xs)) if freqs else (lambda xs: np.zeros(0))
        self.freqs_hz = cat(freqs)
        self._w = 2.0 * math.pi * self.freqs_hz
        self._a = cat(amps) * cat(weights)
        self._phi = cat(phases)
        self._aw = self._a * self._w

    def value(self, t_s: float) -> float:
        """Dither displacement at time t_s (s since the multisine's origin), m."""
        if self._w.size == 0:
            return 0.0
        return float(np.dot(self._a, np.cos(self._w * t_s + self._phi)))

    def interval_mean(self, t_s: float, dt_s: float) -> float:
        """Mean of the dither over [t_s, t_s + dt_s] (m): the value a held ram should take."""
        if self._w.size == 0:
            return 0.0
        if dt_s <= 0.0:
            return self.value(t_s)
        arg0 = self._w * t_s + self._phi
        arg1 = arg0 + self._w * dt_s
        return float(np.dot(self._a, (np.sin(arg1) - np.sin(arg0)) / (self._w * dt_s)))

    def interval_means(self, t_s: np.ndarray, dt_s: float) -> np.ndarray:
        """`interval_mean` at every time of the array t_s (s), one interval dt_s > 0 (m); equal
        to it to rounding (on a regular grid of step dt_s each interval's end is the next
        one's start, so its sines are evaluated once)."""
        t = np.asarray(t_s, dtype=float)
        if self._w.size == 0:
            return np.zeros(t.shape)
        if t.size > 1 and np.all(np.abs(np.diff(t) - dt_s) <= 1e-9 * dt_s):
            # a regular grid of step dt_s: interval j ends where interval j + 1 begins
            sines = np.sin(np.multiply.outer(np.append(t, t[-1] + dt_s), self._w) + self._phi)
            diff = sines[1:] - sines[:-1]
        else:
            arg0 = np.multiply.outer(t, self._w) + self._phi
            diff = np.sin(arg0 + self._w * dt_s) - np.sin(arg0)
        means: np.ndarray = (diff / (self._w * dt_s)) @ self._a
        return means

    def velocity(self, t_s: float) -> float:
        """Time derivative of the dither at t_s, m/s."""
        if self._w.size == 0:
            return 0.0
        return float(-np.dot(self._aw, np.sin(self._w * t_s + self._phi)))

    def held_and_velocity(self, t_s: float, dt_s: float | None) -> tuple[float, float]:
        """(interval_mean(t_s, dt_s), velocity(t_s)), or (value(t_s), velocity(t_s)) when
        dt_s is None (or not positive, as interval_mean), in m and m/s: the same numbers as
        those calls, the sines at t_s evaluated once."""
        if self._w.size == 0:
            return 0.0, 0.0
        arg0 = self._w * t_s + self._phi
        sin0 = np.sin(arg0)
        rate = float(-np.dot(self._aw, sin0))
        if dt_s is None or dt_s <= 0.0:
            return float(np.dot(self._a, np.cos(arg0))), rate
        arg1 = arg0 + self._w * dt_s
        return float(np.dot(self._a, (np.sin(arg1) - sin0) / (self._w * dt_s))), rate


def fade(t_since_s: float, fade_s: float) -> float:
    """Raised-cosine fade-in factor in [0, 1] at t_since_s after the start (s)."""
    if fade_s <= 0.0 or t_since_s >= fade_s:
        return 1.0
    if t_since_s <= 0.0:
        return 0.0
    return 0.5 - 0.5 * math.cos(math.pi * t_since_s / fade_s)


def fades(t_since_s: np.ndarray, fade_s: float) -> np.ndarray:
    """`fade` at every time of the array t_since_s (s after the start)."""
    t = np.asarray(t_since_s, dtype=float)
    if fade_s <= 0.0:
        return np.ones(t.shape)
    x = np.clip(t / fade_s, 0.0, 1.0)
    g: np.ndarray = np.where(t >= fade_s, 1.0, 0.5 - 0.5 * np.cos(np.pi * x))
    return g


def default_bands(
    bending_hz: float, torsion_hz: float, half_width: float = 0.15
) -> tuple[tuple[float, float], tuple[float, float]]:
    """Bands of +-half_width (fraction) around the bending and torsion frequencies (Hz),
    shrunk towards each mode where they would overlap."""
    b = (bending_hz * (1 - half_width), bending_hz * (1 + half_width))
    t = (torsion_hz * (1 - half_width), torsion_hz * (1 + half_width))
    if b[1] >= t[0]:
        mid = math.sqrt(bending_hz * torsion_hz)
        b = (b[0], min(b[1], 0.99 * mid))
        t = (max(t[0], 1.01 * mid), t[1])
    return b, t


def gain_band(torsion_band_hz: tuple[float, float], torsion_hz: float) -> tuple[float, float]:
    """The gain band (Hz) of both patterns: from just above the torsion resonance band (1 %
    past its high edge, so that no line is shared with it) to an octave above the torsion
    frequency. The upper edge keeps the lines below the deck's higher modes (a real deck's
    imperfect ram patterns would excite them; the identification's mode-1 model leaves them
    out); on Bridge 2 the buffeting response at 2 f_t is still 10-200 times the typical
    displacement sensors' noise, so the lines are measured against the buffeting."""
    return (1.01 * torsion_band_hz[1], 2.0 * torsion_hz)

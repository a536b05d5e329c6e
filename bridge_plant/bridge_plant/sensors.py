"""Sensor noise model: what the plant's instruments add to the true, state-derived outputs.

Every sensor channel of the instrumented bridge reads

    measured = Q( true + bias + sigma n_k ),   sigma = density * sqrt(fs / 2),  n_k ~ N(0, 1)

per sample k at the sample rate fs (Hz): `density` is the one-sided white-noise spectral
density (unit/sqrt(Hz)) over the band 0..fs/2, `bias` a constant offset (unit) and Q rounds to
the nearest multiple of the quantization step `quantum` (unit; 0 = no quantization). Every
channel of every cable (and each side of the midspan) has its own independent noise sequence.
Units are SI, per channel kind (CHANNEL_UNITS):

  anchorage_displacement  m       anchorage vertical displacement (REP-103, up)
  anchorage_velocity      m/s     its velocity
  anchorage_acceleration  m/s^2   its acceleration (gravity removed, as the plant outputs it)
  stay_tension            N       stay tension; the load cell is zeroed at the dead-load state,
                                  so bias, noise and quantization act on the tension change dT
                                  (published T = T0 + measured dT: T0 is on the grid too)
  deck_displacement       m       midspan side displacements z_left, z_right (up)
  deck_velocity           m/s     their velocities

Not covered: the wind channels and the ram displacement (the plant's own state) are reported
as they are, and the slack flag is the model's validity flag |dT| >= T0 on the true tension.

Presets (SensorNoiseConfig): `off()` (all zero, the default: a run that is compared with the
theory) and `typical()` (the shipped storm scenarios). The typical values are datasheet classes
of structural-monitoring instruments, rounded to the conservative (noisier) side. They are NOT
a specific, calibrated instrument:

  anchorage_acceleration  density 50 ug/sqrt(Hz) = 4.90e-4 m/s^2/sqrt(Hz), bias 1e-3 m/s^2
        (~0.1 mg), quantum 4 g / 2^24 = 2.34e-6 m/s^2. MEMS structural accelerometers are
        20-50 ug/sqrt(Hz) class (the upper end taken); force-balance ones (e.g. Kinemetrics
        EpiSensor ES-T class) are 0.1-1 ug/sqrt(Hz), far quieter. Bias: the residual offset
        after zeroing at installation plus drift over a storm (0.1 mg class). Quantization: a
        24-bit-class digitizer over +-2 g full scale.
  anchorage_velocity, deck_velocity  density 1e-4 m/s/sqrt(Hz), bias 1e-4 m/s, quantum
        1e-6 m/s. Derived from the accelerometer class: a velocity channel (an integrated,
        high-passed accelerometer channel or a velocity transducer) with the accelerometer's
        signal-to-noise ratio at 1 Hz, the order of the decks' modes (0.5-1.4 Hz):
        4.90e-4 / (2 pi 1 Hz) = 7.8e-5, rounded up; the bias is a residual offset of the
        order of the accelerometer's referred the same way (1e-3 / (2 pi) = 1.6e-4 m/s);
        quantization 24-bit class.
  anchorage_displacement, deck_displacement  density 5e-5 m/sqrt(Hz) (0.05 mm/sqrt(Hz):
        0.35 mm rms per sample at 100 Hz), bias 1e-4 m (0.1 mm), quantum 1e-5 m (0.01 mm).
        LVDT and laser displacement transducers are 0.01-0.1 mm resolution class; the density
        is taken so that the per-sample noise at the plant's rates is at or above the coarse
        end of that class. (An absolute deck displacement by GNSS would be mm-class, noisier.)
  stay_tension  density 300 N/sqrt(Hz) (2.1 kN rms per sample at 100 Hz, 0.04 % of a 5 MN
        full scale), bias 5e3 N, quantum 100 N. Stay load cells are ~0.1 % of full scale
        accuracy class; 5 MN is a full scale of ~1.8 T0 for the presets' T0 = 2.77 MN. Bias:
        the 0.1 % FS (5 kN) zero/calibration error; quantization 16-bit class over the full
        scale (76 N, rounded up).

The noise stream is a numpy Generator seeded from the plant's seed through its own
SeedSequence entropy ([seed, NOISE_STREAM]), separate from the buffeting streams: turning the
noise on does not change the wind realization or the true response of a passive run. Draws are
taken in sample order (one row of all channels per sample), so per-sample stepping and block
runs draw the same numbers.

Plain module: no ROS import.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from bridge_graph.contract import G_MPS2

#: Channel kinds, in the order of the plant's output rows.
CHANNELS: tuple[str, ...] = (
    "anchorage_displacement",
    "anchorage_velocity",
    "anchorage_acceleration",
    "stay_tension",
    "deck_displacement",
    "deck_velocity",
)
#: SI unit of each channel kind (density is unit/sqrt(Hz), bias and quantum are unit).
CHANNEL_UNITS: dict[str, str] = {
    "anchorage_displacement": "m",
    "anchorage_velocity": "m/s",
    "anchorage_acceleration": "m/s^2",
    "stay_tension": "N",
    "deck_displacement": "m",
    "deck_velocity": "m/s",
}
#: The three parameters of a channel: (field, what it is, unit suffix after the channel unit).
FIELDS: tuple[tuple[str, str, str], ...] = (
    ("density", "white-noise one-sided spectral density", "/sqrt(Hz)"),
    ("bias", "constant bias", ""),
    ("quantum", "quantization step (0 = none)", ""),
)
#: Preset names of SensorNoiseConfig.preset.
PRESETS: tuple[str, ...] = ("off", "typical")
#: SeedSequence entropy word of the noise stream (the buffeting streams use 0x42F).
NOISE_STREAM = 0x5E5


class SensorNoiseError(ValueError):
    """A noise value or preset the model cannot use (one-line message naming it)."""


def check_value(name: str, field: str, value: float) -> float:
    """`value` as a float if it is valid for `field` (density, bias, quantum), else raise.

    All must be finite; density and quantum must be >= 0. `name` (e.g. a parameter name) is
    what the one-line SensorNoiseError message calls the value.
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SensorNoiseError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise SensorNoiseError(f"{name} must be finite, got {value!r}")
    if field != "bias" and v < 0.0:
        raise SensorNoiseError(f"{name} must be >= 0, got {value!r}")
    return v


@dataclass(frozen=True)
class ChannelNoise:
    """One channel kind: density (unit/sqrt(Hz)), bias (unit), quantum (unit, 0 = none)."""

    density: float = 0.0
    bias: float = 0.0
    quantum: float = 0.0

    @property
    def is_off(self) -> bool:
        """True when the channel reads the true value."""
        return self.density == 0.0 and self.bias == 0.0 and self.quantum == 0.0

    def sigma(self, rate_hz: float) -> float:
        """Per-sample noise standard deviation at sample rate rate_hz: density sqrt(fs/2)."""
        return self.density * math.sqrt(0.5 * rate_hz)


@dataclass(frozen=True)
class SensorNoiseConfig:
    """The noise of each channel kind (see the module docstring for units and presets).

    SensorNoiseConfig() is off. Invalid values raise SensorNoiseError naming
    '<channel>.<field>'.
    """

    anchorage_displacement: ChannelNoise = ChannelNoise()
    anchorage_velocity: ChannelNoise = ChannelNoise()
    anchorage_acceleration: ChannelNoise = ChannelNoise()
    stay_tension: ChannelNoise = ChannelNoise()
    deck_displacement: ChannelNoise = ChannelNoise()
    deck_velocity: ChannelNoise = ChannelNoise()

    def __post_init__(self) -> None:
        for ch in CHANNELS:
            c = self.channel(ch)
            for f, _, _ in FIELDS:
                check_value(f"{ch}.{f}", f, getattr(c, f))

    @classmethod
    def off(cls) -> SensorNoiseConfig:
        """No noise: every channel reads the true value (the default)."""
        return cls()

    @classmethod
    def typical(cls) -> SensorNoiseConfig:
        """Datasheet-class structural instruments, conservative side (module docstring)."""
        disp = ChannelNoise(density=5e-5, bias=1e-4, quantum=1e-5)
        vel = ChannelNoise(density=1e-4, bias=1e-4, quantum=1e-6)
        return cls(
            anchorage_displacement=disp,
            anchorage_velocity=vel,
            anchorage_acceleration=ChannelNoise(
                density=50e-6 * G_MPS2, bias=1e-3, quantum=4.0 * G_MPS2 / 2**24
            ),
            stay_tension=ChannelNoise(density=300.0, bias=5e3, quantum=100.0),
            deck_displacement=disp,
            deck_velocity=vel,
        )

    @classmethod
    def preset(cls, name: str) -> SensorNoiseConfig:
        """The preset `name` (off or typical); SensorNoiseError otherwise."""
        if name not in PRESETS:
            raise SensorNoiseError(
                f"sensor noise must be one of {', '.join(PRESETS)}, got {name!r}"
            )
        return cls.off() if name == "off" else cls.typical()

    def channel(self, name: str) -> ChannelNoise:
        """The ChannelNoise of channel kind `name` (one of CHANNELS)."""
        if name not in CHANNELS:
            raise SensorNoiseError(
                f"unknown sensor channel {name!r}: expected one of {', '.join(CHANNELS)}"
            )
        noise: ChannelNoise = getattr(self, name)
        return noise

    def with_values(self, values: Mapping[tuple[str, str], float]) -> SensorNoiseConfig:
        """A copy with {(channel, field): value} replaced (validated)."""
        per: dict[str, dict[str, float]] = {}
        for (ch, f), v in values.items():
            self.channel(ch)
            if f not in {name for name, _, _ in FIELDS}:
                raise SensorNoiseError(f"unknown sensor noise field {f!r} of {ch}")
            per.setdefault(ch, {})[f] = check_value(f"{ch}.{f}", f, v)
        return dataclasses.replace(
            self, **{ch: dataclasses.replace(self.channel(ch), **fv) for ch, fv in per.items()}
        )

    @property
    def is_off(self) -> bool:
        """True when every channel reads the true value."""
        return all(self.channel(ch).is_off for ch in CHANNELS)

    @property
    def label(self) -> str:
        """'off', 'typical', or 'custom' (any other values)."""
        if self.is_off:
            return "off"
        return "typical" if self == SensorNoiseConfig.typical() else "custom"


class SensorNoise:
    """The noise of one run: applies a SensorNoiseConfig to output vectors, sample by sample.

    rows maps each channel kind (all of CHANNELS) to its rows of the output vector (length
    n_rows). `measure(y)` returns the measured values of one sample (y of shape (n_rows,)) or
    of consecutive samples (shape (n, n_rows)); each call advances the noise stream by the
    samples it measured. The true y is not modified.
    """

    def __init__(
        self,
        config: SensorNoiseConfig,
        rate_hz: float,
        seed: int,
        rows: Mapping[str, slice],
        n_rows: int,
    ) -> None:
        if set(rows) != set(CHANNELS):
            raise ValueError(f"rows must map exactly the channels {CHANNELS}")
        self.config = config
        self.rate_hz = float(rate_hz)
        self.sigma = np.zeros(n_rows)
        self.bias = np.zeros(n_rows)
        quantum = np.zeros(n_rows)
        for ch, sl in rows.items():
            c = config.channel(ch)
            self.sigma[sl] = c.sigma(self.rate_hz)
            self.bias[sl] = c.bias
            quantum[sl] = c.quantum
        self._q_rows = np.flatnonzero(quantum > 0.0)
        self._q = quantum[self._q_rows]
        self._q_all = self._q_rows.size == n_rows  # no indexing then (3x cheaper per sample)
        self._rng = np.random.default_rng(np.random.SeedSequence([int(seed), NOISE_STREAM]))

    def measure(self, y: np.ndarray) -> np.ndarray:
        """Measured values Q(y + bias + sigma n) of the samples y (a new array)."""
        m = y + self.bias + self.sigma * self._rng.standard_normal(y.shape)
        if self._q_all:
            return np.round(m / self._q) * self._q
        if self._q_rows.size:
            q = self._q
            m[..., self._q_rows] = np.round(m[..., self._q_rows] / q) * q
        return m

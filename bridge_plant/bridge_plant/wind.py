"""The wind at deck height: the mean wind against time, and the thesis's buffeting spectra.

Mean wind: a `WindSchedule` gives the mean speed at deck height (m/s) against time (s),
linearly interpolated between its points (a constant, or read from a CSV or YAML file); it is
what the time-domain plant and the buffeting synthesis evaluate at every sample.

Buffeting (eqs 82-93): point spectra of the gusts, aerodynamic admittance, joint acceptance and
the generalized loads' spectra. CONVENTIONS (the time-domain synthesis must reproduce these
exactly):

- `u_mps` is always the MEAN wind at deck height Z* (the thesis's u-bar); the 10 m reference
  wind is u1 = u (Z1*/Z*)^p (eq 93 solved for u1).
- Functions named `*_plus` return ONE-SIDED spectra per rad/s, defined for w >= 0, whose
  integral over [0, inf) is the variance: int_0^inf S_u^+ dw = sigma_u^2 (m^2/s^2).
- `buffeting_psd` returns TWO-SIDED spectra per rad/s, even in w, defined on (-inf, inf), whose
  integral over (-inf, inf) is the variance of the generalized load:
      var(F) = int_-inf^inf S_FF dw = 2 int_0^inf S_FF dw.
  This is the thesis's convention (eqs 81, 88: S = S^+/2; eq 96: sigma^2 = int_0^inf 2 S dw).
  A synthesis with one-sided amplitudes sqrt(2 S^+(w_k) dw) = sqrt(4 S(w_k) dw) per
  frequency line reproduces it.
- Generalized loads are those of mode 1: F(t) = int_0^l F_b(x,t) sin(pi x/l) dx (N) and
  M(t) = int_0^l M_b(x,t) sin(pi x/l) dx (N m), eq 24; S_FM = 0 (eq 80).

Reading of the garbled eq 92 (a reconstruction; bridge_plant/README.md, "Buffeting wind"):
with u1 the 10 m wind,

    beta = K2 p K^(-1/2) (u1 / Z1*) (Z*/Z1*)^(4p - 1)            (Hz)
    S_u^+(w) = 6 K1 K u1^2 / (2 pi beta (1 + (w / (2 pi beta))^2)^(5/6))   (m^2/s^2 per rad/s)
    S_w^+(w) = 6 K u1 Z* / (2 pi (1 + 2 w Z* / (pi u1))^2)                 (m^2/s^2 per rad/s)

i.e. a von Karman longitudinal spectrum (K1 = 0.4751 ~ 4/sqrt(70.8)) with variance 6 K u1^2
and Panofsky's vertical spectrum with variance 1.5 K u1^2.

Plain module: no ROS import.
"""

from __future__ import annotations

import bisect
import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import yaml

if TYPE_CHECKING:  # pragma: no cover
    from bridge_plant.bridge import Bridge

# ------------------------------------------------------------------------------------------
# Mean wind
# ------------------------------------------------------------------------------------------


class WindScheduleError(ValueError):
    """A wind schedule is malformed (one-line message for the CLI)."""


@dataclass(frozen=True)
class WindSchedule:
    """Mean wind speed at deck height (m/s) against time (s), linearly interpolated.

    Before the first and after the last point the end values hold. A single point is a
    constant wind.
    """

    times_s: tuple[float, ...]
    speeds_mps: tuple[float, ...]
    if TYPE_CHECKING:
        # Set by __post_init__ (declared for the type checker only: not a dataclass field).
        _constant: bool = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        t, u = self.times_s, self.speeds_mps
        if len(t) == 0 or len(t) != len(u):
            raise WindScheduleError("wind schedule: need equal, non-empty time and speed lists")
        if not all(math.isfinite(x) for x in (*t, *u)):
            raise WindScheduleError("wind schedule: times and speeds must be finite numbers")
        if any(b <= a for a, b in zip(t, t[1:], strict=False)):
            raise WindScheduleError("wind schedule: times must be strictly increasing")
        if any(x < 0.0 for x in u):
            raise WindScheduleError("wind schedule: speeds must be >= 0 m/s")
        object.__setattr__(self, "_constant", len(set(u)) == 1)

    @classmethod
    def constant(cls, speed_mps: float) -> WindSchedule:
        """A constant mean wind (m/s)."""
        return cls((0.0,), (float(speed_mps),))

    @property
    def is_constant(self) -> bool:
        """True when the speed never changes."""
        return self._constant

    def __call__(self, t_s: float) -> float:
        """Mean wind speed (m/s) at time t_s (s)."""
        t, u = self.times_s, self.speeds_mps
        if self._constant or t_s <= t[0]:
            return u[0]
        if t_s >= t[-1]:
            return u[-1]
        i = bisect.bisect_right(t, t_s) - 1
        w = (t_s - t[i]) / (t[i + 1] - t[i])
        return u[i] + w * (u[i + 1] - u[i])

    @classmethod
    def from_file(cls, path: str | Path) -> WindSchedule:
        """Read a schedule: CSV (columns time_s, speed_mps; header optional) or YAML.

        YAML forms: a list of {time_s, speed_mps} mappings, a list of [time, speed] pairs, or
        a mapping {time_s: [...], speed_mps: [...]}. Raises WindScheduleError.
        """
        p = Path(path)
        if not p.is_file():
            raise WindScheduleError(f"wind schedule {str(p)!r}: no such file")
        text = p.read_text(encoding="utf-8")
        pairs: list[tuple[float, float]] = []
        try:
            if p.suffix.lower() in (".yaml", ".yml"):
                data = yaml.safe_load(text)
                if isinstance(data, dict) and "time_s" in data and "speed_mps" in data:
                    pairs = list(zip(data["time_s"], data["speed_mps"], strict=True))
                elif isinstance(data, list):
                    for row in data:
                        if isinstance(row, dict):
                            pairs.append((row["time_s"], row["speed_mps"]))
                        else:
                            a, b = row
                            pairs.append((a, b))
                else:
                    raise WindScheduleError(
                        f"wind schedule {str(p)!r}: expected a list of {{time_s, speed_mps}} "
                        "or a mapping {time_s: [...], speed_mps: [...]}"
                    )
            else:
                for n, row in enumerate(csv.reader(text.splitlines()), start=1):
                    cells = [c.strip() for c in row if c.strip()]
                    if not cells or cells[0].startswith("#"):
                        continue
                    if len(cells) < 2:
                        raise WindScheduleError(
                            f"wind schedule {str(p)!r} line {n}: need 'time_s, speed_mps'"
                        )
                    try:
                        pairs.append((float(cells[0]), float(cells[1])))
                    except ValueError:
                        if pairs or n > 1:
                            raise WindScheduleError(
                                f"wind schedule {str(p)!r} line {n}: not numbers: {row!r}"
                            ) from None
                        # first line: header
            vals = [(float(a), float(b)) for a, b in pairs]
        except WindScheduleError:
            raise
        except (KeyError, TypeError, ValueError, yaml.YAMLError) as exc:
            raise WindScheduleError(
                f"wind schedule {str(p)!r}: cannot read ({type(exc).__name__}: {exc})"
            ) from None
        if not vals:
            raise WindScheduleError(f"wind schedule {str(p)!r}: no (time_s, speed_mps) rows")
        return cls(tuple(a for a, _ in vals), tuple(b for _, b in vals))


def as_schedule(wind: WindSchedule | float) -> WindSchedule:
    """A WindSchedule from a schedule or a constant speed (m/s)."""
    if isinstance(wind, WindSchedule):
        return wind
    return WindSchedule.constant(float(wind))


# ------------------------------------------------------------------------------------------
# Buffeting spectra (eqs 82-93)
# ------------------------------------------------------------------------------------------


def reference_wind_mps(bridge: Bridge, u_mps: float) -> float:
    """u1 = u (Z1*/Z*)^p (eq 93): the mean wind at Z1* = 10 m for deck-height wind u (m/s)."""
    return u_mps * bridge.reference_wind_factor


def karman_beta_hz(bridge: Bridge, u_mps: float) -> float:
    """beta of eq 92 (Hz): K2 p K^(-1/2) (u1/Z1*) (Z*/Z1*)^(4p-1)."""
    u1 = reference_wind_mps(bridge, u_mps)
    p = bridge.power_law_p
    z1 = bridge.reference_height_z1_m
    beta_hz: float = (
        bridge.karman_k2
        * p
        * bridge.surface_drag_k ** (-0.5)
        * (u1 / z1)
        * (bridge.deck_height_m / z1) ** (4.0 * p - 1.0)
    )
    return beta_hz


def su_plus(bridge: Bridge, u_mps: float, omega_radps: np.ndarray | float) -> np.ndarray:
    """One-sided longitudinal gust spectrum S_u^+(w) of eq 92, m^2/s^2 per rad/s (w >= 0).

    Vectorized over omega; uses |omega| so that it can be evaluated on a symmetric grid.
    """
    w = np.abs(np.asarray(omega_radps, dtype=float))
    u1 = reference_wind_mps(bridge, u_mps)
    if u1 == 0.0:
        return np.zeros_like(w)
    wb = 2.0 * math.pi * karman_beta_hz(bridge, u_mps)
    result: np.ndarray = (
        6.0
        * bridge.karman_k1
        * bridge.surface_drag_k
        * u1**2
        / (wb * (1.0 + (w / wb) ** 2) ** (5.0 / 6.0))
    )
    return result


def sw_plus(bridge: Bridge, u_mps: float, omega_radps: np.ndarray | float) -> np.ndarray:
    """One-sided vertical gust spectrum S_w^+(w) of eq 92, m^2/s^2 per rad/s (w >= 0)."""
    w = np.abs(np.asarray(omega_radps, dtype=float))
    u1 = reference_wind_mps(bridge, u_mps)
    if u1 == 0.0:
        return np.zeros_like(w)
    z = bridge.deck_height_m
    result: np.ndarray = (
        6.0
        * bridge.surface_drag_k
        * u1
        * z
        / (2.0 * math.pi * (1.0 + 2.0 * w * z / (math.pi * u1)) ** 2)
    )
    return result


def _decay_lambda(bridge: Bridge, u_mps: float, w: np.ndarray) -> np.ndarray:
    """lambda = K1 w / (2 pi u) of eq 87, 1/m (K1 = coherence constant 7)."""
    return bridge.coherence_k1 * w / (2.0 * math.pi * u_mps)


def admittance_sq(bridge: Bridge, u_mps: float, omega_radps: np.ndarray | float) -> np.ndarray:
    """|gamma(w)|^2 = 2 (x - 1 + e^-x) / x^2 with x = lambda B (eq 91), dimensionless."""
    w = np.abs(np.asarray(omega_radps, dtype=float))
    x = _decay_lambda(bridge, u_mps, w) * bridge.width_m
    out = np.empty_like(x)
    small = x < 1e-4
    xs = x[small]
    out[small] = 1.0 - xs / 3.0 + xs**2 / 12.0  # series: no cancellation near x = 0
    xl = x[~small]
    out[~small] = 2.0 * (xl + np.expm1(-xl)) / xl**2
    return out


def joint_acceptance_sq(
    bridge: Bridge, u_mps: float, omega_radps: np.ndarray | float
) -> np.ndarray:
    """|J(w)|^2 of eq 86, m^2: the double integral of sin sin exp(-lambda |x1-x2|) over the span.

    |J|^2 = [lambda l + 2 k^2 (1 + e^(-lambda l)) / (lambda^2 + k^2)] / (lambda^2 + k^2),
    k = pi/l. At w = 0 it equals (2 l / pi)^2 (full coherence).
    """
    w = np.abs(np.asarray(omega_radps, dtype=float))
    lam = _decay_lambda(bridge, u_mps, w)
    l_span = bridge.span_m
    k2 = (math.pi / l_span) ** 2
    den = lam**2 + k2
    return (lam * l_span + 2.0 * k2 / den * (1.0 + np.exp(-lam * l_span))) / den


def point_load_psd_plus(
    bridge: Bridge, u_mps: float, omega_radps: np.ndarray | float
) -> tuple[np.ndarray, np.ndarray]:
    """One-sided point spectra (S_F^+, S_M^+) of the buffeting lift and moment, eqs 89-90.

    Units: (N/m)^2 per rad/s and (N m/m)^2 per rad/s. With Lbar = rho u^2 B (L0 + CL' psi),
    dL/dpsi = rho u^2 B CL', Mbar = rho u^2 B^2 (M0 + CM' psi), dM/dpsi = rho u^2 B^2 CM':
    S_F^+ = |gamma|^2 (4 Lbar^2 S_u^+ + (dL/dpsi)^2 S_w^+) / u^2, and likewise for M.
    """
    w = np.asarray(omega_radps, dtype=float)
    if u_mps <= 0.0:
        z = np.zeros_like(w)
        return z, z.copy()
    rho = bridge.air_density_kgpm3
    B = bridge.width_m
    q = rho * u_mps**2  # 1/2 rho u^2 times the 2 of the reference width 2B
    psi = bridge.angle_of_attack_psi_rad
    lbar = q * B * (bridge.static_lift_l0 + bridge.lift_slope_dcl_dpsi * psi)
    dl = q * B * bridge.lift_slope_dcl_dpsi
    mbar = q * B**2 * (bridge.static_moment_m0 + bridge.moment_slope_dcm_dpsi * psi)
    dm = q * B**2 * bridge.moment_slope_dcm_dpsi
    g2 = admittance_sq(bridge, u_mps, w)
    su = su_plus(bridge, u_mps, w)
    sw = sw_plus(bridge, u_mps, w)
    sf = g2 * (4.0 * lbar**2 * su + dl**2 * sw) / u_mps**2
    sm = g2 * (4.0 * mbar**2 * su + dm**2 * sw) / u_mps**2
    return sf, sm


def buffeting_psd(
    bridge: Bridge, u_mps: float, omega_radps: np.ndarray | float
) -> tuple[np.ndarray, np.ndarray]:
    """Two-sided PSDs (S_FF, S_MM) of the mode-1 generalized buffeting force and moment.

    S_FF(w) = (1/2) S_F^+(|w|) |J(w)|^2 in N^2 s (N^2 per rad/s), S_MM likewise in N^2 m^2 s,
    eqs 85-88; even in w, defined on (-inf, inf); var(F) = int_-inf^inf S_FF dw. S_FM = 0.
    Vectorized over omega (rad/s). u_mps: mean wind at deck height (m/s); u = 0 gives zeros.
    """
    w = np.asarray(omega_radps, dtype=float)
    if u_mps <= 0.0:
        z = np.zeros_like(w)
        return z, z.copy()
    sf, sm = point_load_psd_plus(bridge, u_mps, w)
    j2 = joint_acceptance_sq(bridge, u_mps, w)
    return 0.5 * sf * j2, 0.5 * sm * j2

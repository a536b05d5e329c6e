"""Self-excited aerodynamics of the deck: flutter-derivative tables and eq-35 coefficients.

Normalization (thesis eqs 3-5, Scanlan's form with the thesis's reference width 2B):

    F_se = 1/2 rho u^2 (2B) [K H1* wdot/u + K H2* B thetadot/u + K^2 H3* theta]   (N/m)
    M_se = 1/2 rho u^2 (2B^2) [K A1* wdot/u + K A2* B thetadot/u + K^2 A3* theta] (N m/m)

with the reduced frequency K = B w*/u and the reduced velocity Ur = 2 pi u / (B w*) = 2 pi / K
(eq 56). H1*..A4* are dimensionless. H4* and A4* (the displacement terms of later
literature) are carried in the tables for completeness; the thesis does not use them and
aero_coefficients ignores them.

The thesis's measured data (its figure 6) cover Ur <= 10 only. Outside a table's range,
FlutterDerivatives.at continues the end segment linearly and returns within_data=False, so
that a caller can report "beyond the data" instead of extrapolating silently.

Plain module: no ROS import.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from bridge_plant.bridge import Bridge

#: Names of the derivative columns, in table order.
DERIVATIVE_NAMES: tuple[str, ...] = ("H1", "H2", "H3", "H4", "A1", "A2", "A3", "A4")


def reduced_velocity(u_mps: float, width_m: float, omega_star_radps: float) -> float:
    """Ur = 2 pi u / (B w*) (eq 56), dimensionless; u in m/s, B in m, w* in rad/s."""
    return 2.0 * math.pi * u_mps / (width_m * omega_star_radps)


@dataclass(frozen=True)
class DerivativeValues:
    """Flutter derivatives at one reduced velocity (all dimensionless, eqs 3-4)."""

    reduced_velocity: float
    H1: float
    H2: float
    H3: float
    H4: float
    A1: float
    A2: float
    A3: float
    A4: float
    #: False when reduced_velocity lies outside the table (value linearly extrapolated).
    within_data: bool


@dataclass(frozen=True)
class FlutterDerivatives:
    """A table Ur -> (H1*..H4*, A1*..A4*) with piecewise-linear interpolation.

    ur: strictly increasing reduced velocities (dimensionless); values: shape (len(ur), 8)
    in DERIVATIVE_NAMES order. source: where the numbers come from.
    """

    ur: tuple[float, ...]
    values: tuple[tuple[float, ...], ...]
    source: str = ""
    if TYPE_CHECKING:
        # The cached arrays that __post_init__ sets (declared for the type checker only: at run
        # time they are plain attributes, not dataclass fields).
        _ur: np.ndarray = field(init=False, repr=False, compare=False)
        _vals: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        ur = np.asarray(self.ur, dtype=float)
        vals = np.asarray(self.values, dtype=float)
        if ur.ndim != 1 or ur.size < 2:
            raise ValueError("flutter derivative table needs at least two reduced velocities")
        if not np.all(np.diff(ur) > 0):
            raise ValueError("flutter derivative table: 'ur' must be strictly increasing")
        if vals.shape != (ur.size, len(DERIVATIVE_NAMES)):
            raise ValueError(
                f"flutter derivative table: expected {ur.size} rows of "
                f"{len(DERIVATIVE_NAMES)} values ({', '.join(DERIVATIVE_NAMES)}), "
                f"got shape {vals.shape}"
            )
        if not np.all(np.isfinite(vals)) or not np.all(np.isfinite(ur)):
            raise ValueError("flutter derivative table: all entries must be finite numbers")
        # Cached arrays (frozen dataclass: use object.__setattr__).
        object.__setattr__(self, "_ur", ur)
        object.__setattr__(self, "_vals", vals)

    @property
    def ur_min(self) -> float:
        """Smallest tabulated reduced velocity."""
        return float(self._ur[0])

    @property
    def ur_max(self) -> float:
        """Largest tabulated reduced velocity (10 for the thesis's data)."""
        return float(self._ur[-1])

    def column(self, name: str) -> np.ndarray:
        """The tabulated column `name` (one of DERIVATIVE_NAMES), as an array."""
        return self._vals[:, DERIVATIVE_NAMES.index(name)].copy()

    def _interp(self, ur: float) -> np.ndarray:
        x = self._ur
        v = self._vals
        if ur <= x[0]:
            i = 0
        elif ur >= x[-1]:
            i = x.size - 2
        else:
            i = int(np.searchsorted(x, ur)) - 1
        t = (ur - x[i]) / (x[i + 1] - x[i])
        result: np.ndarray = v[i] + t * (v[i + 1] - v[i])
        return result

    def interpolate(self, reduced_velocity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vectorized `at`: (values of shape (N, 8) in DERIVATIVE_NAMES order, within (N,))."""
        ur = np.atleast_1d(np.asarray(reduced_velocity, dtype=float))
        x = self._ur
        v = self._vals
        i = np.clip(np.searchsorted(x, ur) - 1, 0, x.size - 2)
        t = (ur - x[i]) / (x[i + 1] - x[i])
        vals = v[i] + t[:, None] * (v[i + 1] - v[i])
        within = (ur >= x[0]) & (ur <= x[-1])
        return vals, within

    def at(self, reduced_velocity: float) -> DerivativeValues:
        """Interpolate all derivatives at Ur; outside the table, linear continuation flagged."""
        ur = float(reduced_velocity)
        if not math.isfinite(ur):
            raise ValueError(f"reduced velocity must be finite, got {reduced_velocity}")
        vals = self._interp(ur)
        within = bool(self._ur[0] <= ur <= self._ur[-1])
        H1, H2, H3, H4, A1, A2, A3, A4 = (float(v) for v in vals)
        return DerivativeValues(ur, H1, H2, H3, H4, A1, A2, A3, A4, within_data=within)

    @classmethod
    def from_mapping(
        cls, data: dict[str, Any], where: str = "flutter derivatives"
    ) -> FlutterDerivatives:
        """Build from {'ur': [...], 'H1': [...], ...}; missing columns are zero.

        Raises ValueError naming the offending key. Columns must have len(ur) numbers.
        """
        if not isinstance(data, dict) or "ur" not in data:
            raise ValueError(f"{where}: expected a mapping with key 'ur' (list of numbers)")
        ur = _number_list(data["ur"], f"{where}.ur")
        cols = []
        for name in DERIVATIVE_NAMES:
            if name in data:
                col = _number_list(data[name], f"{where}.{name}")
                if len(col) != len(ur):
                    raise ValueError(
                        f"{where}.{name}: expected {len(ur)} numbers (one per 'ur'), got {len(col)}"
                    )
            else:
                col = [0.0] * len(ur)
            cols.append(col)
        unknown = set(data) - set(DERIVATIVE_NAMES) - {"ur", "source", "units", "notes"}
        if unknown:
            raise ValueError(
                f"{where}: unknown key(s) {sorted(unknown)}; expected ur and "
                f"{', '.join(DERIVATIVE_NAMES)}"
            )
        rows = tuple(tuple(c[i] for c in cols) for i in range(len(ur)))
        return cls(tuple(ur), rows, str(data.get("source", "")))


def _number_list(obj: object, key: str) -> list[float]:
    if not isinstance(obj, list) or not obj:
        raise ValueError(f"{key}: expected a non-empty list of numbers")
    out = []
    for i, v in enumerate(obj):
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ValueError(f"{key}[{i}]: expected a number, got {type(v).__name__} {v!r}")
        out.append(float(v))
    return out


@dataclass(frozen=True)
class AeroCoefficients:
    """Eq-35 self-excited coefficients of the mode equations 32-33.

    H1, A2 in 1/s (damping terms), H3, A3 in 1/s^2 (stiffness terms), H2 in m/s (bending
    acceleration per unit torsional velocity) and A1 in 1/(m s) (torsional acceleration per
    unit bending velocity). With g in m and f in rad they enter eqs 32-33 as
    g'' + (2 Jg wg - H1) g' + wg^2 g - H2 f' - H3 f = F/M and
    f'' + (2 Jf wf - A2) f' + (wf^2 - A3) f - A1 g' = M/I.
    """

    H1: float
    H2: float
    H3: float
    A1: float
    A2: float
    A3: float
    reduced_velocity: float
    omega_star_radps: float
    within_data: bool


def aero_coefficients(bridge: Bridge, u_mps: float, omega_star_radps: float) -> AeroCoefficients:
    """Eq 35 at mean wind u (m/s, deck height) and oscillation frequency w* (rad/s).

    H1 = rho B^2 w* H1*/m, H2 = rho B^3 w* H2*/m, H3 = rho B^3 w*^2 H3*/m,
    A1 = rho B^3 w* A1*/I_s, A2 = rho B^4 w* A2*/I_s, A3 = rho B^4 w*^2 A3*/I_s,
    with the derivatives read at Ur = 2 pi u/(B w*). The formula is applied as printed at
    every u >= 0: a table whose A2* is non-zero at Ur = 0 (as the reconstruction's is) gives
    a small aerodynamic damping even in still air.
    """
    if omega_star_radps <= 0.0:
        raise ValueError(f"omega_star must be positive (rad/s), got {omega_star_radps}")
    if u_mps < 0.0:
        raise ValueError(f"wind speed must be >= 0 m/s, got {u_mps}")
    B = bridge.width_m
    rho = bridge.air_density_kgpm3
    m = bridge.mass_per_length_kgpm
    Is = bridge.inertia_per_length_kgm
    w = omega_star_radps
    ur = reduced_velocity(u_mps, B, w)
    d = bridge.flutter_derivatives.at(ur)
    return AeroCoefficients(
        H1=rho * B**2 * w * d.H1 / m,
        H2=rho * B**3 * w * d.H2 / m,
        H3=rho * B**3 * w**2 * d.H3 / m,
        A1=rho * B**3 * w * d.A1 / Is,
        A2=rho * B**4 * w * d.A2 / Is,
        A3=rho * B**4 * w**2 * d.A3 / Is,
        reduced_velocity=ur,
        omega_star_radps=w,
        within_data=d.within_data,
    )


def aero_coefficient_arrays(
    bridge: Bridge, u_mps: np.ndarray, omega_star_radps: float | np.ndarray
) -> dict[str, np.ndarray]:
    """Vectorized eq 35 over wind speeds u (m/s): arrays H1, H2, H3, A1, A2, A3, ur, within.

    omega_star_radps (rad/s) is a scalar or an array broadcast against u (one w* per row, as
    the batched flutter iteration needs); the result is 1-D, one entry per broadcast row.
    """
    w = np.asarray(omega_star_radps, dtype=float)
    if np.any(w <= 0.0):
        raise ValueError(f"omega_star must be positive (rad/s), got {omega_star_radps}")
    u, w = np.broadcast_arrays(np.atleast_1d(np.asarray(u_mps, dtype=float)), w)
    u, w = u.ravel(), w.ravel()
    B = bridge.width_m
    rho = bridge.air_density_kgpm3
    m = bridge.mass_per_length_kgpm
    Is = bridge.inertia_per_length_kgm
    ur = 2.0 * math.pi * u / (B * w)
    vals, within = bridge.flutter_derivatives.interpolate(ur)
    col = {n: vals[:, i] for i, n in enumerate(DERIVATIVE_NAMES)}
    return {
        "H1": rho * B**2 * w * col["H1"] / m,
        "H2": rho * B**3 * w * col["H2"] / m,
        "H3": rho * B**3 * w**2 * col["H3"] / m,
        "A1": rho * B**3 * w * col["A1"] / Is,
        "A2": rho * B**4 * w * col["A2"] / Is,
        "A3": rho * B**4 * w**2 * col["A3"] / Is,
        "ur": ur,
        "within": within,
    }

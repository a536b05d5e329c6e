"""Bridge data of the thesis (chapter VII) as a validated, immutable record, and preset loading.

Scope: MODE 1 ONLY. The thesis analyses the first bending/torsion pair (n = 1, modes
X = Y = sin(pi x / l)); mode 2 has the same equations but the thesis gives no frequencies for
it, and mode 3 is uncontrolled (its nodes are at the anchorages). So a Bridge carries mode-1
frequencies and damping; quantities such as `gamma_g` are the mode-1 values (sin^2(pi/3)).

All fields are SI. Frequencies are the with-stays natural frequencies w_g, w_f of eq 27 (the
thesis's chapter-VII numbers). The bare-deck frequencies follow from eq 27 by removing the
stay stiffness; with the reconstructed stay geometry they come out imaginary (the stays'
eq-27 contribution exceeds w^2, see `omega_g_bare_sq_radps2`), which is a finding about the
reconstruction, not an error of this module: nothing here uses them.

Presets are YAML files (`presets/<name>.yaml` inside the package, or any path). Each value is
a mapping {value, unit, source}: the unit must be the one this module expects, and the
source is the thesis equation/page or `reconstructed: <reason>` (bridge_plant/README.md,
"The thesis's values and their reconstruction").

Plain module: no ROS import.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from bridge_plant.aero import FlutterDerivatives


class PresetError(ValueError):
    """A bridge preset is missing a key, has a wrong type/unit or a non-physical value."""


@dataclass(frozen=True)
class Bridge:
    """Mode-1 data of a two-cable-stayed bridge (SI units; see module docstring)."""

    name: str
    mass_per_length_kgpm: float  # m, kg/m
    inertia_per_length_kgm: float  # I_s, kg m^2/m
    span_m: float  # l, m
    width_m: float  # B, m
    stay_modulus_pa: float  # E0, Pa
    stay_area_m2: float  # A0, m^2
    stay_length_m: float  # l0, m
    stay_angle_rad: float  # phi, rad
    omega_g_radps: float  # w_g with stays (eq 27), rad/s
    omega_f_radps: float  # w_f with stays (eq 27), rad/s
    zeta_g: float  # J_g, -
    zeta_f: float  # J_f, -
    air_density_kgpm3: float  # rho, kg/m^3
    deck_height_m: float  # Z*, m
    dead_load_tension_n: float  # T0 per stay, N
    # Buffeting data (eqs 84-93, chapter VII).
    surface_drag_k: float  # K, -
    power_law_p: float  # p, -
    static_lift_l0: float  # L0, -
    static_moment_m0: float  # M0, -
    lift_slope_dcl_dpsi: float  # dC_L/dpsi, 1/rad
    moment_slope_dcm_dpsi: float  # dC_M/dpsi, 1/rad
    angle_of_attack_psi_rad: float  # psi, rad
    coherence_k1: float  # K1 of eq 84 (7), -
    reference_height_z1_m: float  # Z1* (10 m)
    karman_k1: float  # K1 of eq 92 (0.4751), -
    karman_k2: float  # K2 of eq 92 (1.169e-2), -
    flutter_derivatives: FlutterDerivatives = field(repr=False)
    #: Per-key source text from the preset (thesis eq/page or 'reconstructed: ...').
    sources: dict[str, str] = field(default_factory=dict, repr=False, compare=False)

    # ---- derived quantities -------------------------------------------------------------
    @property
    def anchorage_x_m(self) -> float:
        """a = l/3 (eq 31), m."""
        return self.span_m / 3.0

    @property
    def generalized_mass_kg(self) -> float:
        """M = m l / 2 (eq 34), kg."""
        return self.mass_per_length_kgpm * self.span_m / 2.0

    @property
    def generalized_inertia_kgm2(self) -> float:
        """I = I_s l / 2 (eq 34), kg m^2."""
        return self.inertia_per_length_kgm * self.span_m / 2.0

    @property
    def stay_stiffness_npm(self) -> float:
        """Axial stiffness of one stay E0 A0 / l0, N/m."""
        return self.stay_modulus_pa * self.stay_area_m2 / self.stay_length_m

    @property
    def gamma_g(self) -> float:
        """Gamma_g = (4/M)(E0 A0/l0) sin(phi) sin^2(pi/3) (eq 41), 1/s^2 per m of ram."""
        return (
            4.0
            / self.generalized_mass_kg
            * self.stay_stiffness_npm
            * math.sin(self.stay_angle_rad)
            * math.sin(math.pi / 3.0) ** 2
        )

    @property
    def gamma_f(self) -> float:
        """Gamma_f = (B^2/I)(E0 A0/l0) sin(phi) sin^2(pi/3) (eq 41), 1/s^2 per rad of q."""
        return (
            self.width_m**2
            / self.generalized_inertia_kgm2
            * self.stay_stiffness_npm
            * math.sin(self.stay_angle_rad)
            * math.sin(math.pi / 3.0) ** 2
        )

    @property
    def stay_contribution_g_radps2(self) -> float:
        """(2 E0A0/(M l0)) sin^2 phi [X^2(a) + X^2(l-a)] of eq 27 for mode 1, rad^2/s^2."""
        x2 = 2.0 * math.sin(math.pi / 3.0) ** 2
        return (
            2.0
            * self.stay_stiffness_npm
            / self.generalized_mass_kg
            * (math.sin(self.stay_angle_rad) ** 2 * x2)
        )

    @property
    def stay_contribution_f_radps2(self) -> float:
        """(B^2 E0A0/(2 I l0)) sin^2 phi [Y^2(a) + Y^2(l-a)] of eq 27 for mode 1, rad^2/s^2."""
        y2 = 2.0 * math.sin(math.pi / 3.0) ** 2
        return (
            self.width_m**2
            * self.stay_stiffness_npm
            / (2.0 * self.generalized_inertia_kgm2)
            * (math.sin(self.stay_angle_rad) ** 2 * y2)
        )

    @property
    def omega_g_bare_sq_radps2(self) -> float:
        """Bare-deck w_g^2 = w_g^2 - stay term (eq 27), rad^2/s^2; negative = inconsistent data."""
        return self.omega_g_radps**2 - self.stay_contribution_g_radps2

    @property
    def omega_f_bare_sq_radps2(self) -> float:
        """Bare-deck w_f^2 = w_f^2 - stay term (eq 27), rad^2/s^2; negative = inconsistent data."""
        return self.omega_f_radps**2 - self.stay_contribution_f_radps2

    @property
    def omega_g_bare_radps(self) -> float:
        """Bare-deck bending frequency from eq 27, rad/s; NaN when eq 27 gives w^2 < 0."""
        v = self.omega_g_bare_sq_radps2
        return math.sqrt(v) if v >= 0.0 else math.nan

    @property
    def omega_f_bare_radps(self) -> float:
        """Bare-deck torsional frequency from eq 27, rad/s; NaN when eq 27 gives w^2 < 0."""
        v = self.omega_f_bare_sq_radps2
        return math.sqrt(v) if v >= 0.0 else math.nan

    @property
    def reference_wind_factor(self) -> float:
        """u1/u = (Z1*/Z*)^p (eq 93): deck-height mean wind u to the 10 m reference u1."""
        factor: float = (self.reference_height_z1_m / self.deck_height_m) ** self.power_law_p
        return factor

    def torsional_flutter_a2_star(self) -> float:
        """A2* at which 2 J_f w_f = A2 with w* = w_f (eq 133): 2 J_f I_s / (rho B^4)."""
        return (
            2.0
            * self.zeta_f
            * self.inertia_per_length_kgm
            / (self.air_density_kgpm3 * self.width_m**4)
        )


# ---- preset schema --------------------------------------------------------------------------
# key -> (unit string the preset must state, conversion to SI, check, description of check)
_POS = ("> 0", lambda v: v > 0.0)
_NONNEG = (">= 0", lambda v: v >= 0.0)
_DAMP = ("in [0, 1)", lambda v: 0.0 <= v < 1.0)
_ANGLE = ("in (0, 90) deg", lambda v: 0.0 < v < 90.0)
_ANY = ("finite", lambda v: True)
_AOA = ("in (-90, 90) deg", lambda v: -90.0 < v < 90.0)

_SCHEMA: dict[str, tuple[str, str, float, tuple[Any, ...]]] = {
    # preset key: (Bridge field, unit, factor to SI, check)
    "mass_per_length_kgpm": ("mass_per_length_kgpm", "kg/m", 1.0, _POS),
    "inertia_per_length_kgm": ("inertia_per_length_kgm", "kg m^2/m", 1.0, _POS),
    "span_m": ("span_m", "m", 1.0, _POS),
    "width_m": ("width_m", "m", 1.0, _POS),
    "stay_modulus_pa": ("stay_modulus_pa", "Pa", 1.0, _POS),
    "stay_area_m2": ("stay_area_m2", "m^2", 1.0, _POS),
    "stay_length_m": ("stay_length_m", "m", 1.0, _POS),
    "stay_angle_deg": ("stay_angle_rad", "deg", math.pi / 180.0, _ANGLE),
    "omega_g_radps": ("omega_g_radps", "rad/s", 1.0, _POS),
    "omega_f_radps": ("omega_f_radps", "rad/s", 1.0, _POS),
    "zeta_g": ("zeta_g", "1", 1.0, _DAMP),
    "zeta_f": ("zeta_f", "1", 1.0, _DAMP),
    "air_density_kgpm3": ("air_density_kgpm3", "kg/m^3", 1.0, _POS),
    "deck_height_m": ("deck_height_m", "m", 1.0, _POS),
    "dead_load_tension_n": ("dead_load_tension_n", "N", 1.0, _POS),
    "surface_drag_k": ("surface_drag_k", "1", 1.0, _POS),
    "power_law_p": ("power_law_p", "1", 1.0, _POS),
    "static_lift_l0": ("static_lift_l0", "1", 1.0, _ANY),
    "static_moment_m0": ("static_moment_m0", "1", 1.0, _ANY),
    "lift_slope_dcl_dpsi": ("lift_slope_dcl_dpsi", "1/rad", 1.0, _ANY),
    "moment_slope_dcm_dpsi": ("moment_slope_dcm_dpsi", "1/rad", 1.0, _ANY),
    "angle_of_attack_psi_deg": ("angle_of_attack_psi_rad", "deg", math.pi / 180.0, _AOA),
    "coherence_k1": ("coherence_k1", "1", 1.0, _POS),
    "reference_height_z1_m": ("reference_height_z1_m", "m", 1.0, _POS),
    "karman_k1": ("karman_k1", "1", 1.0, _POS),
    "karman_k2": ("karman_k2", "1", 1.0, _POS),
}

BUILTIN_PRESETS: tuple[str, ...] = ("sitka", "flexible")


def _read_text(name_or_path: str) -> tuple[str, str, Path | None]:
    """Return (text, label, directory for relative files) for a built-in name or a path."""
    if name_or_path in BUILTIN_PRESETS:
        res = resources.files("bridge_plant").joinpath("presets", f"{name_or_path}.yaml")
        return res.read_text(encoding="utf-8"), name_or_path, None
    p = Path(name_or_path)
    if not p.is_file():
        raise PresetError(
            f"bridge preset {name_or_path!r}: not a built-in name "
            f"({', '.join(BUILTIN_PRESETS)}) and no such file"
        )
    return p.read_text(encoding="utf-8"), str(p), p.parent


def _read_related(name: str, base: Path | None) -> str:
    if base is None:
        return resources.files("bridge_plant").joinpath("presets", name).read_text("utf-8")
    p = Path(name) if Path(name).is_absolute() else base / name
    if not p.is_file():
        # A user preset may refer to the packaged table by its bare name.
        try:
            return resources.files("bridge_plant").joinpath("presets", name).read_text("utf-8")
        except (FileNotFoundError, OSError):
            raise PresetError(f"flutter_derivatives.file: no such file {str(p)!r}") from None
    return p.read_text(encoding="utf-8")


def _number(v: Any, key: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        hint = ""
        if isinstance(v, str):
            try:
                float(v)
                hint = " (YAML reads 1e5 as text: write 1.0e+5)"
            except ValueError:
                pass
        raise PresetError(f"key {key!r}: expected a number, got {type(v).__name__} {v!r}{hint}")
    x = float(v)
    if not math.isfinite(x):
        raise PresetError(f"key {key!r}: expected a finite number, got {v!r}")
    return x


def bridge_from_mapping(data: Any, label: str = "preset", base: Path | None = None) -> Bridge:
    """Validate a parsed preset mapping and build a Bridge (raises PresetError)."""
    if not isinstance(data, dict):
        raise PresetError(f"{label}: expected a YAML mapping at top level")
    name = data.get("name", label)
    if not isinstance(name, str):
        raise PresetError(f"key 'name': expected a string, got {type(name).__name__}")
    params = data.get("parameters")
    if not isinstance(params, dict):
        raise PresetError(f"{label}: missing key 'parameters' (a mapping of values)")
    kwargs: dict[str, Any] = {}
    sources: dict[str, str] = {}
    for key, (fname, unit, factor, (what, ok)) in _SCHEMA.items():
        full = f"parameters.{key}"
        if key not in params:
            raise PresetError(f"{label}: missing key {full!r} (a number in {unit}, {what})")
        entry = params[key]
        if not isinstance(entry, dict) or "value" not in entry:
            raise PresetError(
                f"key {full!r}: expected a mapping {{value, unit: {unit}, source}}, got {entry!r}"
            )
        got_unit = entry.get("unit")
        if got_unit != unit:
            raise PresetError(f"key {full!r}: unit must be {unit!r}, got {got_unit!r}")
        value = _number(entry["value"], full)
        if not ok(value):
            raise PresetError(f"key {full!r}: expected a value {what}, got {value}")
        kwargs[fname] = value * factor
        sources[fname] = str(entry.get("source", ""))
    unknown = set(params) - set(_SCHEMA)
    if unknown:
        raise PresetError(f"{label}: unknown parameter key(s) {sorted(unknown)}")
    fd = data.get("flutter_derivatives")
    if not isinstance(fd, dict):
        raise PresetError(
            f"{label}: missing key 'flutter_derivatives' (a table mapping or {{file: NAME}})"
        )
    if "file" in fd:
        if not isinstance(fd["file"], str):
            raise PresetError("key 'flutter_derivatives.file': expected a file name (string)")
        table = yaml.safe_load(_read_related(fd["file"], base))
    else:
        table = fd
    try:
        kwargs["flutter_derivatives"] = FlutterDerivatives.from_mapping(
            table, "flutter_derivatives"
        )
    except ValueError as exc:
        raise PresetError(str(exc)) from None
    if kwargs["omega_f_radps"] <= 0 or kwargs["omega_g_radps"] <= 0:  # pragma: no cover
        raise PresetError("frequencies must be positive")
    return Bridge(name=name, sources=sources, **kwargs)


def load_bridge(name_or_path: str) -> Bridge:
    """Load a built-in preset ('sitka' = thesis Bridge 1, 'flexible' = Bridge 2) or a YAML path.

    Raises PresetError (a ValueError) with a one-line message naming the key and what was
    expected when the preset is missing a key, has a wrong type or unit, or a non-physical
    value (non-positive mass, damping ratio outside [0, 1), stay angle outside (0, 90) deg).
    """
    text, label, base = _read_text(name_or_path)
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        first = str(exc).splitlines()[0] if str(exc) else "syntax error"
        raise PresetError(f"{label}: not valid YAML ({first})") from None
    return bridge_from_mapping(data, label, base)

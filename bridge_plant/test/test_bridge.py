"""Bridge presets: values, derived quantities, validation messages."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from bridge_graph.contract import G_MPS2
from bridge_plant.bridge import PresetError, load_bridge

PRESET_DIR = Path(__file__).resolve().parents[1] / "bridge_plant" / "presets"


def test_builtin_presets_load_and_differ_only_in_frequencies() -> None:
    b1 = load_bridge("sitka")
    b2 = load_bridge("flexible")
    assert b1.name == "sitka" and b2.name == "flexible"
    assert b1.omega_f_radps == 8.589 and b2.omega_f_radps == 5.6863
    # Chapter VII: the ratio w_f/w_g is 1.69 for both bridges.
    for b in (b1, b2):
        assert b.omega_f_radps / b.omega_g_radps == pytest.approx(1.69, abs=0.001)
    assert b1.mass_per_length_kgpm == b2.mass_per_length_kgpm
    assert b1.stay_angle_rad == b2.stay_angle_rad


def test_every_value_has_a_source() -> None:
    for name in ("sitka", "flexible"):
        b = load_bridge(name)
        for key, src in b.sources.items():
            assert src.startswith(("thesis", "reconstructed:")), (name, key, src)


def test_reconstructed_values_follow_their_stated_reasons() -> None:
    b = load_bridge("sitka")
    # Stay geometry: pylon 30.48 m above the deck, anchorage at a = l/3.
    assert b.anchorage_x_m == pytest.approx(45.72, abs=1e-9)
    assert b.stay_length_m == pytest.approx(math.hypot(30.48, b.anchorage_x_m), rel=1e-5)
    assert math.tan(b.stay_angle_rad) == pytest.approx(30.48 / b.anchorage_x_m, rel=1e-5)
    # T0 = m g l / (6 sin phi).
    t0 = b.mass_per_length_kgpm * G_MPS2 * b.span_m / (6.0 * math.sin(b.stay_angle_rad))
    assert b.dead_load_tension_n == pytest.approx(t0, rel=1e-3)


def test_derived_quantities() -> None:
    b = load_bridge("sitka")
    assert b.generalized_mass_kg == pytest.approx(6859.0 * 137.16 / 2)
    assert b.generalized_inertia_kgm2 == pytest.approx(124517.0 * 137.16 / 2)
    k = b.stay_stiffness_npm
    assert k == pytest.approx(1.586e11 * 1.045e-2 / b.stay_length_m)
    s = math.sin(b.stay_angle_rad)
    assert b.gamma_g == pytest.approx(3.0 * k * s / b.generalized_mass_kg)
    assert b.gamma_f == pytest.approx(0.75 * b.width_m**2 * k * s / b.generalized_inertia_kgm2)
    # eq 27: the stay term is Gamma * sin(phi) (same algebra, one factor sin phi more).
    assert b.stay_contribution_g_radps2 == pytest.approx(b.gamma_g * s)
    assert b.stay_contribution_f_radps2 == pytest.approx(b.gamma_f * s)
    assert b.omega_g_bare_sq_radps2 == pytest.approx(b.omega_g_radps**2 - b.gamma_g * s)


def test_reconstruction_gives_imaginary_bare_deck_frequencies() -> None:
    """Recorded finding: with the reconstructed stays, eq 27's stay term exceeds w^2."""
    for name in ("sitka", "flexible"):
        b = load_bridge(name)
        assert b.omega_g_bare_sq_radps2 < 0 and b.omega_f_bare_sq_radps2 < 0
        assert math.isnan(b.omega_g_bare_radps) and math.isnan(b.omega_f_bare_radps)


def _write_variant(tmp_path: Path, mutate) -> Path:
    data = yaml.safe_load((PRESET_DIR / "sitka.yaml").read_text())
    mutate(data)
    p = tmp_path / "variant.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_user_preset_from_path(tmp_path: Path) -> None:
    def stiffer(d):
        d["name"] = "mine"
        d["parameters"]["omega_f_radps"]["value"] = 10.0

    b = load_bridge(str(_write_variant(tmp_path, stiffer)))
    assert b.name == "mine" and b.omega_f_radps == 10.0
    # The packaged flutter-derivative table is found by bare name from a user's folder.
    assert b.flutter_derivatives.ur_max == 10.0


P = "parameters"
_BAD_CASES = [
    (lambda d: d[P].pop("mass_per_length_kgpm"), "missing key 'parameters.mass_per_length_kgpm'"),
    (lambda d: d[P]["mass_per_length_kgpm"].update(value=0.0), "kgpm': expected a value > 0"),
    (lambda d: d[P]["mass_per_length_kgpm"].update(value=-5.0), "> 0"),
    (lambda d: d[P]["zeta_f"].update(value=1.0), "zeta_f': expected a value in [0, 1)"),
    (lambda d: d[P]["zeta_g"].update(value=-0.1), "zeta_g'"),
    (lambda d: d[P]["stay_angle_deg"].update(value=90.0), "deg': expected a value in (0, 90) deg"),
    (lambda d: d[P]["stay_angle_deg"].update(value=0.0), "(0, 90) deg"),
    (lambda d: d[P]["span_m"].update(value="long"), "span_m': expected a number, got str"),
    (lambda d: d[P]["span_m"].update(unit="ft"), "span_m': unit must be 'm'"),
    (lambda d: d[P].update(span_m=137.16), "expected a mapping {value"),
    (lambda d: d[P].update(bogus={"value": 1, "unit": "m"}), "unknown parameter key"),
    (lambda d: d.pop("flutter_derivatives"), "missing key 'flutter_derivatives'"),
]


@pytest.mark.parametrize(("mutate", "fragment"), _BAD_CASES)
def test_bad_presets_are_refused_naming_the_key(tmp_path: Path, mutate, fragment: str) -> None:
    p = _write_variant(tmp_path, mutate)
    with pytest.raises(PresetError) as exc:
        load_bridge(str(p))
    assert fragment in str(exc.value)
    assert "\n" not in str(exc.value)


def test_unknown_name_and_bad_yaml(tmp_path: Path) -> None:
    with pytest.raises(PresetError, match="not a built-in name"):
        load_bridge("golden_gate")
    p = tmp_path / "bad.yaml"
    p.write_text("parameters: [1, 2\n")
    with pytest.raises(PresetError, match="not valid YAML"):
        load_bridge(str(p))


def test_inline_flutter_table(tmp_path: Path) -> None:
    def inline(d):
        d["flutter_derivatives"] = {"ur": [0.0, 5.0], "A2": [-0.1, 0.2]}

    b = load_bridge(str(_write_variant(tmp_path, inline)))
    v = b.flutter_derivatives.at(2.5)
    assert pytest.approx(0.05) == v.A2 and v.H1 == 0.0 and v.within_data

    def broken(d):
        d["flutter_derivatives"] = {"ur": [0.0, 5.0], "A2": [-0.1]}

    with pytest.raises(PresetError, match="flutter_derivatives.A2: expected 2 numbers"):
        load_bridge(str(_write_variant(tmp_path, broken)))

"""Tests of the time-domain plant (bridge_plant.timedomain) against the frequency-domain theory."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from bridge_graph.contract import CABLES
from bridge_plant.aero import FlutterDerivatives
from bridge_plant.bridge import load_bridge
from bridge_plant.flutter import poles
from bridge_plant.modal import ModalModel
from bridge_plant.timedomain import (
    Plant,
    zoh_discretize,
    zoh_discretize_expm,
)
from bridge_plant.wind import WindSchedule, WindScheduleError

BRIDGES = ("sitka", "flexible")


@pytest.fixture(scope="module", params=BRIDGES)
def bridge(request):
    return load_bridge(request.param)


def _sorted(z: np.ndarray) -> np.ndarray:
    return z[np.lexsort((z.real, z.imag))]


# ---- the passive system: eq 27, eqs 32-33, eq 41 come out of the per-stay model ----------------
@pytest.mark.parametrize("u", [0.0, 20.0, 35.0, 45.0, 60.0])
def test_passive_eigenvalues_equal_theory_poles(bridge, u):
    """Continuous and discrete eigenvalues of the simulated plant = roots of eq 57."""
    model = ModalModel(bridge)
    A, _ = model.continuous(u)
    theory = _sorted(poles(bridge, u))
    sim = _sorted(np.linalg.eigvals(A))
    np.testing.assert_allclose(sim, theory, rtol=1e-10, atol=1e-12)
    plant = Plant(bridge, rate_hz=200.0, wind=u, buffeting=False)
    Ad, _ = plant.discrete_matrices(u)
    sim_d = _sorted(np.log(np.linalg.eigvals(Ad)) * 200.0)
    np.testing.assert_allclose(sim_d, theory, rtol=1e-9, atol=1e-10)


def test_coupled_aerodynamics_equal_theory_poles(bridge):
    """With all six flutter derivatives non-zero (incl. A1 g', H2 f', H3 f) roots still agree."""
    ur = (0.0, 5.0, 10.0)
    vals = tuple((0.1 * (i + 1), -0.05, 0.3, 0.0, 0.2, 0.02 * i, -0.1, 0.0) for i in range(3))
    b = dataclasses.replace(bridge, flutter_derivatives=FlutterDerivatives(ur, vals))
    for u in (15.0, 40.0):
        A, _ = ModalModel(b).continuous(u)
        np.testing.assert_allclose(
            _sorted(np.linalg.eigvals(A)), _sorted(poles(b, u)), rtol=1e-10, atol=1e-12
        )


def test_eq27_frequencies_and_eq41_control_coupling(bridge):
    """Stay point loads projected on the modes give eq 27's w and eq 41's Gamma (decoupled)."""
    m = ModalModel(bridge)
    M, I = bridge.generalized_mass_kg, bridge.generalized_inertia_kgm2
    k_total = m.k0 + m.k_stay
    np.testing.assert_allclose(
        np.sqrt(np.diag(k_total) / m.mass), [bridge.omega_g_radps, bridge.omega_f_radps], rtol=1e-12
    )
    assert abs(k_total[0, 1]) < 1e-9 * k_total[0, 0]  # bending and torsion decoupled
    # symmetric rams S_c = h X(x_c) (u(a) = h X(a), eq 17): pure bending force -M Gamma_g h
    h = 0.01
    xa = math.sin(math.pi / 3)
    force = m.b_ram @ np.array([h * xa] * 4)
    np.testing.assert_allclose(force[0] / M, -bridge.gamma_g * h, rtol=1e-12)
    assert abs(force[1]) < 1e-9 * abs(force[0])
    # antisymmetric rams S = +-(B/2) q Y(a) (v = (S_l - S_r)/B = q Y): pure torsion -I Gamma_f q
    q = 1e-3
    s = 0.5 * bridge.width_m * q * xa * np.array([1.0, -1.0, 1.0, -1.0])
    force = m.b_ram @ s
    np.testing.assert_allclose(force[1] / I, -bridge.gamma_f * q, rtol=1e-12)
    assert abs(force[0]) < 1e-9 * abs(force[1])


def test_higher_modes_decouple_and_mode3_is_uncontrolled(bridge):
    """Modes 1-3 (softer stays so eq 29 gives positive bare stiffness): eqs 2-30..2-35."""
    b = dataclasses.replace(bridge, stay_area_m2=bridge.stay_area_m2 / 20.0)
    m = ModalModel(b, modes=(1, 2, 3))
    off = m.k_stay - np.diag(np.diag(m.k_stay))
    assert np.max(np.abs(off)) < 1e-9 * np.max(np.abs(m.k_stay))
    # mode 3's nodes are at the anchorages: no stay stiffness, no ram force (eq 2-35)
    assert np.max(np.abs(m.b_ram[[2, 5], :])) < 1e-6 * np.max(np.abs(m.b_ram))
    k, s = b.stay_stiffness_npm, math.sin(b.stay_angle_rad)
    for i, n in enumerate((1, 2, 3)):
        x2 = 2 * math.sin(n * math.pi / 3) ** 2
        eq27 = m.omega_bare_sq[i] + 2 * k / m.mass[i] * s**2 * x2
        np.testing.assert_allclose(m.omega_with_stays[i] ** 2, eq27, rtol=1e-12)


def test_presets_refuse_unstable_higher_modes(bridge):
    """Eq 27 makes the presets' bare-deck w^2 negative, so eq 29 makes mode 2 unstable."""
    assert bridge.omega_g_bare_sq_radps2 < 0.0
    with pytest.raises(ValueError, match="positive definite"):
        ModalModel(bridge, modes=(1, 2))


def test_exact_zoh_discretization(bridge):
    """Ad, Bd equal scipy's ZOH discretization of the same continuous system."""
    m = ModalModel(bridge)
    A, B = m.continuous(40.0)
    Ad, Bd = zoh_discretize(A, B, 0.005)
    ref = scipy.signal.cont2discrete((A, B, np.eye(4), np.zeros((4, B.shape[1]))), 0.005, "zoh")
    np.testing.assert_allclose(Ad, ref[0], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Bd, ref[1], rtol=1e-10, atol=1e-20)
    np.testing.assert_allclose(Ad, scipy.linalg.expm(A * 0.005), rtol=1e-12, atol=1e-14)
    Ad2, Bd2 = zoh_discretize_expm(A, B, 0.005)
    np.testing.assert_allclose(Ad, Ad2, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Bd, Bd2, rtol=1e-11, atol=1e-20)


# ---- free vibration: decay (below flutter) and growth (above) at the theory's rate ---------------
def _peak_rate(t: np.ndarray, f: np.ndarray) -> float:
    i = np.flatnonzero((f[1:-1] > f[:-2]) & (f[1:-1] >= f[2:]) & (f[1:-1] > 0)) + 1
    return float(np.polyfit(t[i], np.log(f[i]), 1)[0])


@pytest.mark.parametrize("u", [15.0, 30.0, 40.0])
def test_free_decay_at_theory_root_real_part(bridge, u):
    """Torsion and bending free vibration decay at Re of the analysis's roots (within 1 %)."""
    th = poles(bridge, u)
    rate = 200.0
    for dof, w_ref in ((1, bridge.omega_f_radps), (0, bridge.omega_g_radps)):
        x0 = np.zeros(4)
        x0[dof] = 1e-3
        p = Plant(bridge, rate_hz=rate, wind=u, buffeting=False, initial_state=x0)
        n = int(40.0 * rate)
        sig = np.empty(n)
        for k in range(n):
            p.step()
            sig[k] = p.x[dof]
        t = (np.arange(n) + 1) / rate
        root = th[np.argmin(np.abs(np.abs(th.imag) - w_ref))]
        assert root.real < 0
        np.testing.assert_allclose(_peak_rate(t, sig), root.real, rtol=0.01)


def test_growth_above_flutter_and_clean_stop():
    """Above the flutter speed the torsion grows at Re(root) and the plant stops cleanly."""
    b = load_bridge("flexible")
    u = 55.0
    th = poles(b, u)
    root = th[np.argmax(th.real)]
    assert root.real > 0
    p = Plant(
        b,
        rate_hz=200.0,
        wind=u,
        buffeting=False,
        initial_state=[0, 1e-3, 0, 0],
        divergence_limit_m=1.0,
    )
    sig = []
    while p.step():
        sig.append(p.x[1])
        if p.k % 50 == 0:
            o = p.outputs()
            assert all(math.isfinite(a.tension_n) for a in o.anchorage.values())
    sig = np.array(sig)
    t = (np.arange(sig.size) + 1) / 200.0
    np.testing.assert_allclose(_peak_rate(t, sig), root.real, rtol=0.02)
    d = p.divergence
    assert d is not None and d.wind_mps == u and d.t_s > 5.0
    assert not p.step() and p.diverged
    assert np.all(np.isfinite(p.y))
    assert max(abs(p.outputs().z_left_m), abs(p.outputs().z_right_m)) < 1.0


def test_divergence_with_buffeting_never_emits_nan():
    b = load_bridge("flexible")
    p = Plant(b, rate_hz=100.0, wind=70.0, seed=3)
    n = 0
    while p.step():
        n += 1
        assert np.all(np.isfinite(p.y))
    assert p.diverged and p.divergence.wind_mps == 70.0
    assert p.k == n


# ---- signs: thesis g and nu positive down, messages REP-103 (z up) -----------------------------
def test_physical_sign_downward_deflection_raises_tension(bridge):
    """Thesis g > 0 is DOWN: REP-103 displacement < 0 and every stay's tension rises."""
    p = Plant(bridge, buffeting=False, initial_state=[0.01, 0.0, 0.0, 0.0])
    o = p.outputs()
    assert o.z_left_m < 0 and o.z_right_m < 0
    for c in CABLES:
        assert o.anchorage[c].displacement_m < 0
        assert o.anchorage[c].tension_n > bridge.dead_load_tension_n
    # torsion f > 0 lowers the left side (z1 = W + B/2 theta): left tension up, right down
    p = Plant(bridge, buffeting=False, initial_state=[0.0, 1e-3, 0.0, 0.0])
    o = p.outputs()
    assert o.anchorage["a_left"].displacement_m < 0 < o.anchorage["a_right"].displacement_m
    assert o.anchorage["b_left"].tension_n > bridge.dead_load_tension_n
    assert o.anchorage["b_right"].tension_n < bridge.dead_load_tension_n


def test_physical_sign_positive_ram_adds_tension_and_lifts_deck(bridge):
    p = Plant(bridge, buffeting=False)
    t0 = bridge.dead_load_tension_n
    cmd = {"a_left": 0.01}
    p.step(cmd)
    o = p.outputs()
    assert o.anchorage["a_left"].ram_displacement_m == 0.01
    assert o.anchorage["a_left"].tension_n - t0 > 0.9 * bridge.stay_stiffness_npm * 0.01
    for _ in range(400):
        p.step(cmd)
    # the pulled stay lifts its anchorage (REP-103 displacement up is positive) on average
    z = []
    for _ in range(2000):
        p.step(cmd)
        z.append(p.outputs().anchorage["a_left"].displacement_m)
    assert np.mean(z) > 0


def test_acceleration_is_consistent_with_velocity():
    """Output acceleration (from the equations of motion) vs central difference of velocity."""
    b = load_bridge("sitka")
    p = Plant(b, rate_hz=400.0, wind=30.0, buffeting=False, initial_state=[0.01, 2e-3, 0, 0])
    v, a = [], []
    for _ in range(2000):
        o = p.outputs()
        v.append([o.anchorage[c].velocity_mps for c in CABLES])
        a.append([o.anchorage[c].acceleration_mps2 for c in CABLES])
        p.step()
    v, a = np.array(v), np.array(a)
    fd = (v[2:] - v[:-2]) * 400.0 / 2.0
    scale = np.max(np.abs(a))
    assert np.max(np.abs(fd - a[1:-1])) < 1e-3 * scale


def test_slack_events_are_reported():
    b = load_bridge("sitka")
    p = Plant(b, rate_hz=200.0, buffeting=False)
    s = 1.5 * b.dead_load_tension_n / b.stay_stiffness_npm  # |dT| > T0 on a_left
    for _ in range(10):
        p.step({"a_left": s})
    assert p.slack.count["a_left"] == 10
    assert p.slack.first_t_s["a_left"] == pytest.approx(1 / 200.0)
    assert p.slack.count["a_right"] == 0 and p.slack.first_t_s["b_left"] is None
    assert p.outputs().anchorage["a_left"].slack
    # a cable missing from the command dict holds its last command (lockstep timeout)
    p.step({"a_right": 0.001})
    assert p.ram.tolist() == [s, 0.001, 0.0, 0.0]
    with pytest.raises(KeyError):
        p.step({"c_left": 0.0})
    with pytest.raises(ValueError):
        p.step({"a_left": math.nan})


# ---- determinism, wind changes, fast path --------------------------------------------------------
def _run(seed: int, n: int = 3000) -> np.ndarray:
    p = Plant(load_bridge("sitka"), rate_hz=200.0, wind=40.0, seed=seed)
    out = np.empty((n, 20))
    for k in range(n):
        p.step()
        out[k] = p.y
    return out


def test_same_seed_same_output_other_seed_other_output():
    a, b, c = _run(7), _run(7), _run(8)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)


def test_time_varying_wind_requantizes_and_block_path_matches_step():
    b = load_bridge("flexible")
    sched = WindSchedule((0.0, 30.0), (20.0, 40.0))
    p1 = Plant(b, rate_hz=100.0, wind=sched, seed=5)
    p2 = Plant(b, rate_hz=100.0, wind=sched, seed=5)
    n = 4000
    y1 = np.empty((n, 20))
    for k in range(n):
        p1.step()
        y1[k] = p1.y
        assert p1._disc.u_mps == pytest.approx(round(sched(p1.t_s) / 0.01) * 0.01, abs=1e-12)
    y2 = p2.run_passive(n)
    scale = np.max(np.abs(y1), axis=0)
    assert np.max(np.abs(y2 - y1) / scale) < 1e-9
    assert p1.k == p2.k and np.allclose(p1.x, p2.x, rtol=1e-9, atol=1e-15)
    # aerodynamic terms follow the wind: the last discretization is the one at 40 m/s
    np.testing.assert_allclose(p1.discrete_matrices(40.0)[0], p1._disc.Ad)


def test_wind_schedule_files(tmp_path):
    f = tmp_path / "s.csv"
    f.write_text("time_s,speed_mps\n0,10\n100,30\n")
    s = WindSchedule.from_file(f)
    assert s(50.0) == pytest.approx(20.0) and s(-1) == 10.0 and s(1e6) == 30.0
    y = tmp_path / "s.yaml"
    y.write_text("- {time_s: 0, speed_mps: 5}\n- {time_s: 10, speed_mps: 15}\n")
    assert WindSchedule.from_file(y)(5.0) == pytest.approx(10.0)
    bad = tmp_path / "bad.csv"
    bad.write_text("0,10\n5,-3\n")
    with pytest.raises(WindScheduleError, match=">= 0"):
        WindSchedule.from_file(bad)
    bad.write_text("0,10\n0,12\n")
    with pytest.raises(WindScheduleError, match="increasing"):
        WindSchedule.from_file(bad)

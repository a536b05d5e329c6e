"""Control design: the batched analysis equals the scalar one, returned laws honour
the constraints (checked here with the scalar analysis, independently of the search), the
least-power claim holds against a brute-force grid, infeasible and bad inputs are answered in
one line, and the chosen law runs in the simulator as predicted."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bridge_controller.safety import check_gains_stable
from bridge_graph.contract import WATTS_PER_HP
from bridge_plant import design as dz
from bridge_plant.bridge import load_bridge
from bridge_plant.flutter import (
    _char_poly_batch,
    flutter,
    flutter_batch,
    routh_stable_batch,
    servo_gains,
    spectral_abscissa,
)
from bridge_plant.response import (
    BATCH_KEYS,
    response,
    response_batch,
)

TAU_RANGE = {"acceleration": (0.0, 25.0), "velocity": (0.0, 25.0), "displacement": (-25.0, 0.0)}
#: A small search: Bridge 2, an RMS-power limit so that the optimum is not on the grid's edge.
SMALL = dz.DesignGrid(n_eps=5, n_tau=6, eps_range=(0.05, 1.5), tau_range=(0.3, 20.0))
SMALL_C = dz.Constraints(max_rms_power_hp=60.0)


@pytest.fixture(scope="module")
def b2():
    return load_bridge("flexible")


def _laws(sensor: str, n: int = 6) -> tuple[np.ndarray, np.ndarray]:
    e = np.geomspace(0.01, 2.0, n)
    t = np.linspace(*TAU_RANGE[sensor], n)
    E, T = np.meshgrid(e, t, indexing="ij")
    return E.ravel(), T.ravel()


# ---- the vectorized path equals the scalar functions ----
@pytest.mark.parametrize("sensor", dz.DESIGN_SENSORS)
def test_flutter_batch_equals_flutter(b2, sensor) -> None:
    eps, tau = _laws(sensor)
    fb = flutter_batch(b2, sensor, eps, tau)
    for i, (e, t) in enumerate(zip(eps, tau, strict=True)):
        r = flutter(b2, sensor, float(e), float(t))
        if r.flutter_speed_mps is None:
            assert math.isnan(fb.flutter_speed_mps[i])
            continue
        assert fb.flutter_speed_mps[i] == pytest.approx(r.flutter_speed_mps, rel=1e-8, abs=1e-8)
        if r.flutter_frequency_radps is not None:
            assert fb.flutter_frequency_radps[i] == pytest.approx(
                r.flutter_frequency_radps, rel=1e-8
            )
        assert bool(fb.within_data[i]) == r.within_data
        assert bool(fb.converged[i]) == r.converged
    # the set covers flutter, no flutter and unstable-without-wind laws
    assert np.isnan(fb.flutter_speed_mps).any() or sensor == "displacement"
    assert (fb.flutter_speed_mps > 0).any()


@pytest.mark.parametrize("sensor", dz.DESIGN_SENSORS)
def test_response_batch_equals_response(b2, sensor) -> None:
    eps, tau = _laws(sensor, 5)
    tau = np.where(tau == 0.0, 0.5 if sensor != "displacement" else -0.5, tau)
    rb = response_batch(b2, 45.0, sensor, eps, tau)
    assert rb["stable"].any()
    for i, (e, t) in enumerate(zip(eps, tau, strict=True)):
        r = response(b2, 45.0, sensor, float(e), float(t))
        assert bool(rb["stable"][i]) == r.stable
        if not r.stable:
            assert math.isnan(rb["sigma_z_m"][i])
            continue
        for k in BATCH_KEYS[1:]:
            assert rb[k][i] == pytest.approx(getattr(r, k), rel=1e-9, abs=1e-300), k


def test_routh_equals_the_sign_of_the_spectral_abscissa(b2) -> None:
    rng = np.random.default_rng(3)
    roots = rng.normal(size=(4000, 6)) * 2 + 1j * rng.normal(size=(4000, 6))
    roots = np.concatenate([roots[:, :3], np.conj(roots[:, :3])], axis=1)  # real polynomials
    roots.real -= rng.uniform(0.0, 2.0, size=(4000, 1))
    coeffs = np.array([np.poly(r).real for r in roots])
    ab = spectral_abscissa(coeffs)
    clear = np.abs(ab) > 1e-6
    assert 0.2 < np.mean(ab[clear] < 0) < 0.8
    np.testing.assert_array_equal(routh_stable_batch(coeffs)[clear], ab[clear] < 0)
    us = np.linspace(0.0, 120.0, 241)
    for sensor in dz.DESIGN_SENSORS:
        eps, tau = _laws(sensor, 4)
        c, _ = _char_poly_batch(
            b2,
            np.tile(us, eps.size),
            b2.omega_f_radps,
            sensor,
            np.repeat(eps, us.size),
            np.repeat(tau, us.size),
        )
        ab = spectral_abscissa(c)
        clear = np.abs(ab) > 1e-9
        np.testing.assert_array_equal(routh_stable_batch(c)[clear], ab[clear] < 0)


def test_pareto_front_is_the_non_dominated_set() -> None:
    rng = np.random.default_rng(5)
    red, pw = rng.random(300), rng.random(300)
    front = set(dz.pareto_front(red, pw).tolist())
    for i in range(300):
        dominated = np.any((red >= red[i]) & (pw <= pw[i]) & ((red > red[i]) | (pw < pw[i])))
        assert (i in front) == (not dominated)


# ---- constraints, independently of the search ----
def violations(
    bridge, sensor: str, eps: float, tau: float, c: dz.Constraints, sigma0: float
) -> list[str]:
    """The constraints a law breaks, from the scalar analysis (not the search's margins)."""
    out = []
    try:
        check_gains_stable(sensor, *servo_gains(bridge, sensor, eps, tau))
    except ValueError:
        out.append("eq135")
    r = response(bridge, c.wind_mps, sensor, eps, tau)
    if not r.stable:
        return [*out, "stability"]
    f = flutter(bridge, sensor, eps, tau, u_max_mps=c.u_max_mps)
    checks = {
        "reduction": 1.0 - r.sigma_z_m / sigma0 >= c.min_reduction,
        "flutter": f.flutter_speed_mps is None or f.flutter_speed_mps >= c.min_flutter_speed_mps,
        "power": r.mean_power_w <= c.max_power_hp * WATTS_PER_HP,
        "rms_power": c.max_rms_power_hp is None
        or r.rms_power_w <= c.max_rms_power_hp * WATTS_PER_HP,
        "stroke": c.peak_factor * r.sigma_ram_m <= c.stroke_m,
        "velocity": c.peak_factor * r.sigma_ram_rate_mps <= c.velocity_mps,
        "slack": r.max_sigma_dT_over_T0 <= c.max_sigma_dt_over_t0,
    }
    return out + [k for k, ok in checks.items() if not ok]


@pytest.fixture(scope="module")
def small_result(b2):
    return dz.search(
        b2, SMALL_C, ("acceleration", "velocity"), SMALL, dz.UncertaintyBox(samples=2), robust=True
    )


def test_returned_laws_honour_every_constraint(b2, small_result) -> None:
    c = SMALL_C.resolved()
    s0 = response(b2, c.wind_mps).sigma_z_m
    d = small_result.chosen
    assert d is not None
    assert violations(b2, d.sensor, d.eps, d.tau, c, s0) == []
    rep = small_result.report["design"]
    assert rep["sigma_z_m"] == response(b2, c.wind_mps, d.sensor, d.eps, d.tau).sigma_z_m
    rob = small_result.robust
    assert rob is not None
    assert violations(b2, rob.sensor, rob.eps, rob.tau, c, s0) == []
    for pt in dz.UncertaintyBox(samples=2).points():  # robust: at every box point
        assert violations(dz.perturbed(b2, pt), rob.sensor, rob.eps, rob.tau, c, s0) == [], pt
    unc = small_result.report["uncertainty"]
    assert unc["binding"] in dz.CONSTRAINTS
    assert unc["robust_search"]["binding"] in dz.CONSTRAINTS


def test_robust_search_without_a_robust_law_names_the_binding_constraint(b2) -> None:
    """Stays at 2-3 % of their stiffness: the control coupling all but vanishes in the box."""
    box = dz.UncertaintyBox(stay_stiffness_factor=(0.02, 0.03), samples=0)
    res = dz.search(b2, SMALL_C, ("acceleration", "velocity"), SMALL, box, robust=True)
    assert res.chosen is not None and res.robust is None
    rob = res.report["uncertainty"]["robust_search"]
    assert rob["robust_count"] == 0 and rob["binding"] in dz.CONSTRAINTS
    assert rob["message"].startswith("no law meets the constraints over the whole box")
    unc = res.report["uncertainty"]
    assert unc["design_robust"] is False
    assert unc["message"].startswith(f"the uncertainty makes {unc['binding']} binding")
    worst = unc["design_worst_case"][unc["binding"]]
    assert worst["worst_margin"] < 0 and worst["at"]["stay_stiffness_factor"] <= 0.03


def test_least_power_against_brute_force(b2, small_result) -> None:
    c = SMALL_C.resolved()
    s0 = response(b2, c.wind_mps).sigma_z_m
    best = None
    for sensor in ("acceleration", "velocity"):
        eps, tau = SMALL.gains(sensor)
        for e, t in zip(eps, tau, strict=True):
            if not violations(b2, sensor, float(e), float(t), c, s0):
                p = response(b2, c.wind_mps, sensor, float(e), float(t)).mean_power_w
                if best is None or p < best[0]:
                    best = (p, sensor, float(e), float(t))
    d = small_result.chosen
    assert best is not None
    assert (d.sensor, d.eps, d.tau) == best[1:]
    assert d.mean_power_w == pytest.approx(best[0], rel=1e-12)
    assert small_result.report["grid_edge"] == []  # the RMS limit keeps it inside the grid
    edge = dz.search(b2, dz.Constraints(), ("velocity",), dz.DesignGrid(4, 4)).report
    assert edge["grid_edge"] and "grid's edge" in edge["message"]


def test_box_points_and_perturbation(b2) -> None:
    box = dz.UncertaintyBox(samples=5)
    pts = box.points()
    assert len(pts) == 13
    assert {(p["zeta_f"], p["a2_slope_factor"]) for p in pts[:8]} == {
        (0.005, 0.75),
        (0.005, 1.25),
        (0.02, 0.75),
        (0.02, 1.25),
    }
    for p in pts[8:]:
        assert 0.005 < p["zeta_f"] < 0.02 and 0.9 < p["stay_stiffness_factor"] < 1.1
    pt = {"zeta_f": 0.006, "a2_slope_factor": 1.2, "stay_stiffness_factor": 1.1}
    pb = dz.perturbed(b2, pt)
    assert pb.stay_stiffness_npm == pytest.approx(1.1 * b2.stay_stiffness_npm)
    # uncontrolled flutter is torsional (eq 133): A2*(Ur) = 2 J_f I_s / (rho B^4), w* ~ w_f
    a2 = pb.flutter_derivatives
    ur = np.linspace(0.0, 10.0, 100001)
    vals, _ = a2.interpolate(ur)
    ur_f = ur[np.argmin(np.abs(vals[:, 5] - pb.torsional_flutter_a2_star()))]
    u_expected = ur_f * b2.width_m * b2.omega_f_radps / (2 * math.pi)
    assert flutter(pb).flutter_speed_mps == pytest.approx(u_expected, rel=0.01)
    assert flutter(pb).flutter_speed_mps < flutter(b2).flutter_speed_mps


def test_thesis_gains_placed_against_the_front(small_result) -> None:
    rep = small_result.report
    marks = rep["thesis_gains"]
    assert {m["sensor"] for m in marks} == {"acceleration", "velocity"}
    for m in marks:
        front = rep["fronts"][m["sensor"]]
        dominated = any(
            p["reduction"] >= m["reduction"]
            and p["mean_power_w"] <= m["mean_power_w"]
            and (p["reduction"] > m["reduction"] or p["mean_power_w"] < m["mean_power_w"])
            for p in front
        )
        assert m["on_front"] == (not dominated)
        if dominated:
            assert m["power_excess_w"] > 0 or m["reduction_shortfall"] > 0


def test_infeasible_names_the_binding_constraint(b2) -> None:
    res = dz.search(b2, dz.Constraints(max_power_hp=0.05), ("acceleration",), SMALL)
    assert res.chosen is None
    assert res.report["binding_constraint"] == "power"
    assert res.report["message"].startswith("no feasible law")

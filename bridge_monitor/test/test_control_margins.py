"""The margins' uncertainties: first-order propagation of the fitted modes' covariances."""

from __future__ import annotations

import math

import numpy as np

from bridge_graph.contract import CABLES
from bridge_monitor.closed_loop_id import closed_loop_poles, margins_of_poles
from bridge_monitor.control_margins import (
    ControlView,
    control_view,
    open_loop_margins,
    propagated_std,
)
from bridge_monitor.prediction import FlutterPredictor
from bridge_monitor.sim_experiment import exact_open_loop, theory_laws
from bridge_plant.bridge import load_bridge


def test_a_linear_function_gets_its_exact_std() -> None:
    a = np.array([2.0, -1.0, 0.5])
    cov = np.array([[0.04, 0.01, 0.0], [0.01, 0.09, -0.02], [0.0, -0.02, 0.01]])
    got = propagated_std(lambda x: np.array([a @ x, 3.0 * x[0]]), np.array([1.0, 2.0, 3.0]), cov)
    np.testing.assert_allclose(got, [math.sqrt(a @ cov @ a), 3.0 * 0.2], rtol=1e-8)


def test_non_finite_covariance_gives_nan() -> None:
    got = propagated_std(lambda x: x, np.ones(2), np.full((2, 2), np.nan))
    assert np.all(np.isnan(got))


def test_both_margins_stds_match_draws_from_the_same_covariance() -> None:
    """Bridge 2 at 43 m/s under the main job's law, with correlated mode covariances a tenth
    the size the fit reports there (frequency 0.05 %, damping ratio 0.0006, gain 0.3 %): the
    propagated Hurwitz-margin stds of both sides are within 5 % of the std over 4000 seeded
    draws of (frequency, damping, gain) from that covariance. At the fit's full size the
    margins are far from linear in the damping (both margins divide by the sum of the decay
    rates, which a torsional damping 3 std low drives to zero), so the draws there have heavy
    tails; margin_uncertainty.py measures how the reported std covers the real errors."""
    modes = exact_open_loop(load_bridge("flexible"), 43.0)
    laws = theory_laws(load_bridge("flexible"), "acceleration", 0.1, 10.0)  # the main job's
    view = ControlView(source="closed-loop identification (tendon dither)", lost_reason="ok")
    for k, (wn, zeta, c) in modes.items():
        f = wn / (2 * math.pi)
        sd = np.array([0.0005 * f, 0.0006, 0.003 * c])
        corr = np.array([[1.0, 0.1, 0.0], [0.1, 1.0, 0.5], [0.0, 0.5, 1.0]])
        view.modes[k] = (f, zeta, sd[0], sd[1])
        view.mode_covariance[k] = corr * np.outer(sd, sd)
    pred = FlutterPredictor(min_spacing_s=600.0).predict()
    v = control_view(view, modes, laws, CABLES, pred, 43.0, 1.5, True)
    assert math.isfinite(v.lost_hurwitz_std) and math.isfinite(v.on_hurwitz_std)

    rng = np.random.default_rng(7)
    lost, on = [], []
    for _ in range(4000):
        g = {}
        for k in ("bending", "torsion"):
            f, z = view.modes[k][:2]
            df, dz, dc = rng.multivariate_normal(np.zeros(3), view.mode_covariance[k])
            g[k] = (2 * math.pi * (f + df), z + dz, modes[k][2] + dc)
        m = open_loop_margins(
            np.array([g["bending"][0], g["torsion"][0]]) / (2 * math.pi),
            np.array([g["bending"][1], g["torsion"][1]]),
        )
        lost.append(m.hurwitz_margin)
        on.append(margins_of_poles(closed_loop_poles(g, laws, CABLES)).hurwitz_margin)
    assert abs(v.lost_hurwitz_std / np.std(lost) - 1.0) < 0.05, (v.lost_hurwitz_std, np.std(lost))
    assert abs(v.on_hurwitz_std / np.std(on) - 1.0) < 0.05, (v.on_hurwitz_std, np.std(on))

"""The tendon's law as a linear map (linear.py) against TendonController.update."""

from __future__ import annotations

import numpy as np
import pytest

from bridge_controller.dither import DitherConfig
from bridge_controller.linear import BlockSamples
from bridge_controller.tendon import SimulatorTendon, TendonConfig, TendonController

DT = 0.005
T0 = 2.772e6


def _config(**over: object) -> TendonConfig:
    base: dict[str, object] = {
        "sensor": "acceleration",
        "eps": 0.1,
        "tau": 10.0,
        "omega_f_radps": 5.6863,
        "t0_n": T0,
        "stay_stiffness_npm": 3.0162e7,
        "sin_phi": 0.5547,
    }
    base.update(over)
    return TendonConfig(**base)  # type: ignore[arg-type]


def _inputs(n: int, amp: float, seed: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(acceleration m/s^2, displacement m, tension N) of n samples: a smooth random signal."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    acc = amp * (np.sin(2 * np.pi * 0.9 * t) + 0.3 * np.sin(2 * np.pi * 0.53 * t + rng.random()))
    disp = -acc / (2 * np.pi * 0.9) ** 2
    return acc, disp, T0 + 1e5 * np.sin(2 * np.pi * 0.7 * t)


def _linear_block(
    ctrl: TendonController, k0: int, acc: np.ndarray, disp: np.ndarray, tension: np.ndarray
) -> BlockSamples:
    """The law's samples k0.. from the controller's state, as a block engine computes them."""
    law = ctrl.linear_law(DT)
    assert law is not None and law.source == "acceleration"
    start = ctrl.block_start()
    n = acc.shape[0] - k0
    stamps = SimulatorTendon.stamps_ns((k0 + np.arange(n)) * DT)
    d = ctrl.dither_offsets(stamps / 1e9, DT)
    u = -acc[k0:]
    s = np.empty(n)
    s_prev, u_prev = start.s_m, start.u_prev
    for j in range(n):
        s[j] = law.a * s_prev + law.c_prev * u_prev + law.c_now * u[j]
        s_prev, u_prev = s[j], u[j]
    h = law.held_s * s + law.held_u * u + d
    return BlockSamples(stamps, u, s, h, d, tension[k0:], disp[k0:])


def _run_update(
    ctrl: SimulatorTendon, k: range, acc: np.ndarray, disp: np.ndarray, ten: np.ndarray
) -> list[float]:
    return [ctrl.update(j * DT, float(disp[j]), 0.0, float(acc[j]), float(ten[j])) for j in k]


@pytest.mark.parametrize(
    "over",
    [
        {},
        {"hold": "zoh"},
        {"ram_output": "state"},
        {"dither": DitherConfig(bending_rms_m=0.003, torsion_rms_m=0.006, fade_s=0.5)},
    ],
)
def test_block_then_update_equals_update_throughout(over: dict[str, object]) -> None:
    n, k0, k1 = 1500, 3, 1200
    acc, disp, ten = _inputs(n, 0.5)
    ref = SimulatorTendon(TendonController(_config(**over), "a_left"))
    ref_h = _run_update(ref, range(n), acc, disp, ten)
    blk = SimulatorTendon(TendonController(_config(**over), "a_left"))
    _run_update(blk, range(k0), acc, disp, ten)
    b = _linear_block(blk.controller, k0, acc[:k1], disp[:k1], ten[:k1])
    law = blk.controller.linear_law(DT)
    assert law is not None
    start = blk.controller.block_start()
    assert blk.controller.first_nonlinear(law, start, b) == k1 - k0
    np.testing.assert_allclose(b.h, ref_h[k0:k1], rtol=1e-11, atol=1e-14)
    blk.continue_block(start, b)
    rest = _run_update(blk, range(k1, n), acc, disp, ten)
    np.testing.assert_allclose(rest, ref_h[k1:], rtol=1e-10, atol=1e-14)
    a, c = ref.controller, blk.controller
    assert a.counters == c.counters and a.stats.limited == c.stats.limited
    assert a.stats.slack_warnings == c.stats.slack_warnings
    assert list(a.transitions) == list(c.transitions)


def test_first_nonlinear_stops_before_the_stroke_limit() -> None:
    n, k0 = 2000, 3
    acc, disp, ten = _inputs(n, 5.0)
    cfg = _config(stroke_m=0.01)
    ref = SimulatorTendon(TendonController(cfg, "a_left"))
    _run_update(ref, range(n), acc, disp, ten)
    first_limited = None
    blk = SimulatorTendon(TendonController(cfg, "a_left"))
    for j in range(n):
        blk.update(j * DT, float(disp[j]), 0.0, float(acc[j]), float(ten[j]))
        assert blk.last_command is not None
        if j >= k0 and blk.last_command.limited and first_limited is None:
            first_limited = j
    assert first_limited is not None, "the stroke limit should act"
    fresh = SimulatorTendon(TendonController(cfg, "a_left"))
    _run_update(fresh, range(k0), acc, disp, ten)
    b = _linear_block(fresh.controller, k0, acc, disp, ten)
    law = fresh.controller.linear_law(DT)
    assert law is not None
    idx = fresh.controller.first_nonlinear(law, fresh.controller.block_start(), b)
    assert 0 < idx <= first_limited - k0


def test_no_linear_law_while_not_running() -> None:
    ctrl = TendonController(_config(), "a_left")
    assert ctrl.linear_law(DT) is None  # inactive
    ctrl.activate()
    assert ctrl.linear_law(DT) is None  # the first sample starts the servo
    ctrl.update(0.0, 0.0, 0.0, 0.1, T0)
    ctrl.update(DT, 0.0, 0.0, 0.1, T0)
    assert ctrl.linear_law(DT) is not None
    ctrl.deactivate()
    assert ctrl.linear_law(DT) is None
    derived = TendonController(_config(sensor="velocity", derive_from="displacement"), "a_left")
    derived.activate()
    for j in range(3):
        derived.update(j * DT, 0.001 * j, None, None, T0)
    assert derived.linear_law(DT) is None  # a filtered derivative in the signal path

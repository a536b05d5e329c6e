"""The controlled block engine against the step engine (bridge_plant.simulator, "block").

Both engines run the same seeded plant with fresh controller tendons; the block engine must
agree with the bit-exact step engine to rounding in the records, sigma_Z and the power, and
leave the tendons in the same state (counters, limit counts, transitions, last command).
"""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import Any

import numpy as np
import pytest

from bridge_controller.params import simulator_tendons
from bridge_controller.servo import DiscreteServo
from bridge_controller.tendon import SimulatorTendon
from bridge_graph.contract import s_to_stamp_ns
from bridge_plant.bridge import Bridge, load_bridge
from bridge_plant.sensors import SensorNoiseConfig
from bridge_plant.simulator import SimResult, make_tendons, run_simulation

#: Relative agreement of the block engine with the step engine (measured 2026-12-23:
#: outputs <= 4.5e-12, sigma_Z and power <= 7.3e-13).
REL_TOL = 1e-9


def _stay(bridge: Bridge, **over: Any) -> dict[str, Any]:
    return {
        "omega_f_radps": bridge.omega_f_radps,
        "t0_n": bridge.dead_load_tension_n,
        "stay_stiffness_npm": bridge.stay_stiffness_npm,
        "sin_phi": math.sin(bridge.stay_angle_rad),
        **over,
    }


def _pair(
    bridge: Bridge,
    wind: float,
    duration_s: float,
    tendons: Any = None,
    **kw: Any,
) -> tuple[SimResult, SimResult, Any, Any, list[Any], list[Any]]:
    """(step result, block result, step records, block records, step tendons, block tendons)."""
    out = []
    for engine in ("step", "block"):
        ts = tendons() if tendons is not None else None
        if ts is None:
            ts = make_tendons(
                bridge,
                kw.get("sensor", "acceleration"),
                kw.get("eps", 0.1),
                kw.get("tau", 10.0),
                kw.get("rate_hz", 200.0),
                dither=kw.get("dither", False),
            )
        args = {k: v for k, v in kw.items() if k not in ("sensor", "eps", "tau", "dither")}
        res, rec = run_simulation(
            bridge, wind, duration_s, engine=engine, tendons=ts, record=True, **args
        )
        out.append((res, rec, ts))
    (r1, y1, t1), (r2, y2, t2) = out
    assert r1.engine == "step" and r2.engine == "block"
    assert r2.block_samples > 0, "the blocks should take samples"
    return r1, r2, y1, y2, t1, t2


def _assert_agree(r1: SimResult, r2: SimResult, y1: Any, y2: Any) -> None:
    assert r1.steps == r2.steps
    assert y1["y"].shape == y2["y"].shape
    scale = np.max(np.abs(y1["y"]), axis=0)
    assert np.max(np.abs(y1["y"] - y2["y"]) / scale) < REL_TOL
    for f in ("sigma_z_m", "sigma_z_left_m", "mean_power_w", "rms_power_w", "peak_power_w"):
        assert getattr(r2, f) == pytest.approx(getattr(r1, f), rel=REL_TOL), f
    assert r1.slack_count == r2.slack_count
    assert r1.diverged == r2.diverged


def _assert_same_tendons(t1: list[SimulatorTendon], t2: list[SimulatorTendon]) -> None:
    for a, b in zip(t1, t2, strict=True):
        ca, cb = a.controller, b.controller
        assert asdict(ca.counters) == asdict(cb.counters)
        assert ca.stats.limited == cb.stats.limited
        assert ca.stats.slack_warnings == cb.stats.slack_warnings
        assert ca.stats.faults == cb.stats.faults
        assert ca.stats.max_abs_tension_delta_n == pytest.approx(
            cb.stats.max_abs_tension_delta_n, rel=REL_TOL
        )
        assert list(ca.transitions) == list(cb.transitions)
        assert ca.mode == cb.mode
        la, lb = a.last_command, b.last_command
        assert la is not None and lb is not None
        assert la.stamp_s == lb.stamp_s and la.mode == lb.mode and la.limited == lb.limited
        for f in ("ram_displacement_m", "ram_velocity_mps", "dither_m"):
            assert getattr(lb, f) == pytest.approx(getattr(la, f), rel=REL_TOL, abs=1e-15), f
        assert cb.servo.s == pytest.approx(ca.servo.s, rel=REL_TOL, abs=1e-15)


@pytest.mark.parametrize("name", ["sitka", "flexible"])
def test_acceleration_law_block_equals_step(name: str) -> None:
    """(a) eps 0.1, tau 10 at 45 m/s: no limit acts, the blocks take all but the start."""
    b = load_bridge(name)
    r1, r2, y1, y2, t1, t2 = _pair(b, 45.0, 30.0, seed=3, warmup_s=5.0)
    _assert_agree(r1, r2, y1, y2)
    _assert_same_tendons(t1, t2)
    assert r2.block_samples >= r2.steps - 10


def test_velocity_law_block_equals_step() -> None:
    """(b) velocity feedback on Bridge 2."""
    b = load_bridge("flexible")
    r1, r2, y1, y2, t1, t2 = _pair(
        b, 45.0, 30.0, sensor="velocity", eps=1.0, tau=1.0, seed=4, warmup_s=5.0
    )
    _assert_agree(r1, r2, y1, y2)
    _assert_same_tendons(t1, t2)


@pytest.mark.parametrize(
    "law,limit",
    [
        ({"sensor": "acceleration", "eps": 0.1, "tau": 10.0, "velocity_mps": 0.02}, "velocity"),
        ({"sensor": "acceleration", "eps": 0.1, "tau": 10.0, "stroke_m": 0.006}, "stroke"),
        ({"sensor": "displacement", "eps": 1.0, "tau": -2.8, "slack_fraction": 0.1}, "slack"),
    ],
)
def test_limits_hand_over_to_the_step_engine(law: dict[str, Any], limit: str) -> None:
    """(c) a limit acts: the block stops before it, the step engine takes it, blocks resume."""
    b = load_bridge("flexible")
    r1, r2, y1, y2, t1, t2 = _pair(
        b, 45.0, 30.0, tendons=lambda: simulator_tendons(_stay(b, **law)), seed=5
    )
    acted = sum(t.controller.stats.limited[limit] for t in t1)
    assert acted > 0, f"the {limit} limit should have acted"
    assert 0 < r2.block_samples < r2.steps - 20
    _assert_agree(r1, r2, y1, y2)
    _assert_same_tendons(t1, t2)


def test_dither_block_equals_step() -> None:
    """(d) the default probe dither on, through its fade-in."""
    b = load_bridge("flexible")
    r1, r2, y1, y2, t1, t2 = _pair(b, 45.0, 25.0, dither=True, seed=6, warmup_s=2.0)
    _assert_agree(r1, r2, y1, y2)
    _assert_same_tendons(t1, t2)
    assert max(abs(t.last_command.dither_m) for t in t2 if t.last_command) > 0.0


def test_storm_schedule_block_equals_step() -> None:
    """A rising wind: a closed-loop system per quantized wind, blocks across their runs."""
    from bridge_plant.wind import WindSchedule

    b = load_bridge("flexible")
    sched = WindSchedule((0.0, 20.0), (40.0, 44.0))
    r1, r2, y1, y2, t1, t2 = _pair(b, sched, 20.0, seed=7)  # type: ignore[arg-type]
    _assert_agree(r1, r2, y1, y2)
    _assert_same_tendons(t1, t2)


@pytest.mark.parametrize(
    "kw,reason",
    [
        ({"tendon_kind": "ideal"}, "ideal tendons"),
        ({"sensor_noise": SensorNoiseConfig.typical()}, "sensor noise"),
        ({"on_sample": lambda *a: None}, "on_sample hook"),
    ],
)
def test_cases_the_block_cannot_do_run_the_step_engine(kw: dict[str, Any], reason: str) -> None:
    """auto (and block, but for on_sample, which it refuses) fall back to step, bit for bit."""
    b = load_bridge("sitka")
    args = {"sensor": "acceleration", "seed": 2, "rate_hz": 100.0, "record": True, **kw}
    ref, rec_ref = run_simulation(b, 45.0, 3.0, engine="step", **args)
    res, rec = run_simulation(b, 45.0, 3.0, engine="auto", **args)
    assert res.engine == "step" and res.block_samples == 0, reason
    assert res.sigma_z_m == ref.sigma_z_m and res.mean_power_w == ref.mean_power_w
    assert rec is not None and rec_ref is not None
    assert np.array_equal(rec["y"], rec_ref["y"])
    if "on_sample" in kw:
        with pytest.raises(ValueError, match="on_sample"):
            run_simulation(b, 45.0, 3.0, engine="block", **args)
    else:
        blk, _ = run_simulation(b, 45.0, 3.0, engine="block", **args)
        assert blk.engine == "step"


def test_custom_tendon_models_run_the_step_engine() -> None:
    class Fixed:
        passive = False

        def update(self, *a: Any) -> float:
            return 0.001

    res, _ = run_simulation(load_bridge("sitka"), 45.0, 1.0, tendons=[Fixed() for _ in range(4)])
    assert res.engine == "step" and res.tendon == "custom"


def test_auto_runs_the_block_engine_for_controller_tendons() -> None:
    res, _ = run_simulation(load_bridge("sitka"), 45.0, 2.0, sensor="acceleration", seed=1)
    assert res.engine == "block" and res.block_samples > 0


def test_linear_step_is_the_servo_step() -> None:
    """DiscreteServo.linear_step's coefficients reproduce DiscreteServo.step (both holds)."""
    rng = np.random.default_rng(0)
    for hold in ("foh", "zoh"):
        servo = DiscreteServo(0.57, 0.31, hold)
        servo.start(0.2)
        s, u_prev = servo.s, 0.2
        for u in rng.normal(size=50):
            a, cp, cn = servo.linear_step(0.005)
            expect = a * s + cp * u_prev + cn * u
            s = servo.step(0.005, float(u))
            assert s == pytest.approx(expect, rel=1e-13, abs=1e-16)
            u_prev = float(u)


def test_block_stamps_are_the_adapters_stamps() -> None:
    t = np.arange(100000) / 200.0 + 1234.0
    ns = SimulatorTendon.stamps_ns(t)
    assert [int(v) for v in ns[::997]] == [s_to_stamp_ns(float(v)) for v in t[::997]]

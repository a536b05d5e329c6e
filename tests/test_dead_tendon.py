"""A tendon that dies is known within its liveliness lease: with the lockstep plant in this
process and the four tendons in processes of their own, a_left's process is killed (SIGKILL)
two simulated seconds in. The plant learns it in well under a second (no 2 s command timeout),
goes on without it, and a_left's ram returns smoothly to neutral through its guard; the other
three tendons keep control; the plant lists the lost tendon with its time."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from types import SimpleNamespace

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from bridge_graph.contract import CABLES, COMMAND_LEASE_S
from bridge_plant.bridge import load_bridge
from bridge_plant.plant_node import PlantNode
from bridge_plant.ram_guard import GuardMode

pytestmark = pytest.mark.ros
RATE, DURATION_S, KILL_AT_S = 100.0, 6.0, 2.0


def start_tendon(cable: str, omega_f: float) -> subprocess.Popen:
    args = [sys.executable, "-m", "bridge_controller.tendon_node", "--ros-args"]
    args += ["-r", f"__node:=tendon_{cable}"]
    for p in (
        f"cable:={cable}",
        "use_sim_time:=true",
        "auto_activate:=true",
        "sensor:=velocity",
        "eps:=0.5",
        "tau:=0.3",
        f"omega_f_radps:={omega_f!r}",
    ):
        args += ["-p", p]
    return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def test_a_killed_tendon_is_known_at_once_and_its_ram_goes_to_neutral() -> None:
    bridge = load_bridge("flexible")
    procs = {c: start_tendon(c, bridge.omega_f_radps) for c in CABLES}
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    plant = None
    try:
        plant = PlantNode(
            context=ctx,
            parameter_overrides=[
                Parameter("preset", value="flexible"),
                Parameter("rate_hz", value=RATE),
                Parameter("wind_mps", value=40.0),
                Parameter("duration_s", value=DURATION_S),
                Parameter("startup_wait_s", value=60.0),
                Parameter("command_timeout_s", value=2.0),
            ],
        )
        applied: dict[str, list[float]] = {c: [] for c in CABLES}
        wall: list[float] = []
        step = plant.plant.step

        def recording_step(ram: dict[str, float]) -> bool:
            wall.append(time.monotonic())
            for c in CABLES:
                applied[c].append(ram[c])
            return step(ram)

        plant.plant.step = recording_step
        ex.add_node(plant)
        plant.start()
        killed_at = None
        deadline = time.monotonic() + 180
        while not plant.finished and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.02)
            # with every tendon lost (their leases lapse while the plant waits for the dead one,
            # if a starved machine delays its next sample) the plant free-runs: its spinner
            # steps it, as the plant's own main does (nothing while it waits for tendons)
            plant.free_run_batch()
            if killed_at is None and plant.plant.t_s >= KILL_AT_S:
                procs["a_left"].send_signal(signal.SIGKILL)
                killed_at = len(wall)
        assert plant.finished and plant.exit_code == 0 and killed_at is not None
        # a_left is lost at the kill; a tendon process starved of CPU for longer than the lease
        # (on a loaded machine) may be reported lost before it too, and recovers
        lost_at = [t for t, c in plant.lost if c == "a_left" and t >= KILL_AT_S]
        assert len(lost_at) == 1
        assert plant.timeouts["a_left"] == 0  # known from its lease, not from a timeout
        gaps = [b - a for a, b in zip(wall[killed_at - 1 :], wall[killed_at:], strict=False)]
        assert max(gaps) < 2 * COMMAND_LEASE_S + 0.3, max(gaps)  # well under a second
        a = applied["a_left"]
        guard = plant.guard["a_left"]
        assert a[-1] == 0.0 and guard.mode is GuardMode.NEUTRAL
        assert all(abs(y - x) <= guard.max_step_m for x, y in zip(a, a[1:], strict=False))
        assert any(abs(x) > 1e-4 for x in a[:killed_at])  # it was controlling before
        for c in ("a_right", "b_left", "b_right"):
            assert plant.guard[c].mode is GuardMode.FOLLOW  # in control at the end
            assert any(abs(x) > 1e-4 for x in applied[c][killed_at:])  # still controlling
        # once the run is over, tendons that go with the graph are not reported lost
        n_lost = len(plant.lost)
        plant._on_liveliness("b_left", SimpleNamespace(alive_count=0))
        assert len(plant.lost) == n_lost and plant.guard["b_left"].mode is GuardMode.FOLLOW
    finally:
        if plant is not None:
            ex.remove_node(plant)
            plant.destroy_node()
        ex.shutdown()
        rclpy.shutdown(context=ctx)
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in procs.values():
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()

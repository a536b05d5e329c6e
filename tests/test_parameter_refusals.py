"""No ignored input on a node's command line: a parameter the node does not have is refused at
start with the nearest valid names (ROS alone would ignore it), and every value is checked at
start as it is on a later change; each refusal says what was wrong, in one line, exit code 2."""

from __future__ import annotations

import subprocess
import sys

import pytest

pytestmark = pytest.mark.ros


def run_node(module: str, *params: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    args = [sys.executable, "-m", module, "--ros-args"]
    for p in params:
        args += ["-p", p]
    return subprocess.run(args, capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize(
    "module, param, needle",
    [
        (
            "bridge_controller.tendon_node",
            "taux:=-50.0",
            "tendon has no parameter 'taux'; did you mean 'tau'",
        ),
        (
            "bridge_controller.tendon_node",
            "imu_sign:=0.5",
            "imu_sign=0.5: expected one of -1.0, 1.0",
        ),
        (
            "bridge_controller.tendon_node",
            "imu_sign:=0.0",
            "imu_sign=0.0: expected one of -1.0, 1.0",
        ),
        ("bridge_controller.tendon_node", "input_topic:='bad topic!!'", "invalid topic name"),
        (
            "bridge_plant.plant_node",
            "presett:=sitka",
            "plant has no parameter 'presett'; did you mean 'preset'",
        ),
        ("bridge_monitor.monitor_node", "window:=60.0", "monitor has no parameter 'window'"),
        (
            "bridge_controller.supervisor_node",
            "activate_above:=30.0",
            "supervisor has no parameter",
        ),
    ],
)
def test_bad_node_parameters_are_refused_in_one_line(module: str, param: str, needle: str) -> None:
    out = run_node(module, param)
    assert out.returncode == 2, out.stdout + out.stderr
    lines = [ln for ln in out.stderr.splitlines() if ln.strip() and not ln.startswith("[")]
    assert len(lines) == 1 and needle in lines[0], out.stderr
    assert "Traceback" not in out.stderr and "None" not in lines[0]

"""Every node's executable spins the EventsExecutor by default and stops cleanly.

Each node (plant, tendon, supervisor, monitor, live view) is started as `ros2 run` starts it,
with BRIDGE_EXECUTOR unset. Once it is on the graph it gets SIGINT (Ctrl-C) or SIGTERM (what
a process manager sends) and must end within STOP_S with exit code 0 and no traceback. The
tendon is first driven through its lifecycle (configure, activate, deactivate, activate) from
this process while it spins. An unknown BRIDGE_EXECUTOR is refused in one line.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time

import pytest

from bridge_bringup.runner import executable_path
from bridge_graph.spinning import EXECUTOR_ENV

pytestmark = pytest.mark.ros
#: How long a node may take to stop after the signal, s.
STOP_S = 3.0
#: How long a node may take to appear on the graph, s.
START_S = 30.0
NODES = {
    "plant": ("bridge_plant", "plant", ["-p", "clock_mode:=realtime", "-p", "duration_s:=0.0"]),
    "tendon_a_left": (
        "bridge_controller", "tendon", ["-p", "cable:=a_left", "-p", "auto_configure:=false"],
    ),
    "supervisor": ("bridge_controller", "supervisor", []),
    "monitor": ("bridge_monitor", "monitor", ["-p", "bridge:=flexible"]),
    "live": ("bridge_monitor", "live", ["-p", "port:=0", "-p", "page_port:=-1"]),
}  # fmt: skip


def node_name(name: str) -> str:
    """The node's name in this test: unique to this process, so that a node of the same name
    elsewhere in the domain is never taken for it."""
    return f"{name}_stop_{os.getpid()}"


def start(name: str) -> subprocess.Popen[str]:
    package, exe, params = NODES[name]
    env = {k: v for k, v in os.environ.items() if k != EXECUTOR_ENV}
    node = node_name(name)
    return subprocess.Popen(
        [str(executable_path(package, exe)), "--ros-args", "-r", f"__node:={node}", *params],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
    )  # fmt: skip


@pytest.fixture(scope="module")
def graph():
    """A node of this process that looks at the graph and calls lifecycle services."""
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("shutdown_probe", context=context)
    yield node
    node.destroy_node()
    rclpy.try_shutdown(context=context)


def wait_on_graph(graph, name: str, proc: subprocess.Popen[str]) -> None:
    deadline = time.monotonic() + START_S
    while time.monotonic() < deadline:
        if name in {n for n, _ns in graph.get_node_names_and_namespaces()}:
            return
        if proc.poll() is not None:
            break
        time.sleep(0.1)
    proc.kill()
    out, _ = proc.communicate()
    pytest.fail(f"{name} did not join the graph (exit {proc.returncode}):\n{out}")


def stop_and_check(proc: subprocess.Popen[str], sig: signal.Signals) -> str:
    proc.send_signal(sig)
    t0 = time.monotonic()
    try:
        out, _ = proc.communicate(timeout=STOP_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        pytest.fail(f"still running {STOP_S:g} s after {sig.name}:\n{out[-2000:]}")
    assert proc.returncode == 0, f"exit {proc.returncode} after {sig.name}:\n{out[-2000:]}"
    assert "Traceback" not in out, out
    assert "executor: events" in out, out  # the default
    print(f"stopped {time.monotonic() - t0:.2f} s after {sig.name}")
    return out


def change_state(graph, node: str, transition: int) -> bool:
    from lifecycle_msgs.srv import ChangeState
    from rclpy.executors import SingleThreadedExecutor

    client = graph.create_client(ChangeState, f"/{node}/change_state")
    try:
        assert client.wait_for_service(timeout_sec=10.0)
        request = ChangeState.Request()
        request.transition.id = transition
        future = client.call_async(request)
        executor = SingleThreadedExecutor(context=graph.context)
        executor.add_node(graph)
        try:
            executor.spin_until_future_complete(future, timeout_sec=10.0)
        finally:
            executor.remove_node(graph)
            executor.shutdown()
        assert future.done(), f"no answer to transition {transition}"
        return bool(future.result().success)
    finally:
        graph.destroy_client(client)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["sigint", "sigterm"])
@pytest.mark.parametrize("name", ["plant", "supervisor", "monitor", "live"])
def test_a_node_stops_at_once_on_a_signal(graph, name: str, sig: signal.Signals) -> None:
    proc = start(name)
    wait_on_graph(graph, node_name(name), proc)
    time.sleep(0.5)  # spinning, timers running
    stop_and_check(proc, sig)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["sigint", "sigterm"])
def test_a_tendon_takes_lifecycle_transitions_and_stops_on_a_signal(
    graph, sig: signal.Signals
) -> None:
    from lifecycle_msgs.msg import Transition

    proc = start("tendon_a_left")
    wait_on_graph(graph, node_name("tendon_a_left"), proc)
    for transition in (
        Transition.TRANSITION_CONFIGURE,
        Transition.TRANSITION_ACTIVATE,
        Transition.TRANSITION_DEACTIVATE,
        Transition.TRANSITION_ACTIVATE,
    ):
        assert change_state(graph, node_name("tendon_a_left"), transition), transition
    stop_and_check(proc, sig)


def test_an_unknown_executor_is_refused_in_one_line() -> None:
    package, exe, params = NODES["monitor"]
    out = subprocess.run(
        [str(executable_path(package, exe)), "--ros-args", *params],
        capture_output=True, text=True, timeout=60,
        env={**os.environ, EXECUTOR_ENV: "multi_threaded"},
    )  # fmt: skip
    assert out.returncode == 2, out
    assert out.stderr.strip() == (
        f"monitor: {EXECUTOR_ENV}='multi_threaded': choose one of events, single_threaded"
    ), out.stderr

"""How the nodes spin (bridge_graph.spinning): the executor chosen by BRIDGE_EXECUTOR, why a
node never calls EventsExecutor.spin(), and a node destroyed while the others go on."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time

import pytest

from bridge_graph import spinning

pytestmark = pytest.mark.ros

#: A child that spins the EventsExecutor with spin() and shuts the context down from a second
#: thread after 1 s, as rclpy's own SIGINT handler would; it prints when shutdown() returns.
HANG = textwrap.dedent("""\
    import threading, time
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("spin_hang_probe")
    node.create_timer(0.01, lambda: None)
    ex = EventsExecutor()
    ex.add_node(node)
    def stop():
        time.sleep(1.0)
        print("shutting down", flush=True)
        rclpy.shutdown()
        print("shutdown returned", flush=True)
    threading.Thread(target=stop, daemon=True).start()
    ex.spin()
    print("spin returned", flush=True)
""")


def test_the_executor_is_chosen_by_the_environment() -> None:
    assert spinning.executor_kind({}) == "events"
    assert spinning.executor_kind({spinning.EXECUTOR_ENV: "single_threaded"}) == "single_threaded"
    with pytest.raises(ValueError, match="BRIDGE_EXECUTOR='multi': choose one of events, single"):
        spinning.executor_kind({spinning.EXECUTOR_ENV: "multi"})


def test_events_executor_spin_never_returns_once_the_context_shuts_down() -> None:
    """The reason the nodes spin with spin_once and shut the context down last: in this rclpy,
    Context.shutdown() blocks in the EventsExecutor's wake() while a thread is inside spin(),
    and spin() does not return (the child is killed after 6 s). If this starts to fail, rclpy
    fixed it, and bridge_graph.spinning's account should say so."""
    child = subprocess.Popen(
        [sys.executable, "-c", HANG], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    try:
        out, _ = child.communicate(timeout=6.0)
        hung = False
    except subprocess.TimeoutExpired:
        child.kill()
        out, _ = child.communicate()
        hung = True
    assert "shutting down" in out, out
    assert hung and "shutdown returned" not in out and "spin returned" not in out, out


@pytest.mark.parametrize("kind", spinning.EXECUTORS)
@pytest.mark.parametrize("removed_first", [True, False])
def test_a_node_destroyed_from_a_callback_leaves_the_others_spinning(
    kind: str, removed_first: bool
) -> None:
    import rclpy
    from std_msgs.msg import Float64

    context = rclpy.Context()
    spinning.init([], context=context)
    talker = rclpy.create_node("talker", context=context)
    doomed = rclpy.create_node("doomed", context=context)
    heard = {"doomed": 0, "talker": 0}
    pub = talker.create_publisher(Float64, "spin_probe", 10)
    doomed.create_subscription(Float64, "spin_probe", lambda m: heard.__setitem__("doomed", 1), 10)
    talker.create_subscription(
        Float64, "spin_probe", lambda m: heard.__setitem__("talker", heard["talker"] + 1), 10
    )
    executor = spinning.make_executor(kind, context=context)
    executor.add_node(talker)
    executor.add_node(doomed)
    ticks = {"n": 0, "destroyed_at": 0}

    def tick() -> None:
        pub.publish(Float64(data=1.0))
        ticks["n"] += 1
        if ticks["n"] == 20:
            if removed_first:
                executor.remove_node(doomed)
            doomed.destroy_node()
            ticks["destroyed_at"] = heard["talker"]

    talker.create_timer(0.005, tick)
    stop = spinning.StopRequest()
    end = time.monotonic() + 1.0
    try:
        spinning.spin(executor, stop, done=lambda: time.monotonic() > end, context=context)
    finally:
        spinning.close(executor, [talker], context=context)
    assert ticks["destroyed_at"] > 0
    assert heard["talker"] > ticks["destroyed_at"] + 20, (heard, ticks)  # the others went on

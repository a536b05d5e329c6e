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


#: A child that runs EventsExecutor.spin_until_future_complete in one of the two ways Batches
#: does not: "busy" (a never-done future, a 0.02 s timeout, a subscription that answers itself)
#: and "idle" (a future that a 0.02 s timer completes, no timeout, nothing else happening). It
#: prints "returned" if the call comes back.
SPIN_UNTIL = textwrap.dedent("""\
    import sys
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions
    from rclpy.task import Future
    from std_msgs.msg import Float64
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("spin_until_probe")
    ex = EventsExecutor()
    future = Future()
    if sys.argv[1] == "busy":
        pub = node.create_publisher(Float64, "spin_until_probe", 10)
        node.create_subscription(
            Float64, "spin_until_probe", lambda m: pub.publish(Float64(data=1.0)), 10
        )
        ex.add_node(node)
        pub.publish(Float64(data=1.0))
        ex.spin_until_future_complete(future, timeout_sec=0.02)
    else:
        node.create_timer(0.02, lambda: future.done() or future.set_result(None))
        ex.add_node(node)
        ex.spin_until_future_complete(future)
    print("returned", flush=True)
""")


@pytest.mark.parametrize("case", ["busy", "idle"])
def test_events_executor_spin_until_future_complete_needs_a_timer_and_a_timeout(
    case: str,
) -> None:
    """Why Batches gives spin_until_future_complete both a timer-completed future and a
    timeout: with either alone the call did not come back here (the child is killed after
    3 s). If this starts to fail, rclpy changed, and Batches' docstring should say so."""
    child = subprocess.Popen(
        [sys.executable, "-c", SPIN_UNTIL, case],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        out, _ = child.communicate(timeout=3.0)
    except subprocess.TimeoutExpired:
        child.kill()
        out, _ = child.communicate()
    assert "returned" not in out, out


@pytest.mark.parametrize("kind", spinning.EXECUTORS)
def test_batches_end_on_time_idle_and_busy(kind: str) -> None:
    """A batch comes back after about its period, with nothing to do and with a subscription
    that keeps answering itself (which it runs many times within the batch)."""
    import rclpy
    from std_msgs.msg import Float64

    context = rclpy.Context()
    spinning.init([], context=context)
    node = rclpy.create_node("batch_probe", context=context)
    executor = spinning.make_executor(kind, context=context)
    executor.add_node(node)
    batches = spinning.Batches(executor, node, 0.05)
    heard = {"n": 0}
    try:
        idle = []
        for _ in range(3):
            start = time.monotonic()
            batches.spin()
            idle.append(time.monotonic() - start)
        pub = node.create_publisher(Float64, "batch_probe", 10)

        def answer(_msg: object) -> None:
            heard["n"] += 1
            pub.publish(Float64(data=1.0))

        node.create_subscription(Float64, "batch_probe", answer, 10)
        time.sleep(0.1)
        pub.publish(Float64(data=1.0))
        busy = []
        for _ in range(3):
            start = time.monotonic()
            batches.spin()
            busy.append(time.monotonic() - start)
        batches.destroy()
    finally:
        spinning.close(executor, [node], context=context)
    # generous bounds: a loaded test machine delays a timer, never by seconds. A batch ends at
    # the timer or at the call's own timeout, both a period on, so one may end just after it
    # starts (the timer firing right after the timeout ended the batch before): idle batches
    # do not return at once, but three take about two periods or more, not each one period
    assert all(t < 1.0 for t in idle) and sum(idle) > 1.4 * 0.05, idle
    assert all(t < 1.0 for t in busy), busy
    assert heard["n"] > 30, heard
    with pytest.raises(ValueError, match="batch period must be > 0 s"):
        spinning.Batches(executor, node, 0.0)

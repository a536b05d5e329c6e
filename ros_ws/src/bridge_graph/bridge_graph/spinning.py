"""How the graph's nodes spin: the EventsExecutor by default, stopped by a flag, shut down last.

Every node's ``main()`` (and the node group of a single-process scenario) uses this module, which
imports rclpy (the plain modules never import it).

- **Executor.** rclpy's EventsExecutor (``rclpy.experimental``) by default: its round trip is
  several times shorter than the single-threaded executor's, whose wait set is rebuilt for every
  callback (BENCHMARKS.md). ``BRIDGE_EXECUTOR=single_threaded`` in the environment selects the
  single-threaded one; anything else is refused with the choices.
- **Never ``spin()``, and the context shut down only after the loop.** With rclpy 7.1.5, a
  thread inside ``EventsExecutor.spin()`` never returns once the context shuts down:
  ``Context.shutdown()`` calls the executor's ``wake()`` (registered with ``on_shutdown``) while
  holding the context, and ``wake()`` waits for the spinning thread, which waits for it. rclpy's
  own signal handler shuts the context down on SIGINT and SIGTERM, so such a node hung on Ctrl-C
  and ignored SIGTERM; ``rclpy.shutdown()`` from a second thread hung the same way
  (bridge_graph/test/test_spinning.py shows both, each in a child process that is then killed).
  Here a node is spun with ``spin_once(timeout)`` in a loop (a node group: in batches of
  ``spin_until_future_complete``, `Batches`), rclpy's signal handler is off
  (`init`), SIGINT and SIGTERM only set a flag (`StopRequest`), and the executor, the nodes and
  then the context are shut down once no thread is inside the executor any more.
- The recorder (bridge_monitor record) alone stays on the single-threaded executor: its raw
  subscriptions' callbacks take the message info (publication sequence numbers for its loss
  count, reception stamps for the bag), and in rclpy 7.1.5 a callback with message info on the
  EventsExecutor fails with "SystemError: null argument to internal routine". In a node group
  it gets a single-threaded executor of its own, drained between the graph's callbacks.
- A loop node's ``realtime_priority`` parameter (plant, tendon) is applied to its own process
  by `enter_realtime` before it spins (bridge_graph.realtime: SCHED_FIFO for every thread).
- A node destroyed while others go on spinning (removed from the executor first, or not) is
  safe on both executors; the tests destroy one from inside another node's callback.
"""

from __future__ import annotations

import os
import signal
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from bridge_graph import realtime

#: The environment variable that selects the executor, and its values (the first the default).
EXECUTOR_ENV = "BRIDGE_EXECUTOR"
EXECUTORS = ("events", "single_threaded")
#: Longest wait of one spin_once, s: how soon a stop request is seen when nothing happens.
SPIN_TIMEOUT_S = 0.1


def executor_kind(env: Mapping[str, str] | None = None) -> str:
    """The executor chosen by BRIDGE_EXECUTOR (default "events"); ValueError naming the
    choices for any other value."""
    kind = (os.environ if env is None else env).get(EXECUTOR_ENV, "") or EXECUTORS[0]
    if kind not in EXECUTORS:
        raise ValueError(f"{EXECUTOR_ENV}={kind!r}: choose one of {', '.join(EXECUTORS)}")
    return kind


def make_executor(kind: str | None = None, context: rclpy.Context | None = None) -> Executor:
    """An executor of the given kind (default: executor_kind())."""
    kind = executor_kind() if kind is None else kind
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


class StopRequest:
    """Set by SIGINT or SIGTERM (the handlers `install` puts in place): the spin loop ends at
    its next turn, with no exception raised inside a callback."""

    def __init__(self) -> None:
        self.requested = False
        self.signal: int | None = None

    def handle(self, signum: int, frame: object) -> None:
        self.requested, self.signal = True, signum

    def install(self) -> StopRequest:
        signal.signal(signal.SIGINT, self.handle)
        signal.signal(signal.SIGTERM, self.handle)
        return self


def announce(node: Any, kind: str) -> None:
    """Log which executor spins the node (one INFO line at start)."""
    node.get_logger().info(f"executor: {kind} ({EXECUTOR_ENV} chooses: {', '.join(EXECUTORS)})")


def enter_realtime(node: Any) -> realtime.CpuGuard:
    """Apply the node's ``realtime_priority`` parameter (if it declares one) to its process
    (bridge_graph.realtime) and start its CPU guard (``realtime_cpu_limit``); log the outcome:
    INFO when applied, WARNING when refused, ERROR if the guard drops it. The guard's
    describe() is the scheduling in effect."""
    if not node.has_parameter(realtime.PARAMETER):
        return realtime.CpuGuard(realtime.Outcome(0, 0))
    outcome = realtime.enter_fifo(int(node.get_parameter(realtime.PARAMETER).value))
    limit = realtime.CPU_LIMIT_DEFAULT
    if node.has_parameter(realtime.CPU_LIMIT_PARAMETER):
        limit = float(node.get_parameter(realtime.CPU_LIMIT_PARAMETER).value)
    logger = node.get_logger()
    guard = realtime.CpuGuard(outcome, limit, on_drop=lambda why: logger.error(why))
    if outcome.refused:
        logger.warning(f"{realtime.PARAMETER}: {outcome.describe()}")
    elif outcome.applied:
        logger.info(f"scheduling: {outcome.describe()}, CPU limit {limit:g} of a core")
    return guard.start()


def init(args: Sequence[str] | None = None, context: rclpy.Context | None = None) -> None:
    """rclpy.init without rclpy's signal handler (see the module docstring)."""
    rclpy.init(
        args=list(args) if args is not None else None,
        context=context,
        signal_handler_options=SignalHandlerOptions.NO,
    )


def spin(
    executor: Executor,
    stop: StopRequest,
    done: Callable[[], bool] = lambda: False,
    timeout_s: float = SPIN_TIMEOUT_S,
    context: rclpy.Context | None = None,
) -> None:
    """spin_once until a stop is requested, done() is true or the context is shut down."""
    while not stop.requested and rclpy.ok(context=context) and not done():
        executor.spin_once(timeout_sec=timeout_s)


class Batches:
    """Spins an executor in batches of about ``period_s`` of wall time each.

    ``spin()`` is ``spin_until_future_complete`` on a future that a steady-clock timer on
    ``node`` completes every period_s: the executor runs the callbacks of a batch without a
    return to Python between them, which spin_once makes for every callback (on the
    EventsExecutor a callback then costs about a quarter less: 4.86 against 6.66 us in
    tests/benchmarks/bench_batches.py, BENCHMARKS.md "The node group's batches"). The context
    is never shut down inside a batch (the module docstring), and a stop request is seen at the
    end of the batch, at most period_s later. On the EventsExecutor of
    rclpy 7.1.5 spin_until_future_complete needs both: its timeout alone is looked at only when
    no callback is ready (a busy lockstep graph never returned from it), and without a timeout
    it ran no timer while the graph was idle (test_spinning has both cases).
    """

    def __init__(self, executor: Executor, node: Any, period_s: float) -> None:
        if not period_s > 0.0:
            raise ValueError(f"batch period must be > 0 s, got {period_s}")
        self.executor = executor
        self.node = node
        self.period_s = float(period_s)
        self._future: Future | None = None
        self._timer = node.create_timer(
            period_s, self._end_batch, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )

    def _end_batch(self) -> None:
        if self._future is not None and not self._future.done():
            self._future.set_result(None)

    def spin(self) -> None:
        """Run callbacks until the batch timer fires (wall s: period_s at most, after the
        callback running then)."""
        self._future = Future()
        self.executor.spin_until_future_complete(self._future, timeout_sec=self.period_s)
        self._future = None

    def destroy(self) -> None:
        """Remove the batch timer from its node."""
        self.node.destroy_timer(self._timer)


def close(executor: Executor, nodes: Sequence[Any], context: rclpy.Context | None = None) -> None:
    """After the loop: the executor, then the nodes, then the context."""
    executor.shutdown()
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown(context=context)

"""Back-pressure from a recorder: how far a lockstep plant may run ahead of the bag.

A lockstep graph runs as fast as its slowest node in the loop (the plant and the tendons); a
recorder in a process of its own is not in that loop, and one that takes fewer messages a
second than the graph publishes falls behind until its subscription queues overflow and the bag
misses messages. A recorder started with ``--progress`` (bridge_monitor record) publishes the
stamp of the latest deck sample it has written (contract.RECORDER_PROGRESS_TOPIC); the plant
then publishes sample k only while k minus the last sample written is at most
``max_lag_samples``, and waits for the recorder otherwise. The recorder's queues are far deeper
(bridge_monitor.recorder_node.DEFAULT_DEPTH messages a topic) than the lag allowed, and every
topic of a lockstep step gets one message, so none overflows.

No wait lasts longer than ``keepalive_s``: the plant then publishes one sample and waits again.
The tendons' answers to it keep their commands' liveliness, which lapses after the command
lease (contract.COMMAND_LEASE_S, 0.5 s) without a message and would take their rams to
neutral (where the commands carry the lease: not in a node group that holds the tendons);
the lag grows by one sample a keepalive, far inside the recorder's queues. A recorder
that reports no progress for ``timeout_s`` while the plant waits is not waited for until it
reports progress again (the run goes on, the bag may miss messages): counted in ``timeouts``
and reported by the plant's /diagnostics (WARN). A plant whose graph has no
recorder reporting progress never waits (the node checks that a publisher is there).

Plain module: no ROS import.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class RecorderPacing:
    """The plant's side of the back-pressure (sample indices, wall times in s).

    max_lag_samples: the most samples the plant may publish beyond the last one written (0:
    never wait); timeout_s: how long the plant waits for a recorder that writes nothing new
    (wall s); keepalive_s: the longest single wait (wall s).
    """

    max_lag_samples: int
    timeout_s: float
    keepalive_s: float = 0.2
    #: index of the latest deck sample the recorder has written (-1: none yet)
    written: int = -1
    #: waits begun, wall time spent waiting (s), samples published at keepalive_s, waits
    #: given up after timeout_s
    waits: int = 0
    waited_s: float = 0.0
    keepalives: int = 0
    timeouts: int = 0
    _since: float | None = None
    #: wall time of the latest progress (or of the first wait since): timeout_s counts from it
    _progress_at: float | None = None
    #: after a timeout: not waited for until the recorder reports progress again
    _suspended: bool = False

    def __post_init__(self) -> None:
        if self.max_lag_samples < 0:
            raise ValueError(f"max_lag_samples must be >= 0, got {self.max_lag_samples}")
        if not self.timeout_s > 0.0:
            raise ValueError(f"timeout_s must be > 0 s, got {self.timeout_s}")
        if not self.keepalive_s > 0.0:
            raise ValueError(f"keepalive_s must be > 0 s, got {self.keepalive_s}")

    @property
    def enabled(self) -> bool:
        """False when the plant is never to wait (max_lag_samples 0)."""
        return self.max_lag_samples > 0

    @property
    def waiting(self) -> bool:
        """True between begin_wait and end_wait."""
        return self._since is not None

    def progress(self, written_index: int, now_s: float) -> None:
        """The recorder has written the deck sample of this index, reported at now_s (wall s;
        older reports are ignored: the latest counts)."""
        if int(written_index) > self.written:
            self.written = int(written_index)
            self._suspended = False
            self._progress_at = now_s

    def lag(self, next_index: int) -> int:
        """Samples the recorder is behind once sample next_index is published."""
        return int(next_index) - self.written

    def ahead(self, next_index: int) -> bool:
        """True if publishing sample next_index would put the plant more than max_lag_samples
        ahead of the bag (always False when disabled)."""
        return self.enabled and not self._suspended and self.lag(next_index) > self.max_lag_samples

    def begin_wait(self, now_s: float) -> None:
        """The plant holds its next sample back from now (wall s)."""
        if self._since is None:
            self._since = now_s
            self.waits += 1
            if self._progress_at is None:
                self._progress_at = now_s

    def end_wait(self, now_s: float, timed_out: bool = False, keepalive: bool = False) -> None:
        """The wait is over: the recorder caught up, or is gone, or timed_out (then it is not
        waited for until its next progress report), or a keepalive sample goes out."""
        if self._since is None:
            return
        self.waited_s += max(0.0, now_s - self._since)
        self._since = None
        if timed_out:
            self.timeouts += 1
            self._suspended = True
        elif keepalive:
            self.keepalives += 1

    def expired(self, now_s: float) -> bool:
        """True while waiting once the recorder has reported no progress for timeout_s."""
        ref = self._progress_at
        return self._since is not None and ref is not None and now_s - ref >= self.timeout_s

    def keepalive_due(self, now_s: float) -> bool:
        """True once the current wait has lasted keepalive_s."""
        return self._since is not None and now_s - self._since >= self.keepalive_s

    def values(self, next_index: int) -> dict[str, str]:
        """The /diagnostics keys: recorder_lag_samples (behind the latest sample published;
        empty before the recorder's first report), recorder_waits, recorder_wait_s,
        recorder_keepalives, recorder_timeouts."""
        return {
            "recorder_lag_samples": "" if self.written < 0 else str(self.lag(next_index)),
            "recorder_waits": str(self.waits),
            "recorder_wait_s": f"{self.waited_s:.3f}",
            "recorder_keepalives": str(self.keepalives),
            "recorder_timeouts": str(self.timeouts),
        }

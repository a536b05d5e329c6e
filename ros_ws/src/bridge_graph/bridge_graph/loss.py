"""Counting lost messages from the gaps in a stream's sequence (plain Python, no rclpy).

A subscription with a keep-last queue or best-effort delivery can drop messages without telling
its callback: Fast DDS raises no message-lost event when a keep-last history overwrites an
unread sample (measured: 0 events for 9984 of 10000 samples dropped). What the receiver can see
is the gap in a sequence that the sender numbers without holes:

- the sample index of a fixed-rate stream, ``k = round(stamp * rate)`` (contract.sample_index):
  the plant stamps sample k at exactly k / rate, and a tendon answers each sample with its
  stamp, so both directions of the control loop are numbered by their stamps;
- the middleware's publication sequence number (rmw message info), which the recorder has on
  every topic with one publisher.

:class:`SequenceGaps` counts the messages missing between the first and the last one received;
what was lost before the first or after the last is not seen. A sequence that goes back (a
publisher that restarted, a re-synchronized clock) starts a new count without a loss.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from bridge_graph.contract import sample_index


@dataclass
class SequenceGaps:
    """Received and lost message counts of one stream from its sequence numbers."""

    received: int = 0
    lost: int = 0
    restarts: int = 0  # the sequence went back: a new publisher or a re-synchronized clock
    repeated: int = 0  # the same number twice (a duplicate, not a loss)
    last: int | None = None

    def observe(self, seq: int) -> int:
        """Count one received message numbered `seq`; returns how many were lost just before."""
        self.received += 1
        last, self.last = self.last, seq
        if last is None:
            return 0
        if seq == last:
            self.repeated += 1
            return 0
        if seq < last:
            self.restarts += 1
            return 0
        missing = seq - last - 1
        self.lost += missing
        return missing

    def restart(self) -> None:
        """Forget the last number: the next message starts a new count (no loss)."""
        self.last = None

    @property
    def lost_fraction(self) -> float:
        """Lost / (received + lost); 0 when nothing was seen."""
        seen = self.received + self.lost
        return self.lost / seen if seen else 0.0


class StampGaps:
    """Lost samples of a fixed-rate stream, numbered by their stamps (ns).

    rate_hz > 0: a sample's number is contract.sample_index. rate_hz = 0: the period is the
    smallest positive stamp step seen so far (exact for the plant's stamps; a stream that
    loses its very first steps is under-counted until a one-period step has been seen).
    """

    def __init__(self, rate_hz: float = 0.0) -> None:
        self.rate_hz = rate_hz
        self.gaps = SequenceGaps()
        self._last_ns: int | None = None
        self._min_step_ns = 0

    @property
    def lost(self) -> int:
        return self.gaps.lost

    def observe(self, stamp_ns: int) -> int:
        """Count one received sample; returns how many were lost just before it."""
        if self.rate_hz > 0:
            return self.gaps.observe(sample_index(stamp_ns, self.rate_hz))
        last, self._last_ns = self._last_ns, stamp_ns
        prev = self.gaps.last
        if last is None or prev is None:
            return self.gaps.observe(0)
        if stamp_ns <= last:  # a repeated stamp, or the stream went back: no loss
            return self.gaps.observe(prev if stamp_ns == last else prev - 1)
        step = stamp_ns - last
        if not self._min_step_ns or step < self._min_step_ns:
            self._min_step_ns = step
        return self.gaps.observe(prev + max(1, round(step / self._min_step_ns)))

    def observe_run(
        self, stamps_ns: Sequence[int], step_range_ns: tuple[int, int] | None = None
    ) -> int:
        """`observe` every stamp of an increasing run in order; returns the samples lost
        before them. Equal to the calls one by one; a regular run (every step within half a
        period of the smallest) is counted at once. step_range_ns: the smallest and largest
        step (ns) between the run's consecutive stamps, when the caller has them cheaper."""
        stamps = list(stamps_ns)
        head = 1 if self.rate_hz > 0 else 2
        lost = sum(self.observe(ns) for ns in stamps[:head])
        rest = stamps[head:]
        if not rest:
            return lost
        if step_range_ns is None:
            steps = [b - a for a, b in zip(stamps[head - 1 : -1], rest, strict=True)]
            step_range_ns = (min(steps), max(steps))
        if self.rate_hz > 0:
            prev = self.gaps.last
            regular = prev is not None and all(
                sample_index(ns, self.rate_hz) == prev + i for i, ns in enumerate(rest, start=1)
            )
        else:
            smallest = min(step_range_ns[0], self._min_step_ns or step_range_ns[0])
            regular = smallest > 0 and 2 * step_range_ns[1] < 3 * smallest
        if not regular:
            return lost + sum(self.observe(ns) for ns in rest)
        assert self.gaps.last is not None  # set by the head
        self.gaps.received += len(rest)
        self.gaps.last += len(rest)
        if self.rate_hz <= 0:
            self._last_ns = rest[-1]
            self._min_step_ns = smallest
        return lost

    def restart(self) -> None:
        """The stream's clock moved (re-synchronized): the next sample starts a new count."""
        self.gaps.restart()
        self._last_ns = None

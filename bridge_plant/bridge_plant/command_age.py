"""The histogram of the plant's command ages (sensor-to-ram latency), as /diagnostics carries it.

The plant node measures, for every tendon command it receives, the wall time from the
publication of the sample the command answers to the command's arrival (its "command age",
the sensor-to-ram latency; in lockstep the loop's round trip). Its diagnostics carry the
percentiles of the last seconds (bridge_plant.plant_status) and, from this module, a compact
histogram of every age since the node started, so that a bag of a deployed graph shows the
graph's own timing (bridge-report plots it).

Bins (fixed, so histograms of different runs and bags compare bin for bin): the edges
BIN_EDGES_MS are log-spaced, EDGES_PER_DECADE (5) per decade, from 10 ** FIRST_DECADE ms
(0.01 ms) to 10 ** LAST_DECADE ms (10 s): edge i = 10 ** (i / 5 - 2) ms, i = 0 .. 30. Bin 0
holds the ages below the first edge, bin i (1 .. 30) those in [edge i-1, edge i), bin 31 those
at or above the last edge: N_BINS = 32 counts in all.

Diagnostic key-value (one key, a string as diagnostic_msgs/KeyValue needs):
  HISTOGRAM_KEY = "command_age_histogram"  the counts, comma-separated, bin 0 first; trailing
                                           zero bins are left out (the value stays short)

Plain module: no ROS import.
"""

from __future__ import annotations

import bisect
from collections.abc import Mapping

import numpy as np

#: Bin edges per decade of the histogram.
EDGES_PER_DECADE = 5
#: Decades of the first and the last bin edge: 10 ** -2 ms (10 us) and 10 ** 4 ms (10 s).
FIRST_DECADE, LAST_DECADE = -2, 4
#: The bin edges, ms: 10 ** (i / EDGES_PER_DECADE + FIRST_DECADE), i = 0 .. 30.
BIN_EDGES_MS: tuple[float, ...] = tuple(
    10.0 ** (i / EDGES_PER_DECADE + FIRST_DECADE)
    for i in range(EDGES_PER_DECADE * (LAST_DECADE - FIRST_DECADE) + 1)
)
#: Number of counts of a histogram: under the first edge, between the edges, over the last.
N_BINS = len(BIN_EDGES_MS) + 1
#: The diagnostic key of the counts.
HISTOGRAM_KEY = "command_age_histogram"
#: The diagnostic keys of the percentiles (plant_status writes them, ms).
PERCENTILE_KEYS = ("command_age_p50_ms", "command_age_p99_ms", "command_age_max_ms")


def bin_index(age_ms: float) -> int:
    """The bin of an age (ms): 0 below the first edge, N_BINS - 1 at or above the last."""
    return bisect.bisect_right(BIN_EDGES_MS, age_ms)


class CommandAgeHistogram:
    """Counts of command ages since start in the fixed bins (O(1) per age, bounded size)."""

    def __init__(self) -> None:
        self.counts = [0] * N_BINS

    def add(self, age_s: float) -> None:
        """Count one command age (s)."""
        self.counts[bin_index(1e3 * age_s)] += 1

    @property
    def total(self) -> int:
        """Ages counted."""
        return sum(self.counts)

    def value(self) -> str:
        """The diagnostic value (see the module docstring): counts, trailing zeros left out."""
        last = max((i for i, n in enumerate(self.counts) if n), default=-1)
        return ",".join(str(n) for n in self.counts[: last + 1])


def parse_histogram(values: Mapping[str, str]) -> np.ndarray | None:
    """The counts (N_BINS ints) of a diagnostic status's key-values, or None when they have
    no histogram or one that does not fit these bins."""
    text = values.get(HISTOGRAM_KEY)
    if text is None:
        return None
    try:
        counts = [int(x) for x in text.split(",")] if text.strip() else []
    except ValueError:
        return None
    if len(counts) > N_BINS or any(n < 0 for n in counts):
        return None
    out = np.zeros(N_BINS, dtype=np.int64)
    out[: len(counts)] = counts
    return out


def parse_percentiles(values: Mapping[str, str]) -> tuple[float, float, float] | None:
    """(p50, p99, max) command age, ms, of a diagnostic status's key-values; None without."""
    try:
        p50, p99, top = (float(values[k]) for k in PERCENTILE_KEYS)
    except (KeyError, ValueError):
        return None
    return p50, p99, top

"""The command-age histogram of the plant's /diagnostics (bridge_plant.command_age): its fixed
bins, its counts, its key-value and the parse the report uses, and plant_status writing it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bridge_plant.bridge import load_bridge
from bridge_plant.command_age import (
    BIN_EDGES_MS,
    HISTOGRAM_KEY,
    N_BINS,
    CommandAgeHistogram,
    bin_index,
    parse_histogram,
    parse_percentiles,
)
from bridge_plant.plant_status import plant_status
from bridge_plant.timedomain import Plant


def test_bins_are_log_spaced_five_per_decade_from_10_us_to_10_s() -> None:
    edges = np.asarray(BIN_EDGES_MS)
    assert len(edges) == 31 and N_BINS == 32
    assert edges[0] == 0.01 and edges[10] == 1.0 and edges[-1] == 10_000.0
    ratio = edges[1:] / edges[:-1]
    assert np.allclose(ratio, 10 ** (1 / 5), rtol=1e-12)
    for i in range(0, 31, 5):  # the decades are exact: the bins of one decade line up
        assert edges[i] == 10.0 ** (i // 5 - 2)


@pytest.mark.parametrize(
    ("age_ms", "index"),
    [
        (0.0, 0),  # under the first edge
        (0.00999, 0),
        (0.01, 1),  # an edge belongs to the bin above it
        (0.012, 1),
        (1.0, 11),
        (2.5, 12),  # [10 ** 0.2, 10 ** 0.4) ms = [1.585, 2.512)
        (2.52, 13),
        (9_999.9, 30),
        (10_000.0, 31),  # at or over the last edge
        (1e9, 31),
    ],
)
def test_bin_index(age_ms: float, index: int) -> None:
    assert bin_index(age_ms) == index
    if 0 < index < N_BINS - 1:
        assert BIN_EDGES_MS[index - 1] <= age_ms < BIN_EDGES_MS[index]


def test_counts_value_and_parse_round_trip() -> None:
    hist = CommandAgeHistogram()
    assert hist.total == 0 and hist.value() == ""
    ages_s = [0.0005, 0.0021, 0.0021, 0.0042, 0.080, 12.0]
    for age in ages_s:
        hist.add(age)
    assert hist.total == len(ages_s)
    expected = np.zeros(N_BINS, dtype=int)
    for age in ages_s:
        expected[bin_index(1e3 * age)] += 1
    assert hist.counts == expected.tolist()
    assert hist.counts[-1] == 1  # 12 s: over the last edge
    text = hist.value()
    assert text == ",".join(str(n) for n in expected)  # the last bin is not empty here
    parsed = parse_histogram({HISTOGRAM_KEY: text})
    assert parsed is not None and parsed.tolist() == expected.tolist()
    # trailing empty bins are left out of the value and come back as zeros
    short = CommandAgeHistogram()
    short.add(0.001)
    assert short.value() == "0," * 10 + "0,1" and len(short.value().split(",")) == 12
    back = parse_histogram({HISTOGRAM_KEY: short.value()})
    assert back is not None and back.sum() == 1 and back[bin_index(1.0)] == 1


@pytest.mark.parametrize(
    "values",
    [{}, {HISTOGRAM_KEY: "1,x"}, {HISTOGRAM_KEY: "-1"}, {HISTOGRAM_KEY: ",".join(["1"] * 33)}],
)
def test_parse_refuses_what_is_not_a_histogram_of_these_bins(values: dict[str, str]) -> None:
    assert parse_histogram(values) is None


def test_parse_percentiles() -> None:
    values = {
        "command_age_p50_ms": "2.090",
        "command_age_p99_ms": "4.420",
        "command_age_max_ms": "9",
    }
    assert parse_percentiles(values) == (2.09, 4.42, 9.0)
    assert parse_percentiles({"command_age_p50_ms": "1"}) is None
    assert parse_percentiles({**values, "command_age_p99_ms": "n/a"}) is None


def test_plant_status_writes_the_histogram_with_the_percentiles() -> None:
    plant = Plant(load_bridge("flexible"), rate_hz=50.0, seed=1, wind=30.0)
    assert HISTOGRAM_KEY not in plant_status(plant, "in-process").values
    hist = CommandAgeHistogram()
    ages = [0.001, 0.002, 0.003, 0.5]
    for age in ages:
        hist.add(age)
    values = plant_status(plant, "realtime", latency_s=ages, age_histogram=hist).values
    assert values[HISTOGRAM_KEY] == hist.value()
    p50, p99, top = parse_percentiles(values) or (math.nan,) * 3
    assert p50 == pytest.approx(2.5) and top == pytest.approx(500.0)
    assert p99 == pytest.approx(1e3 * float(np.percentile(ages, 99)), abs=1e-3)
    # an empty histogram writes no key
    assert (
        HISTOGRAM_KEY
        not in plant_status(plant, "realtime", age_histogram=CommandAgeHistogram()).values
    )

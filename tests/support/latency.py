"""Figures of a realtime graph's run and of a ping-pong beside it (plain: numpy, no ROS).

The sensor-to-ram latency is the plant's own measurement, its command age (the figure behind
command_age_p50_ms, _p99_ms and _max_ms on its /diagnostics): wall time on the deck's clock from
the instant the plant samples its sensors (before it publishes the sample's seven messages) to
the instant its executor takes a tendon's command answering that sample's stamp, four a sample.
So it is a round trip deck -> anchorages -> deck, publishing, the tendons' work and both ends'
executors included; the ram applies the command at the plant's next tick (zero-order hold),
which it does not count. tests/support/recording_plant.py writes every age with its wall time.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from bridge_graph.contract import CABLES

#: Seconds left out after the loop closed (the first messages of each connection), as
#: tests/benchmarks/bench_graph.py leaves out its realtime runs' first second.
WARM_S = 1.0


def percentiles_us(samples_s: Sequence[float] | np.ndarray) -> dict[str, float]:
    """n, p50, p99, max and mean of samples in s, as us (empty: n only)."""
    a = np.asarray(samples_s, dtype=float) * 1e6
    if not a.size:
        return {"n": 0}
    return {
        "n": int(a.size),
        "p50_us": float(np.percentile(a, 50)),
        "p99_us": float(np.percentile(a, 99)),
        "max_us": float(a.max()),
        "mean_us": float(a.mean()),
    }


def loop_closed_at(record: Mapping[str, Any]) -> float | None:
    """When the loop closed: the wall time (time.monotonic, s) of the plant's first step with
    every tendon alive (its command publisher's liveliness), or None if none had."""
    return next((t for t, _k, r in record["steps"] if all(r[c][2] for c in CABLES)), None)


def latency_figures(
    record: Mapping[str, Any], rate_hz: float, warm_s: float = WARM_S
) -> dict[str, Any]:
    """From a recording plant's record: the sensor-to-ram latency (us) of the steady state, from
    `warm_s` after the loop closed to the run's end, and of the time before beside it; the
    missed ticks (timer ticks skipped because a tick came more than one period late) of both;
    the steady state's steps, commands matched (ages measured) against four a step, and the
    intervals between the plant's steps (us; the period is 1e6 / rate_hz)."""
    steps = record["steps"]
    closed = loop_closed_at(record)
    if closed is None:
        raise ValueError("the loop never closed: no step of the plant had every tendon alive")
    since = closed + warm_s
    ages = np.asarray(record["ages"], dtype=float).reshape(-1, 2)
    steady = ages[ages[:, 0] >= since, 1]
    before = ages[ages[:, 0] < since, 1]
    t = np.asarray([s[0] for s in steps])
    missed_before = max((m for tm, _k, m in record["missed"] if tm < since), default=0)
    n_steps = int((t >= since).sum())
    return {
        "rate_hz": rate_hz,
        "loop_closed_s": round(closed - t[0], 3),  # after the plant's first step
        "since": since,  # the steady state's start, time.monotonic(), s
        "warm_s": warm_s,
        "steady_s": round(float(t[-1] - since), 3),
        "steps": n_steps,
        "latency": percentiles_us(steady),
        "before": percentiles_us(before),
        "missed_steps": record["missed_steps"] - missed_before,
        "missed_before": missed_before,
        "commands_matched": int(steady.size),
        "commands_expected": len(CABLES) * n_steps,
        "tick_interval": percentiles_us(np.diff(t[t >= since])),
    }


def rtt_figures(ping: Mapping[str, Any], since: float | None = None) -> dict[str, Any]:
    """A ping-pong's round trips (us; udp_pingpong.py's or bench_graph's JSON), those sent at
    `since` (time.monotonic, s) or later where given, and its lost round trips."""
    rtt = np.asarray(ping["rtt_s"], dtype=float)
    if since is not None:
        rtt = rtt[np.asarray(ping["sent_at_s"], dtype=float) >= since]
    return {**percentiles_us(rtt), "lost": int(ping["lost"])}


def ratios(latency: Mapping[str, float], rtt: Mapping[str, float]) -> dict[str, float]:
    """The latency's p50 and p99 over the round trip's (nan where either is missing)."""
    return {
        q: latency.get(f"{q}_us", np.nan) / rtt.get(f"{q}_us", np.nan)
        if rtt.get(f"{q}_us")
        else float("nan")
        for q in ("p50", "p99")
    }


def thread_states(
    record: Mapping[str, Any], samples: Sequence[tuple[float, str, str]], longer_than_s: float
) -> dict[str, dict[str, int]]:
    """Where the plant's main thread was (realtime_hosts.ThreadSampler's samples) during its
    steps longer than `longer_than_s` and during the others, from the loop closed on: per
    "R" (running, or waiting for a CPU) or "S <kernel function>" (asleep there), how many
    samples, most first."""
    closed = loop_closed_at(record)
    t = np.asarray([s[0] for s in record["steps"]])
    t = t[t >= (closed if closed is not None else np.inf)]
    out: dict[str, dict[str, int]] = {"long": {}, "other": {}}
    for when, state, where in samples:
        i = int(np.searchsorted(t, when))
        if not 0 < i < t.size:
            continue
        kind = "long" if t[i] - t[i - 1] > longer_than_s else "other"
        key = state if state == "R" else f"{state} {where}"
        out[kind][key] = out[kind].get(key, 0) + 1
    return {k: dict(sorted(v.items(), key=lambda kv: -kv[1])) for k, v in out.items()}

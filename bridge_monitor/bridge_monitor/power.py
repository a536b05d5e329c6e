"""Control power drawn by the active tendons (thesis eq 132).

The power a ram delivers to its stay is P = -T dS/dt (W), with T the measured stay tension (N,
the full tension including the dead load T0) and dS/dt the ram velocity (m/s; S positive adds
tension, bridge_controller.servo). The window mean of P over all four tendons is the thesis's
average control power (eq 132). T0 dS/dt dominates the instantaneous power and sizes a real
pump although it averages to zero, so the RMS and the peak |P| are reported as well.

`PowerMonitor` keeps these over a sliding window at O(1) amortized cost per sample (running
sums from `SlidingWindowStats`, a monotonic deque for the sliding peak); `power_summary` is the
batch computation on arrays (offline analysis and the tests' reference).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from bridge_graph.contract import watts_to_hp
from bridge_monitor.running_stats import SlidingWindowStats


def instantaneous_power(tension_n: np.ndarray, ram_velocity_mps: np.ndarray) -> np.ndarray:
    """Instantaneous ram power -T dS/dt (W), elementwise."""
    result: np.ndarray = -np.asarray(tension_n, dtype=float) * np.asarray(
        ram_velocity_mps, dtype=float
    )
    return result


@dataclass(frozen=True)
class PowerStats:
    """Window statistics of the control power, per tendon and total (all in W).

    Arrays have one entry per tendon (order of `bridge_graph.contract.CABLES`); the totals are
    for the sum of the four instantaneous powers (total RMS and peak are those of the summed
    signal).
    """

    mean_w: np.ndarray
    rms_w: np.ndarray
    peak_w: np.ndarray
    total_mean_w: float
    total_rms_w: float
    total_peak_w: float
    count: int

    @property
    def total_mean_hp(self) -> float:
        """Average total control power (hp)."""
        return float(watts_to_hp(self.total_mean_w))

    @property
    def total_peak_hp(self) -> float:
        """Peak |total instantaneous power| in the window (hp)."""
        return float(watts_to_hp(self.total_peak_w))

    def as_dict(self) -> dict[str, Any]:
        """Plain-data form (lists and floats) for JSON output."""
        return {
            "mean_w": self.mean_w.tolist(),
            "rms_w": self.rms_w.tolist(),
            "peak_w": self.peak_w.tolist(),
            "total_mean_w": self.total_mean_w,
            "total_rms_w": self.total_rms_w,
            "total_peak_w": self.total_peak_w,
            "total_mean_hp": self.total_mean_hp,
            "count": self.count,
        }


def power_summary(tension_n: np.ndarray, ram_velocity_mps: np.ndarray) -> PowerStats:
    """Batch power statistics of arrays of shape (n_samples, n_tendons) (N and m/s)."""
    p = instantaneous_power(tension_n, ram_velocity_mps)
    if p.ndim == 1:
        p = p[:, None]
    total = p.sum(axis=1)
    return PowerStats(
        mean_w=p.mean(axis=0),
        rms_w=np.sqrt(np.mean(p * p, axis=0)),
        peak_w=np.max(np.abs(p), axis=0),
        total_mean_w=float(total.mean()),
        total_rms_w=float(np.sqrt(np.mean(total * total))),
        total_peak_w=float(np.max(np.abs(total))),
        count=int(p.shape[0]),
    )


class SlidingMax:
    """Maximum over a sliding time window ``(t_last - window_s, t_last]``, O(1) amortized."""

    def __init__(self, window_s: float) -> None:
        self.window_s = float(window_s)
        self._q: deque[tuple[float, float]] = deque()

    def add(self, t_s: float, value: float) -> None:
        """Add a value at time t_s (non-decreasing)."""
        while self._q and self._q[-1][1] <= value:
            self._q.pop()
        self._q.append((t_s, value))
        t_min = t_s - self.window_s
        while self._q[0][0] <= t_min:
            self._q.popleft()

    def add_block(self, t_s: np.ndarray, values: np.ndarray) -> None:
        """Add values at times t_s (non-decreasing): the state repeated `add` leaves. What
        stays is each value larger than every later one, and newer than the last time less
        the window."""
        v = np.asarray(values, dtype=float).reshape(-1)
        t = np.asarray(t_s, dtype=float).reshape(-1)
        if v.size == 0:
            return
        later = np.empty_like(v)  # the largest value after each one
        later[-1] = -np.inf
        later[:-1] = np.maximum.accumulate(v[::-1])[::-1][1:]
        top = float(v.max())
        while self._q and self._q[-1][1] <= top:
            self._q.pop()
        keep = np.flatnonzero(v > later)
        self._q.extend(zip(t[keep].tolist(), v[keep].tolist(), strict=True))
        t_min = float(t[-1]) - self.window_s
        while self._q[0][0] <= t_min:
            self._q.popleft()

    def value(self) -> float:
        """Current window maximum (NaN when empty)."""
        return self._q[0][1] if self._q else float("nan")


class PowerMonitor:
    """Running window statistics of the tendon power (W) at constant cost per sample.

    Args:
        window_s: window length (s), default 600 s.
        n_tendons: number of tendons (4 for this bridge).
    """

    def __init__(self, window_s: float = 600.0, n_tendons: int = 4) -> None:
        self.n_tendons = int(n_tendons)
        # channels: the n tendon powers, then the total
        self._stats = SlidingWindowStats(window_s, self.n_tendons + 1)
        self._peaks = [SlidingMax(window_s) for _ in range(self.n_tendons + 1)]

    def add(self, t_s: float, tension_n: np.ndarray, ram_velocity_mps: np.ndarray) -> np.ndarray:
        """Add one sample of the tendon tensions (N) and ram velocities (m/s); return P (W)."""
        p = instantaneous_power(tension_n, ram_velocity_mps).reshape(self.n_tendons)
        row = np.append(p, p.sum())
        self._stats.add(t_s, row)
        for k, pk in enumerate(row):
            self._peaks[k].add(t_s, abs(float(pk)))
        return p

    def add_block(
        self, t_s: np.ndarray, tension_n: np.ndarray, ram_velocity_mps: np.ndarray
    ) -> None:
        """Add n samples at once (t_s (n,), tension_n and ram_velocity_mps (n, n_tendons)):
        the state repeated `add` leaves, bit for bit."""
        t = np.asarray(t_s, dtype=float).reshape(-1)
        p = instantaneous_power(tension_n, ram_velocity_mps).reshape(t.size, self.n_tendons)
        rows = np.empty((t.size, self.n_tendons + 1))
        rows[:, :-1] = p
        rows[:, -1] = p.sum(axis=1)  # row by row: numpy's sum of one row, as add takes it
        self._stats.add_block(t, rows)
        for k in range(self.n_tendons + 1):
            self._peaks[k].add_block(t, np.abs(rows[:, k]))

    def stats(self) -> PowerStats:
        """Statistics over the current window."""
        mean = self._stats.mean()
        rms = self._stats.rms()
        peak = np.array([pk.value() for pk in self._peaks])
        return PowerStats(
            mean_w=mean[:-1],
            rms_w=rms[:-1],
            peak_w=peak[:-1],
            total_mean_w=float(mean[-1]),
            total_rms_w=float(rms[-1]),
            total_peak_w=float(peak[-1]),
            count=self._stats.count,
        )

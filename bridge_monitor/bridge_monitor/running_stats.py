"""Sliding-window running statistics with constant cost per sample (bridge_monitor/README.md).

`SlidingWindowStats` keeps the samples of the last `window_s` seconds of one or more channels
(time-based window ``(t_last - window_s, t_last]``) in a ring buffer, together with the shifted
sums

    S1 = sum(x - c),    S2 = sum((x - c)**2)

over the samples in the window. Adding a sample adds its terms, evicting one subtracts them,
so each sample costs O(1). The shift c is the window mean at the last exact recomputation, so
the sums never carry a large mean (no catastrophic cancellation for, say, a deck deflection of
10 m +- 1 mm). To stop rounding errors from accumulating over a long storm, the sums are
recomputed exactly from the buffer (two-pass, with a fresh shift) whenever the number of
incremental updates since the last recomputation reaches the number of samples in the window:
O(n) work every n samples, so still O(1) amortized per sample. Between recomputations the
relative error of the variance is bounded by a few n * machine epsilon (n <= 120 000 for
600 s at 200 Hz), far inside the 1e-9 relative asked of it; the test suite checks it over long
records with large means.

Plain Python + numpy; no ROS.
"""

from __future__ import annotations

import numpy as np


class SlidingWindowStats:
    """Mean and standard deviation of several channels over a sliding time window.

    Args:
        window_s: window length in s (samples with t > t_last - window_s are kept).
        n_channels: number of channels per sample.
        capacity: initial ring-buffer capacity in samples (grows by doubling if needed).
        ddof: delta degrees of freedom of the variance (0: population, as numpy.var default).
    """

    def __init__(
        self, window_s: float = 600.0, n_channels: int = 1, capacity: int = 1024, ddof: int = 0
    ) -> None:
        if not window_s > 0.0:
            raise ValueError(f"window_s must be positive (s), got {window_s}")
        if n_channels < 1:
            raise ValueError(f"n_channels must be >= 1, got {n_channels}")
        self.window_s = float(window_s)
        self.n_channels = int(n_channels)
        self.ddof = int(ddof)
        cap = max(int(capacity), 16)
        self._t = np.empty(cap)
        self._x = np.empty((cap, self.n_channels))
        self._head = 0  # index of the oldest sample
        self._n = 0  # samples in the window
        self._shift = np.zeros(self.n_channels)
        self._s1 = np.zeros(self.n_channels)
        self._s2 = np.zeros(self.n_channels)
        self._updates = 0  # incremental updates since the last exact recomputation
        self._t_last = -np.inf

    # -- buffer management -------------------------------------------------------------------
    def _grow(self) -> None:
        cap = self._t.size
        order = (self._head + np.arange(self._n)) % cap
        t_new = np.empty(2 * cap)
        x_new = np.empty((2 * cap, self.n_channels))
        t_new[: self._n] = self._t[order]
        x_new[: self._n] = self._x[order]
        self._t, self._x, self._head = t_new, x_new, 0

    def _recompute(self) -> None:
        """Exact two-pass recomputation of the shifted sums from the buffer."""
        x = self.values()
        if x.shape[0] == 0:
            self._shift[:] = 0.0
            self._s1[:] = 0.0
            self._s2[:] = 0.0
        else:
            self._shift = x.mean(axis=0)
            d = x - self._shift
            self._s1 = d.sum(axis=0)
            self._s2 = np.einsum("ij,ij->j", d, d)
        self._updates = 0

    # -- public API ----------------------------------------------------------------------------
    def add(self, t_s: float, x: np.ndarray | float) -> None:
        """Add one sample at t_s (s, non-decreasing); evict samples older than the window."""
        t_s = float(t_s)
        if t_s < self._t_last:
            raise ValueError(f"time went backwards: {t_s} < {self._t_last}")
        xv = np.asarray(x, dtype=float).reshape(self.n_channels)
        if not np.all(np.isfinite(xv)):
            raise ValueError(f"non-finite sample at t = {t_s} s")
        if self._n == self._t.size:
            self._grow()
        cap = self._t.size
        tail = (self._head + self._n) % cap
        self._t[tail] = t_s
        self._x[tail] = xv
        self._n += 1
        d = xv - self._shift
        self._s1 += d
        self._s2 += d * d
        self._updates += 1
        self._t_last = t_s
        # evict
        t_min = t_s - self.window_s
        while self._n > 0 and self._t[self._head] <= t_min:
            d = self._x[self._head] - self._shift
            self._s1 -= d
            self._s2 -= d * d
            self._head = (self._head + 1) % cap
            self._n -= 1
            self._updates += 1
        if self._updates >= max(self._n, 64):
            self._recompute()

    def add_block(self, t_s: np.ndarray, x: np.ndarray) -> None:
        """Add samples at t_s (s, non-decreasing), x of shape (n, n_channels): bit for bit the
        state repeated `add` calls leave (vectorized: the shifted sums take the adds and
        evictions in the order `add` does them, as one sequential cumulative sum per run
        between exact recomputations, which fall on the same samples)."""
        t_s = np.asarray(t_s, dtype=float).reshape(-1)
        x = np.asarray(x, dtype=float).reshape(t_s.size, self.n_channels)
        m = t_s.size
        if m == 0:
            return
        if t_s[0] < self._t_last or np.any(np.diff(t_s) < 0):
            raise ValueError(f"time went backwards in a block starting at {t_s[0]}")
        if not np.all(np.isfinite(x)):
            raise ValueError(f"non-finite sample in a block starting at t = {t_s[0]} s")
        i = 0
        while i < m:
            i += self._add_run(t_s[i:], x[i:])

    def _add_run(self, t_s: np.ndarray, x: np.ndarray) -> int:
        """Add samples up to and including the first that triggers a recomputation (or all);
        returns how many were added."""
        m = t_s.size
        n0 = self._n
        while self._t.size < n0 + m:
            self._grow()
        cap = self._t.size
        # the oldest k samples of the window, enough to hold every eviction of the block (the
        # sample after them is newer than the block's last time less the window, or k = n0),
        # then the new ones, oldest first: eviction by position
        limit = t_s[-1] - self.window_s
        k = min(n0, m + 16)
        while k < n0 and self._t[(self._head + k) % cap] <= limit:
            k = min(n0, 2 * k)
        old = (self._head + np.arange(k)) % cap
        t_all = np.concatenate([self._t[old], t_s])
        # after adding new sample j the head is the first sample newer than t_j - window
        heads = np.maximum.accumulate(np.searchsorted(t_all, t_s - self.window_s, "right"))
        heads = np.minimum(heads, n0 + np.arange(1, m + 1))
        evicted = heads  # samples evicted after sample j: heads[j - 1] .. heads[j] - 1
        count = n0 + np.arange(1, m + 1) - heads  # samples in the window after sample j
        updates = self._updates + np.arange(1, m + 1) + heads
        hit = np.flatnonzero(updates >= np.maximum(count, 64))
        j_end = int(hit[0]) if hit.size else m - 1  # the last sample of this run
        run = j_end + 1
        n_ev = int(evicted[j_end])
        x_all = np.concatenate([self._x[old], x[:run]])
        # ops in add's order: sample j's term, then its evictions
        adds_before = np.arange(run)
        ev_before = np.concatenate([[0], evicted[:j_end]])
        pos_add = adds_before + ev_before
        ev_idx = np.arange(n_ev)
        owner = np.searchsorted(evicted[:run], ev_idx, "right")  # the sample evicting each
        pos_ev = owner + 1 + ev_idx
        d_add = x[:run] - self._shift
        d_ev = x_all[:n_ev] - self._shift
        for acc, a_terms, e_terms in (
            ("_s1", d_add, d_ev),
            ("_s2", d_add * d_add, d_ev * d_ev),
        ):
            ops = np.empty((run + n_ev + 1, self.n_channels))
            ops[0] = getattr(self, acc)
            ops[1 + pos_add] = a_terms
            ops[1 + pos_ev] = -e_terms
            setattr(self, acc, np.cumsum(ops, axis=0)[-1].copy())
        # the ring buffer: the run's samples appended, the evicted ones dropped
        tail = (self._head + n0 + np.arange(run)) % cap
        self._t[tail] = t_s[:run]
        self._x[tail] = x[:run]
        self._head = (self._head + n_ev) % cap
        self._n = n0 + run - n_ev
        self._updates = int(updates[j_end])
        self._t_last = float(t_s[j_end])
        if hit.size:
            self._recompute()
        return run

    @property
    def count(self) -> int:
        """Number of samples currently in the window."""
        return self._n

    @property
    def t_last_s(self) -> float:
        """Time of the newest sample (s); -inf before the first."""
        return self._t_last

    def span_s(self) -> float:
        """Time between the oldest and the newest sample in the window (s); 0 if < 2 samples."""
        if self._n < 2:
            return 0.0
        cap = self._t.size
        return float(self._t[(self._head + self._n - 1) % cap] - self._t[self._head])

    def times(self) -> np.ndarray:
        """Sample times in the window, oldest first (s); a copy."""
        order = (self._head + np.arange(self._n)) % self._t.size
        return self._t[order]

    def values(self) -> np.ndarray:
        """Samples in the window, oldest first, shape (count, n_channels); a copy."""
        order = (self._head + np.arange(self._n)) % self._t.size
        return self._x[order]

    def mean(self) -> np.ndarray:
        """Window mean per channel (units of x); NaN when the window is empty."""
        if self._n == 0:
            return np.full(self.n_channels, np.nan)
        return self._shift + self._s1 / self._n

    def variance(self) -> np.ndarray:
        """Window variance per channel (units of x squared); NaN when n <= ddof."""
        if self._n <= self.ddof:
            return np.full(self.n_channels, np.nan)
        v = (self._s2 - self._s1 * self._s1 / self._n) / (self._n - self.ddof)
        return np.maximum(v, 0.0)

    def std(self) -> np.ndarray:
        """Window standard deviation per channel (units of x)."""
        result: np.ndarray = np.sqrt(self.variance())
        return result

    def rms(self) -> np.ndarray:
        """Window root-mean-square per channel, about zero (units of x)."""
        if self._n == 0:
            return np.full(self.n_channels, np.nan)
        m = self.mean()
        result: np.ndarray = np.sqrt(self.variance() * (self._n - self.ddof) / self._n + m * m)
        return result

    def reset(self) -> None:
        """Empty the window."""
        self._head = 0
        self._n = 0
        self._t_last = -np.inf
        self._recompute()


def batch_window_stats(
    t_s: np.ndarray, x: np.ndarray, t_end_s: float, window_s: float, ddof: int = 0
) -> tuple[np.ndarray, np.ndarray, int]:
    """Reference batch computation over ``(t_end_s - window_s, t_end_s]``: (mean, std, count)."""
    t_s = np.asarray(t_s, dtype=float)
    x = np.asarray(x, dtype=float).reshape(t_s.size, -1)
    sel = (t_s > t_end_s - window_s) & (t_s <= t_end_s)
    xs = x[sel]
    return xs.mean(axis=0), xs.std(axis=0, ddof=ddof), int(sel.sum())

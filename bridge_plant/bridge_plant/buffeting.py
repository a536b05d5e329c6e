"""Buffeting synthesis: seeded, unbounded Gaussian load series with the analysis's spectra.

Method: FIR-filtered Gaussian white noise, block-wise FFT convolution with overlap-add.
For each channel (generalized force F_n, moment M_n of the plant's modes, and the point
gusts u', w' at midspan, deck height) the target two-sided PSD S(w) (per rad/s, the exact
functions of `bridge_plant.wind`: `buffeting_psd` for F_1, M_1; `su_plus`/2, `sw_plus`/2 for
u', w') defines a zero-phase FIR filter

    h = IDFT_N[ sqrt(2 pi S(w_k) / dt) ],   w_k = 2 pi k / (N dt),   N = fir_taps,

so that unit-variance white noise w[n] filtered by h has the sampled-process spectrum
(dt/2pi)|H|^2 = S(w_k) on the grid (spacing 2 pi/(N dt), 0.077 rad/s at the defaults) and
variance sum(h^2) = sum_k S(w_k) dw (the Riemann sum of the two-sided integral up to
Nyquist). The process is Gaussian (a linear filter of Gaussian noise), stationary, and not
periodic: record length is unbounded, the noise being drawn block by block from one
`numpy.random.Generator` per channel (SeedSequence(seed).spawn), so a seed gives the same
series every time and channels never share random numbers. Cost per sample: two FFTs of
size 2N per block of `block` samples per channel (a few microseconds per sample).

Why this rather than a sum of cosines: the response statistics of a Gaussian load obey the
textbook variance-of-variance formula (used by the tests to set tolerances), and no cosine
bank has to resolve the narrow resonances near flutter.

Time-varying mean wind: each noise block of `block` samples gets the filter of the mean wind
at the block's centre time (quantized to `wind_quantum_mps`, filters cached); a block's
contribution spreads over +-N/2 samples around it, so the spectrum evolves smoothly
(evolutionary-spectrum synthesis; exact for constant wind).

Channel order of a sample row: F_1..F_N (N), M_1..M_N (N m), u' (m/s), w' (m/s). `wind`
provides mode-1 generalized spectra only, so F_n = M_n = 0 for n > 1 (documented gap). The
point gusts u', w' are synthesized from their own spectra and seeds: they are NOT
correlated with the generalized loads (a joint synthesis needs cross-spectra the thesis does
not give); they are what the plant reports as the wind fluctuation.

Plain module: no ROS import.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Sequence

import numpy as np
import scipy.integrate

from bridge_plant import wind as windmod
from bridge_plant.bridge import Bridge
from bridge_plant.wind import WindSchedule, as_schedule


def _next_pow2(n: int) -> int:
    return 1 << max(0, int(math.ceil(math.log2(max(1, n)))))


def channel_psd(
    bridge: Bridge, u_mps: float, omega_radps: np.ndarray, modes: Sequence[int] = (1,)
) -> np.ndarray:
    """Two-sided PSDs of all channels at mean wind u (m/s), shape (2N + 2, len(omega)).

    Rows: S_FF of modes (mode 1 from wind.buffeting_psd, others 0), S_MM likewise, then
    S_u = S_u^+/2 and S_w = S_w^+/2 (eq 88 convention). Units per rad/s.
    """
    w = np.asarray(omega_radps, dtype=float)
    N = len(modes)
    out = np.zeros((2 * N + 2, w.size))
    if u_mps <= 0.0:
        return out
    sff, smm = windmod.buffeting_psd(bridge, u_mps, w)
    for i, n in enumerate(modes):
        if n == 1:
            out[i] = sff
            out[N + i] = smm
    out[2 * N] = 0.5 * windmod.su_plus(bridge, u_mps, w)
    out[2 * N + 1] = 0.5 * windmod.sw_plus(bridge, u_mps, w)
    return out


def target_variances(
    bridge: Bridge, u_mps: float, rate_hz: float, modes: Sequence[int] = (1,)
) -> np.ndarray:
    """Variance of each channel, 2 int_0^(pi rate) S dw (adaptive quadrature), SI units^2."""
    wn = math.pi * rate_hz
    out = []
    n_ch = 2 * len(modes) + 2
    for ch in range(n_ch):

        def f(w: float, ch: int = ch) -> float:
            return float(channel_psd(bridge, u_mps, np.array([w]), modes)[ch, 0])

        val = 0.0
        edges = [0.0, 0.1, 1.0, 10.0, 100.0, wn]
        edges = sorted({e for e in edges if e <= wn} | {wn})
        for a, b in zip(edges, edges[1:], strict=False):
            val += scipy.integrate.quad(f, a, b, limit=200, epsrel=1e-10)[0]
        out.append(2.0 * val)
    return np.array(out)


class BuffetingSynthesizer:
    """Unbounded seeded load source for the plant: `take()` gives one sample row.

    bridge, rate_hz (Hz), seed, wind (schedule or constant m/s), modes (the plant's),
    fir_taps (FIR length N, power of two; default 2^14 at 200 Hz: 82 s, 0.077 rad/s),
    block (noise block length, default N/4), wind_quantum_mps (filter cache key).
    """

    def __init__(
        self,
        bridge: Bridge,
        rate_hz: float,
        seed: int,
        wind: WindSchedule | float,
        modes: Sequence[int] = (1,),
        fir_taps: int | None = None,
        block: int | None = None,
        wind_quantum_mps: float = 0.01,
        cache_size: int = 16,
    ) -> None:
        self.bridge = bridge
        self.rate_hz = float(rate_hz)
        self.dt_s = 1.0 / self.rate_hz
        self.seed = int(seed)
        self.wind = as_schedule(wind)
        self.modes = tuple(modes)
        self.n_ch = 2 * len(self.modes) + 2
        if fir_taps is None:
            fir_taps = _next_pow2(int(81.92 * self.rate_hz))
        if fir_taps < 16 or fir_taps & (fir_taps - 1):
            raise ValueError(f"fir_taps must be a power of two >= 16, got {fir_taps}")
        self.fir_taps = int(fir_taps)
        self.block = int(block) if block is not None else self.fir_taps // 4
        if self.block < 1:
            raise ValueError("block must be >= 1 sample")
        self.n_fft = _next_pow2(self.block + self.fir_taps - 1)
        self.wind_quantum_mps = float(wind_quantum_mps)
        self._filters: OrderedDict[int, np.ndarray] = OrderedDict()
        self._cache_size = cache_size
        seqs = np.random.SeedSequence([self.seed, 0x42F]).spawn(self.n_ch)
        self._rngs = [np.random.default_rng(s) for s in seqs]
        half = self.fir_taps // 2
        self._p_next = -half  # first noise index of the next block
        self._acc = np.zeros((self.n_ch, self.block + self.fir_taps - 1))
        self._acc_tau0 = self._p_next - half  # output index of _acc[:, 0]
        self._ready = np.zeros((0, self.n_ch))
        self._ready_tau0 = 0
        self._pos = 0
        self._tau_next = 0  # next output sample index handed out

    # -- filters -----------------------------------------------------------------------
    def grid_radps(self) -> np.ndarray:
        """The FIR design grid w_k (rad/s), k = 0..N/2."""
        return 2.0 * math.pi * np.arange(self.fir_taps // 2 + 1) / (self.fir_taps * self.dt_s)

    def impulse_responses(self, u_mps: float) -> np.ndarray:
        """Zero-phase FIRs (n_ch, N), centred at index N/2, for mean wind u (m/s)."""
        s = channel_psd(self.bridge, u_mps, self.grid_radps(), self.modes)
        amp = np.sqrt(np.clip(s, 0.0, None) * (2.0 * math.pi / self.dt_s))
        h = np.fft.irfft(amp, self.fir_taps, axis=1)
        return np.roll(h, self.fir_taps // 2, axis=1)

    def synthesized_variances(self, u_mps: float) -> np.ndarray:
        """Exact variance of each synthesized channel at constant wind u: sum(h^2)."""
        h = self.impulse_responses(u_mps)
        result: np.ndarray = np.sum(h * h, axis=1)
        return result

    def _filter(self, u_mps: float) -> np.ndarray:
        key = int(round(u_mps / self.wind_quantum_mps))
        H = self._filters.get(key)
        if H is None:
            h = self.impulse_responses(key * self.wind_quantum_mps)
            H = np.fft.rfft(h, self.n_fft, axis=1)
            self._filters[key] = H
            if len(self._filters) > self._cache_size:
                self._filters.popitem(last=False)
        else:
            self._filters.move_to_end(key)
        return H

    # -- generation ------------------------------------------------------------------------
    def _generate_block(self) -> None:
        L, Nh = self.block, self.fir_taps
        p0 = self._p_next
        t_c = max(0.0, (p0 + 0.5 * L) * self.dt_s)
        H = self._filter(self.wind(t_c))
        W = np.empty((self.n_ch, L))
        for c, rng in enumerate(self._rngs):
            W[c] = rng.standard_normal(L)
        Y = np.fft.irfft(np.fft.rfft(W, self.n_fft, axis=1) * H, self.n_fft, axis=1)
        self._acc += Y[:, : L + Nh - 1]
        final = self._acc[:, :L].T.copy()  # output indices acc_tau0 .. acc_tau0 + L - 1
        tau0 = self._acc_tau0
        self._acc[:, :-L] = self._acc[:, L:]
        self._acc[:, -L:] = 0.0
        self._acc_tau0 += L
        self._p_next += L
        self._ready = final
        self._ready_tau0 = tau0
        self._pos = 0

    def _ensure(self) -> None:
        while self._pos >= self._ready.shape[0] or self._ready_tau0 + self._pos < self._tau_next:
            if self._pos >= self._ready.shape[0]:
                self._generate_block()
            # skip warm-up samples (output index < 0)
            skip = self._tau_next - (self._ready_tau0 + self._pos)
            if skip > 0:
                self._pos += min(skip, self._ready.shape[0] - self._pos)

    def take(self) -> np.ndarray:
        """The next sample row (F_1..F_N, M_1..M_N, u', w'); a view, do not modify."""
        if self._pos >= self._ready.shape[0] or self._ready_tau0 + self._pos < self._tau_next:
            self._ensure()
        row: np.ndarray = self._ready[self._pos]
        self._pos += 1
        self._tau_next += 1
        return row

    def take_many(self, n: int) -> np.ndarray:
        """The next n sample rows, shape (n, n_ch)."""
        out = np.empty((n, self.n_ch))
        i = 0
        while i < n:
            self._ensure()
            m = min(n - i, self._ready.shape[0] - self._pos)
            out[i : i + m] = self._ready[self._pos : self._pos + m]
            self._pos += m
            self._tau_next += m
            i += m
        return out

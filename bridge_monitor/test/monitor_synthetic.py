"""Known-truth synthetic records for the monitor tests (not a test module).

A linear system with known continuous-time poles, driven by white or low-pass-coloured noise,
discretized exactly (zero-order-free: the state transition is expm(A dt) and the process noise
covariance comes from Van Loan's method), then run with scipy.signal.lfilter through its
transfer functions (fast: no Python loop over samples).
"""

from __future__ import annotations

import numpy as np
from scipy import linalg, signal


def modal_system(
    freqs_hz: list[float],
    zetas: list[float],
    shapes: np.ndarray,
    color_hz: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous (A, B, C) of decoupled modes q_k'' + 2 z w q_k' + w^2 q_k = force_k.

    Outputs y = shapes @ q. With color_hz, each force is white noise through a first-order
    low-pass of that corner frequency (Hz), included as extra states.
    """
    m = len(freqs_hz)
    wn = 2 * np.pi * np.asarray(freqs_hz)
    z = np.asarray(zetas)
    a = np.zeros((2 * m, 2 * m))
    a[:m, m:] = np.eye(m)
    a[m:, :m] = -np.diag(wn**2)
    a[m:, m:] = -np.diag(2 * z * wn)
    b = np.zeros((2 * m, m))
    b[m:, :] = np.eye(m)
    c = np.hstack([np.asarray(shapes, dtype=float), np.zeros((shapes.shape[0], m))])
    if color_hz is not None:
        wc = 2 * np.pi * color_hz
        aa = np.zeros((3 * m, 3 * m))
        aa[: 2 * m, : 2 * m] = a
        aa[: 2 * m, 2 * m :] = b * wc  # unit-DC-gain low-pass state drives the modes
        aa[2 * m :, 2 * m :] = -wc * np.eye(m)
        bb = np.zeros((3 * m, m))
        bb[2 * m :, :] = np.eye(m)
        cc = np.hstack([c, np.zeros((c.shape[0], m))])
        return aa, bb, cc
    return a, b, c


def simulate(
    a: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    fs_hz: float,
    duration_s: float,
    seed: int,
    intensity: float = 1.0,
) -> np.ndarray:
    """Outputs (N, n_out) of dx = A x dt + B dW (white noise of spectral intensity `intensity`)."""
    dt = 1.0 / fs_hz
    n = a.shape[0]
    # Van Loan: expm([[-A, B Q B^T], [0, A^T]] dt)
    q = intensity * b @ b.T
    big = np.zeros((2 * n, 2 * n))
    big[:n, :n] = -a
    big[:n, n:] = q
    big[n:, n:] = a.T
    e = linalg.expm(big * dt)
    ad = e[n:, n:].T
    qd = ad @ e[:n, n:]
    qd = 0.5 * (qd + qd.T)
    lq = linalg.cholesky(qd + 1e-300 * np.eye(n), lower=True)
    steps = int(round(duration_s * fs_hz))
    rng = np.random.default_rng(seed)
    w = rng.standard_normal((steps, n)) @ lq.T  # w_k ~ N(0, Qd)
    burn = int(60 * fs_hz)
    wfull = np.vstack([rng.standard_normal((burn, n)) @ lq.T, w])
    y = np.zeros((wfull.shape[0], c.shape[0]))
    # x_{k+1} = Ad x_k + w_k, y_k = C x_k: one transfer function per input
    for j in range(n):
        bj = np.zeros((n, 1))
        bj[j, 0] = 1.0
        num, den = signal.ss2tf(ad, bj, c, np.zeros((c.shape[0], 1)))
        for r in range(c.shape[0]):
            y[:, r] += signal.lfilter(num[r], den, wfull[:, j])
    return y[burn:]


def continuous_poles(a: np.ndarray) -> np.ndarray:
    """Eigenvalues of A with positive imaginary part (rad/s)."""
    ev = np.linalg.eigvals(a)
    return ev[ev.imag > 0]

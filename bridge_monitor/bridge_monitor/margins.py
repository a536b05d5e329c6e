"""Flutter margins of an identified characteristic polynomial (bridge_monitor/README.md,
"Flutter margins").

Poles are continuous-time, lambda = -beta +- j w (rad/s: beta the decay rate, w the damped
circular frequency). Polynomials are real, monic, highest power first (numpy.poly order):
s**n + a1 s**(n-1) + ... + an.

- `zw_margin`: Zimmerman-Weissenburger flutter margin of two modes. It equals the Routh term
  A2 A1/A3 - (A1/A3)**2 - A0 of the quartic s**4 + A3 s**3 + A2 s**2 + A1 s + A0 built from the
  two pole pairs (`routh_term_quartic`; the tests check the identity), i.e. the thesis's last
  Hurwitz determinant T3 (eq 60) divided by A3**2. It vanishes when either decay rate is zero,
  so it catches single-mode torsional flutter. Unit: (rad/s)**4.
- `normalized_last_hurwitz`: T_{n-1} / (a1 a2 ... a_{n-1}), the last Hurwitz determinant (T3
  of eq 60, T5 of eq 54) divided by the product of the diagonal of its Hurwitz matrix. The
  quotient is dimensionless, unchanged by a time scaling s -> c s (both sides have degree
  n(n-1)/2 in the roots), <= 1 for a polynomial with positive coefficients, and changes sign
  exactly where a root pair crosses the imaginary axis (Orlando's formula:
  T_{n-1} = +-prod_{i<j}(lambda_i + lambda_j)).
"""

from __future__ import annotations

import numpy as np


def poles_from_modes(freq_hz: np.ndarray | float, damping_ratio: np.ndarray | float) -> np.ndarray:
    """Upper-half-plane poles -zeta w_n + j w_n sqrt(1 - zeta**2) (rad/s) of modes (Hz, -)."""
    wn = 2.0 * np.pi * np.asarray(freq_hz, dtype=float)
    z = np.asarray(damping_ratio, dtype=float)
    result: np.ndarray = -z * wn + 1j * wn * np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    return result


def modal_from_pole(pole: complex) -> tuple[float, float]:
    """(undamped natural frequency in Hz, damping ratio) of a continuous-time pole (rad/s)."""
    wn = abs(pole)
    return wn / (2.0 * np.pi), -pole.real / wn


def characteristic_polynomial(poles_upper: np.ndarray) -> np.ndarray:
    """Real monic polynomial (highest power first) with the given poles and their conjugates."""
    p = np.asarray(poles_upper, dtype=complex)
    return np.real(np.poly(np.concatenate([p, p.conj()])))


def zw_margin(beta1: float, w1: float, beta2: float, w2: float) -> float:
    """Zimmerman-Weissenburger flutter margin F of two modes lambda_i = -beta_i +- j w_i.

    Args:
        beta1, beta2: decay rates (1/s), w1, w2: damped circular frequencies (rad/s).
    Returns:
        F in (rad/s)**4; positive when both modes are stable and far from coalescence.
    """
    bs = beta1 + beta2
    if bs == 0.0:
        return 0.0
    dw = (w2 * w2 - w1 * w1) / 2.0
    term1 = (dw + (beta2 * beta2 - beta1 * beta1) / 2.0) ** 2
    term2 = 4.0 * beta1 * beta2 * ((w2 * w2 + w1 * w1) / 2.0 + 2.0 * (bs / 2.0) ** 2)
    term3 = (((beta2 - beta1) / bs) * dw + 2.0 * (bs / 2.0) ** 2) ** 2
    return float(term1 + term2 - term3)


def zw_margin_from_poles(pole1: complex, pole2: complex) -> float:
    """`zw_margin` of two upper-half-plane poles (rad/s)."""
    return zw_margin(-pole1.real, abs(pole1.imag), -pole2.real, abs(pole2.imag))


def routh_term_quartic(coeffs: np.ndarray) -> float:
    """A2 A1/A3 - (A1/A3)**2 - A0 of a monic quartic [1, A3, A2, A1, A0]."""
    c = np.asarray(coeffs, dtype=float)
    if c.size != 5:
        raise ValueError(f"expected 5 coefficients of a quartic, got {c.size}")
    c = c / c[0]
    _, a3, a2, a1, a0 = c
    return float(a2 * a1 / a3 - (a1 / a3) ** 2 - a0)


def hurwitz_matrix(coeffs: np.ndarray) -> np.ndarray:
    """Hurwitz matrix (n x n) of a0 s**n + a1 s**(n-1) + ... + an (thesis eq 54 layout).

    Row r, column c holds a_{2(r+1) - (c+1)} (zero outside 0..n), so the diagonal is a1..an.
    """
    a = np.asarray(coeffs, dtype=float)
    n = a.size - 1
    h = np.zeros((n, n))
    for r in range(n):
        for c in range(n):
            k = 2 * (r + 1) - (c + 1)
            if 0 <= k <= n:
                h[r, c] = a[k]
    return h


def hurwitz_determinants(coeffs: np.ndarray) -> np.ndarray:
    """Leading principal minors T_1..T_n of the Hurwitz matrix (thesis eqs 53-54, 59-60)."""
    h = hurwitz_matrix(np.asarray(coeffs, dtype=float) / coeffs[0])
    return np.array([np.linalg.det(h[:k, :k]) for k in range(1, h.shape[0] + 1)])


def normalized_last_hurwitz(coeffs: np.ndarray) -> float:
    """T_{n-1} / (a1 a2 ... a_{n-1}) of a monic-normalized polynomial (dimensionless).

    NaN when a diagonal coefficient is zero (the quotient is undefined).
    """
    a = np.asarray(coeffs, dtype=float)
    a = a / a[0]
    n = a.size - 1
    if n < 2:
        raise ValueError("need a polynomial of degree >= 2")
    t = np.linalg.det(hurwitz_matrix(a)[: n - 1, : n - 1])  # T_{n-1} alone
    denom = float(np.prod(a[1:n]))
    if denom == 0.0:
        return float("nan")
    return float(t / denom)


def is_hurwitz_stable(coeffs: np.ndarray) -> bool:
    """Routh-Hurwitz test: all coefficients and all Hurwitz determinants positive."""
    a = np.asarray(coeffs, dtype=float)
    a = a / a[0]
    return bool(np.all(a[1:] > 0.0) and np.all(hurwitz_determinants(a) > 0.0))

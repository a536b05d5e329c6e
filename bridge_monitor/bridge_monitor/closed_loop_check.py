"""Cross-check of the control-on model against output-only identification of the closed loop.

The control-on margins come from a model: the open loop identified through the tendons'
dither, closed with each tendon's law (closed_loop_id). Where the closed loop keeps lightly
damped modes near the deck's own (velocity feedback does; the main job's acceleration feedback
moves them to 0.09-0.12 Hz with damping ratios of 0.5-0.64), output-only identification of
the deck as it moves sees the same closed loop directly, and the two must agree.

The deck motion carries the response to the dither, a periodic multisine that covariance-driven
SSI would take for undamped modes. The loop is linear and time-invariant, so in steady state
that response has the dither's period: over whole periods its synchronous average (the mean of
the samples at the same phase) estimates it, and subtracting it leaves the response to the
buffeting (`remove_periodic`), whose variance grows only by a factor 1 + 1/M for M periods.
The SSI (bridge_monitor.identification) runs on that residual; `compare` matches each mode it
finds with the model's nearest closed-loop mode and calls them in agreement within
max(3 std, 5 %) in frequency and max(3 std, 0.05) in damping ratio, the accuracy the
control-on model is held to. Plain module: no ROS.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from bridge_monitor.identification import IdentificationResult

#: Agreement tolerances of a closed-loop mode: relative frequency and absolute damping ratio
#: (the control-on model's accuracy goal), or 3 stds of the output-only estimate if larger.
FREQUENCY_TOLERANCE = 0.05
DAMPING_TOLERANCE = 0.05
STD_FACTOR = 3.0


def remove_periodic(y: np.ndarray, period_samples: int) -> np.ndarray:
    """The newest whole periods of y (n, channels) minus their synchronous average.

    Raises ValueError for a period under 2 samples or fewer than 2 whole periods.
    """
    y = np.asarray(y, dtype=float)
    p = int(period_samples)
    m = y.shape[0] // p if p >= 2 else 0
    if m < 2:
        raise ValueError(f"need 2 whole periods of {p} samples, have {y.shape[0]} samples")
    blocks = y[y.shape[0] - m * p :].reshape(m, p, -1)
    residual: np.ndarray = (blocks - blocks.mean(axis=0)).reshape(m * p, -1)
    return residual


@dataclass
class CrossCheck:
    """The outcome: agree (None when there was nothing to compare), a message, key values."""

    agree: bool | None
    message: str
    values: dict[str, str] = field(default_factory=dict)


def compare(
    ssi: IdentificationResult | None, model: Sequence[tuple[float, float]], reason: str = ""
) -> CrossCheck:
    """Match each mode the output-only SSI found in the closed loop with the nearest of the
    model's closed-loop oscillatory modes (frequency Hz, damping ratio); reason: why there is
    no SSI result (when ssi is None)."""
    model_text = ", ".join(f"{f:.3f} Hz zeta {z:.2f}" for f, z in model) or "none"
    values = {"model_closed_loop_modes": model_text}
    if ssi is None:
        return CrossCheck(None, f"n/a ({reason})", values)
    if not ssi.modes:
        return CrossCheck(
            None,
            "nothing to compare: no lightly damped mode of the closed loop near the deck's "
            f"(model: {model_text})",
            values,
        )
    if not model:
        return CrossCheck(None, "n/a (no control-on model yet)", values)
    worst: list[str] = []
    for kind, m in ssi.modes.items():
        f_m, z_m = min(model, key=lambda fz: abs(fz[0] - m.frequency_hz))
        df = abs(m.frequency_hz - f_m)
        dz = abs(m.damping_ratio - z_m)
        f_tol = max(STD_FACTOR * _or_zero(m.frequency_std_hz), FREQUENCY_TOLERANCE * f_m)
        z_tol = max(STD_FACTOR * _or_zero(m.damping_ratio_std), DAMPING_TOLERANCE)
        values[f"{kind}_output_only"] = (
            f"{m.frequency_hz:.4f} +- {m.frequency_std_hz:.2g} Hz, zeta {m.damping_ratio:.4f} "
            f"+- {m.damping_ratio_std:.2g}"
        )
        values[f"{kind}_model"] = f"{f_m:.4f} Hz, zeta {z_m:.4f}"
        if df > f_tol or dz > z_tol:
            worst.append(
                f"{kind} {m.frequency_hz:.3f} Hz zeta {m.damping_ratio:.3f} against the "
                f"model's {f_m:.3f} Hz zeta {z_m:.3f}"
            )
    if worst:
        return CrossCheck(False, "differs from the control-on model: " + "; ".join(worst), values)
    found = ", ".join(
        f"{k} {m.frequency_hz:.3f} Hz zeta {m.damping_ratio:.3f}" for k, m in ssi.modes.items()
    )
    return CrossCheck(True, f"agrees with the control-on model ({found})", values)


def _or_zero(v: float) -> float:
    return v if math.isfinite(v) else 0.0

"""Print how the discrete tendon servo approaches the analysis's G(jw) (not a test).

    source ros_ws/activate && python bridge_controller/benchmarks/servo_convergence.py

For each ram_output (interval_mean, state) and step dt: the relative error of the command's
frequency response, seen through the plant's zero-order hold, against servo_transfer(jw)
(acceleration sensor, eps = 0.5, tau = 2, w = w_f of Bridge 1), and the ratio to the error at
twice the step (4 = second order, 2 = first order).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

# the frequency-response fit of the package's servo test, reused here
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
from test_servo_discrete import W_F, _steady_state_response  # noqa: E402

from bridge_controller.servo import gains_from_nondimensional, servo_transfer  # noqa: E402


def main() -> None:
    r1, r0 = gains_from_nondimensional(0.5, 2.0, W_F)
    w = W_F
    g = servo_transfer(1j * w, r1, r0, "acceleration")
    for output in ("interval_mean", "state"):
        prev = None
        for dt in (0.02, 0.01, 0.005, 0.0025):
            zoh = (1.0 - np.exp(-1j * w * dt)) / (1j * w * dt)
            h = _steady_state_response("acceleration", r1, r0, w, dt, "foh", output)
            err = abs(h * zoh - g) / abs(g)
            ratio = "" if prev is None else f"  ratio {prev / err:.2f}"
            print(f"{output:13s} dt = {dt:.4f} s: |H zoh - G|/|G| = {err:.2e}{ratio}")
            prev = err


if __name__ == "__main__":
    main()

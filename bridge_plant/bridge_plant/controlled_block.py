"""The plant and four linear tendon laws as one discrete LTI system, propagated block-wise.

While every tendon is linear (bridge_controller.linear: ACTIVE, servo running, no limit
acting), sample k of the lockstep loop is, per cable c with law (a, c_prev, c_now, held_s,
held_u) from `TendonController.linear_law`:

    y_k   = C x_k + D_S H_{k-1} + D_F F_k              (the plant's outputs, timedomain)
    u_k   = -P y_k                                     (each law's source row, thesis sign)
    S_k   = a S_{k-1} + c_prev u_{k-1} + c_now u_k     (the servo)
    H_k   = held_s S_k + held_u u_k + D_k              (the command held over [t_k, t_k+1))
    x_k+1 = Ad x_k + Bd_S H_k + Bd_F F_k

with the plant's exact ZOH matrices of sample k's quantized wind. The state is
z_k = [x_k, S_{k-1}, u_{k-1}] (H_{k-1} = held_s S_{k-1} + held_u u_{k-1} + D_{k-1} is not a
state of its own) and the known inputs are w_k = [F_k, D_{k-1}, D_k]: the buffeting loads and
the dither, a known function of time. The first sample's D_{k-1} is the command in effect minus
the law's part of it, so a block may start after any command (limited or not). Then

    z_k+1 = A z_k + B w_k,    [y_k; H_k] = O z_k + P w_k,

propagated per run of samples of one quantized wind in A's eigenbasis with
scipy.signal.lfilter (timedomain.propagate_lti), as the passive block engine does: equal to
the per-sample loop to rounding. The matrices are built here from the plant's discretization
and the controller's own coefficients; the control law itself is the controller package's.

Plain module: no ROS import.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from bridge_controller.linear import LinearLaw
from bridge_plant.modal import N_OUTPUTS, ROW_ACC, ROW_DISP, ROW_VEL
from bridge_plant.timedomain import Plant, eigen_system, propagate_lti

#: First output row of each measured source quantity (the cable's row is this plus its index).
SOURCE_ROW: dict[str, int] = {
    "displacement": ROW_DISP.start,
    "velocity": ROW_VEL.start,
    "acceleration": ROW_ACC.start,
}


@dataclass
class _ClosedLoop:
    """The closed-loop matrices of one quantized wind (module docstring)."""

    A: np.ndarray
    B: np.ndarray
    O: np.ndarray  # noqa: E741 - the output matrix of the docstring
    P: np.ndarray
    eig: tuple[Any, ...]


@dataclass
class BlockResult:
    """A block of n samples k..k+n-1 from the plant's current sample k.

    Z: states z_k..z_k+n (n + 1 rows: x, S_{j-1}, u_{j-1}); W: inputs w_k..w_k+n;
    Y: outputs y_k..y_k+n (n + 1 rows, TRUE outputs); H: commands H_k..H_k+n-1 (n rows, m);
    D: their dither parts (n rows, m); rows: the load rows of samples k+1..k+n.
    """

    Z: np.ndarray
    Y: np.ndarray
    H: np.ndarray
    D: np.ndarray
    rows: np.ndarray

    def servo_state(self, nx: int) -> np.ndarray:
        """S_k..S_k+n-1 (n rows of 4, m)."""
        return self.Z[1:, nx : nx + 4]

    def servo_input(self, nx: int) -> np.ndarray:
        """u_k..u_k+n-1 (n rows of 4)."""
        return self.Z[1:, nx + 4 : nx + 8]


class ControlledBlock:
    """Block propagation of a plant with four linear tendon laws (CABLES order)."""

    def __init__(self, plant: Plant, laws: Sequence[LinearLaw], cache_size: int = 64) -> None:
        if len(laws) != 4:
            raise ValueError("need four tendon laws")
        self.plant = plant
        self.laws = tuple(laws)
        self.nx = 2 * plant.model.n_q
        self.nq = plant.model.n_q
        self._cache: OrderedDict[int, _ClosedLoop] = OrderedDict()
        self._cache_size = cache_size

    def matches(self, laws: Sequence[LinearLaw]) -> bool:
        """True when these are the laws the matrices were built for."""
        return tuple(laws) == self.laws

    def _closed_loop(self, key: int) -> _ClosedLoop:
        cl = self._cache.get(key)
        if cl is not None:
            self._cache.move_to_end(key)
            return cl
        d = self.plant.discrete_for_key(key)
        nx, nq = self.nx, self.nq
        nz, nw = nx + 8, nq + 8
        a, cp, cn, hs, hu = (
            np.array([getattr(law, f) for law in self.laws])
            for f in ("a", "c_prev", "c_now", "held_s", "held_u")
        )
        sel = np.zeros((4, N_OUTPUTS))
        for c, law in enumerate(self.laws):
            sel[c, SOURCE_ROW[law.source] + c] = 1.0
        i4 = np.eye(4)
        sp, up = slice(nx, nx + 4), slice(nx + 4, nx + 8)
        dp, dc = slice(nq, nq + 4), slice(nq + 4, nq + 8)
        h_prev_z = np.zeros((4, nz))
        h_prev_z[:, sp] = np.diag(hs)
        h_prev_z[:, up] = np.diag(hu)
        y_z = np.zeros((N_OUTPUTS, nz))
        y_z[:, :nx] = d.C
        y_z += d.D[:, :4] @ h_prev_z
        y_w = np.zeros((N_OUTPUTS, nw))
        y_w[:, :nq] = d.D[:, 4:]
        y_w[:, dp] = d.D[:, :4]
        u_z, u_w = -sel @ y_z, -sel @ y_w
        s_z = cn[:, None] * u_z
        s_z[:, sp] += np.diag(a)
        s_z[:, up] += np.diag(cp)
        s_w = cn[:, None] * u_w
        h_z = hs[:, None] * s_z + hu[:, None] * u_z
        h_w = hs[:, None] * s_w + hu[:, None] * u_w
        h_w[:, dc] += i4
        x_z = d.Bd[:, :4] @ h_z
        x_z[:, :nx] += d.Ad
        x_w = d.Bd[:, :4] @ h_w
        x_w[:, :nq] += d.Bd[:, 4:]
        A = np.vstack([x_z, s_z, u_z])
        B = np.vstack([x_w, s_w, u_w])
        cl = _ClosedLoop(A, B, np.vstack([y_z, h_z]), np.vstack([y_w, h_w]), eigen_system(A, B))
        self._cache[key] = cl
        if len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return cl

    def run(
        self,
        n: int,
        s_prev: np.ndarray,
        u_prev: np.ndarray,
        dither: np.ndarray,
        rows: np.ndarray,
    ) -> BlockResult:
        """Propagate n samples from the plant's current sample k (the plant is not changed).

        s_prev, u_prev: each servo's S_{k-1} (m) and u_{k-1}; dither: the commands' dither
        parts D_k..D_k+n (n + 1 rows of 4, m); rows: the load rows of samples k+1..k+n (n rows).
        """
        p = self.plant
        nx, nq = self.nx, self.nq
        hs = np.array([law.held_s for law in self.laws])
        hu = np.array([law.held_u for law in self.laws])
        W = np.zeros((n + 1, nq + 8))
        W[0, :nq] = p.load_row[:nq]
        W[1:, :nq] = rows[:, :nq]
        # the command in effect at sample k, minus the law's part of it (module docstring)
        W[0, nq : nq + 4] = p.ram - (hs * s_prev + hu * u_prev)
        W[1:, nq : nq + 4] = dither[:-1]
        W[:, nq + 4 :] = dither
        keys = p.wind_keys((p.k + np.arange(n + 1)) * p.dt_s)
        Z = np.empty((n + 1, nx + 8))
        Z[0, :nx] = p.x
        Z[0, nx : nx + 4] = s_prev
        Z[0, nx + 4 :] = u_prev
        out = np.empty((n + 1, N_OUTPUTS + 4))
        i = 0
        while i <= n:
            j = i + 1
            while j <= n and keys[j] == keys[i]:
                j += 1
            cl = self._closed_loop(int(keys[i]))
            stop = min(j, n)  # states z_i+1..z_stop
            if stop > i:
                Z[i + 1 : stop + 1] = propagate_lti(cl.eig, cl.A, cl.B, Z[i], W[i:stop])
            out[i:j] = Z[i:j] @ cl.O.T + W[i:j] @ cl.P.T
            i = j
        return BlockResult(Z, out[:, :N_OUTPUTS], out[:n, N_OUTPUTS:], dither[:n], rows)

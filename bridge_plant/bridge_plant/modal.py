"""Continuous-time modal model of the deck with four physical stays: x' = A x + B u, y = C x + D u.

Model (thesis chapters II-III, appendices 1-2; bridge_plant/README.md, "Physics")
----------------------------------------------------------------------------------
Modal coordinates q = [g_1..g_N, f_1..f_N] (bending g in m, torsion f in rad) for the modes
n of `modes` with X_n = Y_n = sin(n pi x / l) (eq 30). The deck alone (no stays) has the
bare-deck generalized stiffness M_n wbar_gn^2, I_n wbar_fn^2 (eq 29), M_n = m l/2,
I_n = I_s l/2 (eq 34). Mode 1's bare frequencies are eq 27 solved for wbar (Bridge
properties); for n > 1 eq 29 with the sine modes gives wbar_gn = n^2 wbar_g1 (EI, 4th order)
and wbar_fn = n wbar_f1 (GJ, 2nd order).

Stays are FOUR separate elastic members (appendix 1), cable c at x_c in {a, l - a},
side s_c = +1 (left, z1 = W + (B/2) theta) or -1 (right, z2 = W - (B/2) theta). With the
thesis's sign (W, nu positive DOWN, which stretches the stay):

    nu_c  = W(x_c) + s_c (B/2) theta(x_c) = Phi_c q              (eq 1-12)
    dT_c  = (E0 A0 / l0) (nu_c sin(phi) + S_c)                   (eqs 1-3, 1-4)
    T_c   = T0 + dT_c                                            (eq 1-2)

The stay pulls the deck up along the stay: vertical force on the deck (positive down)
-T_c sin(phi). Its dead-load part -T0 sin(phi), together with the deck's weight and the
static deflection, is the static equilibrium about which q is measured (T0 is by definition
the stay tension in that state), so the dynamic point load is P_c = -dT_c sin(phi) (eq 1-6).
Projected on the modes by virtual work (delta nu_c = Phi_c delta q):

    Q_stay = Phi^T P = -k sin^2(phi) Phi^T Phi q - k sin(phi) Phi^T S,   k = E0 A0/l0.

Nothing here assumes a = l/3 or that modes decouple: the eq-27 frequencies and the eq-32/33
decoupling (Gamma_g, Gamma_f of eq 41) come out of Phi (tested).

Finding about the presets: with the reconstructed stays (l0 = 54.95 m, phi = 33.7 deg) the
stays alone give more than the thesis's w_g^2, w_f^2, so eq 27 makes the bare-deck wbar^2
NEGATIVE (Bridge 1: -33.4 and -32.7 rad^2/s^2). The model uses them as they are: the linear
dynamics only see deck + stays = M w^2 (positive), which is exactly the thesis's system,
but a negative bare-deck stiffness is not physical, and with eq 29 it makes every mode
n >= 2 unstable, so ModalModel refuses modes > 1 for these presets.

Damping: C_n = 2 J w_n M_n with the WITH-stays w_n (eq 28). Self-excited loads (eqs 3-4,
2-8, 2-9) projected on the sine modes (G_kn = l/2 delta_kn, eq 2-26):
Q_se,g_n = M (H1 g_n' + H2 f_n' + H3 f_n), Q_se,f_n = I (A1 g_n' + A2 f_n' + A3 f_n), with the
eq-35 coefficients at the current mean wind and w* = w_f (as in the response, eqs 5, 56), the
same w* for every mode as in eqs 2-8/2-9. Buffeting: generalized loads F_n, M_n (eq 24) as inputs.

State space: x = [q, q'] (m, rad; m/s, rad/s), inputs u = [S_1..S_4, F_1..F_N, M_1..M_N]
(ram displacements in CABLES order, m; generalized buffeting loads, N and N m).

Output vector y = C x + D u (`output_matrices`; REP-103, z up), rows named by the ROW_* slices:
anchorage displacement -nu_c (m, up), velocity (m/s) and acceleration (m/s^2, from the
equations of motion), stay tension change dT_c (N), midspan side displacements
z_left = -(W + B/2 theta)(l/2), z_right = -(W - B/2 theta)(l/2) (m, up) and their velocities.
CHANNEL_ROWS gives each sensor channel kind (bridge_plant.sensors) its rows.

Plain module: no ROS import.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bridge_graph.contract import CABLES, side_sign
from bridge_plant.aero import aero_coefficients
from bridge_plant.bridge import Bridge

#: Length of the output vector y of ModalModel.output_matrices.
N_OUTPUTS = 20
#: Row slices of the output vector (REP-103, z up; per cable in CABLES order):
ROW_DISP = slice(0, 4)  # anchorage displacement, m, up
ROW_VEL = slice(4, 8)  # anchorage velocity, m/s
ROW_ACC = slice(8, 12)  # anchorage acceleration, m/s^2
ROW_DT = slice(12, 16)  # stay tension change dT (tension T0 + dT), N
ROW_Z = slice(16, 18)  # midspan z_left, z_right, m, up
ROW_VZ = slice(18, 20)  # midspan vz_left, vz_right, m/s
#: Output rows of each sensor channel kind (bridge_plant.sensors.CHANNELS).
CHANNEL_ROWS: dict[str, slice] = {
    "anchorage_displacement": ROW_DISP,
    "anchorage_velocity": ROW_VEL,
    "anchorage_acceleration": ROW_ACC,
    "stay_tension": ROW_DT,
    "deck_displacement": ROW_Z,
    "deck_velocity": ROW_VZ,
}


@dataclass(frozen=True)
class Stay:
    """One stay: cable id, anchorage x (m) and side sign (+1 left, -1 right)."""

    name: str
    x_m: float
    side: float


class ModalModel:
    """Continuous-time modal deck + four physical stays (see module docstring).

    Attributes (SI): modes, n_q = 2N, Phi (4, 2N) anchorage displacement (thesis sign, down)
    per unit q, mass (2N,) generalized masses, k0 (2N, 2N) bare-deck stiffness, k_stay
    (2N, 2N), b_ram (2N, 4) generalized force per m of ram, damping (2N, 2N).
    """

    def __init__(
        self,
        bridge: Bridge,
        modes: Sequence[int] = (1,),
        omega_star_radps: float | None = None,
    ) -> None:
        modes = tuple(int(n) for n in modes)
        if not modes or any(n < 1 for n in modes) or len(set(modes)) != len(modes):
            raise ValueError(f"modes must be distinct positive integers, got {modes}")
        self.bridge = bridge
        self.modes = modes
        N = len(modes)
        self.n_modes = N
        self.n_q = 2 * N
        b = bridge
        l_m, B = b.span_m, b.width_m
        a = b.anchorage_x_m
        station_x_m = {"a": a, "b": l_m - a}  # cable ids are <station>_<side>
        self.stays = tuple(Stay(c, station_x_m[c.rsplit("_", 1)[0]], side_sign(c)) for c in CABLES)
        self.omega_star_radps = float(
            b.omega_f_radps if omega_star_radps is None else omega_star_radps
        )
        n_arr = np.array(modes, dtype=float)
        # Mode shapes at the anchorages: Phi maps q -> nu (thesis sign, down positive).
        phi_mat = np.zeros((4, self.n_q))
        for c, st in enumerate(self.stays):
            shape = np.sin(n_arr * math.pi * st.x_m / l_m)
            phi_mat[c, :N] = shape
            phi_mat[c, N:] = st.side * (B / 2.0) * shape
        self.Phi = phi_mat
        # Midspan W and theta per unit q; side displacements z1 = W + B/2 th, z2 = W - B/2 th.
        mid = np.sin(n_arr * math.pi / 2.0)
        zmid = np.zeros((2, self.n_q))
        zmid[0, :N] = mid
        zmid[0, N:] = (B / 2.0) * mid
        zmid[1, :N] = mid
        zmid[1, N:] = -(B / 2.0) * mid
        self.Zmid = zmid
        M, I = b.generalized_mass_kg, b.generalized_inertia_kgm2
        self.mass = np.concatenate([np.full(N, M), np.full(N, I)])
        # Bare-deck stiffness (eq 29 with sine modes, mode 1 from eq 27).
        wg2 = b.omega_g_bare_sq_radps2 * n_arr**4
        wf2 = b.omega_f_bare_sq_radps2 * n_arr**2
        self.omega_bare_sq = np.concatenate([wg2, wf2])
        self.k0 = np.diag(self.mass * self.omega_bare_sq)
        k = b.stay_stiffness_npm
        sphi = math.sin(b.stay_angle_rad)
        self.k_axial = k
        self.sin_phi = sphi
        self.k_stay = k * sphi**2 * phi_mat.T @ phi_mat
        self.b_ram = -k * sphi * phi_mat.T
        k_struct = self.k0 + self.k_stay
        self.omega_with_stays = np.sqrt(np.clip(np.diag(k_struct) / self.mass, 0.0, None))
        if np.any(
            np.linalg.eigvalsh(np.diag(self.mass**-0.5) @ k_struct @ np.diag(self.mass**-0.5))
            <= 0.0
        ):
            raise ValueError(
                f"modes {modes}: deck + stay stiffness is not positive definite (the bare-deck "
                "frequencies implied by eq 27 and eq 29 make a higher mode unstable); use fewer "
                "modes"
            )
        zeta = np.concatenate([np.full(N, b.zeta_g), np.full(N, b.zeta_f)])
        self.damping = np.diag(2.0 * zeta * self.omega_with_stays * self.mass)
        self.n_in = 4 + self.n_q  # rams, then F_1..F_N, M_1..M_N

    # -- aerodynamics ---------------------------------------------------------------------
    def aero_matrices(self, u_mps: float) -> tuple[np.ndarray, np.ndarray]:
        """Generalized self-excited (damping, stiffness) matrices (2N, 2N) at mean wind u.

        Q_se = C_se q' + K_se q (forces, N and N m); eq-35 coefficients at w* (rad/s), applied
        at every u >= 0 exactly as the analysis does (bridge_plant.aero: a table with A2*(0) != 0
        gives a small aerodynamic term even in still air).
        """
        N = self.n_modes
        c_se = np.zeros((self.n_q, self.n_q))
        k_se = np.zeros((self.n_q, self.n_q))
        co = aero_coefficients(self.bridge, u_mps, self.omega_star_radps)
        M, I = self.mass[0], self.mass[N]
        for i in range(N):
            g, f = i, N + i
            c_se[g, g] = M * co.H1
            c_se[g, f] = M * co.H2
            k_se[g, f] = M * co.H3
            c_se[f, g] = I * co.A1
            c_se[f, f] = I * co.A2
            k_se[f, f] = I * co.A3
        return c_se, k_se

    def continuous(self, u_mps: float) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of x' = A x + B u at mean wind u (m/s); x = [q, q'], u = [S, F, M]."""
        n = self.n_q
        c_se, k_se = self.aero_matrices(u_mps)
        minv = 1.0 / self.mass
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -minv[:, None] * (self.k0 + self.k_stay - k_se)
        A[n:, n:] = -minv[:, None] * (self.damping - c_se)
        Bm = np.zeros((2 * n, self.n_in))
        Bm[n:, :4] = minv[:, None] * self.b_ram
        Bm[n:, 4:] = np.diag(minv)
        return A, Bm

    def output_matrices(self, u_mps: float) -> tuple[np.ndarray, np.ndarray]:
        """(C, D) of the output vector y = C x + D u (REP-103 signs), N_OUTPUTS rows.

        Rows (the ROW_* slices): anchorage displacement (m, up), velocity (m/s), acceleration
        (m/s^2), tension change dT (N), midspan z_left, z_right (m, up), their velocities (m/s).
        """
        n = self.n_q
        A, Bm = self.continuous(u_mps)
        nx = 2 * n
        C = np.zeros((N_OUTPUTS, nx))
        D = np.zeros((N_OUTPUTS, self.n_in))
        C[ROW_DISP, :n] = -self.Phi
        C[ROW_VEL, n:] = -self.Phi
        C[ROW_ACC, :] = -self.Phi @ A[n:, :]
        D[ROW_ACC, :] = -self.Phi @ Bm[n:, :]
        C[ROW_DT, :n] = self.k_axial * self.sin_phi * self.Phi
        D[ROW_DT, :4] = self.k_axial * np.eye(4)
        C[ROW_Z, :n] = -self.Zmid
        C[ROW_VZ, n:] = -self.Zmid
        return C, D

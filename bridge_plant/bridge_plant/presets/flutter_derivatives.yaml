# Flutter derivatives of the Sitka Harbor Bridge deck (thesis figure 6), RECONSTRUCTED.
#
# The thesis's figure 6 (H1*, A2* against the reduced velocity Ur = 2 pi u / (B w*)) survives
# only as a caption, so this table is a reconstruction (the reasons below); replace it with
# measured data when you have them (same keys; any strictly increasing 'ur' grid).
#
# Normalization (eqs 3-5): F_se = 1/2 rho u^2 (2B) [K H1* wdot/u + K H2* B thetadot/u + K^2 H3* theta],
# M_se = 1/2 rho u^2 (2B^2) [K A1* wdot/u + K A2* B thetadot/u + K^2 A3* theta], K = B w*/u.
# All derivatives dimensionless; ur dimensionless. Linear interpolation between rows;
# outside [ur_min, ur_max] results are flagged "beyond the data" (the thesis's data end at 10).
#
# H1*(Ur) = -(dC_L/dpsi) Ur / (2 pi), dC_L/dpsi = 1.5  -- reconstructed: quasi-steady lift
#   damping with the thesis's own lift slope on its reference width 2B (eqs 3, 90), drag neglected.
# A2*(Ur) = 0.05989 (Ur - 2.5)  -- reconstructed: negative (stabilizing) at low Ur as bluff
#   decks are, and equal to 2 J_f I_s/(rho B^4) = 0.11672 at Ur = 4.449, the reduced velocity
#   at which the thesis's two flutter speeds (69.52 and 46.02 m/s, w* = w_f) both fall.
# H2*, H3*, A1*, A3* = 0  -- thesis chapter VII ("found to be negligible").
# H4*, A4* = 0  -- not used by the thesis.
source: "reconstructed: thesis figure 6 lost in the OCR; A2* through the torsional flutter point, H1* quasi-steady"
units: "dimensionless (ur and all derivatives)"
ur: [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5, 6.0, 6.5, 7.0, 7.5, 8.0, 8.5, 9.0, 9.5, 10.0]
H1: [-0.0, -0.119366, -0.238732, -0.358099, -0.477465, -0.596831, -0.716197, -0.835563, -0.95493, -1.074296, -1.193662, -1.313028, -1.432394, -1.551761, -1.671127, -1.790493, -1.909859, -2.029226, -2.148592, -2.267958, -2.387324]
H2: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
H3: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
H4: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
A1: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
A2: [-0.149725, -0.11978, -0.089835, -0.05989, -0.029945, 0.0, 0.029945, 0.05989, 0.089835, 0.11978, 0.149725, 0.17967, 0.209615, 0.23956, 0.269505, 0.29945, 0.329395, 0.35934, 0.389285, 0.41923, 0.449175]
A3: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
A4: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

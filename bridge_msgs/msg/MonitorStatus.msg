# What the monitor computed over its sliding window: deck motion, control power, identified modes
# and flutter margins. SI units. NaN marks a value the monitor cannot compute yet.

# Status levels, the same values as diagnostic_msgs/DiagnosticStatus (uint8 here, not byte).
uint8 OK=0
uint8 WARN=1
uint8 ERROR=2
uint8 STALE=3

# stamp: time of the newest sample in the window; frame_id: "bridge".
std_msgs/Header header

# Length of the sliding window, s, and how much of it holds data, s.
float64 window_s
float64 window_filled_s

# Mean wind speed at deck height over the window, m/s.
float64 mean_wind_mps

# Standard deviation over the window of the midspan edge displacements z_left and z_right, m.
float64 sigma_z_left_m
float64 sigma_z_right_m

# Per tendon, in the order of cable_ids: window mean of the instantaneous power -T dS/dt (W;
# thesis eq 132's quantity, positive = power delivered by the ram), its RMS (W) and peak |.| (W).
string[] cable_ids
float64[] tendon_mean_power_w
float64[] tendon_rms_power_w
float64[] tendon_peak_power_w

# Sum over the four tendons: window mean (W and mechanical hp), RMS and peak |.| of the summed
# instantaneous power (W).
float64 total_mean_power_w
float64 total_mean_power_hp
float64 total_rms_power_w
float64 total_peak_power_w

# Identified modes (output-only, over the window), in order bending, torsion: natural frequency
# (Hz), damping ratio (-), and their standard uncertainties.
string[] mode_names
float64[] mode_frequency_hz
float64[] mode_damping_ratio
float64[] mode_frequency_std_hz
float64[] mode_damping_ratio_std

# Characteristic polynomial of the identified poles in s (rad/s), highest power first, leading 1.
float64[] polynomial_coefficients

# Zimmerman-Weissenburger flutter margin F of the identified pair of modes, (rad/s)^4; positive
# = stable, zero at flutter; and its standard uncertainty (the SSI's jackknife), (rad/s)^4.
float64 zw_margin
float64 zw_margin_std

# Last Hurwitz determinant of the identified polynomial, normalized (dimensionless); positive =
# stable; and its standard uncertainty (jackknife, dimensionless).
float64 hurwitz_margin
float64 hurwitz_margin_std

# Predicted flutter speed at deck height from the trend of the torsional decay rate against mean
# wind, m/s, and its standard uncertainty, m/s. prediction_valid is false (and both NaN) while the
# data cannot support a prediction.
bool prediction_valid
float64 predicted_flutter_speed_mps
float64 predicted_flutter_speed_std_mps

# The fields above come from output-only identification of the deck as it is: the closed loop
# while the tendons control it. The two groups below answer the operator's questions under
# control (bridge_monitor.closed_loop_id):
#
# Control lost: the open-loop deck (rams at neutral), identified through the tendons' probe
# dither while they control the deck, or output-only while no tendon is active. Modes in order
# bending, torsion: natural frequency (Hz), damping ratio (-) and their standard uncertainties.
# Margins as zw_margin / hurwitz_margin above, each with its standard uncertainty (the fitted
# modes' covariance propagated to first order; the jackknife's when output-only); the predicted
# flutter speed (m/s, at deck height) and its std from the trend of the open-loop torsional decay
# rate against mean wind.
# control_lost_source: how the open loop was obtained; control_lost_reason: "ok" or why a value
# is missing (NaN).
string control_lost_source
string[] open_loop_mode_names
float64[] open_loop_mode_frequency_hz
float64[] open_loop_mode_damping_ratio
float64[] open_loop_mode_frequency_std_hz
float64[] open_loop_mode_damping_ratio_std
float64 control_lost_zw_margin
float64 control_lost_zw_margin_std
float64 control_lost_hurwitz_margin
float64 control_lost_hurwitz_margin_std
bool control_lost_prediction_valid
float64 control_lost_flutter_speed_mps
float64 control_lost_flutter_speed_std_mps
string control_lost_reason

# Control on: the identified open loop closed with each tendon's own law (learned from its
# TendonLaw topic and the modes of its commands). Closed-loop oscillatory poles (frequency Hz,
# damping ratio -), margins of the closed-loop polynomial with their standard uncertainties (the
# open loop's covariance of frequency, damping ratio and gain propagated to first order through
# the closed loop), and the wind speed (m/s) at which the closed loop would lose stability if the
# open-loop trend continued (with its std).
float64[] closed_loop_mode_frequency_hz
float64[] closed_loop_mode_damping_ratio
float64 control_on_zw_margin
float64 control_on_zw_margin_std
float64 control_on_hurwitz_margin
float64 control_on_hurwitz_margin_std
bool control_on_prediction_valid
float64 control_on_flutter_speed_mps
float64 control_on_flutter_speed_std_mps
string control_on_reason

# Overall status level (OK, WARN, ERROR, STALE) and a short human-readable reason.
uint8 level
string message

# The control law one tendon applies, and its probe dither (thesis eqs 12-15, 134).
#
# Published by each tendon on /bridge/tendon/<cable>/law with transient-local durability
# (latched): once when it is configured and again on every parameter change, so a monitor that
# starts later still learns it. The law: dS/dt + R1 S = R1 R0i L_i[nu], L_i = d^k/dt^k with k = 0,
# 1, 2 for a displacement, velocity or acceleration sensor, nu = -(anchorage displacement, up).
# Whether the law is in force is the mode of each TendonCommand.

# stamp: when this law took effect (the node's clock); frame_id: "tendon_<cable_id>".
std_msgs/Header header

# One of a_left, a_right, b_left, b_right.
string cable_id

# displacement | velocity | acceleration.
string sensor

# Servo loop gain R1, 1/s.
float64 r1_per_s

# Gain R0i; unit 1, s or s^2 for a displacement, velocity or acceleration sensor.
float64 r0

# Dither: period of both multisines (s), RMS at one ram of the bending (all rams in phase) and
# torsion (left +, right -) multisines (m; 0 = off), and their bands [lo, hi] (Hz).
float64 dither_period_s
float64 dither_bending_rms_m
float64 dither_torsion_rms_m
float64[2] dither_bending_band_hz
float64[2] dither_torsion_band_hz

# Each pattern's second band, its gain band, with its own RMS (m; 0 = off) and [lo, hi] (Hz):
# lines away from the resonance that measure the modal gain (the deck's static compliance), on
# which the closed loop's slow poles depend. Same period and phases rule as the first band.
float64 dither_bending_gain_rms_m
float64 dither_torsion_gain_rms_m
float64[2] dither_bending_gain_band_hz
float64[2] dither_torsion_gain_band_hz

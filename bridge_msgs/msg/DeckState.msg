# Vertical motion of both deck edges at midspan (x = l/2).
#
# REP-103: SI units, z up. Left edge z1 = W + (B/2) theta, right edge z2 = W - (B/2) theta, with W
# the vertical deflection of the deck's centre line and theta its rotation (thesis eqs 97, 102).
# Positive values are upward displacements from the dead-load position.

# stamp: sample time; frame_id: "deck_midspan".
std_msgs/Header header

# Position of the station along the span from the left pier, m (l/2 for midspan).
float64 station_x_m

# Left-edge vertical displacement z1, m, positive up.
float64 z_left_m

# Right-edge vertical displacement z2, m, positive up.
float64 z_right_m

# Left-edge vertical velocity dz1/dt, m/s, positive up.
float64 z_left_velocity_mps

# Right-edge vertical velocity dz2/dt, m/s, positive up.
float64 z_right_velocity_mps

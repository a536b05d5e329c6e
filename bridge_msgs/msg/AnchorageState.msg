# Motion of the deck at one stay-cable anchorage, and that stay's tension.
#
# Frame and signs follow REP-103: SI units, z up. displacement_m is the vertical deck
# displacement at the anchorage from its dead-load position, positive UP. The thesis measures
# the anchorage motion nu positive DOWN (the direction that stretches the stay): nu = -displacement_m.
# Cables: station a at x = l/3, station b at x = 2l/3 along the span; side left is
# z1 = W + (B/2) theta, side right is z2 = W - (B/2) theta.

string CABLE_A_LEFT=a_left
string CABLE_A_RIGHT=a_right
string CABLE_B_LEFT=b_left
string CABLE_B_RIGHT=b_right

# stamp: time the sample was taken (sim time under use_sim_time); frame_id: "anchorage_<cable_id>".
std_msgs/Header header

# One of a_left, a_right, b_left, b_right.
string cable_id

# Vertical deck displacement at the anchorage, m, positive up (REP-103).
float64 displacement_m

# Vertical deck velocity at the anchorage, m/s, positive up.
float64 velocity_mps

# Vertical deck acceleration at the anchorage, m/s^2, positive up (what an accelerometer measures,
# gravity removed).
float64 acceleration_mps2

# Total stay tension T0 + dT, N, positive in tension. NaN when the stay carries no load cell.
float64 stay_tension_n

# True while the stay equations do not hold: |dT| >= T0 (thesis appendix 1, eq 1-7).
bool slack

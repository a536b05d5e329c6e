# Command to the hydraulic ram of one active tendon (stay cable), thesis eqs 12-15.
#
# The ram displacement S is the elongation the ram adds to the stay: positive S adds tension
# (dT = (E0 A0 / l0) (nu sin(phi) + S), thesis eq 106). S = 0 is neutral (dead-load position).

uint8 MODE_INACTIVE=0  # controller not active: ram held at neutral, S = 0
uint8 MODE_ACTIVE=1    # closed-loop control: S follows the servo law
uint8 MODE_HOLD=2      # ram held at its last position (e.g. a limit or slack protection engaged)
uint8 MODE_FAULT=3     # fault (stale or invalid input): ram returning smoothly to neutral

# stamp: stamp of the AnchorageState sample this command answers (not the time it was sent);
# frame_id: "tendon_<cable_id>".
std_msgs/Header header

# One of a_left, a_right, b_left, b_right.
string cable_id

# Commanded ram displacement S, m, positive adds stay tension; held (zero-order hold) until the
# next command.
float64 ram_displacement_m

# Ram velocity dS/dt over the commanded interval, m/s, same sign as S.
float64 ram_velocity_mps

# One of the MODE_* constants.
uint8 mode

# The probe dither's part of ram_displacement_m, m (0 when the dither is off or the tendon is not
# ACTIVE): a known periodic excitation that lets the monitor identify the deck under control
# (bridge_controller.dither; its settings are on the tendon's law topic, bridge_msgs/TendonLaw).
float64 dither_m

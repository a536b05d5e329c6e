# Wind at deck height (an anemometer on the deck, or the simulated wind).
#
# Axes: the mean wind blows across the deck (along-wind = the x axis of the wind frame);
# vertical positive up (REP-103).

# stamp: sample time; frame_id: "wind".
std_msgs/Header header

# Height above the water of this measurement, m (the deck height Z* of the thesis).
float64 height_m

# Mean wind speed at deck height, m/s (the thesis's u-bar; over the averaging period of the source).
float64 mean_speed_mps

# Longitudinal (along-wind) turbulent fluctuation u', m/s, positive downwind.
float64 u_fluctuation_mps

# Vertical turbulent fluctuation w', m/s, positive up.
float64 w_fluctuation_mps

# Parameters of the four tendon controllers (ROS 2 parameter file).
#
#   ros2 run bridge_controller tendon --ros-args -r __node:=tendon_a_left \
#       --params-file $(installed share/bridge_controller/config/tendons.yaml)
#
# "/**" holds what the four share; each tendon_<cable> section names its cable. The in-process
# simulator reads the same file with bridge_controller.params.tendon_configs().
# Units are in the names. Stay data are Bridge 1's (bridge_plant preset sitka.yaml: T0 = 2.772 MN
# reconstructed, E0 A0 / l0 = 1.586e11 * 1.045e-2 / 54.9486 m = 3.0162e7 N/m, phi = 33.69 deg);
# override them for another bridge.
/**:
  ros__parameters:
    input_type: anchorage          # anchorage (bridge_msgs/AnchorageState) | imu (sensor_msgs/Imu)
    input_qos: reliable            # best_effort for sensor drivers (qos_profile_sensor_data)
    input_depth: 100
    use_measured_tension: true
    # Control law (thesis eqs 12-15, 134): acceleration feedback eps = 0.1, tau = 10 (DESIGN 5).
    sensor: acceleration
    gain_form: nondimensional
    eps: 0.1
    tau: 10.0
    omega_f_radps: 8.589           # Bridge 1's w_f (5.6863 for Bridge 2)
    hold: foh
    ram_output: interval_mean
    derive_from: ""                # use the sensor's own measured quantity
    # Safety
    stroke_m: 0.3
    velocity_mps: 0.5
    t0_n: 2772000.0
    stay_stiffness_npm: 30162000.0
    sin_phi: 0.5547
    slack_fraction: 0.8
    watchdog_timeout_s: 0.5
    neutral_ramp_s: 2.0
    recovery_samples: 3
    watchdog_period_s: 0.05
    diagnostics_period_s: 1.0
    auto_configure: true
    auto_activate: false

tendon_a_left:
  ros__parameters:
    cable: a_left

tendon_a_right:
  ros__parameters:
    cable: a_right

tendon_b_left:
  ros__parameters:
    cable: b_left

tendon_b_right:
  ros__parameters:
    cable: b_right

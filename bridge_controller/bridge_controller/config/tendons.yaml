# Parameters of the four tendon controllers (ROS 2 parameter file).
#
#   ros2 run bridge_controller tendon --ros-args -r __node:=tendon_a_left \
#       --params-file $(installed share/bridge_controller/config/tendons.yaml)
#
# Each /**/tendon_<cable> section names its cable, under any namespace (-r __ns:=/NAME); "/**"
# holds what the four share. Every other
# parameter takes the schema's default (bridge_controller/schema.py; `ros2 run ... --ros-args
# -p ...` or a scenario's parameters override them): the thesis's acceleration feedback
# (eps 0.1, tau 10) and Bridge 1's stays and torsional frequency. For another bridge give its
# omega_f_radps, t0_n, stay_stiffness_npm and sin_phi; a scenario with `bridge:` derives them.
/**:
  ros__parameters:
    auto_configure: true

/**/tendon_a_left:
  ros__parameters:
    cable: a_left

/**/tendon_a_right:
  ros__parameters:
    cable: a_right

/**/tendon_b_left:
  ros__parameters:
    cable: b_left

/**/tendon_b_right:
  ros__parameters:
    cable: b_right

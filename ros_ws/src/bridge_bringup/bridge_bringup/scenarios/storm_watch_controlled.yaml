# The flutter watch under control: storm_watch_uncontrolled's hour-long storm (20 to 50 m/s),
# with the main job's control (acceleration feedback, eps 0.1, tau 10) and its probe dither,
# watched by the monitor with its default 600 s window. The question the monitor answers: if
# the tendons stopped now, would the deck flutter (control-lost margin and predicted flutter
# speed of the open-loop deck, identified through the dither), and how far is the controlled
# deck from flutter (control-on margin)? The controlled deck stays stable to the end.
#
#   bridge-run storm_watch_controlled          (also: ros2 run bridge_bringup run storm_watch_controlled)
#
# Takes about 20-25 minutes of wall time here. What the monitor finds in this storm is measured
# in process by bridge_monitor/benchmarks/storm_watch_controlled.py (BENCHMARKS.md).
name: storm_watch_controlled
description: >-
  Bridge 2 (flexible) in a storm building from 20 to 50 m/s over 60 minutes under the main job's tendon control with the probe dither, watched by the monitor with its default 600 s window: control-lost (open-loop) and control-on (closed-loop) margins and predicted flutter speeds as the storm passes the uncontrolled flutter speed (46.02 m/s at t = 3122 s). The controlled deck stays stable; the run ends at 4000 s.
duration_s: 4000
# The bridge and the sample rate: the plant's preset, rate and duration, the tendons' w_f,
# stay data and dither bands, and the monitor's frequencies are derived from them.
bridge: flexible
rate_hz: 100.0
grouping: single_process
executor: events
main: plant
clean_exit_codes: [0]
startup_timeout_s: 60
record: true
report: true
x-tendon-params: &tendon_params
  # time from the samples' stamps (the lockstep plant paces them): no /clock on the data path
  time_source: stamps
  sensor: acceleration
  eps: 0.1
  tau: 10.0
  # the main job's dither (storm.yaml) with a 100 s period: six periods per 600 s window
  dither_bending_rms_m: 0.003
  dither_torsion_rms_m: 0.006
  dither_period_s: 100.0
  dither_bending_gain_rms_m: 0.008
  dither_torsion_gain_rms_m: 0.004
nodes:
  plant:
    package: bridge_plant
    executable: plant
    node_class: bridge_plant.plant_node:PlantNode
    parameters:
      wind_schedule: pkg://bridge_bringup/scenarios/storm_watch_wind.csv
      seed: 1
      clock_mode: lockstep
      command_timeout_s: 5.0
      startup_wait_s: 30.0
      sensor_noise: typical
  supervisor:
    package: bridge_controller
    executable: supervisor
    node_class: bridge_controller.supervisor_node:SupervisorNode
    parameters:
      use_sim_time: true
      activate_above_mps: 20.5
      deactivate_below_mps: 19.0
      mean_window_s: 10.0
  tendon_a_left:
    package: bridge_controller
    executable: tendon
    node_class: bridge_controller.tendon_node:TendonNode
    params_files: [pkg://bridge_controller/config/tendons.yaml]
    parameters: *tendon_params
  tendon_a_right:
    package: bridge_controller
    executable: tendon
    node_class: bridge_controller.tendon_node:TendonNode
    params_files: [pkg://bridge_controller/config/tendons.yaml]
    parameters: *tendon_params
  tendon_b_left:
    package: bridge_controller
    executable: tendon
    node_class: bridge_controller.tendon_node:TendonNode
    params_files: [pkg://bridge_controller/config/tendons.yaml]
    parameters: *tendon_params
  tendon_b_right:
    package: bridge_controller
    executable: tendon
    node_class: bridge_controller.tendon_node:TendonNode
    params_files: [pkg://bridge_controller/config/tendons.yaml]
    parameters: *tendon_params
  monitor:
    package: bridge_monitor
    executable: monitor
    node_class: bridge_monitor.monitor_node:MonitorNode
    parameters:
      use_sim_time: true
      window_s: 600.0
      identify_period_s: 10.0

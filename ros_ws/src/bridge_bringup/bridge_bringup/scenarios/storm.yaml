# The main job: a storm on Bridge 2 with active tendon control.
#
#   bridge-run storm          (also: ros2 run bridge_bringup run storm)
#
# Bridge 2 (flexible) in a storm whose mean wind builds from 30 m/s past the uncontrolled flutter speed (46.02 m/s, at t = 148 s) to 55 m/s (t = 220 s). The supervisor activates the four tendons (acceleration feedback, eps = 0.1, tau = 10) when the mean wind passes 35 m/s.
name: storm
description: >-
  Bridge 2 (flexible) in a storm whose mean wind builds from 30 m/s past the uncontrolled flutter speed (46.02 m/s, at t = 148 s) to 55 m/s (t = 220 s). The supervisor activates the four tendons (acceleration feedback, eps = 0.1, tau = 10) when the mean wind passes 35 m/s.
duration_s: 300
# The bridge and the sample rate: the plant's preset, rate and duration, the tendons' w_f,
# stay data and dither bands, and the monitor's frequencies are derived from them.
bridge: flexible
rate_hz: 100.0
# The loop (plant, supervisor, tendons) in one node group, the monitor and the recorder in
# another: the monitor's work never takes the loop's thread, each gets a core, and the job runs
# faster than in one group (BENCHMARKS.md, "The node group's batches").
grouping: loop_and_observers
executor: events
main: plant
clean_exit_codes: [0]
startup_timeout_s: 60
record: true
report: true
# Shared by the four tendons (on top of bridge_controller's tendons.yaml): the thesis's
# acceleration-feedback gains (the stays and w_f are derived from the bridge).
x-tendon-params: &tendon_params
  # time from the samples' stamps (the lockstep plant paces them): no /clock on the data path
  time_source: stamps
  sensor: acceleration
  eps: 0.1
  tau: 10.0
  # Probe dither (bridge_controller.dither), so that the monitor identifies the open-loop deck
  # under control: 3 and 6 mm RMS, 50 s period (three periods per 150 s window), in the bands
  # derived from the bridge's 0.536 / 0.905 Hz (bending +-10 %, torsion +-6 %), and gain bands
  # of 8 and 4 mm RMS from 0.97 to 1.81 Hz (derived: above the torsion band to 2 f_t), which
  # fix the deck's static compliance and so the closed-loop poles (BENCHMARKS.md).
  dither_bending_rms_m: 0.003
  dither_torsion_rms_m: 0.006
  dither_period_s: 50.0
  dither_bending_gain_rms_m: 0.008
  dither_torsion_gain_rms_m: 0.004
nodes:
  plant:
    package: bridge_plant
    executable: plant
    node_class: bridge_plant.plant_node:PlantNode
    parameters:
      wind_schedule: pkg://bridge_bringup/scenarios/storm_wind.csv
      seed: 1
      # sensors with datasheet-class noise, bias and quantization (bridge_plant.sensors)
      sensor_noise: typical
      clock_mode: lockstep
      command_timeout_s: 5.0
      startup_wait_s: 30.0
  supervisor:
    package: bridge_controller
    executable: supervisor
    node_class: bridge_controller.supervisor_node:SupervisorNode
    parameters:
      use_sim_time: true
      activate_above_mps: 35.0
      deactivate_below_mps: 32.0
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
      window_s: 150.0  # identification needs >= 120 s of data
      identify_period_s: 5.0

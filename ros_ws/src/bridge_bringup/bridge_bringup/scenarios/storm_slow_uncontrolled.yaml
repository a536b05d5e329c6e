# A slowly building storm without control: the monitor's flutter margin falls through zero
# before the deck flutters; the plant detects the divergence and the run stops.
#
#   bridge-run storm_slow_uncontrolled          (also: ros2 run bridge_bringup run storm_slow_uncontrolled)
#
# Bridge 2 (flexible) in a storm like the main job's but building more slowly (30 to 55 m/s over 20 minutes), with no tendon control. Above the flutter speed (46.02 m/s) the torsional response grows; the plant detects the divergence, reports the time and wind speed, and stops cleanly (exit code 3, counted as the clean end of this run).
name: storm_slow_uncontrolled
description: >-
  Bridge 2 (flexible) in a storm like the main job's but building more slowly (30 to 55 m/s over 20 minutes), with no tendon control. Above the flutter speed (46.02 m/s) the torsional response grows; the plant detects the divergence, reports the time and wind speed, and stops cleanly (exit code 3, counted as the clean end of this run).
duration_s: 1800
# The bridge and the sample rate: the plant's preset, rate and duration, the tendons' w_f,
# stay data and dither bands, and the monitor's frequencies are derived from them.
bridge: flexible
rate_hz: 100.0
grouping: single_process
executor: events
main: plant
clean_exit_codes: [3]
startup_timeout_s: 60
record: true
report: true
nodes:
  plant:
    package: bridge_plant
    executable: plant
    node_class: bridge_plant.plant_node:PlantNode
    parameters:
      wind_schedule: pkg://bridge_bringup/scenarios/storm_slow_wind.csv
      seed: 1
      # sensors with datasheet-class noise, bias and quantization (bridge_plant.sensors)
      sensor_noise: typical
      clock_mode: lockstep
      command_timeout_s: 5.0
      startup_wait_s: 0.0
  monitor:
    package: bridge_monitor
    executable: monitor
    node_class: bridge_monitor.monitor_node:MonitorNode
    parameters:
      use_sim_time: true
      window_s: 150.0  # identification needs >= 120 s of data
      identify_period_s: 5.0

# The flutter watch: an hour-long storm without control, watched by the monitor with its
# default 600 s window. The monitor predicts the flutter speed from the falling torsional
# damping before the wind gets there; the plant detects the divergence and the run stops.
#
#   bridge-run storm_watch_uncontrolled          (also: ros2 run bridge_bringup run storm_watch_uncontrolled)
#
# Takes about 17-20 minutes of wall time here (lockstep, as fast as the graph runs). Measured
# (seed 1, 2026-12-14): the first prediction at t = 2100 s (37.5 m/s), 40.2 +- 3.8 m/s; at
# 90 % of the flutter speed (t = 2570 s) 42.4 +- 3.6 m/s (-7.9 %); from there to 46.02 m/s,
# 89 % of the 1 Hz status messages within 10 % (worst -16 %); the ZW margin crosses zero at
# t = 3309 s (window-mean wind 45.2 m/s); the plant stops at t = 3637.7 s. (Measured before
# the sensor noise was turned on; the plant's stop does not change with it, the true response.)
name: storm_watch_uncontrolled
description: >-
  Bridge 2 (flexible) in a storm building from 20 to 50 m/s over 60 minutes, with no tendon control, watched by the monitor with its default 600 s window: the predicted flutter speed (from the trend of the identified torsional decay rate in independent windows) becomes available before the wind reaches 90 % of the flutter speed (41.4 m/s at t = 2570 s), with a standard deviation of a few m/s. Above 46.02 m/s the torsional response grows; the plant detects the divergence and stops cleanly (exit code 3, counted as the clean end of this run).
duration_s: 4000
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
      wind_schedule: pkg://bridge_bringup/scenarios/storm_watch_wind.csv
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
      window_s: 600.0
      identify_period_s: 10.0

"""The parameter schemas of the tendon node and the activation supervisor.

One table per node: every parameter's name, default, meaning with units, range and allowed
values. The tendon node declares its ROS parameters from TENDON; TendonConfig takes its defaults
from it; the in-process simulator builds its tendons through it (params.config_from_params);
the scenario loader checks a scenario's tendon and supervisor parameters against these tables.
The stay data and the torsional frequency default to Bridge 1's (bridge_plant preset sitka);
a scenario derives them from its own bridge (`derived`).

Plain Python: no rclpy.
"""

from __future__ import annotations

from bridge_graph.contract import (
    ANCHORAGE_PATTERN,
    CABLES,
    COMMAND_LEASE_PARAM,
    COMMAND_PATTERN,
    WIND_TOPIC,
    node_topic,
)
from bridge_graph.realtime import CPU_LIMIT_PARAM, PRIORITY_PARAM
from bridge_graph.schema import NodeSchema, Param

from .activation import OPERATOR_MODES

#: Every parameter of a tendon node (the controller's own and the node's I/O).
TENDON = NodeSchema(
    "tendon",
    (
        Param("cable", "a_left", "stay cable id", choices=CABLES, read_only=True),
        Param(
            "input_type",
            "anchorage",
            "input message: bridge_msgs/AnchorageState or sensor_msgs/Imu",
            choices=("anchorage", "imu"),
            read_only=True,
        ),
        Param(
            "input_topic",
            "",
            f"input topic; empty = {node_topic(ANCHORAGE_PATTERN)} beneath the node's namespace",
            read_only=True,
        ),
        Param(
            "command_topic",
            "",
            f"output topic; empty = {node_topic(COMMAND_PATTERN)} beneath the node's namespace",
            read_only=True,
        ),
        Param(
            "input_qos",
            "reliable",
            "input QoS reliability (best_effort for sensor drivers)",
            choices=("reliable", "best_effort"),
            read_only=True,
        ),
        Param("input_depth", 100, "input QoS keep-last depth", range=(1, 10000), read_only=True),
        Param(
            "time_source",
            "clock",
            "the tendon's time: clock (the node's ROS clock, /clock under use_sim_time, else "
            "the host's; the watchdog sees a silent sensor) or stamps (the samples' stamps: no "
            "/clock on the data path; only for a lockstep plant, whose samples come when the "
            "graph steps, so a silent input is a paused graph, not a fault)",
            choices=("clock", "stamps"),
            read_only=True,
        ),
        PRIORITY_PARAM,
        CPU_LIMIT_PARAM,
        COMMAND_LEASE_PARAM,
        Param(
            "input_rate_hz",
            0.0,
            "the input's sample rate, Hz, for counting lost samples from stamp gaps; 0 = the "
            "smallest stamp step seen",
            range=(0.0, 100000.0),
            read_only=True,
            derived="rate_hz",
        ),
        Param(
            "imu_axis",
            "z",
            "IMU linear_acceleration axis that is vertical",
            choices=("x", "y", "z"),
            read_only=True,
        ),
        Param(
            "imu_sign",
            1.0,
            "+1 if that axis points up, -1 if down",
            choices=(-1.0, 1.0),
            read_only=True,
        ),
        Param(
            "imu_gravity_mps2",
            0.0,
            "gravity to remove from the IMU axis reading, m/s^2 (0 if the driver removes it)",
            range=(0.0, 20.0),
            read_only=True,
        ),
        Param(
            "use_measured_tension",
            True,
            "use stay_tension_n for slack protection (NaN in a message = no load cell)",
        ),
        Param(
            "sensor",
            "acceleration",
            "sensor operator L_i (eq 11)",
            choices=("displacement", "velocity", "acceleration"),
            read_only=True,
        ),
        Param(
            "gain_form",
            "nondimensional",
            "gains as eps/tau (eq 134, with omega_f_radps) or direct r1_per_s/r0",
            choices=("nondimensional", "direct"),
        ),
        Param("eps", 0.1, "eps = R1 / w_f (eq 134), >= 0", range=(0.0, 1000.0)),
        Param("tau", 10.0, "tau = R0i w_f^2 (eq 134); sign per eq 135", range=(-1e6, 1e6)),
        Param(
            "omega_f_radps",
            8.589,
            "torsional frequency w_f of eq 134, rad/s (default: Bridge 1)",
            range=(1e-3, 1000.0),
            derived="omega_f_radps",
        ),
        Param("r1_per_s", 0.8589, "loop gain R1, 1/s (gain_form direct)", range=(0.0, 1e5)),
        Param(
            "r0",
            0.13556,
            "R0i = P_i / R (unit per sensor: 1, s, s^2; gain_form direct)",
            range=(-1e6, 1e6),
        ),
        Param(
            "hold",
            "foh",
            "servo input hold between samples",
            choices=("foh", "zoh"),
            read_only=True,
        ),
        Param(
            "ram_output",
            "interval_mean",
            "commanded value: mean of S over the held interval or the servo state S_k",
            choices=("interval_mean", "state"),
            read_only=True,
        ),
        Param(
            "derive_from",
            "",
            "empty: use the sensor's measured quantity; else differentiate "
            "this lower quantity (filtered)",
            choices=("", "displacement", "velocity"),
            read_only=True,
        ),
        Param(
            "derivative_filter_s",
            0.05,
            "derivative filter time constant, s",
            range=(1e-4, 10.0),
            read_only=True,
        ),
        Param("stroke_m", 0.3, "ram stroke limit |S|, m", range=(1e-6, 10.0)),
        Param("velocity_mps", 0.5, "ram velocity limit |dS/dt|, m/s", range=(1e-6, 100.0)),
        Param(
            "t0_n",
            2.772e6,
            "dead-load stay tension T0, N (0 disables slack protection)",
            range=(0.0, 1e9),
            derived="dead_load_tension_n",
        ),
        Param(
            "stay_stiffness_npm",
            3.0162e7,
            "stay axial stiffness E0 A0 / l0, N/m",
            range=(0.0, 1e12),
            derived="stay_stiffness_npm",
        ),
        Param(
            "sin_phi", 0.5547, "sine of the stay angle phi", range=(1e-3, 1.0), derived="sin_phi"
        ),
        Param(
            "slack_fraction",
            0.8,
            "the ram never takes |dT| past slack_fraction T0",
            range=(1e-3, 1.0),
        ),
        Param(
            "watchdog_timeout_s",
            0.5,
            "no valid sample for this long -> FAULT, s",
            range=(1e-3, 3600.0),
        ),
        Param(
            "neutral_ramp_s", 2.0, "shortest return of the ram to neutral, s", range=(1e-3, 3600.0)
        ),
        Param("recovery_samples", 3, "valid samples that end a FAULT", range=(1, 100000)),
        Param(
            "max_stamp_lead_s",
            0.5,
            "a sample stamped more than this ahead of the node's clock is rejected (future), s",
            range=(0.0, 86400.0),
        ),
        Param(
            "resync_samples",
            20,
            "consecutive duplicate or out-of-order stamps after which the tendon follows the "
            "stream's clock again (a sensor that restarted its stamps; never for stamps ahead "
            "of the node's clock, which FAULT after watchdog_timeout_s)",
            range=(1, 100000),
        ),
        Param(
            "dither_bending_rms_m",
            0.0,
            "probe dither: RMS of the bending multisine at this ram (rams in phase), m; 0 = off",
            range=(0.0, 0.1),
        ),
        Param(
            "dither_torsion_rms_m",
            0.0,
            "probe dither: RMS of the torsion multisine at this ram (left +, right -), m; 0 = off",
            range=(0.0, 0.1),
        ),
        Param(
            "dither_period_s",
            50.0,
            "probe dither period (line spacing 1/period), s",
            range=(1.0, 3600.0),
        ),
        Param(
            "dither_bending_lo_hz",
            0.728,
            "bending dither band low edge, Hz",
            range=(0.0, 100.0),
            derived="dither_bending_lo_hz",
        ),
        Param(
            "dither_bending_hi_hz",
            0.890,
            "bending dither band high edge, Hz",
            range=(0.0, 100.0),
            derived="dither_bending_hi_hz",
        ),
        Param(
            "dither_torsion_lo_hz",
            1.285,
            "torsion dither band low edge, Hz",
            range=(0.0, 100.0),
            derived="dither_torsion_lo_hz",
        ),
        Param(
            "dither_torsion_hi_hz",
            1.449,
            "torsion dither band high edge, Hz",
            range=(0.0, 100.0),
            derived="dither_torsion_hi_hz",
        ),
        # each pattern's gain band (bridge_controller.dither.gain_band; Bridge 1's edges here)
        *(
            Param(
                f"dither_{pattern}_gain_rms_m",
                0.0,
                f"probe dither: RMS of the {pattern} multisine's gain band at this ram, m; 0 = off",
                range=(0.0, 0.1),
            )
            for pattern in ("bending", "torsion")
        ),
        *(
            Param(
                f"dither_{pattern}_gain_{edge}_hz",
                value,
                f"{pattern} gain band {word} edge, Hz",
                range=(0.0, 100.0),
                derived=f"dither_{pattern}_gain_{edge}_hz",
            )
            for pattern in ("bending", "torsion")
            for edge, value, word in (("lo", 1.463, "low"), ("hi", 2.734, "high"))
        ),
        Param("dither_fade_s", 10.0, "dither fade-in after activation, s", range=(0.0, 3600.0)),
        Param(
            "watchdog_period_s",
            0.05,
            "watchdog timer period (node clock), s",
            range=(1e-3, 60.0),
            read_only=True,
        ),
        Param(
            "diagnostics_period_s",
            1.0,
            "/diagnostics period, s",
            range=(0.01, 3600.0),
            read_only=True,
        ),
        Param("auto_configure", True, "configure the lifecycle node at start", read_only=True),
        Param(
            "auto_activate",
            False,
            "also activate it at start (else the supervisor does)",
            read_only=True,
        ),
    ),
)

#: Every parameter of the activation supervisor.
SUPERVISOR = NodeSchema(
    "supervisor",
    (
        Param(
            "tendon_nodes",
            [f"tendon_{c}" for c in CABLES],
            "names (with namespace) of the tendon nodes",
        ),
        Param(
            "wind_topic",
            node_topic(WIND_TOPIC),
            "WindState topic (relative: beneath the node's namespace)",
            read_only=True,
        ),
        Param(
            "wind_qos",
            "reliable",
            "wind input reliability",
            choices=("reliable", "best_effort"),
            read_only=True,
        ),
        Param(
            "activate_above_mps",
            30.0,
            "activate when the mean wind exceeds this, m/s",
            range=(0.0, 200.0),
        ),
        Param(
            "deactivate_below_mps",
            25.0,
            "deactivate when it falls below this, m/s",
            range=(0.0, 200.0),
        ),
        Param("mean_window_s", 10.0, "sliding window of the mean wind, s", range=(0.0, 3600.0)),
        Param(
            "operator_mode",
            "auto",
            "auto (wind policy) | on | off (operator override)",
            choices=OPERATOR_MODES,
        ),
        Param("configure_unconfigured", True, "configure tendon nodes found unconfigured"),
        Param(
            "reconcile_period_s",
            1.0,
            "period of the tendon state check, s",
            range=(0.01, 3600.0),
        ),
        Param("diagnostics_period_s", 1.0, "/diagnostics period, s", range=(0.01, 3600.0)),
    ),
)

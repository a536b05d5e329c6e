"""Graph runner: start a scenario's nodes, supervise them, show a live status line, stop cleanly.

    bridge-run [SCENARIO] [--out DIR] [--namespace NAME] [--no-record] [--no-report] [--quiet]
    ros2 run bridge_bringup run [SCENARIO] ...

SCENARIO is a scenario file or the name of a built-in one (default: ``storm``, the main job).
Every node's output goes to ``RUN/logs/<node>.log``; the bag to ``RUN/bag``; the report to
``RUN/report``. Exit code 0 only for a clean run: the main node ended with one of the scenario's
clean exit codes, no other node died, and the bag was closed. A node that dies is reported with
the tail of its log. Ctrl-C stops everything cleanly (the bag is closed) and exits 130.

With ``--namespace NAME`` every node (the recorder and the live view too) starts under the ROS
namespace /NAME, with /clock and /diagnostics remapped beneath it: several bridges' graphs then
share one domain without cross-talk, each with its own monitor and bag.
"""

from __future__ import annotations

import argparse
import contextlib
import faulthandler
import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import IO, Any

from bridge_bringup.scenario import (
    NodeSpec,
    Scenario,
    ScenarioError,
    in_one_process,
    load_scenario,
)
from bridge_graph.contract import (
    CABLES,
    DIAGNOSTICS_TOPIC,
    MONITOR_STATUS_TOPIC,
    RECORDER_NODE,
    check_namespace,
    namespace_remaps,
    node_topic,
    time_s,
)

#: The process name (and log) of loop_and_observers' observer group (monitors, recorder).
OBSERVER_GROUP = "observers"
#: Processes stopped after the others: the recorder (and the group it runs in) after the nodes
#: it records.
STOP_ORDER_LAST = ("recorder", OBSERVER_GROUP)


def die_with_parent() -> None:
    """In the child: get SIGTERM if the runner dies (Linux prctl PR_SET_PDEATHSIG)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)
    except OSError:
        pass


class RunError(RuntimeError):
    """The run could not go on; the message says which node and why."""


def executable_path(package: str, executable: str) -> Path:
    """``<prefix>/lib/PACKAGE/EXECUTABLE`` from the ament index, as ros2 run resolves it."""
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if not prefix:
            continue
        marker = Path(prefix, "share", "ament_index", "resource_index", "packages", package)
        if marker.is_file():
            path = Path(prefix, "lib", package, executable)
            if path.is_file() and os.access(path, os.X_OK):
                return path
            raise RunError(f"package {package!r} has no executable {executable!r} ({path})")
    raise RunError(f"package {package!r} not found on AMENT_PREFIX_PATH: source ros_ws/activate")


def tail(path: Path, lines: int = 20) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return "(no log)"


@dataclass
class Running:
    """A started node process and its log."""

    name: str
    proc: subprocess.Popen
    log_path: Path
    log: IO[str]


class StatusWatcher:
    """Follows the run through low-rate topics only: the monitor's status and /diagnostics.

    (Subscribing to the 200 Hz sensor topics here would cost the graph CPU it needs.)
    """

    def __init__(self, namespace: str = "") -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray

        from bridge_msgs.msg import MonitorStatus

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=rclpy.SignalHandlerOptions.NO)
        #: the graph's namespace ("/" for the root), whose nodes and topics are followed
        self.namespace = check_namespace(namespace) or "/"
        self.node = rclpy.create_node(
            "bridge_run_status",
            context=self.context,
            start_parameter_services=False,
            cli_args=["--ros-args", *namespace_remaps(namespace)] if namespace else None,
        )
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.sim_time_s = 0.0
        self.wind_mps = float("nan")
        self.status = None
        self.modes: dict[str, str] = {}
        self.node.create_subscription(
            MonitorStatus, node_topic(MONITOR_STATUS_TOPIC), self._on_status, 10
        )
        self.node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diagnostics, 50)

    def _on_status(self, msg) -> None:
        self.status = msg
        self.sim_time_s = time_s(msg.header.stamp)
        self.wind_mps = msg.mean_wind_mps

    def _on_diagnostics(self, msg) -> None:
        for st in msg.status:
            values = {kv.key: kv.value for kv in st.values}
            if "sim_time_s" in values and st.name.startswith("bridge_plant"):
                self.sim_time_s = max(self.sim_time_s, float(values["sim_time_s"]))
                self.wind_mps = float(values.get("mean_wind_mps", self.wind_mps))
            mode = values.get("mode")
            if st.hardware_id.startswith("tendon_") and mode:
                self.modes[st.hardware_id[len("tendon_") :]] = mode

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while True:
            remaining = end - time.monotonic()
            if remaining <= 0:
                return
            self.executor.spin_once(timeout_sec=remaining)

    def node_names(self) -> set[str]:
        return {
            name for name, ns in self.node.get_node_names_and_namespaces() if ns == self.namespace
        }

    def line(self, duration_s: float) -> str:
        """One status line: progress, simulated time, wind, sigma_Z, power, margins, modes."""
        return status_line(self.sim_time_s, duration_s, self.wind_mps, self.status, self.modes)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)


def status_line(
    sim_time_s: float,
    duration_s: float,
    wind_mps: float,
    status: Any | None,
    modes: dict[str, str],
) -> str:
    """The live line: progress over duration_s (s; 0: no bar), simulated time (s), mean wind
    (m/s; n/a until a sample has told it), with a MonitorStatus its sigma_Z (m), power (hp) and
    margins, and the tendons' modes (a letter per cable, '.' unknown). Never 'nan'."""
    t = sim_time_s
    if duration_s > 0:
        frac = min(1.0, t / duration_s)
        bar = "#" * int(20 * frac) + "-" * (20 - int(20 * frac))
        head = f"[{bar}] {t:7.1f}/{duration_s:.0f} s"
    else:
        head = f"t {t:7.1f} s"
    wind = f"wind {wind_mps:5.1f} m/s" if math.isfinite(wind_mps) else "wind n/a (no sample yet)"
    parts = [head, wind]
    if status is not None:
        sigma = max(status.sigma_z_left_m, status.sigma_z_right_m)
        power = status.total_mean_power_hp
        parts.append(f"sigmaZ {sigma:6.3f} m" if math.isfinite(sigma) else "sigmaZ n/a")
        parts.append(f"P {power:5.2f} hp" if math.isfinite(power) else "P n/a")
        parts += margin_summary(status)
    parts.append("tendons " + "".join(modes.get(c, ".")[:1] for c in CABLES))
    return "  ".join(parts)


def _short_reason(reason: str) -> str:
    """A few words of a monitor reason, for the live line."""
    if "period" in reason or "no identification" in reason or "windows, have" in reason:
        return "filling"
    if reason.startswith("closed loop stable to"):
        return "stable"
    if "control off" in reason:
        return "control off"
    if "no fit" in reason:
        return "no fit"
    if "without a dither" in reason:
        return "no dither"
    if "mode is missing" in reason:
        return "mode missing"
    return "no trend" if "trend" in reason or "prediction" in reason else "no data"


def _speed(valid: bool, speed: float, std: float, reason: str) -> str:
    if valid and math.isfinite(speed):
        return f"{speed:4.1f}+-{std:.1f}" if math.isfinite(std) else f"{speed:4.1f}"
    if reason.startswith("closed loop stable to"):
        return ">" + reason.split()[-2]
    return f"n/a ({_short_reason(reason)})"


def margin_summary(s: Any) -> list[str]:
    """Live-line parts of a MonitorStatus: the control-lost and control-on normalized Hurwitz
    margins (with their stds where known) and flutter speeds (m/s); n/a with a short reason,
    never nan."""

    def margin(v: float, std: float, reason: str) -> str:
        if not math.isfinite(v):
            return f"n/a ({_short_reason(reason)})"
        return f"{v:+.3f}+-{std:.3f}" if math.isfinite(std) else f"{v:+.3f}"

    lost_h = margin(
        s.control_lost_hurwitz_margin, s.control_lost_hurwitz_margin_std, s.control_lost_reason
    )
    on_h = margin(s.control_on_hurwitz_margin, s.control_on_hurwitz_margin_std, s.control_on_reason)
    lost = f"lost H {lost_h} Uf " + _speed(
        s.control_lost_prediction_valid,
        s.control_lost_flutter_speed_mps,
        s.control_lost_flutter_speed_std_mps,
        s.control_lost_reason,
    )
    on = f"on H {on_h} Uf " + _speed(
        s.control_on_prediction_valid,
        s.control_on_flutter_speed_mps,
        s.control_on_flutter_speed_std_mps,
        s.control_on_reason,
    )
    return [lost, on]


class GraphRunner:
    """Starts, supervises and stops the processes of one scenario run."""

    def __init__(
        self,
        scenario: Scenario,
        run_dir: Path,
        record: bool,
        report: bool,
        quiet: bool,
        out: IO[str] = sys.stdout,
        namespace: str = "",
    ) -> None:
        from bridge_graph.spinning import StopRequest

        self.scenario = scenario
        #: Set by SIGINT and SIGTERM (main installs its handlers): the run's loops stop at their
        #: next turn (an exception raised from a signal handler could land in a finalizer,
        #: such as an rclpy Future's __del__, where Python ignores it and the run would go on).
        self.stop_request = StopRequest()
        #: ROS namespace of the whole graph ("" for the root)
        self.namespace = check_namespace(namespace)
        self.run_dir = run_dir
        self.record = record
        self.report = report
        self.quiet = quiet
        self.out = out
        self.tty = out.isatty()
        self.running: list[Running] = []
        #: nodes of the scenario's may_end that ended: (name, exit code, wall s after start)
        self.ended: list[tuple[str, int, float]] = []
        self.started_at = time.monotonic()
        self.bag_dir = run_dir / "bag"
        self.report_dir = run_dir / "report"
        self.logs = run_dir / "logs"
        # The nodes' matrices are small: one BLAS thread each beats oversubscribing the cores.
        self.child_env = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", **os.environ}

    # -- commands --------------------------------------------------------------------------
    def commands(self) -> list[tuple[str, list[str]]]:
        """(name, argv) of every process to start, the recorder first."""
        cmds: list[tuple[str, list[str]]] = []
        sc = self.scenario
        if sc.grouping == "single_process":
            argv = self._group_argv("group", sc.nodes, sc.main)
            if self.record:  # the recorder shares the graph's executor
                argv += ["--record", str(self.bag_dir)]
            cmds.append((sc.main, argv))
            return cmds + self._live_commands()
        if sc.grouping == "loop_and_observers":
            observers = sc.observers()
            argv = self._group_argv(OBSERVER_GROUP, observers, None)
            if self.record:  # beside the monitors, reporting its progress to the plant
                argv += ["--record", str(self.bag_dir), "--progress"]
            if observers or self.record:
                cmds.append((OBSERVER_GROUP, argv))
            cmds.append((sc.main, self._group_argv("loop", sc.loop_nodes(), sc.main)))
            return cmds + self._live_commands()
        if self.record:
            rec = executable_path("bridge_monitor", "record")
            remaps = namespace_remaps(self.namespace)
            cmds.append(
                (
                    "recorder",
                    [
                        str(rec),
                        "-o",
                        str(self.bag_dir),
                        "--graph-topics",
                        "--progress",  # a lockstep plant waits for the bag (back-pressure)
                        *(["--ros-args", *remaps] if remaps else []),
                    ],
                )
            )
        for node in sc.nodes:
            cmds.append((node.name, self._node_argv(node)))
        return cmds + self._live_commands()

    def _group_argv(self, label: str, nodes: list[NodeSpec], main: str | None) -> list[str]:
        """The command line of a node group of `nodes` (its spec written to LABEL.json in the
        run folder), ending when `main` ends (None: when stopped)."""
        spec = self.run_dir / f"{label}.json"
        spec.write_text(
            json.dumps(
                [
                    {"name": n.name, "node_class": n.node_class, "args": self._ros_args(n)}
                    for n in in_one_process(nodes)
                ],
                indent=1,
            )
        )
        argv = [sys.executable, "-m", "bridge_bringup.node_group", str(spec)]
        if main is not None:
            argv += ["--main", main]
        argv += ["--executor", self.scenario.executor]
        if self.namespace:
            argv += ["--namespace", self.namespace]
        return argv

    def _live_commands(self) -> list[tuple[str, list[str]]]:
        """The live view (bridge_monitor live), in a process of its own, if the scenario has
        it: relaying then costs the graph's own process nothing."""
        if self.scenario.live is None:
            return []
        spec = NodeSpec("live", "bridge_monitor", "live", parameters=self.scenario.live)
        return [("live", self._node_argv(spec))]

    def _ros_args(self, node: NodeSpec) -> list[str]:
        """A node's --ros-args, under the graph's namespace if it has one."""
        return [*node.ros_args(), *namespace_remaps(self.namespace)]

    def _node_argv(self, node: NodeSpec) -> list[str]:
        return [
            str(executable_path(node.package, node.executable)),
            *node.arguments,
            *self._ros_args(node),
        ]

    # -- lifecycle -------------------------------------------------------------------------
    def start(self) -> None:
        self.logs.mkdir(parents=True, exist_ok=True)
        self.started_at = time.monotonic()
        for name, argv in self.commands():
            log_path = self.logs / f"{name}.log"
            log = open(log_path, "w")  # noqa: SIM115 - closed in stop()
            log.write("$ " + " ".join(argv) + "\n")
            log.flush()
            proc = subprocess.Popen(
                argv,
                stdout=log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
                env=self.child_env,
                preexec_fn=die_with_parent,
            )
            self.running.append(Running(name, proc, log_path, log))
            if name == "recorder":
                self._wait_for_log(log_path, "Recording to", 30.0)

    def _wait_for_log(self, path: Path, needle: str, timeout_s: float) -> None:
        """Wait until a node's log shows a line (the recorder's 'Recording to')."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if needle in path.read_text(errors="replace"):
                return
            self.check_children(main="")
            self.check_stop()
            time.sleep(0.05)
        raise RunError(
            f"{path.stem} did not report {needle!r} within {timeout_s:g} s; "
            f"last lines of its log ({path}):\n{tail(path)}"
        )

    def last_problem_line(self, name: str) -> str:
        """The last ERROR line of a node's log (e.g. the plant's flutter report), if any."""
        lines = [ln for ln in tail(self.logs / f"{name}.log", 200).splitlines() if "[ERROR]" in ln]
        return lines[-1].split("]: ", 1)[-1] if lines else ""

    def check_stop(self) -> None:
        """Raise KeyboardInterrupt (the run stops the graph) once a stop was requested."""
        if self.stop_request.requested:
            raise KeyboardInterrupt

    def check_children(self, main: str) -> int | None:
        """Return the main node's exit code once it ended; raise if another node died."""
        for r in self.running:
            code = r.proc.poll()
            if code is None:
                continue
            if r.name == main:
                return code
            if r.name in self.scenario.may_end:
                if not any(name == r.name for name, _, _ in self.ended):
                    t = time.monotonic() - self.started_at
                    self.ended.append((r.name, code, t))
                    self.say(
                        f"node {r.name} exited with code {code} at {t:.1f} s (wall); the run "
                        "goes on without it (may_end)"
                    )
                continue
            raise RunError(
                f"node {r.name} exited with code {code} before the run ended; "
                f"last lines of its log ({r.log_path}):\n{tail(r.log_path)}"
            )
        return None

    def stop(self) -> list[str]:
        """SIGINT every node still running (the recorder last), then SIGTERM, then SIGKILL."""
        problems = []
        order = sorted(self.running, key=lambda r: r.name in STOP_ORDER_LAST)
        for r in order:
            if r.proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(r.proc.pid, signal.SIGINT)
                for sig, wait in (
                    (signal.SIGINT, 15.0),
                    (signal.SIGTERM, 5.0),
                    (signal.SIGKILL, 5.0),
                ):
                    if sig != signal.SIGINT:
                        try:
                            os.killpg(r.proc.pid, sig)
                        except ProcessLookupError:
                            break
                        problems.append(
                            f"{r.name} did not stop on the previous signal; sent {sig.name}"
                        )
                    try:
                        r.proc.wait(timeout=wait)
                        break
                    except subprocess.TimeoutExpired:
                        continue
            records = r.name == "recorder" or (r.name == OBSERVER_GROUP and self.record)
            if records and r.proc.returncode not in (0, -signal.SIGINT, None):
                problems.append(
                    f"the recorder ended with code {r.proc.returncode}; last "
                    f"lines of its log ({r.log_path}):\n{tail(r.log_path)}"
                )
            r.log.close()
        return problems

    # -- the run ---------------------------------------------------------------------------
    def run(self) -> int:
        sc = self.scenario
        where = f" under namespace {self.namespace}" if self.namespace else ""
        self.say(
            f"run {sc.name}{where}: {len(sc.nodes)} nodes ({sc.grouping}); output in {self.run_dir}"
        )
        if sc.live is not None:
            host = sc.live.get("host", "127.0.0.1")
            self.say(
                f"live view: Foxglove ws://{host}:{sc.live.get('port', 8765)}, page "
                f"http://{host}:{sc.live.get('page_port', 8766)}/"
            )
        watcher = StatusWatcher(self.namespace)
        code = 1
        interrupted = False
        try:
            self.start()
            self.wait_for_graph(watcher)
            main_code = self.supervise(watcher)
            ending = self.last_problem_line(sc.main)
            if ending:
                self.say(f"{sc.main}: {ending}")
            if main_code in sc.clean_exit_codes:
                code = 0
            else:
                self.say(
                    f"error: main node {sc.main} ended with code {main_code} (clean: "
                    f"{sc.clean_exit_codes}); last lines of its log:\n"
                    f"{tail(self.logs / (sc.main + '.log'))}"
                )
        except RunError as exc:
            self.say(f"error: {exc}")
        except KeyboardInterrupt:
            interrupted = True
            self.say("interrupted: stopping the graph")
        finally:
            if self.tty and not self.quiet:
                self.out.write("\n")
            problems = self.stop()
            watcher.close()
        for p in problems:
            self.say(f"warning: {p}")
        if any("recorder ended" in p for p in problems):
            code = 1
        self.finish_outputs()
        return 130 if interrupted else code

    def wait_for_graph(self, watcher: StatusWatcher) -> None:
        """Wait until every node of the scenario has joined the graph."""
        expected = {n.name for n in self.scenario.nodes} | (
            {"live"} if self.scenario.live is not None else set()
        )
        if self.record:
            expected.add(RECORDER_NODE)
        deadline = time.monotonic() + self.scenario.startup_timeout_s
        while True:
            if self.check_children(main=self.scenario.main) is not None:
                return  # the main node already ended (e.g. an early flutter): supervise() tells
            missing = expected - watcher.node_names()
            if not missing:
                self.say("graph connected")
                return
            if time.monotonic() > deadline:
                raise RunError(
                    f"node(s) {sorted(missing)} did not join the graph within "
                    f"{self.scenario.startup_timeout_s:g} s; see {self.logs}"
                )
            self.check_stop()
            watcher.spin(0.1)

    def supervise(self, watcher: StatusWatcher) -> int:
        last_print = 0.0
        while True:
            code = self.check_children(self.scenario.main)
            if code is not None:
                if not self.quiet:
                    self.print_status(watcher.line(self.scenario.duration_s), final=True)
                return code
            self.check_stop()
            watcher.spin(0.1)
            now = time.monotonic()
            period = 0.25 if self.tty else 10.0
            if not self.quiet and now - last_print >= period:
                last_print = now
                self.print_status(watcher.line(self.scenario.duration_s))

    def print_status(self, line: str, final: bool = False) -> None:
        if self.tty:
            self.out.write("\r" + line[:200].ljust(120))
        elif not final:
            self.out.write(line + "\n")
        self.out.flush()

    def finish_outputs(self) -> None:
        if self.record and self.bag_dir.exists():
            self.say(f"bag: {self.bag_dir}")
            if self.report:
                try:
                    exe = executable_path("bridge_monitor", "report")
                except RunError as exc:
                    self.say(f"no report: {exc}")
                    return
                proc = subprocess.run(
                    [str(exe), str(self.bag_dir), "-o", str(self.report_dir)],
                    capture_output=True,
                    text=True,
                )
                if proc.returncode == 0:
                    self.append_node_exits(self.report_dir / "summary.md")
                    self.say(f"report: {self.report_dir}")
                else:
                    self.say(f"warning: the report failed: {proc.stderr.strip()[-500:]}")

    def append_node_exits(self, summary_md: Path) -> None:
        """Add the nodes that ended during the run (may_end) to the report's summary."""
        if not self.ended or not summary_md.is_file():
            return
        lines = ["", "## Nodes that ended during the run", ""]
        lines += [
            f"- {name}: exit code {code} at {t:.1f} s wall time after the start; its log: "
            f"{self.logs / (name + '.log')}"
            for name, code, t in self.ended
        ]
        with summary_md.open("a") as f:
            f.write("\n".join(lines) + "\n")

    def say(self, msg: str) -> None:
        self.out.write(f"[bridge-run] {msg}\n")
        self.out.flush()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="bridge-run", description="Run a scenario on the ROS graph (default: the storm)."
    )
    parser.add_argument(
        "scenario",
        nargs="?",
        default="storm",
        help="scenario file or built-in name (default: storm)",
    )
    parser.add_argument("--out", default="out/runs", help="folder for run folders (out/runs)")
    parser.add_argument("--no-record", action="store_true", help="do not record a bag")
    parser.add_argument("--no-report", action="store_true", help="do not write the report")
    parser.add_argument("--quiet", action="store_true", help="no live status line")
    parser.add_argument(
        "--live",
        action="store_true",
        help="also start the live view: Foxglove on ws://127.0.0.1:8765, the "
        "operator page on http://127.0.0.1:8766/ (the scenario's live: "
        "section sets its parameters)",
    )
    parser.add_argument(
        "--namespace",
        default="",
        metavar="NAME",
        help="start every node under this ROS namespace (/NAME/bridge/..., with /clock and "
        "/diagnostics remapped beneath it): several bridges on one network",
    )
    args = parser.parse_args(argv)
    try:
        namespace = check_namespace(args.namespace)
    except ValueError as exc:
        print(f"bridge-run: error: {exc}", file=sys.stderr)
        return 2
    try:
        scenario = load_scenario(args.scenario, record=False if args.no_record else None)
    except ScenarioError as exc:
        print(f"bridge-run: error: {exc}", file=sys.stderr)
        return 2
    if args.live and scenario.live is None:
        scenario.live = {}
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    name = scenario.name + namespace.replace("/", "-")  # storm-b1-<time> under /b1
    run_dir = Path(args.out) / f"{name}-{stamp}"
    n = 1
    while run_dir.exists():
        n += 1
        run_dir = Path(args.out) / f"{name}-{stamp}-{n}"
    try:
        run_dir.mkdir(parents=True)
    except OSError as exc:
        print(
            f"bridge-run: error: cannot create the run folder {run_dir}: "
            f"{exc.strerror or exc} (choose a writable folder with --out)",
            file=sys.stderr,
        )
        return 2
    runner = GraphRunner(
        scenario,
        run_dir.resolve(),
        record=scenario.record,
        report=scenario.report and not args.no_report,
        quiet=args.quiet,
        namespace=namespace,
    )
    # Ctrl-C and SIGTERM stop the graph cleanly, also when the shell started this run in the
    # background (which leaves SIGINT ignored)
    runner.stop_request.install()
    faulthandler.register(signal.SIGUSR1)  # `kill -USR1 PID`: every thread's stack on stderr
    return runner.run()


if __name__ == "__main__":
    sys.exit(main())

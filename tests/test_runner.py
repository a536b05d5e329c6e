"""The graph runner on short scenarios: a clean controlled run with its bag, a
flutter divergence that ends the run cleanly, a node that dies, and Ctrl-C."""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import time
from importlib.resources import files
from pathlib import Path

import pytest
import yaml

from bridge_bringup.scenario import ScenarioError, load_scenario
from bridge_graph.contract import CABLES, DECK_TOPIC, command_topic
from bridge_monitor import bag_reader, bag_recovery, bag_types
from bridge_plant.bridge import load_bridge
from bridge_plant.derived import derive
from support.procs import parent_of

pytestmark = pytest.mark.ros
RUN = Path(__file__).resolve().parents[1] / "ros_ws" / "bin" / "bridge-run"
TENDON_PARAMS = {
    "use_sim_time": True,
    "sensor": "acceleration",
    "eps": 0.1,
    "tau": 10.0,
    "omega_f_radps": 5.6863,
}


def tendon(**extra) -> dict:
    return {
        "package": "bridge_controller",
        "executable": "tendon",
        "node_class": "bridge_controller.tendon_node:TendonNode",
        "params_files": ["pkg://bridge_controller/config/tendons.yaml"],
        "parameters": {**TENDON_PARAMS, **extra},
    }


def plant(duration_s: float, wind_mps: float, **extra) -> dict:
    return {
        "package": "bridge_plant",
        "executable": "plant",
        "node_class": "bridge_plant.plant_node:PlantNode",
        "parameters": {
            "preset": "flexible",
            "wind_mps": wind_mps,
            "rate_hz": 100.0,
            "duration_s": duration_s,
            "seed": 3,
            "startup_wait_s": 20.0,
            **extra,
        },
    }


def write_scenario(path: Path, **fields) -> Path:
    path.write_text(yaml.safe_dump(fields))
    return path


def run(scenario: Path, out: Path, *args: str, timeout: float = 240.0):
    return subprocess.run(
        [str(RUN), str(scenario), "--out", str(out), "--quiet", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def start_run(scenario: Path, out: Path, sigint_ignored: bool = False) -> subprocess.Popen[str]:
    """bridge-run in the background, stdout and stderr together on proc.stdout; with
    sigint_ignored it starts with SIGINT ignored, as a shell without job control starts a
    command with '&'."""
    return subprocess.Popen(
        [str(RUN), str(scenario), "--out", str(out), "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        preexec_fn=_ignore_sigint if sigint_ignored else None,
    )


def start_connected_run(scenario: Path, out: Path) -> tuple[subprocess.Popen[str], list[str]]:
    """bridge-run in the background, once it says "graph connected" (or ended): the process
    and the lines it printed so far."""
    proc = start_run(scenario, out)
    assert proc.stdout is not None
    lines = [proc.stdout.readline()]
    while lines[-1] and "graph connected" not in lines[-1]:
        lines.append(proc.stdout.readline())
    return proc, lines


def processes_mentioning(text: str) -> list[int]:
    """PIDs whose command line contains text (from /proc)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if text in (entry / "cmdline").read_bytes().decode(errors="replace"):
                    pids.append(int(entry.name))
            except OSError:
                continue
    return pids


def only_run_dir(out: Path) -> Path:
    (run_dir,) = list(out.iterdir())
    return run_dir


def controlled(duration_s: float, wind_mps: float) -> dict:
    """Plant, supervisor (activates above 30 m/s) and the four tendons."""
    nodes = {
        "plant": plant(duration_s, wind_mps),
        "supervisor": {
            "package": "bridge_controller",
            "executable": "supervisor",
            "node_class": "bridge_controller.supervisor_node:SupervisorNode",
            "parameters": {
                "use_sim_time": True,
                "activate_above_mps": 30.0,
                "deactivate_below_mps": 25.0,
                "mean_window_s": 1.0,
            },
        },
    }
    nodes.update({f"tendon_{c}": tendon() for c in CABLES})
    return nodes


def test_controlled_run_is_clean_and_recorded(tmp_path: Path) -> None:
    nodes = controlled(8.0, 45.0)
    sc = write_scenario(
        tmp_path / "short.yaml",
        name="short",
        duration_s=8.0,
        grouping="single_process",
        executor="events",
        main="plant",
        record=True,
        report=False,
        nodes=nodes,
    )
    out = run(sc, tmp_path / "runs")
    assert out.returncode == 0, out.stdout + out.stderr
    run_dir = only_run_dir(tmp_path / "runs")
    assert f"bag: {run_dir / 'bag'}" in out.stdout
    summary = bag_reader.summarize(run_dir / "bag")
    counts = {t.name: t.count for t in summary.topics}
    assert counts[DECK_TOPIC] == 801  # samples 0..800, every one recorded
    assert counts[command_topic("b_right")] == 801
    commands = [
        m for m in bag_reader.iter_messages(run_dir / "bag", topics=[command_topic("a_left")])
    ]
    modes = [bag_types.deserialize(m.msgtype, m.data).mode for m in commands]
    assert modes[-1] == 1, "the supervisor activated the tendons"  # TendonCommand.MODE_ACTIVE


def test_flutter_divergence_ends_the_run_cleanly(tmp_path: Path) -> None:
    sc = write_scenario(
        tmp_path / "flutter.yaml",
        name="flutter",
        duration_s=600.0,
        grouping="processes",
        main="plant",
        clean_exit_codes=[3],
        record=True,
        report=False,
        nodes={"plant": plant(600.0, 75.0, startup_wait_s=0.0)},
    )
    out = run(sc, tmp_path / "runs")
    assert out.returncode == 0, out.stdout + out.stderr
    log = (only_run_dir(tmp_path / "runs") / "logs" / "plant.log").read_text()
    assert "diverged (flutter)" in log and "75.00 m/s" in log


def test_a_node_that_dies_fails_the_run_with_its_log(tmp_path: Path) -> None:
    # gains the schema accepts but the tendon refuses at configure (outside eq 135)
    nodes = {
        "plant": plant(30.0, 30.0),
        "tendon_a_left": tendon(sensor="displacement", eps=1.0, tau=15.0),
    }
    sc = write_scenario(
        tmp_path / "broken.yaml",
        name="broken",
        grouping="processes",
        main="plant",
        record=False,
        report=False,
        nodes=nodes,
    )
    out = run(sc, tmp_path / "runs")
    assert out.returncode == 1
    assert "node tendon_a_left exited with code 2" in out.stdout
    assert "last lines of its log" in out.stdout


def test_a_tendon_the_scenario_may_lose_is_reported_and_the_run_goes_on(tmp_path: Path) -> None:
    """A tendon killed mid-run (may_end): the lockstep goes on without it, the run is clean,
    and the report lists the lost tendon with its time and the plant's fault."""
    sc = write_scenario(
        tmp_path / "lose.yaml",
        name="lose",
        duration_s=30.0,
        grouping="processes",
        main="plant",
        may_end=["tendon_a_left"],
        record=True,
        report=True,
        nodes=controlled(30.0, 45.0),
    )
    proc, lines = start_connected_run(sc, tmp_path / "runs")
    try:
        # in the loop first: the plant's start-up waits for the recorder's subscriptions, so a
        # fixed sleep after "graph connected" could kill the tendon before the first sample
        log = only_run_dir(tmp_path / "runs") / "logs" / "tendon_a_left.log"
        deadline = time.monotonic() + 60.0
        while "-> ACTIVE" not in log.read_text() and time.monotonic() < deadline:
            time.sleep(0.2)
        time.sleep(1.0)
        victims = [p for p in processes_mentioning("__node:=tendon_a_left") if p != proc.pid]
        assert victims, "".join(lines)
        for pid in victims:
            os.kill(pid, signal.SIGKILL)
        out, _ = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
    out = "".join(lines) + out
    assert proc.returncode == 0, out
    assert re.search(r"node tendon_a_left exited with code -9 at [\d.]+ s", out), out
    md = (only_run_dir(tmp_path / "runs") / "report" / "summary.md").read_text()
    assert re.search(r"- tendons lost \(sim time\): a_left at t=[\d.]+ s", md), md
    assert re.search(r"- ERROR bridge_plant[^\n]*ram a_left", md), md
    assert "## Nodes that ended during the run" in md and "tendon_a_left: exit code -9" in md
    assert "- topics ending early: /bridge/tendon/a_left/command (last stamp" in md, md


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["sigint", "sigterm"])
def test_ctrl_c_stops_the_graph_and_closes_the_bag(tmp_path: Path, signum: int) -> None:
    """Ctrl-C, also when bridge-run was started with SIGINT ignored (`bridge-run &` in a
    script: it hung until killed then, since Python installs no SIGINT handler of its own in
    that case), and SIGTERM (a service manager's stop) end the run the same way: exit 130,
    the bag closed, no node left."""
    sc = write_scenario(
        tmp_path / "long.yaml",
        name="long",
        grouping="single_process",
        executor="events",
        main="plant",
        record=True,
        report=False,
        nodes={
            "plant": plant(3000.0, 30.0, startup_wait_s=0.0),
            **{f"tendon_{c}": tendon() for c in CABLES},
        },
    )
    proc = start_run(sc, tmp_path / "runs", sigint_ignored=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            runs = list((tmp_path / "runs").glob("*/bag/*.mcap"))
            if runs and runs[0].stat().st_size > 300_000:
                break
            time.sleep(0.5)
        proc.send_signal(signum)
        try:
            out, _ = proc.communicate(timeout=120)
        except subprocess.TimeoutExpired:  # say where the runner and the group are stuck
            for pid in [proc.pid, *processes_mentioning("node_group")]:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGUSR1)
            time.sleep(2.0)
            proc.kill()
            out, _ = proc.communicate()
            logs = "".join(p.read_text() for p in (tmp_path / "runs").glob("*/logs/*.log"))
            pytest.fail(f"the run did not stop in 120 s:\n{out}\n{logs[-6000:]}")
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, out
    bag = only_run_dir(tmp_path / "runs") / "bag"
    bag_recovery.check_bag(bag)
    assert bag_reader.summarize(bag).message_count > 1000
    assert not processes_mentioning(str(tmp_path)), "a node of the run outlived the runner"
    (log,) = (only_run_dir(tmp_path / "runs") / "logs").glob("*.log")
    text = log.read_text()  # the interrupt reaches no callback, nothing logs after shutdown
    assert "Traceback" not in text and "Error occurred" not in text, text[-3000:]
    assert "context is invalid" not in text, text[-3000:]


def test_scenario_errors_name_the_key(tmp_path: Path) -> None:
    bad = write_scenario(tmp_path / "bad.yaml", name="x", nodes={"p": {"package": "bridge_plant"}})
    with pytest.raises(ScenarioError, match="nodes.p: missing key 'executable'"):
        load_scenario(str(bad))
    out = run(bad, tmp_path / "runs")
    assert out.returncode == 2 and "missing key 'executable'" in out.stderr
    assert "Traceback" not in out.stderr
    shipped = sorted(
        f.name[:-5]
        for f in files("bridge_bringup").joinpath("scenarios").iterdir()
        if f.name.endswith(".yaml")
    )
    assert "storm" in shipped and "storm_watch_uncontrolled" in shipped
    for name in shipped:  # every shipped scenario loads (its files and parameters resolve)
        assert load_scenario(name).main == "plant", name


def test_bad_exit_codes_and_an_unwritable_out_folder_are_one_line_errors(tmp_path: Path) -> None:
    codes = write_scenario(
        tmp_path / "codes.yaml",
        name="x",
        clean_exit_codes=["zero"],
        nodes={"plant": plant(1.0, 30.0)},
    )
    out = run(codes, tmp_path / "runs")
    assert out.returncode == 2 and "clean_exit_codes must be a list of integer" in out.stderr
    assert "Traceback" not in out.stderr
    blocked = tmp_path / "file"
    blocked.write_text("a file where the run folder would go\n")
    ok = write_scenario(
        tmp_path / "ok.yaml",
        name="ok",
        main="plant",
        record=False,
        report=False,
        nodes={"plant": plant(1.0, 30.0)},
    )
    out = run(ok, blocked / "runs")
    assert out.returncode == 2 and "cannot create the run folder" in out.stderr, out.stderr
    assert "--out" in out.stderr and "Traceback" not in out.stderr


def test_scenario_parameters_are_checked_against_the_node_schemas(tmp_path: Path) -> None:
    """A misspelt or out-of-range parameter stops the scenario at load, naming the node, the
    key and the nearest valid names; nothing starts."""
    cases = [
        ({"epss": 0.1}, "nodes.tendon_a_left: parameters: tendon has no parameter 'epss'"),
        ({"eps": -1.0}, "eps=-1.0: expected a number in [0, 1000]"),
        ({"sensor": "strain"}, "expected one of 'displacement', 'velocity', 'acceleration'"),
    ]
    for extra, needle in cases:
        bad = write_scenario(
            tmp_path / "bad.yaml",
            name="bad",
            main="plant",
            record=False,
            report=False,
            nodes={"plant": plant(5.0, 30.0), "tendon_a_left": tendon(**extra)},
        )
        with pytest.raises(ScenarioError, match=re.escape(needle)):
            load_scenario(str(bad))
        out = run(bad, tmp_path / "runs")
        assert out.returncode == 2 and needle in out.stderr and "Traceback" not in out.stderr
    with pytest.raises(ScenarioError, match="did you mean 'eps'"):
        load_scenario(
            str(
                write_scenario(
                    tmp_path / "typo.yaml", name="t", nodes={"tendon_a_left": tendon(epss=0.1)}
                )
            )
        )
    assert not (tmp_path / "runs").exists()


def test_bridge_derived_parameters_come_from_the_scenario(tmp_path: Path) -> None:
    """With `bridge` and `rate_hz`, the nodes get the values those imply (bridge_plant.derived),
    and a value a node sets itself wins."""
    sc = write_scenario(
        tmp_path / "derived.yaml",
        name="derived",
        bridge="flexible",
        rate_hz=100.0,
        duration_s=20.0,
        nodes={
            "plant": {"package": "bridge_plant", "executable": "plant"},
            "tendon_a_left": {
                "package": "bridge_controller",
                "executable": "tendon",
                "parameters": {"sin_phi": 0.5},
            },
            "monitor": {"package": "bridge_monitor", "executable": "monitor"},
        },
    )
    got = {n.name: n.parameters for n in load_scenario(str(sc)).nodes}
    d = derive(load_bridge("flexible"), "flexible", 100.0, 20.0)
    # and, one process per node, the plant waits at start for the recorder and the monitor
    assert got["plant"] == {
        "preset": "flexible",
        "rate_hz": 100.0,
        "duration_s": 20.0,
        "startup_wait_for": "bag_recorder,monitor",
    }
    assert got["tendon_a_left"]["omega_f_radps"] == d.omega_f_radps
    assert got["tendon_a_left"]["t0_n"] == d.dead_load_tension_n
    assert got["tendon_a_left"]["sin_phi"] == 0.5  # the node's own value wins
    assert got["monitor"]["expected_torsion_hz"] == d.torsion_hz
    assert got["monitor"]["deck_rate_hz"] == 100.0 and got["monitor"]["bridge"] == "flexible"


def test_tendons_on_the_stamps_need_a_lockstep_plant(tmp_path: Path) -> None:
    """time_source stamps beside a lockstep plant loads; beside a realtime plant, or with no
    plant in the scenario (a real deck), it is refused, naming the node and what to use."""
    stamps = {**TENDON_PARAMS, "use_sim_time": False, "time_source": "stamps"}
    for mode in ("lockstep", "realtime"):
        nodes = {"plant": plant(5.0, 30.0, clock_mode=mode)}
        nodes["tendon_a_left"] = {**tendon(), "parameters": stamps}
        sc = write_scenario(tmp_path / f"{mode}.yaml", name=mode, nodes=nodes)
        if mode == "lockstep":
            load_scenario(str(sc))
            continue
        with pytest.raises(ScenarioError, match="tendon_a_left: time_source stamps beside a "
                           "realtime plant.*use time_source clock"):  # fmt: skip
            load_scenario(str(sc))
    alone = write_scenario(
        tmp_path / "alone.yaml",
        name="alone",
        nodes={"tendon_a_left": {**tendon(), "parameters": stamps}},
    )
    with pytest.raises(ScenarioError, match="no plant of the scenario"):
        load_scenario(str(alone))


def test_realtime_priority_is_refused_where_it_would_not_apply(tmp_path: Path) -> None:
    """realtime_priority loads on a realtime plant and its tendons one process per node; in a
    node group, or on a lockstep plant, it is refused at load, naming the node and what to do."""
    rt = {**TENDON_PARAMS, "use_sim_time": False, "realtime_priority": 50}
    nodes = {"plant": plant(5.0, 30.0, clock_mode="realtime", realtime_priority=50)}
    nodes["tendon_a_left"] = {**tendon(), "parameters": rt}
    ok = write_scenario(tmp_path / "ok.yaml", name="ok", nodes=nodes, grouping="processes")
    load_scenario(str(ok))
    grouped = write_scenario(
        tmp_path / "grouped.yaml", name="grouped", nodes=nodes, grouping="single_process"
    )
    with pytest.raises(ScenarioError, match="node plant: realtime_priority 50 is not applied in "
                       "a node group .*use grouping processes"):  # fmt: skip
        load_scenario(str(grouped))
    lockstep = {"plant": plant(5.0, 30.0, clock_mode="lockstep", realtime_priority=20)}
    sc = write_scenario(tmp_path / "ls.yaml", name="ls", nodes=lockstep, grouping="processes")
    with pytest.raises(ScenarioError, match="node plant: realtime_priority 20 needs clock_mode "
                       "realtime"):  # fmt: skip
        load_scenario(str(sc))


def test_the_plant_guards_its_rams_with_the_tendons_limits(tmp_path: Path) -> None:
    """A ram's stroke and velocity limits, stated once for the tendons, apply at the plant's ram
    guard too; tendons that disagree are an error that says what to do."""
    nodes = {"plant": plant(5.0, 30.0)}
    nodes.update({f"tendon_{c}": tendon(stroke_m=0.4) for c in ("a_left", "a_right")})
    sc = load_scenario(str(write_scenario(tmp_path / "limits.yaml", name="limits", nodes=nodes)))
    (p,) = [n for n in sc.nodes if n.name == "plant"]
    assert p.parameters["ram_stroke_m"] == 0.4 and "ram_velocity_mps" not in p.parameters
    nodes["tendon_a_right"] = tendon(stroke_m=0.2)
    bad = write_scenario(tmp_path / "differ.yaml", name="differ", nodes=nodes)
    with pytest.raises(ScenarioError, match="the tendons' stroke_m differ .* ram_stroke_m"):
        load_scenario(str(bad))


def test_the_live_section_is_checked_against_the_live_view_schema(tmp_path: Path) -> None:
    bad = write_scenario(
        tmp_path / "live.yaml", name="live", live={"prot": 8765}, nodes={"plant": plant(5.0, 30.0)}
    )
    with pytest.raises(
        ScenarioError, match="live: live has no parameter 'prot'; did you mean 'port'"
    ):
        load_scenario(str(bad))


#: A time in a node's log message or diagnostic text: "t=12.345 s" or "t = 12.345 s".
GRAPH_TIME_TEXT = re.compile(r"\bt ?= ?(-?\d+(?:\.\d+)?) s\b")


def test_every_time_a_node_gives_is_on_the_graph_clock(tmp_path: Path) -> None:
    """A realtime run (every node on the host's clock, the samples stamped in graph time: s
    since sample 0), with the plant stopped for 1.5 s mid-run so that the tendons fault and
    recover: every time inside a node's log messages, every /diagnostics header stamp and every
    time a diagnostic states is graph time (between 0 and the run's wall-clock length), not the
    host's clock (which reads about 1.7e9 s)."""
    duration = 10.0
    nodes = controlled(duration, 45.0)
    nodes["plant"]["parameters"].update(clock_mode="realtime", startup_wait_s=0.0)
    for name, spec in nodes.items():
        if name != "plant":
            spec["parameters"]["use_sim_time"] = False
    nodes["monitor"] = {
        "package": "bridge_monitor",
        "executable": "monitor",
        "node_class": "bridge_monitor.monitor_node:MonitorNode",
        "parameters": {"bridge": "flexible", "deck_rate_hz": 100.0, "window_s": 10.0},
    }
    sc = write_scenario(
        tmp_path / "clock.yaml", name="clock", duration_s=duration, grouping="processes",
        main="plant", record=True, report=False, nodes=nodes,
    )  # fmt: skip
    started = time.monotonic()
    proc, lines = start_connected_run(sc, tmp_path / "runs")
    try:
        time.sleep(4.0)
        (plant_pid,) = [  # the runner's own plant (other runs may be on the machine)
            p for p in processes_mentioning("__node:=plant") if parent_of(p) == proc.pid
        ]
        os.kill(plant_pid, signal.SIGSTOP)
        time.sleep(1.5)
        os.kill(plant_pid, signal.SIGCONT)
        out, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    # graph time runs no faster than the wall clock in realtime; after the plant's end the nodes
    # still running carry it on from the last sample
    longest = time.monotonic() - started
    out = "".join(lines) + out
    assert proc.returncode == 0, out
    run_dir = only_run_dir(tmp_path / "runs")
    times: dict[str, list[float]] = {}
    for log in (run_dir / "logs").glob("*.log"):
        for line in log.read_text().splitlines():
            message = line.split("]: ", 1)[1] if "]: " in line else ""
            times.setdefault(log.stem, []).extend(map(float, GRAPH_TIME_TEXT.findall(message)))
    faults = (run_dir / "logs" / "tendon_a_left.log").read_text()
    assert "-> FAULT at t=" in faults, "the stopped plant made the tendon fault"
    stamps: dict[str, list[float]] = {}
    for m in bag_reader.iter_messages(run_dir / "bag", topics=["/diagnostics"]):
        arr = bag_types.deserialize(m.msgtype, m.data)
        for st in arr.status:
            said = [st.message, *(kv.value for kv in st.values)]
            said_t = [float(t) for text in said for t in GRAPH_TIME_TEXT.findall(text)]
            stamps.setdefault(st.hardware_id or st.name, []).append(
                arr.header.stamp.sec + arr.header.stamp.nanosec * 1e-9
            )
            times.setdefault(st.hardware_id or st.name, []).extend(said_t)
    # every node gave times or stamps, and none of them on the host's clock
    nodes_seen = {"simulated_bridge", "tendon_supervisor", "bridge", "bag_recorder"}  # plant ...
    assert nodes_seen | {f"tendon_{c}" for c in CABLES} <= set(stamps), sorted(stamps)
    off = {
        k: [t for t in v if not 0.0 <= t <= longest]
        for k, v in {**times, **{f"{k} stamps": v for k, v in stamps.items()}}.items()
    }
    assert not any(off.values()), {k: v[:5] for k, v in off.items() if v}
    assert max(max(v) for v in stamps.values()) > duration / 2  # the stamps advanced

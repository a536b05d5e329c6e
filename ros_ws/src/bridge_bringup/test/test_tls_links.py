"""The secured links (bridge-tls): the certified graph runs its closed loop over TLS, and a
participant without a valid certificate of the graph's authority gets nothing and delivers
nothing.

One graph serves the three ROS tests (module fixture): a discovery hub, the lockstep plant and
the four tendons, three processes started with `bridge-tls` and one host bundle, on loopback.
Once the loop runs, five intruders join, each a process that counts the plant's samples and
sends a_left commands with the ram's QoS (tests/support/tls_peer.py). They differ only in their
Fast DDS profile, all made by `intruder_profile` and pointed at the hub: the positive control,
TLS with a valid certificate of the graph's authority; then, once the control has its first
sample, four at once for INTRUDER_S seconds: plain TCP; TLS without a certificate; TLS with a
certificate of another authority; TLS with an expired certificate of the graph's authority.
None of them has the graph's OPENSSL_CONF, and the refused ones trust the graph's authority, so
the refusal is the graph's. The control must get samples through and its commands to the plant,
so a refusal is not a setup failure. (Fast DDS logs "using TCP transport without security" when
a TLS setting fails; the test does not rely on what that means: the counts say what got
through.)
"""

from __future__ import annotations

import datetime as dt
import json
import os
import re
import select
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from bridge_bringup import tls, tls_cli
from support.fastdds_shm import shm_files

REPO = Path(__file__).resolve().parents[4]
#: The processes of the graph and the intruders: python -m support.tls_peer ROLE ...
PEER = ["-m", "support.tls_peer"]
BRIDGE_TLS = REPO / "ros_ws" / "bin" / "bridge-tls"
#: How long the refused intruders run, s from their start, while the control runs on; each
#: must have tried for MIN_TRY_S, two of Fast DDS's 5 s TLS retries.
INTRUDER_S = 14.0
MIN_TRY_S = 10.0
#: The plant's loop must run, and the control get its first sample, within this long, s.
START_TIMEOUT_S = 60.0
PLANT_RUNNING = "tls_peer: plant loop running"
FIRST_SAMPLE = "tls_peer: intruder got a sample"
REFUSED = ("plain_tcp", "no_cert", "other_authority", "expired")
INTRUDERS = ("control", *REFUSED)


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now (the kernel's pick)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def intruder_profile(
    path: Path,
    hub_port: int,
    *,
    use_tls: bool,
    trust: Path | None = None,
    cert: Path | None = None,
    key: Path | None = None,
) -> Path:
    """A Fast DDS profile of a discovery client of the hub on 127.0.0.1:`hub_port`: TCPv4 only
    (plain, or TLS trusting `trust` and presenting `cert`/`key` if given)."""
    tls_xml = ""
    if use_tls:
        files = [("verify_file", trust), ("cert_chain_file", cert), ("private_key_file", key)]
        tls_xml = (
            "<tls>"
            + "".join(f"<{tag}>{p}</{tag}>" for tag, p in files if p is not None)
            + "<verify_mode><verify>VERIFY_PEER</verify></verify_mode></tls>"
        )
    hub = (
        f"<locator><tcpv4><address>127.0.0.1</address><physical_port>{hub_port}"
        f"</physical_port><port>{hub_port}</port></tcpv4></locator>"
    )
    path.write_text(
        f"""<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"><profiles>
<transport_descriptors><transport_descriptor><transport_id>t</transport_id><type>TCPv4</type>
<listening_ports><port>0</port></listening_ports>
<interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>{tls_xml}
</transport_descriptor></transport_descriptors>
<participant profile_name="intruder" is_default_profile="true"><rtps>
<userTransports><transport_id>t</transport_id></userTransports>
<useBuiltinTransports>false</useBuiltinTransports>
<builtin><discovery_config><discoveryProtocol>CLIENT</discoveryProtocol>
<discoveryServersList><RemoteServer prefix="{tls.HUB_PREFIX}">
<metatrafficUnicastLocatorList>{hub}</metatrafficUnicastLocatorList>
</RemoteServer></discoveryServersList></discovery_config></builtin></rtps></participant>
</profiles></dds>
"""
    )
    return path


def socket_kinds(pid: int) -> dict[str, int]:
    """How many sockets of each kind (tcp, udp, unix, other) process `pid` holds."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            m = re.fullmatch(r"socket:\[(\d+)\]", os.readlink(f"/proc/{pid}/fd/{fd}"))
        except OSError:
            continue
        if m:
            inodes.add(m.group(1))
    kinds = {"tcp": 0, "udp": 0, "unix": 0, "other": 0}
    for table, kind in (("tcp", "tcp"), ("tcp6", "tcp"), ("udp", "udp"), ("udp6", "udp")):
        for line in Path(f"/proc/{pid}/net/{table}").read_text().splitlines()[1:]:
            if line.split()[9] in inodes:
                inodes.discard(line.split()[9])
                kinds[kind] += 1
    for line in Path(f"/proc/{pid}/net/unix").read_text().splitlines()[1:]:
        fields = line.split()
        if len(fields) > 6 and fields[6] in inodes:
            inodes.discard(fields[6])
            kinds["unix"] += 1
    kinds["other"] = len(inodes)
    return kinds


def wait_for_line(proc: subprocess.Popen[str], line: str, timeout_s: float) -> bool:
    """Read `proc`'s stdout until `line` comes (True) or `timeout_s` passes or it ends."""
    assert proc.stdout is not None
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stdout], [], [], 0.5)
        if ready:
            got = proc.stdout.readline()
            if not got:
                return False
            if got.startswith(line):
                return True
    return False


@dataclass
class TlsRun:
    """What the graph's processes and the intruders counted, and what the graph used."""

    plant: dict
    tendons: dict
    intruders: dict[str, dict]
    sockets: dict[str, dict[str, int]]  # per graph process: socket kinds while the loop ran
    shm: dict[str, set[str]]  # per graph process: the Fast DDS /dev/shm files it used
    timings_s: dict[str, float]  # when each phase ended, s after the start
    logs: Path


def _bundles(root: Path, port: int) -> dict[str, Path]:
    """The graph's authority with a bundle for the graph and one for the control intruder; an
    expired bundle of that authority; a bundle of another authority."""
    link = tls.make_link("127.0.0.1", port, "127.0.0.1")
    ours, other = root / "ours", root / "other"
    tls.make_ca(ours)
    tls.make_ca(other, name="another authority")
    three_days_ago = dt.datetime.now(dt.UTC) - dt.timedelta(days=3)
    return {
        "graph": tls.make_host(ours, "graph", link),
        "control": tls.make_host(ours, "intruder", link),
        "other_authority": tls.make_host(other, "intruder", link),
        "expired": tls.make_host(ours, "stale", link, 1, valid_from=three_days_ago),
    }


def _intruder_profiles(root: Path, port: int, b: dict[str, Path]) -> dict[str, Path]:
    ca = b["graph"] / "ca.crt"  # the refused ones trust the graph: the refusal is the graph's

    def with_cert(name: str) -> Path:
        bundle = b[name]
        path = root / f"{name}.xml"
        cert, key = bundle / "host.crt", bundle / "host.key"
        return intruder_profile(path, port, use_tls=True, trust=ca, cert=cert, key=key)

    return {
        "control": with_cert("control"),
        "plain_tcp": intruder_profile(root / "plain_tcp.xml", port, use_tls=False),
        "no_cert": intruder_profile(root / "no_cert.xml", port, use_tls=True, trust=ca),
        "other_authority": with_cert("other_authority"),
        "expired": with_cert("expired"),
    }


@pytest.fixture(scope="module")
def tls_run(tmp_path_factory: pytest.TempPathFactory) -> TlsRun:
    root = tmp_path_factory.mktemp("tls")
    port = free_port()
    b = _bundles(root, port)
    path = os.pathsep.join(p for p in (str(REPO / "tests"), os.environ.get("PYTHONPATH")) if p)
    base_env = {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": path}
    procs: dict[str, subprocess.Popen[str]] = {}
    logs = root / "logs"
    logs.mkdir()

    def start(name: str, cmd: list[str], env: dict[str, str]) -> subprocess.Popen[str]:
        with (logs / f"{name}.log").open("w") as err:
            procs[name] = subprocess.Popen(
                cmd, env=env, stdout=subprocess.PIPE, stderr=err, stdin=subprocess.DEVNULL,
                text=True,
            )  # fmt: skip
        return procs[name]

    bridge_tls = [sys.executable, "-m", "bridge_bringup.tls_cli"]
    graph = [*bridge_tls, "run", str(b["graph"]), "--", sys.executable, *PEER]
    # the lockstep loop takes what CPU it can: the plant niced leaves the intruders theirs to
    # start (the tendons are not, so that their liveliness is asserted in time)
    nice = ["nice", "-n", "10"]
    t0 = time.monotonic()
    timings: dict[str, float] = {}

    def mark(phase: str) -> None:
        timings[phase] = round(time.monotonic() - t0, 2)

    try:
        hub = start("hub", [*bridge_tls, "hub", str(b["graph"])], base_env)
        assert wait_for_line(hub, tls_cli.HUB_READY, START_TIMEOUT_S), f"no hub; see {logs}"
        mark("hub_ready")
        out = str(root / "plant.json")
        plant = start("plant", [*nice, *graph, "plant", "--out", out], base_env)
        start("tendons", [*graph, "tendons", "--out", str(root / "tendons.json")], base_env)
        assert wait_for_line(plant, PLANT_RUNNING, START_TIMEOUT_S), f"no loop; see {logs}"
        mark("loop_running")
        pids = {n: procs[n].pid for n in ("hub", "plant", "tendons")}
        sockets = {n: socket_kinds(pid) for n, pid in pids.items()}
        shm = {n: shm_files(pid) for n, pid in pids.items()}
        intruder_env = {k: v for k, v in base_env.items() if k != "OPENSSL_CONF"}
        intruder_env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SYSTEM_DEFAULT"  # no UDP, no SHM
        profiles = _intruder_profiles(root, port, b)

        def intrude(name: str) -> None:
            out = str(root / f"{name}.json")
            cmd = [sys.executable, *PEER, "intruder", "--name", name, "--out", out]
            env = {**intruder_env, "FASTRTPS_DEFAULT_PROFILES_FILE": str(profiles[name])}
            start(name, cmd, env)

        # the control first: refused intruders that retry can hold the hub's one TLS handshake
        # at a time from a newcomer (README), which is not what the control is here to show
        intrude("control")
        wait_for_line(procs["control"], FIRST_SAMPLE, START_TIMEOUT_S)  # checked by the tests
        mark("control_first_sample")
        for name in REFUSED:
            intrude(name)
        time.sleep(INTRUDER_S)
        for name in INTRUDERS:
            tls_cli.stop(procs[name], timeout_s=20.0)
        mark("intruders_done")
        for name in ("plant", "tendons", "hub"):
            tls_cli.stop(procs[name], timeout_s=20.0)
        mark("graph_down")
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()

    def read(name: str) -> dict:
        return dict(json.loads((root / f"{name}.json").read_text()))

    intruders = {n: read(n) for n in INTRUDERS}
    run = TlsRun(read("plant"), read("tendons"), intruders, sockets, shm, timings, logs)
    counts = {"plant": run.plant, "tendons": run.tendons, "intruders": intruders, "t": timings}
    (root / "counts.json").write_text(json.dumps(counts, indent=1))
    return run


pytestmark = pytest.mark.ros


def _log_tails(logs: Path, names: tuple[str, ...] = ("hub", "control"), lines: int = 15) -> str:
    """The last `lines` lines of the stderr logs of `names`, for a failure's message."""
    tails = []
    for name in names:
        path = logs / f"{name}.log"
        text = path.read_text(errors="replace").splitlines() if path.exists() else ["(no log)"]
        tails.append(f"--- {name}.log ---\n" + "\n".join(text[-lines:]))
    return "\n".join(tails)


def _refused(run: TlsRun, name: str) -> None:
    """`name` got no sample of the plant's topics and none of its commands reached the plant,
    while the control, the same intruder with a valid certificate, got both."""
    control, intruder = run.intruders["control"], run.intruders[name]
    assert intruder["sent"] > 0 and control["sent"] > 0
    assert intruder["ran_s"] >= MIN_TRY_S, intruder  # time for two TLS retries
    # the positive control got through, and ran on while the refused intruders tried
    assert min(control["samples"].values()) > 0, (control, _log_tails(run.logs))
    assert control["ran_s"] >= INTRUDER_S, control
    got = run.plant["intruder_commands"]
    assert got.get("control", 0) > 0 and run.plant["guard_trips"]["a_left"] > 0, run.plant
    assert sum(intruder["samples"].values()) == 0, (name, intruder)
    assert got.get(name, 0) == 0, (name, got)


def test_the_certified_graph_runs_its_closed_loop_over_tls(tls_run: TlsRun) -> None:
    plant, tendons = tls_run.plant, tls_run.tendons
    assert plant["timeouts"] == 0
    assert plant["steps"] > 100  # lockstep: each step waited for the four tendons' commands
    # a step needs the answers of the four tendons to the sample before; the witnesses beside
    # them may have one message of the last step still queued when the run is stopped
    assert all(n >= plant["steps"] - 1 for n in plant["commands"].values()), plant
    assert all(n >= plant["steps"] - 1 for n in tendons["samples"].values()), tendons
    for name, kinds in tls_run.sockets.items():  # TCP only: no UDP, no shared memory
        assert kinds["tcp"] > 0 and kinds["udp"] == 0, (name, kinds)
        assert not tls_run.shm[name], (name, tls_run.shm[name])
    plain = tls_run.intruders["plain_tcp"]  # plain TCP to the hub's port: nothing
    assert sum(plain["samples"].values()) == 0, plain


def test_an_intruder_without_a_valid_certificate_gets_nothing_and_delivers_nothing(
    tls_run: TlsRun,
) -> None:
    for name in ("plain_tcp", "no_cert", "expired"):
        _refused(tls_run, name)


def test_an_intruder_with_another_authoritys_certificate_gets_nothing_and_delivers_nothing(
    tls_run: TlsRun,
) -> None:
    _refused(tls_run, "other_authority")

"""`bridge-tls`: the authority, the host bundles and their Fast DDS profiles; every user mistake
answered in one line with exit code 2 (no ROS needed but for the command's wrapper)."""

from __future__ import annotations

import datetime as dt
import os
import shutil
import socket
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from bridge_bringup import tls
from bridge_bringup.tls_cli import main

REPO = Path(__file__).resolve().parents[4]
NS = {"d": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


@pytest.fixture
def certs(tmp_path: Path) -> Path:
    """An authority and the bundle of host `deck1` (hub on 127.0.0.1:42100)."""
    assert main(["ca", str(tmp_path)]) == 0
    assert main(["host", str(tmp_path), "deck1"]) == 0
    return tmp_path


def one_line_error(capsys: pytest.CaptureFixture[str], rc: int, *words: str) -> str:
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.startswith("bridge-tls") and ": error: " in err and err.count("\n") == 1, err
    assert all(w in err for w in words), err
    return err


def test_the_command_makes_an_authority_and_a_bundle(tmp_path: Path) -> None:
    """Through ros_ws/bin/bridge-tls (`ros2 run bridge_bringup tls`), as after the bootstrap."""
    cmd = [str(REPO / "ros_ws" / "bin" / "bridge-tls")]
    env = {k: v for k, v in os.environ.items() if k != "BRIDGE_WS"}  # the wrapper activates
    for args in (["ca", str(tmp_path)], ["host", str(tmp_path), "deck1"]):
        proc = subprocess.run(cmd + args, env=env, capture_output=True, text=True, timeout=60)
        assert proc.returncode == 0, proc.stderr
    bundle = tmp_path / "hosts" / "deck1"
    assert sorted(p.name for p in bundle.iterdir()) == sorted(tls.BUNDLE_FILES)
    assert (bundle / "host.key").stat().st_mode & 0o777 == 0o600
    assert (tmp_path / "ca" / "ca.key").stat().st_mode & 0o777 == 0o600
    assert not (bundle / "ca.key").exists()  # the authority's key stays where it was made
    proc = subprocess.run(cmd + ["host", str(tmp_path), "deck1"], env=env, capture_output=True,
                          text=True, timeout=60)  # fmt: skip
    assert proc.returncode == 2 and "already exists" in proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr


def test_the_profiles_are_tcp_with_tls_only(
    certs: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bundle = certs / "hosts" / "deck1"
    assert main(["env", str(bundle)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("unset ") and "ROS_DISCOVERY_SERVER" in lines[0]
    exports = dict(line.removeprefix("export ").split("=", 1) for line in lines[1:])
    assert exports["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"
    assert Path(exports["OPENSSL_CONF"]).read_text() == tls.OPENSSL_CONFIG
    assert "VerifyMode = Peer,Require" in tls.OPENSSL_CONFIG
    for role, port in (("node", "0"), ("hub", "42100")):
        root = ET.parse(tls.profile_path(bundle, role)).getroot()
        transports = root.findall(".//d:transport_descriptor", NS)
        assert [t.findtext("d:type", namespaces=NS) for t in transports] == ["TCPv4"]
        t = transports[0]
        assert t.findtext("d:listening_ports/d:port", namespaces=NS) == port
        assert t.findtext("d:enable_tcp_nodelay", namespaces=NS) == "true"
        assert t.findtext("d:tls/d:verify_file", namespaces=NS) == str(
            (bundle / "ca.crt").resolve()
        )
        assert t.findtext("d:tls/d:private_key_file", namespaces=NS).endswith("host.key")
        assert root.findtext(".//d:useBuiltinTransports", namespaces=NS) == "false"
        expected = "SERVER" if role == "hub" else "CLIENT"
        assert root.findtext(".//d:discoveryProtocol", namespaces=NS) == expected


def test_user_mistakes_are_one_line(
    certs: Path, tmp_path_factory: pytest.TempPathFactory, capsys: pytest.CaptureFixture[str]
) -> None:
    bundle = certs / "hosts" / "deck1"
    err = one_line_error
    err(capsys, main(["ca", str(certs)]), "already holds an authority")
    err(capsys, main(["host", str(certs), "bad_name"]), "DNS name", "bad_name")
    err(capsys, main(["host", str(certs), "deck2", "--days", "40000"]), "--days")
    err(capsys, main(["host", str(certs), "deck2", "--hub-address", "hub.local"]), "IPv4")
    err(capsys, main(["host", str(certs), "deck2", "--hub-port", "70000"]), "1..65535")
    err(capsys, main(["host", str(tmp_path_factory.mktemp("none")), "deck2"]), "no authority")
    err(capsys, main(["env", str(certs / "hosts" / "nosuch")]), "not a host bundle", "missing")
    err(capsys, main(["run", str(bundle)]), "needs a command")
    err(capsys, main(["env", str(bundle), "--", "ls"]), "only run takes a command")
    assert main(["host", str(certs), "elsewhere", "--hub-address", "203.0.113.1"]) == 0
    capsys.readouterr()
    elsewhere = str(certs / "hosts" / "elsewhere")  # 203.0.113.1: a documentation address
    assert main(["env", elsewhere]) == 0  # all interfaces
    capsys.readouterr()
    tls.make_host(
        certs, "elsewhere", tls.make_link("203.0.113.1", 42100, "203.0.113.77"), force=True
    )
    err(capsys, main(["env", elsewhere]), "203.0.113.77", "not an address of this host")
    err(capsys, main(["run", str(bundle), "--", "/nonexistent/cmd"]), "cannot run")
    with pytest.raises(SystemExit) as exit_:
        main(["host", str(certs)])  # argparse's mistakes: the same one line and code
    err(capsys, int(str(exit_.value)), "required: host")
    # an expired certificate, and one not yet valid
    tls.make_host(certs, "deck1", tls.make_link("127.0.0.1", 42100, None), 1, force=True,
                  valid_from=dt.datetime.now(dt.UTC) - dt.timedelta(days=2))  # fmt: skip
    err(capsys, main(["env", str(bundle)]), "host.crt expired on", "--force")
    tls.make_host(certs, "deck1", tls.make_link("127.0.0.1", 42100, None), 1, force=True,
                  valid_from=dt.datetime.now(dt.UTC) + dt.timedelta(days=2))  # fmt: skip
    err(capsys, main(["env", str(bundle)]), "not valid before")
    assert main(["host", str(certs), "deck1", "--force"]) == 0
    capsys.readouterr()
    # a certificate of another authority put into the bundle; a key readable by others
    other = tmp_path_factory.mktemp("other")
    tls.make_ca(other)
    stranger = tls.make_host(other, "deck1", tls.make_link("127.0.0.1", 42100, None))
    good = (bundle / "host.crt").read_bytes()
    shutil.copyfile(stranger / "host.crt", bundle / "host.crt")
    err(capsys, main(["env", str(bundle)]), "is not signed by")
    (bundle / "host.crt").write_bytes(good)
    shutil.copyfile(stranger / "host.key", bundle / "host.key")
    err(capsys, main(["env", str(bundle)]), "is not the key of")
    (bundle / "host.key").chmod(0o644)
    err(capsys, main(["env", str(bundle)]), "can be read by others", "chmod 600")


def test_a_taken_hub_port_is_one_line(certs: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        assert main(["host", str(certs), "hub1", "--hub-port", str(port)]) == 0
        capsys.readouterr()
        rc = main(["hub", str(certs / "hosts" / "hub1")])
        one_line_error(capsys, rc, f"127.0.0.1:{port}", "another hub")

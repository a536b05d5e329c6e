"""ros_ws/bootstrap: idempotent, and its failures say what is wrong and what to do."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BOOTSTRAP = REPO / "ros_ws" / "bootstrap"


def load_bootstrap():
    spec = importlib.util.spec_from_file_location("bootstrap", REPO / "ros_ws/tools/bootstrap.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def snapshot(root: Path) -> dict[str, int]:
    """mtime (ns) of every file and folder under root, links not followed."""
    return {str(p): p.lstat().st_mtime_ns for p in root.rglob("*")}


def test_second_run_rebuilds_nothing() -> None:
    first = subprocess.run([str(BOOTSTRAP)], capture_output=True, text=True, timeout=1200)
    assert first.returncode == 0, first.stdout + first.stderr
    before = {**snapshot(REPO / "ros_ws" / "build"), **snapshot(REPO / "ros_ws" / "install")}
    second = subprocess.run([str(BOOTSTRAP)], capture_output=True, text=True, timeout=600)
    assert second.returncode == 0, second.stdout + second.stderr
    assert "python packages: up to date" in second.stdout
    assert "nothing rebuilt" in second.stdout
    after = {**snapshot(REPO / "ros_ws" / "build"), **snapshot(REPO / "ros_ws" / "install")}
    assert after == before


def test_unsupported_python_is_refused_with_advice() -> None:
    bootstrap = load_bootstrap()
    bootstrap.check_python((3, 11, 7))
    with pytest.raises(bootstrap.BootstrapError) as err:
        bootstrap.check_python((3, 12, 1))
    assert "unsupported Python 3.12.1" in str(err.value)
    assert "python3.11" in str(err.value)


def test_unreachable_registry_is_named(tmp_path: Path) -> None:
    """A real pip run against an index nobody serves, classified by the bootstrap."""
    env = dict(os.environ, PIP_CONFIG_FILE=os.devnull, PIP_NO_INPUT="1")
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "download",
            "--no-deps",
            "--isolated",
            "-d",
            str(tmp_path),
            "--index-url",
            "http://127.0.0.1:9/simple",
            "--retries",
            "1",
            "--timeout",
            "2",
            "bridge-no-such-package",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert proc.returncode != 0
    message = load_bootstrap().pip_failure_message(proc.stdout + proc.stderr, tmp_path / "x.log")
    assert message.startswith("cannot reach the package registry")
    assert "run ros_ws/bootstrap again" in message


def test_failed_package_build_names_package_and_log(tmp_path: Path) -> None:
    bootstrap = load_bootstrap()
    pkg = tmp_path / "src" / "broken_probe"
    (pkg / "resource").mkdir(parents=True)
    (pkg / "resource" / "broken_probe").write_text("")
    (pkg / "setup.cfg").write_text("")
    (pkg / "package.xml").write_text(
        textwrap.dedent("""\
        <?xml version="1.0"?>
        <package format="3">
          <name>broken_probe</name><version>0.0.1</version><description>x</description>
          <maintainer email="probe@example.org">t</maintainer><license>Apache-2.0</license>
          <export><build_type>ament_python</build_type></export>
        </package>
        """)
    )
    (pkg / "setup.py").write_text(
        textwrap.dedent("""\
        from setuptools import setup
        setup(name="broken_probe", version="0.0.1", packages=[],
              data_files=[("share/broken_probe", ["package.xml", "file_that_is_missing.txt"])])
        """)
    )
    with pytest.raises(bootstrap.BootstrapError) as err:
        bootstrap.colcon_build(
            force=True,
            packages=[pkg],
            build=tmp_path / "build",
            install=tmp_path / "install",
            log=tmp_path / "log",
        )
    text = str(err.value)
    assert "colcon build failed for package(s): broken_probe" in text
    assert str(tmp_path / "log") in text and "stdout_stderr.log" in text
    assert "file_that_is_missing.txt" in text  # the tail of the package's own log

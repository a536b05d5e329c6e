"""`ros2 run` finds and runs an executable that colcon installed, as ros2cli does.

A small ament_python package is built with the workspace's colcon into a temporary workspace;
its console script prints its arguments, so the test sees that --ros-args pass through.
"""

from __future__ import annotations

import os
import shlex
import subprocess
import textwrap
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros
ROS2 = Path(__file__).resolve().parents[1] / "ros_ws" / "bin" / "ros2"
PKG = "bridge_run_probe"


@pytest.fixture(scope="module")
def probe_prefix(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Build a one-executable ament_python package; return its install prefix."""
    ws = tmp_path_factory.mktemp("probe_ws")
    src = ws / "src" / PKG
    (src / PKG).mkdir(parents=True)
    (src / "resource").mkdir()
    (src / "resource" / PKG).write_text("")
    (src / PKG / "__init__.py").write_text("")
    (src / PKG / "echo.py").write_text(
        textwrap.dedent("""\
        import sys


        def main():
            print("ARGS=" + "|".join(sys.argv[1:]))
        """)
    )
    (src / "package.xml").write_text(
        textwrap.dedent(f"""\
        <?xml version="1.0"?>
        <package format="3">
          <name>{PKG}</name><version>0.0.1</version><description>probe</description>
          <maintainer email="probe@example.org">t</maintainer><license>Apache-2.0</license>
          <export><build_type>ament_python</build_type></export>
        </package>
        """)
    )
    (src / "setup.cfg").write_text(
        f"[develop]\nscript_dir=$base/lib/{PKG}\n[install]\ninstall_scripts=$base/lib/{PKG}\n"
    )
    (src / "setup.py").write_text(
        textwrap.dedent(f"""\
        from setuptools import setup
        setup(name="{PKG}", version="0.0.1", packages=["{PKG}"],
              data_files=[("share/ament_index/resource_index/packages", ["resource/{PKG}"]),
                          ("share/{PKG}", ["package.xml"])],
              entry_points={{"console_scripts": ["echo = {PKG}.echo:main"]}})
        """)
    )
    subprocess.run(
        [
            "colcon",
            "--log-base",
            str(ws / "log"),
            "build",
            "--base-paths",
            str(ws / "src"),
            "--build-base",
            str(ws / "build"),
            "--install-base",
            str(ws / "install"),
        ],
        cwd=ws,
        check=True,
        capture_output=True,
    )
    return ws / "install" / PKG


def run_ros2(args: list[str], prefix: Path | None) -> subprocess.CompletedProcess[str]:
    """Run `ros2 ARGS` as a user would: with the probe's workspace sourced as an overlay."""
    env = dict(os.environ, BRIDGE_ROS2_STANDIN="1")
    overlay = f". {shlex.quote(str(prefix.parent / 'setup.bash'))} && " if prefix else ""
    command = overlay + " ".join(shlex.quote(a) for a in [str(ROS2), *args])
    return subprocess.run(
        ["bash", "-c", command], env=env, capture_output=True, text=True, timeout=60
    )


def test_runs_installed_executable_with_ros_args(probe_prefix: Path) -> None:
    assert (probe_prefix / "lib" / PKG / "echo").is_file()
    out = run_ros2(
        ["run", PKG, "echo", "plain", "--ros-args", "-p", "rate:=200.0", "-r", "__node:=x"],
        probe_prefix,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ARGS=plain|--ros-args|-p|rate:=200.0|-r|__node:=x"


def test_lists_package_executables(probe_prefix: Path) -> None:
    out = run_ros2(["pkg", "executables", PKG], probe_prefix)
    assert out.returncode == 0
    assert out.stdout.split("\n")[0] == f"{PKG} echo"


def test_missing_package_fails_like_ros2cli(probe_prefix: Path) -> None:
    out = run_ros2(["run", "no_such_package", "echo"], probe_prefix)
    assert out.returncode == 1
    assert "Package 'no_such_package' not found" in out.stderr


def test_missing_executable_fails_like_ros2cli(probe_prefix: Path) -> None:
    out = run_ros2(["run", PKG, "no_such_exe"], probe_prefix)
    assert out.returncode == 1
    assert "No executable found" in out.stderr and "echo" in out.stderr


def test_unknown_verb_names_the_verbs_it_has() -> None:
    out = run_ros2(["topic", "list"], None)
    assert out.returncode == 2
    assert "'topic' is not available" in out.stderr
    for verb in ("run", "pkg", "bag"):
        assert verb in out.stderr


def _fake_path(tmp_path: Path, name: str, script: str) -> Path:
    d = tmp_path / name
    d.mkdir()
    (d / "ros2").write_text(script)
    (d / "ros2").chmod(0o755)
    return d


def test_hands_over_to_a_real_ros2cli_on_path(tmp_path: Path) -> None:
    real = _fake_path(tmp_path, "real", '#!/bin/sh\necho "real ros2cli: $*"\n')
    env = dict(os.environ, PATH=f"{real}:{os.environ['PATH']}")
    env.pop("BRIDGE_ROS2_STANDIN", None)
    out = subprocess.run(
        [str(ROS2), "topic", "list"], env=env, capture_output=True, text=True, timeout=30
    )
    assert out.returncode == 0 and out.stdout.strip() == "real ros2cli: topic list"


def test_another_checkouts_stand_in_on_path_is_not_a_ros2cli(tmp_path: Path) -> None:
    # two clones' ros_ws/bin on PATH (one activated, another's bin called): without the check
    # each handed over to the other, forever
    other = _fake_path(tmp_path, "other_clone_bin", ROS2.read_text())
    env = dict(os.environ, PATH=f"{other}:{ROS2.parent}:{os.environ['PATH']}")
    env.pop("BRIDGE_ROS2_STANDIN", None)
    out = subprocess.run(
        [str(ROS2), "topic", "list"], env=env, capture_output=True, text=True, timeout=30
    )
    assert out.returncode == 2 and "'topic' is not available" in out.stderr

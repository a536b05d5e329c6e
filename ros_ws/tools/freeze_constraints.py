"""Regenerate ros_ws/constraints.txt: the full resolved set of ros_ws/requirements.txt.

Runs pip's resolver (no install) with --report and pins every distribution it would install.
The ROS wheels' file names (ros_rclpy-7.1.6-...) differ from the names in their metadata
(rclpy), and requirements refer to the file names, so pins are taken from the file names.
Usage: ros_ws/.venv/bin/python ros_ws/tools/freeze_constraints.py
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

WS = Path(__file__).resolve().parents[1]
#: Left to the venv: pinning them would change the interpreter's own packaging tools (colcon's
#: symlink install runs `setup.py develop` with the venv's setuptools).
UNPINNED = ("pip", "setuptools", "wheel")
HEADER = """\
# Full resolved set of the workspace venv (transitive wheels included), generated from
# requirements.txt on Debian 12 / CPython 3.11 (x86_64) by ros_ws/tools/freeze_constraints.py.
"""


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / "report.json"
        subprocess.run(
            [
                sys.executable,
                "-m",
                "pip",
                "install",
                "--dry-run",
                "--ignore-installed",
                "--quiet",
                "--report",
                str(report),
                "-r",
                str(WS / "requirements.txt"),
            ],
            check=True,
            stderr=subprocess.DEVNULL,
        )
        items = json.loads(report.read_text())["install"]
    pins = {}
    for item in items:
        filename = item["download_info"]["url"].rsplit("/", 1)[-1]
        if filename.endswith(".whl"):
            name, version = filename.split("-")[:2]
        else:
            name, version = re.match(r"(.+)-([0-9][^-]*)\.(?:tar\.gz|zip)$", filename).groups()
        pins[re.sub(r"[-_.]+", "-", name).lower()] = version
    for name in UNPINNED:
        pins.pop(name, None)
    lines = [f"{name}=={pins[name]}" for name in sorted(pins)]
    (WS / "constraints.txt").write_text(HEADER + "\n".join(lines) + "\n")
    print(f"pinned {len(lines)} distributions in {WS / 'constraints.txt'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

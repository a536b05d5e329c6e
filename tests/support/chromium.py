"""Headless Chromium for the tests that read a page as a browser renders it.

ensure_chromium() returns the path of Debian's ``chromium``; where it is missing and we are
root (CI and the developers' machines), it installs it first with apt-get (one line says so;
11 s and 290 MB installed on this kind of machine). dump_dom() loads a URL, lets its scripts
run for a virtual-time budget and returns the DOM as rendered; screenshot() saves a PNG.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

#: Flags for a headless run as root in a container (no sandbox, no GPU, no first-run UI).
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-dev-shm-usage",
    "--no-first-run",
    "--no-default-browser-check",
    "--disable-extensions",
    "--hide-scrollbars",
]


class ChromiumMissingError(RuntimeError):
    """chromium is not installed and could not be installed here."""


def ensure_chromium() -> str:
    """The chromium executable, installed from Debian's packages where missing (as root)."""
    found = shutil.which("chromium")
    if found:
        return found
    if os.geteuid() != 0:
        raise ChromiumMissingError(
            "chromium is not installed; as root: apt-get update && apt-get install -y chromium"
        )
    print(
        "[tests] chromium not found: installing Debian's chromium package "
        "(apt-get update && apt-get install -y chromium)",
        flush=True,
    )
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    for argv in (
        ["apt-get", "update", "-qq"],
        ["apt-get", "install", "-y", "-qq", "--no-install-recommends", "chromium"],
    ):
        proc = subprocess.run(argv, env=env, capture_output=True, text=True)
        if proc.returncode != 0:
            raise ChromiumMissingError(
                f"{' '.join(argv)} failed ({proc.returncode}): {proc.stderr.strip()[-500:]}"
            )
    found = shutil.which("chromium")
    if not found:
        raise ChromiumMissingError("apt-get installed chromium, but it is not on PATH")
    return found


def _run(args: list[str], timeout_s: float) -> subprocess.CompletedProcess:
    with tempfile.TemporaryDirectory(prefix="chromium_profile_") as profile:
        return subprocess.run(
            [ensure_chromium(), *FLAGS, f"--user-data-dir={profile}", *args],
            capture_output=True,
            text=True,
            timeout=timeout_s,
        )


def dump_dom(url: str, budget_ms: int = 5000, timeout_s: float = 90.0) -> str:
    """The page's DOM after its scripts ran for budget_ms of virtual time."""
    proc = _run([f"--virtual-time-budget={budget_ms}", "--dump-dom", url], timeout_s)
    if proc.returncode != 0 or "<html" not in proc.stdout:
        raise RuntimeError(
            f"chromium --dump-dom {url} failed ({proc.returncode}): {proc.stderr.strip()[-800:]}"
        )
    return proc.stdout


def screenshot(
    url: str, out: Path, size: str = "1400,900", budget_ms: int = 5000, timeout_s: float = 90.0
) -> Path:
    """A PNG of the page (window size 'W,H' px) after budget_ms of virtual time."""
    proc = _run(
        [f"--virtual-time-budget={budget_ms}", f"--window-size={size}", f"--screenshot={out}", url],
        timeout_s,
    )
    if proc.returncode != 0 or not out.is_file():
        raise RuntimeError(
            f"chromium --screenshot {url} failed ({proc.returncode}): {proc.stderr.strip()[-800:]}"
        )
    return out


if __name__ == "__main__":
    # ros_ws/test runs this before pytest, so that the install line shows on the terminal
    try:
        ensure_chromium()
    except ChromiumMissingError as exc:
        print(f"[tests] {exc}")

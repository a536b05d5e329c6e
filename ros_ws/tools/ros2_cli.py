"""A stand-in for ros2cli where it is not installed (PyPI has no ros2cli wheels).

Resolves executables exactly as ``ros2 run`` does: the package's prefix from the ament index
(the first prefix on AMENT_PREFIX_PATH holding share/ament_index/resource_index/packages/PKG),
then ``<prefix>/lib/PKG/EXE``. Arguments after EXE, ``--ros-args`` included, pass through
unchanged. ``ros2 bag`` is answered by the project's recorder and player (bridge_monitor).
Where a real ros2cli is on PATH, ``ros_ws/bin/ros2`` hands over to it instead.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

VERBS = {
    "run": "Run a package specific executable",
    "pkg": "Various package related sub-commands (list, prefix, executables)",
    "bag": "Record, play and inspect rosbag2 bags (record, play, info, reindex)",
}
#: `ros2 bag VERB` -> (package, executable) of the project's bag tools.
BAG_TOOLS = {
    "record": ("bridge_monitor", "record"),
    "play": ("bridge_monitor", "play"),
    "info": ("bridge_monitor", "bag_info"),
    "reindex": ("bridge_monitor", "bag_info"),
}
#: Extra arguments a `ros2 bag VERB` adds to its executable (reindex = info --recover).
BAG_EXTRA_ARGS = {"reindex": ["--recover"]}


def fail(msg: str, code: int = 1) -> int:
    print(msg, file=sys.stderr)
    return code


def prefixes() -> list[Path]:
    return [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]


def package_prefix(package: str) -> Path | None:
    """First prefix whose ament index lists the package (ament_index_python's rule)."""
    for prefix in prefixes():
        if (prefix / "share" / "ament_index" / "resource_index" / "packages" / package).is_file():
            return prefix
    return None


def all_packages() -> list[str]:
    names: set[str] = set()
    for prefix in prefixes():
        index = prefix / "share" / "ament_index" / "resource_index" / "packages"
        if index.is_dir():
            names.update(p.name for p in index.iterdir() if p.is_file())
    return sorted(names)


def executables(package: str, prefix: Path) -> list[str]:
    """Executable files in <prefix>/lib/<package>/, as `ros2 pkg executables` lists them."""
    libdir = prefix / "lib" / package
    if not libdir.is_dir():
        return []
    return sorted(p.name for p in libdir.iterdir() if p.is_file() and os.access(p, os.X_OK))


def cmd_run(args: list[str]) -> int:
    usage = "usage: ros2 run [-h] [--prefix PREFIX] package_name executable_name ..."
    prefix_cmd: list[str] = []
    while args and args[0].startswith("-") and args[0] != "--ros-args":
        if args[0] in ("-h", "--help"):
            print(
                f"{usage}\n\nRun a package specific executable; arguments after the "
                "executable (including --ros-args) are passed to it."
            )
            return 0
        if args[0] == "--prefix" and len(args) > 1:
            prefix_cmd = args[1].split()
            args = args[2:]
            continue
        return fail(f"{usage}\nros2 run: error: unrecognized option {args[0]}", 2)
    if len(args) < 2:
        return fail(
            f"{usage}\nros2 run: error: the following arguments are required: "
            "package_name, executable_name",
            2,
        )
    package, exe, rest = args[0], args[1], args[2:]
    prefix = package_prefix(package)
    if prefix is None:
        return fail(f"Package '{package}' not found")
    path = prefix / "lib" / package / exe
    if not (path.is_file() and os.access(path, os.X_OK)):
        known = ", ".join(executables(package, prefix)) or "none"
        return fail(f"No executable found (package '{package}' has: {known})")
    argv = prefix_cmd + [str(path)] + rest
    sys.stdout.flush()
    os.execvp(argv[0], argv)
    return 0  # not reached


def cmd_pkg(args: list[str]) -> int:
    sub = args[0] if args else ""
    if sub == "list":
        print("\n".join(all_packages()))
        return 0
    if sub in ("prefix", "executables") and len(args) >= 2:
        package = args[1]
        prefix = package_prefix(package)
        if prefix is None:
            return fail(f"Package not found: {package}")
        if sub == "prefix":
            print(prefix)
        else:
            for exe in executables(package, prefix):
                print(f"{package} {exe}")
        return 0
    if sub == "executables" and len(args) == 1:
        for package in all_packages():
            prefix = package_prefix(package)
            if prefix is not None:
                for exe in executables(package, prefix):
                    print(f"{package} {exe}")
        return 0
    return fail("usage: ros2 pkg {list | prefix PACKAGE | executables [PACKAGE]}", 2)


def cmd_bag(args: list[str]) -> int:
    sub = args[0] if args else ""
    if sub not in BAG_TOOLS:
        return fail(
            "usage: ros2 bag {record | play | info | reindex} ...  (backed by "
            "bridge_monitor's recorder and player)",
            2,
        )
    package, exe = BAG_TOOLS[sub]
    return cmd_run([package, exe, *BAG_EXTRA_ARGS.get(sub, []), *args[1:]])


def main(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help"):
        lines = [
            "usage: ros2 <command> [<arg> ...]",
            "",
            "ros_ws's stand-in for ros2cli (not installed here). Commands:",
        ]
        lines += [f"  {verb:<6} {text}" for verb, text in VERBS.items()]
        print("\n".join(lines))
        return 0 if argv else 2
    verb, rest = argv[0], argv[1:]
    if verb == "run":
        return cmd_run(rest)
    if verb == "pkg":
        return cmd_pkg(rest)
    if verb == "bag":
        return cmd_bag(rest)
    have = ", ".join(VERBS)
    return fail(
        f"ros2: '{verb}' is not available here: this is ros_ws's stand-in for ros2cli, "
        f"which implements: {have}. Install ROS 2 Jazzy's ros2cli for the others.",
        2,
    )

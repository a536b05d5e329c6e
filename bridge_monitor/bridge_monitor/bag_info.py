"""`ros2 bag info BAG` (and `ros2 bag reindex BAG`): what a bag holds, in ros2 bag info's layout.

``bag_info BAG`` prints files, size, storage id, duration, start and end, and per topic its type,
message count and serialization format. ``bag_info --recover BAG`` (``ros2 bag reindex BAG``)
first makes a bag whose recorder was killed readable (bag_recovery.recover_bag). ``--json``
prints the summary as JSON. Errors (missing, truncated, corrupt bag) are one line, exit 2.
"""

from __future__ import annotations

import json
import sys
from datetime import UTC, datetime
from typing import Any

from bridge_graph.contract import stamp_to_s
from bridge_monitor import bag_cli, bag_reader, bag_recovery, bag_types


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{n} B"
        n /= 1024
    return f"{n} B"  # not reached


def _time(t_ns: int) -> str:
    stamp = datetime.fromtimestamp(stamp_to_s(t_ns), tz=UTC)
    return f"{stamp:%b %d %Y %H:%M:%S}.{(t_ns // 1_000_000) % 1000:03d} ({stamp_to_s(t_ns):.9f})"


def format_summary(s: bag_reader.BagSummary) -> str:
    """The summary as `ros2 bag info` prints it (times in UTC)."""
    label = 19
    lines = [f"{'Files:':<{label}}{s.files[0] if s.files else ''}"]
    lines += [f"{'':<{label}}{f}" for f in s.files[1:]]
    lines += [
        f"{'Bag size:':<{label}}{_size(s.size_bytes)}",
        f"{'Storage id:':<{label}}{s.storage_id}",
        f"{'ROS Distro:':<{label}}{s.ros_distro}",
        f"{'Duration:':<{label}}{s.duration_s:.9f}s",
        f"{'Start:':<{label}}{_time(s.start_ns)}",
        f"{'End:':<{label}}{_time(s.end_ns)}",
        f"{'Messages:':<{label}}{s.message_count}",
    ]
    width = max((len(t.name) for t in s.topics), default=0)
    twidth = max((len(t.msgtype) for t in s.topics), default=0)
    cwidth = max((len(str(t.count)) for t in s.topics), default=1)
    for k, t in enumerate(s.topics):
        head = "Topic information: " if k == 0 else " " * label
        lines.append(
            f"{head}Topic: {t.name:<{width}} | Type: {t.msgtype:<{twidth}} | "
            f"Count: {t.count:>{cwidth}} | Serialization Format: cdr"
        )
    if not s.topics:
        lines.append("Topic information: ")
    return "\n".join(lines)


def summary_dict(s: bag_reader.BagSummary) -> dict[str, Any]:
    """The summary as JSON-ready data (times in ns and s)."""
    return {
        "path": str(s.path),
        "files": s.files,
        "size_bytes": s.size_bytes,
        "storage_id": s.storage_id,
        "ros_distro": s.ros_distro,
        "start_ns": s.start_ns,
        "end_ns": s.end_ns,
        "duration_s": s.duration_s,
        "message_count": s.message_count,
        "topics": [{"name": t.name, "type": t.msgtype, "count": t.count} for t in s.topics],
    }


def main(argv: list[str] | None = None) -> int:
    p = bag_cli.ArgumentParser(prog="ros2 bag info", description=__doc__.splitlines()[0])
    p.add_argument("bag", help="bag folder (with metadata.yaml)")
    p.add_argument(
        "--recover",
        action="store_true",
        help="first recover a bag whose recorder was killed (ros2 bag reindex)",
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        summary = (
            bag_recovery.recover_bag(args.bag) if args.recover else bag_reader.summarize(args.bag)
        )
    except bag_types.BagError as exc:
        print(f"ros2 bag info: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(summary_dict(summary), indent=2) if args.json else format_summary(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())

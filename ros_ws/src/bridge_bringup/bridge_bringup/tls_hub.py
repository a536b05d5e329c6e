"""The discovery hub of the TLS graph: a participant that only serves discovery.

Started by `bridge-tls hub BUNDLE` or `bridge-tls run BUNDLE --hub`, which give it the hub's
profile (bridge_bringup.tls): it listens on the link's TCP port with TLS, learns every node
that connects with a certificate of the authority and tells each of them about the others.
It carries no topic of the graph. Prints `bridge-tls hub: ready ...` once it is listening and
runs until SIGINT or SIGTERM.
"""

from __future__ import annotations

import os
import sys

import rclpy
from rclpy.executors import ExternalShutdownException

from bridge_bringup.tls_cli import HUB_READY


def main(argv: list[str] | None = None) -> int:
    """Entry point of the hub process; 2 when it was started without the hub's profile."""
    profile = os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE", "")
    if not profile.endswith("fastdds_hub.xml"):
        sys.stderr.write("tls_hub: error: start it with `bridge-tls hub BUNDLE`\n")
        return 2
    # rclpy's own signal handler: SIGINT and SIGTERM shut the context down, and spin() ends
    # with ExternalShutdownException (nothing is raised from the handler)
    rclpy.init(args=argv if argv is not None else sys.argv)
    node = rclpy.create_node("bridge_tls_hub")
    print(f"{HUB_READY} ({profile})", flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())

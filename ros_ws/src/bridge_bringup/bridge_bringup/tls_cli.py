"""`bridge-tls` (also `ros2 run bridge_bringup tls`): certificates and TLS profiles of the graph.

Examples:
  bridge-tls ca certs                                   # the authority: certs/ca/
  bridge-tls host certs deck1                           # a host's bundle: certs/hosts/deck1/
  bridge-tls host certs deck2 --hub-address 10.0.0.5 --interface 10.0.0.6
  bridge-tls run certs/hosts/deck1 --hub -- bridge-run storm   # hub and graph on one host
  bridge-tls hub certs/hosts/deck1                      # the discovery hub alone
  eval "$(bridge-tls env certs/hosts/deck1)"            # this shell's ROS processes use TLS

User mistakes give one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import NoReturn

from bridge_bringup import tls

#: How long `run --hub` waits for the hub to be up, s.
HUB_START_TIMEOUT_S = 30.0
#: The line the hub prints on stdout once its participant is listening.
HUB_READY = "bridge-tls hub: ready"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def _parser() -> _Parser:
    p = _Parser(
        prog="bridge-tls",
        description="Make the authority and the host certificates of the TLS graph, and start "
        "ROS processes with its Fast DDS profile (TCP with mutual TLS; no UDP, no shared memory).",
    )
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    ca = sub.add_parser("ca", help="make the certificate authority in DIR/ca")
    ca.add_argument("dir", type=Path)
    ca.add_argument("--name", default="bridge links CA", help="the authority's common name")
    ca.add_argument("--days", type=int, default=tls.CA_DAYS, help="lifetime, days")
    host = sub.add_parser(
        "host", help="make a host's key, certificate and bundle in DIR/hosts/HOST"
    )
    host.add_argument("dir", type=Path)
    host.add_argument("host", help="the host's name (the certificate's CN and DNS name)")
    host.add_argument("--days", type=int, default=tls.HOST_DAYS, help="lifetime, days")
    host.add_argument("--hub-address", default="127.0.0.1", help="IPv4 address of the hub")
    host.add_argument("--hub-port", type=int, default=tls.DEFAULT_HUB_PORT, help="the hub's port")
    host.add_argument(
        "--interface",
        default=None,
        help="IPv4 address this host's participants listen on (default: 127.0.0.1 when the hub "
        "is on 127.0.0.1, else all interfaces)",
    )
    host.add_argument("--force", action="store_true", help="replace an existing key")
    env = sub.add_parser("env", help="print shell lines that give this shell the TLS profile")
    env.add_argument("bundle", type=Path)
    env.add_argument("--role", choices=tls.ROLES, default="node")
    run = sub.add_parser(
        "run",
        help="run COMMAND with the TLS profile",
        usage="bridge-tls run BUNDLE [--hub] -- COMMAND [ARG ...]",
    )
    run.add_argument("bundle", type=Path)
    run.add_argument("--hub", action="store_true", help="start the hub beside COMMAND")
    hub = sub.add_parser("hub", help="run the discovery hub (until Ctrl-C)")
    hub.add_argument("bundle", type=Path)
    return p


def hub_command() -> list[str]:
    """The command line of the hub process (its environment comes from tls.environment)."""
    return [sys.executable, "-m", "bridge_bringup.tls_hub"]


def check_interface(link: tls.Link) -> None:
    """Raise TlsError if the bundle's interface is not an address of this host (a bundle of
    another host, say): Fast DDS would only log an error and take part in nothing."""
    if link.interface is None:
        return
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((link.interface, 0))
        except OSError as exc:
            raise tls.TlsError(
                f"{link.interface} (the bundle's --interface) is not an address of this host "
                f"({exc.strerror}); is it the bundle of another host?"
            ) from None


def check_hub_port(link: tls.Link) -> None:
    """Raise TlsError if the hub's port is taken on this host (by another hub, say)."""
    address = link.interface or "0.0.0.0"
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        # as Fast DDS's acceptor does: a port with only closed connections (TIME_WAIT) is free
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((address, link.hub_port))
        except OSError as exc:
            raise tls.TlsError(
                f"the hub cannot listen on {address}:{link.hub_port} ({exc.strerror}); "
                "is another hub running?"
            ) from None


def start_hub(bundle: Path, link: tls.Link) -> subprocess.Popen[str]:
    """Start the hub with `bundle` and wait until it is listening; raise TlsError if it is not."""
    check_hub_port(link)
    env = tls.environment(bundle, "hub")
    proc = subprocess.Popen(hub_command(), env=env, stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    deadline = time.monotonic() + HUB_START_TIMEOUT_S
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        if line.startswith(HUB_READY):
            return proc
    proc.kill()
    proc.wait()
    raise tls.TlsError(
        f"the hub did not start within {HUB_START_TIMEOUT_S:g} s (exit code {proc.returncode})"
    )


def stop(proc: subprocess.Popen[str], timeout_s: float = 10.0) -> None:
    """SIGINT, then SIGKILL after `timeout_s`."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _run(bundle: Path, link: tls.Link, with_hub: bool, cmd: list[str]) -> int:
    if not cmd:
        raise tls.TlsError("run needs a command after --")
    env = tls.environment(bundle, "node")
    if not with_hub:
        try:
            os.execvpe(cmd[0], cmd, env)
        except OSError as exc:
            raise tls.TlsError(f"cannot run {cmd[0]}: {exc.strerror}") from None
    hub = start_hub(bundle, link)
    try:
        return subprocess.run(cmd, env=env, check=False).returncode
    except OSError as exc:
        raise tls.TlsError(f"cannot run {cmd[0]}: {exc.strerror}") from None
    except KeyboardInterrupt:
        return 130
    finally:
        stop(hub)


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code (0, 2 for user mistakes, else the command's)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    cmd: list[str] = []
    if "--" in argv:  # what follows is the command `run` starts, not bridge-tls's arguments
        cut = argv.index("--")
        argv, cmd = argv[:cut], argv[cut + 1 :]
    args = _parser().parse_args(argv)
    if cmd and args.command != "run":
        sys.stderr.write("bridge-tls: error: only run takes a command after --\n")
        return 2
    prog = "bridge-tls"
    try:
        if args.command == "ca":
            crt = tls.make_ca(args.dir, args.name, args.days)
            print(f"authority: {crt} (keep {crt.with_suffix('.key')} off the hosts)")
        elif args.command == "host":
            interface = args.interface
            if interface is None and args.hub_address == "127.0.0.1":
                interface = "127.0.0.1"
            link = tls.make_link(args.hub_address, args.hub_port, interface)
            bundle = tls.make_host(args.dir, args.host, link, args.days, force=args.force)
            print(f"bundle: {bundle} (copy it to {args.host}; its host.key is secret)")
        elif args.command == "env":
            check_interface(tls.write_profiles(args.bundle))
            print("\n".join(tls.shell_lines(args.bundle, args.role)))
        elif args.command == "run":
            link = tls.write_profiles(args.bundle)
            check_interface(link)
            return _run(args.bundle, link, args.hub, cmd)
        elif args.command == "hub":
            link = tls.write_profiles(args.bundle)
            check_interface(link)
            check_hub_port(link)
            env = tls.environment(args.bundle, "hub")
            os.execvpe(sys.executable, hub_command(), env)
    except tls.TlsError as exc:
        sys.stderr.write(f"{prog}: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Hosts on one machine: Linux network namespaces joined by veth links on a Linux bridge.

`Network` builds, for a test, one network namespace per host ("deck", "anchorages",
"control_room" by default), each with its loopback up and one veth link whose other end is on a
bridge in the root namespace, addresses on a private /24 (10.213.D.0/24 with D the session's
ROS_DOMAIN_ID, hosts .1, .2, ...; the bridge has none, so the root namespace is not on the
network). No route is added: Fast DDS sends its multicast discovery out of each interface by
itself (measured: it discovers across the links without a multicast or default route).
Processes run in a host with `popen` / `run` (``ip netns exec NAME ...``); `link_bytes` reads
the byte counters of a host's link on the bridge side.

Names are unique per test session (the domain id and the process id are in them) and short
enough for Linux interface names (at most 15 characters):

  namespaces   bridge-<host>-<D>p<PID>
  bridge       bb<D>p<PID>
  links        vh<i><D>p<PID> on the bridge side; eth0 inside host i's namespace

`down()` removes everything (it kills what still runs in the namespaces, which only this
session started in them) and is idempotent; `with Network() as net:` calls it at the end, also
on a failure or KeyboardInterrupt, and it is registered with atexit and turns SIGTERM into
SystemExit while the network is up. `up()` first removes what a session that is no longer
alive left behind (its process id is in the names).

Where the kernel refuses (no CAP_NET_ADMIN: an unprivileged user, a container without it) or
the tools are missing, `up()` raises NetnsRefusedError with one line saying so; `hosts_or_skip`
turns that into a pytest skip with that reason.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import re
import signal
import subprocess
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

from bridge_bringup.runner import die_with_parent

#: The hosts of the cross-host graph: the plant; the tendons and supervisor; monitor, recorder.
HOSTS = ("deck", "anchorages", "control_room")
#: The namespaces' name prefix, and the interface name prefixes (bridge, bridge-side link end,
#: namespace-side end before it is moved and renamed).
NETNS_PREFIX, BRIDGE_PREFIX, LINK_PREFIX, PEER_PREFIX = "bridge-", "bb", "vh", "vp"
#: Linux's limit on an interface name, characters (IFNAMSIZ - 1).
IFNAME_MAX = 15
#: The interface of the link inside every host's namespace.
HOST_IFACE = "eth0"
#: The first two octets of the hosts' private subnet (the third is the domain id).
SUBNET_PREFIX = "10.213"
#: Neighbour (ARP) timing that gives up on an unreachable host within seconds (Linux's
#: defaults take 8 to 50 s): an entry stays REACHABLE 0.5-1.5 x base_reachable_time_ms after its
#: last confirmation, then waits delay_first_probe_time (s) and probes ucast_solicit times every
#: retrans_time_ms before it fails; while it is unresolved again (INCOMPLETE: mcast_solicit
#: broadcast probes) the kernel queues what is sent to it (up to unres_qlen_bytes, charged to the
#: sending socket). With these, a host's entry for one that went away fails 3 to 4 s after the
#: last confirmation.
FAST_NEIGHBOUR_FAILURE = {
    "base_reachable_time_ms": 1000,
    "delay_first_probe_time": 1,
    "retrans_time_ms": 500,
}
#: What `ip` says when the kernel refuses for want of privileges or support.
_REFUSALS = ("Operation not permitted", "Permission denied", "Unknown device type")
_TAG = re.compile(r"(\d+)p(\d+)$")


class NetnsRefusedError(RuntimeError):
    """The kernel (or this machine) does not let us make network namespaces: one line why."""


@dataclass(frozen=True)
class Host:
    """One host of the network: its name, namespace, IPv4 address and bridge-side link."""

    name: str
    netns: str
    address: str
    link: str


@dataclass(frozen=True)
class LinkBytes:
    """Bytes a host's link carried, from its bridge-side counters: `sent` by the host (the
    bridge end's rx_bytes) and `received` by it (tx_bytes). Ethernet frames, headers included."""

    sent: int
    received: int

    def __sub__(self, other: LinkBytes) -> LinkBytes:
        return LinkBytes(self.sent - other.sent, self.received - other.received)


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    """Run `ip ARGS`: NetnsRefusedError where the kernel refuses, RuntimeError on another
    failure."""
    try:
        out = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=30)
    except FileNotFoundError:
        raise NetnsRefusedError(
            "network namespaces unavailable here: no `ip` command (iproute2)"
        ) from None
    if check and out.returncode != 0:
        err = " ".join(out.stderr.split()) or f"exit code {out.returncode}"
        if any(r in err for r in _REFUSALS):
            raise NetnsRefusedError(
                f"network namespaces refused here (ip {' '.join(args[:3])}: {err}); they "
                "need root's CAP_SYS_ADMIN and CAP_NET_ADMIN"
            )
        raise RuntimeError(f"ip {' '.join(args)}: {err}")
    return out


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class Network:
    """The namespaces, links and bridge of one test session (see the module docstring)."""

    def __init__(
        self,
        hosts: Sequence[str] = HOSTS,
        domain: int | None = None,
        pid: int | None = None,
    ) -> None:
        domain = int(os.environ.get("ROS_DOMAIN_ID", "0")) if domain is None else domain
        if not 0 <= domain <= 255:
            raise ValueError(f"the domain id must be in 0..255 (a subnet octet), got {domain}")
        if len(hosts) > 9:
            raise ValueError("at most 9 hosts (one digit in the link names)")
        tag = f"{domain}p{os.getpid() if pid is None else pid}"
        self.bridge = BRIDGE_PREFIX + tag
        self.subnet = f"{SUBNET_PREFIX}.{domain}.0/24"
        self.hosts = {
            h: Host(h, f"{NETNS_PREFIX}{h}-{tag}", f"{SUBNET_PREFIX}.{domain}.{i + 1}",
                    f"{LINK_PREFIX}{i}{tag}")
            for i, h in enumerate(hosts)
        }  # fmt: skip
        self._peers = {h: f"{PEER_PREFIX}{i}{tag}" for i, h in enumerate(hosts)}
        for name in (self.bridge, *self._peers.values()):
            assert len(name) <= IFNAME_MAX, name
        self._up = False
        self._old_sigterm: Any = None

    # -- life cycle ---------------------------------------------------------------------------
    def up(self) -> Network:
        """Make the bridge, the namespaces and their links; on any failure undo what was made."""
        _ip("-V")  # the tool is there (NetnsRefusedError otherwise)
        sweep_stale()
        self._up = True
        atexit.register(self.down)
        self._catch_sigterm()
        try:
            for h in self.hosts.values():
                _ip("netns", "add", h.netns)
            # no IGMP snooping: multicast discovery reaches every port without a querier
            _ip("link", "add", "name", self.bridge, "type", "bridge", "mcast_snooping", "0")
            _ip("link", "set", self.bridge, "up")
            for h in self.hosts.values():
                self._link(h)
        except BaseException:
            self.down()
            raise
        return self

    def _link(self, h: Host) -> None:
        """The veth link of `h`: one end on the bridge, the other its namespace's eth0."""
        peer = self._peers[h.name]
        _ip("link", "add", h.link, "type", "veth", "peer", "name", peer)
        _ip("link", "set", h.link, "master", self.bridge)
        _ip("link", "set", h.link, "up")
        _ip("link", "set", peer, "netns", h.netns)
        ns = ("-n", h.netns)
        _ip(*ns, "link", "set", peer, "name", HOST_IFACE)
        _ip(*ns, "addr", "add", f"{h.address}/24", "dev", HOST_IFACE)
        _ip(*ns, "link", "set", "lo", "up")
        _ip(*ns, "link", "set", HOST_IFACE, "up")

    def down(self) -> None:
        """Kill what runs in the namespaces, delete them, their links and the bridge.
        Idempotent; never raises for what is already gone."""
        if not self._up:
            return
        self._up = False
        for h in self.hosts.values():
            remove_netns(h.netns)
            _ip("link", "del", h.link, check=False)  # gone with its peer, normally
        _ip("link", "del", self.bridge, check=False)
        with contextlib.suppress(Exception):
            atexit.unregister(self.down)
        if self._old_sigterm is not None:
            with contextlib.suppress(ValueError):
                signal.signal(signal.SIGTERM, self._old_sigterm)
            self._old_sigterm = None

    def _catch_sigterm(self) -> None:
        """While the network is up, SIGTERM raises SystemExit (so `finally` and atexit run)."""

        def _exit(signum: int, frame: FrameType | None) -> None:
            raise SystemExit(128 + signum)

        with contextlib.suppress(ValueError):  # not the main thread: leave it as it is
            if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
                self._old_sigterm = signal.signal(signal.SIGTERM, _exit)

    def __enter__(self) -> Network:
        return self.up()

    def __exit__(self, *exc: object) -> None:
        self.down()

    # -- use --------------------------------------------------------------------------------
    def netns_names(self) -> set[str]:
        """This network's namespaces that exist now."""
        return set(list_netns()) & {h.netns for h in self.hosts.values()}

    def links_present(self) -> set[str]:
        """This network's bridge and bridge-side links that exist now (root namespace)."""
        names = {self.bridge, *(h.link for h in self.hosts.values())}
        return {n for n in names if Path("/sys/class/net", n).exists()}

    def argv(self, host: str, argv: Sequence[str]) -> list[str]:
        """`argv` run inside `host`'s namespace."""
        return ["ip", "netns", "exec", self.hosts[host].netns, *argv]

    def popen(
        self, host: str, argv: Sequence[str], env: Mapping[str, str], **kwargs: Any
    ) -> subprocess.Popen[str]:
        """Start `argv` in `host` with exactly `env` (text mode; other Popen arguments pass).
        It gets SIGTERM if this process dies (even by SIGKILL), as bridge-run's nodes do."""
        kwargs.setdefault("preexec_fn", die_with_parent)
        return subprocess.Popen(self.argv(host, argv), env=dict(env), text=True, **kwargs)

    def run(
        self, host: str, argv: Sequence[str], env: Mapping[str, str], **kwargs: Any
    ) -> subprocess.CompletedProcess[str]:
        """Run `argv` in `host` to its end with exactly `env`, output captured (text)."""
        kwargs.setdefault("capture_output", True)
        return subprocess.run(self.argv(host, argv), env=dict(env), text=True, **kwargs)

    def pids(self, host: str) -> list[int]:
        """The processes running in `host`'s namespace now."""
        return netns_pids(self.hosts[host].netns)

    def block_multicast(self) -> None:
        """Make the bridge drop multicast, as a switch that does not forward it: no flooding of
        multicast frames to any link (the kernel sends multicast out of an interface it is
        asked to whatever the routes say, so a route cannot stop it)."""
        for h in self.hosts.values():
            subprocess.run(["bridge", "link", "set", "dev", h.link, "mcast_flood", "off"],
                           capture_output=True, text=True, timeout=30, check=True)  # fmt: skip

    def set_neighbour_timing(self, timing: Mapping[str, int] = FAST_NEIGHBOUR_FAILURE) -> None:
        """Set the IPv4 neighbour (ARP) parameters of every host's link (net.ipv4.neigh.eth0.*,
        e.g. FAST_NEIGHBOUR_FAILURE, so that a lost host's address fails within a short
        partition as it would on a real network after a longer one)."""
        for host in self.hosts:
            for name, value in timing.items():
                key = f"net.ipv4.neigh.{HOST_IFACE}.{name}"
                subprocess.run(self.argv(host, ["sysctl", "-q", "-w", f"{key}={value}"]),
                               capture_output=True, text=True, timeout=30, check=True)  # fmt: skip

    def neighbours(self, host: str) -> dict[str, str]:
        """`host`'s neighbour table: {IPv4 address: state (REACHABLE, STALE, INCOMPLETE, ...)}."""
        out = subprocess.run(self.argv(host, ["ip", "-4", "neigh", "show"]), capture_output=True,
                             text=True, timeout=30, check=True)  # fmt: skip
        return {f[0]: f[-1] for f in (ln.split() for ln in out.stdout.splitlines()) if f}

    def udp_counters(self, host: str) -> dict[str, int]:
        """The UDP counters of `host`'s namespace (/proc/net/snmp's Udp line: InDatagrams,
        RcvbufErrors, ...): datagrams a full socket buffer dropped show there."""
        out = subprocess.run(self.argv(host, ["cat", "/proc/net/snmp"]), capture_output=True,
                             text=True, timeout=30, check=True)  # fmt: skip
        names, values = (ln.split()[1:] for ln in out.stdout.splitlines() if ln.startswith("Udp:"))
        return dict(zip(names, map(int, values), strict=True))

    def link_bytes(self, host: str) -> LinkBytes:
        """What `host`'s link has carried so far (bridge-side counters, bytes)."""
        stats = Path("/sys/class/net", self.hosts[host].link, "statistics")
        rx, tx = (int((stats / f).read_text()) for f in ("rx_bytes", "tx_bytes"))
        return LinkBytes(sent=rx, received=tx)


def list_netns() -> list[str]:
    """The names of the network namespaces `ip netns` knows."""
    out = _ip("netns", "list", check=False)
    return [line.split()[0] for line in out.stdout.splitlines() if line.strip()]


def netns_pids(netns: str) -> list[int]:
    """The processes running in the namespace `netns` now (none if it does not exist)."""
    out = _ip("netns", "pids", netns, check=False)
    return [int(p) for p in out.stdout.split()] if out.returncode == 0 else []


def remove_netns(netns: str) -> None:
    """Kill what runs in the namespace `netns` (only Network's own sessions start processes
    there), then delete it; nothing happens if it does not exist."""
    for pid in netns_pids(netns):
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    _ip("netns", "del", netns, check=False)


def sweep_stale() -> list[str]:
    """Remove the namespaces (and kill what still runs in them) and the bridges of Network
    sessions whose process has ended (the pid in their names is not alive); returns what was
    removed."""
    removed = []
    for ns in list_netns():
        m = _TAG.search(ns)
        if ns.startswith(NETNS_PREFIX) and m and not _alive(int(m.group(2))):
            remove_netns(ns)
            removed.append(ns)
    for iface in os.listdir("/sys/class/net"):
        m = _TAG.search(iface)
        if iface.startswith((BRIDGE_PREFIX, LINK_PREFIX)) and m and not _alive(int(m.group(2))):
            _ip("link", "del", iface, check=False)
            removed.append(iface)
    return removed


@contextlib.contextmanager
def hosts_or_skip(hosts: Sequence[str] = HOSTS) -> Iterator[Network]:
    """A Network that is up for the block and removed after it; pytest skips (with the one-line
    reason) where namespaces are refused."""
    import pytest

    net = Network(hosts)
    try:
        net.up()
    except NetnsRefusedError as exc:
        pytest.skip(str(exc))
    try:
        yield net
    finally:
        net.down()

"""Fast DDS XML profiles and the environment that makes a ROS process use one.

Shared by the two link kinds of the graph: the TLS graph (`tls.py`: TCP with mutual TLS) and
the plain UDP graph across hosts (here: `udp_profile`, shipped as `config/fastdds_udp.xml`; the
deployment guide, DEPLOYMENT.md, says how to use it).

A profile is the *default* participant profile of its file, so rmw_fastrtps_cpp (which starts
from Fast DDS's default participant QoS, Jazzy's rmw_fastrtps_shared_cpp/src/participant.cpp)
applies it to every participant of a process that has FASTRTPS_DEFAULT_PROFILES_FILE pointing
at it. It names one transport and turns the built-in ones (UDPv4 and shared memory) off.

The rmw then changes the profile according to ROS_AUTOMATIC_DISCOVERY_RANGE (read in the
rmw's source, Jazzy 8.4): with LOCALHOST (what the tests' conftest sets) it replaces the
transports by shared memory and a UDP transport and clears the multicast discovery locators;
with OFF it clears them and allows one participant; with SUBNET and SYSTEM_DEFAULT it leaves
the profile alone. ROS_STATIC_PEERS is added to the initial peers with LOCALHOST and SUBNET only
(with SUBNET, the multicast address 239.255.0.1 too, so that multicast discovery goes on); a peer
without a port is tried on the ports of participant ids 0 .. maxInitialPeersRange - 1 of the
domain (Fast DDS's default range is 4: the fifth ROS process of a host would not be found).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

#: Environment variables that would change a profile's transports or discovery behind it:
#: removed from the environment of a process that uses a profile of ours.
OVERRIDING_ENV = (
    "ROS_DISCOVERY_SERVER",
    "ROS_LOCALHOST_ONLY",
    "FASTDDS_BUILTIN_TRANSPORTS",
    "SKIP_DEFAULT_XML_FILE",
)
#: The discovery range that leaves a UDP profile as it is and discovers by multicast on the
#: subnet (and ROS_STATIC_PEERS, if set).
UDP_DISCOVERY_RANGE = "SUBNET"
#: The UDP profile's transport id, and the participant ids a static peer is tried on (as the
#: rmw's own LOCALHOST transport: up to 32 ROS processes per peer host).
UDP_TRANSPORT_ID = "bridge_udp"
UDP_PEERS_RANGE = 32
#: The UDP transport's socket buffers, bytes (Linux doubles what it is given, up to twice
#: net.core.wmem_max / rmem_max). The send buffer must hold more than the kernel queues for one
#: unreachable host: while a host's address is unresolved (its link down for more than a few
#: seconds: ARP INCOMPLETE) the kernel keeps what is sent to it, up to
#: net.ipv4.neigh.*.unres_qlen_bytes (212992 by default, the default socket send buffer
#: too), charged to the sending socket. With the default buffer that queue filled it and every
#: send of the process blocked until the address failed or came back: the realtime plant
#: stalled up to 1.4 s while the control room was cut off (tests/test_partition.py). The receive
#: buffer takes the burst a reliable writer repairs at once after a partition (measured: the
#: control room dropped 350 to 1,700 datagrams with the default 212992).
UDP_SEND_BUFFER_BYTES = 1 << 20
UDP_RECEIVE_BUFFER_BYTES = 4 << 20
#: The UDP profile shipped with the package (udp_profile() with no interface).
SHIPPED_UDP_PROFILE = Path(__file__).resolve().parent / "config" / "fastdds_udp.xml"


def interface_whitelist(interface: str | None) -> str:
    """The <interfaceWhiteList> of one IPv4 address, or nothing (None: every interface)."""
    if not interface:
        return ""
    return f"<interfaceWhiteList><address>{interface}</address></interfaceWhiteList>"


def profile_document(
    comment: str, transport_id: str, transport: str, profile_name: str, rtps: str = ""
) -> str:
    """A profiles file: one transport descriptor (`transport`: its elements after <transport_id>)
    and the default participant profile `profile_name`, which uses that transport only (the
    built-in ones off), with `rtps` (XML) added to its <rtps>."""
    extra = f"\n        {rtps.strip()}" if rtps.strip() else ""
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<!-- {comment} -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>{transport_id}</transport_id>
        {transport.strip()}
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="{profile_name}" is_default_profile="true">
      <rtps>
        <userTransports><transport_id>{transport_id}</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>{extra}
      </rtps>
    </participant>
  </profiles>
</dds>
"""


def profile_environment(
    profile: Path,
    discovery_range: str,
    remove: Sequence[str],
    base: Mapping[str, str] | None = None,
) -> dict[str, str]:
    """`base` (default os.environ) without `remove`, with the profile file (absolute path),
    the discovery range and rmw_fastrtps_cpp."""
    env = dict(os.environ if base is None else base)
    for name in remove:
        env.pop(name, None)
    env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile.resolve())
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = discovery_range
    env["RMW_IMPLEMENTATION"] = "rmw_fastrtps_cpp"
    return env


def udp_profile(interface: str | None = None) -> str:
    """The UDP profile of a graph across hosts: UDPv4 only (no shared memory, which would
    carry samples between processes of one machine past its network, namespaces and
    containers included), on every interface or on the IPv4 address `interface` alone;
    discovery by Fast DDS's default, multicast on the subnet (239.255.0.1), plus the peers of
    ROS_STATIC_PEERS (each tried on UDP_PEERS_RANGE participant ports). Sends never block
    (non_blocking_send: a datagram the socket cannot take is dropped, and a reliable writer
    sends it again), and the socket buffers are UDP_SEND_BUFFER_BYTES and
    UDP_RECEIVE_BUFFER_BYTES: a host that went away cannot stall the others' publishers."""
    where = f"on {interface} only" if interface else "on every interface"
    transport = "\n        ".join(
        line
        for line in (
            "<type>UDPv4</type>",
            f"<maxInitialPeersRange>{UDP_PEERS_RANGE}</maxInitialPeersRange>",
            f"<sendBufferSize>{UDP_SEND_BUFFER_BYTES}</sendBufferSize>",
            f"<receiveBufferSize>{UDP_RECEIVE_BUFFER_BYTES}</receiveBufferSize>",
            "<non_blocking_send>true</non_blocking_send>",
            interface_whitelist(interface),
        )
        if line
    )
    return profile_document(
        f"The bridge graph across hosts (bridge_bringup/DEPLOYMENT.md): UDPv4 only, {where};\n"
        "     no shared memory; sends never block, and the socket buffers hold what the kernel\n"
        "     queues for a host that went away. Discovery: multicast on the subnet, and\n"
        "     ROS_STATIC_PEERS. Use it with ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (other ranges\n"
        "     change or replace it).",
        UDP_TRANSPORT_ID,
        transport,
        "bridge_udp",
    )


def udp_environment(
    profile: Path = SHIPPED_UDP_PROFILE,
    base: Mapping[str, str] | None = None,
    static_peers: Sequence[str] = (),
) -> dict[str, str]:
    """The environment of a ROS process of the graph across hosts: `base` (default os.environ)
    with the UDP `profile`, discovery range SUBNET, rmw_fastrtps_cpp, without OVERRIDING_ENV;
    ROS_STATIC_PEERS set to `static_peers` (addresses or host names) if any are given, else
    kept from `base`."""
    env = profile_environment(profile, UDP_DISCOVERY_RANGE, OVERRIDING_ENV, base)
    if static_peers:
        env["ROS_STATIC_PEERS"] = ";".join(static_peers)
    return env

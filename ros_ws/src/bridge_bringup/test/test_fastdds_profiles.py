"""The shipped UDP profile of the graph across hosts (bridge_bringup/config/fastdds_udp.xml) and
the environment that goes with it: UDPv4 only, no shared memory, multicast discovery on the
subnet plus ROS_STATIC_PEERS. (That Fast DDS applies it is tests/test_across_hosts.py's part: no
shared-memory file there, and the samples on the links.)"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from bridge_bringup import fastdds

NS = {"d": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def test_the_shipped_profile_is_the_generated_one() -> None:
    assert fastdds.SHIPPED_UDP_PROFILE.read_text() == fastdds.udp_profile()


def test_the_profile_is_udpv4_only_and_the_default_participant_profile() -> None:
    for interface in (None, "10.0.0.6"):
        root = ET.fromstring(fastdds.udp_profile(interface))
        transports = root.findall(".//d:transport_descriptor", NS)
        assert [t.findtext("d:type", namespaces=NS) for t in transports] == ["UDPv4"]
        t = transports[0]
        assert t.findtext("d:maxInitialPeersRange", namespaces=NS) == "32"
        allowed = [a.text for a in t.findall("d:interfaceWhiteList/d:address", NS)]
        assert allowed == ([] if interface is None else [interface])
        (participant,) = root.findall(".//d:participant", NS)
        assert participant.get("is_default_profile") == "true"
        assert participant.findtext(".//d:useBuiltinTransports", namespaces=NS) == "false"
        used = participant.findall(".//d:userTransports/d:transport_id", NS)
        assert [u.text for u in used] == [t.findtext("d:transport_id", namespaces=NS)]
        assert root.find(".//d:discovery_config", NS) is None  # Fast DDS's: multicast
        # a host that went away must not block the others' sends: non-blocking, and a send
        # buffer above what the kernel queues for one unresolved address (unres_qlen_bytes,
        # 212992 by default, the default socket buffer as well)
        assert t.findtext("d:non_blocking_send", namespaces=NS) == "true"
        assert int(t.findtext("d:sendBufferSize", namespaces=NS) or 0) >= 4 * 212992
        assert int(t.findtext("d:receiveBufferSize", namespaces=NS) or 0) >= 4 * 212992


def test_the_environment_uses_the_profile_with_the_subnet_range() -> None:
    base = {
        "ROS_DOMAIN_ID": "7",
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "ROS_LOCALHOST_ONLY": "1",
        "ROS_DISCOVERY_SERVER": "10.0.0.9:11811",
        "FASTDDS_BUILTIN_TRANSPORTS": "SHM",
        "ROS_STATIC_PEERS": "10.0.0.5",
    }
    env = fastdds.udp_environment(base=base)
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(fastdds.SHIPPED_UDP_PROFILE)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    assert env["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp"
    assert env["ROS_DOMAIN_ID"] == "7" and env["ROS_STATIC_PEERS"] == "10.0.0.5"
    assert not set(fastdds.OVERRIDING_ENV) & set(env)
    peers = fastdds.udp_environment(base=base, static_peers=["10.0.0.5", "anchorages.local"])
    assert peers["ROS_STATIC_PEERS"] == "10.0.0.5;anchorages.local"

<?xml version="1.0" encoding="UTF-8"?>
<!-- The bridge graph across hosts (bridge_bringup/DEPLOYMENT.md): UDPv4 only, on every interface;
     no shared memory. Discovery: multicast on the subnet, and ROS_STATIC_PEERS. Use it
     with ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (other ranges change or replace it). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>bridge_udp</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="bridge_udp" is_default_profile="true">
      <rtps>
        <userTransports><transport_id>bridge_udp</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>

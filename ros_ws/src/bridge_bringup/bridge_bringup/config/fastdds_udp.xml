<?xml version="1.0" encoding="UTF-8"?>
<!-- The bridge graph across hosts (bridge_bringup/DEPLOYMENT.md): UDPv4 only, on every interface;
     no shared memory; sends never block, and the socket buffers hold what the kernel
     queues for a host that went away. Discovery: multicast on the subnet, and
     ROS_STATIC_PEERS. Use it with ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (other ranges
     change or replace it). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>bridge_udp</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>32</maxInitialPeersRange>
        <sendBufferSize>1048576</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
        <non_blocking_send>true</non_blocking_send>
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

<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile that keeps all DDS traffic on the loopback interface. Used by `make test`,
  `.ci/run` and `make demo` through FASTRTPS_DEFAULT_PROFILES_FILE. Discovery is unicast only to
  127.0.0.1 (no multicast), so nothing leaves the machine.

  To use normal DDS discovery on your network instead, unset FASTRTPS_DEFAULT_PROFILES_FILE
  (and ROS_AUTOMATIC_DISCOVERY_RANGE) before starting the nodes.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>argo_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <!-- 4 MB socket buffers (the kernel default net.core.rmem_max here): one AV1/AV2 sweep as PointCloud2 is 1.5 - 2.5 MB. -->
        <sendBufferSize>4194304</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
        <!-- Probe participant ids 0..31 on 127.0.0.1 (default 4): the demo runs 6+ participants. -->
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="argo_loopback_participant" is_default_profile="true">
      <rtps>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports>
          <transport_id>argo_udp_loopback</transport_id>
        </userTransports>
        <sendSocketBufferSize>4194304</sendSocketBufferSize>
        <listenSocketBufferSize>4194304</listenSocketBufferSize>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
        <defaultUnicastLocatorList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </defaultUnicastLocatorList>
      </rtps>
    </participant>
  </profiles>
</dds>

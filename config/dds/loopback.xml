<?xml version="1.0" encoding="UTF-8" ?>
<!-- strainbeam_ros default DDS transport (Fast DDS 2.14, rmw_fastrtps of Jazzy): every socket on the
     loopback interface, data between processes of one host through shared memory.  Applied by
     strainbeam_ros/ros/dds.py with ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT: with LOCALHOST, rmw_fastrtps
     appends a UDPv4 transport of its own without an interface whitelist (bound to 0.0.0.0 and the
     LAN address), so the range is left to this profile.  `strainbeam launch ... --network` does not
     apply it.  Discovery: no multicast; unicast announcements to the well-known ports of the first
     32 participants of the domain on 127.0.0.1 (what LOCALHOST does, on loopback only). -->
<dds>
  <profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>strainbeam_loopback_udp</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>strainbeam_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="strainbeam_loopback" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>strainbeam_shm</transport_id>
          <transport_id>strainbeam_loopback_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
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
      </rtps>
    </participant>
  </profiles>
</dds>

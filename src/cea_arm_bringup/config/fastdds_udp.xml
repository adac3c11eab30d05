<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS (Jazzy: 2.14) for a stack split over two hosts (doc/two_hosts.md):
  UDPv4 only (no shared memory, whatever the hosts share) with 4 MiB socket buffers.

    export FASTRTPS_DEFAULT_PROFILES_FILE=$(ros2 pkg prefix cea_arm_bringup)/share/cea_arm_bringup/config/fastdds_udp.xml

  The buffers: a 1 kHz stack sends 4 streams of ~0.3 kB to every remote reader; with the
  default socket buffer (net.core.rmem_default, often 208 KiB) a reader whose process is
  descheduled for a few hundred ms loses datagrams, and a reliable writer keeps only its
  last 10 samples to repair them. The kernel caps the size at net.core.rmem_max /
  wmem_max: raise those on real hosts.

  The announcement period of the stack's own profile (cea_arm_ros/config/fastdds_profile.xml,
  which this file replaces on such hosts): participants re-announced every 0.25 s instead of
  Fast DDS's 3 s.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>cea_arm_udpv4</transport_id>
        <type>UDPv4</type>
        <sendBufferSize>4194304</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="cea_arm_udp_only" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>cea_arm_udpv4</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>250000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>

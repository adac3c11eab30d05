<?xml version="1.0" encoding="UTF-8"?>
<!-- The Fast DDS profile of the cea-arm processes: cea_arm_ros.node_main.init and
     cea_arm_ros.processes.ros_environment set FASTRTPS_DEFAULT_PROFILES_FILE to this file
     unless the user has named a profile file of their own. Two periods shorter than Fast
     DDS's defaults (3 s each), everything else Fast DDS's and ROS's:
     - a participant re-announces itself every 0.25 s, so one whose first announcements were
       missed is found within a fraction of a second, not at the next 3 s announcement (the
       lease stays Fast DDS's 20 s);
     - a reliable writer with unacknowledged samples sends a heartbeat every 0.1 s, so its
       readers acknowledge (and ask for what they missed) within 0.1 s: a writer that waits
       for every acknowledgement (a plan, the last messages before a node exits) waits that
       long, not up to 3 s. -->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <participant profile_name="cea_arm_participant" is_default_profile="true">
      <rtps>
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
    <data_writer profile_name="cea_arm_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>

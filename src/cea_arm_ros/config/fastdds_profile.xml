<?xml version="1.0" encoding="UTF-8"?>
<!-- The Fast DDS profile of the cea-arm processes: cea_arm_ros.node_main.init and
     cea_arm_ros.processes.ros_environment set FASTRTPS_DEFAULT_PROFILES_FILE to this file
     unless the user has named a profile file of their own. One period shorter than Fast
     DDS's default, everything else Fast DDS's and ROS's: a participant re-announces itself
     every 0.25 s instead of every 3 s, so one whose first announcements were missed is found
     within a fraction of a second, not at the next announcement (the lease stays Fast DDS's
     20 s). -->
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
  </profiles>
</dds>

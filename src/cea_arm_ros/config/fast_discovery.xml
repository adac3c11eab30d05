<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS default participant profile of the cea-arm processes (cea_arm_ros.processes
     sets FASTRTPS_DEFAULT_PROFILES_FILE to this file unless the user has set a profile file).
     Each participant re-announces itself every 0.25 s instead of Fast DDS's 3 s, so a
     participant whose first announcements were missed is found within a fraction of a second,
     not at the next 3 s announcement. The lease stays Fast DDS's default (20 s). -->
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

<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cea_arm_ros</name>
  <version>0.1.0</version>
  <description>What every cea-arm node shares: node main and clean exit, polled subscriptions, message and time helpers, QoS profiles, parameter specs, /diagnostics.</description>
  <maintainer email="cea-arm-dev@example.com">cea-arm developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>cea_arm_model</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <!-- cea_arm_ros.testing is the pytest plugin of the workspace's tests -->
  <exec_depend>python3-pytest</exec_depend>

  <test_depend>std_msgs</test_depend>
  <test_depend>control_msgs</test_depend>
  <test_depend>unique_identifier_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cea_arm_planner</name>
  <version>0.1.0</version>
  <description>Trajectory planner node for the CEA-LIST 6R arm: quintic joint moves and Cartesian straight lines with joint-limit avoidance.</description>
  <maintainer email="cea-arm-dev@example.com">cea-arm developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>cea_arm_model</exec_depend>
  <exec_depend>cea_arm_ros</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>control_msgs</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>cea_arm_report</test_depend>
  <!-- the tests start the controller; the planner's code imports no node package -->
  <test_depend>cea_arm_control</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>cea_arm_sim</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

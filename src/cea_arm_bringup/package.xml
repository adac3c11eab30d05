<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cea_arm_bringup</name>
  <version>0.1.0</version>
  <description>The CEA-LIST 6R arm's demo, the stack's parameter file and launch files.</description>
  <maintainer email="cea-arm-dev@example.com">cea-arm developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>cea_arm_model</exec_depend>
  <exec_depend>cea_arm_report</exec_depend>
  <exec_depend>cea_arm_ros</exec_depend>
  <exec_depend>cea_arm_bag</exec_depend>
  <exec_depend>cea_arm_sim</exec_depend>
  <exec_depend>cea_arm_control</exec_depend>
  <exec_depend>cea_arm_planner</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- launch/stack.launch.xml: read by ros2 launch (launch_xml, launch_ros), and what it may
       start (robot_state_publisher:=true); the demo reads it with launch_xml.py instead. -->
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>launch_xml</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

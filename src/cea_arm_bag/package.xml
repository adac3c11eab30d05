<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cea_arm_bag</name>
  <version>0.1.0</version>
  <description>rosbag2-compatible MCAP recording, replay and inspection for the CEA-LIST 6R arm.</description>
  <maintainer email="cea-arm-dev@example.com">cea-arm developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>cea_arm_model</exec_depend>
  <exec_depend>cea_arm_ros</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- exec_depend without a rosdep key: mcap (PyPI mcap; see README.md) -->
  <!-- `bag rerun` becomes cea_arm_bringup's rerun (it starts the stack) when it runs: no
       exec_depend, since cea_arm_bringup depends on this package. -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>cea_arm_report</test_depend>
  <test_depend>diagnostic_msgs</test_depend>
  <test_depend>std_msgs</test_depend>
  <test_depend>trajectory_msgs</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <!-- test_depend without a rosdep key: pytest_rerunfailures (PyPI pytest-rerunfailures; see README.md) -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

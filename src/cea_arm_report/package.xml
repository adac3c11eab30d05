<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cea_arm_report</name>
  <version>0.1.0</version>
  <description>The tutorial report on the arm's model: its scenarios, every numbered result recomputed (reproduce), its figures, closed-loop tracking runs and the payload sweep past the report (beyond). No ROS import.</description>
  <maintainer email="cea-arm-dev@example.com">cea-arm developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>cea_arm_model</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>ament_index_python</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

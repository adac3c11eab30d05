<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cea_arm_model</name>
  <version>0.1.0</version>
  <description>The CEA-LIST 6R arm's model: parameters, kinematics, inverse kinematics, dynamics, trajectories, control laws, gain design and the simulator's core. Pure numpy/scipy/numba, no ROS import.</description>
  <maintainer email="cea-arm-dev@example.com">cea-arm developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <!-- The old command names `reproduce` and `beyond` (moved_commands.py) forward to
       cea_arm_report, imported only when they run: no exec_depend, since cea_arm_report
       depends on this package. -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>ament_index_python</test_depend>
  <!-- pinocchio_model.py imports Pinocchio inside build_pinocchio_model, which only the
       tests and benchmarks call (PyPI wheel: pin) -->
  <test_depend>pinocchio</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

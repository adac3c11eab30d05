<?xml version="1.0"?>
<!--
  The cea-arm stack: recorder (record:=true), controller, planner, the 3D view (markers:=true:
  arm_markers, which publishes robot_description and TF; with robot_state_publisher:=true,
  robot_state_publisher publishes them instead) and the simulator.

    ros2 launch cea_arm_bringup stack.launch.xml
    ros2 launch cea_arm_bringup stack.launch.xml mode:=realtime namespace:=/arm1
    ros2 launch cea_arm_bringup stack.launch.xml robot_state_publisher:=true   # RViz

  The defaults start nodes of this repository only, so they run on every install.
  `ros2 run cea_arm_bringup demo` starts its processes from this same file, read by
  cea_arm_bringup.launch_xml: keep to the subset it reads (doc/launch.md) - arg (with
  choice), let, group, push-ros-namespace, node with param (name/value or from) and remap,
  if/unless, $(var NAME), $(find-pkg-share PKG), $(file-content PATH), $(equals A B) and
  $(not-equals A B), nested.
  part:=robot|workstation splits the stack over two hosts (doc/two_hosts.md); the 3D view
  (arm_markers, robot_state_publisher) belongs to the workstation.
  robot_state_publisher comes first: where its package is missing, ros2 launch fails on it
  before it has started any process (a process whose start is under way when launch fails
  is left running after launch exits). The others are listed in the order the demo starts
  them; it holds the simulator back until the others have found each other.
-->
<launch>
  <arg name="namespace" default=""
       description="Namespace of every node and topic (e.g. /arm1); /clock stays global"/>
  <arg name="part" default="all"
       description="Which part of the stack this host starts: all (one host), robot (simulator and controller: the 1 kHz loop stays on the robot's host) or workstation (recorder and planner); see doc/two_hosts.md">
    <choice value="all"/>
    <choice value="robot"/>
    <choice value="workstation"/>
  </arg>
  <arg name="mode" default="lockstep"
       description="Simulator pacing: lockstep (each period waits for the controller's answer; deterministic) or realtime (paced by the wall clock)">
    <choice value="lockstep"/>
    <choice value="realtime"/>
  </arg>
  <arg name="use_sim_time" default="true"
       description="Nodes that read their node clock follow the simulator's /clock (today the recorder: its bag's log times); the controller and the planner never read it">
    <choice value="true"/>
    <choice value="false"/>
  </arg>
  <arg name="params_file" default="$(find-pkg-share cea_arm_bringup)/config/stack.yaml"
       description="The stack's parameter file, given to every node"/>
  <arg name="record" default="true" description="Start the recorder">
    <choice value="true"/>
    <choice value="false"/>
  </arg>
  <!-- '' is YAML for the empty string: the recorder then names the bag itself. -->
  <arg name="bag" default="''"
       description="Bag file the recorder creates (never overwritten); '' = bags/UTC-time.mcap in the working directory"/>
  <arg name="start_subscribers" default="0"
       description="The simulator holds time 0 until joint_states has this many subscribers (3: controller, planner and recorder, so the bag starts at time 0)"/>
  <arg name="wait_for_subscribers" default="1"
       description="With the planner's command_interface topic (the stack's is action): a plan is sent once joint_trajectory has at least this many matched readers, the controller's among them (1: the controller; every plan is on planned_trajectory for the others)"/>
  <arg name="markers" default="true" description="Start the 3D view: arm_markers (MarkerArray on arm_markers, frame base)">
    <choice value="true"/>
    <choice value="false"/>
  </arg>
  <arg name="robot_state_publisher" default="false"
       description="With markers: start robot_state_publisher on the URDF (it then publishes robot_description, /tf and /tf_static instead of arm_markers). Needs the robot_state_publisher package (a ROS 2 install has it): where it is missing, launch fails">
    <choice value="true"/>
    <choice value="false"/>
  </arg>
  <!-- One publisher of robot_description, /tf and /tf_static: robot_state_publisher when it runs, else arm_markers. -->
  <let name="markers_publish_description" value="true"/>
  <let name="markers_publish_description" value="false" if="$(var robot_state_publisher)"/>

  <group>
    <push-ros-namespace namespace="$(var namespace)"/>

    <group unless="$(equals $(var part) robot)">
      <group if="$(var markers)">
        <node pkg="robot_state_publisher" exec="robot_state_publisher" name="robot_state_publisher" output="screen"
              if="$(var robot_state_publisher)">
          <param name="robot_description" value="$(file-content $(find-pkg-share cea_arm_bringup)/urdf/cea_arm.urdf)"/>
        </node>
      </group>
    </group>

    <group unless="$(equals $(var part) robot)">
      <node pkg="cea_arm_bag" exec="recorder" name="cea_arm_recorder" output="screen" if="$(var record)">
        <param from="$(var params_file)"/>
        <param name="use_sim_time" value="$(var use_sim_time)"/>
        <param name="output" value="$(var bag)"/>
      </node>
    </group>

    <node pkg="cea_arm_control" exec="controller" name="cea_arm_controller" output="screen"
          unless="$(equals $(var part) workstation)">
      <param from="$(var params_file)"/>
      <param name="mode" value="$(var mode)"/>
    </node>

    <node pkg="cea_arm_planner" exec="planner" name="cea_arm_planner" output="screen"
          unless="$(equals $(var part) robot)">
      <param from="$(var params_file)"/>
      <param name="wait_for_subscribers" value="$(var wait_for_subscribers)"/>
    </node>

    <group unless="$(equals $(var part) robot)">
      <group if="$(var markers)">
        <node pkg="cea_arm_bringup" exec="arm_markers" name="cea_arm_markers" output="screen">
          <param from="$(var params_file)"/>
          <param name="publish_robot_description" value="$(var markers_publish_description)"/>
          <param name="publish_tf" value="$(var markers_publish_description)"/>
        </node>
      </group>
    </group>

    <node pkg="cea_arm_sim" exec="sim" name="cea_arm_sim" output="screen"
          unless="$(equals $(var part) workstation)">
      <param from="$(var params_file)"/>
      <param name="mode" value="$(var mode)"/>
      <param name="start_subscribers" value="$(var start_subscribers)"/>
    </node>
  </group>
</launch>

# Parameters of the stack: simulator, controller, planner, recorder, 3D view (arm_markers). The stack's launch file
# loads this file; one node alone takes it with `--ros-args --params-file <this file>`.
#
# Each value is written once. Every parameter not set here takes its node's declared default
# (`ros2 param describe <node> <name>`, the package READMEs); this file holds only what the
# stack sets on top of them. A test (cea_arm_bringup/test/test_stack_parameters.py) checks
# that every key below is a declared parameter of the node(s) its section targets.
#
# /** (every node): what several nodes must share.
#   kp, kd: the controller's gains [N m/rad], [N m s/rad], joint1..joint6; kp is also the
#   planner's tracking bound (its parameter of the same name must equal the controller's).
#   Both nodes default them to the model's designed gains, cea_arm_model's data/designed_gains.toml
#   (generated from cea_arm_model.control_design.design_pd_gains at the 1 ms period; a test
#   regenerates it), so the stack runs with one set of gains without repeating them here. To run
#   the stack with other gains, set kp (and kd) in this section, never in one node's section.
#   The control period is the simulator's publish_rate (the controller answers each state);
#   the tracking tolerance is the planner's tracking_tolerance: one node each, defaults kept.
#   law: the controller's control law, pd_gravity (the report's) or computed_torque; the
#   planner's tracking bound depends on it (none under computed torque), so it is set here,
#   for both. `demo --law` writes its own copy of this file with another value.
#
# cea_arm_planner: command_interface action: each plan is a goal of the controller's
#   follow_joint_trajectory action, as MoveIt drives a joint_trajectory_controller (also the
#   planner's default; written here because the stack depends on it: the demo waits for the
#   controller's answer and result of each goal). The stack's readers of the plans (the recorder,
#   arm_markers, the demo's analysis, `bag animate`) read them on planned_trajectory, the planner's
#   copy of each goal the controller accepted. `topic` (plans on joint_trajectory) works too.
#
# What a launch chooses (mode, use_sim_time, the bag, start_subscribers, wait_for_subscribers,
# record) is an argument of launch/stack.launch.xml, not a value here: the launch file's
# parameters come after this file on each node's command line and would override it.
/**:
  ros__parameters:
    law: pd_gravity

cea_arm_sim:
  ros__parameters: {}

cea_arm_controller:
  ros__parameters: {}

cea_arm_planner:
  ros__parameters:
    command_interface: action

cea_arm_recorder:
  ros__parameters: {}

cea_arm_markers:
  ros__parameters: {}

"""The QoS profile of each stream, written once; publishers and subscribers use these names.

Unless said otherwise a profile is rclpy's default for a depth: keep last, reliable,
volatile (what ``create_publisher(type, topic, 10)`` gives). Each profile's comment below
says who uses it and why it differs from the default; the measurements behind the depths
are in doc/measurements.md and src/cea_arm_bag/doc/recorder.md ("Losses").
``with_depth(profile, depth)`` is the same profile with another history depth (a recorder
or a test that keeps every message).
"""

from __future__ import annotations

import copy

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_services_default

#: Writer history of the 1 kHz reliable streams a recorder must get whole (5 s at 1 kHz): a
#: reliable keep-last writer repairs a reader only from its history, and a Fast DDS reader asks
#: for a repair when a heartbeat comes (every 3 s by default), so the history must outlast a
#: reader's stall.
RECORDED_HISTORY = 5000

#: The G(q) responder's and the tests' reader of joint_states.
JOINT_STATES = QoSProfile(depth=10)
#: The 1 kHz publishers (simulator: joint_states; controller: effort_commands, tracking_error):
#: RECORDED_HISTORY, transient local. A recorder asks for transient local when every publisher
#: of a topic offers it (rosbag2's rule), so a reader that matches a writer after its first
#: messages went out still receives them; a volatile reader gets only what comes after it matched.
JOINT_STATES_WRITER = QoSProfile(depth=RECORDED_HISTORY, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: The controller's reader: it answers the newest state; an older one queued behind it only adds delay.
JOINT_STATES_NEWEST = QoSProfile(depth=1)
#: The planner's reader: the newest state when a goal comes; a reliable reader would cost the
#: simulator acknowledgements at 1 kHz.
JOINT_STATES_POLLED = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
EFFORT_COMMANDS = QoSProfile(depth=10)
#: The lockstep simulator's reader: it waits for the one command answering its state, which a
#: keep-last queue of 10 lets a flood of other messages on the topic push out (then a lockstep
#: timeout); 10000 holds 2 s of a 5 kHz flood, through a stall of the simulator.
EFFORT_COMMANDS_SIM = QoSProfile(depth=10000)
EFFORT_COMMANDS_WRITER = QoSProfile(depth=RECORDED_HISTORY, durability=DurabilityPolicy.TRANSIENT_LOCAL)
TRACKING_ERROR = QoSProfile(depth=10)
TRACKING_ERROR_WRITER = QoSProfile(depth=RECORDED_HISTORY, durability=DurabilityPolicy.TRANSIENT_LOCAL)
JOINT_TRAJECTORY = QoSProfile(depth=10)
#: The planner's publisher of joint_trajectory: it reports a plan sent only once every matched
#: reader acknowledged it (``Publisher.wait_for_all_acked``) and sends the next one after that,
#: so one sample is all it repairs from; with its history full, Fast DDS sends a heartbeat with
#: each sample and readers acknowledge at once (with room left, only at the periodic heartbeat).
JOINT_TRAJECTORY_WRITER = QoSProfile(depth=1)
#: planned_trajectory, the planner's observer copy of each plan the controller took (for viewers
#: and recorders, as MoveIt's display_planned_path; the controller never reads it): transient
#: local, so a recorder or a view that matches the writer after a plan went out still receives
#: the last PLANNED_HISTORY plans, the newest last.
PLANNED_HISTORY = 10
PLANNED_TRAJECTORY_WRITER = QoSProfile(depth=PLANNED_HISTORY, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: A reader of planned_trajectory that wants the plans sent before it matched (a view: the newest
#: plan; a test: every one). A volatile reader (JOINT_TRAJECTORY) matches it too.
PLANNED_TRAJECTORY = QoSProfile(depth=PLANNED_HISTORY, durability=DurabilityPolicy.TRANSIENT_LOCAL)
JOINT_GOAL = QoSProfile(depth=10)
CARTESIAN_GOAL = QoSProfile(depth=10)
#: The planner's readers of both goal topics: goals wait there while its executor thread is held
#: (the planning thread holds the interpreter), so a flood is answered, never dropped unsaid.
GOAL_INTAKE = QoSProfile(depth=1000)
#: planner_status: a subscriber that joins late receives the last 100 statuses, the newest last
#: (``with_depth(PLANNER_STATUS, 1)``: only the newest, as a latched topic). 100, not 10: under a
#: flood of goals the refusals come at the goals' rate, and a reader that stalls for longer than
#: the writer's history lasts loses statuses (the planner README).
PLANNER_STATUS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: /diagnostics (cea_arm_ros.diagnostics), as diagnostic_updater and the monitors use it.
DIAGNOSTICS = QoSProfile(depth=10)
#: /clock: rclcpp's ClockQoS, what rclpy's TimeSource subscribes with.
CLOCK = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
#: robot_description as robot_state_publisher offers it: a late subscriber still gets the URDF.
ROBOT_DESCRIPTION = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: arm_markers (cea_arm_bringup.arm_markers): rclpy's default for depth 10.
ARM_MARKERS = QoSProfile(depth=10)
#: The controller's ~/controller_state (control_msgs/JointTrajectoryControllerState), as JTC offers it.
CONTROLLER_STATE = QoSProfile(depth=10)
#: The simulator's ``~/run_parameters`` (what a recorded run was simulated with): latched, as
#: robot_description, so a recorder that matches late still records it.
RUN_PARAMETERS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: /tf and /tf_static as tf2_ros's broadcasters offer them (what every TF listener asks for).
TF = QoSProfile(depth=100)
TF_STATIC = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: The request readers of the controller's follow_joint_trajectory action server (send_goal,
#: cancel_goal, get_result): rclpy's services default with depth 1000, not 10, so that goals
#: and result requests arriving faster than the server takes them (100 goals/s) wait instead of
#: being pushed out of a keep-last queue unanswered. Any reliable, volatile client matches.
ACTION_REQUESTS = copy.copy(qos_profile_services_default)
ACTION_REQUESTS.depth = 1000


def with_depth(profile: QoSProfile, depth: int) -> QoSProfile:
    """A copy of ``profile`` keeping the last ``depth`` (>= 1) messages."""
    if isinstance(depth, bool) or not isinstance(depth, int) or depth < 1:
        raise ValueError(f"depth: expected an integer >= 1, got {depth!r}")
    out = copy.copy(profile)
    out.depth = depth
    return out

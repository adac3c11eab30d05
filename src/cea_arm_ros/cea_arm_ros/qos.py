"""The QoS profile of each stream, written once; publishers and subscribers use these names.

Unless said otherwise a profile is rclpy's default for a depth: keep last, reliable,
volatile (what ``create_publisher(type, topic, 10)`` gives).

* ``JOINT_STATES``: the reader of the G(q) responder (cea_arm_control.gravity_responder)
  and of tests (depth 10). The simulator's publisher is ``JOINT_STATES_WRITER`` (see
  ``RECORDED_HISTORY``). The other readers want less:
  the controller ``JOINT_STATES_NEWEST`` (depth 1: it answers the newest
  state, an older one queued behind it only adds delay), the planner
  ``JOINT_STATES_POLLED`` (depth 1, best effort: it takes the newest state when a goal
  comes, and a reliable reader would cost the simulator acknowledgements at 1 kHz).
* ``EFFORT_COMMANDS``, ``TRACKING_ERROR``, ``JOINT_TRAJECTORY``, ``JOINT_GOAL``,
  ``CARTESIAN_GOAL``: depth 10, both ends. The planner reads both goal topics with
  ``GOAL_INTAKE`` (depth 1000): goals wait there while its executor thread is held (the
  planning thread holds the interpreter), so a flood is answered, never dropped unsaid.
* ``JOINT_TRAJECTORY_WRITER``: the planner's publisher of ``joint_trajectory``, depth 1. The
  planner reports a plan sent only once every matched reader acknowledged it
  (``Publisher.wait_for_all_acked``), and sends the next one after that, so one sample of
  history is all it repairs from. With a full history Fast DDS sends a heartbeat with each
  sample, and readers acknowledge at once; with room left in it, only at the periodic
  heartbeat (every 3 s by default).
* ``PLANNER_STATUS``: depth 100, reliable, transient local: a subscriber that joins late
  receives the last 100 statuses, the newest last (with ``with_depth(PLANNER_STATUS, 1)``
  only the newest, as a latched topic). 100, not 10: under a flood of goals the refusals
  come at the goals' rate, and a reader that stalls for longer than the writer's history
  lasts loses statuses (the planner README).
* ``DIAGNOSTICS``: ``/diagnostics`` (cea_arm_ros.diagnostics), depth 10, reliable, volatile,
  what diagnostic_updater and the monitors use.
* ``EFFORT_COMMANDS_SIM``: the lockstep simulator's reader of ``effort_commands``, depth
  10000: it waits for the one command answering its state, and a keep-last queue of 10
  let a flood of other messages on the topic (5 kHz of bad commands) push that answer out
  before the simulator's callback took it (then a lockstep timeout); 10000 holds 2 s of
  such a flood, through a stall of the simulator on a loaded machine.
* ``EFFORT_COMMANDS_WRITER``, ``TRACKING_ERROR_WRITER``, ``JOINT_STATES_WRITER``: the 1 kHz
  publishers' side, with ``RECORDED_HISTORY``, transient local. A recorder asks for transient
  local when every publisher of a topic offers it (rosbag2's rule), so one whose reader
  matches a writer after that writer's first messages went out still receives them, up to
  the history: under load the recorder's tracking_error reader matched the controller 47 ms
  after its effort_commands reader did, and the bag missed the first 47 tracking_error
  messages, silently (``bench/bench_recorder.py 60 --stress``). A volatile reader (the
  controller, the planner, tests) is compatible and gets only what comes after it matched.
* ``RECORDED_HISTORY`` (5000 samples, 5 s at 1 kHz): the writer history of the 1 kHz
  reliable streams (``*_WRITER``). A reliable keep-last writer repairs a reader only from
  its history, and a Fast DDS reader asks for a repair when a heartbeat comes (the writer's
  default heartbeat period is 3 s): the history must outlast a reader's stall (the
  measurements, and why a deep history costs nothing more when a reader is SIGKILLed:
  src/cea_arm_bag/doc/recorder.md, "Losses"; bench/bench_recorder.py, bench_dead_reader.py).
* ``ACTION_REQUESTS``: the request readers of the controller's ``follow_joint_trajectory``
  action server (send_goal, cancel_goal, get_result): rclpy's services default (reliable,
  volatile) with depth 1000 instead of 10, so that goals (and their clients' result
  requests) arriving faster than the server takes them (100 goals/s) wait instead of being
  pushed out of a keep-last queue, never answered. A client's own profile does not matter
  (reliable, volatile: compatible).
* ``CLOCK``: ``/clock``, best effort, depth 1 (rclcpp's ClockQoS, what rclpy's
  TimeSource subscribes with).

``with_depth(profile, depth)`` is the same profile with another history depth (a recorder
or a test that keeps every message).
"""

from __future__ import annotations

import copy

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_services_default

#: Writer history of the 1 kHz reliable streams a recorder must get whole (see above).
RECORDED_HISTORY = 5000

JOINT_STATES = QoSProfile(depth=10)
JOINT_STATES_WRITER = QoSProfile(depth=RECORDED_HISTORY, durability=DurabilityPolicy.TRANSIENT_LOCAL)
JOINT_STATES_NEWEST = QoSProfile(depth=1)
JOINT_STATES_POLLED = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
EFFORT_COMMANDS = QoSProfile(depth=10)
EFFORT_COMMANDS_SIM = QoSProfile(depth=10000)
EFFORT_COMMANDS_WRITER = QoSProfile(depth=RECORDED_HISTORY, durability=DurabilityPolicy.TRANSIENT_LOCAL)
TRACKING_ERROR = QoSProfile(depth=10)
TRACKING_ERROR_WRITER = QoSProfile(depth=RECORDED_HISTORY, durability=DurabilityPolicy.TRANSIENT_LOCAL)
JOINT_TRAJECTORY = QoSProfile(depth=10)
JOINT_TRAJECTORY_WRITER = QoSProfile(depth=1)
JOINT_GOAL = QoSProfile(depth=10)
CARTESIAN_GOAL = QoSProfile(depth=10)
GOAL_INTAKE = QoSProfile(depth=1000)
PLANNER_STATUS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
DIAGNOSTICS = QoSProfile(depth=10)
CLOCK = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
#: robot_description as robot_state_publisher offers it: a late subscriber still gets the URDF.
ROBOT_DESCRIPTION = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: arm_markers (cea_arm_bringup.arm_markers): rclpy's default for depth 10.
ARM_MARKERS = QoSProfile(depth=10)
#: The controller's ~/controller_state (control_msgs/JointTrajectoryControllerState), as JTC offers it.
CONTROLLER_STATE = QoSProfile(depth=10)
#: /tf and /tf_static as tf2_ros's broadcasters offer them (what every TF listener asks for).
TF = QoSProfile(depth=100)
TF_STATIC = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: The action server's request readers (see above).
ACTION_REQUESTS = copy.copy(qos_profile_services_default)
ACTION_REQUESTS.depth = 1000


def with_depth(profile: QoSProfile, depth: int) -> QoSProfile:
    """A copy of ``profile`` keeping the last ``depth`` (>= 1) messages."""
    if isinstance(depth, bool) or not isinstance(depth, int) or depth < 1:
        raise ValueError(f"depth: expected an integer >= 1, got {depth!r}")
    out = copy.copy(profile)
    out.depth = depth
    return out

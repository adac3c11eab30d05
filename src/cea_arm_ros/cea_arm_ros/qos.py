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
  ``CARTESIAN_GOAL``, ``PLANNER_STATUS``: depth 10, both ends, except the controller's
  1 kHz publishers ``EFFORT_COMMANDS_WRITER`` and ``TRACKING_ERROR_WRITER``.
* ``RECORDED_HISTORY`` (5000 samples, 5 s at 1 kHz): the writer history of the 1 kHz
  reliable streams (``*_WRITER``). A reliable keep-last writer repairs a reader only from
  its history, and a Fast DDS reader asks for a repair when a heartbeat comes (the writer's
  default heartbeat period is 3 s): the history must outlast it. With 10 samples a recorder
  that fell 10 ms behind lost the rest; with 1000 (1 s) a recorder starved of CPU in
  realtime still lost 243 and 633 joint_states in two 10 s runs (tests/system/
  test_recording_load.py, load average 9-13); with 5000, none. The depth does not cost the
  writer when a reader dies: after a reader is SIGKILLed, Fast DDS (2.14) keeps sending to it
  until its participant's lease expires (20 s), and each of those sends re-creates and
  deletes the dead reader's shared-memory port in the publishing thread, at depth 10 as at
  5000 (bench/bench_dead_reader.py; src/cea_arm_bag/doc/recorder.md, "Losses").

``with_depth(profile, depth)`` is the same profile with another history depth (a recorder
or a test that keeps every message).
"""

from __future__ import annotations

import copy

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

#: Writer history of the 1 kHz reliable streams a recorder must get whole (see above).
RECORDED_HISTORY = 5000

JOINT_STATES = QoSProfile(depth=10)
JOINT_STATES_WRITER = QoSProfile(depth=RECORDED_HISTORY)
JOINT_STATES_NEWEST = QoSProfile(depth=1)
JOINT_STATES_POLLED = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
EFFORT_COMMANDS = QoSProfile(depth=10)
EFFORT_COMMANDS_WRITER = QoSProfile(depth=RECORDED_HISTORY)
TRACKING_ERROR = QoSProfile(depth=10)
TRACKING_ERROR_WRITER = QoSProfile(depth=RECORDED_HISTORY)
JOINT_TRAJECTORY = QoSProfile(depth=10)
JOINT_GOAL = QoSProfile(depth=10)
CARTESIAN_GOAL = QoSProfile(depth=10)
PLANNER_STATUS = QoSProfile(depth=10)
CLOCK = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
#: robot_description as robot_state_publisher offers it: a late subscriber still gets the URDF.
ROBOT_DESCRIPTION = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: arm_markers (cea_arm_bringup.arm_markers): rclpy's default for depth 10.
ARM_MARKERS = QoSProfile(depth=10)


def with_depth(profile: QoSProfile, depth: int) -> QoSProfile:
    """A copy of ``profile`` keeping the last ``depth`` (>= 1) messages."""
    if isinstance(depth, bool) or not isinstance(depth, int) or depth < 1:
        raise ValueError(f"depth: expected an integer >= 1, got {depth!r}")
    out = copy.copy(profile)
    out.depth = depth
    return out

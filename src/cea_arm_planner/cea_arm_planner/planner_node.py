"""The planner node ``cea_arm_planner``: goals in, joint trajectories out.

Subscribes ``joint_states`` (the measured start), ``joint_goal``
(trajectory_msgs/JointTrajectoryPoint) and ``cartesian_goal`` (geometry_msgs/PointStamped);
sends each plan (trajectory_msgs/JointTrajectory, zero stamp = start on receipt) to the
controller as a goal of its ``<controller_name>/follow_joint_trajectory`` action
(``command_interface`` action, the default: ``controller_action``) or on ``joint_trajectory``
(``topic``); publishes each plan the controller took on ``planned_trajectory`` (the same
trajectory, stamped with the time it was accepted: for viewers and recorders, never read by the
controller), ``planner_status`` (diagnostic_msgs/DiagnosticStatus: OK with the plan's
numbers, ERROR with the reason a goal was refused, then the goal's result; transient local, so
a late subscriber gets the last ones) and its health on ``/diagnostics`` (cea_arm_ros.diagnostics).

Every goal received is answered. The executor thread only takes goals and queues them (up to
``goal_queue_size``; a goal beyond is refused at once as ``busy``); a planning thread plans
them in order of arrival. A plan is reported OK only once the controller accepted its goal
(action) or its ``joint_trajectory`` reader (``controller_name``, found by its node in the
graph) was matched and every matched reader acknowledged it (topic); else the goal is
answered ERROR with the reason. See the package README.
"""

from __future__ import annotations

import collections
import threading
import time
from dataclasses import dataclass, field

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSCompatibility, qos_check_compatible
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from cea_arm_model import TRACKING_TOLERANCE, JointOrderError, load_params, tool_position
from cea_arm_model.cartesian import DEFAULT_ALPHA, plan_cartesian_line
from cea_arm_ros import controller_names, node_main
from cea_arm_ros.control_parameters import gain_parameters
from cea_arm_ros.diagnostics import Diagnostics, Threshold, ThrottledLog, threshold_parameters
from cea_arm_ros.graph import endpoint_node
from cea_arm_ros.parameters import Param, ParameterSpec, non_negative, one_of, positive
from cea_arm_ros.polled import passive_subscription, take_newest

from cea_arm_ros import qos
from cea_arm_ros.messages import JointStateDecoder, to_seconds

from .controller_action import GoalSender, PlannedGoal
from .goals import GoalError, near_limit_warning, validate_cartesian_goal, validate_joint_goal, validate_start
from .inertia_bound import inertia_bound
from .joint_plan import plan_joint_move
from .line_plan import plan_line
from .trajectory_arrays import TrajectoryArrays, trajectory_arrays

NODE_NAME = "cea_arm_planner"


@dataclass
class GoalPlan:
    """One goal's plan as the node sends it: the trajectory's arrays, its status message and
    values (``planner_status``), and whether the status is a warning (stretched, near a limit)."""

    arrays: TrajectoryArrays
    message: str
    values: dict
    warn: bool


@dataclass
class TrajectoryReaders:
    """The readers of ``joint_trajectory`` the graph shows: ``controller``, the fully qualified
    node of the controller's reader ('' if none), and ``matchable``, the node of every reader
    the planner's writer can match (its type and QoS)."""

    controller: str = ""
    matchable: list = field(default_factory=list)

#: Wall time [s] between two looks at the graph and the writer while a plan waits for its readers.
READER_POLL = 0.01
#: Wall time [s] between two looks at the writer's acknowledgements (a non-blocking check each:
#: rclpy holds the interpreter for the whole of a blocking wait_for_all_acked).
ACK_POLL = 0.002
#: Above this measured joint speed [rad/s] a plan (which starts at rest) is flagged in its status.
MOVING_SPEED = 0.05
#: Wall time [s] between two log lines of one kind of refusal (the others are counted).
REFUSAL_LOG_PERIOD = 2.0
#: How a plan reaches the controller (parameter command_interface).
COMMAND_INTERFACES = ("action", "topic")
#: /diagnostics thresholds (parameters diagnostics.<key>.warn / .error).
THRESHOLDS = (
    Threshold("refusals", 1, 0, "the number of goals refused in the last period"),
    Threshold("planning_time", 1.0, 5.0, "the planning time of the last plan [s]"),
    Threshold("queued_goals", 0, 0, "the number of goals waiting to be planned"),
)


def _check_fraction(value, name: str) -> None:
    if not 0.0 < value <= 1.0:
        raise ValueError(f"{name}: must be in (0, 1], got {value!r}")


def _check_node_name(value, name: str) -> None:
    if not (value and (value[0].isalpha() or value[0] == "_")
            and all(c.isascii() and (c.isalnum() or c == "_") for c in value)):
        raise ValueError(f"{name}: must be a node name (letters, digits, '_'; not starting with a digit; "
                         f"no namespace), got {value!r}")


def _check_frame(value, name: str) -> None:
    if not (value and value.strip() == value):
        raise ValueError(f"{name}: must be a non-empty frame name without spaces around it, got {value!r}")


def parameter_spec() -> ParameterSpec:
    """The planner's parameters; ``kp`` is the controller's parameter (same name, same default)."""
    gains = gain_parameters(" The planner's tracking bound uses kp and law (not kd): they must equal the "
                            "controller's kp and law (set them for both in the /** section of the stack's "
                            "parameter file).")
    return ParameterSpec(
        Param("base_frame", str, "base", "Name of frame 0 (the arm's base); cartesian_goal must use it or an "
              "empty frame_id.", validator=_check_frame),
        Param("cartesian_speed", float, 1.0, "Cruise speed of the tool along a Cartesian line [m/s], > 0.",
              validator=positive),
        Param("sample_period", float, 0.001, "Sample period of Cartesian lines [s], > 0.", validator=positive),
        Param("joint_sample_period", float, 0.01, "Spacing of the published samples of a quintic joint move [s], > 0 "
              "(quintic interpolation between them is exact).", validator=positive),
        Param("avoidance_gain", float, float(DEFAULT_ALPHA), "Gain alpha of the null-space joint-limit avoidance on "
              "Cartesian lines, >= 0 (0 turns it off).", validator=non_negative),
        Param("ramp_time", float, 0.2, "Time [s] the tool takes to reach cartesian_speed from rest and to stop "
              "again, >= 0 (0 = the report's velocity step, which no controller can follow).", validator=non_negative),
        Param("path_tolerance", float, 1e-4, "Largest accepted distance of a Cartesian plan from the straight line "
              "[m], > 0.", validator=positive),
        Param("torque_fraction", float, 0.9, "Joint moves are timed so inverse dynamics stays within this fraction "
              "of each torque limit, in (0, 1]; the rest is left to the controller's feedback.",
              validator=_check_fraction),
        Param("start_tolerance", float, 0.01, "A measured state up to this far outside a joint limit [rad] is "
              "clipped onto it as a plan's start; further out goals are refused, >= 0.", validator=non_negative),
        Param("limit_margin", float, TRACKING_TOLERANCE, "A plan that brings a joint closer than this to a joint "
              "limit [rad] (a goal on a limit, where the tracking error drives the joint onto its hard stop) is sent "
              "with a warning in its status and the log; 0 turns the warning off.", range=(0.0, 1.0)),
        Param("tracking_tolerance", float, TRACKING_TOLERANCE, "Minimum-time joint moves last long enough that the controller's "
              "PD feedback (kp x error; it feeds forward gravity only) produces their dynamic torque with a "
              "tracking error within this [rad], >= 0 (0 turns the constraint off; requested durations are not "
              "subject to it; under law computed_torque it does not apply: the torque bound replaces it).",
              validator=non_negative),
        gains.kp,
        gains.law,
        Param("command_interface", str, "action", "How a plan reaches the controller: 'action' (a goal of "
              "<controller_name>/follow_joint_trajectory, control_msgs/action/FollowJointTrajectory; planner_status "
              "then also gives each goal's result) or 'topic' (joint_trajectory); read at start-up.",
              validator=one_of(COMMAND_INTERFACES), read_only=True),
        Param("controller_name", str, controller_names.NODE_NAME, "Node name of the controller in the planner's "
              "namespace: a plan is sent only once its action server <controller_name>/follow_joint_trajectory is "
              "ready (command_interface action) or its joint_trajectory reader (on its node "
              f"<controller_name>_{controller_names.TRAJECTORY_INTAKE_SUFFIX}, or on <controller_name> itself) "
              "is matched (topic); otherwise the goal is refused ('no_controller').", validator=_check_node_name),
        Param("controller_wait", float, 5.0, "Wall time [s] a plan waits for the controller (its action server; "
              "with topic: its reader and wait_for_subscribers readers matched), then again at most this for the "
              "controller's answer (with topic: every matched reader's acknowledgement); past either the goal is "
              "refused, saying what was missing; an accepted goal whose server leaves for this long is "
              "answered 'lost'.", range=(0.1, 600.0)),
        Param("wait_for_subscribers", int, 1, "command_interface topic: a plan is sent once joint_trajectory has at "
              "least this many matched readers, the controller's among them (e.g. 2 with a recorder, so every plan is "
              "recorded); waited for up to controller_wait; fewer: the goal is refused, saying so. Not used with "
              "action.", range=(1, 100)),
        Param("inertia_bound_samples", int, 4, "Grid samples per joint for the inertia bound mu2 that seeds the "
              "minimum time (read at start-up).", range=(2, 12), read_only=True),
        Param("goal_queue_size", int, 10, "Goals waiting to be planned at most; a goal arriving while this many "
              "wait is refused at once (reason 'busy'), so every goal is answered and none waits long.",
              range=(1, 100000)),
        *threshold_parameters(THRESHOLDS),
    )


def trajectory_message(joint_names, arrays: TrajectoryArrays) -> JointTrajectory:
    """A JointTrajectory with zero header.stamp (start on receipt) holding ``arrays``."""
    msg = JointTrajectory()
    msg.joint_names = list(joint_names)
    points = []
    for k in range(len(arrays)):
        point = JointTrajectoryPoint()
        point.positions = arrays.positions[k].tolist()
        point.velocities = arrays.velocities[k].tolist()
        point.accelerations = arrays.accelerations[k].tolist()
        point.time_from_start.sec = int(arrays.sec[k])
        point.time_from_start.nanosec = int(arrays.nanosec[k])
        points.append(point)
    msg.points = points
    return msg


class PlannerNode(Node):
    """Turns joint and Cartesian goals into trajectories from the measured state."""

    def __init__(self):
        super().__init__(NODE_NAME)
        self._params = load_params()
        samples = parameter_spec().declare(self)["inertia_bound_samples"]

        started = time.perf_counter()
        self._mu2, source = inertia_bound(self._params, samples)
        self._warm_up()
        tracking = ("law computed_torque: no PD tracking constraint, the torque bound replaces it"
                    if self._value("law") == "computed_torque" else
                    f"tracking constraint with kp = ({', '.join(f'{v:.0f}' for v in self._value('kp'))}) N m/rad")
        self.get_logger().info(f"inertia bound mu2 = {self._mu2:.4f} kg m^2 ({samples} samples per joint, {source}); "
                               f"{tracking}; ready in {time.perf_counter() - started:.2f} s")

        self._q_measured = None
        self._start_speed = 0.0  # max |qdot| of the newest state [rad/s]
        self._joint_names = list(self._params.joint_names)
        self._states = JointStateDecoder(self._joint_names)
        self._status_pub = self.create_publisher(DiagnosticStatus, "planner_status", qos.PLANNER_STATUS)
        self._status_lock = threading.Lock()  # statuses come from the executor (busy, action) and the planning thread
        self._writer_qos = None  # the trajectory writer's QoS as the graph shows it (_trajectory_readers)
        self._trajectory_pub = self._goals = None
        # The observers' copy of every plan the controller took (MoveIt's display_planned_path):
        # whatever the command interface, views and recorders read the plans here.
        self._planned_pub = self.create_publisher(JointTrajectory, "planned_trajectory", qos.PLANNED_TRAJECTORY_WRITER)
        if self._value("command_interface") == "topic":
            self._trajectory_pub = self.create_publisher(JointTrajectory, "joint_trajectory",
                                                         qos.JOINT_TRAJECTORY_WRITER)
        else:  # the controller is named once (a running goal's result comes from the server it went to)
            self._goals = GoalSender(self, self._value("controller_name"), self._on_goal_accepted,
                                     self._on_goal_refused, self._on_goal_result)
        self._queue: collections.deque = collections.deque()  # (goal topic, goal number, plan_goal)
        self._queue_ready = threading.Condition()
        self._running = True
        self.goals_received = 0
        self.plans = 0
        self.last_planning_time = float("nan")  # [s]
        self.results: dict = {}  # goal results by kind (succeeded, aborted, ...), command_interface action
        self.refusals = ThrottledLog(lambda text: self.get_logger().error(text), REFUSAL_LOG_PERIOD)
        # joint_states comes at 1 kHz but only the newest matters, and only when a goal comes:
        # the executor never wakes for it (its CPU per message otherwise: doc/measurements.md,
        # "Executors"); the DDS reader keeps the newest (depth 1), taken
        # serialised and decoded on a goal (_refresh_measured_state). Best effort: the newest
        # state is all it needs, and a reliable reader costs the simulator acknowledgements.
        self._state_sub = passive_subscription(self, JointState, "joint_states", qos.JOINT_STATES_POLLED, raw=True)
        self.create_subscription(JointTrajectoryPoint, "joint_goal", self._on_joint_goal, qos.GOAL_INTAKE)
        self.create_subscription(PointStamped, "cartesian_goal", self._on_cartesian_goal, qos.GOAL_INTAKE)
        self.health = Diagnostics(self, "planning", self._fill_diagnostics, THRESHOLDS)
        self._planning_thread = threading.Thread(target=self._plan_queued_goals, name="planner", daemon=True)
        self._planning_thread.start()

    def _warm_up(self) -> None:
        """Plan one small move of each kind, so the model's compiled kernels are loaded
        (or compiled once, then cached on disk) before the first goal arrives."""
        q_mid = np.asarray(self._params.q_mid)
        plan_joint_move(self._params, q_mid, q_mid + 0.01, duration=0.0, mu2=self._mu2, sample_period=0.01)
        x_mid = tool_position(self._params, q_mid)
        plan_cartesian_line(self._params, x_mid + 0.005, q_mid, speed=1.0, sample_period=0.001, ramp_time=0.002)

    def _value(self, name: str):
        return self.get_parameter(name).value

    # ----- measured state ---------------------------------------------------------------
    def _refresh_measured_state(self) -> None:
        """Decode the newest joint_states received since the last goal, if any (a bad one is
        logged and the previous good state stays)."""
        data = take_newest(self._state_sub)
        if data is not None:
            self._on_joint_state(deserialize_message(data, JointState))

    def _on_joint_state(self, msg: JointState) -> None:
        try:
            q = self._states.arrays(msg, ("position",))[0]
        except JointOrderError as err:
            self.get_logger().warn(f"joint_states ignored: {err}", throttle_duration_sec=5.0)
            return
        if not np.all(np.isfinite(q)):
            self.get_logger().warn("joint_states ignored: NaN or infinite positions", throttle_duration_sec=5.0)
            return
        self._q_measured = q
        try:  # a velocity missing or unusable only leaves the start speed unknown (0)
            velocity = self._states.arrays(msg, ("velocity",))[0]
        except JointOrderError:
            velocity = np.zeros(len(q))
        self._start_speed = float(np.max(np.abs(velocity))) if np.all(np.isfinite(velocity)) else 0.0

    # ----- goals ------------------------------------------------------------------------
    def _on_joint_goal(self, msg: JointTrajectoryPoint) -> None:
        self._enqueue("joint_goal", lambda: self._plan_joint_goal(msg))

    def _on_cartesian_goal(self, msg: PointStamped) -> None:
        self._enqueue("cartesian_goal", lambda: self._plan_cartesian_goal(msg))

    def _enqueue(self, goal: str, plan_goal) -> None:
        """Executor thread: number the goal and queue it for the planning thread, or refuse it (busy)."""
        limit = self._value("goal_queue_size")
        with self._queue_ready:
            self.goals_received += 1
            number, waiting = self.goals_received, len(self._queue)
            if waiting < limit:
                self._queue.append((goal, number, plan_goal))
                self._queue_ready.notify()
                return
        self._refuse(goal, number, GoalError(
            f"busy: {waiting} goals already wait to be planned (goal_queue_size {limit}); goal not planned", "busy"))

    def _plan_queued_goals(self) -> None:
        """Planning thread: serve the queued goals in order of arrival until the node stops."""
        while True:
            with self._queue_ready:
                while self._running and not self._queue:
                    self._queue_ready.wait(0.5)
                    if self._goals is not None and self._running and not self._queue:
                        self._goals.check_server(self._value("controller_wait"))
                if not self._running:
                    return
                goal, number, plan_goal = self._queue.popleft()
            try:
                self._serve_goal(goal, number, plan_goal)
            except Exception as err:  # noqa: BLE001 - e.g. publishing while the context shuts down
                if not self.context.ok():
                    return
                self.get_logger().error(f"goal {number} ({goal}) not answered: {type(err).__name__}: {err}")

    def _serve_goal(self, goal: str, number: int, plan_goal) -> None:
        """Plan one goal and publish its trajectory and status, or refuse it with the reason.

        ``plan_goal()`` validates and plans against the freshly refreshed measured state and
        returns a ``GoalPlan``; a GoalError or
        ValueError it raises is the refusal's reason. Planning time and start speed are added
        to the values, the moving note to the message (which then is a warning).
        """
        started = time.perf_counter()
        self._refresh_measured_state()
        try:
            plan = plan_goal()
        except (GoalError, ValueError) as err:
            self._refuse(goal, number, err)
            return
        except Exception as err:  # noqa: BLE001 - a goal must never take the node down
            self._refuse(goal, number, GoalError(
                f"planning failed unexpectedly ({type(err).__name__}: {err})", "planning_failed"))
            return
        planning_time = time.perf_counter() - started
        self.last_planning_time = planning_time
        values = dict(plan.values, goal=number, planning_time=planning_time, start_speed=self._start_speed)
        moving = self._moving_note()
        message = plan.message + moving
        warn = plan.warn or bool(moving)
        arrays = plan.arrays
        if self._goals is not None:
            planned = PlannedGoal(number, goal, trajectory_message(self._joint_names, arrays),
                                  f"accepted: {message}", dict(values, phase="accepted"), warn)
            unsent = self._goals.send(planned, self._value("controller_wait"))
            if unsent is not None:
                self._refuse(goal, number, unsent)
            return
        trajectory = trajectory_message(self._joint_names, arrays)
        unsent = self._publish_trajectory(trajectory)
        if unsent is not None:
            self._refuse(goal, number, unsent)
            return
        self._publish_planned(trajectory)
        self._accepted(message, dict(values, phase="sent"), warn)

    def _publish_planned(self, trajectory: JointTrajectory) -> None:
        """``planned_trajectory``: the plan as the controller has it (points, joint order), its
        header.stamp the planner's clock now, when the controller took it (the controller's copy
        has a zero stamp: start on receipt)."""
        trajectory.header.stamp = self.get_clock().now().to_msg()  # after sending: the controller's copy is out
        self._planned_pub.publish(trajectory)

    def _accepted(self, message: str, values: dict, warn: bool) -> None:
        """The OK status of a plan the controller has (logged as a warning if ``warn``)."""
        self.plans += 1
        if warn:
            self.get_logger().warn(message)
        else:
            self.get_logger().info(message)
        self._publish_status(DiagnosticStatus.OK, message, values)

    # ----- the action's answers (executor thread, controller_action.GoalSender) -----------
    def _on_goal_accepted(self, planned: PlannedGoal) -> None:
        self._publish_planned(planned.trajectory)
        self._accepted(planned.message, planned.values, planned.warn)

    def _on_goal_refused(self, planned: PlannedGoal, err: GoalError) -> None:
        self._refuse(planned.goal, planned.number, err)

    def _on_goal_result(self, level, message: str, values: dict) -> None:
        line = f"goal {values['goal']} ({values['kind']}): {message}"
        if level == DiagnosticStatus.OK:
            self.get_logger().info(line)
        elif level == DiagnosticStatus.ERROR:  # aborted, lost
            self.get_logger().error(line)
        else:  # canceled, preempted
            self.get_logger().warn(line)
        self.results[values["result"]] = self.results.get(values["result"], 0) + 1
        self._publish_status(level, message, values)

    def _plan_joint_goal(self, msg: JointTrajectoryPoint):
        """Validate and plan a joint goal (``GoalPlan``), see ``_serve_goal``."""
        q_goal, duration = validate_joint_goal(
            self._params, msg.positions, to_seconds(msg.time_from_start),
            msg.velocities, msg.accelerations)
        q_start = validate_start(self._params, self._q_measured, self._value("start_tolerance"))
        plan = plan_joint_move(self._params, q_start, q_goal, duration=duration, mu2=self._mu2,
                               sample_period=self._value("joint_sample_period"),
                               torque_fraction=self._value("torque_fraction"),
                               tracking_kp=self._value("kp"),
                               tracking_tolerance=self._value("tracking_tolerance"),
                               law=self._value("law"))
        arrays = trajectory_arrays(plan.t, plan.q, plan.qdot, plan.qddot)
        values = {
            "kind": "joint", "duration": plan.duration, "samples": len(arrays),
            "peak_torque_ratio": float(np.max(plan.torque.ratio)), "requested_duration": plan.requested,
            "report_bound": plan.report_bound, "torque_bound": plan.torque_bound,
            "tracking_bound": plan.tracking_bound, "duration_bound": plan.bound,
            "stretched": str(plan.stretched).lower(),
        }
        message = f"joint move planned: {plan.duration:.4f} s, {len(arrays)} samples; {plan.note}"
        near = self._near_limits(plan.q, values)
        return GoalPlan(arrays, message + near, values, plan.stretched or bool(near))

    def _plan_cartesian_goal(self, msg: PointStamped):
        """Validate and plan a Cartesian goal (``GoalPlan``), see ``_serve_goal``."""
        x_goal = validate_cartesian_goal(self._params, (msg.point.x, msg.point.y, msg.point.z),
                                         msg.header.frame_id, self._value("base_frame"))
        q_start = validate_start(self._params, self._q_measured, self._value("start_tolerance"))
        line = plan_line(self._params, x_goal, q_start, speed=self._value("cartesian_speed"),
                         sample_period=self._value("sample_period"), alpha=self._value("avoidance_gain"),
                         ramp_time=self._value("ramp_time"), path_tolerance=self._value("path_tolerance"))
        plan = line.plan
        arrays = trajectory_arrays(np.asarray(plan.t) - plan.t[0], plan.q, plan.qdot, plan.qddot)
        values = {
            "kind": "cartesian", "duration": line.duration, "samples": len(arrays),
            "peak_torque_ratio": float(np.max(line.torque.ratio)), "path_error": float(plan.max_path_error),
            "limit_margin": float(np.min(plan.limit_margin)), "length": line.length,
        }
        message = (f"Cartesian line planned: {line.length:.4f} m in {line.duration:.4f} s, {len(arrays)} samples, "
                   f"path error {plan.max_path_error * 1e3:.4f} mm")
        near = self._near_limits(plan.q, values)
        return GoalPlan(arrays, message + near, values, bool(near))

    def _near_limits(self, q_path, values: dict) -> str:
        """The plan's joint-limit warning (``goals.near_limit_warning``) as a note for its status message
        ('' if none); ``values["near_limits"]`` the joints it names (comma-separated, '' if none)."""
        warning, joints = near_limit_warning(self._params, q_path, self._value("limit_margin"))
        values["near_limits"] = ",".join(joints)
        return f"; warning: {warning}" if warning else ""

    def _moving_note(self) -> str:
        if self._start_speed <= MOVING_SPEED:
            return ""
        return (f"; the arm was moving (|qdot| up to {self._start_speed:.3f} rad/s) and the plan starts at rest "
                f"from its measured position")

    # ----- output -----------------------------------------------------------------------
    def _refuse(self, goal: str, number: int, err: ValueError) -> None:
        """ERROR status for goal ``number``; logged at most every REFUSAL_LOG_PERIOD s per kind, all counted."""
        reason = str(err)
        if not reason.startswith(goal):
            reason = f"{goal}: {reason}"
        kind = getattr(err, "kind", "invalid_goal")
        self.refusals(kind, f"goal {number} refused: {reason}")
        self._publish_status(DiagnosticStatus.ERROR, reason, {"kind": goal.split("_")[0], "goal": number,
                                                              "phase": "refused", "refusal": kind, "reason": reason})

    def _publish_trajectory(self, trajectory: JointTrajectory) -> GoalError | None:
        """Send the plan ``trajectory`` to the controller and see it acknowledged: None when done, else the
        refusal (a GoalError naming what was waited for).

        joint_trajectory is volatile: a plan published before the controller's reader matched
        is lost without a word, and any other reader (a recorder) may match first. So the plan
        waits, up to ``controller_wait`` s, until (1) the graph shows the controller's reader
        (by its node: ``_controller_readers``), (2) the writer's matched count covers every
        reader of the topic the graph shows that can match it (so the count includes the
        controller's, not only readers that matched before it) and ``wait_for_subscribers``.
        Once published, the writer must see every matched reader acknowledge it, again within
        ``controller_wait`` s (the controller's reader may not have matched the writer yet:
        reliable delivery repairs it once it does); past that the goal is refused: the plan
        stays in the writer until the next one replaces it, so it may still arrive.
        """
        pub = self._trajectory_pub
        topic = pub.topic_name
        controller = self._value("controller_name")
        wait = self._value("controller_wait")
        wanted = self._value("wait_for_subscribers")
        accepted = self._controller_readers(controller)
        deadline = time.monotonic() + wait
        while True:
            readers = self._trajectory_readers(accepted)
            matched = pub.get_subscription_count()
            if readers.controller and matched >= max(wanted, len(readers.matchable)):
                break
            if time.monotonic() >= deadline:
                return self._unmatched(topic, controller, accepted, wait, wanted, readers, matched)
            time.sleep(READER_POLL)
        pub.publish(trajectory)
        deadline = time.monotonic() + wait
        while not pub.wait_for_all_acked(Duration(nanoseconds=0)):
            if time.monotonic() >= deadline:
                return GoalError(
                    f"plan sent on {topic} but not acknowledged by all of its {pub.get_subscription_count()} "
                    f"matched readers (the controller's, {readers.controller}, among them) within {wait:g} s (controller_wait): "
                    "the controller may not have it; it may still arrive until the next plan replaces it",
                    "not_acknowledged")
            time.sleep(ACK_POLL)
        if not self._trajectory_readers(accepted).controller:
            return GoalError(f"no controller: its reader {readers.controller} left {topic} while the plan was being acknowledged: "
                             "it may not have it", "no_controller")
        return None

    def _controller_readers(self, controller: str) -> tuple[str, ...]:
        """Fully qualified names of the nodes whose joint_trajectory reader is the controller's:
        its trajectory intake node (cea_arm_ros.controller_names), or the controller's own node."""
        namespace = self.get_namespace().rstrip("/")
        return (f"{namespace}/{controller_names.trajectory_reader(controller)}", f"{namespace}/{controller}")

    def _trajectory_readers(self, accepted) -> TrajectoryReaders:
        """The readers of joint_trajectory the graph shows; the controller's is the one whose node
        is in ``accepted``.

        A reader of another type, or of a QoS the writer's cannot serve, never matches, so the
        writer's matched count is not expected to include it. The writer's QoS is taken as the
        graph shows it (a profile as created leaves deadline and lease "default", which the
        check would take for finite ones).
        """
        pub = self._trajectory_pub
        if self._writer_qos is None:
            own = [info.qos_profile for info in self.get_publishers_info_by_topic(pub.topic_name)
                   if info.node_name == self.get_name() and info.node_namespace == self.get_namespace()]
            self._writer_qos = own[0] if own else None
        readers = TrajectoryReaders()
        for info in self.get_subscriptions_info_by_topic(pub.topic_name):
            if info.topic_type != "trajectory_msgs/msg/JointTrajectory":
                continue
            if (self._writer_qos is not None and
                    qos_check_compatible(self._writer_qos, info.qos_profile)[0] == QoSCompatibility.ERROR):
                continue
            node = endpoint_node(info) or "(a node not known yet)"
            readers.matchable.append(node)
            if node in accepted:
                readers.controller = node
        return readers

    def _unmatched(self, topic, controller, accepted, wait, wanted, readers: TrajectoryReaders,
                   matched: int) -> GoalError:
        """The refusal of a plan whose readers did not all match within ``wait`` s."""
        seen, known = readers.controller, readers.matchable
        within = f"within {wait:g} s (controller_wait): plan not sent"
        if not seen:
            readers = ", ".join(sorted(set(known))) or "none"
            return GoalError(f"no controller: no reader of {topic} on node {accepted[0]} or {accepted[1]} "
                             f"(controller_name '{controller}') {within}; readers seen: {readers}",
                             "no_controller")
        if matched < wanted:
            return GoalError(f"{matched} of the {wanted} subscriptions wanted (wait_for_subscribers) matched on "
                             f"{topic}, the controller's ({seen}) in the graph, {within}", "not_sent")
        return GoalError(f"the writer of {topic} matched {matched} of the {len(known)} readers the graph shows "
                         f"({', '.join(sorted(known))}) {within}", "not_sent")

    def _publish_status(self, level, message: str, values: dict) -> None:
        status = DiagnosticStatus(level=level, name=self.get_name(), message=message)
        status.values = [KeyValue(key=k, value=(f"{v:.6g}" if isinstance(v, float) else str(v)))
                         for k, v in values.items()]
        with self._status_lock:
            self._status_pub.publish(status)

    def _fill_diagnostics(self, status) -> None:
        """/diagnostics: goals received, plans sent, refusals by kind, last planning time, queue."""
        status.add("goals_received", self.goals_received)
        status.add("plans", self.plans)
        status.counters("refusals", dict(self.refusals.counts), "refusals")
        status.add("last_planning_time", self.last_planning_time, "planning_time")
        status.add("queued_goals", len(self._queue), "queued_goals")
        status.add("goal_queue_size", self._value("goal_queue_size"))
        if self._goals is not None:
            status.add("running_goals", self._goals.running())
            for result, count in sorted(self.results.items()):
                status.add(f"results.{result}", count)

    def destroy_node(self):
        with self._queue_ready:
            self._running = False
            self._queue_ready.notify_all()
        self._planning_thread.join(timeout=2 * self._value("controller_wait") + 1.0)
        self.get_logger().info(f"goals received {self.goals_received}, plans sent {self.plans}, "
                               f"refused {self.refusals.counts}"
                               + (f", results {self.results}" if self._goals is not None else ""))
        return super().destroy_node()


def main(args=None):
    node_main.command_line(args, "planner [--ros-args -p cartesian_speed:=0.5 ...]", __doc__, parameter_spec())
    node_main.init(args)
    return node_main.run(PlannerNode, NODE_NAME)


if __name__ == "__main__":
    main()

"""The planner node ``cea_arm_planner``: goals in, joint trajectories out.

Subscribes ``joint_states`` (the measured start), ``joint_goal``
(trajectory_msgs/JointTrajectoryPoint) and ``cartesian_goal`` (geometry_msgs/PointStamped);
publishes ``joint_trajectory`` (trajectory_msgs/JointTrajectory, zero stamp = start on
receipt) and ``planner_status`` (diagnostic_msgs/DiagnosticStatus: OK with the plan's
numbers, ERROR with the reason a goal was refused; transient local, so a late subscriber
gets the last ones) and its health on ``/diagnostics`` (cea_arm_ros.diagnostics).

Every goal received is answered by one status. The executor thread only takes goals and
queues them (up to ``goal_queue_size``; a goal beyond is refused at once as ``busy``); a
planning thread plans them in order of arrival. See the package README.
"""

from __future__ import annotations

import collections
import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from cea_arm_control.gains_files import gain_parameters
from cea_arm_model import TRACKING_TOLERANCE, JointOrderError, load_params, tool_position
from cea_arm_model.cartesian import DEFAULT_ALPHA, plan_cartesian_line
from cea_arm_ros import node_main
from cea_arm_ros.diagnostics import Diagnostics, Threshold, ThrottledLog, threshold_parameters
from cea_arm_ros.parameters import Param, ParameterSpec, non_negative, positive
from cea_arm_ros.polled import passive_subscription, take_newest

from cea_arm_ros import qos
from cea_arm_ros.messages import JointStateDecoder, to_seconds

from .goals import GoalError, near_limit_warning, validate_cartesian_goal, validate_joint_goal, validate_start
from .inertia_bound import inertia_bound
from .joint_plan import plan_joint_move
from .line_plan import plan_line
from .trajectory_arrays import TrajectoryArrays, trajectory_arrays

NODE_NAME = "cea_arm_planner"
#: Wall time [s] a plan waits for its matched joint_trajectory subscribers before the goal is refused
#: (discovery of a process that started late can take a few seconds).
CONTROLLER_WAIT = 5.0
#: Above this measured joint speed [rad/s] a plan (which starts at rest) is flagged in its status.
MOVING_SPEED = 0.05
#: Wall time [s] between two log lines of one kind of refusal (the others are counted).
REFUSAL_LOG_PERIOD = 2.0
#: /diagnostics thresholds (parameters diagnostics.<key>.warn / .error).
THRESHOLDS = (
    Threshold("refusals", 1, 0, "the number of goals refused in the last period"),
    Threshold("planning_time", 1.0, 5.0, "the planning time of the last plan [s]"),
    Threshold("queued_goals", 0, 0, "the number of goals waiting to be planned"),
)


def _check_fraction(value, name: str) -> None:
    if not 0.0 < value <= 1.0:
        raise ValueError(f"{name}: must be in (0, 1], got {value!r}")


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
        Param("wait_for_subscribers", int, 1, "A plan is sent once joint_trajectory has this many matched "
              f"subscriptions (the controller, and e.g. a recorder), waited for up to {CONTROLLER_WAIT:g} s; "
              "fewer: the goal is refused, saying so.", range=(1, 100)),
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
        self._trajectory_pub = self.create_publisher(JointTrajectory, "joint_trajectory", qos.JOINT_TRAJECTORY)
        self._status_pub = self.create_publisher(DiagnosticStatus, "planner_status", qos.PLANNER_STATUS)
        self._status_lock = threading.Lock()  # statuses come from the executor (busy) and the planning thread
        self._queue: collections.deque = collections.deque()  # (goal topic, goal number, plan_goal)
        self._queue_ready = threading.Condition()
        self._running = True
        self.goals_received = 0
        self.plans = 0
        self.last_planning_time = float("nan")  # [s]
        self.refusals = ThrottledLog(lambda text: self.get_logger().error(text), REFUSAL_LOG_PERIOD)
        # joint_states comes at 1 kHz but only the newest matters, and only when a goal comes:
        # the executor never wakes for it (383 us of CPU per message otherwise, see
        # bench/bench_executors.py); the DDS reader keeps the newest (depth 1), taken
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
        returns (trajectory arrays, status message, status values, warn); a GoalError or
        ValueError it raises is the refusal's reason. Planning time and start speed are added
        to the values, the moving note to the message (which then is a warning).
        """
        started = time.perf_counter()
        self._refresh_measured_state()
        try:
            arrays, message, values, warn = plan_goal()
        except (GoalError, ValueError) as err:
            self._refuse(goal, number, err)
            return
        except Exception as err:  # noqa: BLE001 - a goal must never take the node down
            self._refuse(goal, number, GoalError(
                f"planning failed unexpectedly ({type(err).__name__}: {err})", "planning_failed"))
            return
        planning_time = time.perf_counter() - started
        self.last_planning_time = planning_time
        unsent = self._publish_trajectory(arrays)
        if unsent:
            self._refuse(goal, number, GoalError(unsent, "not_sent"))
            return
        self.plans += 1
        values.update(goal=number, planning_time=planning_time, start_speed=self._start_speed)
        message += self._moving_note()
        if warn or self._moving_note():
            self.get_logger().warn(message)
        else:
            self.get_logger().info(message)
        self._publish_status(DiagnosticStatus.OK, message, values)

    def _plan_joint_goal(self, msg: JointTrajectoryPoint):
        """Validate and plan a joint goal: (trajectory arrays, message, values, warn), see ``_serve_goal``."""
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
        return arrays, message + near, values, plan.stretched or bool(near)

    def _plan_cartesian_goal(self, msg: PointStamped):
        """Validate and plan a Cartesian goal: (trajectory arrays, message, values, warn), see ``_serve_goal``."""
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
        return arrays, message + near, values, bool(near)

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
        self._publish_status(DiagnosticStatus.ERROR, reason,
                             {"kind": goal.split("_")[0], "goal": number, "refusal": kind, "reason": reason})

    def _publish_trajectory(self, arrays: TrajectoryArrays) -> str:
        """Send the plan once ``wait_for_subscribers`` subscriptions are matched (waited for up to
        CONTROLLER_WAIT s): '' when sent, else the reason it was not.

        joint_trajectory is volatile: a plan published before the controller's reader matched
        would be lost without a word. With a recorder in the graph its reader may match first,
        hence a count the launcher sets (the demo: 3, controller, recorder and the demo's node).
        """
        pub = self._trajectory_pub
        wanted = self._value("wait_for_subscribers")
        deadline = time.monotonic() + CONTROLLER_WAIT
        while pub.get_subscription_count() < wanted and time.monotonic() < deadline:
            time.sleep(0.01)
        matched = pub.get_subscription_count()
        if matched < wanted:
            return (f"{matched} of the {wanted} subscriptions wanted (wait_for_subscribers) matched on "
                    f"{pub.topic_name} within {CONTROLLER_WAIT:g} s: plan not sent")
        pub.publish(trajectory_message(self._joint_names, arrays))
        return ""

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

    def destroy_node(self):
        with self._queue_ready:
            self._running = False
            self._queue_ready.notify_all()
        self._planning_thread.join(timeout=CONTROLLER_WAIT + 1.0)
        self.get_logger().info(f"goals received {self.goals_received}, plans sent {self.plans}, "
                               f"refused {self.refusals.counts}")
        return super().destroy_node()


def main(args=None):
    node_main.command_line(args, "planner [--ros-args -p cartesian_speed:=0.5 ...]", __doc__, parameter_spec())
    node_main.init(args)
    return node_main.run(PlannerNode, NODE_NAME)


if __name__ == "__main__":
    main()

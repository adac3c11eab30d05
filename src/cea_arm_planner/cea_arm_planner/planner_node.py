"""The planner node ``cea_arm_planner``: goals in, joint trajectories out.

Subscribes ``joint_states`` (the measured start), ``joint_goal``
(trajectory_msgs/JointTrajectoryPoint) and ``cartesian_goal`` (geometry_msgs/PointStamped);
publishes ``joint_trajectory`` (trajectory_msgs/JointTrajectory, zero stamp = start on
receipt) and ``planner_status`` (diagnostic_msgs/DiagnosticStatus: OK with the plan's
numbers, ERROR with the reason a goal was refused). See the package README.
"""

from __future__ import annotations

import math
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.callback_groups import CallbackGroup
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from cea_arm_model import (
    CONTROL_PERIOD,
    TRACKING_TOLERANCE,
    JointOrderError,
    design_pd_gains,
    load_params,
    tool_position,
)
from cea_arm_model.cartesian import DEFAULT_ALPHA, plan_cartesian_line

from cea_arm_ros import qos
from cea_arm_ros.messages import JointStateDecoder, to_seconds

from .goals import GoalError, validate_cartesian_goal, validate_joint_goal, validate_start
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


class _PolledGroup(CallbackGroup):
    """A callback group the executor never runs: the node takes its messages itself, when needed."""

    def can_execute(self, entity) -> bool:
        return False

    beginning_execution = can_execute

    def ending_execution(self, entity) -> None:
        pass


def _check_positive(value) -> str:
    return "" if isinstance(value, (int, float)) and math.isfinite(value) and value > 0 else "must be > 0"


def _check_non_negative(value) -> str:
    return "" if isinstance(value, (int, float)) and math.isfinite(value) and value >= 0 else "must be >= 0"


def _check_fraction(value) -> str:
    return "" if isinstance(value, (int, float)) and 0.0 < value <= 1.0 else "must be in (0, 1]"


def _check_frame(value) -> str:
    return "" if isinstance(value, str) and value.strip() == value and value else "must be a non-empty frame name"


def _check_subscribers(value) -> str:
    return "" if isinstance(value, int) and 1 <= value <= 100 else "must be an integer in [1, 100]"


def _check_samples(value) -> str:
    return "" if isinstance(value, int) and 2 <= value <= 12 else "must be an integer in [2, 12]"


#: name -> (default, description, validator returning '' or the reason, read_only)
PARAMETERS = {
    "base_frame": ("base", "Name of frame 0 (the arm's base); cartesian_goal must use it or an empty frame_id.",
                   _check_frame, False),
    "cartesian_speed": (1.0, "Cruise speed of the tool along a Cartesian line [m/s], > 0.", _check_positive, False),
    "sample_period": (0.001, "Sample period of Cartesian lines [s], > 0.", _check_positive, False),
    "joint_sample_period": (0.01, "Spacing of the published samples of a quintic joint move [s], > 0 "
                            "(quintic interpolation between them is exact).", _check_positive, False),
    "avoidance_gain": (float(DEFAULT_ALPHA), "Gain alpha of the null-space joint-limit avoidance on Cartesian "
                       "lines, >= 0 (0 turns it off).", _check_non_negative, False),
    "ramp_time": (0.2, "Time [s] the tool takes to reach cartesian_speed from rest and to stop again, >= 0 "
                  "(0 = the report's velocity step, which no controller can follow).", _check_non_negative, False),
    "path_tolerance": (1e-4, "Largest accepted distance of a Cartesian plan from the straight line [m], > 0.",
                       _check_positive, False),
    "torque_fraction": (0.9, "Joint moves are timed so inverse dynamics stays within this fraction of each "
                        "torque limit, in (0, 1]; the rest is left to the controller's feedback.",
                        _check_fraction, False),
    "start_tolerance": (0.01, "A measured state up to this far outside a joint limit [rad] is clipped onto it "
                        "as a plan's start; further out goals are refused, >= 0.", _check_non_negative, False),
    "tracking_tolerance": (TRACKING_TOLERANCE, "Minimum-time joint moves last long enough that the controller's PD feedback "
                           "(Kp x error; it feeds forward gravity only) produces their dynamic torque with a "
                           "tracking error within this [rad], >= 0 (0 turns the constraint off; requested "
                           "durations are not subject to it).", _check_non_negative, False),
    "control_period": (CONTROL_PERIOD, "Control period [s] of the controller, > 0: the tracking constraint uses its "
                       "default gains, cea_arm_model.design_pd_gains(params, control_period).kp "
                       "(read at start-up).", _check_positive, True),
    "wait_for_subscribers": (1, "A plan is sent once joint_trajectory has this many matched subscriptions "
                             f"(the controller, and e.g. a recorder), waited for up to {CONTROLLER_WAIT:g} s; "
                             "fewer: the goal is refused, saying so.", _check_subscribers, False),
    "inertia_bound_samples": (4, "Grid samples per joint for the inertia bound mu2 that seeds the minimum "
                              "time (read at start-up).", _check_samples, True),
}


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
        samples = PARAMETERS["inertia_bound_samples"][0]
        control_period = PARAMETERS["control_period"][0]
        for name, (default, description, check, read_only) in PARAMETERS.items():
            # dynamic_typing: a wrong type given at start-up is reported and replaced, not fatal.
            descriptor = ParameterDescriptor(description=description, read_only=read_only, dynamic_typing=True)
            value = self.declare_parameter(name, default, descriptor).value
            reason = self._check(name, value)
            if reason:
                # Bad values given at start-up (-p / --params-file) fall back to the default.
                self.get_logger().error(f"parameter {reason}; using the default {default!r}")
                if not read_only:
                    self.set_parameters([Parameter(name, value=default)])
            elif name == "inertia_bound_samples":
                samples = value
            elif name == "control_period":
                control_period = float(value)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        started = time.perf_counter()
        self._mu2, source = inertia_bound(self._params, samples)
        self._tracking_kp = self._controller_kp(control_period)
        self._warm_up()
        self.get_logger().info(f"inertia bound mu2 = {self._mu2:.4f} kg m^2 ({samples} samples per joint, {source}); "
                               f"ready in {time.perf_counter() - started:.2f} s")

        self._q_measured = None
        self._start_speed = 0.0  # max |qdot| of the newest state [rad/s]
        self._joint_names = list(self._params.joint_names)
        self._states = JointStateDecoder(self._joint_names)
        self._trajectory_pub = self.create_publisher(JointTrajectory, "joint_trajectory", qos.JOINT_TRAJECTORY)
        self._status_pub = self.create_publisher(DiagnosticStatus, "planner_status", qos.PLANNER_STATUS)
        # joint_states comes at 1 kHz but only the newest matters, and only when a goal comes:
        # the executor never wakes for it (383 us of CPU per message otherwise, see
        # bench/bench_executors.py); the DDS reader keeps the newest (depth 1), taken
        # serialised and decoded on a goal (_refresh_measured_state). Best effort: the newest
        # state is all it needs, and a reliable reader costs the simulator acknowledgements.
        self._state_sub = self.create_subscription(
            JointState, "joint_states", self._never_called,
            qos.JOINT_STATES_POLLED, raw=True, callback_group=_PolledGroup())
        self.create_subscription(JointTrajectoryPoint, "joint_goal", self._on_joint_goal, qos.JOINT_GOAL)
        self.create_subscription(PointStamped, "cartesian_goal", self._on_cartesian_goal, qos.CARTESIAN_GOAL)

    def _controller_kp(self, control_period: float) -> np.ndarray:
        """The controller's default Kp (6,) [N m/rad] at ``control_period`` [s] (the default
        period if no gains meet the design criteria at that one)."""
        default = PARAMETERS["control_period"][0]
        try:
            kp = np.asarray(design_pd_gains(self._params, control_period).kp, dtype=float)
        except ValueError as err:
            self.get_logger().error(f"parameter control_period={control_period!r}: {err}; "
                                    f"using the default {default!r}")
            control_period = default
            kp = np.asarray(design_pd_gains(self._params, default).kp, dtype=float)
        self.get_logger().info(f"tracking constraint uses the controller's gains at {control_period:g} s: "
                               f"Kp = ({', '.join(f'{v:.0f}' for v in kp)}) N m/rad")
        return kp

    def _warm_up(self) -> None:
        """Plan one small move of each kind, so the model's compiled kernels are loaded
        (or compiled once, then cached on disk) before the first goal arrives."""
        q_mid = np.asarray(self._params.q_mid)
        plan_joint_move(self._params, q_mid, q_mid + 0.01, duration=0.0, mu2=self._mu2, sample_period=0.01)
        x_mid = tool_position(self._params, q_mid)
        plan_cartesian_line(self._params, x_mid + 0.005, q_mid, speed=1.0, sample_period=0.001, ramp_time=0.002)

    # ----- parameters -------------------------------------------------------------------
    @staticmethod
    def _check(name: str, value) -> str:
        """'' if ``value`` suits parameter ``name``, else the reason (naming both)."""
        default, _, check, _ = PARAMETERS[name]
        if isinstance(default, float) and type(value) is int:
            value = float(value)
        if type(value) is not type(default):
            return f"{name}={value!r}: expected a {type(default).__name__}"
        reason = check(value)
        return f"{name}={value!r}: {reason}" if reason else ""

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        for param in parameters:
            if param.name in PARAMETERS:
                reason = self._check(param.name, param.value)
                if reason:
                    return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _value(self, name: str):
        value = self.get_parameter(name).value
        return float(value) if isinstance(PARAMETERS[name][0], float) else value

    # ----- measured state ---------------------------------------------------------------
    @staticmethod
    def _never_called(data: bytes) -> None:
        raise RuntimeError("joint_states is polled: its callback group keeps it out of the executor")

    def _refresh_measured_state(self) -> None:
        """Decode the newest joint_states received since the last goal, if any (a bad one is
        logged and the previous good state stays)."""
        data = None
        with self._state_sub.handle:
            while (taken := self._state_sub.handle.take_message(JointState, True)) is not None:
                data = taken[0]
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
        started = time.perf_counter()
        self._refresh_measured_state()
        try:
            q_goal, duration = validate_joint_goal(
                self._params, msg.positions, to_seconds(msg.time_from_start),
                msg.velocities, msg.accelerations)
            q_start = validate_start(self._params, self._q_measured, self._value("start_tolerance"))
            plan = plan_joint_move(self._params, q_start, q_goal, duration=duration, mu2=self._mu2,
                                   sample_period=self._value("joint_sample_period"),
                                   torque_fraction=self._value("torque_fraction"),
                                   tracking_kp=self._tracking_kp,
                                   tracking_tolerance=self._value("tracking_tolerance"))
            arrays = trajectory_arrays(plan.t, plan.q, plan.qdot, plan.qddot)
        except (GoalError, ValueError) as err:
            self._refuse("joint_goal", err)
            return
        except Exception as err:  # noqa: BLE001 - a goal must never take the node down
            self._refuse("joint_goal", f"planning failed unexpectedly ({type(err).__name__}: {err})")
            return
        planning_time = time.perf_counter() - started
        unsent = self._publish_trajectory(arrays)
        if unsent:
            self._refuse("joint_goal", unsent)
            return
        values = {
            "kind": "joint", "duration": plan.duration, "samples": len(arrays),
            "peak_torque_ratio": float(np.max(plan.torque.ratio)), "requested_duration": plan.requested,
            "report_bound": plan.report_bound, "torque_bound": plan.torque_bound,
            "tracking_bound": plan.tracking_bound, "duration_bound": plan.bound,
            "stretched": str(plan.stretched).lower(), "planning_time": planning_time,
            "start_speed": self._start_speed,
        }
        message = f"joint move planned: {plan.duration:.4f} s, {len(arrays)} samples; {plan.note}" + self._moving_note()
        if plan.stretched or self._moving_note():
            self.get_logger().warn(message)
        else:
            self.get_logger().info(message)
        self._publish_status(DiagnosticStatus.OK, message, values)

    def _on_cartesian_goal(self, msg: PointStamped) -> None:
        started = time.perf_counter()
        self._refresh_measured_state()
        try:
            x_goal = validate_cartesian_goal(self._params, (msg.point.x, msg.point.y, msg.point.z),
                                             msg.header.frame_id, self._value("base_frame"))
            q_start = validate_start(self._params, self._q_measured, self._value("start_tolerance"))
            line = plan_line(self._params, x_goal, q_start, speed=self._value("cartesian_speed"),
                             sample_period=self._value("sample_period"), alpha=self._value("avoidance_gain"),
                             ramp_time=self._value("ramp_time"), path_tolerance=self._value("path_tolerance"))
            plan = line.plan
            arrays = trajectory_arrays(np.asarray(plan.t) - plan.t[0], plan.q, plan.qdot, plan.qddot)
        except (GoalError, ValueError) as err:
            self._refuse("cartesian_goal", err)
            return
        except Exception as err:  # noqa: BLE001 - a goal must never take the node down
            self._refuse("cartesian_goal", f"planning failed unexpectedly ({type(err).__name__}: {err})")
            return
        planning_time = time.perf_counter() - started
        unsent = self._publish_trajectory(arrays)
        if unsent:
            self._refuse("cartesian_goal", unsent)
            return
        values = {
            "kind": "cartesian", "duration": line.duration, "samples": len(arrays),
            "peak_torque_ratio": float(np.max(line.torque.ratio)), "path_error": float(plan.max_path_error),
            "limit_margin": float(np.min(plan.limit_margin)), "length": line.length,
            "planning_time": planning_time, "start_speed": self._start_speed,
        }
        message = (f"Cartesian line planned: {line.length:.4f} m in {line.duration:.4f} s, {len(arrays)} samples, "
                   f"path error {plan.max_path_error * 1e3:.4f} mm" + self._moving_note())
        if self._moving_note():
            self.get_logger().warn(message)
        else:
            self.get_logger().info(message)
        self._publish_status(DiagnosticStatus.OK, message, values)

    def _moving_note(self) -> str:
        if self._start_speed <= MOVING_SPEED:
            return ""
        return (f"; the arm was moving (|qdot| up to {self._start_speed:.3f} rad/s) and the plan starts at rest "
                f"from its measured position")

    # ----- output -----------------------------------------------------------------------
    def _refuse(self, goal: str, err) -> None:
        reason = str(err)
        if not reason.startswith(goal):
            reason = f"{goal}: {reason}"
        self.get_logger().error(f"goal refused: {reason}")
        self._publish_status(DiagnosticStatus.ERROR, reason, {"kind": goal.split("_")[0], "reason": reason})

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
        self._status_pub.publish(status)


def main(args=None):
    # Exit 0 on SIGINT/SIGTERM. Not rclpy's handlers: they shut the context down from another
    # thread, which can hit a message take (RuntimeError, exit 1); nor a raised KeyboardInterrupt,
    # which can fire inside the take too. A signal sets a flag read between two callbacks (a
    # signal does not wake the wait, hence the 0.1 s timeout); a second signal raises.
    import signal

    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signals = []

    def on_signal(signum, frame):
        if signals:
            raise KeyboardInterrupt
        signals.append(signum)

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    node = None
    executor = SingleThreadedExecutor()
    try:
        node = PlannerNode()
        executor.add_node(node)
        while not signals and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()

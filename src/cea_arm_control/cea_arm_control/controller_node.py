"""Node ``cea_arm_controller``: the 1 kHz PD + gravity joint controller.

Once per ``joint_states`` message it evaluates
``Gamma = Kp (q_d - q) + Kd (qdot_d - qdot) + G(q)``, saturates it at ``torque_limits``
and publishes ``effort_commands`` stamped with the state's stamp (so the simulator's
lockstep mode advances) and ``tracking_error`` (position = q_d - q, velocity =
qdot_d - qdot, same stamp). The desired state comes from the newest accepted
``joint_trajectory`` (ros2_control joint_trajectory_controller semantics, see
trajectory_sampler.py); before any trajectory it holds the first measured position.

Time: the controller's time is the stamp of the state it answers (ROS time; the
simulator's time under ``use_sim_time``). A trajectory with a zero ``header.stamp``
starts at the stamp of the first state received after it; a non-zero stamp starts it
at that time (the current motion continues until then).
"""

from __future__ import annotations

import time

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from cea_arm_model import CONTROL_PERIOD, JointOrderError, load_params
from cea_arm_model.polynomial import evaluate_polynomial, hold_coefficients
from cea_arm_ros import qos
from cea_arm_ros.messages import JointStateDecoder, to_ns, to_seconds

from cea_arm_ros import node_main
from cea_arm_ros.parameters import Param, ParameterSpec

from .gains_files import gain_parameters
from .pd_gravity_law import PdGravityLaw, check_limits, gravity_function
from .trajectory_sampler import (
    DesiredState,
    TrajectoryError,
    TrajectorySampler,
    validate_trajectory,
)
from .update_timing import UpdateTimer

#: How often the state watchdog looks at the newest state's age [s] (wall time).
WATCHDOG_PERIOD = 0.01


def parameter_spec(arm) -> ParameterSpec:
    """The controller's parameters (torque limits' default from the model ``arm``)."""
    return ParameterSpec(
        *gain_parameters(),
        Param("torque_limits", list[float], [float(v) for v in arm.torque_limit],
              "Saturation of each joint torque, 6 values > 0 [N m]. Default: the arm's limits tau_max * r_red.",
              validator=check_limits),
        Param("state_timeout", float, 0.2, "Wall time [s] after the newest joint_states message beyond which the "
              "controller logs an error and stops commanding until states resume.", range=(1e-3, 60.0)),
    )


class ControllerNode(Node):
    """PD + gravity controller; see the module docstring for topics and semantics."""

    def __init__(self):
        super().__init__("cea_arm_controller")
        self.arm = load_params()
        self.joint_names = list(self.arm.joint_names)
        values = parameter_spec(self.arm).declare(self, self._on_set_parameters)
        gravity = gravity_function(self.arm)
        self.law = PdGravityLaw(values["kp"], values["kd"], values["torque_limits"], gravity)
        self.state_timeout = values["state_timeout"]

        self._states = JointStateDecoder(self.joint_names)
        self._hold_coeffs: np.ndarray | None = None  # (6, 6) hold polynomial: before any trajectory
        self._out = np.zeros((4, 6))  # torque, q_d - q, qdot_d - qdot, saturated
        self._sampler: TrajectorySampler | None = None
        self._pending = None  # (JointTrajectory, start_ns or 0)
        self._last_state_ns: int | None = None
        self._last_state_wall: float | None = None
        self._stale = False
        self.saturation_counts = np.zeros(6, dtype=np.int64)
        self.updates = 0
        self.compute_times = UpdateTimer(CONTROL_PERIOD)  # state in -> both messages ready (wall)
        self.compute_cpu_times = UpdateTimer(CONTROL_PERIOD)  # the same in this thread's CPU time
        self.callback_times = UpdateTimer(CONTROL_PERIOD)  # the same plus publishing both

        self._command = JointState(name=list(self.joint_names))
        self._error = JointState(name=list(self.joint_names))
        # Both keep RECORDED_HISTORY samples for reliable repair of a lagging recorder (cea_arm_ros.qos).
        self.command_pub = self.create_publisher(JointState, "effort_commands", qos.EFFORT_COMMANDS_WRITER)
        self.error_pub = self.create_publisher(JointState, "tracking_error", qos.TRACKING_ERROR_WRITER)
        # Depth 1: a controller that fell behind answers the newest state, not a backlog
        # (lockstep has one state in flight anyway).
        self.create_subscription(JointState, "joint_states", self._on_state, qos.JOINT_STATES_NEWEST)
        self.create_subscription(JointTrajectory, "joint_trajectory", self._on_trajectory, qos.JOINT_TRAJECTORY)
        self.create_timer(WATCHDOG_PERIOD, self._watchdog, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f"ready: kp={self.law.kp.tolist()} kd={self.law.kd.tolist()} "
            f"torque_limits={self.law.torque_limits.tolist()} state_timeout={self.state_timeout} s, "
            "G(q) from cea_arm_model.gravity_torque")

    # --- parameters -------------------------------------------------------------------------

    def _on_set_parameters(self, values: dict) -> str:
        """Apply run-time changes (each already checked by the spec) together, from the next update."""
        for name in ("kp", "kd", "torque_limits"):
            if name in values:
                setattr(self.law, name, np.asarray(values[name], dtype=float))
        self.state_timeout = values.get("state_timeout", self.state_timeout)
        return ""

    # --- trajectories -------------------------------------------------------------------------

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        """Validate and queue; it takes over on the next state (or at its stamp)."""
        try:
            traj = validate_trajectory(
                msg.joint_names, msg.points,
                [to_seconds(p.time_from_start) for p in msg.points],
                self.joint_names, self.arm.q_min, self.arm.q_max)
        except TrajectoryError as err:
            self.get_logger().error(f"refused trajectory: {err}; the current motion continues")
            return
        start_ns = to_ns(msg.header.stamp)
        self._pending = (traj, start_ns)
        when = "on the next state" if start_ns == 0 else f"at t = {start_ns * 1e-9:.6f} s"
        self.get_logger().info(
            f"accepted trajectory: {len(traj.times)} point{'s' if len(traj.times) != 1 else ''} over {traj.duration:.4f} s, "
            f"{traj.interpolation} interpolation, starting {when}")

    def _desired(self, t_ns: int) -> DesiredState:
        if self._sampler is not None:
            return self._sampler.sample(t_ns)
        return DesiredState(*evaluate_polynomial(self._hold_coeffs, 0.0))

    def _activate_pending(self, t_ns: int) -> None:
        traj, start_ns = self._pending
        if start_ns == 0:
            start_ns = t_ns
        if t_ns < start_ns:
            return
        self._sampler = TrajectorySampler(traj, start_ns, t_ns, self._desired(t_ns))
        self._pending = None

    # --- states ---------------------------------------------------------------------------------

    def _state_arrays(self, msg: JointState):
        """(2, 6) array (q, qdot) in the arm's order, or a reason string when the message is unusable."""
        try:
            state = self._states.arrays(msg, ("position", "velocity"))  # (2, 6)
        except JointOrderError as err:
            return str(err)
        if not np.isfinite(state).all():
            return "position or velocity holds NaN or infinite values"
        return state

    def _on_state(self, msg: JointState) -> None:
        t_start = time.perf_counter_ns()
        cpu_start = time.thread_time_ns()
        parsed = self._state_arrays(msg)
        if isinstance(parsed, str):
            self.get_logger().warn(f"ignored joint_states: {parsed}", throttle_duration_sec=1.0)
            return
        state = parsed
        t_ns = to_ns(msg.header.stamp)
        self._last_state_wall = time.monotonic()
        if self._stale:
            self._stale = False
            self.get_logger().info("joint_states resumed; commanding again")
        if self._last_state_ns is not None and t_ns < self._last_state_ns:
            self.get_logger().warn(
                f"state time went back from {self._last_state_ns * 1e-9:.6f} s to {t_ns * 1e-9:.6f} s; "
                "dropping the trajectory and holding the measured position")
            self._sampler, self._pending, self._hold_coeffs = None, None, None
        self._last_state_ns = t_ns
        if self._hold_coeffs is None and self._sampler is None:
            self._hold_coeffs = hold_coefficients(state[0])
        if self._pending is not None:
            self._activate_pending(t_ns)
        if self._sampler is not None:
            coeffs, t_segment = self._sampler.segment_at(t_ns)
        else:
            coeffs, t_segment = self._hold_coeffs, 0.0
        out = self._out
        n_saturated = self.law.update(state, coeffs, t_segment, out)
        cmd = self._command
        cmd.header.stamp = msg.header.stamp
        cmd.effort = out[0].tolist()
        err = self._error
        err.header.stamp = msg.header.stamp
        err.position = out[1].tolist()
        err.velocity = out[2].tolist()
        t_computed = time.perf_counter_ns()
        cpu_computed = time.thread_time_ns()
        self.command_pub.publish(cmd)
        self.error_pub.publish(err)
        t_published = time.perf_counter_ns()
        self.compute_times.add(t_computed - t_start)
        self.compute_cpu_times.add(cpu_computed - cpu_start)
        self.callback_times.add(t_published - t_start)

        self.updates += 1
        if n_saturated:
            saturated = out[3] > 0
            self.saturation_counts += saturated
            joints = [self.joint_names[j] for j in np.nonzero(saturated)[0]]
            self.get_logger().warn(
                f"torque saturated on {joints} (counts so far {self.saturation_counts.tolist()})",
                throttle_duration_sec=1.0)

    def _watchdog(self) -> None:
        """Wall-time check of the newest state's age."""
        if self._last_state_wall is None or self._stale:
            return
        age = time.monotonic() - self._last_state_wall
        if age > self.state_timeout:
            self._stale = True
            self.get_logger().error(
                f"no joint_states for {age:.3f} s (state_timeout {self.state_timeout} s): "
                "stopped commanding until states resume")

    def summary_lines(self) -> list:
        """What the node logs at shutdown: timing and saturation counts."""
        return [self.compute_times.summary().line("update compute time"),
                self.compute_cpu_times.summary().line("update compute CPU time"),
                self.callback_times.summary().line("update callback time (compute + publishing)"),
                f"updates: {self.updates}; saturated updates per joint: {self.saturation_counts.tolist()}"]

    def destroy_node(self):
        for line in self.summary_lines():
            self.get_logger().info(line)
        return super().destroy_node()


def main(args=None):
    # EventsExecutor: C++ dispatch of the 1 kHz joint_states, 0.28x the CPU per message of
    # SingleThreadedExecutor (bench/bench_executors.py).
    node_main.init(args)
    return node_main.run(ControllerNode, "cea_arm_controller", events=True)


if __name__ == "__main__":
    main()

"""Node ``cea_arm_controller``: the 1 kHz joint controller (PD + gravity or computed torque).

Once per ``joint_states`` message it evaluates its ``law``: the report's
``Gamma = Kp (q_d - q) + Kd (qdot_d - qdot) + G(q)`` (``pd_gravity``, the default) or
``A(q) (qddot_d + Kp e + Kd edot) + C(q, qdot) + G(q) + Fv qdot`` (``computed_torque``, the
trajectory's accelerations fed forward through the controller's nominal model); saturates it at ``torque_limits``
and publishes ``effort_commands`` stamped with the state's stamp (so the simulator's
lockstep mode advances) and ``tracking_error`` (position = q_d - q, velocity =
qdot_d - qdot, same stamp). The desired state comes from the newest accepted
``joint_trajectory`` (ros2_control joint_trajectory_controller semantics, see
trajectory_sampler.py); before any trajectory it holds the first measured position.

Time: the controller's time is the stamp of the state it answers (ROS time; the
simulator's time under ``use_sim_time``). A trajectory with a zero ``header.stamp``
starts at the stamp of the first state received after the intake thread has built it; a
non-zero stamp starts it at that time (the current motion continues until then). One that
has entirely ended before it arrives (stamp + last time_from_start before the newest
state's stamp) is refused, as ros2_control's joint_trajectory_controller does. One that
takes over after its start (its stamp passed before the intake handed it over) is sampled
where it is by then, unless that makes the set-point jump more than
``late_start_tolerance`` on a joint: then it is refused when it would take over
(``trajectory_sampler.check_late_start``), and the current motion continues.
One with no points is a stop: at the next state the motion (and any pending trajectory) is
dropped and the position measured in that state is held (logged ``empty trajectory: stopped``).

Health goes to ``/diagnostics`` every second (``cea_arm_ros.diagnostics``, ``_fill_diagnostics``).

One commander per arm (as ros2_control's failed activation of a second controller claiming
the same command interfaces): at its first ``joint_states`` the controller looks at the
writers of its ``effort_commands`` in the graph; if another one is there (another controller,
or any node) it does not command: it logs the reason and stays passive (no ``effort_commands``,
no ``tracking_error``, trajectories refused, ERROR on ``/diagnostics``) until restarted, or
with ``--exit-on-conflict`` it exits with status 1. A writer that appears later is warned
about once: the simulator applies one writer's commands at a time, the first accepted.

Trajectory intake is off the control path: ``joint_trajectory`` is received by a node of
its own in this process, ``<name>_trajectory_intake``, on a DDS participant whose threads
run at niceness 19 (``cea_arm_ros.polled.SideSubscription``: an 18 MB trajectory's
fragments are not reassembled on the thread that delivers ``joint_states``); the executor
never takes it. The ``trajectory_intake`` thread takes it as CDR bytes with the GIL
released (``cea_arm_ros.polled.SerializedTaker``), reads it into arrays without building
per-point Python objects (``cea_arm_ros.trajectory_cdr``) and validates it
(``trajectory_sampler.validate_arrays``); the result is swapped in between two updates, and
the loop builds each segment from its two points when it reaches it. So however long a
trajectory (up to ``max_trajectory_points`` / ``max_trajectory_bytes``, beyond which it is
refused), the executor's thread keeps answering ``joint_states``.

``~/follow_joint_trajectory`` (control_msgs FollowJointTrajectory, JTC's action) is served on
the intake node by a thread of its own (``trajectory_action``): its goals take the same path
(``_read_trajectory``, ``_queue``), and each update checks the active goal's tolerances.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from typing import NamedTuple

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from cea_arm_model import CONTROL_PERIOD, TRACKING_TOLERANCE, JointOrderError, load_params
from cea_arm_model.polynomial import evaluate_polynomial, hold_coefficients
from cea_arm_model.simulation import MODES
from cea_arm_ros import qos, realtime
from cea_arm_ros.graph import endpoint_node
from cea_arm_ros.messages import JointStateDecoder, to_ns
from cea_arm_ros.polled import SerializedTaker, SideSubscription, SubscriptionWait
from cea_arm_ros.realtime import realtime_parameters, settings_from
from cea_arm_ros.trajectory_cdr import TooManyPoints, TrajectoryCdrError, decode_joint_trajectory

from cea_arm_ros import node_main
from cea_arm_ros.control_parameters import gain_parameters
from cea_arm_ros.controller_names import NODE_NAME, TRAJECTORY_INTAKE_SUFFIX
from cea_arm_ros.diagnostics import ERROR, WARN, Diagnostics, Threshold, threshold_parameters
from cea_arm_ros.parameters import Param, ParameterSpec, one_of
from cea_arm_model.control_law import check_limits, make_law

from .controller_state import ControllerStatePublisher
from .trajectory_action import ABORTED, CANCELED, Result, TrajectoryAction, action_parameters
from .trajectory_sampler import (
    DesiredState,
    StaleTrajectory,
    TrajectoryError,
    TrajectorySampler,
    check_late_start,
    validate_arrays,
    validate_trajectory,
)
from .update_timing import UpdateTimer

#: How often the state watchdog looks at the newest state's age [s] (wall time).
WATCHDOG_PERIOD = 0.01
#: Command-line option: exit with status 1 instead of staying passive when another writer commands the arm.
EXIT_ON_CONFLICT = "--exit-on-conflict"
#: How a writer on effort_commands whose node the graph does not know yet is named in the logs.
UNKNOWN_WRITER = "a writer whose node is not known yet"
#: /diagnostics thresholds (parameters diagnostics.<key>.warn / .error), over the last period;
#: the update times' only in realtime mode (DEADLINE_KEYS): lockstep has no deadline.
THRESHOLDS = (
    Threshold("update_time_p99", 0.5, 1.0, "the 99th percentile of the update time (state in, both messages "
              "published) over the last period [ms]"),
    Threshold("update_time_max", 1.0, 0, "the longest update time over the last period [ms]"),
    Threshold("saturations", 1, 0, "the number of updates with a saturated joint in the last period"),
    Threshold("tracking_error", 0.05, 0.5, "the largest |q_d - q| of any joint over the last period [rad]"),
)
#: The thresholds that judge the update time against the 1 ms period.
DEADLINE_KEYS = ("update_time_p99", "update_time_max")
#: Longest wait [s] of the trajectory intake thread between two looks at its stop flag (wall time).
INTAKE_WAIT = 0.1
#: What the intake queues for a joint_trajectory with no points: stop and hold (see _stop_and_hold).
STOP = "stop"


class Pending(NamedTuple):
    """A trajectory read and checked off the control thread, waiting to take over (``_queue``)."""

    trajectory: object  #: its ValidatedTrajectory, or STOP (a message with no points)
    start_ns: int  #: its start stamp [ns]; 0: at the next state
    goal: object = None  #: the ActiveGoal it follows (the action), None for a joint_trajectory message


class UnusableState(ValueError):
    """A joint_states message the law cannot use; the message says why."""
#: The process's GIL switch interval [s] (Python's default 5 ms): while the intake thread
#: works, the executor's thread gets the GIL back within this, not after up to 5 ms.
SWITCH_INTERVAL = 1e-4
#: Niceness added to the intake thread (Linux schedules threads): on a busy machine the CPU
#: goes to the control thread and the simulator first, the intake takes what is left.
INTAKE_NICE = 10
#: Niceness of the Fast DDS threads of the trajectory's own participant (``SideSubscription``):
#: reassembling an 18 MB trajectory must not take the CPU from the loop or the simulator.
INTAKE_DDS_NICENESS = 19


def parameter_spec(arm) -> ParameterSpec:
    """The controller's parameters (torque limits' default from the model ``arm``)."""
    return ParameterSpec(
        *gain_parameters(),
        Param("torque_limits", list[float], [float(v) for v in arm.torque_limit],
              "Saturation of each joint torque, 6 values > 0 [N m]. Default: the arm's limits tau_max * r_red.",
              validator=check_limits),
        Param("state_timeout", float, 0.2, "Wall time [s] after the newest joint_states message beyond which the "
              "controller logs an error in realtime mode, a warning in lockstep (no deadline there: the simulator "
              "is paused or slow), an info line if joint_states has no publisher any more (the simulator "
              "stopped), and stops commanding until states resume.", range=(1e-3, 60.0)),
        Param("mode", str, "lockstep", "The simulator's pacing: 'lockstep' (no deadline: the update times go to "
              "/diagnostics without a level) or 'realtime' (each state must be answered within the period: the "
              "update times are judged by diagnostics.update_time_*); the stack's launch file passes its mode.",
              read_only=True, validator=one_of(MODES)),
        *threshold_parameters(THRESHOLDS),
        Param("max_trajectory_points", int, 200_000, "A joint_trajectory with more points is refused (its segments "
              "take about 300 bytes of memory per point) [points]", range=(1, 10_000_000)),
        *realtime_parameters("the control thread (the executor's, which answers joint_states; the trajectory "
                             "intake and DDS threads stay on the normal scheduler); 0 by default, see the README",
                             deadlines=False, priority=0, lock_memory=False),
        Param("max_trajectory_bytes", int, 64_000_000, "A joint_trajectory whose serialized size is larger is "
              "refused before it is read [bytes] (a 6-joint point with positions, velocities and accelerations "
              "is 176 to 184 bytes)", range=(64, 2_000_000_000)),
        Param("controller_state_rate", float, 50.0, "Rate of ~/controller_state (control_msgs/"
              "JointTrajectoryControllerState: reference, feedback, error, output), in simulated time: a state "
              "is published with the first update at or after each 1/rate step of the state stamps; 0: not "
              "published [Hz]", range=(0.0, 1000.0), read_only=True),
        Param("late_start_tolerance", float, TRACKING_TOLERANCE, "A trajectory taking over after its start time "
              "(a non-zero header.stamp that passed before it was handed over) is refused if its set-point then "
              "lies further than this from the current one on a joint: the part of the motion it would skip, "
              "which the law would have to catch up at once [rad]. Default: the 0.05 rad tracking criterion",
              range=(0.0, 10.0)),
        *action_parameters(arm.joint_names),
    )


class ControllerNode(Node):
    """The joint controller; see the module docstring for topics and semantics."""

    def __init__(self, exit_on_conflict: bool = False):
        super().__init__(NODE_NAME)
        self.exit_on_conflict = exit_on_conflict
        self.passive_reason: str | None = None  # why this controller does not command (another writer does)
        self._writers_checked = False  # the graph looked at, at the first state
        self._writers_seen = 1  # effort_commands writers counted by the watchdog (this one included)
        self.stopped = Future()  # done: node_main.run ends the process with exit_status
        self.exit_status = 0
        self.arm = load_params()
        self.joint_names = list(self.arm.joint_names)
        values = parameter_spec(self.arm).declare(self, self._on_set_parameters)
        self.law = make_law(values["law"], self.arm, values)
        self.state_timeout = values["state_timeout"]
        self.mode = values["mode"]
        self.max_trajectory_points = values["max_trajectory_points"]
        self.max_trajectory_bytes = values["max_trajectory_bytes"]
        self.late_start_tolerance = values["late_start_tolerance"]
        rate = values["controller_state_rate"]
        self._state_step_ns = int(round(1e9 / rate)) if rate > 0 else 0
        self._next_controller_state_ns: int | None = None

        self._states = JointStateDecoder(self.joint_names)
        self._hold_coeffs: np.ndarray | None = None  # (6, 6) hold polynomial: before any trajectory
        self._out = np.zeros((4, 6))  # torque, q_d - q, qdot_d - qdot, saturated
        self._sampler: TrajectorySampler | None = None
        # Set by the intake and action threads (_queue), claimed by the control thread.
        self._pending: Pending | None = None
        self._goal = None  # the ActiveGoal whose trajectory is followed (control thread only)
        self._pending_lock = threading.Lock()  # held only to swap _pending
        # Samplers replaced on the control thread, freed by the intake thread: releasing a long
        # trajectory's arrays (tens of MB) is not work for the 1 kHz loop.
        self._retired: list = []
        self._last_state_ns: int | None = None
        self._last_state_wall: float | None = None
        self._stale = False
        self.saturation_counts = np.zeros(6, dtype=np.int64)
        self.saturated_updates = 0
        self.updates = 0
        self.stops = 0  # empty trajectories that took effect
        self.max_error = 0.0  # largest |q_d - q| since the last /diagnostics [rad]
        self._reported_updates = 0  # callback_times count at the last /diagnostics
        self.compute_times = UpdateTimer(CONTROL_PERIOD)  # state in -> both messages ready (wall)
        self.compute_cpu_times = UpdateTimer(CONTROL_PERIOD)  # the same in this thread's CPU time
        self.callback_times = UpdateTimer(CONTROL_PERIOD)  # the same plus publishing both

        self._command = JointState(name=list(self.joint_names))
        self._error = JointState(name=list(self.joint_names))
        # Both keep RECORDED_HISTORY samples for reliable repair of a lagging recorder (cea_arm_ros.qos).
        self.command_pub = self.create_publisher(JointState, "effort_commands", qos.EFFORT_COMMANDS_WRITER)
        self.error_pub = self.create_publisher(JointState, "tracking_error", qos.TRACKING_ERROR_WRITER)
        # Built and published by a thread of its own (controller_state), off the control thread.
        self.controller_state = ControllerStatePublisher(self, self.joint_names) if self._state_step_ns else None
        # Depth 1: a controller that fell behind answers the newest state, not a backlog
        # (lockstep has one state in flight anyway).
        self._state_sub = self.create_subscription(JointState, "joint_states", self._on_state, qos.JOINT_STATES_NEWEST)
        # Taken by the intake thread only, never by the executor (a raw take of 18 MB holds the
        # GIL for tens of ms; rclpy's deserialisation of 100,000 points for seconds), and
        # received on a participant of its own at low priority, so that reassembling a long
        # trajectory's fragments does not hold up joint_states in this participant.
        self._trajectory_side = SideSubscription(self, JointTrajectory, "joint_trajectory", qos.JOINT_TRAJECTORY,
                                                 suffix=TRAJECTORY_INTAKE_SUFFIX, niceness=INTAKE_DDS_NICENESS)
        self._trajectory_sub = self._trajectory_side.subscription
        self.get_logger().info(self._trajectory_side.report)
        # ~/follow_joint_trajectory on the same side node, served by a thread of its own.
        self.action = TrajectoryAction(self, self._trajectory_side.node, values)
        self.get_logger().info(f"{self.action.name} (control_msgs/action/FollowJointTrajectory) is served by "
                               f"{self._trajectory_side.node_name} on its own thread")
        self.create_timer(WATCHDOG_PERIOD, self._watchdog, clock=Clock(clock_type=ClockType.STEADY_TIME))
        model = ("A, C, G, friction from cea_arm_model (nominal), qddot_d fed forward"
                 if self.law.name == "computed_torque" else "G(q) from cea_arm_model.gravity_torque")
        self.health = Diagnostics(self, "control", self._fill_diagnostics, THRESHOLDS)
        self._intake_running = True
        sys.setswitchinterval(SWITCH_INTERVAL)
        self._intake = threading.Thread(target=self._intake_loop, name="trajectory_intake", daemon=True)
        self._intake.start()
        # This thread runs the executor (node_main.run), so the state callbacks. Set after the
        # intake thread and the DDS threads exist: they keep the normal scheduler (a thread
        # inherits its creator's).
        self.realtime = realtime.apply_to_current_thread(settings_from(values, whole_process=False))
        for line in self.realtime.report:
            self.get_logger().info("control thread: " + line)
        self.get_logger().info(
            f"ready: law={self.law.name} kp={self.law.kp.tolist()} kd={self.law.kd.tolist()} "
            f"torque_limits={self.law.torque_limits.tolist()} state_timeout={self.state_timeout} s, {model}")

    # --- parameters -------------------------------------------------------------------------

    def _on_set_parameters(self, values: dict) -> str:
        """Apply run-time changes (each already checked by the spec) together, from the next update."""
        prefix = "computed_torque_" if self.law.name == "computed_torque" else ""
        for name, attr in ((prefix + "kp", "kp"), (prefix + "kd", "kd"), ("torque_limits", "torque_limits")):
            if name in values:
                setattr(self.law, attr, np.asarray(values[name], dtype=float))
        self.state_timeout = values.get("state_timeout", self.state_timeout)
        self.max_trajectory_points = values.get("max_trajectory_points", self.max_trajectory_points)
        self.max_trajectory_bytes = values.get("max_trajectory_bytes", self.max_trajectory_bytes)
        self.late_start_tolerance = values.get("late_start_tolerance", self.late_start_tolerance)
        self.action.set_parameters(values)
        return ""

    # --- trajectories -------------------------------------------------------------------------

    def _intake_loop(self) -> None:
        """Thread ``trajectory_intake``: take each joint_trajectory (GIL released), read, check, queue."""
        taker = SerializedTaker(self._trajectory_sub)
        waiter = SubscriptionWait(self._trajectory_sub, self._trajectory_side.node.context)
        try:
            tid = threading.get_native_id()
            os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + INTAKE_NICE))
        except (AttributeError, OSError) as err:  # not Linux, or not allowed: same priority as the loop
            self.get_logger().info(f"trajectory intake thread keeps the process's priority ({err})")
        try:
            while self._intake_running and self.context.ok():
                self._retired.clear()
                try:
                    waiter.wait(INTAKE_WAIT)
                    item = taker.take()
                except RuntimeError as err:
                    if not self.context.ok():  # shutting down under the wait or take
                        break
                    self.get_logger().error(f"joint_trajectory take failed: {err}", throttle_duration_sec=1.0)
                    time.sleep(INTAKE_WAIT)
                    continue
                if item is None:
                    continue
                waiter.took()
                try:
                    self._on_trajectory(item[0])
                except Exception as err:  # a bug must not end the intake: log it, keep taking
                    self.get_logger().error(f"trajectory intake failed: {type(err).__name__}: {err}")
        finally:
            waiter.close()
            taker.close()

    def _on_trajectory(self, data) -> None:
        """Read, validate and queue one serialized JointTrajectory ``data`` (uint8 array);
        it takes over on the next state (or at its stamp). Refusals are logged with the reason."""
        if self.passive_reason is not None:
            self.get_logger().error(f"refused trajectory: this controller is passive: {self.passive_reason}")
            return
        t0 = time.perf_counter()
        try:
            pending = self._read_trajectory(data)
        except TrajectoryError as err:
            self.get_logger().error(f"refused trajectory: {err}; the current motion continues")
            return
        traj, start_ns = pending.trajectory, pending.start_ns
        self._queue(pending, "an empty joint_trajectory message" if traj is STOP else "a joint_trajectory message")
        if traj is STOP:  # logged when it takes effect, with the position held
            return
        when = "on the next state" if start_ns == 0 else f"at t = {start_ns * 1e-9:.6f} s"
        self.get_logger().info(
            f"accepted trajectory: {len(traj.times)} point{'s' if len(traj.times) != 1 else ''} over {traj.duration:.4f} s, "
            f"{traj.interpolation} interpolation, starting {when} (read, checked and built in "
            f"{(time.perf_counter() - t0) * 1e3:.1f} ms off the control thread)")

    def _queue(self, entry: Pending, by: str) -> None:
        """Make ``entry`` the pending trajectory (intake and action threads); a goal it displaces
        before that one took over is aborted, saying ``by`` what."""
        with self._pending_lock:
            displaced, self._pending = self._pending, entry
        if displaced is not None and displaced.goal is not None:
            displaced.goal.finish(ABORTED, Result.INVALID_GOAL, f"preempted by {by} before it took over")

    def _cancel(self, goal) -> None:
        """Cancel ``goal`` (action thread): dropped if still pending, else the control thread
        holds the measured position at its next state (``_on_state``)."""
        with self._pending_lock:
            if self._pending is not None and self._pending.goal is goal:
                self._pending = None
                goal.finish(CANCELED, Result.SUCCESSFUL, "canceled before it took over; the current motion continues")
                return
        goal.finish(CANCELED, Result.SUCCESSFUL, "canceled; the arm holds the position measured at the next state",
                    hold=True)

    def _read_trajectory(self, data) -> Pending:
        """The trajectory of the CDR bytes ``data`` read and checked (no goal yet); TrajectoryError
        saying why when it is refused."""
        if data.size > self.max_trajectory_bytes:
            raise TrajectoryError(f"{data.size} bytes serialized, more than max_trajectory_bytes "
                                  f"({self.max_trajectory_bytes})")
        try:
            msg = decode_joint_trajectory(data, max_points=self.max_trajectory_points)
        except TooManyPoints as err:
            raise TrajectoryError(f"{err.n_points} points, more than max_trajectory_points ({err.limit})") from err
        except TrajectoryCdrError as err:
            raise TrajectoryError(f"unreadable message: {err}") from err
        if msg.n_points == 0:  # a stop, whatever its names and stamp (JTC's topic semantics in ROS 1)
            return Pending(STOP, 0)
        times = msg.times_ns / 1e9
        if msg.uniform:
            f = msg.fields
            traj = validate_arrays(msg.joint_names, times, f["positions"], f["velocities"], f["accelerations"],
                                   self.joint_names, self.arm.q_min, self.arm.q_max)
        else:
            traj = validate_trajectory(msg.joint_names, msg.points, times, self.joint_names,
                                       self.arm.q_min, self.arm.q_max)
        start_ns = msg.stamp_ns
        now_ns = self._last_state_ns
        if start_ns != 0 and now_ns is not None and start_ns + int(msg.times_ns[-1]) < now_ns:
            raise StaleTrajectory(
                f"it ended before it arrived: start {start_ns * 1e-9:.6f} s + last time_from_start "
                f"{msg.times_ns[-1] * 1e-9:.6f} s = {(start_ns + int(msg.times_ns[-1])) * 1e-9:.6f} s is before "
                f"the controller's time {now_ns * 1e-9:.6f} s (the newest joint_states stamp)")
        return Pending(traj, start_ns)

    def _desired(self, t_ns: int) -> DesiredState:
        if self._sampler is not None:
            return self._sampler.sample(t_ns)
        return DesiredState(*evaluate_polynomial(self._hold_coeffs, 0.0))

    def _stop_and_hold(self, pending: Pending, q: np.ndarray, t_ns: int) -> None:
        """The empty trajectory ``pending`` (the ``_pending`` entry read by the caller) taking
        effect at the state (``q``, ``t_ns``): drop the motion, hold ``q``."""
        with self._pending_lock:
            if self._pending is not pending:  # a newer one came meanwhile: it goes next
                return
            self._pending = None
        self._hold(q)
        self._end_goal("stopped by an empty joint_trajectory message; the arm holds its position")
        self.stops += 1
        self.get_logger().info(
            f"empty trajectory: stopped at t = {t_ns * 1e-9:.6f} s, holding the measured position "
            f"{np.round(q, 6).tolist()} rad")

    def _activate_pending(self, pending: Pending, t_ns: int) -> None:
        """The pending trajectory ``pending`` (the ``_pending`` entry read by the caller) takes over
        at ``t_ns`` if its start has come; refused (logged) if it starts late with a set-point jump
        past ``late_start_tolerance``."""
        traj, start_ns, goal = pending
        if start_ns == 0:
            start_ns = t_ns
        if t_ns < start_ns:
            return
        with self._pending_lock:
            if self._pending is not pending:  # a newer one came meanwhile: it goes next
                return
            self._pending = None
        current = self._desired(t_ns)
        try:
            at_start = self._desired(start_ns) if start_ns < t_ns else current
            check_late_start(traj, start_ns, t_ns, at_start, current, self.late_start_tolerance, self.joint_names)
        except TrajectoryError as err:
            self.get_logger().error(f"refused trajectory: {err}; the current motion continues")
            self._retired.append(traj)
            if goal is not None:
                goal.finish(ABORTED, Result.OLD_HEADER_TIMESTAMP, f"refused when it would take over: {err}")
        else:
            self._retired.append(self._sampler)
            self._sampler = TrajectorySampler(traj, start_ns, t_ns, current)
            self._end_goal(f"preempted by goal {goal.name}" if goal is not None
                           else "preempted by a joint_trajectory message")
            if goal is not None:
                goal.end_ns = self._sampler.end_ns
                self._goal = goal

    def _hold(self, q: np.ndarray) -> None:
        """Drop the motion and hold ``q`` from the next update (control thread)."""
        self._retired.append(self._sampler)
        self._sampler, self._hold_coeffs = None, hold_coefficients(q)

    def _end_goal(self, why: str) -> None:
        """The goal being followed (if any) ends, aborted, because ``why`` (control thread)."""
        goal, self._goal = self._goal, None
        if goal is not None:
            goal.finish(ABORTED, Result.INVALID_GOAL, why)

    # --- states ---------------------------------------------------------------------------------

    def _state_arrays(self, msg: JointState) -> np.ndarray:
        """(2, 6) array (q, qdot) in the arm's order; UnusableState saying why the message is unusable."""
        try:
            state = self._states.arrays(msg, ("position", "velocity"))  # (2, 6)
        except JointOrderError as err:
            raise UnusableState(str(err)) from None
        if not np.isfinite(state).all():
            raise UnusableState("position or velocity holds NaN or infinite values")
        return state

    def _on_state(self, msg: JointState) -> None:
        if self.passive_reason is not None or (not self._writers_checked and self._another_commander()):
            return
        t_start = time.perf_counter_ns()
        cpu_start = time.thread_time_ns()
        try:
            state = self._state_arrays(msg)
        except UnusableState as err:
            self.get_logger().warn(f"ignored joint_states: {err}", throttle_duration_sec=1.0)
            return
        t_ns = to_ns(msg.header.stamp)
        self._last_state_wall = time.monotonic()
        if self._stale:
            self._stale = False
            self.get_logger().info("joint_states resumed; commanding again")
        if self._last_state_ns is not None and t_ns < self._last_state_ns:
            self.get_logger().warn(
                f"state time went back from {self._last_state_ns * 1e-9:.6f} s to {t_ns * 1e-9:.6f} s; "
                "dropping the trajectory and holding the measured position")
            with self._pending_lock:
                pending, self._pending = self._pending, None
            self._retired.append((self._sampler, pending))
            self._sampler, self._hold_coeffs = None, None
            why = "the state time went back; the arm holds its measured position"
            self._end_goal(why)
            if pending is not None and pending.goal is not None:
                pending.goal.finish(ABORTED, Result.INVALID_GOAL, why)
        self._last_state_ns = t_ns
        if self._hold_coeffs is None and self._sampler is None:
            self._hold_coeffs = hold_coefficients(state[0])
        pending = self._pending
        if pending is not None:
            if pending.trajectory is STOP:
                self._stop_and_hold(pending, state[0], t_ns)
            else:
                self._activate_pending(pending, t_ns)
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
        worst = max(map(abs, err.position))
        if worst > self.max_error:
            self.max_error = worst
        err.velocity = out[2].tolist()
        t_computed = time.perf_counter_ns()
        cpu_computed = time.thread_time_ns()
        self.command_pub.publish(cmd)
        self.error_pub.publish(err)
        t_published = time.perf_counter_ns()
        if self.controller_state is not None:
            self._controller_state_due(t_ns, state, out, coeffs, t_segment)
        goal = self._goal
        if goal is not None:  # after publishing: a cheap check, the action thread reports
            if goal.outcome is not None:  # decided elsewhere (a cancel)
                self._goal = None
                if goal.hold:
                    self._hold(state[0])
            elif goal.check(t_ns, state, out[1:3], self.joint_names):
                self._goal = None
                self._hold(state[0])
            elif goal.outcome is not None:  # succeeded: the last point is held by the sampler
                self._goal = None
        self.realtime.after_deadline_work(time.monotonic())  # a GC pass, if due, once both are out
        self.compute_times.add(t_computed - t_start)
        self.compute_cpu_times.add(cpu_computed - cpu_start)
        self.callback_times.add(t_published - t_start)

        self.updates += 1
        if n_saturated:
            self.saturated_updates += 1
            saturated = out[3] > 0
            self.saturation_counts += saturated
            joints = [self.joint_names[j] for j in np.nonzero(saturated)[0]]
            self.get_logger().warn(
                f"torque saturated on {joints} (counts so far {self.saturation_counts.tolist()})",
                throttle_duration_sec=1.0)

    def _controller_state_due(self, t_ns: int, state: np.ndarray, out: np.ndarray, coeffs: np.ndarray,
                              t_segment: float) -> None:
        """~/controller_state at ``controller_state_rate`` of simulated time: this update's numbers
        to its publisher (``controller_state.ControllerStatePublisher``) at the first update at or
        after each step. ``coeffs``, ``t_segment``: the segment this update's law evaluated."""
        if self._next_controller_state_ns is not None and t_ns < self._next_controller_state_ns:
            return
        step = self._state_step_ns
        self._next_controller_state_ns = (t_ns // step + 1) * step
        self.controller_state.put(t_ns, state, out, coeffs, t_segment)

    # --- one commander per arm ------------------------------------------------------------------

    def _other_writers(self) -> list:
        """The nodes besides this one (fully qualified names) with a writer on this controller's
        effort_commands; a node of this one's name counted once per writer beyond its own; a writer
        whose node the graph does not know yet (discovery under way) as ``UNKNOWN_WRITER``."""
        me = self.get_fully_qualified_name()
        names = [endpoint_node(i) or UNKNOWN_WRITER
                 for i in self.get_publishers_info_by_topic(self.command_pub.topic_name)]
        others = [n for n in names if n != me]
        return others + [f"{me} (another node of this name)"] * max(0, names.count(me) - 1)

    def _conflict(self, others: list) -> str:
        """Why this controller does not command: the other writers ``others`` on effort_commands."""
        return (f"another writer commands this arm: {', '.join(others)} publishes "
                f"{self.command_pub.topic_name} (one commander per arm)")

    def _name_unknown_writers(self) -> None:
        """While passive because of a writer whose node was not known yet: once the graph knows
        every writer's node, say which they are (logged once)."""
        others = self._other_writers()
        if others and UNKNOWN_WRITER not in others:
            self.passive_reason = self._conflict(others)
            self.get_logger().error(f"not commanding: {self.passive_reason}")

    def _another_commander(self) -> bool:
        """At the first state: does another writer command this arm? Then this controller does not
        (logged; passive, or the process stops with status 1 under --exit-on-conflict)."""
        self._writers_checked = True
        others = self._other_writers()
        self._writers_seen = 1 + len(others)
        if not others:
            return False
        self.passive_reason = self._conflict(others)
        if self.exit_on_conflict:
            self.get_logger().fatal(f"cannot command: {self.passive_reason}; exiting ({EXIT_ON_CONFLICT})")
            self.exit_status = 1
            self.stopped.set_result(True)
        else:
            self.get_logger().error(f"not commanding: {self.passive_reason}; passive (no effort_commands) until "
                                    f"restarted once the other writer is gone, or run with {EXIT_ON_CONFLICT} to "
                                    "exit instead")
        with self._pending_lock:  # a goal queued before the first state will not be followed
            pending, self._pending = self._pending, None
        if pending is not None and pending.goal is not None:
            pending.goal.finish(ABORTED, Result.INVALID_GOAL, f"this controller is passive: {self.passive_reason}")
        return True

    def _watch_writers(self) -> None:
        """While commanding: one warning for each writer that appears on effort_commands later."""
        count = self.count_publishers(self.command_pub.topic_name)
        if count > self._writers_seen:
            self.get_logger().warning(
                f"another writer on {self.command_pub.topic_name}: {', '.join(self._other_writers())}; the "
                "simulator applies one writer's commands at a time (the first accepted), the others are refused")
        self._writers_seen = count

    def _watchdog(self) -> None:
        """Wall-time check of the newest state's age (none before the first state: waiting for the
        simulator is no fault). States lost while their publisher is there: an error; gone with
        their publisher (the simulator stopped, e.g. at the end of a run): an info line. While
        commanding, a writer appearing on effort_commands is warned about."""
        if self._writers_checked and self.passive_reason is None:
            self._watch_writers()
        elif self.passive_reason is not None and UNKNOWN_WRITER in self.passive_reason and not self.exit_on_conflict:
            self._name_unknown_writers()
        if self._last_state_wall is None or self._stale:
            return
        age = time.monotonic() - self._last_state_wall
        if age > self.state_timeout:
            self._stale = True
            if self._state_sub.get_publisher_count() == 0:
                self.get_logger().info(
                    f"no joint_states for {age:.3f} s and no publisher of it any more (the simulator stopped): "
                    "stopped commanding until states resume")
            elif self.mode == "lockstep":  # no deadline: a slow or paused simulator, not a lost arm
                self.get_logger().warning(
                    f"no joint_states for {age:.3f} s (state_timeout {self.state_timeout} s; lockstep: the "
                    "simulator is paused or slow): stopped commanding until states resume")
            else:
                self.get_logger().error(
                    f"no joint_states for {age:.3f} s (state_timeout {self.state_timeout} s): "
                    "stopped commanding until states resume")

    def _fill_diagnostics(self, status) -> None:
        """/diagnostics: update times over the last period [ms], saturations, state, trajectory, error."""
        timing = self.callback_times.summary(since=self._reported_updates)
        self._reported_updates = self.callback_times.count
        status.counter("updates", self.updates)
        status.add("passive", self.passive_reason is not None)
        if self.passive_reason is not None:
            status.flag(ERROR, f"passive: {self.passive_reason}")
        status.add("update_time_p50", timing.p50 * 1e3)
        deadline = self.mode == "realtime"
        status.add("update_time_p99", timing.p99 * 1e3, "update_time_p99" if deadline else None)
        status.add("update_time_max", timing.max * 1e3, "update_time_max" if deadline else None)
        status.counter("saturations", self.saturated_updates, "saturations")
        for name, count in zip(self.joint_names, self.saturation_counts.tolist()):
            status.add(f"saturations.{name}", count)
        age = time.monotonic() - self._last_state_wall if self._last_state_wall is not None else float("nan")
        status.add("state_age", age)
        status.add("stale_state", self._stale)
        if self._stale and self._state_sub.get_publisher_count() == 0:
            status.flag(WARN, f"no joint_states for {age:.3f} s: no publisher (the simulator stopped)")
        elif self._stale:
            status.flag(WARN if self.mode == "lockstep" else ERROR,
                        f"no joint_states for {age:.3f} s (state_timeout {self.state_timeout} s)")
        status.add("active_trajectory", self._sampler is not None)
        status.add("pending_trajectory", self._pending is not None)
        status.add("active_goal", self._goal is not None)
        status.counter("stops", self.stops)
        status.add("max_tracking_error", self.max_error, "tracking_error")
        self.max_error = 0.0

    def summary_lines(self) -> list:
        """What the node logs at shutdown: timing and saturation counts."""
        return [self.compute_times.summary().line("update compute time"),
                self.compute_cpu_times.summary().line("update compute CPU time"),
                self.callback_times.summary().line("update callback time (compute + publishing)"),
                f"updates: {self.updates}; saturated updates per joint: {self.saturation_counts.tolist()}"]

    def destroy_node(self):
        self.realtime.close()
        self.action.close()
        if self.controller_state is not None:
            self.controller_state.close()
        self._intake_running = False
        self._intake.join(timeout=2.0)
        if not self._intake.is_alive():
            self._trajectory_side.close()
        for line in self.summary_lines():
            self.get_logger().info(line)
        return super().destroy_node()


def main(args=None):
    # EventsExecutor: C++ dispatch of the 1 kHz joint_states, a fraction of the CPU per message
    # of SingleThreadedExecutor (doc/measurements.md, "Executors").
    argv = node_main.command_line(args, f"controller [{EXIT_ON_CONFLICT}] [--ros-args -p kp:=[...] -p kd:=[...] ...]",
                                  __doc__, parameter_spec(load_params()), flags=(EXIT_ON_CONFLICT,))
    node_main.init(args)
    return node_main.run(lambda: ControllerNode(EXIT_ON_CONFLICT in argv), NODE_NAME, events=True,
                         until=lambda node: node.stopped)


if __name__ == "__main__":
    main()

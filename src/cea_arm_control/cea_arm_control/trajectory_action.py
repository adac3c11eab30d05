"""The controller's ``~/follow_joint_trajectory`` action (control_msgs/FollowJointTrajectory),
with ros2_control joint_trajectory_controller (JTC) semantics.

It is served on the controller's trajectory intake node (its own DDS participant) by an
executor thread of its own at low priority, never by the 1 kHz loop's executor: a goal is
taken without rclpy's per-point conversion (``cea_arm_ros.trajectory_goal``), read and
checked as a ``joint_trajectory`` message is (``ControllerNode._read_trajectory``), then
queued exactly as one (``ControllerNode._queue``), before the client is told it was accepted:
a client that lets the loop run on only after that answer (a held run, ``bag rerun``) finds
it taken over at the next state. The loop only compares the error it
computes with the goal's tolerances (``ActiveGoal.check``) and records the outcome; this
thread sends feedback and results at ``action_monitor_rate``. Codes and the choices where
JTC has none are in the controller's README ("The follow_joint_trajectory action").
"""

from __future__ import annotations

import math
import os
import threading
import time
from typing import NamedTuple

import numpy as np
from control_msgs.action import FollowJointTrajectory
from rclpy.action import CancelResponse, GoalResponse
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.task import Future

from cea_arm_ros import qos
from cea_arm_ros.messages import time_from_ns, to_ns
from cea_arm_ros.parameters import Param
from cea_arm_ros.trajectory_goal import TrajectoryGoalServer

from .trajectory_sampler import JointNamesError, StaleTrajectory, TrajectoryError

Result = FollowJointTrajectory.Result
#: The result codes' names, for the log.
CODE_NAMES = {getattr(Result, n): n for n in ("SUCCESSFUL", "INVALID_GOAL", "INVALID_JOINTS", "OLD_HEADER_TIMESTAMP",
                                             "PATH_TOLERANCE_VIOLATED", "GOAL_TOLERANCE_VIOLATED")}
SUCCEEDED, ABORTED, CANCELED = "succeeded", "aborted", "canceled"
#: The action's name, relative to the controller node.
ACTION_NAME = "~/follow_joint_trajectory"
#: Niceness of the action's executor thread (the trajectory intake thread's).
ACTION_NICE = 10
#: The largest time a ROS stamp holds (int32 seconds) [ns]: a goal ending later overflows it.
MAX_TIME_NS = (2**31 - 1) * 1_000_000_000
#: JointTolerance's "erase" value (-1, compared in float precision as JTC does).
ERASE = -1.0


def action_parameters(joint_names) -> list:
    """The action's parameters: JTC's ``action_monitor_rate`` and ``constraints.*``."""
    params = [
        Param("action_monitor_rate", float, 20.0, "Rate at which the follow_joint_trajectory action sends "
              "feedback and looks for results (wall time) [Hz]", range=(0.1, 1000.0), read_only=True),
        Param("constraints.stopped_velocity_tolerance", float, 0.01, "Default goal velocity tolerance: at the "
              "end of a goal's trajectory every |qdot| must be within it for success; 0: not checked [rad/s]",
              range=(0.0, 100.0)),
        Param("constraints.goal_time", float, 0.0, "Default goal_time_tolerance: how long after the end of a "
              "goal's trajectory the goal tolerances may still be unmet before the goal is aborted "
              "(GOAL_TOLERANCE_VIOLATED); 0: no limit, the goal waits until they are met [s]", range=(0.0, 1e6)),
    ]
    for name in joint_names:
        params += [
            Param(f"constraints.{name}.trajectory", float, 0.0, f"Default path tolerance of {name}: a goal whose "
                  "|q_d - q| exceeds it before the end is aborted (PATH_TOLERANCE_VIOLATED) and the arm holds; "
                  "0: not checked [rad]", range=(0.0, 100.0)),
            Param(f"constraints.{name}.goal", float, 0.0, f"Default goal tolerance of {name}: |q_d - q| at the "
                  "end of a goal's trajectory must be within it for success; 0: not checked [rad]",
                  range=(0.0, 100.0)),
        ]
    return params


class Refusal(Exception):
    """A goal that cannot be followed: its result ``code`` and the reason ``text``."""

    def __init__(self, code: int, text: str):
        super().__init__(text)
        self.code, self.text = code, text


class Tolerances:
    """Per joint (arm order) position and velocity tolerances on the path and at the goal
    (inf: not checked), and ``goal_time`` [s] (0: no limit)."""

    def __init__(self, path: np.ndarray, goal: np.ndarray, goal_time: float):
        self.path, self.goal, self.goal_time = path, goal, goal_time  # (2, 6): position, velocity rows

    @staticmethod
    def from_parameters(values: dict, joint_names) -> "Tolerances":
        def tol(value):
            return value if value > 0 else math.inf
        path = np.array([[tol(values[f"constraints.{n}.trajectory"]) for n in joint_names],
                         [math.inf] * len(joint_names)])
        goal = np.array([[tol(values[f"constraints.{n}.goal"]) for n in joint_names],
                         [tol(values["constraints.stopped_velocity_tolerance"])] * len(joint_names)])
        return Tolerances(path, goal, values["constraints.goal_time"])

    def with_goal(self, goal, joint_names) -> "Tolerances":
        """These defaults overridden by ``goal``'s path_tolerance, goal_tolerance and
        goal_time_tolerance as JTC resolves them (> 0: that value; 0: the default; -1: not
        checked); Refusal for any other negative or non-finite value, or an unknown joint."""
        path, goal_tol = self.path.copy(), self.goal.copy()
        for field, table in (("path_tolerance", path), ("goal_tolerance", goal_tol)):
            for entry in getattr(goal, field):
                if entry.name not in joint_names:
                    raise Refusal(Result.INVALID_JOINTS, f"{field} names joint '{entry.name}', not a joint of "
                                  f"this arm {list(joint_names)}")
                j = list(joint_names).index(entry.name)
                for row, part in enumerate(("position", "velocity")):
                    value = _resolve(table[row, j], getattr(entry, part), f"{field} {part} of {entry.name}")
                    table[row, j] = value if value > 0 else math.inf
                _resolve(0.0, entry.acceleration, f"{field} acceleration of {entry.name}")  # checked, not used
        goal_time = _resolve(self.goal_time, to_ns(goal.goal_time_tolerance) * 1e-9, "goal_time_tolerance")
        return Tolerances(path, goal_tol, goal_time)


def _resolve(default: float, value: float, what: str) -> float:
    """JTC's resolution of one tolerance of a goal: > 0 itself, -1 erased (0), 0 the default."""
    if not math.isfinite(value):
        raise Refusal(Result.INVALID_GOAL, f"{what} is {value}: a tolerance must be finite")
    if value > 0:
        return value
    if abs(value - ERASE) < np.finfo(np.float32).eps:
        return 0.0
    if value < 0:
        raise Refusal(Result.INVALID_GOAL, f"{what} is {value:g}: negative (only -1, 'no tolerance', is allowed)")
    return default if math.isfinite(default) else 0.0


class CheckedGoal(NamedTuple):
    """A goal that passed the checks: its trajectory as the loop will take it, its tolerances."""

    pending: object  #: ``controller_node.Pending`` (no goal attached yet)
    tolerances: Tolerances


class ActiveGoal:
    """An accepted goal between the action thread and the loop: its tolerances, the time it
    ends (``end_ns``, set by the loop when it takes over), the newest feedback the loop saw and
    the outcome (status, code, text), set once by whoever decides it (``finish``)."""

    def __init__(self, handle, name: str, tolerances: Tolerances):
        self.handle, self.name, self.tolerances = handle, name, tolerances
        self.end_ns: int | None = None
        self.feedback = None  # (t_ns, state (2, 6), error (2, 6)): set by the loop
        self.outcome = None
        self.hold = False  # the loop must hold the measured position (a cancel)
        self.done = Future()
        self._lock = threading.Lock()

    def finish(self, status: str, code: int, text: str, hold: bool = False) -> bool:
        """Record the outcome unless one is recorded already (then False)."""
        with self._lock:
            if self.outcome is not None:
                return False
            self.hold = hold
            self.outcome = (status, code, text)
            return True

    def check(self, t_ns: int, state: np.ndarray, error: np.ndarray, joint_names) -> bool:
        """Per update in the loop, once this goal's trajectory is followed: ``error`` (2, 6) =
        (q_d - q, qdot_d - qdot) against the tolerances. True when the goal ended here and the
        arm must hold (a tolerance violated); a success ends it without a hold."""
        self.feedback = (t_ns, state, error.copy())
        tol = self.tolerances
        if t_ns < self.end_ns:
            over = np.abs(error) > tol.path
            if not over.any():
                return False
            row, j = (int(v) for v in np.argwhere(over)[0])
            return self.finish(ABORTED, Result.PATH_TOLERANCE_VIOLATED, _violation(
                "path", row, joint_names[j], error[row, j], tol.path[row, j], t_ns, self.end_ns), hold=True)
        over = np.abs(error) > tol.goal
        if not over.any():
            self.finish(SUCCEEDED, Result.SUCCESSFUL, f"goal reached at t = {t_ns * 1e-9:.6f} s, "
                        f"{(t_ns - self.end_ns) * 1e-9:.3f} s after the trajectory's end, within the goal tolerances")
            return False
        late = (t_ns - self.end_ns) * 1e-9
        if tol.goal_time > 0 and late > tol.goal_time:
            row, j = (int(v) for v in np.argwhere(over)[0])
            return self.finish(ABORTED, Result.GOAL_TOLERANCE_VIOLATED, _violation(
                "goal", row, joint_names[j], error[row, j], tol.goal[row, j], t_ns, self.end_ns)
                + f", {late:.3f} s after the end (goal_time_tolerance {tol.goal_time:g} s)", hold=True)
        return False


def _violation(kind: str, row: int, joint: str, value: float, tolerance: float, t_ns: int, end_ns: int) -> str:
    unit = "rad" if row == 0 else "rad/s"
    what = "position error q_d - q" if row == 0 else "velocity error qdot_d - qdot"
    return (f"{kind} tolerance violated on {joint}: {what} {value:+.6g} {unit}, tolerance {tolerance:.6g} {unit}, "
            f"at t = {t_ns * 1e-9:.6f} s (trajectory end {end_ns * 1e-9:.6f} s); the arm holds its position")


class TrajectoryAction:
    """Serves ``~/follow_joint_trajectory`` of ``controller`` on ``side_node`` (the trajectory
    intake node), run by its own executor thread; ``values``: the controller's parameters."""

    def __init__(self, controller, side_node, values: dict):
        self.controller = controller
        self.joint_names = list(controller.joint_names)
        self._constraints = {k: v for k, v in values.items() if k.startswith("constraints.")}
        self.defaults = Tolerances.from_parameters(self._constraints, self.joint_names)
        self.logger = controller.get_logger()
        self.name = controller.resolve_topic_name(ACTION_NAME)
        self._live: dict = {}  # goal UUID bytes -> ActiveGoal
        self._count = 0
        self.executor = SingleThreadedExecutor(context=side_node.context)
        self.server = TrajectoryGoalServer(
            side_node, FollowJointTrajectory, self.name, max_points=controller.max_trajectory_points,
            goal_callback=self._on_goal, cancel_callback=self._on_cancel, execute_callback=self._execute,
            queue_callback=self._queue_accepted,
            goal_service_qos_profile=qos.ACTION_REQUESTS, result_service_qos_profile=qos.ACTION_REQUESTS,
            cancel_service_qos_profile=qos.ACTION_REQUESTS)
        side_node.create_timer(1.0 / values["action_monitor_rate"], self._monitor,
                               clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.executor.add_node(side_node)
        self._thread = threading.Thread(target=self._spin, name="follow_joint_trajectory", daemon=True)
        self._thread.start()

    def set_parameters(self, values: dict) -> None:
        """Run-time changes of ``constraints.*``: the defaults of goals accepted from now on."""
        changed = {k: v for k, v in values.items() if k.startswith("constraints.")}
        if changed:
            self._constraints.update(changed)
            self.defaults = Tolerances.from_parameters(self._constraints, self.joint_names)

    def _spin(self) -> None:
        try:
            tid = threading.get_native_id()
            os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + ACTION_NICE))
        except (AttributeError, OSError) as err:
            self.logger.info(f"follow_joint_trajectory thread keeps the process's priority ({err})")
        try:
            self.executor.spin()
        except ExternalShutdownException:
            pass
        except Exception as err:  # logged: the loop goes on without the action
            self.logger.error(f"follow_joint_trajectory executor stopped: {type(err).__name__}: {err}")

    def close(self) -> None:
        """Stop the action thread and destroy the server: rclpy's destroy_node leaves an action
        server's endpoints, so without this its clients see it ready until the participant's lease
        ends (20 s) and send goals nobody answers."""
        self.executor.shutdown(timeout_sec=1.0)
        self._thread.join(timeout=2.0)
        if not self._thread.is_alive():
            self.server.destroy()

    # --- goals (the action thread) ----------------------------------------------------------

    def _on_goal(self, taken) -> GoalResponse:
        """Read and check the goal now (off the loop); accepted either way, so that a refused one
        is aborted with its code and reason (``_execute``)."""
        t0 = time.perf_counter()
        try:
            taken.checked = self._check(taken)
        except Refusal as refusal:
            taken.checked = refusal
        except Exception as err:  # a bug must not end the action: the client learns it
            taken.checked = Refusal(Result.INVALID_GOAL, f"goal check failed: {type(err).__name__}: {err}")
        taken.check_ms = (time.perf_counter() - t0) * 1e3
        return GoalResponse.ACCEPT

    def _check(self, taken):
        goal = taken.goal
        if self.controller.passive_reason is not None:  # JTC refuses goals while it is not active
            raise Refusal(Result.INVALID_GOAL, f"this controller is passive: {self.controller.passive_reason}")
        if taken.trajectory_cdr is None:
            raise Refusal(Result.INVALID_GOAL, f"{taken.n_points} points, more than max_trajectory_points "
                          f"({self.server.max_points})")
        if taken.n_points == 0:
            raise Refusal(Result.INVALID_GOAL, "the trajectory has no points")
        if goal.multi_dof_trajectory.joint_names or goal.multi_dof_trajectory.points:
            raise Refusal(Result.INVALID_GOAL, "multi_dof_trajectory is not empty: this arm has no multi-DOF joints")
        if goal.component_path_tolerance or goal.component_goal_tolerance:
            raise Refusal(Result.INVALID_GOAL, "component_path_tolerance / component_goal_tolerance given: "
                          "only per-joint tolerances (path_tolerance, goal_tolerance) are supported")
        tolerances = self.defaults.with_goal(goal, self.joint_names)
        try:
            pending = self.controller._read_trajectory(taken.trajectory_cdr)
        except JointNamesError as err:
            raise Refusal(Result.INVALID_JOINTS, str(err)) from err
        except StaleTrajectory as err:
            raise Refusal(Result.OLD_HEADER_TIMESTAMP, str(err)) from err
        except TrajectoryError as err:
            raise Refusal(Result.INVALID_GOAL, str(err)) from err
        now_ns = self.controller._last_state_ns or 0
        end_ns = (pending.start_ns or now_ns) + int(round(pending.trajectory.duration * 1e9))
        if end_ns + int(tolerances.goal_time * 1e9) > MAX_TIME_NS:
            raise Refusal(Result.INVALID_GOAL, f"it ends at {end_ns * 1e-9:.9g} s (+ goal_time_tolerance "
                          f"{tolerances.goal_time:g} s), beyond the largest ROS time {MAX_TIME_NS * 1e-9:.0f} s")
        return CheckedGoal(pending, tolerances)

    def _on_cancel(self, goal_handle) -> CancelResponse:
        """JTC accepts every cancel of a goal it has; the arm holds where it is (``ControllerNode._cancel``)."""
        goal = self._live.get(bytes(goal_handle.goal_id.uuid))
        if goal is not None:
            self.controller._cancel(goal)
        return CancelResponse.ACCEPT

    def _queue_accepted(self, goal_handle) -> None:
        """An accepted goal (the action thread, before its client is told): queued for the loop
        (``ControllerNode._queue``) unless its check refused it (``_execute`` aborts it)."""
        taken = goal_handle.request
        checked = taken.checked
        self._count += 1
        name = f"{self._count} ({bytes(goal_handle.goal_id.uuid).hex()[:8]})"
        if isinstance(checked, Refusal):
            taken.queued = (name, None)
            return
        traj, start_ns = checked.pending.trajectory, checked.pending.start_ns
        goal = ActiveGoal(goal_handle, name, checked.tolerances)
        self._live[bytes(goal_handle.goal_id.uuid)] = goal
        taken.queued = (name, goal)
        self.controller._queue(checked.pending._replace(goal=goal), f"goal {name}")
        when = "on the next state" if start_ns == 0 else f"at t = {start_ns * 1e-9:.6f} s"
        self.logger.info(f"accepted goal {name}: {len(traj.times)} points over {traj.duration:.4f} s, "
                         f"starting {when} (read and checked in {taken.check_ms:.1f} ms off the control thread)")

    async def _execute(self, goal_handle):
        taken = goal_handle.request
        checked, (name, goal) = taken.checked, taken.queued
        if isinstance(checked, Refusal):
            self.logger.error(f"refused goal {name}: {CODE_NAMES[checked.code]}: {checked.text}")
            goal_handle.abort()
            return Result(error_code=checked.code, error_string=checked.text)
        key = bytes(goal_handle.goal_id.uuid)
        try:
            await goal.done
        finally:
            self._live.pop(key, None)
        status, code, text = goal.outcome
        line = f"goal {name} {status} ({CODE_NAMES[code]}): {text}"
        if status == SUCCEEDED:
            self.logger.info(line)
            goal_handle.succeed()
        elif status == CANCELED:
            self.logger.info(line)
            goal_handle.canceled()
        else:
            self.logger.warning(line)
            goal_handle.abort()
        return Result(error_code=code, error_string=text)

    def _monitor(self) -> None:
        """At action_monitor_rate: outcomes to their goals, feedback of the ones running."""
        for goal in list(self._live.values()):
            if goal.outcome is not None:
                if not goal.done.done():
                    goal.done.set_result(None)
                continue
            feedback = goal.feedback
            if feedback is None or goal.handle.is_cancel_requested:
                continue
            t_ns, state, error = feedback
            msg = FollowJointTrajectory.Feedback(joint_names=self.joint_names)
            msg.header.stamp = time_from_ns(t_ns)
            msg.actual.positions, msg.actual.velocities = state[0].tolist(), state[1].tolist()
            desired = state + error
            msg.desired.positions, msg.desired.velocities = desired[0].tolist(), desired[1].tolist()
            msg.error.positions, msg.error.velocities = error[0].tolist(), error[1].tolist()
            goal.handle.publish_feedback(msg)

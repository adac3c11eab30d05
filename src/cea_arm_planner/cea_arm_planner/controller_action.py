"""The planner's client of the controller's ``FollowJointTrajectory`` action.

With ``command_interface`` ``action`` each plan becomes one goal of
``<controller_name>/follow_joint_trajectory`` (control_msgs/action/FollowJointTrajectory, the
interface of ros2_control's joint_trajectory_controller), and each goal gets two statuses on
``planner_status``: the controller's answer (accepted, or rejected) and its result (succeeded,
aborted with the controller's error code and string, canceled, preempted by a later goal of the
planner's, or lost with the controller). See the package README.

Threads: the planning thread waits for the server and for the answer (``GoalSender.send``); the
goal is sent, and answers and results are taken, on the executor's thread (a guard condition
wakes it): rclpy's action client registers a request's future only after rcl sent it, so a goal
sent from another thread can be answered before the client knows it, and the answer is dropped.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

from action_msgs.msg import GoalStatus
from control_msgs.action import FollowJointTrajectory
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.action import ActionClient

from .goals import GoalError

#: The action's name, relative to the controller's node (JTC's ``~/follow_joint_trajectory``).
ACTION_SUFFIX = "follow_joint_trajectory"
#: Wall time [s] between two looks at the graph while a plan waits for the action server.
SERVER_POLL = 0.01

#: FollowJointTrajectory result codes by value, for the statuses ("PATH_TOLERANCE_VIOLATED").
ERROR_CODES = {getattr(FollowJointTrajectory.Result, name): name
               for name in dir(FollowJointTrajectory.Result) if name.isupper() and name != "SLOT_TYPES"}


def error_code_name(code: int) -> str:
    """The name of a FollowJointTrajectory result code, or ``code <n>`` for one the action does not define."""
    return ERROR_CODES.get(code, f"code {code}")


@dataclass
class PlannedGoal:
    """A plan to send: its goal number, goal topic, trajectory and its accepted status' message and values."""

    number: int
    goal: str
    trajectory: object  # trajectory_msgs/JointTrajectory
    message: str
    values: dict
    warn: bool = False  # the status is logged as a warning (stretched, near a limit, arm moving)


@dataclass
class _Request:
    planned: PlannedGoal
    answered: threading.Event = field(default_factory=threading.Event)
    lock: threading.Lock = field(default_factory=threading.Lock)
    abandoned: bool = False  # the planning thread stopped waiting and refused the goal


@dataclass
class _Running:
    planned: PlannedGoal
    handle: object  # rclpy ClientGoalHandle
    preempted_by: int | None = None


class GoalSender:
    """Sends plans as goals of ``<controller>/follow_joint_trajectory`` and reports their answers and results.

    ``accepted(planned)`` is called when the controller accepted a goal (the node publishes the OK
    status), ``refused(planned, GoalError)`` when it rejected it or did not answer in time,
    ``result(level, message, values)`` with each goal's result. All are called on the executor's
    thread, except the refusals ``send`` returns (the caller publishes those).
    """

    def __init__(self, node, controller: str, accepted, refused, result):
        self._node = node
        self.action_name = f"{controller}/{ACTION_SUFFIX}"
        self._client = ActionClient(node, FollowJointTrajectory, self.action_name)
        self._accepted, self._refused, self._result = accepted, refused, result
        self._lock = threading.Lock()
        self._requests: list[_Request] = []
        self._running: dict[int, _Running] = {}  # accepted goals whose result has not come, by number
        self._server_gone_since: float | None = None
        self._guard = node.create_guard_condition(self._send_requests)

    @property
    def resolved_name(self) -> str:
        return self._node.resolve_topic_name(self.action_name)

    def running(self) -> int:
        """The number of accepted goals whose result has not come yet."""
        with self._lock:
            return len(self._running)

    # ----- planning thread --------------------------------------------------------------
    def send(self, planned: PlannedGoal, wait: float) -> GoalError | None:
        """Wait up to ``wait`` s for the action server, send the goal, wait up to ``wait`` s for the
        controller's answer. None once answered (the answer's status is published by then), else the
        refusal: ``no_controller`` (no server) or ``not_acknowledged`` (no answer; the goal is
        canceled if it is accepted later)."""
        deadline = time.monotonic() + wait
        while not self._client.server_is_ready():
            if time.monotonic() >= deadline:
                return GoalError(f"no controller: no action server {self.resolved_name} within {wait:g} s "
                                 "(controller_wait): goal not sent", "no_controller")
            time.sleep(SERVER_POLL)
        request = _Request(planned)
        with self._lock:
            self._requests.append(request)
        self._guard.trigger()
        if request.answered.wait(wait):
            return None
        with request.lock:
            if request.answered.is_set():
                return None
            request.abandoned = True
        return GoalError(f"goal sent to {self.resolved_name} but not answered within {wait:g} s (controller_wait): "
                         "the controller may not have it; canceled if it accepts it later", "not_acknowledged")

    def check_server(self, wait: float) -> None:
        """Running goals of a server that left the graph for ``wait`` s are answered ERROR ``lost``:
        their results cannot come."""
        with self._lock:
            if not self._running:
                self._server_gone_since = None
                return
        if self._client.server_is_ready():
            self._server_gone_since = None
            return
        now = time.monotonic()
        if self._server_gone_since is None:
            self._server_gone_since = now
            return
        if now - self._server_gone_since < wait:
            return
        with self._lock:
            lost, self._running = self._running, {}
        for number, running in sorted(lost.items()):
            self._result(DiagnosticStatus.ERROR,
                         f"lost: the action server {self.resolved_name} left before the goal's result",
                         _result_values(running.planned, "lost", "", ""))

    # ----- executor thread --------------------------------------------------------------
    def _send_requests(self) -> None:
        with self._lock:
            requests, self._requests = self._requests, []
        for request in requests:
            goal = FollowJointTrajectory.Goal(trajectory=request.planned.trajectory)  # tolerances: the controller's
            future = self._client.send_goal_async(goal)
            future.add_done_callback(lambda done, request=request: self._guarded(self._on_answer, request, done))

    def _guarded(self, callback, *args) -> None:
        """Run an answer's or a result's callback; an error is logged, never raised into the executor
        (it would stop the node)."""
        try:
            callback(*args)
        except Exception as err:  # noqa: BLE001 - e.g. publishing while the context shuts down
            if self._node.context.ok():
                self._node.get_logger().error(f"{callback.__name__}: {type(err).__name__}: {err}")

    def _on_answer(self, request: _Request, future) -> None:
        planned = request.planned
        try:
            handle = future.result()
        except Exception as err:  # noqa: BLE001 - e.g. the client destroyed at shut-down
            handle, error = None, err
        with request.lock:
            if request.abandoned:
                if handle is not None and handle.accepted:
                    self._node.get_logger().warn(f"goal {planned.number} accepted after the planner gave up waiting "
                                                 "(controller_wait): canceled")
                    handle.cancel_goal_async()
                return
            if handle is None:
                self._refused(planned, GoalError(f"goal not sent to {self.resolved_name}: {error}", "not_sent"))
            elif not handle.accepted:
                self._refused(planned, GoalError(f"the controller rejected the goal ({self.resolved_name})",
                                                 "rejected"))
            else:
                with self._lock:
                    for older in self._running.values():
                        older.preempted_by = planned.number
                    self._running[planned.number] = _Running(planned, handle)
                self._accepted(planned)
                handle.get_result_async().add_done_callback(
                    lambda done, number=planned.number: self._guarded(self._on_result, number, done))
            request.answered.set()

    def _on_result(self, number: int, future) -> None:
        with self._lock:
            running = self._running.pop(number, None)
        if running is None:  # reported lost meanwhile
            return
        try:
            response = future.result()
        except Exception as err:  # noqa: BLE001 - a goal must be answered whatever happens
            self._result(DiagnosticStatus.ERROR, f"no result: {type(err).__name__}: {err}",
                         _result_values(running.planned, "lost", "", ""))
            return
        code, text = error_code_name(response.result.error_code), response.result.error_string
        said = f"{code}: {text}" if text else code
        if response.status == GoalStatus.STATUS_SUCCEEDED:
            level, result, message = DiagnosticStatus.OK, "succeeded", "succeeded"
        elif response.status in (GoalStatus.STATUS_ABORTED, GoalStatus.STATUS_CANCELED) and running.preempted_by:
            level, result = DiagnosticStatus.WARN, "preempted"
            message = f"preempted by goal {running.preempted_by}: {said}"
        elif response.status == GoalStatus.STATUS_ABORTED:
            level, result, message = DiagnosticStatus.ERROR, "aborted", f"aborted: {said}"
        elif response.status == GoalStatus.STATUS_CANCELED:
            level, result, message = DiagnosticStatus.WARN, "canceled", f"canceled: {said}"
        else:
            level, result = DiagnosticStatus.ERROR, "unknown"
            message = f"ended with goal status {response.status}: {said}"
        self._result(level, message, _result_values(running.planned, result, code, text))


def _result_values(planned: PlannedGoal, result: str, code: str, text: str) -> dict:
    return {"kind": planned.values.get("kind", planned.goal.split("_")[0]), "goal": planned.number,
            "phase": "result", "result": result, "error_code": code, "error_string": text}

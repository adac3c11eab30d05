"""A FollowJointTrajectory action server whose goals skip rclpy's per-point conversion.

rclpy's ``ActionServer`` takes a goal request into Python objects, one per point and
field, with the GIL held: a 100,000-point trajectory takes about 20 s of CPU that way,
and another thread of the process (a 1 kHz loop) waits up to hundreds of ms at a time.
``TrajectoryGoalServer`` is that ``ActionServer`` with the goal request taken differently
(cancel and result requests, feedback and status stay rclpy's): the request is taken as
its C message (``rcl_action_take_goal_request``), its ``goal.trajectory`` serialized to
CDR (``rmw_serialize``), both through ctypes, so with the GIL released, and the bytes are
read as a ``joint_trajectory`` message is (``cea_arm_ros.trajectory_cdr``). Only the rest
of the goal (tolerances, ``multi_dof_trajectory``, ``goal_time_tolerance``) becomes a
Python message, its ``trajectory.points`` left empty. The goal callback gets a
``TakenGoal``; a goal with more than ``max_points`` points is not serialized at all.

The C layout this relies on (the offset of ``goal.trajectory`` in the request, of
``points`` in it) is checked against a message converted by the type support when the
server is made (``LayoutError`` if it differs).
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np
from rclpy.action import ActionServer, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.task import Future

from .polled import _Allocator, _Uint8Array, _loaded_library

#: rcl_action's return code when no goal request was there to take.
_TAKE_FAILED = 2201
#: Room for an rmw_request_id_t (16-byte writer GUID + int64 sequence number in Jazzy): it is
#: only passed from the take to the response, never read here.
_REQUEST_ID_SIZE = 64
#: Offsets in the C request: goal_id (uint8[16]), then goal, whose first member is the
#: trajectory (std_msgs/Header 32 bytes, joint_names sequence 24, points sequence).
_TRAJECTORY_OFFSET = 16
_JOINT_NAMES_SIZE_OFFSET = _TRAJECTORY_OFFSET + 32 + 8
_POINTS_SIZE_OFFSET = _TRAJECTORY_OFFSET + 56 + 8


class LayoutError(RuntimeError):
    """The C message does not have the layout this module reads."""


@dataclass
class TakenGoal:
    """One goal request: ``goal`` (the Goal message, ``trajectory.points`` empty), ``goal_id``
    (its UUID message), ``n_points`` (the trajectory's), ``trajectory_cdr`` (its CDR bytes as a
    uint8 array, None when ``n_points`` exceeded the limit); ``checked``: the goal callback's,
    ``queued``: the queue callback's."""

    goal: object
    goal_id: object
    n_points: int
    trajectory_cdr: np.ndarray | None
    checked: object = None
    queued: object = None


def _capsule_pointer(capsule) -> int:
    get = ctypes.pythonapi.PyCapsule_GetPointer
    get.restype, get.argtypes = ctypes.c_void_p, [ctypes.py_object, ctypes.c_char_p]
    return get(capsule, None)


class _MessageType:
    """The C functions of one message type (create, destroy, to / from Python, type support)."""

    def __init__(self, cls):
        cls.__class__.__import_type_support__()
        self.cls = cls
        self.create = ctypes.CFUNCTYPE(ctypes.c_void_p)(_capsule_pointer(cls._CREATE_ROS_MESSAGE))
        self.destroy = ctypes.CFUNCTYPE(None, ctypes.c_void_p)(_capsule_pointer(cls._DESTROY_ROS_MESSAGE))
        # The conversions handle Python objects: the GIL is kept (PYFUNCTYPE).
        self.to_py = ctypes.PYFUNCTYPE(ctypes.py_object, ctypes.c_void_p)(_capsule_pointer(cls._CONVERT_TO_PY))
        self.from_py = ctypes.PYFUNCTYPE(ctypes.c_bool, ctypes.py_object, ctypes.c_void_p)(
            _capsule_pointer(cls._CONVERT_FROM_PY))
        self.type_support = _capsule_pointer(cls._TYPE_SUPPORT)

    def c_message(self, msg) -> int:
        """A new C message holding ``msg``'s values (the caller destroys it)."""
        ptr = self.create()
        if not ptr or not self.from_py(msg, ptr):
            if ptr:
                self.destroy(ptr)
            raise RuntimeError(f"cannot convert a {self.cls.__name__} to its C message")
        return ptr


def _rmw_function(symbol: str):
    """``symbol`` (rmw_serialize, rmw_deserialize) of the rmw in use: rmw_implementation's (a
    ROS install), or the one rmw rclpy was linked with (the PyPI wheels: rmw_fastrtps_cpp)."""
    errors = []
    for name in ("librmw_implementation.so", "librmw_fastrtps_cpp.so", "librmw_cyclonedds_cpp.so"):
        try:
            return getattr(_loaded_library(name), symbol)
        except (OSError, AttributeError) as err:
            errors.append(f"{name}: {err}")
    raise OSError(f"no loaded rmw library provides {symbol}: " + "; ".join(errors))


def _size_at(ptr: int, offset: int) -> int:
    return ctypes.c_size_t.from_address(ptr + offset).value


class GoalTaker:
    """Takes FollowJointTrajectory goal requests of one rcl action server as ``TakenGoal``s
    and sends their responses, the GIL released for the take and the serialization."""

    def __init__(self, action_type):
        from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

        self.request = _MessageType(action_type.Impl.SendGoalService.Request)
        self.response = _MessageType(action_type.Impl.SendGoalService.Response)
        self.trajectory = _MessageType(JointTrajectory)
        rcl_action = _loaded_library("librcl_action.so")
        self._take = rcl_action.rcl_action_take_goal_request
        self._take.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        self._take.restype = ctypes.c_int
        self._send = rcl_action.rcl_action_send_goal_response
        self._send.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        self._send.restype = ctypes.c_int
        self._serialize = _rmw_function("rmw_serialize")
        self._deserialize = _rmw_function("rmw_deserialize")
        self._deserialize.argtypes = [ctypes.POINTER(_Uint8Array), ctypes.c_void_p, ctypes.c_void_p]
        self._deserialize.restype = ctypes.c_int
        self._serialize.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.POINTER(_Uint8Array)]
        self._serialize.restype = ctypes.c_int
        rcutils = _loaded_library("librcutils.so")
        self._init = rcutils.rcutils_uint8_array_init
        self._init.argtypes = [ctypes.POINTER(_Uint8Array), ctypes.c_size_t, ctypes.POINTER(_Allocator)]
        self._fini = rcutils.rcutils_uint8_array_fini
        self._fini.argtypes = [ctypes.POINTER(_Uint8Array)]
        self._reset_error = rcutils.rcutils_reset_error
        self._reset_error.restype = None
        get_allocator = rcutils.rcutils_get_default_allocator
        get_allocator.restype = _Allocator
        self._allocator = get_allocator()
        self._check_layout(JointTrajectory, JointTrajectoryPoint)

    def _check_layout(self, JointTrajectory, JointTrajectoryPoint) -> None:
        """The offsets this module reads, against a request the type support converted."""
        request = self.request.cls()
        request.goal.trajectory = JointTrajectory(joint_names=["a", "b"], points=[JointTrajectoryPoint()] * 3)
        ptr = self.request.c_message(request)
        try:
            found = (_size_at(ptr, _JOINT_NAMES_SIZE_OFFSET), _size_at(ptr, _POINTS_SIZE_OFFSET))
        finally:
            self.request.destroy(ptr)
        if found != (2, 3):
            raise LayoutError(f"FollowJointTrajectory goal request: joint_names and points sizes read {found} "
                              "at the offsets expected, not (2, 3)")

    def take(self, server_pointer: int, max_points: int):
        """(request id buffer, TakenGoal) of the next goal request, or None when none is queued.
        ``server_pointer``: the rcl_action_server_t (rclpy's handle ``pointer``, held)."""
        header = ctypes.create_string_buffer(_REQUEST_ID_SIZE)
        ptr = self.request.create()
        if not ptr:
            raise MemoryError("cannot allocate a goal request")
        try:
            ret = self._take(server_pointer, header, ptr)
            if ret == _TAKE_FAILED:
                self._reset_error()
                return None
            if ret != 0:
                self._reset_error()
                raise RuntimeError(f"rcl_action_take_goal_request failed (rcl_ret_t {ret})")
            return header, self._taken(ptr, max_points)
        finally:
            self.request.destroy(ptr)  # frees every point: a ctypes call, the GIL released

    def decode(self, data, max_points: int) -> TakenGoal:
        """The ``TakenGoal`` of a serialized goal request ``data`` (bytes): what ``take`` gives
        for it, by the same steps after rmw's deserialization (for tests and benchmarks)."""
        view = np.frombuffer(data, dtype=np.uint8)  # no copy: read in place by rmw
        array = _Uint8Array(view.ctypes.data, view.size, view.size, self._allocator)
        ptr = self.request.create()
        try:
            ret = self._deserialize(ctypes.byref(array), self.request.type_support, ptr)
            if ret != 0:
                self._reset_error()
                raise RuntimeError(f"rmw_deserialize of a goal request failed (rmw_ret_t {ret})")
            return self._taken(ptr, max_points)
        finally:
            self.request.destroy(ptr)

    def _taken(self, ptr: int, max_points: int) -> TakenGoal:
        """The C request at ``ptr`` as a TakenGoal: its trajectory serialized (unless it has more
        than ``max_points`` points), the rest converted to Python without the points."""
        n_points = _size_at(ptr, _POINTS_SIZE_OFFSET)
        data = self._serialized_trajectory(ptr) if n_points <= max_points else None
        points_size = ctypes.c_size_t.from_address(ptr + _POINTS_SIZE_OFFSET)
        points_size.value = 0  # converted without its points, restored for destroy
        try:
            request = self.request.to_py(ptr)
        finally:
            points_size.value = n_points
        return TakenGoal(request.goal, request.goal_id, n_points, data)

    def _serialized_trajectory(self, ptr: int) -> np.ndarray:
        array = _Uint8Array()
        if self._init(ctypes.byref(array), 0, ctypes.byref(self._allocator)) != 0:
            raise MemoryError("rcutils_uint8_array_init failed")
        try:
            ret = self._serialize(ptr + _TRAJECTORY_OFFSET, self.trajectory.type_support, ctypes.byref(array))
            if ret != 0:
                self._reset_error()
                raise RuntimeError(f"rmw_serialize of the goal's trajectory failed (rmw_ret_t {ret})")
            data = np.empty(array.buffer_length, dtype=np.uint8)
            ctypes.memmove(data.ctypes.data, array.buffer, array.buffer_length)
            return data
        finally:
            self._fini(ctypes.byref(array))

    def respond(self, server_pointer: int, header, response) -> bool:
        """Send ``response`` (SendGoal Response message) for the request ``header``; False if
        it could not be sent (the client may have gone)."""
        ptr = self.response.c_message(response)
        try:
            ret = self._send(server_pointer, header, ptr)
        finally:
            self.response.destroy(ptr)
        if ret != 0:
            self._reset_error()
        return ret == 0


class TrajectoryGoalServer(ActionServer):
    """rclpy's ``ActionServer`` for FollowJointTrajectory with goal requests taken by a
    ``GoalTaker`` (see the module docstring). ``goal_callback(TakenGoal) -> GoalResponse``;
    ``max_points``: a goal with more points is not serialized (``trajectory_cdr`` None);
    ``queue_callback(goal_handle)``: called once a goal is accepted and before its client is
    told so (rclpy calls its accepted callback after), so that a client that lets the loop run
    on only after the answer finds the goal queued; the goal handle's ``request`` is the
    ``TakenGoal``. Everything else as ``ActionServer``."""

    def __init__(self, node, action_type, action_name: str, *, max_points: int, queue_callback=None, **kwargs):
        self._taker = GoalTaker(action_type)
        self.max_points = max_points
        self._queue_callback = queue_callback
        super().__init__(node, action_type, action_name, **kwargs)

    def take_data(self):
        goal_ready = self._is_goal_request_ready
        self._is_goal_request_ready = False  # rclpy's take_data: cancel, result, expiry only
        data = super().take_data()
        if goal_ready:
            with self._lock, self._handle:
                taken = self._taker.take(self._handle.pointer, self.max_points)
            if taken is not None:
                data["goal"] = taken
        return data

    async def _execute_goal_request(self, request_header_and_message):
        """rclpy's, with the request taken as a ``TakenGoal`` and answered through the taker."""
        from action_msgs.msg import GoalInfo

        request_header, taken = request_header_and_message
        goal_info = GoalInfo()
        goal_info.goal_id = taken.goal_id
        with self._lock:
            exists = self._handle.goal_exists(goal_info)
        accepted = False
        if not exists:
            response = await _await_or_call(self._goal_callback, taken)
            accepted = response == GoalResponse.ACCEPT
        goal_handle = None
        if accepted:
            goal_info.stamp = self._node.get_clock().now().to_msg()
            try:
                with self._lock:
                    goal_handle = ServerGoalHandle(self, goal_info, taken)
            except RuntimeError as err:
                self._logger.error(f"failed to accept a new goal: {err}")
                accepted = False
            else:
                key = bytes(taken.goal_id.uuid)
                self._goal_handles[key] = goal_handle
                self._result_futures[key] = Future()
                self.add_future(self._result_futures[key])
                if self._queue_callback is not None:
                    self._queue_callback(goal_handle)
        response_msg = self._action_type.Impl.SendGoalService.Response(accepted=accepted, stamp=goal_info.stamp)
        with self._lock, self._handle:
            sent = self._taker.respond(self._handle.pointer, request_header, response_msg)
        if not sent:
            self._logger.warn("failed to send a goal response (the client may have gone away)")
            if goal_handle is not None:  # nobody to follow it: it ends here
                goal_handle.execute(_abandoned)
            return
        if goal_handle is None:
            return
        self._handle.publish_status()
        await _await_or_call(self._handle_accepted_callback, goal_handle)


def _abandoned(goal_handle):
    goal_handle.abort()
    return goal_handle._action_server.action_type.Result()


async def _await_or_call(callback, *args):
    result = callback(*args)
    if hasattr(result, "__await__"):
        result = await result
    return result

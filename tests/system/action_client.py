"""An outside client of the controller's ``~/follow_joint_trajectory`` action, as MoveIt is:
an rclpy ActionClient in the test process, against a simulator and controller started as
processes (``start``), with the arm's streams recorded from polled subscriptions.

Used by test_follow_joint_trajectory*.py; each module shares one running stack.
"""

from __future__ import annotations

import contextlib
import time
import uuid

import numpy as np

from cea_arm_model import quintic

ACTION = "/cea_arm_controller/follow_joint_trajectory"
JOINTS = [f"joint{k}" for k in range(1, 7)]
SUCCEEDED, CANCELED, ABORTED = 4, 5, 6  # action_msgs/GoalStatus


class ActionProbe:
    """The test's node: an ActionClient, joint_states and tracking_error by stamp [ns] (q,
    qdot; e_pos, e_vel), effort_commands' source timestamps [ns] (wall, the controller's)."""

    def __init__(self, test_node):
        from control_msgs.action import FollowJointTrajectory
        from rclpy.action import ActionClient
        from sensor_msgs.msg import JointState
        from trajectory_msgs.msg import JointTrajectory

        from cea_arm_ros import qos
        from cea_arm_ros.polled import passive_subscription

        self.tn = test_node
        node = test_node.node
        self.FJT = FollowJointTrajectory
        # Deep response queues: a test sends up to 100 goals a second (cea_arm_ros.qos.ACTION_REQUESTS).
        self.client = ActionClient(node, FollowJointTrajectory, ACTION, goal_service_qos_profile=qos.ACTION_REQUESTS,
                                   result_service_qos_profile=qos.ACTION_REQUESTS,
                                   cancel_service_qos_profile=qos.ACTION_REQUESTS)
        deep = 20000
        self._subs = {
            "states": passive_subscription(node, JointState, "joint_states", qos.with_depth(qos.JOINT_STATES, deep)),
            "errors": passive_subscription(node, JointState, "tracking_error", qos.with_depth(qos.TRACKING_ERROR, deep)),
        }
        self._commands = passive_subscription(node, JointState, "effort_commands",
                                              qos.with_depth(qos.EFFORT_COMMANDS, deep), raw=True)
        self.states: dict = {}
        self.errors: dict = {}
        self.command_times: list = []  # (source timestamp [ns], stamp [ns])
        self.topic_pub = node.create_publisher(JointTrajectory, "joint_trajectory", qos.JOINT_TRAJECTORY)

    # --- recording ----------------------------------------------------------------------------

    def drain(self) -> None:
        from cea_arm_ros.messages import serialized_stamp_ns, to_ns
        from cea_arm_ros.polled import take_all

        for key, sub in self._subs.items():
            table = getattr(self, key)
            for msg, _ in take_all(sub):
                index = [list(msg.name).index(n) for n in JOINTS]
                table[to_ns(msg.header.stamp)] = (np.asarray(msg.position)[index], np.asarray(msg.velocity)[index])
        for data, info in take_all(self._commands):
            self.command_times.append((info["source_timestamp"], serialized_stamp_ns(data)))

    def spin_until(self, predicate, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        last = 0.0
        while time.monotonic() < deadline:
            if time.monotonic() - last > 0.05:
                self.drain()
                last = time.monotonic()
            if predicate():
                return True
            self.tn.executor.spin_once(timeout_sec=0.01)
        self.drain()
        return bool(predicate())

    def newest_state(self):
        self.drain()
        t = max(self.states)
        return t, self.states[t]

    def wait_started(self, timeout: float = 60.0) -> None:
        ok = self.spin_until(lambda: self.client.server_is_ready() and len(self.errors) > 50
                             and self.topic_pub.get_subscription_count() > 0, timeout)
        assert ok, f"no action server or no loop within {timeout} s"

    # --- goals ----------------------------------------------------------------------------------

    def goal(self, t, q, qd=None, qdd=None, names=JOINTS, *, path=None, goal_tol=None, goal_time=None, stamp_ns=0):
        """A FollowJointTrajectory goal: times [s] (M,), positions (M, 6) in ``names`` order;
        ``path`` / ``goal_tol``: per-joint position tolerance (a float for all, or a (6,) list);
        ``goal_time``: goal_time_tolerance [s]."""
        from control_msgs.msg import JointTolerance
        from trajectory_msgs.msg import JointTrajectoryPoint

        from cea_arm_ros.messages import duration_from_ns, time_from_ns

        g = self.FJT.Goal()
        g.trajectory.header.stamp = time_from_ns(stamp_ns)
        g.trajectory.joint_names = list(names)
        for k, tk in enumerate(t):
            p = JointTrajectoryPoint(positions=[float(v) for v in q[k]],
                                     time_from_start=duration_from_ns(int(round(tk * 1e9))))
            if qd is not None:
                p.velocities = [float(v) for v in qd[k]]
            if qdd is not None:
                p.accelerations = [float(v) for v in qdd[k]]
            g.trajectory.points.append(p)
        for field, tol in (("path_tolerance", path), ("goal_tolerance", goal_tol)):
            if tol is not None:
                values = np.broadcast_to(np.asarray(tol, dtype=float), (6,))
                setattr(g, field, [JointTolerance(name=n, position=float(v)) for n, v in zip(JOINTS, values)])
        if goal_time is not None:
            g.goal_time_tolerance = duration_from_ns(int(round(goal_time * 1e9)))
        return g

    def send(self, goal, timeout: float = 30.0):
        """(goal handle, feedback list filled as it comes); asserts the goal was accepted."""
        feedback: list = []
        future = self.client.send_goal_async(goal, feedback_callback=lambda m: feedback.append(m.feedback))
        assert self.spin_until(future.done, timeout), "no goal response"
        handle = future.result()
        assert handle.accepted, "goal rejected"
        return handle, feedback

    def result(self, handle, timeout: float = 60.0):
        """The goal's (status, Result)."""
        future = handle.get_result_async()
        assert self.spin_until(future.done, timeout), "no result"
        return future.result().status, future.result().result

    def run(self, goal, timeout: float = 60.0):
        """Send, wait: (status, Result, feedback list)."""
        handle, feedback = self.send(goal)
        status, result = self.result(handle, timeout)
        return status, result, feedback

    def send_many_points(self, n_points: int):
        """A goal of ``n_points`` empty points (joint names the arm's), its C request built by
        rosidl's sequence init and sent by rcl_action through ctypes: rclpy's conversion of a
        million Python points takes the test ~40 s of CPU. Returns a ClientGoalHandle for
        its result (the goal response goes to no future of rclpy's: ignored, with a warning)."""
        import ctypes

        from rclpy.action.client import ClientGoalHandle
        from unique_identifier_msgs.msg import UUID

        from cea_arm_ros.polled import _loaded_library
        from cea_arm_ros.trajectory_goal import _POINTS_SIZE_OFFSET, _MessageType

        Request = self.FJT.Impl.SendGoalService.Request
        request = Request(goal_id=UUID(uuid=list(uuid.uuid4().bytes)))
        request.goal.trajectory.joint_names = list(JOINTS)
        kind = _MessageType(Request)
        ptr = kind.c_message(request)
        try:
            init = _loaded_library("libtrajectory_msgs__rosidl_generator_c.so") \
                .trajectory_msgs__msg__JointTrajectoryPoint__Sequence__init
            init.argtypes, init.restype = [ctypes.c_void_p, ctypes.c_size_t], ctypes.c_bool
            assert init(ptr + _POINTS_SIZE_OFFSET - 8, n_points)  # the points sequence: data, size, capacity
            send = _loaded_library("librcl_action.so").rcl_action_send_goal_request
            send.argtypes, send.restype = [ctypes.c_void_p, ctypes.c_void_p, ctypes.POINTER(ctypes.c_int64)], ctypes.c_int
            sequence = ctypes.c_int64()
            with self.client._client_handle:
                assert send(self.client._client_handle.pointer, ptr, ctypes.byref(sequence)) == 0
        finally:
            kind.destroy(ptr)
        return ClientGoalHandle(self.client, request.goal_id, self.FJT.Impl.SendGoalService.Response(accepted=True))

    def desired(self, t_ns: int) -> np.ndarray:
        """q_d at ``t_ns``: the measured q plus tracking_error.position of that stamp."""
        return self.states[t_ns][0] + self.errors[t_ns][0]


def quintic_goal(probe, q_goal, duration, n=51, q_start=None, **kw):
    """A rest-to-rest quintic from the measured position (or ``q_start``) to ``q_goal``; the
    start clipped into the joint limits (an arm held at a limit can measure a hair beyond it,
    and a point there is refused)."""
    from cea_arm_model import load_params

    if q_start is None:
        q_start = probe.newest_state()[1][0]
    arm = load_params()
    t = np.linspace(0.0, duration, n)
    q, qd, qdd = quintic(np.clip(q_start, arm.q_min, arm.q_max), np.asarray(q_goal), duration, t)
    return probe.goal(t, q, qd, qdd, **kw)


def assert_held(probe, after_ns: int, what: str, same_update: bool = False) -> int:
    """From some update after ``after_ns`` on, the set-point q + tracking_error stays at the q
    measured at the update before it (a hold decided after an update's command: a cancel, a
    violated tolerance), or at that update itself (``same_update``: an empty trajectory takes
    effect before the update's command); at least 100 updates of it are seen. Returns the
    stamp of that first held update."""
    assert probe.spin_until(lambda: sum(1 for t in probe.errors if t > after_ns) > 300, 60.0)
    stamps = sorted(t for t in probe.errors if t > after_ns and t in probe.states)
    desired = np.array([probe.desired(t) for t in stamps])
    same = np.abs(desired - desired[-1]).max(axis=1) <= 1e-12
    first = len(same) - int(np.argmin(same[::-1])) if not same.all() else 0
    assert len(stamps) - first >= 100, f"{what}: no hold ({len(stamps) - first} updates at one set-point)"
    assert first > 0, f"{what}: held already at {stamps[0]} ns, before the event"
    q_before = probe.states[stamps[first if same_update else first - 1]][0]
    np.testing.assert_allclose(desired[-1], q_before, rtol=0, atol=1e-12,
                               err_msg=f"{what}: the held set-point is not the q measured before the hold")
    return stamps[first]


@contextlib.contextmanager
def start(log_dir, sim_args=(), controller_args=()):
    """Simulator (lockstep) and controller as processes on a free domain, and an ActionProbe:
    yields (probe, {name: NodeProcess})."""
    from cea_arm_ros.processes import ProcessGroup, acquire_domain_id, ros_environment
    from cea_arm_ros.testing import TestNode

    did, lock = acquire_domain_id()
    group = ProcessGroup(env=ros_environment(did), log_dir=log_dir)
    tn = None
    try:
        procs = {"controller": group.start("cea_arm_control", "controller", ["--ros-args", *controller_args]),
                 "sim": group.start("cea_arm_sim", "sim", ["--ros-args", *sim_args])}
        tn = TestNode(did, "cea_arm_test_action_client")
        probe = ActionProbe(tn)
        probe.procs = procs
        probe.wait_started()
        yield probe, procs
    except BaseException:
        for proc in group.processes:
            print(f"----- {proc.name} (exit {proc.popen.returncode}) -----\n{proc.log_text()[-4000:]}")
        raise
    finally:
        if tn is not None:
            tn.close()
        group.close()
        lock.close()

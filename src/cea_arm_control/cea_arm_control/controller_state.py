"""The controller's ``~/controller_state`` (control_msgs/JointTrajectoryControllerState, as
ros2_control's JTC has it), built and published by a thread of its own.

The control thread only copies an update's numbers (``ControllerStatePublisher.put``: a few
microseconds); this thread makes the message (reference = the desired state q_d, qdot_d,
qddot_d; feedback = the measured q, qdot; error = reference - feedback; output = the commanded
effort after saturation) and publishes it, in the order the updates came, none dropped.
Building and publishing it took about a tenth of a period, and at 50 Hz it set the p99 of the
control thread's callback (doc/measurements.md).
"""

from __future__ import annotations

import queue
import threading

import numpy as np
from control_msgs.msg import JointTrajectoryControllerState

from cea_arm_model.polynomial import evaluate_polynomial
from cea_arm_ros import qos
from cea_arm_ros.messages import time_from_ns


class ControllerStatePublisher:
    """``~/controller_state`` of ``node`` for ``joint_names``; ``put`` from the control thread,
    ``close`` before the node is destroyed (what was put is published first)."""

    def __init__(self, node, joint_names):
        self._msg = JointTrajectoryControllerState(joint_names=list(joint_names), speed_scaling_factor=1.0)
        self.publisher = node.create_publisher(JointTrajectoryControllerState, "~/controller_state",
                                               qos.CONTROLLER_STATE)
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, name="controller_state", daemon=True)
        self._thread.start()

    def put(self, stamp_ns: int, state: np.ndarray, out: np.ndarray, coeffs: np.ndarray, t_segment: float) -> None:
        """One update: its stamp [ns], ``state`` (2, 6) = (q, qdot), ``out`` rows 0-2 = (effort,
        q_d - q, qdot_d - qdot), the segment's ``coeffs`` and the time in it ``t_segment`` [s]
        (its qddot_d). Copied: the control thread reuses its arrays."""
        self._queue.put((stamp_ns, state.copy(), out[:3].copy(), np.array(coeffs, copy=True), t_segment))

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            stamp_ns, state, out, coeffs, t_segment = item
            msg = self._msg
            msg.header.stamp = time_from_ns(stamp_ns)
            msg.reference.positions = (state[0] + out[1]).tolist()
            msg.reference.velocities = (state[1] + out[2]).tolist()
            msg.reference.accelerations = np.asarray(evaluate_polynomial(coeffs, t_segment)[2], dtype=float).tolist()
            msg.feedback.positions, msg.feedback.velocities = state[0].tolist(), state[1].tolist()
            msg.error.positions, msg.error.velocities = out[1].tolist(), out[2].tolist()
            msg.output.effort = out[0].tolist()
            self.publisher.publish(msg)

    def close(self, timeout: float = 2.0) -> None:
        """Publish what was put, then end the thread (at most ``timeout`` [s])."""
        self._queue.put(None)
        self._thread.join(timeout=timeout)

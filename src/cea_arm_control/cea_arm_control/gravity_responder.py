"""A minimal controller stand-in for tests and benchmarks: answers each state with G(q).

Node ``gravity_responder``: on every ``joint_states`` message it publishes
``effort_commands`` with effort = G(q) + ``effort_offset`` [N m] (joint1..joint6),
stamped with the state's stamp (the simulator's lockstep protocol). With a zero offset
it holds the arm still. Run: ``python -m cea_arm_control.gravity_responder [--ros-args ...]``.
Not a node of the stack (no console script, no launch file): it publishes no
``/diagnostics``, so the lockstep benchmarks measure the simulator, not a status timer.
"""

from __future__ import annotations

import array

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

from cea_arm_model import JointOrderError, gravity_torque, load_params
from cea_arm_model.checks import joint_vector

from cea_arm_ros import node_main, qos
from cea_arm_ros.messages import JointStateDecoder
from cea_arm_ros.parameters import Param, ParameterSpec

PARAMETERS = ParameterSpec(
    Param("effort_offset", list[float], [0.0] * 6, "torque [N m] added to G(q), joint1..joint6",
          validator=joint_vector),
)


class GravityResponder(Node):
    """Answers each joint_states with effort_commands = G(q) + effort_offset."""

    def __init__(self):
        # No parameter services: fewer entities in the executor's wait set, less work per
        # message (effort_offset is still set with --ros-args -p).
        super().__init__("gravity_responder", start_parameter_services=False)
        self.params = load_params()
        self.offset = joint_vector(PARAMETERS.declare(self)["effort_offset"], "effort_offset")
        self.command = JointState()
        self.command.name = list(self.params.joint_names)
        self.states = JointStateDecoder(self.params.joint_names)
        self.pub = self.create_publisher(JointState, "effort_commands", qos.EFFORT_COMMANDS)
        self.published = 0
        self.create_subscription(JointState, "joint_states", self._on_state, qos.JOINT_STATES)

    def _on_state(self, msg: JointState) -> None:
        try:
            q = self.states.arrays(msg, ("position",))[0]
        except JointOrderError as err:
            self.get_logger().warning(f"joint_states ignored: {err}", throttle_duration_sec=2.0)
            return
        tau = gravity_torque(self.params, q) + self.offset
        self.command.header.stamp = msg.header.stamp
        self.command.effort = array.array("d", np.ascontiguousarray(tau, dtype=float).tobytes())
        self.pub.publish(self.command)
        self.published += 1

    def destroy_node(self):
        self.get_logger().info(f"published {self.published} effort_commands")
        return super().destroy_node()


def main(args=None):
    node_main.init(args)
    return node_main.run(GravityResponder, "gravity_responder", events=True)


if __name__ == "__main__":
    main()

"""The controller's names in the ROS graph, for the nodes and tools that look it up there.

The controller runs as node ``NODE_NAME`` (or the name a launch gives it) and receives
``joint_trajectory`` on a second node of its process, ``trajectory_reader(<its name>)``, in
its namespace, on a DDS participant of its own (``controller_node``'s docstring). A planner
that must know its plan reached the controller looks for that node among the topic's
readers. No rclpy here; below the node packages, so the planner, the demo and the tests name
the controller without importing its package.
"""

from __future__ import annotations

#: The controller's node name.
NODE_NAME = "cea_arm_controller"
#: The trajectory intake node's name is the controller's followed by ``_`` and this.
TRAJECTORY_INTAKE_SUFFIX = "trajectory_intake"


def trajectory_reader(controller_name: str = NODE_NAME) -> str:
    """The name of the node on which controller ``controller_name`` reads ``joint_trajectory``."""
    return f"{controller_name}_{TRAJECTORY_INTAKE_SUFFIX}"

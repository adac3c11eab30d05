"""``robot``: the simulator and the controller in one process (the robot's part of the stack).

The nodes ``cea_arm_sim`` and ``cea_arm_controller``, exactly as ``ros2 run cea_arm_sim sim``
and ``ros2 run cea_arm_control controller`` start them, share one interpreter and one DDS
participant: each state and its answer go from one to the other inside the process instead of
through shared memory, and the model's compiled kernels are loaded once. Each node keeps its
own executor and thread (``cea_arm_ros.node_main.run_together``); the controller is built
first, then the simulator. The process ends on SIGINT / SIGTERM, or when the controller stops
itself (``--exit-on-conflict``), with the largest exit status of the two.

Arguments are the two nodes' ROS arguments together: a ``--params-file`` keyed by node name
(the stack's ``config/stack.yaml``) and remappings apply to both; a parameter for one node only
is given as ``-p cea_arm_sim:payload_mass:=3.0`` or ``-p cea_arm_controller:law:=computed_torque``
(a ``-p name:=value`` without a node goes to both, and the one that has no such parameter
warns). ``sim --help`` and ``controller --help`` list their parameters.

    ros2 run cea_arm_bringup robot [--exit-on-conflict] [--ros-args -p mode:=lockstep ...]
"""

from __future__ import annotations

from cea_arm_control.controller_node import EXIT_ON_CONFLICT, ControllerNode
from cea_arm_ros import node_main
from cea_arm_ros.controller_names import NODE_NAME as CONTROLLER_NODE
from cea_arm_sim.sim_node import SimNode

SIM_NODE = "cea_arm_sim"


def main(args=None) -> int:
    argv = node_main.command_line(args, f"robot [{EXIT_ON_CONFLICT}] [--ros-args -p mode:=lockstep ...]", __doc__,
                                  flags=(EXIT_ON_CONFLICT,))
    node_main.init(args)
    return node_main.run_together([
        node_main.NodeSpec(lambda: ControllerNode(EXIT_ON_CONFLICT in argv), CONTROLLER_NODE, events=True,
                           until=lambda node: node.stopped),
        node_main.NodeSpec(SimNode, SIM_NODE, events=True),
    ])


if __name__ == "__main__":
    main()

"""``container``: several nodes of the stack in one process.

    ros2 run cea_arm_bringup container NODE [NODE ...] [--exit-on-conflict] [--ros-args ...]

NODE is any of ``sim``, ``controller``, ``planner``, ``recorder``, ``arm_markers``: the nodes
``cea_arm_sim``, ``cea_arm_controller``, ``cea_arm_planner``, ``cea_arm_recorder`` and
``cea_arm_markers``, exactly as their own executables start them, in one interpreter and one
DDS participant. Messages between them stay in the process (the simulator's state and the
controller's answer do not go through shared memory) and the interpreter, rclpy and the
model's compiled kernels are loaded once. Each node keeps its executor and thread
(``cea_arm_ros.node_main.run_together``); they are built in the stack's start order (recorder,
controller, planner, arm_markers, the simulator last) and end together: on SIGINT / SIGTERM, or
when the controller stops itself (``--exit-on-conflict``), with the largest exit status.

ROS arguments are the nodes' together: a ``--params-file`` keyed by node name (the stack's
``config/stack.yaml``) and ``-r __ns:=`` apply to all; a parameter or a remapping for one node
is scoped to it: ``-p cea_arm_sim:payload_mass:=3.0``, ``-p cea_arm_controller:law:=computed_torque``
(a ``-p name:=value`` without a node goes to every node, and those that have no such parameter
warn). Each node's own ``--help`` (``sim --help``, ...) lists its parameters.
"""

from __future__ import annotations

import sys

from cea_arm_ros import node_main

#: NODE -> (node name, what its own executable is); in the order a container builds them.
NODES = {
    "recorder": ("cea_arm_recorder", "cea_arm_bag recorder"),
    "controller": ("cea_arm_controller", "cea_arm_control controller"),
    "planner": ("cea_arm_planner", "cea_arm_planner planner"),
    "arm_markers": ("cea_arm_markers", "cea_arm_bringup arm_markers"),
    "sim": ("cea_arm_sim", "cea_arm_sim sim"),
}
USAGE = f"container NODE [NODE ...] [--exit-on-conflict] [--ros-args ...] (NODE: {', '.join(NODES)})"


def node_spec(key: str, exit_on_conflict: bool) -> node_main.NodeSpec:
    """How to build and spin NODE ``key`` (imported only when asked for)."""
    name = NODES[key][0]
    if key == "sim":
        from cea_arm_sim.sim_node import SimNode
        return node_main.NodeSpec(SimNode, name, events=True)
    if key == "controller":
        from cea_arm_control.controller_node import ControllerNode
        return node_main.NodeSpec(lambda: ControllerNode(exit_on_conflict), name, events=True,
                                  until=lambda node: node.stopped)
    if key == "planner":
        from cea_arm_planner.planner_node import PlannerNode
        return node_main.NodeSpec(PlannerNode, name)
    if key == "recorder":
        from cea_arm_bag import BagError
        from cea_arm_bag.recorder import Recorder
        return node_main.NodeSpec(Recorder, name, errors=(BagError, ValueError))
    from .arm_markers import ArmMarkers
    return node_main.NodeSpec(ArmMarkers, name)


def main(args=None) -> int:
    from cea_arm_control.controller_node import EXIT_ON_CONFLICT

    args = sys.argv if args is None else args
    wanted = [a for a in node_main.without_ros_args(args, "container")[1:] if not a.startswith("-")]
    argv = node_main.command_line(args, USAGE, __doc__, positional=len(wanted), flags=(EXIT_ON_CONFLICT,))
    unknown = [a for a in wanted if a not in NODES]
    if not wanted or unknown or len(set(wanted)) != len(wanted):
        what = (f"unknown node {unknown[0]}" if unknown else "no node named" if not wanted
                else "a node named twice")
        print(f"usage: {USAGE} ({what}; --help for help)", file=sys.stderr)
        raise SystemExit(node_main.EXIT_USAGE)
    node_main.init(args)
    return node_main.run_together([node_spec(key, EXIT_ON_CONFLICT in argv) for key in NODES if key in wanted])


if __name__ == "__main__":
    sys.exit(main())

"""Endpoints of the ROS graph named by their node.

``get_publishers_info_by_topic`` and ``get_subscriptions_info_by_topic`` give each endpoint its
node's name and namespace; while discovery of that node's participant is still under way, rmw
gives the placeholders ``UNKNOWN_NODE`` / ``_NODE_NAMESPACE_UNKNOWN_`` instead.
"""

from __future__ import annotations

#: rmw's node name of an endpoint whose node is not known yet.
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"


def endpoint_node(info) -> str | None:
    """The fully qualified name of the node of endpoint ``info`` (an rclpy ``TopicEndpointInfo``),
    e.g. ``/arm1/cea_arm_controller``; None while the graph does not know the node yet."""
    if not info.node_name or info.node_name == UNKNOWN_NODE:
        return None
    return info.node_namespace.rstrip("/") + "/" + info.node_name

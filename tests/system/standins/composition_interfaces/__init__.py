"""Test-only stand-in for ROS 2's ``composition_interfaces`` (not on PyPI).

``launch_ros`` imports ``composition_interfaces.srv`` at start-up for composable-node
loading, which the stack never uses; the system tests put this folder on the path only
where the real package is missing. Any use of its services raises (``srv``).
"""

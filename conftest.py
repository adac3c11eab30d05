"""Workspace-wide pytest set-up: keep DDS on this machine, load the ROS test fixtures."""

import os

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

pytest_plugins = ["cea_arm_ros.testing"]

"""Workspace-wide pytest set-up: keep DDS on this machine, load the ROS test fixtures, mark
the tests that must run alone (``serial``: scripts/test.sh runs them after the others, on one
worker, so that no other test's load moves their timing)."""

import os

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

pytest_plugins = ["cea_arm_ros.testing"]


def pytest_collection_modifyitems(config, items):
    """Every test in realtime mode (its name or parameters say so) and every one that may be
    tried again on a loaded machine (``flaky``) is ``serial`` too."""
    for item in items:
        if item.get_closest_marker("serial") is None and (
                "realtime" in item.nodeid or item.get_closest_marker("flaky") is not None):
            item.add_marker(pytest.mark.serial)

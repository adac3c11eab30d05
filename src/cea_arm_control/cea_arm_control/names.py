"""Deprecated: the controller's names moved to ``cea_arm_ros.controller_names`` (below the node
packages, so the planner and the demo need not import the controller's package)."""

import warnings

from cea_arm_ros.controller_names import NODE_NAME, TRAJECTORY_INTAKE_SUFFIX, trajectory_reader  # noqa: F401

warnings.warn("cea_arm_control.names is deprecated: import cea_arm_ros.controller_names", DeprecationWarning,
              stacklevel=2)

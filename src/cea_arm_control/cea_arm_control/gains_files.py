"""The controller's params files: where they are installed, how gains are read from them.

``controller.yaml`` sets the controller's defaults (the law; its gains are the declared
defaults, the model's designed gains, ``cea_arm_model.gains``); ``controller_report_gains.yaml``
holds the report's gains, written by ``python -m cea_arm_control.generate_config``. The gain
parameters themselves, declared by the controller and the planner, are
``cea_arm_ros.control_parameters.gain_parameters``.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import yaml

from cea_arm_model.checks import joint_vector

PACKAGE = "cea_arm_control"
DESIGNED_GAINS_FILE = "controller.yaml"
REPORT_GAINS_FILE = "controller_report_gains.yaml"
#: The params-file key that matches the node under any name and namespace.
NODE_KEY = "/**"


def installed_config(name: str) -> Path:
    """``share/cea_arm_control/config/<name>`` of the installed package."""
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory(PACKAGE)) / "config" / name


def read_gains(path: str | Path, prefix: str = "") -> tuple[np.ndarray, np.ndarray]:
    """(kp (6,), kd (6,)) from a ROS 2 params file (e.g. the report's gains); ``prefix``
    "computed_torque_" reads the computed-torque gains.

    Raises ValueError naming the file and what is missing.
    """
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
        params = doc[NODE_KEY]["ros__parameters"]
        kp, kd = params[prefix + "kp"], params[prefix + "kd"]
    except (OSError, yaml.YAMLError, KeyError, TypeError) as err:
        raise ValueError(f"{path}: no '{NODE_KEY}: ros__parameters: {prefix}kp/{prefix}kd' gains ({err!r})") from err
    return joint_vector(kp, f"{path}: {prefix}kp"), joint_vector(kd, f"{path}: {prefix}kd")


def designed_gains(prefix: str = "") -> tuple[np.ndarray, np.ndarray]:
    """Deprecated: ``cea_arm_model.gains.designed_gains(law)`` (``prefix`` "computed_torque_"
    for computed torque)."""
    from cea_arm_model.gains import designed_gains as model_designed_gains

    warnings.warn("cea_arm_control.gains_files.designed_gains is deprecated: use cea_arm_model.gains.designed_gains",
                  DeprecationWarning, stacklevel=2)
    return model_designed_gains("computed_torque" if prefix == "computed_torque_" else "pd_gravity")


def gain_parameters(note: str = ""):
    """Deprecated: ``cea_arm_ros.control_parameters.gain_parameters``."""
    from cea_arm_ros.control_parameters import gain_parameters as shared

    warnings.warn("cea_arm_control.gains_files.gain_parameters is deprecated: use "
                  "cea_arm_ros.control_parameters.gain_parameters", DeprecationWarning, stacklevel=2)
    return shared(note)

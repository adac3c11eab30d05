"""The controller's params files: where they are installed, how gains are read from them.

``controller.yaml`` holds the gains designed for the 1 ms period
(``cea_arm_model.control_design.design_pd_gains``) and ``controller_report_gains.yaml``
the report's gains; both are written by ``python -m cea_arm_control.generate_config``.
The controller's ``kp``/``kd`` parameters (``gain_parameters``) take their defaults from the
installed ``controller.yaml``, so that the default is the design without running the design
(seconds) at every start; the planner declares the same two parameters, with the same
defaults, for its tracking bound.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from cea_arm_model.checks import joint_vector
from cea_arm_ros.parameters import Param

from .pd_gravity_law import check_gains

PACKAGE = "cea_arm_control"
DESIGNED_GAINS_FILE = "controller.yaml"
REPORT_GAINS_FILE = "controller_report_gains.yaml"
#: The params-file key that matches the node under any name and namespace.
NODE_KEY = "/**"


def installed_config(name: str) -> Path:
    """``share/cea_arm_control/config/<name>`` of the installed package."""
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory(PACKAGE)) / "config" / name


def read_gains(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(kp (6,), kd (6,)) from a ROS 2 params file written by generate_config.

    Raises ValueError naming the file and what is missing.
    """
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
        params = doc[NODE_KEY]["ros__parameters"]
        kp, kd = params["kp"], params["kd"]
    except (OSError, yaml.YAMLError, KeyError, TypeError) as err:
        raise ValueError(f"{path}: no '{NODE_KEY}: ros__parameters: kp/kd' gains ({err!r})") from err
    return joint_vector(kp, f"{path}: kp"), joint_vector(kd, f"{path}: kd")


def designed_gains() -> tuple[np.ndarray, np.ndarray]:
    """The default gains: those of the installed controller.yaml."""
    return read_gains(installed_config(DESIGNED_GAINS_FILE))


def gain_parameters(note: str = "") -> tuple[Param, Param]:
    """The ``kp`` and ``kd`` parameters of the controller (and of the planner, whose tracking
    bound uses them), defaults ``designed_gains()``; ``note`` ends both descriptions."""
    kp, kd = designed_gains()
    return (Param("kp", list[float], kp.tolist(),
                  "Proportional gains Kp, 6 values >= 0 [N m/rad], joint1..joint6. Default: those of "
                  "share/cea_arm_control/config/controller.yaml, generated from "
                  "cea_arm_model.control_design.design_pd_gains(params, 1 ms)." + note, validator=check_gains),
            Param("kd", list[float], kd.tolist(),
                  "Derivative gains Kd, 6 values >= 0 [N m s/rad], joint1..joint6. Default: the same gain "
                  "design." + note, validator=check_gains))

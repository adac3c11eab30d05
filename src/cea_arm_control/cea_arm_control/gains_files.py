"""The controller's params files: where they are installed, how gains are read from them.

``controller.yaml`` holds the gains designed for the 1 ms period
(``cea_arm_model.control_design.design_pd_gains``, for PD + gravity and for computed
torque) and ``controller_report_gains.yaml`` the report's gains; both are written by
``python -m cea_arm_control.generate_config``. The controller's gain parameters
(``gain_parameters``: ``kp``, ``kd``, ``computed_torque_kp``, ``computed_torque_kd``) take their
defaults from the installed ``controller.yaml``, so that the default is the design without
running the design (seconds) at every start; with them comes ``law``, the law the controller
runs. The planner declares ``kp`` and ``law`` too, with the same defaults, for its tracking bound.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np
import yaml

from cea_arm_model.checks import joint_vector
from cea_arm_model.control_law import LAWS
from cea_arm_ros.parameters import Param, one_of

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


def read_gains(path: str | Path, prefix: str = "") -> tuple[np.ndarray, np.ndarray]:
    """(kp (6,), kd (6,)) from a ROS 2 params file written by generate_config; ``prefix``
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
    """The default gains: those of the installed controller.yaml (``prefix`` as ``read_gains``)."""
    return read_gains(installed_config(DESIGNED_GAINS_FILE), prefix)


class GainParameters(NamedTuple):
    """The controller's gain parameters and its law (see ``gain_parameters``)."""

    kp: Param
    kd: Param
    law: Param
    computed_torque_kp: Param
    computed_torque_kd: Param


def gain_parameters(note: str = "") -> GainParameters:
    """The ``kp``, ``kd``, ``law``, ``computed_torque_kp`` and ``computed_torque_kd`` parameters of
    the controller (the planner's tracking bound uses ``kp`` and ``law``), gain defaults
    ``designed_gains()``; ``note`` ends the descriptions of kp, kd and law."""
    kp, kd = designed_gains()
    ct_kp, ct_kd = designed_gains("computed_torque_")
    return GainParameters(
            Param("kp", list[float], kp.tolist(),
                  "Proportional gains Kp, 6 values >= 0 [N m/rad], joint1..joint6. Default: those of "
                  "share/cea_arm_control/config/controller.yaml, generated from "
                  "cea_arm_model.control_design.design_pd_gains(params, 1 ms)." + note, validator=check_gains),
            Param("kd", list[float], kd.tolist(),
                  "Derivative gains Kd, 6 values >= 0 [N m s/rad], joint1..joint6. Default: the same gain "
                  "design." + note, validator=check_gains),
            Param("law", str, "pd_gravity",
                  "The control law: 'pd_gravity' (the report's Kp e + Kd edot + G(q), gains kp, kd) or "
                  "'computed_torque' (A(q) (qddot_d + Kp e + Kd edot) + C + G + Fv qdot with the controller's "
                  "model, gains computed_torque_kp, computed_torque_kd). Read at start-up." + note,
                  read_only=True, validator=one_of(LAWS)),
            Param("computed_torque_kp", list[float], ct_kp.tolist(),
                  "Computed-torque proportional gains, 6 values >= 0 [1/s^2] (they act on accelerations), "
                  "joint1..joint6; used when law is computed_torque. Default: controller.yaml, from "
                  "design_pd_gains(params, 1 ms, law='computed_torque').", validator=check_gains),
            Param("computed_torque_kd", list[float], ct_kd.tolist(),
                  "Computed-torque derivative gains, 6 values >= 0 [1/s], joint1..joint6; used when law is "
                  "computed_torque. Default: the same design.", validator=check_gains))

"""The controller's gains and law as node parameters: one definition, declared by the
controller (which runs the law) and by the planner (whose tracking bound uses ``kp`` and
``law``), so that both read the same names, types, ranges and defaults.

The gain defaults are the model's designed gains (``cea_arm_model.gains.designed_gains``: the
generated ``data/designed_gains.toml`` of cea_arm_model, from ``design_pd_gains`` at 1 ms),
read, not designed, at every start.
"""

from __future__ import annotations

from typing import NamedTuple

from cea_arm_model.control_law import LAWS, check_gains
from cea_arm_model.gains import designed_gains

from .parameters import Param, one_of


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
    ``designed_gains``; ``note`` ends the descriptions of kp, kd and law."""
    kp, kd = designed_gains("pd_gravity")
    ct_kp, ct_kd = designed_gains("computed_torque")
    return GainParameters(
            Param("kp", list[float], kp.tolist(),
                  "Proportional gains Kp, 6 values >= 0 [N m/rad], joint1..joint6. Default: the model's designed "
                  "gains (cea_arm_model's data/designed_gains.toml, generated from "
                  "cea_arm_model.control_design.design_pd_gains(params, 1 ms))." + note, validator=check_gains),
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
                  "joint1..joint6; used when law is computed_torque. Default: the model's designed gains, from "
                  "design_pd_gains(params, 1 ms, law='computed_torque').", validator=check_gains),
            Param("computed_torque_kd", list[float], ct_kd.tolist(),
                  "Computed-torque derivative gains, 6 values >= 0 [1/s], joint1..joint6; used when law is "
                  "computed_torque. Default: the same design.", validator=check_gains))

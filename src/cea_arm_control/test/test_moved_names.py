"""The controller package's old module names still import, with a deprecation warning, and
give the objects that moved: the laws to ``cea_arm_model.control_law``, the names to
``cea_arm_ros.controller_names``, the gain parameters to ``cea_arm_ros.control_parameters``
and the designed gains to ``cea_arm_model.gains``."""

import importlib
import sys

import numpy as np
import pytest

from cea_arm_model import control_law, gains
from cea_arm_ros import control_parameters, controller_names


@pytest.mark.parametrize("old, new, names", [
    ("cea_arm_control.names", controller_names, ["NODE_NAME", "TRAJECTORY_INTAKE_SUFFIX", "trajectory_reader"]),
    ("cea_arm_control.pd_gravity_law", control_law,
     ["PdGravityLaw", "ComputedTorqueLaw", "make_law", "gravity_function", "check_gains", "check_limits", "LawOutput"]),
])
def test_old_modules_warn_and_are_the_new_objects(old, new, names):
    sys.modules.pop(old, None)
    with pytest.warns(DeprecationWarning, match=f"{old} is deprecated: import {new.__name__}"):
        module = importlib.import_module(old)
    assert all(getattr(module, name) is getattr(new, name) for name in names)


def test_old_gain_functions_warn_and_give_the_same_values():
    from cea_arm_control import gains_files

    with pytest.warns(DeprecationWarning, match="cea_arm_ros.control_parameters.gain_parameters"):
        old = gains_files.gain_parameters(" x")
    new = control_parameters.gain_parameters(" x")
    assert [(p.name, p.type, p.default, p.description, p.read_only) for p in old] == \
        [(p.name, p.type, p.default, p.description, p.read_only) for p in new]
    for prefix, law in (("", "pd_gravity"), ("computed_torque_", "computed_torque")):
        with pytest.warns(DeprecationWarning, match="cea_arm_model.gains.designed_gains"):
            kp, kd = gains_files.designed_gains(prefix)
        want_kp, want_kd = gains.designed_gains(law)
        np.testing.assert_array_equal(kp, want_kp)
        np.testing.assert_array_equal(kd, want_kd)

"""The gain and law parameters controller and planner declare (``control_parameters``): their
names, types and constraints, and defaults that are the model's designed gains."""

import numpy as np
import pytest

from cea_arm_model.gains import designed_gains
from cea_arm_ros.control_parameters import gain_parameters
from cea_arm_ros.parameters import ParameterError, ParameterSpec


def test_names_defaults_and_checks():
    params = gain_parameters(" NOTE")
    assert [p.name for p in params] == ["kp", "kd", "law", "computed_torque_kp", "computed_torque_kd"]
    for law, (kp, kd) in (("pd_gravity", (params.kp, params.kd)),
                          ("computed_torque", (params.computed_torque_kp, params.computed_torque_kd))):
        want_kp, want_kd = designed_gains(law)
        assert kp.type == list[float] and kd.type == list[float]
        np.testing.assert_array_equal(kp.default, want_kp)
        np.testing.assert_array_equal(kd.default, want_kd)
    assert params.law.default == "pd_gravity" and params.law.read_only
    assert all(p.description.endswith(" NOTE") for p in (params.kp, params.kd, params.law))
    spec = ParameterSpec(*params)
    spec.check("law", "computed_torque")
    with pytest.raises(ParameterError, match="law"):
        spec.check("law", "pid")
    with pytest.raises(ParameterError, match="kp"):
        spec.check("kp", [-1.0] * 6)

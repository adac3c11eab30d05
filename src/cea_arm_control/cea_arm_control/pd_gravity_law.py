"""Deprecated: the control laws' per-update objects moved to the model,
``cea_arm_model.control_law`` (``PdGravityLaw``, ``ComputedTorqueLaw``, ``make_law``, ...)."""

import warnings

from cea_arm_model.control_law import (  # noqa: F401
    ComputedTorqueLaw,
    LawOutput,
    PdGravityLaw,
    check_gains,
    check_limits,
    gravity_function,
    make_law,
)

warnings.warn("cea_arm_control.pd_gravity_law is deprecated: import cea_arm_model.control_law", DeprecationWarning,
              stacklevel=2)

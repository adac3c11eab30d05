"""The joint control laws: the report's PD + gravity and computed torque, both saturated;
for each its reference form, its compiled per-update form and the controller's per-update
object (``PdGravityLaw``, ``ComputedTorqueLaw``; ``make_law`` builds the one a ``law`` names).
One module per law: ``pd_gravity_law``, ``computed_torque_law``; ``common`` what they share.

PD + gravity, ``Gamma = Kp (q_d - q) + Kd (qdot_d - qdot) + G(q)``:

``pd_gravity_torque`` is the reference: torques [N m] at the joints, gains Kp [N m/rad],
Kd [N m s/rad], G(q) [N m] given by the caller (``cea_arm_model.gravity_torque``), the
result clipped to +-``torque_limit``. It is written with numpy ufuncs only, so it takes
arrays (6,) or (N, 6) and, compiled, scalars: the controller's per-update kernel
(``update_kernel``) applies this same function joint by joint. The closed-loop runs
(``control_design.law_torque``) and the controller node both use it.

Computed torque, ``Gamma = A(q) (qddot_d + Kp e + Kd edot) + C(q, qdot) + G(q) + Fv qdot``
with e = q_d - q, edot = qdot_d - qdot: ``computed_torque`` is the reference (A(q) with the
reflected rotor inertia, as ``dynamics.inertia_matrix`` gives it, and the bias
C + G + Fv qdot given by the caller); gains Kp [1/s^2], Kd [1/s] act on accelerations, so
with an exact model each joint's error obeys ``edd + Kd ed + Kp e = 0``. Its per-update
form ``computed_torque_update`` (compiled by ``computed_torque_kernel``) gets
A v + C + G from one recursive Newton-Euler pass with the acceleration v = qddot_d + Kp e +
Kd edot (the same quantity, without forming A).
"""

from __future__ import annotations

from .. import backend  # noqa: F401  (the laws' kernels come from it; tests reset it here)
from ..params import ArmParams
from .common import LAWS, LawOutput, check_gains, check_law, check_limits
from .computed_torque_law import ComputedTorqueLaw, computed_torque, computed_torque_kernel, computed_torque_update
from .pd_gravity_law import PdGravityLaw, gravity_function, pd_gravity_torque, pd_gravity_update, update_kernel


def make_law(law: str, params: ArmParams, values: dict):
    """The controller's law named ``law`` ("pd_gravity" or "computed_torque") from its parameter
    ``values`` (kp, kd or computed_torque_kp, computed_torque_kd; torque_limits)."""
    check_law(law)
    if law == "computed_torque":
        return ComputedTorqueLaw(params, values["computed_torque_kp"], values["computed_torque_kd"],
                                 values["torque_limits"])
    return PdGravityLaw(values["kp"], values["kd"], values["torque_limits"], gravity_function(params))


__all__ = [
    "LAWS", "check_law", "LawOutput", "check_gains", "check_limits", "make_law",
    "pd_gravity_torque", "pd_gravity_update", "update_kernel", "gravity_function", "PdGravityLaw",
    "computed_torque", "computed_torque_update", "computed_torque_kernel", "ComputedTorqueLaw",
]

"""The same arm built in Pinocchio from ``ArmParams``: the independent check of our model.

Used by the tests and the benchmarks only; Pinocchio (PyPI ``pin``) is not a runtime
dependency, so it is imported inside ``build_pinocchio_model``.

The model is a chain of six revolute-Z joints. Joint i sits at the MDH placement
``Rot_x(alpha_i) Trans_x(d_i) Rot_z(theta_offset_i) Trans_z(r_i)`` in its parent, so
Pinocchio's joint frame is our R_i and its ``q`` is the report's ``q``. Bodies carry
``pin.Inertia(m_i, c_i, I_Gi)`` with ``params.inertia_com_physical()`` (body 1 made
physical; only ZZ_1 reaches the dynamics), ``model.armature`` is the reflected rotor
inertia and gravity is ``params.gravity``. The tool frame E is an operational frame
named ``"tool"`` on joint 6. Viscous friction is not in the model: pass
``tau - Fv qdot`` to ``pin.aba``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kinematics import mdh_transform
from .params import ArmParams

TOOL_FRAME = "tool"


@dataclass(frozen=True)
class PinocchioArm:
    """``model`` and ``data`` of Pinocchio, and ``tool_frame_id`` the index of frame E."""

    model: object
    data: object
    tool_frame_id: int


def build_pinocchio_model(params: ArmParams) -> PinocchioArm:
    """Build the Pinocchio model of the arm from ``params`` (see the module docstring)."""
    try:
        import pinocchio as pin
    except ImportError as err:
        raise ImportError(
            "build_pinocchio_model needs Pinocchio (PyPI package 'pin', a test/benchmark-only "
            "dependency): pip install -r requirements-test.txt"
        ) from err

    def placement(row: int):
        g = mdh_transform(params.alpha[row], params.d[row], params.theta_offset[row], params.r[row])
        return pin.SE3(np.array(g[:3, :3]), np.array(g[:3, 3]))

    model = pin.Model()
    model.name = params.name
    inertia_g = params.inertia_com_physical()
    parent = 0
    for i in range(params.n_joints):
        parent = model.addJoint(parent, pin.JointModelRZ(), placement(i), params.joint_names[i])
        model.appendBodyToJoint(
            parent, pin.Inertia(float(params.mass[i]), np.array(params.com[i]), np.array(inertia_g[i])), pin.SE3.Identity()
        )
    model.lowerPositionLimit = np.array(params.q_min)
    model.upperPositionLimit = np.array(params.q_max)
    model.effortLimit = np.array(params.torque_limit)
    model.armature = np.array(params.reflected_inertia)
    model.gravity.linear = np.array(params.gravity)
    frame_id = model.addFrame(pin.Frame(TOOL_FRAME, parent, placement(params.n_joints), pin.FrameType.OP_FRAME))
    return PinocchioArm(model=model, data=model.createData(), tool_frame_id=int(frame_id))

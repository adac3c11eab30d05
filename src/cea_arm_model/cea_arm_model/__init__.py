"""The CEA-LIST 6R arm's model: parameters, kinematics, inverse kinematics, dynamics,
trajectories, control laws, gain design and the simulator's core.

Pure numpy/scipy: nothing here imports ROS. Units SI, angles in radians, ``q`` the
report's joint coordinate. See ``load_params`` for the parameter conventions.
"""

from .bounds import BoxBounds, grid_bounds, joint_grid, refine_bounds
from .cartesian import (
    DEFAULT_ALPHA,
    CartesianPlan,
    line_samples,
    plan_cartesian_line,
)
from .constants import CONTROL_PERIOD, TRACKING_TOLERANCE
from .control_design import (
    PDGains,
    StabilityReport,
    design_pd_gains,
    stability_report,
)
from .dynamics import (
    coriolis_torque,
    forward_dynamics,
    friction_torque,
    gravity_torque,
    inertia_and_gravity,
    inertia_matrix,
    inverse_dynamics,
)
from .integrate import rk4_step
from .inverse_kinematics import IKResult, solve_ik_position
from .kinematics import (
    Manipulability,
    axis_angle_to_rotation,
    com_jacobians,
    euler_zxz_to_rotation,
    forward_kinematics,
    jacobian,
    link_frames,
    mdh_transform,
    rotation_to_axis_angle,
    rotation_to_euler_zxz,
    tool_position,
    velocity_manipulability,
)
from .joints import JOINT_NAMES, N_JOINTS, JointOrderError, joint_order, reorder
from .params import READY, ArmParams, ParamsError, load_params
from .payload import with_payload
from .trajectory import (
    TorqueCheck,
    acceleration_bound,
    check_torques,
    minimum_time,
    minimum_time_per_joint,
    quintic,
)

__all__ = [
    "ArmParams", "ParamsError", "load_params", "READY", "with_payload",
    "JOINT_NAMES", "N_JOINTS", "JointOrderError", "joint_order", "reorder", "CONTROL_PERIOD", "TRACKING_TOLERANCE",
    "mdh_transform", "link_frames", "forward_kinematics", "tool_position", "jacobian", "com_jacobians",
    "rotation_to_axis_angle", "axis_angle_to_rotation", "rotation_to_euler_zxz", "euler_zxz_to_rotation",
    "Manipulability", "velocity_manipulability",
    "inertia_matrix", "gravity_torque", "inertia_and_gravity", "inverse_dynamics", "coriolis_torque",
    "friction_torque", "forward_dynamics", "rk4_step", "solve_ik_position", "IKResult",
    "quintic", "acceleration_bound", "minimum_time_per_joint", "minimum_time", "TorqueCheck", "check_torques",
    "line_samples", "plan_cartesian_line", "CartesianPlan", "DEFAULT_ALPHA",
    "joint_grid", "grid_bounds", "refine_bounds", "BoxBounds",
    "design_pd_gains", "PDGains", "stability_report", "StabilityReport",
]

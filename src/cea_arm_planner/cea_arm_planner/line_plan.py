"""Cartesian goals: the model's closed-loop straight line, checked for the planner's tolerances.

``plan_line`` wraps ``cea_arm_model.cartesian.plan_cartesian_line`` (closed-loop inverse
kinematics with null-space joint-limit avoidance and per-sample refinement) and turns
every way the line can fail into a ``GoalError`` naming the reason: the model's own
failure (outside the workspace, a joint leaving its range, a singular Jacobian, the
refinement not converging), a path further than ``path_tolerance`` from the line, or torques beyond the limits (checked by inverse dynamics on the samples).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cea_arm_model import ArmParams, TorqueCheck, check_torques
from cea_arm_model.cartesian import CartesianPlan, plan_cartesian_line

from .goals import GoalError


@dataclass(frozen=True)
class LinePlan:
    """A planned line: the model's ``plan`` (t, q, qdot, qddot, x_des, x, path_error, ...),
    its ``duration`` [s], straight-line ``length`` [m] and the ``torque`` it needs."""

    plan: CartesianPlan
    duration: float
    length: float
    torque: TorqueCheck


def plan_line(
    params: ArmParams,
    x_goal: np.ndarray,
    q_start: np.ndarray,
    *,
    speed: float,
    sample_period: float,
    alpha: float,
    ramp_time: float,
    path_tolerance: float,
) -> LinePlan:
    """Plan the straight line from the tool position at q_start (6,) to x_goal (3,) [m].

    ``speed`` [m/s] cruise speed, ``sample_period`` [s], ``alpha`` the null-space
    joint-limit avoidance gain, ``ramp_time`` [s] of the speed's rise from rest and fall
    back to it, ``path_tolerance`` [m] the largest distance from the line accepted.
    Raises GoalError with the reason when the line cannot be followed.
    """
    try:
        plan = plan_cartesian_line(params, x_goal, q_start, speed=speed, sample_period=sample_period,
                                   alpha=alpha, ramp_time=ramp_time)
    except ValueError as err:
        raise GoalError(f"cartesian_goal cannot be planned: {err}", "unreachable") from err
    if not plan.ok:  # outside the workspace, a singularity on the way, a joint leaving its range, ...
        raise GoalError(f"cartesian_goal cannot be reached along a straight line inside the joint limits: "
                        f"{plan.reason}", "unreachable")
    if plan.max_path_error > path_tolerance:
        raise GoalError(f"cartesian_goal: the path leaves the line by {plan.max_path_error * 1e3:.4f} mm "
                        f"(tolerance {path_tolerance * 1e3:.4f} mm)", "unreachable")
    torque = check_torques(params, plan.q, plan.qdot, plan.qddot)
    if not torque.ok:
        j = int(np.argmax(torque.ratio))
        raise GoalError(f"cartesian_goal: the line needs {torque.peak[j]:.1f} N m on {params.joint_names[j]} "
                        f"(limit {torque.limit[j]:.0f} N m); lower cartesian_speed or raise ramp_time",
                        "torque_limit")
    return LinePlan(plan=plan, duration=plan.duration, length=float(np.linalg.norm(plan.x_des[-1] - plan.x_des[0])),
                    torque=torque)

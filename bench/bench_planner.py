"""Planning time of the planner node's two goal kinds vs the duration of the motion planned.

* Cartesian: the report's line (Q9-Q11) from q_i = (-pi/2, 0, -pi/2, -pi/2, -pi/2, -pi/2)
  to (0.64, -0.10, 1.14) with the node's defaults (1 m/s, 1 ms samples, avoidance gain
  cea_arm_model.cartesian.DEFAULT_ALPHA, ramp_time 0.2 s): goal <= 0.1x.
* Joint: the report's quintic (Q18) from q_di = (-1, 0, -1, -1, -1, -1) to
  q_df = (0, 1, 0, 0, 0, 0) at minimum time (report's bound, stretched by inverse
  dynamics to 0.9 x the torque limits, and checked against the tracking bound with the
  node's default kp, the controller's), samples every 10 ms: goal <= 0.01x.

"Planning" is what the node does between receiving a goal and publishing: goal and
start checks, the plan with its torque check, and the conversion to message arrays.
Building the rclpy JointTrajectory message from those arrays is timed separately.
Median of several repeats after a warm-up call (numba compile / cache load untimed).

Run: source scripts/env.sh && python bench/bench_planner.py
"""

import numpy as np
from timing import per_call

from cea_arm_model import load_params
from cea_arm_planner.goals import validate_cartesian_goal, validate_joint_goal, validate_start
from cea_arm_planner.inertia_bound import inertia_bound
from cea_arm_planner.joint_plan import plan_joint_move
from cea_arm_planner.line_plan import plan_line
from cea_arm_planner.planner_node import parameter_spec, trajectory_message
from cea_arm_planner.trajectory_arrays import trajectory_arrays

Q_I = np.array([-np.pi / 2, 0, -np.pi / 2, -np.pi / 2, -np.pi / 2, -np.pi / 2])
X_GOAL = (0.64, -0.10, 1.14)
Q_DI = np.array([-1.0, 0, -1, -1, -1, -1])
Q_DF = np.array([0.0, 1, 0, 0, 0, 0])


SPEC = parameter_spec()


def default(name):
    return SPEC[name].default


def main():
    params = load_params()
    mu2, _ = inertia_bound(params, default("inertia_bound_samples"))
    kp = default("kp")  # the controller's default gains

    def cartesian():
        x_goal = validate_cartesian_goal(params, X_GOAL, "", default("base_frame"))
        q0 = validate_start(params, Q_I, default("start_tolerance"))
        line = plan_line(params, x_goal, q0, speed=default("cartesian_speed"), sample_period=default("sample_period"),
                         alpha=default("avoidance_gain"), ramp_time=default("ramp_time"),
                         path_tolerance=default("path_tolerance"))
        return line, trajectory_arrays(line.plan.t, line.plan.q, line.plan.qdot, line.plan.qddot)

    def joint():
        q_goal, duration = validate_joint_goal(params, Q_DF, 0.0)
        q0 = validate_start(params, Q_DI, default("start_tolerance"))
        plan = plan_joint_move(params, q0, q_goal, duration=duration, mu2=mu2,
                               sample_period=default("joint_sample_period"),
                               torque_fraction=default("torque_fraction"),
                               tracking_kp=kp, tracking_tolerance=default("tracking_tolerance"))
        return plan, trajectory_arrays(plan.t, plan.q, plan.qdot, plan.qddot)

    names = list(params.joint_names)
    line, line_arrays = cartesian()
    t_line, _ = per_call(cartesian, number=5)
    t_line_msg, _ = per_call(lambda: trajectory_message(names, line_arrays), number=5)
    print(f"Cartesian line: {line.length:.4f} m, {len(line_arrays)} samples, duration {line.duration:.4f} s, "
          f"path error {line.plan.max_path_error * 1e3:.4f} mm, peak torque ratio {np.max(line.torque.ratio):.3f}")
    print(f"  planning {t_line * 1e3:8.3f} ms -> {t_line / line.duration:.4f}x the line's duration (goal <= 0.1x)")
    print(f"  + message {t_line_msg * 1e3:7.3f} ms -> {(t_line + t_line_msg) / line.duration:.4f}x with it")

    plan, joint_arrays = joint()
    t_joint, _ = per_call(joint, number=20)
    t_joint_msg, _ = per_call(lambda: trajectory_message(names, joint_arrays), number=20)
    print(f"Joint move q_di -> q_df: report's bound {plan.report_bound:.4f} s, torque bound {plan.torque_bound:.4f} s, "
          f"tracking bound {plan.tracking_bound:.4f} s, duration {plan.duration:.4f} s ({'stretched' if plan.stretched else 'not stretched'}), "
          f"{len(joint_arrays)} samples, peak torque ratio {np.max(plan.torque.ratio):.3f}")
    print(f"  planning {t_joint * 1e3:8.3f} ms -> {t_joint / plan.duration:.4f}x the move's duration (goal <= 0.01x)")
    print(f"  + message {t_joint_msg * 1e3:7.3f} ms -> {(t_joint + t_joint_msg) / plan.duration:.4f}x with it")


if __name__ == "__main__":
    main()

"""solve_ik_position (Newton) on the report's cases 1 and 2 vs the same Newton loop written
with Pinocchio's kinematics (computeFrameJacobian + numpy pinv) (goal <= 2x).

Run: source scripts/env.sh && python bench/bench_ik.py
"""

import numpy as np
import pinocchio as pin
from timing import per_call, report

from cea_arm_model import backend, load_params
from cea_arm_model.inverse_kinematics import solve_ik_position
from cea_arm_model.pinocchio_model import build_pinocchio_model

CASES = {  # doc/robot.md, Q8: tolerance 1 mm, at most 100 iterations
    "case 1": ((-0.1, -0.7, 0.3), (-1.57, 0, -1.47, -1.47, -1.47, -1.47)),
    "case 2": ((0.64, -0.10, 1.14), (0, 0.8, 0, 1, 2, 0)),
}
TOL, MAX_ITER = 1e-3, 100


def pin_newton(arm, x_des, q0):
    """The same loop as solve_ik_position(method='newton') on Pinocchio's kinematics."""
    model, data, fid = arm.model, arm.data, arm.tool_frame_id
    q = np.array(q0, dtype=float)
    x = np.asarray(x_des, dtype=float)

    def pos_jac(q):
        jv = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]  # also updates oMf[fid]
        return data.oMf[fid].translation, jv

    pos, jv = pos_jac(q)
    e = x - pos
    err = np.linalg.norm(e)
    k = 0
    while err >= TOL and k < MAX_ITER:
        q = q + np.linalg.pinv(jv) @ e
        k += 1
        pos, jv = pos_jac(q)
        e = x - pos
        err = np.linalg.norm(e)
    return q, k, err


def main():
    params = load_params()
    arm = build_pinocchio_model(params)
    print(f"backend: {'numba' if backend.kernels() else 'numpy'}")
    for name, (x, q0) in CASES.items():
        res = solve_ik_position(params, x, q0, method="newton", tol=TOL, max_iter=MAX_ITER)
        q_pin, k_pin, err_pin = pin_newton(arm, x, q0)
        assert res.iterations == k_pin and np.abs(res.q - q_pin).max() < 1e-12, "the two loops differ"
        print(f"{name}: {res.iterations} iteration(s), error {res.error * 1e3:.4f} mm (pin loop {err_pin * 1e3:.4f} mm)")
        t_ours, _ = per_call(lambda: solve_ik_position(params, x, q0, method="newton", tol=TOL, max_iter=MAX_ITER), number=3000)
        t_pin, _ = per_call(lambda: pin_newton(arm, x, q0), number=3000)
        report(f"solve_ik_position newton, {name} vs Pinocchio Newton loop", t_ours, t_pin, "<= 2x")


if __name__ == "__main__":
    main()

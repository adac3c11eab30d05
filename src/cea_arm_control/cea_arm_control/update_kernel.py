"""The per-update arithmetic of the controller compiled with numba (one call, no temporaries).

From the measured state, the desired polynomial segment and G(q) it computes, joint by
joint, q_d and qdot_d (Horner), the errors, ``Kp e + Kd edot + G`` and the saturation.
``PdGravityLaw.evaluate`` (numpy) is the reference it is tested against.
``KERNEL`` is None when numba is not installed (the controller then uses numpy).
"""

from __future__ import annotations

try:
    from numba import njit
except ImportError:  # pragma: no cover - numba is in requirements.txt
    njit = None


def _update(state, coeffs, tau, gravity, kp, kd, limits, out):
    """state (2, 6): q [rad], qdot [rad/s]; coeffs (6, 6): segment polynomial (rows: powers
    of tau, columns: joints); tau [s] into it; gravity (6,) G(q) [N m]; kp, kd, limits (6,).

    Writes out (4, 6): torque after saturation [N m], q_d - q, qdot_d - qdot, 1.0 where
    saturated. Returns the number of saturated joints.
    """
    n_saturated = 0
    for j in range(state.shape[1]):
        c0, c1, c2, c3, c4, c5 = coeffs[0, j], coeffs[1, j], coeffs[2, j], coeffs[3, j], coeffs[4, j], coeffs[5, j]
        q_des = c0 + tau * (c1 + tau * (c2 + tau * (c3 + tau * (c4 + tau * c5))))
        qdot_des = c1 + tau * (2.0 * c2 + tau * (3.0 * c3 + tau * (4.0 * c4 + tau * 5.0 * c5)))
        e = q_des - state[0, j]
        edot = qdot_des - state[1, j]
        torque = kp[j] * e + kd[j] * edot + gravity[j]
        saturated = 0.0
        if torque > limits[j]:
            torque = limits[j]
            saturated = 1.0
        elif torque < -limits[j]:
            torque = -limits[j]
            saturated = 1.0
        if saturated:
            n_saturated += 1
        out[0, j] = torque
        out[1, j] = e
        out[2, j] = edot
        out[3, j] = saturated
    return n_saturated


KERNEL = njit(cache=True)(_update) if njit is not None else None
PYTHON_UPDATE = _update  # the same function uncompiled (for tests without numba)

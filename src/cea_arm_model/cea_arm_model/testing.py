"""Checks shared by the tests of several packages (numpy.testing only, no pytest).

``check_update_against_reference``: a per-update call (the model's compiled kernels, their
Python source, the controller's ``PdGravityLaw.update`` / ``ComputedTorqueLaw.update``)
against the reference law (``control_law.pd_gravity_torque`` or ``control_law.computed_torque``
with A, C, G from ``dynamics``).
"""

from __future__ import annotations

import numpy as np

from .control_law import check_law, computed_torque, pd_gravity_torque
from .dynamics import coriolis_torque, gravity_torque, inertia_matrix
from .params import ArmParams
from .polynomial import evaluate_polynomial


def check_update_against_reference(update, params: ArmParams, rng: np.random.Generator, kp, kd, torque_limit,
                                   draws: int = 50, law: str = "pd_gravity") -> None:
    """Assert that ``update`` gives the reference law's torque, errors and saturation on
    ``draws`` random cases drawn from ``rng``.

    ``update(state (2, 6), coeffs (6, 6), t [s], g (6,) = G(q) [N m], out (4, 6)) -> number
    saturated``, with ``out`` rows as ``control_law.pd_gravity_update``: torque, q_d - q,
    qdot_d - qdot, saturation flags. Cases: q in the joint box, qdot in [-2, 2] rad/s, a
    random quintic segment (coefficients (6, 6), lowest order first) around q sampled at t in
    [0, 0.2] s. kp, kd, torque_limit (6,) are the gains and limits ``update`` uses. The
    draws must saturate at least once, so the clipping is exercised too. ``law``
    "computed_torque": the reference is ``computed_torque`` with A(q) (``inertia_matrix``) and
    C + G + Fv qdot (``coriolis_torque``, ``gravity_torque``) and qddot_d fed forward.
    """
    check_law(law)
    out = np.zeros((4, 6))
    saw_saturation = False
    for _ in range(draws):
        q = rng.uniform(params.q_min, params.q_max)
        state = np.stack([q, rng.uniform(-2, 2, 6)])
        coeffs = rng.uniform(-1, 1, (6, 6)) * np.array([1, 1, 1, 10, 10, 10])[:, None]
        coeffs[0] += q
        t = float(rng.uniform(0, 0.2))
        g = gravity_torque(params, q)
        n = update(state, coeffs, t, g, out)
        des = evaluate_polynomial(coeffs, t)
        if law == "computed_torque":
            bias = coriolis_torque(params, q, state[1]) + g + params.viscous_friction * state[1]
            torque, saturated = computed_torque(state[0], state[1], des.q, des.qdot, des.qddot,
                                                inertia_matrix(params, q), bias, kp, kd, torque_limit)
        else:
            torque, saturated = pd_gravity_torque(state[0], state[1], des.q, des.qdot, g, kp, kd, torque_limit)
        np.testing.assert_allclose(out[0], torque, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(out[1], des.q - state[0], atol=1e-12)
        np.testing.assert_allclose(out[2], des.qdot - state[1], atol=1e-12)
        np.testing.assert_array_equal(out[3] > 0, saturated)
        assert n == saturated.sum(), (n, saturated)
        saw_saturation |= bool(n)
    assert saw_saturation, "no draw saturated: the clipping was not exercised"

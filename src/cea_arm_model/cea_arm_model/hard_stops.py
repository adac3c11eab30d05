"""The simulator's hard stops: what happens to a joint that leaves [q_min, q_max] during a step.

``apply_hard_stops`` is the one implementation of the rule, applied after every physics
step. It is plain Python on (6,) arrays, joint by joint, so that the numpy path of
``simulation.ArmSimulation`` runs it as it is and ``fast.rk4_period`` (the simulator's
period in one numba call) compiles the very same function; the two paths therefore give
bit-identical states and contacts (checked in test_simulation.py).

The rule: if some joint left its range in the step, every joint is clipped to its limits,
a velocity pointing into a stop becomes 0, and ``in_contact`` becomes the joints touching
a limit (outside it before clipping, or exactly on it); a joint that starts touching is
recorded as a contact. Otherwise, while some joint is in contact, ``in_contact`` becomes
the joints exactly at a limit (a joint moving off its stop leaves contact).
"""

from __future__ import annotations

#: Side codes in the contacts array.
LOWER, UPPER = 0, 1


def apply_hard_stops(q, qdot, q_min, q_max, in_contact, contacts, n_contacts, step):
    """Apply the hard stops to the state (q, qdot) (6,) after physics step ``step`` (1-based).

    q, qdot are changed in place; ``in_contact`` (6,) bool is updated in place; each new
    contact is written to row ``n_contacts`` onwards of ``contacts`` (K, 3) int64 as (joint
    index, LOWER | UPPER, step). Returns the number of contacts written so far.
    """
    crossed = False
    touching_before = False
    for i in range(q.shape[0]):
        if q[i] < q_min[i] or q[i] > q_max[i]:
            crossed = True
        if in_contact[i]:
            touching_before = True
    if crossed:
        for i in range(q.shape[0]):
            low = q[i] < q_min[i]
            high = q[i] > q_max[i]
            qi = min(max(q[i], q_min[i]), q_max[i])
            if low and qdot[i] < 0.0:
                qdot[i] = 0.0
            if high and qdot[i] > 0.0:
                qdot[i] = 0.0
            touching = low or high or qi == q_min[i] or qi == q_max[i]
            if touching and not in_contact[i]:
                contacts[n_contacts, 0] = i
                contacts[n_contacts, 1] = LOWER if qi == q_min[i] else UPPER
                contacts[n_contacts, 2] = step
                n_contacts += 1
            in_contact[i] = touching
            q[i] = qi
    elif touching_before:
        for i in range(q.shape[0]):
            in_contact[i] = q[i] == q_min[i] or q[i] == q_max[i]
    return n_contacts

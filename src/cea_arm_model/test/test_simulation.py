"""Unit tests of the simulator core (no ROS): commands, period arithmetic, physics, stops, brakes."""

import numpy as np
import pytest

from cea_arm_model import gravity_torque, load_params, rk4_step
from cea_arm_model.simulation import ArmSimulation, CommandError, check_command, steps_per_period

PARAMS = load_params()
NAMES = list(PARAMS.joint_names)
Q_DI = np.array([-1.0, 0.0, -1.0, -1.0, -1.0, -1.0])   # the report's q_di (doc/robot.md)


def make_sim(**kw):
    args = dict(physics_step=1e-4, publish_rate=1000.0, q_init=Q_DI)
    args.update(kw)
    return ArmSimulation(PARAMS, **args)


def test_command_in_order_and_reordered_by_name():
    rng = np.random.default_rng(0)
    tau = rng.normal(size=6)
    np.testing.assert_array_equal(check_command(NAMES, tau, NAMES), tau)
    perm = rng.permutation(6)
    np.testing.assert_array_equal(check_command([NAMES[i] for i in perm], tau[perm], NAMES), tau)


@pytest.mark.parametrize("names, efforts, match", [
    (NAMES[:5] + ["elbow"], [0.0] * 6, r"unknown joint names \['elbow'\]"),
    (NAMES[:5], [0.0] * 5, r"missing joints \['joint6'\]"),
    (NAMES + ["joint1"], [0.0] * 7, r"repeated joint names \['joint1'\]"),
    (NAMES, [0.0] * 5, "wrong lengths: 6 names but 5 efforts"),
    (NAMES, [0.0, np.nan, 0, 0, 0, 0], r"non-finite effort.*joint2"),
    (NAMES, [0.0, 0, 0, 0, 0, -np.inf], r"non-finite effort.*joint6"),
    ([], [], r"missing joints \['joint1', 'joint2'"),
])
def test_bad_commands_say_what(names, efforts, match):
    with pytest.raises(CommandError, match=match):
        check_command(names, efforts, NAMES)


def test_publish_period_must_be_whole_multiple_of_step():
    assert steps_per_period(1e-4, 1000.0) == 10
    assert steps_per_period(1e-3, 1000.0) == 1
    with pytest.raises(ValueError, match="whole multiple"):
        steps_per_period(3e-4, 1000.0)
    with pytest.raises(ValueError, match="whole multiple"):
        steps_per_period(2e-3, 1000.0)
    with pytest.raises(ValueError, match="physics_step"):
        steps_per_period(0.0, 1000.0)
    with pytest.raises(ValueError, match="publish_rate"):
        steps_per_period(1e-4, float("nan"))


def test_bad_initial_state_and_limits_refused():
    with pytest.raises(ValueError, match="initial_positions: joints \\[1\\] are outside"):
        make_sim(q_init=[0.5, 0, -1, -1, -1, -1])
    with pytest.raises(ValueError,
                       match=r"initial_positions: expected shape \(6,\), got \(5,\) \(5 values for 6 joints\)"):
        make_sim(q_init=[0.0] * 5)
    with pytest.raises(ValueError, match="torque_limits: every limit must be > 0"):
        make_sim(torque_limit=[1, 1, 1, 1, 1, 0])


def test_period_matches_offline_rk4_and_time_is_exact():
    rng = np.random.default_rng(0)
    sim = make_sim()
    tau = gravity_torque(PARAMS, Q_DI) + rng.normal(scale=5.0, size=6)
    q, qdot = Q_DI.copy(), np.zeros(6)
    for _ in range(50):
        sim.advance(tau)
        for _ in range(10):
            q, qdot = rk4_step(PARAMS, q, qdot, tau, 1e-4)
    np.testing.assert_array_equal(sim.q, q)
    np.testing.assert_array_equal(sim.qdot, qdot)
    assert sim.time_ns == 50 * 1_000_000
    np.testing.assert_array_equal(sim.applied, tau)


def test_gravity_torque_holds_the_arm():
    sim = make_sim()
    tau = gravity_torque(PARAMS, Q_DI)
    for _ in range(200):
        sim.advance(gravity_torque(PARAMS, sim.q))
    assert np.abs(sim.q - Q_DI).max() < 1e-9
    assert np.abs(tau).max() > 1.0          # gravity really loads the joints here


def test_saturation_clips_and_counts():
    sim = make_sim()
    lim = PARAMS.torque_limit
    tau = np.zeros(6)
    tau[0], tau[4] = 2 * lim[0], -3 * lim[4]
    sim.advance(tau)
    sim.advance(tau)
    expected = np.zeros(6)
    expected[0], expected[4] = lim[0], -lim[4]
    np.testing.assert_array_equal(sim.applied, expected)
    assert sim.saturated_commands == 2
    assert sim.saturations.tolist() == [2, 0, 0, 0, 2, 0]
    sim.advance(0.5 * lim)
    assert sim.saturated_commands == 2


def test_hard_stop_clamps_and_zeroes_velocity_once_per_contact():
    q0 = Q_DI.copy()
    q0[0] = PARAMS.q_max[0] - 1e-3          # joint1 just below its upper limit (0 rad)
    sim = make_sim(q_init=q0)
    push = gravity_torque(PARAMS, q0)
    push[0] = PARAMS.torque_limit[0]        # drive joint1 into the stop
    contacts = []
    for _ in range(100):
        contacts += sim.advance(push).contacts
    assert [c[:2] for c in contacts] == [(0, "upper")]     # one contact, reported once
    assert sim.q[0] == PARAMS.q_max[0]
    assert sim.qdot[0] == 0.0
    assert np.all(sim.q >= PARAMS.q_min) and np.all(sim.q <= PARAMS.q_max)
    pull = push.copy()
    pull[0] = -PARAMS.torque_limit[0]       # leave the stop, then hit it again
    for _ in range(20):
        contacts += sim.advance(pull).contacts
    assert sim.q[0] < PARAMS.q_max[0]
    for _ in range(200):
        contacts += sim.advance(push).contacts
    assert [c[:2] for c in contacts] == [(0, "upper"), (0, "upper")]
    assert all(0 < c[2] <= 1e-3 for c in contacts)


def test_brakes_hold_and_reset_returns_to_initial_state():
    sim = make_sim(qdot_init=[0.1, 0, 0, 0, 0, 0])
    sim.advance(np.zeros(6))
    held = sim.q.copy()
    sim.advance(np.full(6, 100.0), braked=True)
    np.testing.assert_array_equal(sim.q, held)
    np.testing.assert_array_equal(sim.qdot, np.zeros(6))
    np.testing.assert_array_equal(sim.applied, np.zeros(6))
    t = sim.time_ns
    sim.reset_step()
    assert sim.time_ns == t + sim.period_ns       # stamps never go back
    np.testing.assert_array_equal(sim.q, Q_DI)
    np.testing.assert_array_equal(sim.qdot, [0.1, 0, 0, 0, 0, 0])


def test_two_runs_identical():
    rng = np.random.default_rng(0)
    taus = rng.normal(scale=20.0, size=(30, 6))
    runs = []
    for _ in range(2):
        sim = make_sim()
        states = []
        for tau in taus:
            sim.advance(tau)
            states.append(np.concatenate([sim.q, sim.qdot]))
        runs.append(np.array(states))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_lower_hard_stop_reports_lower_side():
    q0 = Q_DI.copy()
    q0[1] = PARAMS.q_min[1] + 1e-3          # joint2 just above its lower limit (-pi/2)
    sim = make_sim(q_init=q0)
    push = gravity_torque(PARAMS, q0)
    push[1] = -PARAMS.torque_limit[1]
    contacts = []
    for _ in range(100):
        contacts += sim.advance(push).contacts
    assert [c[:2] for c in contacts] == [(1, "lower")]
    assert sim.q[1] == PARAMS.q_min[1] and sim.qdot[1] == 0.0


def test_compiled_period_matches_step_by_step_path_bit_for_bit():
    """The period kernel (cea_arm_model.fast.rk4_period, used with numba) against the
    step-by-step rk4_step path, through free motion, saturation and hard-stop contacts."""
    sim = make_sim()
    if sim._fast is None:
        pytest.skip("numba kernels disabled: only the step-by-step path exists")
    reference = make_sim()
    reference._fast = None                       # the step-by-step path
    rng = np.random.default_rng(0)
    n = 1500
    taus = rng.normal(0.0, 1.0, (n, 6)) * sim.params.torque_limit * 1.5
    taus *= np.sign(np.sin(np.arange(n) / 300.0))[:, None]
    contacts = []
    for tau in taus:
        fused, stepped = sim.advance(tau), reference.advance(tau)
        assert fused.contacts == stepped.contacts
        contacts += fused.contacts
        assert np.array_equal(sim.q, reference.q) and np.array_equal(sim.qdot, reference.qdot)
        assert np.array_equal(sim.in_contact, reference.in_contact)
    assert contacts, "the torques must drive some joint into a hard stop"


def test_an_arm_without_hard_stops_passes_its_limits():
    """hard_stops=False (the report's model): the same push that stops joint 2 on its lower limit
    carries it past, with no contact; a start outside the limits is accepted there and refused
    where the stops act."""
    q0 = Q_DI.copy()
    q0[1] = PARAMS.q_min[1] + 1e-3
    push = gravity_torque(PARAMS, q0)
    push[1] = -PARAMS.torque_limit[1]
    stopped, free = make_sim(q_init=q0), make_sim(q_init=q0, hard_stops=False)
    contacts = []
    for _ in range(100):
        stopped.advance(push)
        contacts += free.advance(push).contacts
    assert stopped.q[1] == PARAMS.q_min[1]
    assert free.q[1] < PARAMS.q_min[1] - 1e-2 and contacts == [] and not free.in_contact.any()
    past = q0.copy()
    past[1] = PARAMS.q_min[1] - 0.1
    assert make_sim(q_init=past, hard_stops=False).q[1] == past[1]
    with pytest.raises(ValueError, match=r"initial_positions: joints \[2\] are outside the joint limits"):
        make_sim(q_init=past)

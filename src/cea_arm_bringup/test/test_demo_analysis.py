"""The demo's verdict logic (cea_arm_bringup.demo_analysis) on synthetic runs, no ROS needed.

Each check is shown to flip when the one thing it watches is broken: numbers come from
the model (forward kinematics, torque limits, joint limits).
"""

import numpy as np

from cea_arm_model import gravity_torque, load_params, tool_position
from cea_arm_report.scenario import load_report_scenario
from cea_arm_bag.run_data import RecordedMotion
from cea_arm_bringup.demo_analysis import Run, evaluate


def _still_run(params, q, line_end):
    """The arm held at q for 3 s at 1 kHz; three (held) plans; a line to ``line_end``."""
    t = np.arange(3001) * 1e-3
    qs = np.tile(q, (len(t), 1))
    hold = np.array([q, q])
    trajs = [RecordedMotion(t0, np.array([0.0, 0.2]), hold) for t0 in (0.5, 1.2, 1.9)]
    return Run(t=t, q=qs, qdot=np.zeros_like(qs), effort=np.tile(gravity_torque(params, q), (len(t), 1)),
               t_error=t.copy(), error=np.zeros_like(qs), trajectories=trajs, cartesian_goals=[line_end])


def _verdicts(summary):
    return {c.name: c.passed for c in summary.checks}


def test_each_check_flips_on_its_own_fault():
    params = load_params()
    rep = load_report_scenario()
    q = np.asarray(rep.q_i)
    good = _verdicts(evaluate(_still_run(params, q, tool_position(params, q)), params))
    # A line whose target is the tool's own position: every check holds.
    assert all(good.values()), [n for n, ok in good.items() if not ok]

    run = _still_run(params, q, tool_position(params, q))
    run.error[1500, 2] = 0.06
    v = _verdicts(evaluate(run, params))
    assert not v["joint3 tracking error"] and v["joint2 tracking error"]

    run = _still_run(params, q, tool_position(params, q))
    run.effort[100, 4] = params.torque_limit[4]  # at the limit = saturated
    assert not _verdicts(evaluate(run, params))["joint5 peak torque"]

    run = _still_run(params, q, tool_position(params, q))
    keep = np.ones(len(run.t), bool)
    keep[2000:2005] = False
    for name in ("t", "q", "qdot", "effort"):
        setattr(run, name, getattr(run, name)[keep])
    assert not _verdicts(evaluate(run, params))["largest joint_states gap"]

    run = _still_run(params, q, tool_position(params, q))
    run.q[300, 1] = params.q_max[1] + 1e-3
    assert not _verdicts(evaluate(run, params))["joint limits (largest excursion past a limit)"]

    run = _still_run(params, q, tool_position(params, q))
    run.q[1950:, 0] -= 0.01  # the line's window: the tool leaves the (zero-length) segment
    v = _verdicts(evaluate(run, params))
    assert not v["Cartesian path error during the line"] and not v["tool end error at the Cartesian target"]

    run = _still_run(params, q, tool_position(params, q))
    run.q[1100:1250, 3] += 0.01  # motion 1 has not reached its goal when motion 2 starts
    assert not _verdicts(evaluate(run, params))["motion 1 end error (max over joints)"]

    run = _still_run(params, q, tool_position(params, q))
    run.trajectories = run.trajectories[:2]
    assert not _verdicts(evaluate(run, params))["trajectories executed"]


def _write_plans_bag(path, plans: dict):
    """A still arm, a state every 10 ms for 0.6 s (joint_states, tracking_error), and ``plans``:
    {topic: [(log time [ns], positions (K, 6))]}, each plan's points 0.1 s apart, in joint order
    reversed (read_run reorders)."""
    from rclpy.serialization import serialize_message
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    from cea_arm_bag import BagWriter
    from cea_arm_ros.messages import duration_from_seconds, joint_state_message

    names = list(load_params().joint_names)
    with BagWriter(path) as bag:
        streams = [bag.add_topic(f"/{n}", "sensor_msgs/msg/JointState") for n in ("joint_states", "tracking_error")]
        for i in range(60):
            data = serialize_message(joint_state_message(i * 10_000_000, np.zeros(6), np.zeros(6), np.zeros(6)))
            for channel in streams:
                bag.write(channel, data, i * 10_000_000, i * 10_000_000)
        for topic, messages in plans.items():
            channel = bag.add_topic(topic, "trajectory_msgs/msg/JointTrajectory")
            for log_ns, positions in messages:
                msg = JointTrajectory(joint_names=names[::-1], points=[
                    JointTrajectoryPoint(positions=[float(v) for v in row[::-1]],
                                         time_from_start=duration_from_seconds(0.1 * (k + 1)))
                    for k, row in enumerate(positions)])
                bag.write(channel, serialize_message(msg), log_ns, log_ns)


def test_read_run_takes_the_plans_from_planned_trajectory_or_from_joint_trajectory_in_older_bags(tmp_path):
    """The motions are the plans on planned_trajectory, at their log times, in joint1..joint6 order; a bag
    recorded before it existed gives them from joint_trajectory; with both, planned_trajectory's count."""
    from cea_arm_bringup.demo_analysis import read_run

    rng = np.random.default_rng(7)
    plans = [(t_ns, rng.uniform(-1, 1, (k, 6))) for t_ns, k in ((100_000_000, 3), (400_000_000, 2))]
    decoy = [(250_000_000, rng.uniform(-1, 1, (4, 6)))]
    names = load_params().joint_names
    for name, topics in (("new", {"/planned_trajectory": plans}), ("old", {"/joint_trajectory": plans}),
                         ("both", {"/planned_trajectory": plans, "/joint_trajectory": decoy})):
        path = tmp_path / f"{name}.mcap"
        _write_plans_bag(path, topics)
        run = read_run(path, names)
        assert [m.t_receive for m in run.trajectories] == [0.1, 0.4], name
        for motion, (_, positions) in zip(run.trajectories, plans, strict=True):
            np.testing.assert_array_equal(motion.positions, positions)
            np.testing.assert_allclose(motion.times, 0.1 * np.arange(1, len(positions) + 1), rtol=1e-12)

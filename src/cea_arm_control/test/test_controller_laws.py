"""Both control laws in the real nodes against the model's own closed loop, with and without a payload.

Simulator (lockstep, a payload the controller does not know: ``payload_mass``,
``payload_position``) and controller (``law``) run as separate processes. After the hold
before the move has settled, the report's quintic (q_di -> q_df in t_f) is sent with a
non-zero stamp, so it starts at a known state; the same run in-process
(``cea_arm_report.beyond.scenario_run``: ``simulate_tracking`` with the law on the nominal
model, the payload on the simulated arm, the simulator's hard stops) from that measured
state must give the same tracking error and torques at every 1 ms stamp:

* ERROR_TOLERANCE = 1e-9 rad on q_d - q and TORQUE_TOLERANCE = 1e-6 N m on the command.
  The two sides do the same arithmetic (RK4 of the same model, the law's reference vs its
  compiled kernel: one Newton-Euler pass instead of A v + C + G, which differ by rounding,
  ~1e-12 relative); a stable closed loop keeps that at rounding level, while a missed or
  late command (1 ms of a wrong torque) or a payload missing on one side (mm of sag) is far
  outside them.

The measured state where the move starts is also the sweep's starting point, the rest where
the law holds the payload (``hold_equilibrium``), to SAG_TOLERANCE = 1e-6 rad.
"""

import numpy as np
import pytest

from cea_arm_model import load_params, quintic
from cea_arm_report.beyond import designed_gains, hold_equilibrium, scenario_run
from cea_arm_model.payload import with_payload
from cea_arm_report.scenario import load_report_scenario

ARM = load_params()
SC = load_report_scenario()
NAMES = list(ARM.joint_names)
MS = 1_000_000
ERROR_TOLERANCE = 1e-9  # [rad]
TORQUE_TOLERANCE = 1e-6  # [N m]
SAG_TOLERANCE = 1e-6  # [rad]
SETTLE = 0.3  # [s] watched after the quintic's end
HOLD = 0.5  # [s] of simulated time holding q_di before the trajectory is sent
#: [s] of simulated time between the newest /clock when the trajectory is sent and its stamp:
#: lockstep runs faster than real time, so the controller must have it well before; the sag
#: settles meanwhile too.
LEAD = 3.0
POSITION = [0.0, 0.0, 0.05]  # [m] payload in the tool frame


@pytest.mark.slow
@pytest.mark.timeout(300)
@pytest.mark.parametrize("law, mass", [("computed_torque", 0.0), ("computed_torque", 3.0), ("pd_gravity", 3.0)])
def test_real_nodes_reproduce_the_models_closed_loop(processes, probe, law, mass):
    from rosgraph_msgs.msg import Clock

    from cea_arm_ros import qos
    from cea_arm_ros.messages import to_ns

    clock = []  # the newest simulated time: depth 1, unlike the probe's deep (lagging) queues
    probe.tn.node.create_subscription(Clock, "/clock", lambda m: clock.append(to_ns(m.clock)), qos.CLOCK)
    sim = processes.start("cea_arm_sim", "sim", [
        "--ros-args", "-p", "mode:=lockstep", "-p", f"initial_positions:={SC.q_di.tolist()}",
        "-p", f"payload_mass:={mass}", "-p", f"payload_position:={POSITION}"])
    ctl = processes.start("cea_arm_control", "controller", ["--ros-args", "-p", f"law:={law}"])
    probe.wait_connected()
    assert probe.log_has(ctl, f"ready: law={law}", timeout=60)
    assert probe.wait_for_sim_time(int(HOLD * 1e9), timeout=120.0), "simulated time did not advance"
    assert probe.tn.spin_until(lambda: probe.states and max(probe.states) >= int(HOLD * 1e9), 60.0)

    probe.tn.spin(0.1)
    now = max(clock + [max(probe.errors)])
    t_start = (now // MS) * MS + int(LEAD * 1e3) * MS  # a future stamp: the move starts exactly there
    t = np.linspace(0.0, SC.t_f, 51)
    q, qd, qdd = quintic(SC.q_di, SC.q_df, SC.t_f, t)
    probe.send(probe.trajectory(NAMES, t, q, qd, qdd, stamp_ns_=t_start))
    assert probe.log_has(ctl, "accepted trajectory: 51 points over 0.5000 s, quintic", timeout=10)
    n = int(round((SC.t_f + SETTLE) * 1e3))
    t_end = t_start + n * MS
    assert probe.wait_for_sim_time(t_end, timeout=180.0), "simulated time did not reach the move's end"
    probe.tn.spin(0.5)
    # The probe's readers lose messages when the test process is starved of CPU (writer history
    # 10, and lockstep runs as fast as the two nodes can): compare at every stamp it has both
    # messages for; they must cover the move and what follows it.
    stamps = [t_start + k * MS for k in range(n + 1)]
    have = [k for k, s in enumerate(stamps) if s in probe.errors and s in probe.commands]
    move = int(SC.t_f * 1e3)
    assert len(have) >= 100 and sum(k < move // 2 for k in have) >= 20 and sum(k > move for k in have) >= 20, \
        f"the probe got only {len(have)} of {len(stamps)} stamps"
    assert t_start in probe.states, "the probe missed the state where the move starts"

    q0, qdot0, _ = probe.states[t_start]
    kp, kd = designed_gains(ARM, law)
    rest = hold_equilibrium(ARM, with_payload(ARM, mass, POSITION), law, kp, kd, SC.q_di)
    np.testing.assert_allclose(q0, rest, atol=SAG_TOLERANCE, err_msg="the measured start is not the hold's rest")
    assert np.abs(qdot0).max() < 1e-6

    model = scenario_run(ARM, law, mass, POSITION, gains=(kp, kd), q0=q0, qdot0=qdot0, settle=SETTLE)
    real_error = np.array([probe.errors[stamps[k]][0] for k in have])
    real_command = np.array([probe.commands[stamps[k]] for k in have])
    steps = np.array(have) * int(round(1e-3 / model.physics_step))
    model_error, model_torque = model.error[steps], model.tau[steps]
    worst_error = np.abs(real_error - model_error).max()
    worst_torque = np.abs(real_command - model_torque).max()
    print(f"{law}, payload {mass:g} kg: max |error| real {np.abs(real_error).max(axis=0).round(4)}, "
          f"model {np.abs(model_error).max(axis=0).round(4)}; largest difference {worst_error:.2e} rad, "
          f"{worst_torque:.2e} N m over {len(have)} of {len(stamps)} stamps")
    assert worst_error < ERROR_TOLERANCE, f"tracking error differs by {worst_error} rad"
    assert worst_torque < TORQUE_TOLERANCE, f"torque differs by {worst_torque} N m"
    assert np.abs(real_error).max() > 0  # something to compare
    assert sim.running and ctl.running

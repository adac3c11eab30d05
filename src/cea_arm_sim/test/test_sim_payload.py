"""The simulator's payload parameters: a point mass at the tool in the simulated arm only.

Expected states come from the model's own RK4 with ``cea_arm_model.payload.with_payload``
(an independent path: the node reads the parameters, the test builds the model itself).
"""

import numpy as np
import pytest
from sensor_msgs.msg import JointState

from cea_arm_model import READY, gravity_torque, load_params, rk4_step
from cea_arm_model.payload import with_payload
from cea_arm_ros import qos
from cea_arm_ros.messages import time_from_ns, to_ns

PARAMS = load_params()
NAMES = list(PARAMS.joint_names)
Q_DI = PARAMS.configuration(READY)  # the simulator's default start (the report's q_di)
MS = 1_000_000
pytestmark = [pytest.mark.slow, pytest.mark.timeout(180)]


def start_sim(processes, *params):
    return processes.start("cea_arm_sim", "sim", ["--ros-args"] + [x for p in params for x in ("-p", p)])


@pytest.mark.parametrize("value, words", [
    ("payload_mass:=-1.0", "payload_mass: must be >= 0, got -1.0"),
    ("payload_mass:=.nan", "payload_mass: must be >= 0, got nan"),
    ("payload_position:=[0.0, 0.1]", "payload_position: expected 3 finite values (x, y, z) [m] in the tool frame"),
    ("payload_position:=[0.0, .nan, 0.1]", "payload_position: expected 3 finite values"),
])
def test_a_non_physical_payload_is_one_log_line_and_exit_1(processes, value, words):
    sim = start_sim(processes, value)
    assert sim.popen.wait(timeout=60) == 1
    lines = sim.log_text().strip().splitlines()
    assert len(lines) == 1 and words in lines[0], lines


def test_the_payload_is_in_the_simulated_arm(processes, ros_node):
    """Answering every state with the NOMINAL arm's G(q) (what a controller that does not know the
    payload holds with), the arm with 2 kg at (0.05, 0, 0.02) m in the tool frame falls as the
    payload model's RK4 says, not as the nominal one's (which would stay still)."""
    plant = with_payload(PARAMS, 2.0, [0.05, 0.0, 0.02])
    states = {}
    pub = ros_node.node.create_publisher(JointState, "effort_commands", qos.EFFORT_COMMANDS)

    def on_state(msg):
        t = to_ns(msg.header.stamp)
        if t in states:
            return
        states[t] = np.array(msg.position), np.array(msg.velocity)
        cmd = JointState(name=NAMES, effort=gravity_torque(PARAMS, np.array(msg.position)).tolist())
        cmd.header.stamp = time_from_ns(t)
        pub.publish(cmd)

    ros_node.node.create_subscription(JointState, "joint_states", on_state, qos.with_depth(qos.JOINT_STATES, 10000))
    sim = start_sim(processes, "mode:=lockstep", "payload_mass:=2.0", "payload_position:=[0.05, 0.0, 0.02]")
    periods = 200
    assert ros_node.spin_until(lambda: states and max(states) >= periods * MS, 120.0), sim.log_text()[-2000:]
    assert "payload 2 kg at [0.05, 0.0, 0.02] m (tool frame)" in sim.log_text()
    q, qd = Q_DI.copy(), np.zeros(6)
    for k in range(1, periods + 1):
        tau = gravity_torque(PARAMS, q)
        for _ in range(10):
            q, qd = rk4_step(plant, q, qd, tau, 1e-4)
        got_q, got_qd = states[k * MS]
        np.testing.assert_allclose(got_q, q, atol=1e-10, err_msg=f"period {k}")
        np.testing.assert_allclose(got_qd, qd, atol=1e-8, err_msg=f"period {k}")
    assert np.abs(q - Q_DI).max() > 1e-4, "the payload did not move the arm"

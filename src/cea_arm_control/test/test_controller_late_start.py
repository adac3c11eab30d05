"""A trajectory taking over after its start time, in closed loop: both laws, the controller as its
own process, the test as the lockstep simulator.

The test plays the simulator: ``cea_arm_model.simulation.ArmSimulation`` (the simulator
node's physics: RK4 at its default 0.1 ms step, hard stops, saturation) advanced one 1 ms
period with each command the controller sends back. A trajectory whose stamp is already
``late`` behind the state time when it is handed over takes over that late, deterministically
(as when the intake thread hands over a future-stamped one only after simulated time passed
its stamp). The trajectory is the report's quintic q_di -> q_df in t_f, 50 points 10 ms apart
from 10 ms (positions, velocities, accelerations).

* 230 ms late its set-point at take-over lies 0.43 rad along the motion (from the quintic),
  far beyond ``late_start_tolerance`` (0.05 rad): refused with the reason, the arm keeps
  holding q_di without saturating. (Sampled there, as before the rule, every joint
  saturated on the first update under both laws, and computed torque went on to drive
  joint 2 onto its lower stop, as in the run reported.)
* 41 ms late (a 2.3 s stamp taken over at 2.341 s, the reported times) the jump is
  0.005 rad: taken over, sampled where it is, tracked within the 0.05 rad criterion,
  ending at q_df.
"""

import numpy as np
import pytest

from cea_arm_model import TRACKING_TOLERANCE, load_params, quintic
from cea_arm_report.scenario import load_report_scenario
from cea_arm_model.simulation import ArmSimulation

ARM = load_params()
SC = load_report_scenario()
NAMES = list(ARM.joint_names)
MS = 1_000_000
POINT_TIMES = 0.01 * np.arange(1, 51)  # [s] time_from_start of the 50 points
SETTLE = 0.02  # [s] watched after the motion's end
#: [s] simulated time of the first state: the report's run had held q_di that long.
T0 = 2.1


class Loop:
    """The test as the lockstep simulator of ``feeder``'s controller."""

    def __init__(self, feeder):
        self.feeder = feeder
        self.sim = ArmSimulation(ARM, 1e-4, 1000.0, SC.q_di)
        self.sim.period_index = int(round(T0 * 1e3))  # its clock starts at T0, the arm at rest at q_di
        self.states = []      # q fed (6,)
        self.errors = []      # q_d - q of every answer (6,)
        self.saturated = []   # |command| at the limit, per joint (6,) bool

    @property
    def now_ns(self) -> int:
        return self.sim.time_ns

    def start(self, timeout: float = 30.0) -> None:
        """The first state, until the controller (still starting) answers it; then one period on."""
        for _ in range(int(timeout / 0.5)):
            out = self.feeder.feed(self.now_ns, self.sim.q, self.sim.qdot, timeout=0.5)
            if out is not None:
                return self._apply(out)
        raise AssertionError("controller never answered the first state")

    def run(self, seconds: float) -> None:
        for _ in range(int(round(seconds * 1e3))):
            out = self.feeder.feed(self.now_ns, self.sim.q, self.sim.qdot)
            assert out is not None, f"state at {self.now_ns * 1e-9:.3f} s unanswered"
            self._apply(out)

    def _apply(self, out) -> None:
        command, (e_pos, _) = out
        self.states.append(self.sim.q.copy())
        self.errors.append(e_pos)
        self.saturated.append(np.abs(command) >= ARM.torque_limit - 1e-9)
        self.sim.advance(command)

    def since(self, k: int):
        """(errors (n, 6), saturated (n, 6)) of the answers from the k-th on."""
        return np.array(self.errors[k:]), np.array(self.saturated[k:])


def _quintic_trajectory(feeder, stamp_ns):
    q, qd, qdd = quintic(SC.q_di, SC.q_df, SC.t_f, POINT_TIMES)
    return feeder.trajectory(NAMES, POINT_TIMES, q, qd, qdd, stamp_ns_=stamp_ns)


@pytest.mark.slow
@pytest.mark.timeout(120)
@pytest.mark.parametrize("law", ["computed_torque", "pd_gravity"])
def test_a_late_start_is_refused_past_the_tolerance_and_tracked_within_it(processes, feeder, law):
    ctl = processes.start("cea_arm_control", "controller", ["--ros-args", "-p", f"law:={law}"])
    feeder.wait_connected()
    loop = Loop(feeder)
    loop.start()
    loop.run(0.01)  # holding q_di

    late = 230 * MS
    jump = quintic(SC.q_di, SC.q_df, SC.t_f, np.array([late * 1e-9]))[0][0] - SC.q_di
    assert np.abs(jump).max() > 0.4  # the set-point would jump that far along the motion
    feeder.send(_quintic_trajectory(feeder, loop.now_ns - late))
    assert feeder.log_has(ctl, "accepted trajectory: 50 points")
    k = len(loop.errors)
    loop.run(0.05)
    errors, saturated = loop.since(k)
    assert not saturated.any(), f"saturated updates per joint {saturated.sum(axis=0).tolist()}"
    assert np.abs(errors).max() < TRACKING_TOLERANCE
    np.testing.assert_allclose(loop.sim.q, SC.q_di, atol=TRACKING_TOLERANCE)  # still holding q_di
    assert feeder.log_has(ctl, "refused trajectory: it took over 230.0 ms after its start"), ctl.log_text()[-3000:]
    assert "more than late_start_tolerance 0.05 rad" in ctl.log_text()

    late = 41 * MS
    feeder.send(_quintic_trajectory(feeder, loop.now_ns - late))
    assert feeder.log_has(ctl, "accepted trajectory: 50 points", count=2)
    k = len(loop.errors)
    loop.run(SC.t_f - late * 1e-9 + SETTLE)
    errors, saturated = loop.since(k)
    # It took over where the motion is by now (JTC): q_d is the quintic 41 ms in.
    np.testing.assert_allclose(errors[0] + loop.states[k], quintic(SC.q_di, SC.q_df, SC.t_f, late * 1e-9)[0],
                               rtol=0, atol=1e-9)
    assert not saturated.all(axis=1).any(), f"saturated updates per joint {saturated.sum(axis=0).tolist()}"
    assert np.abs(errors).max() < TRACKING_TOLERANCE, np.abs(errors).max(axis=0)
    np.testing.assert_allclose(loop.sim.q, SC.q_df, atol=TRACKING_TOLERANCE)
    assert ctl.log_text().count("refused trajectory") == 1

"""The two-hosts test's probe, a ROS node run inside the workstation's namespace.

    python two_hosts_probe.py clock T          exit 0 once /clock reaches T [s]
    python two_hosts_probe.py goal Q1 .. Q6 D  send a joint goal (positions [rad], duration [s]),
                                               exit 0 once the planner accepted it, the
                                               simulated time passed the plan's end and
                                               joint_states are within SETTLED of the goal

Prints one line per event; exit 1 with the reason after TIMEOUT s of wall time. Uses the
demo's own node (cea_arm_bringup.demo_client), so it talks to the stack as the demo does.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus

from sensor_msgs.msg import JointState

from cea_arm_bringup.demo_client import ScenarioClient, status_duration
from cea_arm_ros import qos
from cea_arm_ros.polled import passive_subscription, take_newest

TIMEOUT = 60.0
#: Largest distance [rad] of any joint to the goal for the arm to count as there.
SETTLED = 1e-3


def _wait(client, predicate, what: str) -> None:
    deadline = time.monotonic() + TIMEOUT
    while not predicate():
        if time.monotonic() > deadline:
            print(f"probe: timed out after {TIMEOUT:.0f} s waiting for {what} (sim time {client.sim_time})", flush=True)
            sys.exit(1)
        rclpy.spin_once(client, timeout_sec=0.02)
        client.refresh_clock()


def main(argv) -> int:
    rclpy.init()
    client = ScenarioClient()
    try:
        if argv[0] == "clock":
            t_end = float(argv[1])
            _wait(client, lambda: client.sim_time is not None and client.sim_time >= t_end, f"/clock >= {t_end} s")
            print(f"probe: clock {client.sim_time:.3f} s", flush=True)
            return 0
        if argv[0] == "goal":
            goal, duration = np.array([float(v) for v in argv[1:7]]), float(argv[7])
            _wait(client, lambda: "cea_arm_planner" in client.subscribers_of("joint_goal")
                  and client.sim_time is not None, "the planner and /clock")
            client.send_joint_goal(goal, duration)
            _wait(client, lambda: client.statuses, "planner_status")
            status = client.statuses[0]
            ok = status.level == DiagnosticStatus.OK
            print(f"probe: planner_status {'OK' if ok else 'not OK'}: {status.message}", flush=True)
            if not ok:
                return 1
            t_end = client.sim_time + (status_duration(status) or duration)
            _wait(client, lambda: client.sim_time >= t_end, f"simulated time {t_end:.3f} s")
            # Where the arm is: a loaded machine (or brakes after a late command) can leave it
            # behind its trajectory at the plan's end; PD + G brings it to the goal after.
            states = passive_subscription(client, JointState, "joint_states", qos.JOINT_STATES_POLLED)

            def settled() -> bool:
                newest = take_newest(states)
                return newest is not None and float(np.abs(np.array(newest.position) - goal).max()) < SETTLED

            _wait(client, settled, f"joint_states within {SETTLED} rad of the goal")
            print(f"probe: goal done, arm at the goal at sim time {client.sim_time:.3f} s "
                  f"({client.sim_time - t_end:.3f} s after the plan's end)", flush=True)
            return 0
        print(f"probe: unknown command {argv[0]!r} (clock, goal)", flush=True)
        return 2
    finally:
        client.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

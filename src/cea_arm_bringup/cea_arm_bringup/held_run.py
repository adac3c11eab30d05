"""Lockstep runs held at chosen simulated times: the simulator's ``pause_at``, set and awaited.

A lockstep simulator started with ``pause_at`` at its first period (``first_pause``) holds
there until ``HeldRun.hold_at`` moves the pause on and the run holds again: ``/clock`` at that
time and the controller's answer to that state seen (``effort_commands``, polled). A goal sent
then is planned from that state and taken over one period later however fast the machine is,
so the demo (lockstep, on one host) and ``rerun`` send their goals so: their runs are
deterministic, and a rerun of one is identical to it.
"""

from __future__ import annotations

import time

#: Wall time [s] between two looks while a held run is awaited (at a hold the loop is idle, so
#: looking often costs it nothing; the stack's own 20 ms polls would add that much per goal).
POLL = 0.002


def first_pause(node, period_ns: int):
    """The launch-file ``node`` with ``pause_at`` at the first period (``period_ns`` [ns]) added."""
    import dataclasses

    return dataclasses.replace(node, params=node.params + (("pause_at", repr(period_ns * 1e-9)),))


class HeldRun:
    """The simulator of ``namespace`` (its period ``period_ns`` [ns]) held by ``client`` (a
    ``demo_client.ScenarioClient``) while the processes of ``group`` run; waits fail with
    ``demo_stack.RunFailed`` after ``timeout`` [s] of wall time."""

    def __init__(self, client, group, namespace: str, period_ns: int, timeout: float):
        from rclpy.parameter_client import AsyncParameterClient
        from sensor_msgs.msg import JointState

        from cea_arm_ros import qos
        from cea_arm_ros.polled import passive_subscription

        from .demo_stack import SIM_NODE

        self.client, self.group, self.period_ns, self.timeout = client, group, period_ns, timeout
        self._parameters = AsyncParameterClient(client, namespace.rstrip("/") + "/" + SIM_NODE)
        # Made before the stack runs: the controller's writer has matched it long before the
        # first pause is moved on (``wait_matched``), so no answer it waits for is missed.
        self._answers = passive_subscription(client, JointState, "effort_commands", qos.EFFORT_COMMANDS, raw=True)
        self._answered_ns = None

    def whole_periods(self, seconds: float) -> int:
        """``seconds`` [s] as whole periods [ns] (at least one)."""
        return max(1, int(round(seconds * 1e9 / self.period_ns))) * self.period_ns

    def clock_ns(self):
        """The newest ``/clock`` [ns] (None before the first)."""
        t = self.client.sim_time
        return None if t is None else int(round(t * 1e9))

    def _answered(self, t_ns: int) -> bool:
        from cea_arm_ros.messages import serialized_stamp_ns
        from cea_arm_ros.polled import take_newest

        newest = take_newest(self._answers)
        if newest is not None:
            self._answered_ns = serialized_stamp_ns(newest)
        return self._answered_ns == t_ns

    def wait_matched(self) -> None:
        """Until the controller's effort_commands reach this node and the parameter service is up."""
        from .demo_stack import spin_until

        spin_until(self.client, self.group, lambda: self._answers.get_publisher_count() > 0
                   and self._parameters.services_are_ready(), self.timeout,
                   "the controller's effort_commands and the simulator's parameter service to reach the holder")

    def release_to(self, t_ns: int) -> None:
        """Set ``pause_at`` to ``t_ns`` [ns]: the run goes on to there (RunFailed if refused)."""
        import rclpy
        from rclpy.parameter import Parameter

        from .demo_stack import RunFailed, check_alive

        future = self._parameters.set_parameters([Parameter("pause_at", Parameter.Type.DOUBLE, t_ns * 1e-9)])
        deadline = time.monotonic() + self.timeout
        while not future.done():
            if time.monotonic() > deadline:
                raise RunFailed(f"the simulator did not answer setting pause_at within {self.timeout:.0f} s")
            rclpy.spin_once(self.client, timeout_sec=0.02)
            check_alive(self.group)
        result = future.result().results[0]
        if not result.successful:
            raise RunFailed(f"the simulator refused pause_at = {t_ns * 1e-9:.3f} s: {result.reason}")

    def wait_held(self, t_ns: int, what: str) -> None:
        """Until the run holds at ``t_ns`` [ns]: its state out and answered by the controller."""
        from .demo_stack import spin_until

        spin_until(self.client, self.group, lambda: self.clock_ns() == t_ns and self._answered(t_ns), self.timeout,
                   f"the simulator to hold at {t_ns * 1e-9:.3f} s ({what})", POLL)

    def hold_at(self, t_ns: int, what: str) -> None:
        """Run on to ``t_ns`` [ns] (later than now) and wait there (``wait_held``)."""
        self.release_to(t_ns)
        self.wait_held(t_ns, what)

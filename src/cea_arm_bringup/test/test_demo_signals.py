"""The demo's signal handling: during its ROS phase a signal waits for the next safe point.

A signal raised inside rclpy's conversion of a message (C code calling back into Python)
comes out chained in rclpy's RuntimeError; the demo must end with KeyboardInterrupt (exit
130) instead. Here timer signals land at random instants while /clock messages are converted.
The policy itself (second signal, end of a phase) is cea_arm_ros's (test_signals.py).
"""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock

from cea_arm_bringup import demo, demo_stack
from cea_arm_ros import node_main


class _NoProcesses:
    processes: list = []


@pytest.fixture
def one_shot_signal():
    """fire(delay): SIGALRM, handled by the policy's handler, once after ``delay`` [s]."""
    previous = signal.signal(signal.SIGALRM, node_main._on_signal)
    node_main.received.clear()
    yield lambda delay: signal.setitimer(signal.ITIMER_REAL, delay, 0.0)
    signal.setitimer(signal.ITIMER_REAL, 0.0)
    signal.signal(signal.SIGALRM, previous)
    node_main._Policy.deferred = False
    node_main.received.clear()


def test_a_signal_during_message_conversion_is_raised_at_the_next_safe_point(one_shot_signal):
    """200 signals, each at a random instant of a loop converting /clock messages: every one
    comes out of the safe point as a plain KeyboardInterrupt, none from inside rclpy."""
    data = serialize_message(Clock())
    rng = np.random.default_rng(7)
    conversions = 0
    for trial in range(200):
        with pytest.raises(KeyboardInterrupt) as raised:
            with node_main.signals_deferred():
                one_shot_signal(float(rng.uniform(1e-5, 3e-4)))
                deadline = time.monotonic() + 5.0
                while not node_main.received and time.monotonic() < deadline:
                    deserialize_message(data, Clock)  # a RuntimeError here fails the test
                    conversions += 1
                demo_stack.check_alive(_NoProcesses())
        names = [entry.name for entry in raised.traceback]
        assert raised.value.__context__ is None and names[-1] == "check_signals" and "check_alive" in names, trial
        node_main.received.clear()
    assert conversions > 200


def test_sigint_and_sigterm_both_go_to_the_policy_of_every_program(monkeypatch):
    """The system test interrupts a running demo with SIGINT; SIGTERM takes the same path: the
    handler of cea_arm_ros.node_main, the nodes' own, installed by the demo's main."""
    before = {signum: signal.getsignal(signum) for signum in node_main.STOP_SIGNALS}
    seen = {}

    def fake_run(args, ros_args):
        seen.update({signum: signal.getsignal(signum) for signum in node_main.STOP_SIGNALS})
        return demo.EXIT_PASS

    monkeypatch.setattr(demo, "run", fake_run)
    try:
        with pytest.raises(SystemExit) as exited:
            demo.main(["demo"])
        assert exited.value.code == demo.EXIT_PASS
        assert set(seen) == {signal.SIGINT, signal.SIGTERM}
        assert all(handler is node_main._on_signal for handler in seen.values())
        assert not node_main._Policy.deferred  # outside the ROS phases a signal raises at once
    finally:
        for signum, handler in before.items():
            signal.signal(signum, handler)


def test_a_signal_while_the_demo_runs_ends_it_with_status_130(monkeypatch, capfd):
    before = {signum: signal.getsignal(signum) for signum in node_main.STOP_SIGNALS}

    def interrupted_run(args, ros_args):
        signal.raise_signal(signal.SIGTERM)
        pytest.fail("the signal did not raise")

    monkeypatch.setattr(demo, "run", interrupted_run)
    try:
        with pytest.raises(SystemExit) as exited:
            demo.main(["demo"])
        assert exited.value.code == demo.EXIT_INTERRUPTED
        assert "demo interrupted: every process it started has been ended" in capfd.readouterr().err
    finally:
        for signum, handler in before.items():
            signal.signal(signum, handler)

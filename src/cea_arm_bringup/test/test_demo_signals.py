"""The demo's signal handling: during its ROS phase a signal waits for the next safe point.

A signal raised inside rclpy's conversion of a message (C code calling back into Python)
comes out chained in rclpy's RuntimeError; the demo must end with KeyboardInterrupt (exit
130) instead. Here timer signals land at random instants while /clock messages are converted.
"""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock

from cea_arm_bringup import demo


class _NoProcesses:
    processes: list = []


@pytest.fixture
def one_shot_signal():
    """fire(delay): SIGALRM, handled by the demo's handler, once after ``delay`` [s]."""
    previous = signal.signal(signal.SIGALRM, demo._raise_interrupt)
    demo._Interrupt.pending = False
    yield lambda delay: signal.setitimer(signal.ITIMER_REAL, delay, 0.0)
    signal.setitimer(signal.ITIMER_REAL, 0.0)
    signal.signal(signal.SIGALRM, previous)
    demo._Interrupt.deferred = demo._Interrupt.pending = False


def test_a_signal_during_message_conversion_is_raised_at_the_next_safe_point(one_shot_signal):
    """200 signals, each at a random instant of a loop converting /clock messages: every one
    comes out of the safe point as a plain KeyboardInterrupt, none from inside rclpy."""
    data = serialize_message(Clock())
    rng = np.random.default_rng(7)
    conversions = 0
    for trial in range(200):
        with pytest.raises(KeyboardInterrupt) as raised:
            with demo._interrupts_at_safe_points():
                one_shot_signal(float(rng.uniform(1e-5, 3e-4)))
                deadline = time.monotonic() + 5.0
                while not demo._Interrupt.pending and time.monotonic() < deadline:
                    deserialize_message(data, Clock)  # a RuntimeError here fails the test
                    conversions += 1
                demo._check_alive(_NoProcesses())
        assert raised.value.__context__ is None and raised.traceback[-1].name == "_check_alive", trial
        demo._Interrupt.pending = False
    assert conversions > 200


def test_a_signal_pending_at_the_end_of_the_phase_is_raised_there():
    with pytest.raises(KeyboardInterrupt):
        with demo._interrupts_at_safe_points():
            demo._raise_interrupt(signal.SIGINT, None)
            assert demo._Interrupt.pending
    assert not demo._Interrupt.deferred
    demo._Interrupt.pending = False


def test_a_second_signal_raises_at_once():
    try:
        with pytest.raises(KeyboardInterrupt):
            with demo._interrupts_at_safe_points():
                demo._raise_interrupt(signal.SIGINT, None)
                demo._raise_interrupt(signal.SIGINT, None)
                pytest.fail("the second signal did not raise")
    finally:
        demo._Interrupt.deferred = demo._Interrupt.pending = False


def test_outside_the_ros_phase_a_signal_raises_at_once():
    demo._Interrupt.pending = False
    with pytest.raises(KeyboardInterrupt):
        demo._raise_interrupt(signal.SIGINT, None)
    assert not demo._Interrupt.pending


def test_sigint_and_sigterm_both_go_to_the_demos_handler():
    """The system test interrupts a running demo with SIGINT; SIGTERM takes the same path."""
    before = {signum: signal.getsignal(signum) for signum in demo.INTERRUPTS}
    try:
        demo._install_signal_handlers()
        assert set(demo.INTERRUPTS) == {signal.SIGINT, signal.SIGTERM}
        assert all(signal.getsignal(signum) is demo._raise_interrupt for signum in demo.INTERRUPTS)
    finally:
        for signum, handler in before.items():
            signal.signal(signum, handler)

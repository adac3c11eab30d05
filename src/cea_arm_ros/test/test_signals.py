"""The one signal policy (``node_main``): deferred while ROS calls run, a second signal at once.

Inside ``signals_deferred`` (a program's ROS phase) and for a node's whole life (``init``) a
stop signal only records itself; ``check_signals`` raises it at a safe point; a second one
raises at once; outside, a signal raises at once.
"""

from __future__ import annotations

import signal
import subprocess
import sys

import pytest

from cea_arm_ros import node_main


@pytest.fixture
def policy():
    """node_main's handlers installed as a program's (no exit deadline), restored afterwards."""
    before = {signum: signal.getsignal(signum) for signum in node_main.STOP_SIGNALS}
    node_main.received.clear()
    node_main.install_signal_handlers()
    yield node_main
    for signum, handler in before.items():
        signal.signal(signum, handler)
    node_main.received.clear()
    node_main._Policy.deferred = False


def test_a_signal_pending_at_the_end_of_the_phase_is_raised_there(policy):
    with pytest.raises(KeyboardInterrupt):
        with policy.signals_deferred():
            policy._on_signal(signal.SIGINT, None)
            assert policy.received == [signal.SIGINT]
    assert not policy._Policy.deferred


def test_a_second_signal_raises_at_once(policy):
    with pytest.raises(KeyboardInterrupt):
        with policy.signals_deferred():
            policy._on_signal(signal.SIGINT, None)
            policy._on_signal(signal.SIGTERM, None)
            pytest.fail("the second signal did not raise")


def test_outside_the_ros_phase_a_signal_raises_at_once(policy):
    with pytest.raises(KeyboardInterrupt):
        policy._on_signal(signal.SIGINT, None)
    assert not policy.received


def test_the_safe_point_raises_only_once_a_signal_came(policy):
    with pytest.raises(KeyboardInterrupt):
        with policy.signals_deferred():
            policy.check_signals()  # nothing came: no raise
            with policy.signals_deferred():  # an inner phase does not raise on leaving
                policy._on_signal(signal.SIGTERM, None)
            assert policy._Policy.deferred
            policy.check_signals()
            pytest.fail("check_signals did not raise")


def test_sigint_and_sigterm_both_go_to_the_policy(policy):
    """The system tests interrupt a running demo with SIGINT or SIGTERM; nodes get both."""
    assert set(policy.STOP_SIGNALS) == {signal.SIGINT, signal.SIGTERM}
    assert all(signal.getsignal(signum) is policy._on_signal for signum in policy.STOP_SIGNALS)


NODE = r"""
import os, signal, time
from cea_arm_ros import node_main
node_main.init([])
os.kill(os.getpid(), signal.SIGTERM)   # a node's first signal only records itself
time.sleep(0.05)
print("after the first signal", node_main.received, flush=True)
try:
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(0.05)
except KeyboardInterrupt:
    print("second signal raised", flush=True)
"""


def test_a_node_defers_the_first_signal_for_its_whole_life():
    done = subprocess.run([sys.executable, "-c", NODE], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert f"after the first signal [{int(signal.SIGTERM)}]" in done.stdout, done.stdout
    assert "second signal raised" in done.stdout, done.stdout

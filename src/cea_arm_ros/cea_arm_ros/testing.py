"""pytest fixtures for topic-based tests (loaded by the workspace's root conftest.py).

* ``ros_domain_id``: a ROS_DOMAIN_ID no other test on this machine holds right now
  (an exclusive file lock per id), so concurrent tests cannot hear each other.
* ``ros_env``: the environment for processes of this test (LOCALHOST discovery, the id).
* ``processes``: a ``ProcessGroup`` whose processes all end at teardown, pass or fail;
  logs go to the test's tmp_path and are printed when a test fails.
* ``ros_node``: an rclpy node of the test process in its own context on that domain,
  with ``spin(seconds)`` and ``spin_until(predicate, timeout)`` helpers.

``WriterCounts``: what each writer of a topic published, counted from its own sequence
numbers (so the count holds even for messages this probe missed).
"""

from __future__ import annotations

import contextlib
import os
import time

import pytest

from .graph import endpoint_node
from .processes import ProcessGroup, acquire_domain_id, ros_environment


@pytest.fixture
def ros_domain_id():
    did, fh = acquire_domain_id()
    try:
        yield did
    finally:
        fh.close()


@pytest.fixture
def ros_env(ros_domain_id):
    return ros_environment(ros_domain_id)


@contextlib.contextmanager
def process_group(env: dict, log_dir, request):
    """A ProcessGroup with ``env`` and ``log_dir``, closed on exit; if the test's call failed
    (``request.node.rep_call``), every process's exit code and log tail are printed."""
    group = ProcessGroup(env=env, log_dir=log_dir)
    try:
        yield group
    finally:
        group.close()
        failed = getattr(request.node, "rep_call", None)
        if failed is not None and failed.failed:
            for proc in group.processes:
                print(f"----- {proc.name} (exit {proc.popen.returncode}) -----\n{proc.log_text()[-4000:]}")


@pytest.fixture
def processes(ros_env, tmp_path, request):
    with process_group(ros_env, tmp_path / "logs", request) as group:
        yield group


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    setattr(item, "rep_" + rep.when, rep)


#: The name of the ``ros_node`` fixture's node.
TEST_NODE_NAME = "cea_arm_test_probe"


class TestNode:
    """An rclpy node in a private context on the test's domain."""

    def __init__(self, domain_id: int, name: str = TEST_NODE_NAME):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._cleanups: list = []

    def add_cleanup(self, destroy) -> None:
        """Call ``destroy()`` on close, before the node goes: for what ``destroy_node`` leaves (an
        rclpy action server or client), whose endpoints would otherwise stay in the graph, served
        by nobody, for the next test on the same domain."""
        self._cleanups.append(destroy)

    def spin(self, seconds: float) -> None:
        """Process callbacks for ``seconds`` of wall time."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=min(0.01, max(0.0, deadline - time.monotonic())))

    def spin_until(self, predicate, timeout: float) -> bool:
        """Process callbacks until ``predicate()`` is true or ``timeout`` [s] passes."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return bool(predicate())

    def set_parameter(self, client, name: str, value, timeout: float = 20.0):
        """Set one parameter of another node through ``client`` (an rclpy AsyncParameterClient
        whose services are ready); returns its SetParametersResult (``successful``, ``reason``)."""
        from rclpy.parameter import Parameter

        future = client.set_parameters([Parameter(name, value=value)])
        assert self.spin_until(future.done, timeout), f"no answer to setting {name} within {timeout} s"
        return future.result().results[0]

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        for destroy in reversed(self._cleanups):
            destroy()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def ros_node(ros_domain_id):
    probe = TestNode(ros_domain_id)
    try:
        yield probe
    finally:
        probe.close()


class WriterCounts:
    """Per writer of ``topic`` (by its node's fully qualified name): how many messages it has
    published, from the publication sequence number of the newest one taken (a writer numbers
    its messages 1, 2, ...), and how many this probe took. ``poll()`` takes what is queued
    (a passive subscription of ``test_node``, depth ``depth``)."""

    def __init__(self, test_node: TestNode, msg_type, topic: str, qos, depth: int = 10000):
        from .polled import SerializedTaker, passive_subscription
        from .qos import with_depth

        self.node = test_node.node
        self.topic = self.node.resolve_topic_name(topic)
        self._taker = SerializedTaker(passive_subscription(self.node, msg_type, topic, with_depth(qos, depth)))
        self.published: dict = {}   # GID -> newest publication sequence number
        self.taken: dict = {}       # GID -> messages taken
        self.names: dict = {}       # GID -> node name

    def poll(self) -> None:
        while (item := self._taker.take()) is not None:
            gid = item[1]["publisher_gid"]
            self.published[gid] = max(self.published.get(gid, 0), item[1]["publication_sequence_number"])
            self.taken[gid] = self.taken.get(gid, 0) + 1
        if any(gid not in self.names for gid in self.published):  # a graph query only for a new writer
            for info in self.node.get_publishers_info_by_topic(self.topic):
                node = endpoint_node(info)
                if node is not None:
                    self.names.setdefault(bytes(info.endpoint_gid), node)

    def by_name(self, counts: dict) -> dict:
        """``counts`` (published or taken) keyed by node name (GID in hex while unknown)."""
        return {self.names.get(gid, gid.hex()): n for gid, n in counts.items()}


def diagnostics_of(test_node: "TestNode", name: str) -> list:
    """A list that fills with every DiagnosticStatus named ``name`` (e.g. ``/cea_arm_recorder:
    recording``) of the /diagnostics arrays ``test_node`` receives while it spins."""
    from diagnostic_msgs.msg import DiagnosticArray

    from . import qos

    got: list = []
    test_node.node.create_subscription(
        DiagnosticArray, "/diagnostics", lambda msg: got.extend(s for s in msg.status if s.name == name),
        qos.DIAGNOSTICS)
    return got


"""Passive subscriptions: messages the executor never wakes for, taken when the node wants them.

A node that needs the 1 kHz ``joint_states`` or ``/clock`` only now and then (the newest
state when a goal comes, a batch of messages to write) would otherwise pay rclpy's executor
for every message, several times the CPU of taking them in batches (doc/measurements.md,
``bench/bench_executors.py``).
A subscription in a ``PassiveGroup`` is left out of every wait set (the executor asks
``can_execute`` first), so its messages wait in the DDS reader's queue (``depth`` of its
QoS) until ``take_all`` or ``take_newest``; under ``EventsExecutor``, which runs every
subscription of a node, a ``detached_subscription``. ``SerializedTaker`` takes them as CDR bytes
with the GIL released (large messages on a worker thread; see its docstring), and a
``SideSubscription`` receives a topic of large messages on a DDS participant of its own, at
low priority, so that they do not hold up the node's other messages.
"""

from __future__ import annotations

import ctypes
import os
import threading
import time

import numpy as np
import rclpy
from rclpy.callback_groups import CallbackGroup
from rclpy.signals import SignalHandlerOptions


class PassiveGroup(CallbackGroup):
    """A callback group the executor never runs: its entities are polled by the node itself."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


def passive_subscription(node, msg_type, topic: str, qos, *, raw: bool = False):
    """A subscription of ``node`` the executor never wakes for (messages kept up to ``qos`` depth)."""
    return node.create_subscription(msg_type, topic, _never_called, qos, raw=raw, callback_group=PassiveGroup())


def detached_subscription(node, msg_type, topic: str, qos, *, raw: bool = False):
    """A subscription of ``node`` that no executor sees, ``EventsExecutor`` included.

    rclpy's ``EventsExecutor`` (rclpy 7.1) does not ask callback groups, so it would run a
    ``passive_subscription``'s callback; this one is also taken out of the node's list of
    subscriptions (rclpy's private ``_subscriptions``, what every executor reads). It stays
    a subscription of the node in the ROS graph. Its owner takes its messages (``take_all``,
    ``SerializedTaker``) and destroys it (``subscription.destroy()``) before the node, which
    no longer knows it.
    """
    subscription = passive_subscription(node, msg_type, topic, qos, raw=raw)
    node._subscriptions.remove(subscription)
    return subscription


class SideSubscription:
    """A detached subscription of ``owner``'s topic on a DDS participant of its own, whose
    Fast DDS threads run at niceness ``niceness``.

    Fast DDS reassembles a large sample from its fragments on the receive thread of the
    participant it arrives at, and the participant's other samples wait behind them: a
    100,000-point trajectory (18 MB) arriving at the controller's own participant held its
    1 kHz ``joint_states`` back for tens of ms (doc/measurements.md). Here the
    topic gets its own rclpy context, participant and node, ``<owner's name>_<suffix>`` in the
    owner's namespace, subscribed to the owner's resolved name of ``topic`` (so the owner's
    remappings hold), all created on a helper thread that first raises its own niceness:
    threads inherit it, so the participant's Fast DDS threads never take the CPU from the
    owner's. ``subscription`` is taken (``SerializedTaker``, ``take_all``), never run by an
    executor; ``close()`` destroys the subscription, node and context. ``report``: one line
    on the priority obtained.
    """

    def __init__(self, owner, msg_type, topic: str, qos, *, suffix: str, niceness: int = 19, raw: bool = True):
        resolved = owner.resolve_topic_name(topic)
        made: dict = {}

        def make() -> None:
            try:
                made["report"] = _raise_niceness(niceness)
                context = rclpy.Context()
                rclpy.init(args=[], context=context, domain_id=owner.context.get_domain_id(),
                           signal_handler_options=SignalHandlerOptions.NO)
                made["context"] = context
                made["node"] = rclpy.create_node(f"{owner.get_name()}_{suffix}", context=context,
                                                 namespace=owner.get_namespace(), use_global_arguments=False,
                                                 start_parameter_services=False, enable_rosout=False)
                made["subscription"] = detached_subscription(made["node"], msg_type, resolved, qos, raw=raw)
            except Exception as err:  # raised again on the caller's thread
                made["error"] = err

        helper = threading.Thread(target=make, name=f"{suffix}_setup")
        helper.start()
        helper.join()
        self._context, self._node = made.get("context"), made.get("node")
        if "error" in made:
            self.close()
            raise made["error"]
        self.subscription = made["subscription"]
        self.node_name = self._node.get_fully_qualified_name()
        self.report = f"{resolved} is received by {self.node_name} on a participant of its own ({made['report']})"

    @property
    def node(self):
        """The side node (None once closed): other entities of the topic's side (an action
        server) may be created on it, run by an executor of ``node.context``."""
        return self._node

    def close(self) -> None:
        """Destroy the subscription, its node and its context (idempotent)."""
        subscription, self.subscription = getattr(self, "subscription", None), None
        if subscription is not None:
            subscription.destroy()
        node, self._node = self._node, None
        if node is not None:
            node.destroy_node()
        context, self._context = self._context, None
        if context is not None:
            context.try_shutdown()


def _raise_niceness(niceness: int) -> str:
    """Raise this thread's niceness to at least ``niceness`` (always allowed); what was done, in words."""
    try:
        tid = threading.get_native_id()
        current = os.getpriority(os.PRIO_PROCESS, tid)
        if current < niceness:
            os.setpriority(os.PRIO_PROCESS, tid, niceness)
        return f"its DDS threads at niceness {max(current, niceness)}"
    except (AttributeError, OSError) as err:  # not Linux: the process's priority
        return f"its DDS threads keep the process's priority: {err}"


def take_all(subscription, limit: int | None = None) -> list:
    """Every queued message of ``subscription`` (oldest first, at most ``limit``) as
    ``(message, info)`` pairs; info holds ``source_timestamp``, ``received_timestamp`` [ns]
    and ``publication_sequence_number``."""
    taken = []
    with subscription.handle:
        while limit is None or len(taken) < limit:
            item = subscription.handle.take_message(subscription.msg_type, subscription.raw)
            if item is None:
                break
            taken.append(item)
    return taken


def take_newest(subscription):
    """The newest queued message of ``subscription`` (older ones are dropped), or None."""
    taken = take_all(subscription)
    return taken[-1][0] if taken else None


def _never_called(msg) -> None:
    raise RuntimeError("a passive subscription's callback ran: its group must keep it out of the executor")


# --- taking a large serialized message without holding the GIL ----------------------------------

class _Allocator(ctypes.Structure):
    """rcutils_allocator_t: allocate, deallocate, reallocate, zero_allocate, state."""

    _fields_ = [(name, ctypes.c_void_p) for name in ("allocate", "deallocate", "reallocate", "zero_allocate",
                                                     "state")]


class _Uint8Array(ctypes.Structure):
    """rcutils_uint8_array_t (= rcl_serialized_message_t): buffer, length, capacity, allocator."""

    _fields_ = [("buffer", ctypes.c_void_p), ("buffer_length", ctypes.c_size_t),
                ("buffer_capacity", ctypes.c_size_t), ("allocator", _Allocator)]


#: rmw's RMW_GID_STORAGE_SIZE (rmw/types.h, Jazzy): the bytes of a writer's GID.
GID_SIZE = 16


class _MessageInfo(ctypes.Structure):
    """rmw_message_info_t: the timestamps the take fills in [ns], the sequence numbers, the
    writer's GID (rmw_gid_t: implementation identifier, then its bytes), then room for the rest."""

    _fields_ = [("source_timestamp", ctypes.c_int64), ("received_timestamp", ctypes.c_int64),
                ("publication_sequence_number", ctypes.c_uint64), ("reception_sequence_number", ctypes.c_uint64),
                ("gid_implementation", ctypes.c_void_p), ("publisher_gid", ctypes.c_uint8 * GID_SIZE),
                ("rest", ctypes.c_uint8 * 64)]


_RCL_RET_OK, _RCL_RET_SUBSCRIPTION_TAKE_FAILED = 0, 401


def _loaded_library(name: str):
    """The shared library ``name`` (e.g. 'librcl.so') that rclpy has loaded into this process."""
    try:
        return ctypes.CDLL(name, mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
    except OSError:
        with open("/proc/self/maps") as maps:
            for line in maps:
                path = line.split()[-1]
                if os.path.basename(path) == name:
                    return ctypes.CDLL(path)
        raise


class SerializedTaker:
    """Takes the serialized (CDR) messages of one passive subscription with the GIL released.

    rclpy's ``take_message`` holds the GIL while rmw copies the message out, and then
    while building the bytes object: for a 18 MB JointTrajectory (100,000 points) that is
    tens of milliseconds in which no other thread of the process runs (the controller's
    1 kHz loop). Here ``rcl_take_serialized_message`` and the copy into a numpy buffer are
    ctypes calls, which release the GIL, so a worker thread can take large messages while
    the executor's thread keeps answering. One taker per subscription, used from one thread.
    """

    def __init__(self, subscription):
        self.subscription = subscription
        rcl, rcutils = _loaded_library("librcl.so"), _loaded_library("librcutils.so")
        self._take = rcl.rcl_take_serialized_message
        self._take.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Uint8Array), ctypes.POINTER(_MessageInfo),
                               ctypes.c_void_p]
        self._take.restype = ctypes.c_int
        get_allocator = rcutils.rcutils_get_default_allocator
        get_allocator.restype = _Allocator
        init = rcutils.rcutils_uint8_array_init
        init.argtypes = [ctypes.POINTER(_Uint8Array), ctypes.c_size_t, ctypes.POINTER(_Allocator)]
        init.restype = ctypes.c_int
        self._fini = rcutils.rcutils_uint8_array_fini
        self._fini.argtypes = [ctypes.POINTER(_Uint8Array)]
        self._fini.restype = ctypes.c_int
        reset = rcutils.rcutils_reset_error
        reset.restype = None
        self._reset_error = reset
        self._allocator = get_allocator()
        self._array = _Uint8Array()
        if init(ctypes.byref(self._array), 0, ctypes.byref(self._allocator)) != 0:
            raise RuntimeError("rcutils_uint8_array_init failed")
        self._info = _MessageInfo()

    def take(self):
        """The next queued message as (numpy uint8 array of its CDR bytes, info dict with
        ``source_timestamp`` and ``received_timestamp`` [ns], ``publication_sequence_number``
        (the writer's count of its messages so far) and ``publisher_gid`` (bytes)), or None when
        none is queued."""
        with self.subscription.handle:
            ret = self._take(self.subscription.handle.pointer, ctypes.byref(self._array), ctypes.byref(self._info),
                             None)
        if ret == _RCL_RET_SUBSCRIPTION_TAKE_FAILED:
            self._reset_error()
            return None
        if ret != _RCL_RET_OK:
            self._reset_error()
            raise RuntimeError(f"rcl_take_serialized_message failed (rcl_ret_t {ret})")
        n = self._array.buffer_length
        data = np.empty(n, dtype=np.uint8)
        ctypes.memmove(data.ctypes.data, self._array.buffer, n)
        info = {"source_timestamp": self._info.source_timestamp, "received_timestamp": self._info.received_timestamp,
                "publication_sequence_number": self._info.publication_sequence_number,
                "publisher_gid": bytes(self._info.publisher_gid)}
        return data, info

    def take_bytes(self):
        """The next queued message as (its CDR bytes, the GID of its writer: ``GID_SIZE`` bytes,
        the ``endpoint_gid`` of ``get_publishers_info_by_topic``), or None. For small messages
        (the GIL is held to build the bytes, as rclpy's take would)."""
        with self.subscription.handle:
            ret = self._take(self.subscription.handle.pointer, ctypes.byref(self._array), ctypes.byref(self._info),
                             None)
        if ret != _RCL_RET_OK:
            self._reset_error()
            if ret == _RCL_RET_SUBSCRIPTION_TAKE_FAILED:
                return None
            raise RuntimeError(f"rcl_take_serialized_message failed (rcl_ret_t {ret})")
        return ctypes.string_at(self._array.buffer, self._array.buffer_length), bytes(self._info.publisher_gid)

    def close(self) -> None:
        """Free the take buffer (the subscription itself belongs to its node)."""
        if self._array is not None:
            self._fini(ctypes.byref(self._array))
            self._array = None


# --- waiting for a detached subscription's messages, GIL released ----------------------------------

class SubscriptionWait:
    """Waits until a detached ``subscription`` (of a node of ``context``) has a message, with
    rcl's wait (GIL released), instead of polling it: a thread that sleeps and looks takes the
    GIL at every look, and a low-priority one may be preempted while it holds it.

    ``wait(timeout)`` returns when a message is queued, the timeout passed or the context shut
    down; the caller then takes what is queued and says ``took()``. A wait that keeps returning
    early with nothing taken (``EMPTY_WAKES`` in a row) first sleeps 1 ms, so it cannot spin.
    One waiter per subscription, used from one thread; ``close()`` before the subscription is
    destroyed.
    """

    #: Early wakes (before half of the timeout) in a row with nothing taken, after which each wake first sleeps 1 ms.
    EMPTY_WAKES = 100

    def __init__(self, subscription, context):
        from rclpy.impl.implementation_singleton import rclpy_implementation

        self.subscription = subscription
        self._wait_set = rclpy_implementation.WaitSet(1, 0, 0, 0, 0, 0, context.handle)
        self._empty = 0   # early wakes in a row that took nothing

    def wait(self, timeout: float) -> None:
        with self.subscription.handle:
            self._wait_set.clear_entities()
            self._wait_set.add_subscription(self.subscription.handle)
        waited = time.monotonic()
        self._wait_set.wait(int(timeout * 1e9))
        early = time.monotonic() - waited < timeout / 2
        if self._empty > self.EMPTY_WAKES:  # this thread may run at a real-time priority: never spin
            time.sleep(1e-3)
        self._empty = self._empty + 1 if early else 0

    def took(self) -> None:
        """Something was taken after the last wait."""
        self._empty = 0

    def close(self) -> None:
        self._wait_set.destroy_when_not_in_use()


# --- messages with their writer's GID, on a thread of their own -----------------------------------

class WriterSubscription:
    """A raw subscription of ``node`` whose messages come with their writer's GID:
    ``callback(data: bytes, writer: bytes)`` for each, in arrival order, on a thread of its own.

    rclpy's takes leave the GID out of the message info, and its ``EventsExecutor`` refuses
    callbacks that take message info; an rclpy Waitable would give each message a Task
    (more CPU per message than a subscription's callback, so a flood of another writer's
    messages would delay the ones that matter behind them). Here the
    subscription is a ``detached_subscription`` (no executor takes it) and the thread
    ``<name>`` waits on it (rcl's wait, GIL released) and takes each message with rcl's take
    (``SerializedTaker.take_bytes``: a few us). ``writer`` equals the ``endpoint_gid`` of
    ``node.get_publishers_info_by_topic`` for that writer (as bytes). The callback shares the
    node's state with the executor's callbacks: the owner locks what both touch. An exception
    in it is logged and the thread goes on. ``close()`` (idempotent) ends the thread and
    destroys the subscription, before the node is destroyed.
    """

    #: Longest wait [s] between two looks at the stop flag (a context shut down ends the wait too).
    WAIT = 0.1

    def __init__(self, node, msg_type, topic: str, qos, callback, *, name: str = "writer_subscription"):
        self.subscription = detached_subscription(node, msg_type, topic, qos, raw=True)
        self.callback = callback
        self._node = node
        self._taker = SerializedTaker(self.subscription)
        self._waiter = SubscriptionWait(self.subscription, node.context)
        self._running = True
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    def get_publisher_count(self) -> int:
        return self.subscription.get_publisher_count()

    def _loop(self) -> None:
        context = self._node.context
        while self._running and context.ok():
            try:
                self._waiter.wait(self.WAIT)
                while self._running and (taken := self._taker.take_bytes()) is not None:
                    self._waiter.took()
                    try:
                        self.callback(*taken)
                    except Exception as err:  # noqa: BLE001 - one bad message must not end the intake
                        self._node.get_logger().error(f"{self.subscription.topic_name}: callback failed: "
                                                      f"{type(err).__name__}: {err}")
            except Exception as err:  # noqa: BLE001 - the context shut down under the wait or take
                if self._running and context.ok():
                    self._node.get_logger().error(f"{self.subscription.topic_name}: wait or take failed: {err}")
                    time.sleep(self.WAIT)

    def close(self) -> None:
        """Stop the thread (within ``WAIT``) and destroy the subscription (idempotent)."""
        if not self._running:
            return
        self._running = False
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout=2 * self.WAIT + 1.0)
        self._taker.close()
        self._waiter.close()
        self.subscription.destroy()

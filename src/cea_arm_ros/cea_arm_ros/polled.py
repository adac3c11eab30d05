"""Passive subscriptions: messages the executor never wakes for, taken when the node wants them.

A node that needs the 1 kHz ``joint_states`` or ``/clock`` only now and then (the newest
state when a goal comes, a batch of messages to write) would otherwise pay rclpy's executor
for every message: 383 us of CPU each with ``SingleThreadedExecutor`` against 99 us when
taken in batches every 10 ms (1 kHz, receiver process CPU, ``bench/bench_executors.py``).
A subscription in a ``PassiveGroup`` is left out of every wait set (the executor asks
``can_execute`` first), so its messages wait in the DDS reader's queue (``depth`` of its
QoS) until ``take_all`` or ``take_newest``.
"""

from __future__ import annotations

from rclpy.callback_groups import CallbackGroup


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

"""Exit 0 on SIGINT and SIGTERM: rclpy without its signal handlers, and a spin loop that checks a flag.

rclpy's own handlers (``rclpy.init``'s default) shut the context down from another thread,
which can hit a message take in progress (``RuntimeError: Unable to convert call argument
'0' to Python object`` from ``executors._take_subscription``, exit 1). A Python handler that
raises ``KeyboardInterrupt`` is no cure either: it can fire inside ``take_message``'s
conversion of the message (the same RuntimeError) or in the middle of a callback (half a bag
write). So a signal here only records itself; ``spin`` looks between two callbacks and returns,
and the caller's ``finally`` destroys the node (the recorder closes its bag there). A second
signal raises ``KeyboardInterrupt``: the way out of a callback that hangs.

Usage, every node's ``main``: ``node_main.init(args)`` instead of ``rclpy.init(args=args)``,
then ``return node_main.run(MyNode, "my_node")``: a node that cannot start (a bad parameter:
``parameters.ParameterError``) is refused in one log line, exit status 1, no traceback.

``events=True`` spins with rclpy's ``EventsExecutor`` (C++ dispatch, measured 107 us of CPU
per 1 kHz message against 383 us for ``SingleThreadedExecutor``: ``bench/bench_executors.py``).
The 1 kHz lockstep nodes (simulator, controller) use it. Its limits in rclpy 7.1: a
subscription callback must take the message only (one taking message info raises
``SystemError``), and discovery of a process started after it sometimes takes 2-3 s (measured:
one publication matched late in 3 of 5 runs, never with ``SingleThreadedExecutor``), so a
one-shot message to such a node must wait for its reader (the planner's ``wait_for_subscribers``).
"""

from __future__ import annotations

import signal

import rclpy
import rclpy.logging
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions

from .parameters import ParameterError

#: Longest wait between two looks at the flag [s]: a signal does not wake a wait for ROS events.
POLL_PERIOD = 0.1

#: Signals received since ``init`` (SIGINT, SIGTERM numbers).
received: list[int] = []


def _on_signal(signum, frame) -> None:
    if received:
        raise KeyboardInterrupt
    received.append(signum)


def init(args=None, **kwargs) -> None:
    """``rclpy.init(args=args, **kwargs)`` without rclpy's handlers; SIGINT and SIGTERM set the flag."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO, **kwargs)
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, _on_signal)


def make_executor(context, events: bool = False):
    """``EventsExecutor`` if ``events``, else ``SingleThreadedExecutor``, on ``context``."""
    return EventsExecutor(context=context) if events else SingleThreadedExecutor(context=context)


def spin(node, future=None, *, events: bool = False) -> None:
    """Run ``node``'s callbacks until a signal, the context's shutdown or ``future`` (if given) done."""
    executor = make_executor(node.context, events)
    executor.add_node(node)
    if future is not None:
        future.add_done_callback(lambda _: executor.wake())
    try:
        while not received and node.context.ok() and not (future is not None and future.done()):
            executor.spin_once(timeout_sec=POLL_PERIOD)
    finally:
        executor.remove_node(node)
        executor.shutdown()


def run(make_node, name: str, *, errors=(ValueError,), until=None, events: bool = False) -> int:
    """A node's main after ``init``: the exit status of building ``make_node()`` and spinning it.

    An exception of a type in ``errors`` from ``make_node`` is logged in one line by the logger
    ``name`` (the node's name) and gives 1. Otherwise the node spins until a signal, the
    context's shutdown or ``until(node)`` (a future, if given) done, is destroyed, and the
    result is 0. ``events``: see ``spin``.
    """
    try:
        node = make_node()
    except errors as err:
        text = f"invalid parameter {err}" if isinstance(err, ParameterError) else f"cannot start: {err}"
        rclpy.logging.get_logger(name).fatal(text)
        rclpy.try_shutdown()
        return 1
    try:
        spin(node, until(node) if until is not None else None, events=events)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0

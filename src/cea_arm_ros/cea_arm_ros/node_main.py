"""Exit 0 on SIGINT and SIGTERM: rclpy without its signal handlers, and a spin loop that checks a flag.

rclpy's own handlers (``rclpy.init``'s default) shut the context down from another thread,
which can hit a message take in progress (``RuntimeError: Unable to convert call argument
'0' to Python object`` from ``executors._take_subscription``, exit 1). A Python handler that
raises ``KeyboardInterrupt`` is no cure either: it can fire inside ``take_message``'s
conversion of the message (the same RuntimeError) or in the middle of a callback (half a bag
write). So a signal here only records itself; ``spin`` looks between two callbacks and returns,
and the caller's ``finally`` destroys the node (the recorder closes its bag there). A second
signal raises ``KeyboardInterrupt``: the way out of a callback that hangs.

Usage, every node's ``main``: ``node_main.command_line(args, usage, description, spec)``
(``-h`` / ``--help``: the usage and the parameters, exit 0; unexpected arguments: one line,
exit 2), ``node_main.init(args)`` instead of ``rclpy.init(args=args)``, then ``return
node_main.run(MyNode, "my_node")``: a node that cannot start (a bad parameter:
``parameters.ParameterError``) is refused in one log line, exit status 1, no traceback.

``events=True`` spins with rclpy's ``EventsExecutor`` (C++ dispatch, measured 107 us of CPU
per 1 kHz message against 383 us for ``SingleThreadedExecutor``: ``bench/bench_executors.py``).
The 1 kHz lockstep nodes (simulator, controller) use it. Its limits in rclpy 7.1: a
subscription callback must take the message only (one taking message info raises
``SystemError``), and discovery of a process started after it sometimes takes 2-3 s (measured:
one publication matched late in 3 of 5 runs, never with ``SingleThreadedExecutor``), so a
one-shot message to such a node must wait for its reader (the planner waits for the controller's,
found by its node: its ``controller_name``).
"""

from __future__ import annotations

import signal
import sys

import rclpy
import rclpy.logging
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from .parameters import ParameterError

#: Longest wait between two looks at the flag [s]: a signal does not wake a wait for ROS events.
POLL_PERIOD = 0.1

#: Signals received since ``init`` (SIGINT, SIGTERM numbers).
received: list[int] = []


def _on_signal(signum, frame) -> None:
    if received:
        raise KeyboardInterrupt
    received.append(signum)


#: Exit status of a command line that is not understood (argparse's).
EXIT_USAGE = 2


def help_text(usage: str, description: str, spec=None) -> str:
    """``usage``, the first paragraph of ``description`` (a module docstring) and, if ``spec`` (a
    ParameterSpec), each parameter with its type, default, range and description."""
    lines = [f"usage: {usage}", "", (description or "").strip().split("\n\n")[0]]
    if spec is not None:
        lines += ["", "parameters (--ros-args -p name:=value, or --params-file FILE):"]
        for p in spec:
            kind = getattr(p.type, "__name__", str(p.type)) if not hasattr(p.type, "__args__") else str(p.type)
            extra = " (read-only)" if p.read_only else ""
            bounds = f", in [{p.range[0]:g}, {p.range[1]:g}]" if p.range is not None else ""
            lines.append(f"  {p.name} ({kind}, default {p.default!r}{bounds}){extra}")
            lines.append(f"      {p.description}")
    lines += ["", "ROS arguments after --ros-args: -p, --params-file, -r (remapping, -r __ns:=/arm1), --log-level."]
    return "\n".join(lines)


def command_line(args, usage: str, description: str, spec=None, positional: int = 0) -> list:
    """The arguments of ``args`` (default ``sys.argv``) outside ``--ros-args``, program name left out.

    ``-h`` / ``--help`` among them: ``help_text`` on stdout and SystemExit(0). Not exactly
    ``positional`` of them, or one starting with ``-``: one line on stderr and SystemExit(2).
    """
    argv = remove_ros_args(args if args is not None else sys.argv)[1:]
    if "-h" in argv or "--help" in argv:
        print(help_text(usage, description, spec))
        raise SystemExit(0)
    options = [a for a in argv if a.startswith("-")]
    if options or len(argv) != positional:
        what = f"unknown option {options[0]}" if options else f"expected {positional} argument(s), got {argv}"
        print(f"usage: {usage} ({what}; --help for help)", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)
    return argv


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

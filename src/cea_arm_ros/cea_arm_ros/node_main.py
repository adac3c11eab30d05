"""Node mains and the signal policy of every program: rclpy without its signal handlers.

rclpy's own handlers shut the context down from another thread, which can hit a message
take in progress (a ``RuntimeError`` out of ``executors._take_subscription``, exit 1), and
a handler that raises ``KeyboardInterrupt`` can fire inside the conversion of a message
(the same RuntimeError) or in the middle of a callback (half a bag write). So, while ROS
calls are in progress, SIGINT and SIGTERM only record themselves (``received``); the
program looks between two ROS calls: ``spin`` returns, a program's wait loop calls
``check_signals``. A second signal raises ``KeyboardInterrupt`` at once: the way out of a
wait that hangs. A node defers them for its whole life (``init``); a program that also
does long work without ROS (the demo's analysis) defers them only around its ROS calls
(``init(defer_signals=False)`` and ``signals_deferred``), so that a signal outside them
raises at once. SIGUSR1 writes every thread's Python stack to stderr.

Usage, every node's ``main``: ``node_main.command_line(args, usage, description, spec)``
(``-h`` / ``--help``: the usage and the parameters, exit 0; unexpected arguments: one line,
exit 2; ROS arguments rcl cannot parse, such as a missing or malformed ``--params-file`` or a
trailing ``-p``: one line, exit 1), ``node_main.init(args)`` instead of
``rclpy.init(args=args)``, then ``return node_main.run(MyNode, "my_node")``: a node that cannot start (a bad parameter:
``parameters.ParameterError``) is refused in one log line, exit status 1, no traceback.

``events=True`` spins with rclpy's ``EventsExecutor`` (C++ dispatch, far less CPU per
message than ``SingleThreadedExecutor``: doc/measurements.md); the 1 kHz lockstep nodes
(simulator, controller) use it. Its limits in rclpy 7.1: a subscription callback must take
the message only (one taking message info raises ``SystemError``), and discovery of a
process started after it can take seconds, so a one-shot message to such a node must wait
for its reader (the planner waits for the controller's, found by its node: its
``controller_name``).

Exit (``run``): once the node is destroyed and rclpy shut down (its DDS participant deleted,
so peers see it leave at once) the process runs its ``atexit`` functions, flushes Python's
and C's output streams and ends with ``os._exit``, skipping the interpreter's own
finalization, which can take seconds on a loaded machine (garbage-collecting the numba,
scipy and rclpy objects; ``exit_process``).
Log lines: rcutils writes them to C's stderr (unbuffered), or with
``RCUTILS_LOGGING_USE_STDOUT=1`` to C's stdout, fully buffered into a file unless
``RCUTILS_LOGGING_BUFFERED_STREAM=1`` or ``PYTHONUNBUFFERED=1`` (CPython then makes C's
streams unbuffered too; ``cea_arm_ros.processes`` sets it); the exit flushes them anyway.
Diagnosis of a node that does not stop: ``kill -USR1 <pid>`` writes every thread's Python
stack to its log (``faulthandler``), and from the first signal a node that has not ended
within ``EXIT_DEADLINE`` writes them and exits with status 1 by itself.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import faulthandler
import os
import re
import signal
import sys
import threading
from pathlib import Path
from typing import Callable, NamedTuple

import rclpy
import rclpy.logging
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from .parameters import ParameterError
from .processes import use_discovery_profile

#: Longest wait between two looks at the flag [s]: a signal does not wake a wait for ROS events.
POLL_PERIOD = 0.1

#: SIGINT and SIGTERM received while deferred (their numbers), since the handlers were installed.
received: list[int] = []

#: The signals that stop a program (``KeyboardInterrupt``, at once or at the next safe point).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

#: Wall time [s] from the first signal after which a node still running dumps every thread's
#: stack into its log and exits with status 1 (a normal stop takes well under a second).
EXIT_DEADLINE = 10.0


class _Policy:
    """Whether a stop signal only records itself now (``deferred``) and whether the first one
    arms the exit deadline (``exit_deadline``, a node's; None for a program)."""

    deferred = False
    exit_deadline: float | None = None


def _on_signal(signum, frame) -> None:
    """SIGINT, SIGTERM: recorded while deferred (the first one), otherwise KeyboardInterrupt now."""
    if received or not _Policy.deferred:
        raise KeyboardInterrupt
    received.append(signum)
    if _Policy.exit_deadline is not None:
        faulthandler.dump_traceback_later(_Policy.exit_deadline, exit=True)


def install_signal_handlers(exit_deadline: float | None = None) -> None:
    """The policy's handlers: SIGINT and SIGTERM to ``_on_signal`` (the first one arms
    ``exit_deadline`` [s], if given), SIGUSR1 writes every thread's stack to stderr."""
    _Policy.exit_deadline = exit_deadline
    for signum in STOP_SIGNALS:
        signal.signal(signum, _on_signal)
    faulthandler.register(signal.SIGUSR1, all_threads=True)


def check_signals() -> None:
    """A safe point: KeyboardInterrupt if a stop signal was recorded (a program's wait loops
    call it between two ROS calls)."""
    if received:
        raise KeyboardInterrupt


@contextlib.contextmanager
def signals_deferred():
    """A program's ROS phase: inside, a stop signal only records itself (``check_signals``
    raises it); one still recorded when the outermost phase ends raises KeyboardInterrupt there."""
    before = _Policy.deferred
    _Policy.deferred = True
    try:
        yield
    finally:
        _Policy.deferred = before
    if received and not before:
        raise KeyboardInterrupt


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
            bounds = f", {p.constraint()}" if p.constraint() else ""
            lines.append(f"  {p.name} ({kind}, default {p.default!r}{bounds}){extra}")
            lines.append(f"      {p.description}")
    lines += ["", "ROS arguments after --ros-args: -p, --params-file, -r (remapping, -r __ns:=/arm1), --log-level."]
    return "\n".join(lines)


#: Exit status of ROS arguments rcl cannot parse (a missing or malformed ``--params-file``, a
#: trailing ``-p``): they are parameters, so the status of an invalid parameter.
EXIT_ROS_ARGS = 1


def ros_args_problem(err: Exception) -> str:
    """rcl's message for unparsable ROS arguments on one line, without its C source locations."""
    text = re.sub(r",? at [^\s,]+\.c:\d+", "", str(err))
    text = " ".join(text.replace("Failed to parse ROS arguments: ", "").split())
    match = re.search(r"--params-file (.+?)'", text)
    if match and not Path(match.group(1)).is_file():
        state = "is a folder" if Path(match.group(1)).is_dir() else "no such file"
        return f"--params-file {match.group(1)}: {state}"
    return text


def without_ros_args(args, prog: str) -> list:
    """``rclpy.utilities.remove_ros_args(args)``; ROS arguments rcl cannot parse (rcl reads every
    ``--params-file`` here) are one line on stderr, ``prog: invalid ROS arguments: ...``, and
    SystemExit(EXIT_ROS_ARGS) instead of rcl's traceback."""
    try:
        return remove_ros_args(args if args is not None else sys.argv)
    except rclpy_implementation.RCLInvalidROSArgsError as err:
        print(f"{prog}: invalid ROS arguments: {ros_args_problem(err)}", file=sys.stderr)
        raise SystemExit(EXIT_ROS_ARGS) from None


def command_line(args, usage: str, description: str, spec=None, positional: int = 0, flags=()) -> list:
    """The arguments of ``args`` (default ``sys.argv``) outside ``--ros-args``, program name left out.

    ``-h`` / ``--help`` among them: ``help_text`` on stdout and SystemExit(0). Not exactly
    ``positional`` of them besides the options ``flags`` allows (e.g. ``("--exit-on-conflict",)``,
    returned among them), or another one starting with ``-``: one line on stderr and SystemExit(2).
    ROS arguments rcl cannot parse: one line and SystemExit(1) (``without_ros_args``).
    """
    argv = without_ros_args(args, usage.split()[0])[1:]
    if "-h" in argv or "--help" in argv:
        print(help_text(usage, description, spec))
        raise SystemExit(0)
    options = [a for a in argv if a.startswith("-") and a not in flags]
    if options or len([a for a in argv if a not in flags]) != positional:
        what = f"unknown option {options[0]}" if options else f"expected {positional} argument(s), got {argv}"
        print(f"usage: {usage} ({what}; --help for help)", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)
    return argv


def init(args=None, *, defer_signals: bool = True, **kwargs) -> None:
    """``rclpy.init(args=args, **kwargs)`` without rclpy's handlers, and the signal policy
    installed (see the module docstring). ``defer_signals``: a node's, for its whole life, with
    the exit deadline; False for a program that defers them only in ``signals_deferred``.
    The process's participants take the stack's Fast DDS profile unless the user names one
    (``processes.use_discovery_profile``)."""
    use_discovery_profile(os.environ)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO, **kwargs)
    install_signal_handlers(EXIT_DEADLINE if defer_signals else None)
    if defer_signals:
        _Policy.deferred = True


def exit_process(status: int) -> None:
    """End the process now with ``status``: the ``atexit`` functions run and Python's and C's
    output streams are flushed (the logs reach their file even when stdout is a buffered
    file), but not the interpreter's finalization (see the module docstring). For a main
    whose node is destroyed and whose rclpy context is shut down."""
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):  # closed or replaced by the caller
            pass
    try:
        ctypes.CDLL(None).fflush(None)  # rcutils writes its console lines with C stdio
    except (AttributeError, OSError):
        pass
    os._exit(status)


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


def _cannot_start(name: str, err: Exception) -> None:
    """The one log line of a node that could not be built (logger ``name``)."""
    text = f"invalid parameter {err}" if isinstance(err, ParameterError) else f"cannot start: {err}"
    rclpy.logging.get_logger(name).fatal(text)


def run(make_node, name: str, *, errors=(ValueError,), until=None, events: bool = False) -> int:
    """A node's main after ``init``: the exit status of building ``make_node()`` and spinning it.

    An exception of a type in ``errors`` from ``make_node`` is logged in one line by the logger
    ``name`` (the node's name) and gives 1. Otherwise the node spins until a signal, the
    context's shutdown or ``until(node)`` (a future, if given) done, is destroyed, rclpy is
    shut down and the process ends with status 0, or the node's ``exit_status`` if it set one
    (a node that stops itself on a fault: ``until`` done, ``exit_status = 1``), through
    ``exit_process``: this does not return. ``events``: see ``spin``.
    """
    try:
        node = make_node()
    except errors as err:
        _cannot_start(name, err)
        rclpy.try_shutdown()
        return 1
    try:
        spin(node, until(node) if until is not None else None, events=events)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    exit_process(int(getattr(node, "exit_status", 0)))


class NodeSpec(NamedTuple):
    """One node of a process that runs several (``run_together``): ``make`` builds it, ``name``
    is its logger's name, ``events``, ``until`` and ``errors`` as for ``run``."""

    make: Callable
    name: str
    events: bool = False
    until: Callable | None = None
    errors: tuple = (ValueError,)


def run_together(specs) -> int:
    """A main after ``init`` for several nodes in one process (the 1 kHz pair: the simulator's
    state and the controller's answer then go through one DDS participant, not shared memory).

    Each node is built on a thread of its own, in ``specs`` order and one after the other (a
    node's real-time settings are its thread's), then all spin, each on its own executor and
    thread, until a signal, the context's shutdown or one node's ``until`` done (a node that
    stops itself stops the process). An exception of a type in its ``errors`` while one is built
    is logged in one line by its logger and gives 1, after the ones already built are destroyed.
    Then every node is destroyed, in the reverse order, rclpy is shut down and the process ends
    with the largest ``exit_status`` of its nodes (0 by default), through ``exit_process``:
    this does not return.
    """
    from rclpy.task import Future

    stop = Future()
    nodes: list = []
    failed: list = []

    def finish(_=None) -> None:
        if not stop.done():
            stop.set_result(None)

    def serve(spec: NodeSpec, built: threading.Event, go: threading.Event) -> None:
        try:
            node = spec.make()
        except spec.errors as err:
            _cannot_start(spec.name, err)
            failed.append(spec.name)
            built.set()
            return
        except BaseException:  # a bug: its traceback, and the others end
            failed.append(spec.name)
            built.set()
            raise
        nodes.append(node)
        built.set()
        go.wait()
        if failed:
            return
        done = Future()
        stop.add_done_callback(lambda _: done.done() or done.set_result(None))
        if spec.until is not None:
            spec.until(node).add_done_callback(lambda _: finish())
        try:
            spin(node, done, events=spec.events)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            finish()

    go = threading.Event()
    threads = []
    for spec in specs:
        built = threading.Event()
        thread = threading.Thread(target=serve, args=(spec, built, go), name=spec.name, daemon=True)
        thread.start()
        threads.append(thread)
        built.wait()
        if failed:
            break
    go.set()
    try:
        while not failed and any(t.is_alive() for t in threads):
            for t in threads:
                t.join(POLL_PERIOD)
    finally:
        finish()
        for t in threads:
            t.join(EXIT_DEADLINE)
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
    if failed:
        return 1
    exit_process(max(int(getattr(node, "exit_status", 0)) for node in nodes))


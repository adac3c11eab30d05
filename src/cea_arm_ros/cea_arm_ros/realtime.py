"""Real-time set-up of a periodic loop thread: priority, memory locking, GC, absolute deadlines.

What ROS real-time users give a control loop (ros2_control_node: ``thread_priority``,
``lock_memory``), in one place for every node with a wall-clock loop:

* ``set_thread_priority(priority)``: SCHED_FIFO at ``priority`` (1..99) for the calling
  thread (``os.sched_setscheduler(0, ...)`` acts on the calling thread on Linux) and the
  process's other threads (the GIL is shared: see the function); 0 leaves the normal
  scheduler. Needs CAP_SYS_NICE or an RLIMIT_RTPRIO allowance; without it the
  refusal is returned as text for the node to log, the loop runs on.
* ``lock_memory()``: ``mlockall(MCL_CURRENT | MCL_FUTURE)`` through ctypes, so no page of
  the process is paged out (or faulted in again) under a deadline; refused likewise
  (CAP_IPC_LOCK or RLIMIT_MEMLOCK).
* ``GcOutsideDeadlines``: the cyclic garbage collector stopped (``gc.freeze`` moves what
  start-up allocated out of its reach, ``gc.disable`` stops the automatic passes, which
  run in whichever thread allocates and hold the GIL, so a pass in the executor thread
  would delay the loop too); the loop calls ``collect_if_due()`` right after its
  deadline-critical part, where the period has slack: one young-generation pass every
  ``period`` s, a full one every ``full_period`` s.
* ``AbsoluteClock.sleep_until(deadline)``: ``clock_nanosleep(CLOCK_MONOTONIC,
  TIMER_ABSTIME)`` through ctypes (the GIL released while asleep), so the wake-up is at
  the deadline itself whatever ran between computing it and sleeping; ``time.sleep`` takes
  a relative delay instead. Deadlines are ``time.monotonic()`` seconds (CLOCK_MONOTONIC).
* ``PeriodicDeadlines``: a period's start on its deadline, and the count of missed ones
  (a period that starts more than one period late; the schedule then re-anchors).

``RealtimeSettings`` carries the four choices as node parameters give them
(``realtime_parameters`` declares them, ``settings_from`` reads them), and
``apply_to_current_thread`` applies them from the loop thread, returning one line per
measure (applied or refused) for the node's log.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import os
import time
from dataclasses import dataclass

MCL_CURRENT, MCL_FUTURE = 1, 2
CLOCK_MONOTONIC = getattr(time, "CLOCK_MONOTONIC", 1)
TIMER_ABSTIME = 1
#: SCHED_FIFO priorities Linux accepts.
PRIORITY_RANGE = (1, 99)


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


def _libc():
    return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)


def set_thread_priority(priority: int, whole_process: bool = True) -> str:
    """SCHED_FIFO at ``priority`` for the calling thread and, with ``whole_process``, for every
    other thread of the process (threads started later inherit it from their creator); returns
    what was done or why not.

    The whole process, because a Python loop thread shares the GIL (and the node's locks) with
    the executor and DDS threads: a high-priority loop waiting for the GIL held by a thread of
    normal priority, preempted by the rest of the machine, would wait as long as that thread.
    """
    if priority == 0:
        return "thread priority: normal scheduler (thread_priority 0)"
    lo, hi = PRIORITY_RANGE
    if not lo <= priority <= hi:
        raise ValueError(f"thread priority: expected 0 or {lo}..{hi}, got {priority}")
    if not hasattr(os, "sched_setscheduler"):
        return f"thread priority {priority} refused: no os.sched_setscheduler on this platform"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as err:
        return (f"thread priority {priority} refused ({err.strerror}): needs CAP_SYS_NICE or an RLIMIT_RTPRIO "
                f"allowance (e.g. /etc/security/limits.conf rtprio); running on the normal scheduler")
    if not whole_process:
        return f"thread priority: SCHED_FIFO {priority} (loop thread)"
    others = 0
    for tid in _thread_ids():
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
            others += 1
        except OSError:                       # a thread that ended meanwhile
            pass
    return f"thread priority: SCHED_FIFO {priority} (loop thread and {others - 1} other threads of the process)"


def _thread_ids() -> list[int]:
    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return []


def lock_memory() -> str:
    """``mlockall(MCL_CURRENT | MCL_FUTURE)``; returns what was done or why not."""
    try:
        libc = _libc()
    except OSError as err:
        return f"memory lock refused: no C library ({err})"
    if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
        errno = ctypes.get_errno()
        return (f"memory lock refused ({os.strerror(errno)}): needs CAP_IPC_LOCK or a large enough "
                f"RLIMIT_MEMLOCK (ulimit -l)")
    return "memory locked (mlockall current and future pages)"


class GcOutsideDeadlines:
    """The cyclic GC off; young-generation passes every ``period`` s and full ones every
    ``full_period`` s, run when the loop says it has slack (``collect_if_due``)."""

    def __init__(self, period: float = 0.1, full_period: float = 10.0):
        self.period, self.full_period = period, full_period
        self.was_enabled = gc.isenabled()
        gc.collect()
        gc.freeze()
        gc.disable()
        now = time.monotonic()
        self._next, self._next_full = now + period, now + full_period
        self.passes = 0
        self.longest = 0.0  # longest pass [s]

    def collect_if_due(self, now: float) -> None:
        """One pass if due at ``now`` (time.monotonic() s): full if that is due, else generation 0."""
        if now < self._next:
            return
        self._next = now + self.period
        start = time.perf_counter()
        if now >= self._next_full:
            self._next_full = now + self.full_period
            gc.collect()
        else:
            gc.collect(0)
        self.longest = max(self.longest, time.perf_counter() - start)
        self.passes += 1

    def restore(self) -> None:
        """Back to the automatic collector (when the loop ends)."""
        gc.unfreeze()
        if self.was_enabled:
            gc.enable()


class AbsoluteClock:
    """Sleeps to absolute CLOCK_MONOTONIC deadlines (``clock_nanosleep`` TIMER_ABSTIME)."""

    def __init__(self):
        self._sleep = _libc().clock_nanosleep
        self._sleep.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.POINTER(_Timespec), ctypes.POINTER(_Timespec)]
        self._sleep.restype = ctypes.c_int
        self._ts = _Timespec()

    def sleep_until(self, deadline: float) -> None:
        """Return at ``deadline`` (time.monotonic() seconds) or at once if it has passed."""
        ns = int(deadline * 1e9)
        self._ts.tv_sec, self._ts.tv_nsec = divmod(ns, 1_000_000_000)
        while self._sleep(CLOCK_MONOTONIC, TIMER_ABSTIME, ctypes.byref(self._ts), None) == 4:  # EINTR
            pass


class RelativeClock:
    """``time.sleep(deadline - now)``: the plain way, kept to compare against."""

    @staticmethod
    def sleep_until(deadline: float) -> None:
        delay = deadline - time.monotonic()
        if delay > 0:
            time.sleep(delay)


class PeriodicDeadlines:
    """Deadlines every ``period`` [s] from the first ``wait()``'s call, slept to with
    ``sleep_until`` (a clock's); ``missed``: periods that started more than one period late
    (each re-anchors the schedule at its start: later deadlines count from there)."""

    def __init__(self, period: float, sleep_until):
        self.period = float(period)
        self._sleep_until = sleep_until
        self.missed = 0
        self._previous = time.monotonic()
        self._deadline = self._previous + self.period

    def wait(self) -> tuple[float, float]:
        """Sleep to the next deadline; (this period's start, time since the previous start) [s]."""
        self._sleep_until(self._deadline)
        now = time.monotonic()
        interval, self._previous = now - self._previous, now
        if now - self._deadline > self.period:
            self.missed += 1
            self._deadline = now
        self._deadline += self.period
        return now, interval


@dataclass(frozen=True)
class RealtimeSettings:
    """The real-time choices of a loop: ``thread_priority`` (0 = normal scheduler, else SCHED_FIFO
    1..99), ``lock_memory``, ``gc_outside_deadlines``, ``absolute_deadlines``."""

    thread_priority: int = 0
    whole_process: bool = True
    lock_memory: bool = False
    gc_outside_deadlines: bool = False
    absolute_deadlines: bool | None = False  # None: a thread that never sleeps to a deadline


@dataclass
class RealtimeLoop:
    """What ``apply_to_current_thread`` set up: the clock to sleep with, the GC policy (or None)
    and one log line per measure."""

    clock: object
    gc: GcOutsideDeadlines | None
    report: list[str]

    def after_deadline_work(self, now: float) -> None:
        """Call right after the deadline-critical part of a period (GC pass if due)."""
        if self.gc is not None:
            self.gc.collect_if_due(now)

    def close(self) -> None:
        if self.gc is not None:
            self.gc.restore()


def realtime_parameters(threads: str, *, deadlines: bool, priority: int = 50, lock_memory: bool = True,
                        prefix: str = "") -> list:
    """The node parameters of the real-time set-up (``cea_arm_ros.parameters.Param``, read-only):
    ``thread_priority`` (SCHED_FIFO for ``threads``, the description's words; default
    ``priority``), ``lock_memory`` (default ``lock_memory``), ``gc_outside_deadlines`` and, with
    ``deadlines`` (a loop that sleeps), ``absolute_deadlines``; ``prefix`` starts each description."""
    from .parameters import Param

    lo, hi = PRIORITY_RANGE
    params = [
        Param("thread_priority", int, priority, f"{prefix}SCHED_FIFO priority of {threads} ({lo}..{hi}; 0 = normal "
              "scheduler); refused with a log line where the process may not (CAP_SYS_NICE / RLIMIT_RTPRIO)",
              range=(0, hi), read_only=True),
        Param("lock_memory", bool, lock_memory, f"{prefix}mlockall the process's current and future pages (refused "
              "with a log line without CAP_IPC_LOCK / RLIMIT_MEMLOCK)", read_only=True),
        Param("gc_outside_deadlines", bool, True, f"{prefix}garbage collector frozen and disabled, its passes run "
              "right after a period's work instead of inside one", read_only=True),
    ]
    if deadlines:
        params.append(Param("absolute_deadlines", bool, True, f"{prefix}sleep to each absolute deadline "
                            "(clock_nanosleep TIMER_ABSTIME) instead of time.sleep of the remaining delay",
                            read_only=True))
    return params


def settings_from(values: dict, *, whole_process: bool) -> RealtimeSettings:
    """The ``RealtimeSettings`` of the declared ``realtime_parameters`` ``values`` (name -> value)."""
    return RealtimeSettings(thread_priority=values["thread_priority"], whole_process=whole_process,
                            lock_memory=values["lock_memory"], gc_outside_deadlines=values["gc_outside_deadlines"],
                            absolute_deadlines=values.get("absolute_deadlines"))


def apply_to_current_thread(settings: RealtimeSettings) -> RealtimeLoop:
    """Apply ``settings`` from the loop thread itself (the priority is per thread)."""
    report = [set_thread_priority(settings.thread_priority, settings.whole_process)]
    report.append(lock_memory() if settings.lock_memory else "memory lock: off (lock_memory false)")
    collector = GcOutsideDeadlines() if settings.gc_outside_deadlines else None
    report.append("garbage collector: frozen, disabled, passes between periods" if collector is not None
                  else "garbage collector: automatic (gc_outside_deadlines false)")
    clock = AbsoluteClock() if settings.absolute_deadlines else RelativeClock()
    if settings.absolute_deadlines is not None:
        report.append("deadlines: clock_nanosleep TIMER_ABSTIME" if settings.absolute_deadlines
                      else "deadlines: time.sleep(relative delay)")
    return RealtimeLoop(clock=clock, gc=collector, report=report)

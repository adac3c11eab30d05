"""cea_arm_ros.realtime: priority, memory lock, GC outside deadlines, absolute-deadline sleeps.

The priority and the memory lock act on a whole process (or thread), so they run in a
child process; each check compares what the function reports with what the kernel says.
"""

import gc
import os
import subprocess
import sys
import threading
import time
import weakref

import pytest

from cea_arm_ros import realtime


def _child(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_priority_zero_keeps_the_normal_scheduler():
    before = os.sched_getscheduler(0)
    assert "normal scheduler" in realtime.set_thread_priority(0)
    assert os.sched_getscheduler(0) == before


@pytest.mark.parametrize("bad", [-1, 100, 1000])
def test_priority_outside_the_fifo_range_is_refused(bad):
    with pytest.raises(ValueError, match=str(bad)):
        realtime.set_thread_priority(bad)


def test_priority_report_matches_every_thread_of_the_process():
    out = _child(
        "import os, threading, time\n"
        "from cea_arm_ros import realtime\n"
        "t = threading.Thread(target=time.sleep, args=(2,)); t.start()\n"
        "print(realtime.set_thread_priority(7))\n"
        "for tid in os.listdir('/proc/self/task'):\n"
        "    print(tid, os.sched_getscheduler(int(tid)), os.sched_getparam(int(tid)).sched_priority)\n")
    report, *threads = out.strip().splitlines()
    rows = [tuple(int(v) for v in line.split()) for line in threads]
    assert len(rows) >= 2
    if "refused" in report:         # not permitted here: nothing changed
        assert all(policy != os.SCHED_FIFO for _tid, policy, _p in rows), out
    else:
        assert report.startswith("thread priority: SCHED_FIFO 7"), report
        assert all(policy == os.SCHED_FIFO and prio == 7 for _tid, policy, prio in rows), out


def test_priority_of_the_loop_thread_only():
    result = {}

    def loop():
        result["report"] = realtime.set_thread_priority(3, whole_process=False)
        result["policy"] = os.sched_getscheduler(0)
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))  # leave the test process as it was

    main_policy = os.sched_getscheduler(0)
    t = threading.Thread(target=loop)
    t.start()
    t.join()
    assert os.sched_getscheduler(0) == main_policy
    if "refused" not in result["report"]:
        assert result["policy"] == os.SCHED_FIFO, result


def test_lock_memory_report_matches_the_kernel():
    out = _child(
        "from cea_arm_ros import realtime\n"
        "print(realtime.lock_memory())\n"
        "print([l for l in open('/proc/self/status') if l.startswith('VmLck')][0].split()[1])\n")
    report, locked_kb = out.strip().splitlines()
    if "refused" in report:
        assert int(locked_kb) == 0, out
    else:
        assert int(locked_kb) > 0, out


class _Cycle:
    def __init__(self):
        self.me = self


def test_gc_outside_deadlines_collects_only_when_told():
    was = gc.isenabled()
    collector = realtime.GcOutsideDeadlines(period=0.5, full_period=10.0)
    try:
        assert not gc.isenabled()
        cycle = _Cycle()
        alive = weakref.ref(cycle)
        del cycle
        start = time.monotonic()
        collector.collect_if_due(start)          # not due yet: nothing collected
        assert collector.passes == 0 and alive() is not None
        collector.collect_if_due(start + 1.0)    # due: a young-generation pass frees the cycle
        assert collector.passes == 1 and alive() is None
    finally:
        collector.restore()
    assert gc.isenabled() == was


@pytest.mark.parametrize("clock", [realtime.AbsoluteClock(), realtime.RelativeClock()], ids=["absolute", "relative"])
def test_sleep_until_never_wakes_before_the_deadline(clock):
    for delay in (0.0005, 0.002, 0.01):
        deadline = time.monotonic() + delay
        clock.sleep_until(deadline)
        assert time.monotonic() >= deadline
    clock.sleep_until(time.monotonic() - 1.0)    # a deadline already past returns


def test_periodic_deadlines_count_a_late_period_once_and_re_anchor():
    """A period that starts 2.5 periods late is one missed deadline; the next deadline is one
    period after that late start (re-anchored), not the missed schedule's; on-time periods
    miss none. Times from the real clock, the stall injected by the sleep function."""
    period = 0.02
    clock = realtime.AbsoluteClock()
    calls = []

    def sleep_until(deadline):
        calls.append(deadline)
        clock.sleep_until(deadline + (2.5 * period if len(calls) == 3 else 0.0))

    schedule = realtime.PeriodicDeadlines(period, sleep_until)
    starts = [schedule.wait()[0] for _ in range(5)]
    assert schedule.missed == 1
    assert calls[1] - calls[0] == pytest.approx(period) and calls[2] - calls[1] == pytest.approx(period)
    assert calls[3] == pytest.approx(starts[2] + period)  # re-anchored at the late start
    assert all(start >= deadline for start, deadline in zip(starts, calls))


def test_apply_reports_one_line_per_measure():
    loop = realtime.apply_to_current_thread(realtime.RealtimeSettings())
    try:
        assert len(loop.report) == 4
        assert isinstance(loop.clock, realtime.RelativeClock) and loop.gc is None
    finally:
        loop.close()


def test_a_thread_that_never_sleeps_to_a_deadline_gets_no_deadline_line():
    loop = realtime.apply_to_current_thread(realtime.RealtimeSettings(absolute_deadlines=None))
    try:
        assert len(loop.report) == 3 and not any(line.startswith("deadlines") for line in loop.report)
    finally:
        loop.close()


def test_parameters_and_the_settings_they_give():
    loop_params = {p.name: p for p in realtime.realtime_parameters("the loop", deadlines=True, prefix="realtime: ")}
    assert list(loop_params) == ["thread_priority", "lock_memory", "gc_outside_deadlines", "absolute_deadlines"]
    assert all(p.read_only and p.description.startswith("realtime: ") for p in loop_params.values())
    assert loop_params["thread_priority"].default == 50 and loop_params["thread_priority"].range == (0, 99)
    assert "the loop" in loop_params["thread_priority"].description
    thread_params = {p.name: p for p in realtime.realtime_parameters("x", deadlines=False, priority=0,
                                                                     lock_memory=False)}
    assert list(thread_params) == ["thread_priority", "lock_memory", "gc_outside_deadlines"]
    values = {name: p.default for name, p in thread_params.items()}
    assert realtime.settings_from(values, whole_process=False) == realtime.RealtimeSettings(
        thread_priority=0, whole_process=False, lock_memory=False, gc_outside_deadlines=True,
        absolute_deadlines=None)
    values = {name: p.default for name, p in loop_params.items()}
    assert realtime.settings_from(values, whole_process=True).absolute_deadlines is True


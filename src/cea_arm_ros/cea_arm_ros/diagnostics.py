"""Health on ``/diagnostics`` (diagnostic_msgs/DiagnosticArray, 1 Hz) and throttled warnings.

The ROS convention that ``rqt_robot_monitor``, ``diagnostic_aggregator`` and Foxglove's
diagnostics panel read: every node publishes, once per ``diagnostics.period`` (wall clock,
so it keeps going while simulated time stalls), one ``DiagnosticStatus`` whose

* ``name`` is ``"<node's fully qualified name>: <task>"`` (``/arm1/cea_arm_sim: simulation``):
  the topic is the absolute ``/diagnostics`` (the convention, also inside a namespace; a
  monitor reads one topic), so the namespace travels in the name;
* ``hardware_id`` is ``HARDWARE_ID``;
* ``values`` are numbers as text (``KeyValue``; integers as integers, floats with 6
  significant digits, booleans ``true``/``false``);
* ``level`` is the worst of the thresholds' levels (OK / WARN / ERROR) and ``message`` says
  which values made it (``"OK"`` when none did).

Thresholds are node parameters (``diagnostics.<key>.warn``, ``diagnostics.<key>.error``,
declared through ``threshold_parameters`` in the node's ``ParameterSpec``, read at each
publication so a run-time set applies at the next one). A threshold of 0 is off. A
``Threshold`` compares the value it is given, a gauge (largest tracking error, p99 update
time) or, through ``Status.counter``, the increase of a counter since the previous
publication (hard-stop contacts per period). ``below=True`` flags low values (free disk).

Usage in a node's ``__init__`` after ``spec.declare``::

    self.diagnostics = Diagnostics(self, "simulation", self._fill_diagnostics, THRESHOLDS)

    def _fill_diagnostics(self, status: Status) -> None:
        status.add("simulated_time", t)                              # a value
        status.add("max_tracking_error", err, "tracking_error")      # a gauge with its threshold
        status.counter("lockstep_timeouts", n, "lockstep_timeouts")  # a counter, threshold per period

``ThrottledLog`` is the one way to log a repeated warning (hard stops, refusals): one line
per kind at most every ``period`` s, each line saying how many so far; its ``counts`` feed
the diagnostics.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType

from . import qos
from .parameters import Param

TOPIC = "/diagnostics"
HARDWARE_ID = "cea_arm"
#: Parameter of the publication period [s].
PERIOD_PARAMETER = "diagnostics.period"
OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
LEVEL_NAMES = {DiagnosticStatus.OK: "OK", DiagnosticStatus.WARN: "WARN", DiagnosticStatus.ERROR: "ERROR",
               DiagnosticStatus.STALE: "STALE"}


@dataclass(frozen=True)
class Threshold:
    """Defaults of the parameters ``diagnostics.<key>.warn`` / ``.error``: WARN from ``warn``,
    ERROR from ``error`` (a value >= it, or <= it when ``below``); 0 turns a level off.
    ``description`` says what is compared, with its unit."""

    key: str
    warn: float
    error: float
    description: str
    below: bool = False

    def parameter(self, level: str) -> str:
        return f"diagnostics.{self.key}.{level}"


def status_values(status: DiagnosticStatus) -> dict:
    """A DiagnosticStatus's key-value pairs as a dict (values as the strings sent)."""
    return {kv.key: kv.value for kv in status.values}


def level_of(value: float, warn: float, error: float, below: bool = False) -> int:
    """OK, WARN or ERROR for ``value`` against the thresholds (0 = that level off)."""
    if not math.isfinite(value):
        return DiagnosticStatus.OK
    def reached(limit):
        return limit > 0 and (value <= limit if below else value >= limit)
    if reached(error):
        return DiagnosticStatus.ERROR
    if reached(warn):
        return DiagnosticStatus.WARN
    return DiagnosticStatus.OK


def _check_threshold(value, name: str) -> None:
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name}: must be a finite number >= 0 (0 turns this level off), got {value!r}")


def threshold_parameters(thresholds, period: float = 1.0) -> list[Param]:
    """The ``Param`` rows of ``diagnostics.period`` and of each threshold's warn and error levels."""
    rows = [Param(PERIOD_PARAMETER, float, float(period), "publication period of this node's status on "
                  "/diagnostics [s] (wall clock)", range=(0.01, 60.0))]
    for t in thresholds:
        side = "at or below" if t.below else "at or above"
        for level, default in (("warn", t.warn), ("error", t.error)):
            rows.append(Param(t.parameter(level), float, float(default),
                              f"/diagnostics level {level.upper()} when {t.description} is {side} this; 0 = off",
                              validator=_check_threshold))
    return rows


def format_value(value) -> str:
    """A KeyValue's text: bool -> true/false, int as is, float with 6 significant digits."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


class Status:
    """One DiagnosticStatus being filled: values in order, the worst level and why."""

    def __init__(self, name: str, limits: dict, previous: dict, current: dict):
        self.name = name
        self.values: list[tuple[str, str]] = []
        self.level = DiagnosticStatus.OK
        self.reasons: list[str] = []
        self._limits = limits        # threshold key -> (warn, error, below)
        self._previous = previous    # counter key -> total at the previous publication
        self._current = current      # counter key -> total now (becomes previous)

    def add(self, key: str, value, threshold: str | None = None) -> None:
        """Value ``key``; with ``threshold`` (a Threshold key) ``value`` is compared with it."""
        self.values.append((key, format_value(value)))
        if threshold is not None:
            self._judge(threshold, float(value), f"{key} {format_value(value)}")

    def counter(self, key: str, total: int, threshold: str | None = None) -> int:
        """Counter ``key`` = ``total`` (since start); with ``threshold`` the increase since the previous
        publication is compared with it. Returns that increase."""
        total = int(total)
        increase = total - self._previous.get(key, 0)
        self._current[key] = total
        self.values.append((key, str(total)))
        if threshold is not None:
            self._judge(threshold, float(increase), f"{key} +{increase} in the last period")
        return increase

    def counters(self, prefix: str, totals: dict, threshold: str | None = None) -> None:
        """``prefix.<kind>`` for each kind of ``totals`` and ``prefix`` = their sum (the one judged)."""
        for kind, total in sorted(totals.items()):
            self.add(f"{prefix}.{kind}", int(total))
        self.counter(prefix, sum(int(v) for v in totals.values()), threshold)

    def flag(self, level: int, reason: str) -> None:
        """Raise the level to at least ``level`` (a state that is itself a fault, e.g. brakes on)."""
        if level > DiagnosticStatus.OK:
            self.level = max(self.level, level)
            self.reasons.append(reason)

    def _judge(self, threshold: str, value: float, what: str) -> None:
        warn, error, below = self._limits[threshold]
        level = level_of(value, warn, error, below)
        if level != DiagnosticStatus.OK:
            limit = error if level == DiagnosticStatus.ERROR else warn
            self.flag(level, f"{what} ({'<=' if below else '>='} {LEVEL_NAMES[level]} {limit:g})")

    def message(self) -> DiagnosticStatus:
        return DiagnosticStatus(level=self.level, name=self.name, hardware_id=HARDWARE_ID,
                                message="; ".join(self.reasons) if self.reasons else "OK",
                                values=[KeyValue(key=k, value=v) for k, v in self.values])


class Diagnostics:
    """Publishes ``node``'s status on /diagnostics every ``diagnostics.period`` s (wall clock).

    ``fill(status)`` adds the values (see ``Status``) at each publication, on the node's
    executor thread; ``thresholds`` are the ``Threshold`` rows declared in the node's spec
    (``threshold_parameters``). ``publish_now()`` builds and sends one at once (and returns it).
    """

    def __init__(self, node, task: str, fill: Callable[[Status], None], thresholds=(), *, callback_group=None):
        self.node = node
        self.name = f"{node.get_fully_qualified_name()}: {task}"
        self.fill = fill
        self.thresholds = {t.key: t for t in thresholds}
        self._previous: dict = {}
        self.published = 0
        self._pub = node.create_publisher(DiagnosticArray, TOPIC, qos.DIAGNOSTICS)
        self._period = float(node.get_parameter(PERIOD_PARAMETER).value)
        self._timer = node.create_timer(self._period, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME),
                                        callback_group=callback_group)

    def _limits(self) -> dict:
        get = self.node.get_parameter
        return {key: (float(get(t.parameter("warn")).value), float(get(t.parameter("error")).value), t.below)
                for key, t in self.thresholds.items()}

    def status(self) -> DiagnosticStatus:
        """The node's status now (counters' increases since the previous publication)."""
        current: dict = {}
        status = Status(self.name, self._limits(), self._previous, current)
        try:
            self.fill(status)
        except Exception as err:  # noqa: BLE001 - a report that fails is itself an error, never a crash
            status.flag(DiagnosticStatus.ERROR, f"diagnostics failed: {type(err).__name__}: {err}")
        self._previous = current
        return status.message()

    def publish_now(self) -> DiagnosticStatus:
        msg = DiagnosticArray()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.status = [self.status()]
        self._pub.publish(msg)
        self.published += 1
        return msg.status[0]

    def _tick(self) -> None:
        period = float(self.node.get_parameter(PERIOD_PARAMETER).value)
        if period != self._period:
            self._period = period
            self._timer.timer_period_ns = int(period * 1e9)
            self._timer.reset()
        if self.node.context.ok():
            self.publish_now()

    @property
    def publisher(self):
        """The /diagnostics publisher (e.g. to ``wait_for_all_acked`` a last status before exiting)."""
        return self._pub

    def destroy(self) -> None:
        self.node.destroy_timer(self._timer)


class ThrottledLog:
    """``log`` one line per ``kind`` at most every ``period`` s (``clock``, default monotonic), counting
    every call; ``counts[kind]`` = calls so far. Each line ends with ``[N so far]``."""

    def __init__(self, log: Callable[[str], None], period: float, clock: Callable[[], float] = time.monotonic):
        if not period >= 0:
            raise ValueError(f"period: must be >= 0 s, got {period!r}")
        self.log, self.period, self.clock = log, float(period), clock
        self.last: dict = {}
        self.counts: dict = {}

    def __call__(self, kind: str, text: str) -> bool:
        """Count one ``kind``; log ``text`` if the last line of this kind is ``period`` s old. True if logged."""
        self.counts[kind] = self.counts.get(kind, 0) + 1
        now = self.clock()
        last = self.last.get(kind)
        if last is not None and now - last < self.period:
            return False
        self.last[kind] = now
        self.log(f"{text} [{self.counts[kind]} so far]")
        return True

    @property
    def total(self) -> int:
        return sum(self.counts.values())

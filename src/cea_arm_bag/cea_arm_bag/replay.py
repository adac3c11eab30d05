"""Node ``cea_arm_replay``: republish a bag with its original timing, and ``/clock`` from bag time.

Usage: ``replay <bag.mcap> [--ros-args -p rate:=2.0 -p start_offset:=1.5 -p topics:=[/joint_states]
-p loop:=true -r /joint_states:=/other]``. Messages go out as stored (serialized bytes), each at
``start + (log_time - t_first - start_offset) / rate`` of wall time, on publishers with the
recorded QoS (reliability, durability). With ``clock`` true (default) a ``/clock`` message with
the bag time is published before each new message time, replacing any recorded ``/clock``.
Remap topics with standard ``-r from:=to`` rules. The node exits when the bag is done (unless
``loop``). Its progress goes to ``/diagnostics`` (``cea_arm_ros.diagnostics``; values in
``_fill_diagnostics``), a last time when it finishes.
"""

from __future__ import annotations

import math
import sys
import threading
import time

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rosgraph_msgs.msg import Clock

from cea_arm_ros import node_main, qos
from cea_arm_ros.diagnostics import ERROR, Diagnostics, Threshold, threshold_parameters
from cea_arm_ros.messages import time_from_ns
from cea_arm_ros.parameters import Param, ParameterSpec, non_negative, positive
from . import BagError, BagReader
from .qos_parse import parse_offered_qos
from .types import message_class

SPIN_WAIT_S = 0.0005  # below this remaining time, busy-wait instead of sleeping
#: Longest wall time [s] the replay waits, after its last message, for its readers' acknowledgements.
ACK_WAIT_S = 2.0
#: Wall time [s] between two looks at the publishers' acknowledgements.
ACK_POLL_S = 0.005


def publisher_qos(offered_qos_yaml: str, depth: int = 1000) -> QoSProfile:
    """Offer what the recorded publishers offered (reliable / transient-local if they all did)."""
    try:
        profiles = parse_offered_qos(offered_qos_yaml)
    except ValueError:
        profiles = []
    reliable = all(p.get("reliability") != "best_effort" for p in profiles)
    latched = bool(profiles) and all(p.get("durability") == "transient_local" for p in profiles)
    return QoSProfile(depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


#: /diagnostics thresholds (parameters diagnostics.<key>.warn / .error).
THRESHOLDS = (
    Threshold("lag", 0.1, 1.0, "the largest delay of a message behind its schedule in the last period "
              "[s of wall time]"),
)

PARAMETERS = ParameterSpec(
    Param("rate", float, 1.0, "playback speed factor (> 0)", read_only=True, validator=positive),
    Param("start_offset", float, 0.0, "skip this much bag time at the start [s]", read_only=True,
          validator=non_negative),
    Param("topics", list[str], [""], "topics to replay; empty: all", read_only=True),
    Param("loop", bool, False, "start again at the end", read_only=True),
    Param("clock", bool, True, "publish /clock from the bag's time", read_only=True),
    Param("start_delay", float, 0.5, "wait before the first message, so subscribers can connect [s]",
          range=(0.0, 60.0), read_only=True),
    Param("wait_for", list[str], [""], "topics that must have a subscriber before playing starts (waits up to 60 s)",
          read_only=True),
    *threshold_parameters(THRESHOLDS),
)


class Replay(Node):
    """Replays ``bag_path``; ``self.done`` completes when the last message has gone out."""

    def __init__(self, bag_path: str, **kwargs):
        super().__init__("cea_arm_replay", **kwargs)
        values = PARAMETERS.declare(self)
        self.rate = values["rate"]
        self.offset_ns = int(values["start_offset"] * 1e9)
        self.loop = values["loop"]
        self.start_delay = values["start_delay"]
        self.bag = BagReader(bag_path)
        wanted = [t for t in values["topics"] if t]
        unknown = [t for t in wanted if t not in self.bag.topics]
        if unknown:
            raise BagError(f"topics not in {bag_path}: {', '.join(unknown)} (has: {', '.join(sorted(self.bag.topics))})")
        self.clock = values["clock"]
        selected = wanted or list(self.bag.topics)
        if self.clock:
            selected = [t for t in selected if t != "/clock"]
            # best effort, newest only: ROS's clock QoS, as the simulator publishes it
            self._clock_pub = self.create_publisher(Clock, "/clock", qos.CLOCK)
        self._outputs = {}
        for topic in selected:
            info = self.bag.topics[topic]
            self._outputs[topic] = self.create_publisher(
                message_class(info.type_name), topic, publisher_qos(info.metadata.get("offered_qos_profiles", "")))
        self.published = {t: 0 for t in self._outputs}
        self.position_ns = None       # log time of the newest message sent [ns] (None before the first)
        self.passes = 0               # complete passes through the bag
        self.finished = False
        self.error = None             # why playing stopped early (an ERROR on /diagnostics)
        self._max_lag_ns = 0          # largest delay behind the schedule since the last status [ns]
        self.health = Diagnostics(self, "replay", self._fill_diagnostics, THRESHOLDS)
        self._wait_for = values["wait_for"]
        self.done = Future()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self.get_logger().info(f"replaying {bag_path}: {', '.join(selected)} at rate {self.rate:g}"
                               f"{', looping' if self.loop else ''}")
        self._thread.start()

    @staticmethod
    def _wait_acknowledged(publishers, timeout: float) -> bool:
        """Wait until every publisher's samples are acknowledged by all its readers, ``timeout`` [s]
        at most for all of them together (non-blocking checks: rclpy holds the interpreter for the
        whole of a blocking ``wait_for_all_acked``); True if they all were."""
        pending = list(publishers)
        deadline = time.monotonic() + timeout
        while True:
            pending = [pub for pub in pending if not pub.wait_for_all_acked(Duration(nanoseconds=0))]
            if not pending or time.monotonic() >= deadline:
                return not pending
            time.sleep(ACK_POLL_S)

    def _run(self) -> None:
        try:
            time.sleep(self.start_delay)
            waits = [self._outputs[t] for t in self._wait_for if t in self._outputs]
            deadline = time.monotonic() + 60.0
            while any(p.get_subscription_count() == 0 for p in waits) and time.monotonic() < deadline:
                time.sleep(0.05)
            if waits:
                time.sleep(0.5)  # matched is not yet connected: let reliable delivery settle
            while not self._stop.is_set():
                self._play_once()
                if self._stop.is_set():
                    break
                self.passes += 1
                if not self.loop:
                    break
            self.finished = not self._stop.is_set()
            if self.finished:
                self.health.publish_now()   # the last status (finished true) before the node exits
            # Exiting right after the last publish would drop samples a reliable reader has
            # not received yet: wait (bounded, one deadline for all) until every subscriber
            # acknowledged them.
            self._wait_acknowledged([*self._outputs.values(), *([self._clock_pub] if self.clock else []),
                                     self.health.publisher], ACK_WAIT_S)
            self.get_logger().info("replay finished: " + ", ".join(f"{t} {n}" for t, n in self.published.items()))
        except Exception as err:  # noqa: BLE001 - reported, node then exits
            self.error = f"replay stopped: {err}"
            self.get_logger().error(self.error)
            if self.context.ok():
                self.health.publish_now()
        finally:
            self.done.set_result(True)

    def _play_once(self) -> None:
        t_first = self.bag.start_ns + self.offset_ns
        wall_start = None  # set at the first message, after the bag's first chunk is decoded
        last_clock = None
        for topic, log_time, _pub, data in self.bag.messages(list(self._outputs) or None):
            if self._stop.is_set():
                return
            if log_time < t_first or topic not in self._outputs:
                continue
            if wall_start is None:
                wall_start = time.monotonic_ns() - (log_time - t_first) / self.rate
            target = wall_start + (log_time - t_first) / self.rate
            while True:
                remaining = (target - time.monotonic_ns()) * 1e-9
                if remaining <= 0:
                    break
                time.sleep(remaining - SPIN_WAIT_S if remaining > 2 * SPIN_WAIT_S else 0)
            self._max_lag_ns = max(self._max_lag_ns, time.monotonic_ns() - target)
            if self.clock and log_time != last_clock:
                self._clock_pub.publish(Clock(clock=time_from_ns(log_time)))
                last_clock = log_time
            self._outputs[topic].publish(data)
            self.published[topic] += 1
            self.position_ns = log_time

    def _fill_diagnostics(self, status) -> None:
        """/diagnostics: messages per topic and total, bag position (time into the bag [s], fraction done
        of the part replayed), rate, passes, finished, largest lag behind the schedule [s]."""
        status.add("bag", str(self.bag.path))
        status.counters("messages", dict(self.published))
        t_first = self.bag.start_ns + self.offset_ns
        position = self.position_ns
        span = self.bag.end_ns - t_first
        status.add("bag_time", math.nan if position is None else (position - self.bag.start_ns) * 1e-9)
        status.add("bag_duration", self.bag.duration_ns * 1e-9)
        done = 0.0 if position is None else (1.0 if span <= 0 else min(1.0, (position - t_first) / span))
        status.add("fraction_done", done)
        status.add("rate", float(self.rate))
        status.add("passes", self.passes)
        status.add("finished", self.finished)
        lag, self._max_lag_ns = self._max_lag_ns, 0
        status.add("lag", lag * 1e-9, "lag")
        if self.error:
            status.flag(ERROR, self.error)

    def destroy_node(self) -> None:
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)
        self.bag.close()
        super().destroy_node()


def main(args=None) -> int:
    argv = node_main.command_line(args, "replay BAG.mcap [--ros-args -p rate:=2.0 -p topics:=[/joint_states] ...]",
                                  __doc__, PARAMETERS, positional=1)
    node_main.init(args)
    return node_main.run(lambda: Replay(argv[0]), "cea_arm_replay", errors=(BagError, ValueError),
                         until=lambda node: node.done)


if __name__ == "__main__":
    sys.exit(main())

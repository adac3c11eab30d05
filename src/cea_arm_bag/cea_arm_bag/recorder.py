"""Node ``cea_arm_recorder``: record topics, serialized as received, into one rosbag2-style MCAP bag.

Subscriptions are raw (CDR bytes, no deserialise/serialise) and polled: the executor never
wakes for a message (``passive``); a ``drain_period`` timer takes every queued message of
every topic, puts them in reception order and writes them. Each message gets ``log_time`` =
its reception time on the node's clock: the DDS reception timestamp (system clock), or under
``use_sim_time`` the simulated time of the newest ``/clock`` received before it (the recorder
reads ``/clock`` itself, so rclpy's own per-message ``/clock`` callback is switched off) and
``publish_time`` = the DDS source timestamp of the sender (its system clock, as rosbag2
records it). New topics are picked up by a periodic graph scan; completed chunks are written
out every ``flush_period`` s; the timers run on the steady (wall) clock, so they keep going
under use_sim_time while the simulator stalls. SIGINT/SIGTERM close the file with its summary
(``node_main``: the signal ends the spin between two callbacks, never inside a write).

Parameters: ``output`` (file, default ``bags/<UTC time>.mcap``; its folder must exist, except
./bags/, created when missing), ``topics`` (default: every
topic of the node's namespace plus ``/clock``), ``discovery_period`` [s], ``flush_period`` [s],
``drain_period`` [s], ``queue_depth``, ``compression`` (zstd|lz4|none), ``chunk_size`` [bytes],
and the ``/diagnostics`` thresholds (``cea_arm_ros.diagnostics``: messages, bytes and losses per
topic, free disk).
"""

from __future__ import annotations

import shutil
import sys
import time
from pathlib import Path

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock as ClockMsg

from cea_arm_ros import node_main, qos
from cea_arm_ros.diagnostics import Diagnostics, Threshold, threshold_parameters
from cea_arm_ros.messages import to_ns
from cea_arm_ros.parameters import Param, ParameterSpec, at_least, one_of
from cea_arm_ros.polled import passive_subscription, take_all
from .sequence_gaps import SequenceGaps
from . import BagError, BagWriter, offered_qos_yaml
from .types import message_class
from .writer import COMPRESSIONS

#: At shutdown, queued messages are written for at most this long [s] (wall) ...
DRAIN_BUDGET = 2.0
#: ... and until one received after the stop request is taken, or none is ready for this long [s].
DRAIN_IDLE = 0.05

CLOCK_TOPIC = "/clock"
EXCLUDED_BY_DEFAULT = ("/rosout", "/parameter_events")
#: /diagnostics thresholds (parameters diagnostics.<key>.warn / .error).
THRESHOLDS = (
    Threshold("lost", 1, 0, "the number of messages published but never received in the last period (all topics)"),
    Threshold("free_disk", 1.0, 0.1, "the free space on the bag's file system [GB]", below=True),
)


def custom_data(entries, name: str = "custom_data") -> dict:
    """``KEY=VALUE`` texts as a dict (empty entries ignored); ValueError naming one without a key or '='."""
    out = {}
    for entry in entries:
        if not entry:
            continue
        key, sep, value = entry.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"{name}: expected KEY=VALUE, got {entry!r}")
        out[key.strip()] = value
    return out


PARAMETERS = ParameterSpec(
    Param("output", str, "", "bag file to create (never overwritten) in an existing folder (only ./bags/ is "
          "created when missing); empty: bags/<UTC time>.mcap", read_only=True),
    Param("topics", list[str], [""], "topics to record (relative names resolve in the namespace); empty: the "
          "namespace's topics and /clock", read_only=True),
    Param("discovery_period", float, 0.5, "graph scan period for new topics [s]", range=(0.01, 1.0)),
    Param("flush_period", float, 0.5, "end and write the chunk in progress at least this often [s] (<= 1)",
          range=(0.01, 1.0)),
    Param("drain_period", float, 0.01, "take and write the queued messages this often [s] (in [0.001, 0.5]; each "
          "topic's queue must hold what comes meanwhile)", range=(0.001, 0.5)),
    Param("queue_depth", int, 10000, "subscription queue depth (messages per topic): what may arrive while the "
          "recorder gets no CPU (10 s at 1 kHz; memory only as it fills)", read_only=True, validator=at_least(1)),
    Param("compression", str, "zstd", "chunk compression: zstd | lz4 | none", read_only=True,
          validator=one_of(sorted(COMPRESSIONS))),
    Param("chunk_size", int, 1 << 20, "chunk size [bytes]", read_only=True, validator=at_least(1024)),
    Param("custom_data", list[str], [""], "KEY=VALUE texts for the bag's metadata custom_data (rosbag2's "
          "--custom-data), e.g. the stack's parameters; empty entries are ignored", read_only=True,
          validator=custom_data),
    *threshold_parameters(THRESHOLDS),
)


def default_output_path() -> str:
    """``bags/<YYYYmmdd_HHMMSS>.mcap`` (UTC, relative to the working directory)."""
    return time.strftime("bags/%Y%m%d_%H%M%S.mcap", time.gmtime())


#: The one folder the recorder creates when missing (the default output's, relative to the
#: working directory); any other missing folder is more likely a typo than a wish.
DEFAULT_FOLDER = Path("bags")


def request_qos(endpoints, depth: int) -> QoSProfile:
    """rosbag2's rule: reliable only if every publisher is, transient-local only if every one is."""
    reliable = bool(endpoints) and all(e.qos_profile.reliability == ReliabilityPolicy.RELIABLE for e in endpoints)
    latched = bool(endpoints) and all(e.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                      for e in endpoints)
    return QoSProfile(depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class Recorder(Node):
    """Records into ``self.writer``; ``self.counts[topic]`` = messages written per topic."""

    def __init__(self, **kwargs):
        super().__init__("cea_arm_recorder", **kwargs)
        values = PARAMETERS.declare(self, self._on_set_parameters)

        self.writer = BagWriter(self._output_path(values["output"]), compression=values["compression"],
                                chunk_size=values["chunk_size"], custom_data=custom_data(values["custom_data"]))
        wanted = [t for t in values["topics"] if t]
        self._wanted = {self.resolve_topic_name(t) for t in wanted} if wanted else None
        self._depth = values["queue_depth"]
        self._recorded: dict[str, object] = {}
        self._channels: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        self.bytes: dict[str, int] = {}  # serialized bytes written per topic
        self._warned: set[str] = set()
        self.gaps = SequenceGaps()  # messages published but never received, per topic
        self._single_writer: dict[str, bool] = {}  # topic -> exactly one publisher (graph scan)
        self._gap_logged: dict[str, float] = {}
        self._sim_time = bool(self.get_parameter("use_sim_time").value)
        self._clock_sub = None  # /clock, polled: recorded or (under use_sim_time) only read
        self._clock_ns = 0  # simulated time of the newest /clock taken [ns] (0 before the first)
        if self._sim_time:
            self._read_clock_ourselves()
        wall = Clock(clock_type=ClockType.STEADY_TIME)  # not the node clock: sim time may stall
        self._discovery_timer = self.create_timer(values["discovery_period"], self.discover, clock=wall)
        self._drain_timer = self.create_timer(values["drain_period"], self.drain_queues, clock=wall)
        self._flush_timer = self.create_timer(values["flush_period"], self.writer.flush, clock=wall)
        self.get_logger().info(f"recording to {self.writer.path} "
                               f"({'topics ' + ', '.join(sorted(self._wanted)) if self._wanted else 'all topics of ' + self.get_namespace() + ' and /clock'})")
        self.health = Diagnostics(self, "recording", self._fill_diagnostics, THRESHOLDS)
        self.discover()

    def _output_path(self, output: str) -> Path:
        """The bag to create: ``output``, or the default in bags/. Its folder must exist, except
        bags/ itself, which is created and logged; otherwise ValueError naming the folder."""
        path = Path(output or default_output_path())
        folder = path.parent
        if folder.is_dir():
            return path
        if folder.exists():
            raise ValueError(f"output {path}: {folder} is not a folder")
        if folder != DEFAULT_FOLDER:
            raise ValueError(f"output {path}: no folder {folder} (create it first; only ./{DEFAULT_FOLDER}/ "
                             "is created when missing)")
        folder.mkdir()
        self.get_logger().info(f"created the folder {folder.resolve()} for the bag")
        return path

    def _on_set_parameters(self, values: dict) -> str:
        """Run-time changes (each already checked by the spec): the three periods; use_sim_time refused."""
        if "use_sim_time" in values:
            # Read at start-up; setting it (even to its value) would also bring back rclpy's own
            # per-message /clock subscription (see _read_clock_ourselves).
            return ("use_sim_time: read at start-up (the log times of the bag being written follow it); "
                    "start a new recording to change it")
        for name, timer in (("discovery_period", self._discovery_timer), ("flush_period", self._flush_timer),
                            ("drain_period", self._drain_timer)):
            if name in values:
                timer.timer_period_ns = int(values[name] * 1e9)
        return ""

    def _selected(self, topic: str) -> bool:
        if self._wanted is not None:
            return topic in self._wanted
        if topic == CLOCK_TOPIC:
            return True
        if topic in EXCLUDED_BY_DEFAULT or "/_" in topic:
            return False
        ns = self.get_namespace().rstrip("/")
        return topic.startswith(ns + "/")

    def discover(self) -> None:
        """Subscribe to every selected topic that has a publisher and is not recorded yet."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recorded:
                self._single_writer[topic] = self.count_publishers(topic) == 1
                continue
            if not self._selected(topic):
                continue
            if len(types) != 1:
                self._warn_once(topic, f"{topic}: {len(types)} types advertised ({types}); not recorded")
                continue
            endpoints = self.get_publishers_info_by_topic(topic)
            if not endpoints:
                continue
            try:
                self._subscribe(topic, types[0], endpoints)
            except BagError as err:
                self._warn_once(topic, f"{topic}: not recorded: {err}")

    def _warn_once(self, topic: str, text: str) -> None:
        if topic not in self._warned:
            self._warned.add(topic)
            self.get_logger().warning(text)

    def _read_clock_ourselves(self) -> None:
        """Under use_sim_time: a polled /clock gives the simulated log times (``drain_queues``),
        and rclpy's time source stops taking every /clock message through the executor
        (its CPU cost at 1 kHz: doc/measurements.md); the node clock is then the system clock."""
        self._clock_sub = passive_subscription(
            self, ClockMsg, CLOCK_TOPIC, qos.with_depth(qos.CLOCK, self._depth), raw=True)
        time_source = getattr(self, "_time_source", None)  # rclpy's TimeSource of this node
        if time_source is not None and hasattr(time_source, "ros_time_is_active"):
            time_source.ros_time_is_active = False

    def _subscribe(self, topic: str, type_name: str, endpoints) -> None:
        msg_type = message_class(type_name)
        type_hash = next((str(e.topic_type_hash) for e in endpoints if str(e.topic_type_hash)), "")
        channel = self.writer.add_topic(topic, type_name, offered_qos_yaml=offered_qos_yaml(
            [e.qos_profile for e in endpoints]), type_hash=type_hash)
        self._channels[topic] = channel
        self.counts[topic] = 0
        self.bytes[topic] = 0
        self._single_writer[topic] = len(endpoints) == 1
        if topic == CLOCK_TOPIC and self._clock_sub is not None:
            self._recorded[topic] = self._clock_sub  # the one read for the log times (best effort)
        else:
            self._recorded[topic] = passive_subscription(self, msg_type, topic,
                                                         request_qos(endpoints, self._depth), raw=True)
        self.get_logger().info(f"recording {topic} [{type_name}]")

    def drain_queues(self) -> tuple[int, int]:
        """Take every queued message, write them in reception order; returns how many were
        written and the newest reception time taken [ns, system clock] (0 if none).

        ``log_time``: reception time (system clock), or under use_sim_time the simulated time of
        the newest /clock received before the message.
        """
        batch = []  # (received [ns], order, topic, data, info)
        queues = dict(self._recorded)
        if self._clock_sub is not None:
            queues.setdefault(CLOCK_TOPIC, self._clock_sub)
        for topic, sub in queues.items():
            for data, info in take_all(sub):
                batch.append((info.get("received_timestamp") or 0, len(batch), topic, data, info))
        batch.sort()
        write, channels, counts, sizes = self.writer.write, self._channels, self.counts, self.bytes
        written = 0
        for received, _, topic, data, info in batch:
            if topic == CLOCK_TOPIC and self._clock_sub is not None:
                stamp = deserialize_message(data, ClockMsg).clock
                self._clock_ns = to_ns(stamp)
            channel = channels.get(topic)
            if channel is None:  # /clock read for the log times only
                continue
            log_time = self._clock_ns if self._sim_time else received
            sequence = info.get("publication_sequence_number") or 0
            write(channel, data, log_time, info.get("source_timestamp") or log_time, sequence)
            counts[topic] += 1
            sizes[topic] += len(data)
            written += 1
            missed = self.gaps.observe(topic, sequence, self._single_writer.get(topic, False))
            if missed:
                self._report_gap(topic, missed)
        return written, (batch[-1][0] if batch else 0)

    def _report_gap(self, topic: str, missed: int) -> None:
        """Warn (at most every 2 s per topic) that messages of ``topic`` never reached the recorder."""
        now = time.monotonic()
        if now - self._gap_logged.get(topic, -1e9) >= 2.0:
            self._gap_logged[topic] = now
            self.get_logger().warning(
                f"{topic}: {missed} message(s) published but never received (publication sequence numbers "
                f"jumped); {self.gaps.missed[topic]} lost so far: the recorder or its machine fell behind")

    def _fill_diagnostics(self, status) -> None:
        """/diagnostics: the bag, messages / bytes / lost per topic (and totals), free disk [GB]."""
        status.add("output", str(self.writer.path))
        status.counters("messages", dict(self.counts))
        status.counters("bytes", dict(self.bytes))
        status.counters("lost", {topic: self.gaps.missed.get(topic, 0) for topic in self.counts}, "lost")
        free = shutil.disk_usage(Path(self.writer.path).resolve().parent).free / 1e9
        status.add("free_disk", free, "free_disk")

    def drain(self, budget: float = DRAIN_BUDGET) -> None:
        """At shutdown: write what was received before now but is still queued.

        Drains until a batch holds a message received after the call (caught up with the
        publishers, which may keep going) or nothing came for ``DRAIN_IDLE`` s, for at most
        ``budget`` s of wall time.
        """
        if not self.context.ok():
            return
        stop_ns, deadline = time.time_ns(), time.monotonic() + budget
        while time.monotonic() < deadline:
            written, newest_ns = self.drain_queues()
            if newest_ns >= stop_ns:
                break
            if written == 0:
                time.sleep(DRAIN_IDLE)
                written, newest_ns = self.drain_queues()
                if written == 0 or newest_ns >= stop_ns:
                    break

    def destroy_node(self) -> None:
        """Drain the subscription queues, then close the bag (summary, footer) before the node goes."""
        if not self.writer.closed:
            self.drain()
            self.writer.close()
            total = sum(self.counts.values())
            self.get_logger().info(f"closed {self.writer.path}: {total} messages "
                                   + ", ".join(f"{t} {n}" for t, n in sorted(self.counts.items())))
            if self.gaps.missed:
                self.get_logger().warning("messages published but never received: " + ", ".join(
                    f"{t} {n}" for t, n in sorted(self.gaps.missed.items())))
            if self.gaps.before_first:
                self.get_logger().info(
                    "not in the bag, published before the first message it received from their writer "
                    "(the recording began mid-stream, or the writer kept no history for a reader that matched "
                    "late): " + ", ".join(f"{t} {n}" for t, n in sorted(self.gaps.before_first.items())))
        super().destroy_node()


def main(args=None) -> int:
    node_main.command_line(args, "recorder [--ros-args -p output:=FILE.mcap -p topics:=[/a,/b] ...]", __doc__,
                           PARAMETERS)
    node_main.init(args)
    return node_main.run(Recorder, "cea_arm_recorder", errors=(BagError, ValueError))


if __name__ == "__main__":
    sys.exit(main())

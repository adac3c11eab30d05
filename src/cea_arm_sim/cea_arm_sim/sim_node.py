"""The simulator node ``cea_arm_sim``: the arm's dynamics standing in for its drives.

Publishes ``joint_states`` (sensor_msgs/JointState: position [rad], velocity [rad/s],
effort = torque applied over the last period [N m], stamp = simulated time) and
``/clock`` at ``publish_rate``; applies the newest ``effort_commands``. Two modes:

* ``lockstep``: after publishing the state at t it waits for the command stamped t, then
  advances one period and publishes the next state from inside that command's callback.
  No command within ``lockstep_timeout`` (wall) -> logged, that period braked (as realtime
  does after ``command_timeout``), advance; the next command in time releases the brakes.
  The state at time 0 goes out once, when its readers and a command writer have matched
  (see ``_lockstep_watchdog``), so a recording holds each stamp once. ``pause_at`` holds
  the run at a simulated time (the answer kept, no timeout) until it is set later.
* ``realtime``: a loop thread paced by the wall clock applies the newest command
  (zero-order hold); no command for ``command_timeout`` -> brakes until commands resume.

One commander at a time: ``effort_commands`` is taken from one writer (by its GID, which
``cea_arm_ros.polled.WriterSubscription`` gives with each message), the first whose command
is accepted, or the node the ``commander`` parameter names. Every other writer's commands are
refused before they are read, counted per writer on ``/diagnostics`` (its node's name once the
graph knows it) and warned about, throttled. When the commander goes away (no command until
the brakes engage: ``lockstep_timeout`` / ``command_timeout``, or its writer leaves the graph)
the brakes hold the arm as before, and the next writer whose command is accepted takes over
(logged).

The physics lives in ``cea_arm_model.simulation.ArmSimulation`` (no ROS there). Health goes to
``/diagnostics`` every second (``cea_arm_ros.diagnostics``; values in ``_fill_diagnostics``).
"""

from __future__ import annotations

import array
import collections
import re
import threading
import time

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import String as StringMsg
from std_srvs.srv import Trigger

from cea_arm_model import READY, ArmParams, load_params
from cea_arm_model.params import params_digest
from cea_arm_model.payload import with_payload

from cea_arm_ros import node_main, qos, realtime, run_parameters
from cea_arm_ros.diagnostics import WARN, Diagnostics, Threshold, ThrottledLog, threshold_parameters
from cea_arm_ros.graph import endpoint_node
from cea_arm_ros.messages import serialized_stamp_ns, time_from_ns
from cea_arm_ros.parameters import Param, ParameterSpec, non_negative, one_of
from cea_arm_ros.polled import WriterSubscription
from cea_arm_ros.realtime import realtime_parameters, settings_from
from cea_arm_model.simulation import MODES, ArmSimulation, CommandError, check_command

STARTUP_RESEND = 10.0                         # lockstep: re-send the first state after 10 s (wall) unanswered
REFUSAL_THROTTLE = 2.0                        # s between log lines of one kind of refusal
WRITERS_PERIOD = 0.1                          # s between looks at effort_commands' writers in the graph
#: /diagnostics thresholds (parameters diagnostics.<key>.warn / .error), counts per period.
THRESHOLDS = (
    Threshold("refused_commands", 1, 0, "the number of effort_commands refused in the last period"),
    Threshold("saturations", 1, 0, "the number of saturated commands in the last period"),
    Threshold("hard_stop_contacts", 1, 0, "the number of new hard-stop contacts in the last period"),
    Threshold("lockstep_timeouts", 1, 5, "the number of lockstep timeouts in the last period"),
    Threshold("missed_deadlines", 1, 50, "the number of realtime periods that missed their deadline in the last "
              "period"),
)


def ready_positions(params: ArmParams) -> list:
    """The model's named configuration READY [rad] (the report's q_di): the default start."""
    return [float(v) for v in params.configuration(READY)]


def _doubles(values: np.ndarray) -> array.array:
    return array.array("d", np.ascontiguousarray(values, dtype=float).tobytes())


def _check_payload_position(value, name: str) -> None:
    """Validator: 3 finite coordinates [m]."""
    if len(value) != 3 or not all(np.isfinite(value)):
        raise ValueError(f"{name}: expected 3 finite values (x, y, z) [m] in the tool frame, got {list(value)!r}")


def _check_node_name(value, name: str) -> None:
    """Validator: '' or a node name, relative or fully qualified (``cea_arm_controller``, ``/arm1/ctl``)."""
    if value and not re.fullmatch(r"/?([A-Za-z_][A-Za-z0-9_]*/)*[A-Za-z_][A-Za-z0-9_]*", value):
        raise ValueError(f"{name}: expected '' or a node name such as cea_arm_controller or /arm1/cea_arm_controller, "
                         f"got {value!r}")


def _pause_ns(pause_at: float):
    """The ``pause_at`` parameter [s] as a stamp [ns] (None: never pause)."""
    return None if pause_at < 0.0 else int(round(pause_at * 1e9))


def _pause_refusal(mode: str, pause_at: float) -> str:
    """Why ``pause_at`` cannot be taken in ``mode`` ('' when it can)."""
    if mode == "realtime" and pause_at >= 0.0:
        return f"pause_at: lockstep only (mode realtime is paced by the wall clock), got {pause_at}"
    return ""


def parameter_spec(params: ArmParams) -> ParameterSpec:
    """The simulator's parameters (defaults from the model ``params``)."""
    return ParameterSpec(
        Param("mode", str, "lockstep", "'lockstep' (wait for the command answering each state; deterministic) or "
              "'realtime' (paced by the wall clock, newest command held)", read_only=True, validator=one_of(MODES)),
        Param("physics_step", float, 1e-4, "integration step [s] of the RK4 integrator (torque held over each period)",
              range=(0.0, 1e9), open_low=True, read_only=True),
        Param("publish_rate", float, 1000.0, "joint_states and /clock rate [Hz]; 1/publish_rate must be a whole "
              "multiple of physics_step", range=(0.0, 1e9), open_low=True, read_only=True),
        Param("initial_positions", list[float], ready_positions(params),
              "initial (and ~/reset) joint positions [rad], joint1..joint6, inside the joint limits"),
        Param("initial_velocities", list[float], [0.0] * 6,
              "initial (and ~/reset) joint velocities [rad/s], joint1..joint6"),
        Param("torque_limits", list[float], params.torque_limit.tolist(),
              "joint torque limits [N m] at which commands saturate (default tau_max * r_red)"),
        Param("lockstep_timeout", float, 1.0, "lockstep: wall time [s] to wait (once a first command has come) for "
              "the command answering a state before advancing that period with the brakes engaged", range=(0.0, 1e9),
              open_low=True),
        Param("command_timeout", float, 0.1, "realtime: wall time [s] without a command after which the brakes "
              "engage", range=(0.0, 1e9), open_low=True),
        Param("commander", str, "", "the node whose effort_commands the arm takes (a relative name resolves in the "
              "simulator's namespace); '' takes the first writer whose command is accepted. Commands of any other "
              "writer are refused and counted per writer; a commander that goes away (the brakes engage for its "
              "silence, or it leaves the graph) may be replaced by the next writer whose command is accepted",
              read_only=True, validator=_check_node_name),
        Param("pause_at", float, -1.0, "lockstep: hold the run at the first state stamped at or after this "
              "simulated time [s]: the command answering it is kept and applied once pause_at is set later, or "
              "negative (never pause, the default); what `bag rerun` sends each recorded goal at. Realtime: must "
              "stay negative"),
        Param("start_subscribers", int, 0, "hold the first state (simulated time 0) until joint_states has at least "
              "this many subscriptions, e.g. controller + recorder, so nothing they must see is published before "
              "they listen; 0 starts at once", read_only=True, validator=non_negative),
        Param("payload_mass", float, 0.0, "mass [kg] of a point payload at the tool, >= 0 (0: none); part of the "
              "simulated arm only (the controller's model stays nominal), added to body 6 by "
              "cea_arm_model.payload.with_payload", read_only=True, validator=non_negative),
        Param("payload_position", list[float], [0.0, 0.0, 0.0], "position [m] of the payload in the tool frame E "
              "(x, y, z)", read_only=True, validator=_check_payload_position),
        *threshold_parameters(THRESHOLDS),
        # The realtime loop's real-time set-up (cea_arm_ros.realtime); lockstep has no loop.
        *realtime_parameters("the loop thread and the process's other threads (they share the GIL with it)",
                             deadlines=True, prefix="realtime: "),
    )


class SimNode(Node):
    """Node ``cea_arm_sim``: one simulated arm on relative topics."""

    def __init__(self):
        super().__init__("cea_arm_sim")
        self.params = load_params()
        self.joint_names = list(self.params.joint_names)
        values = parameter_spec(self.params).declare(self, self._on_set_parameters)
        self.params = with_payload(self.params, values["payload_mass"], values["payload_position"])
        self.mode = values["mode"]
        self.sim = ArmSimulation(self.params, values["physics_step"], values["publish_rate"],
                                 values["initial_positions"], values["initial_velocities"], values["torque_limits"])
        self.sim.warm_up()
        self.lockstep_timeout = values["lockstep_timeout"]
        self.command_timeout = values["command_timeout"]
        self.start_subscribers = values["start_subscribers"]
        refusal = _pause_refusal(self.mode, values["pause_at"])
        if refusal:
            raise ValueError(refusal)
        self.pause_at_ns = _pause_ns(values["pause_at"])
        self.paused = False                   # lockstep: holding at pause_at, the answer kept
        named = values["commander"]
        self.named_commander = (None if not named else named if named.startswith("/")
                                else (self.get_namespace().rstrip("/") + "/" + named))
        self.realtime_settings = settings_from(values, whole_process=True)
        self.context.on_shutdown(self._stop_loop)

        self.lock = threading.Lock()          # guards command / sim between the threads (loop, commands, executor)
        self.command = np.zeros(6)            # newest accepted command [N m]
        self.command_wall = time.monotonic()  # wall time it arrived
        self.commands_accepted = 0
        self.reset_pending = False
        self.lockstep_timeouts = 0
        self.brake_engagements = 0
        self.braked = False
        self.refused = ThrottledLog(self.get_logger().warning, REFUSAL_THROTTLE)
        self.throttled_warning = ThrottledLog(self.get_logger().warning, REFUSAL_THROTTLE)
        self.hard_stop_contacts = np.zeros(6, dtype=np.int64)  # contacts per joint
        self.commander = None                 # GID (bytes) of the writer whose commands are applied
        self.commander_in_graph = False       # its writer was seen in the graph (so leaving it means gone)
        self.commanders = 0                   # times a writer took command (a return included)
        self.writer_names: dict = {}          # GID -> fully qualified node name (None: not known yet)
        self.foreign = ThrottledLog(self.get_logger().warning, REFUSAL_THROTTLE)  # kind: a foreign GID

        self.state_msg = JointState()
        self.state_msg.name = self.joint_names
        self.clock_msg = ClockMsg()
        # joint_states keeps RECORDED_HISTORY samples for reliable repair (cea_arm_ros.qos).
        # /clock first: a recorder that sees joint_states (start_subscribers) has seen /clock too.
        # Best effort, depth 1: ROS's clock QoS, what rclpy's and rclcpp's time sources ask for;
        # a reliable writer costs more CPU per message (acknowledgements; doc/measurements.md).
        self.clock_pub = self.create_publisher(ClockMsg, "/clock", qos.CLOCK)
        self._publish_run_parameters(values)
        self.state_pub = self.create_publisher(JointState, "joint_states", qos.JOINT_STATES_WRITER)
        # Lockstep: EFFORT_COMMANDS_SIM (depth 10000), and raw, so that the answer it waits for is picked
        # by its stamp, read from the bytes, before any other message on the topic costs a
        # deserialisation: a flood (5 kHz of bad commands) can neither push it out nor delay it
        # behind its own processing. Realtime applies the newest command only: depth 10.
        # Each message comes with its writer's GID (WriterSubscription, on the thread sim_commands),
        # checked before anything else.
        self.command_sub = WriterSubscription(
            self, JointState, "effort_commands",
            qos.EFFORT_COMMANDS_SIM if self.mode == "lockstep" else qos.EFFORT_COMMANDS, self._on_command,
            name="sim_commands")
        self.command_topic = self.resolve_topic_name("effort_commands")
        self.create_service(Trigger, "~/reset", self._on_reset)

        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.started_wall = time.monotonic()
        self.published_wall = None            # lockstep: wall time of the last publication
        self._told_waiting = False            # logged that time 0 waits for start_subscribers
        self.resent_wall = 0.0                # lockstep: last re-send of the first state
        self.sent_to = 0                      # lockstep: joint_states readers matched when it last went out
        self.startup_resends = 0              # lockstep: times the first state was re-sent
        self.startup_duplicates = 0           # lockstep: answers to those re-sends (ignored)
        self.first_command = None             # lockstep: (wall [s], sim [ns]) of the first answer
        self.loop_thread = None
        self.running = True
        self.intervals = collections.deque(maxlen=600_000)  # realtime: wall time between period starts [s]
        self.missed_deadlines = 0
        if self.mode == "lockstep":
            self.watchdog = self.create_timer(
                min(0.02, self.lockstep_timeout / 4), self._lockstep_watchdog, clock=self.steady)
        else:
            self.loop_thread = threading.Thread(target=self._realtime_loop, name="sim_realtime", daemon=True)
            self.loop_thread.start()
        self.writers_timer = self.create_timer(WRITERS_PERIOD, self._watch_writers, clock=self.steady)
        self.health = Diagnostics(self, "simulation", self._fill_diagnostics, THRESHOLDS)
        self.get_logger().info(
            f"mode={self.mode}, physics_step={self.sim.physics_step} s x {self.sim.substeps} per period, "
            f"publish_rate={1e9 / self.sim.period_ns:g} Hz, integrator RK4 (cea_arm_model.rk4_step), "
            f"initial_positions={self.sim.q_init.tolist()}, payload {values['payload_mass']:g} kg at "
            f"{values['payload_position']} m (tool frame); effort_commands from "
            f"{self.named_commander or 'the first writer whose command is accepted'}, one writer at a time")

    def _publish_run_parameters(self, values: dict) -> None:
        """``~/run_parameters``, latched: what this run is simulated with (``cea_arm_ros.run_parameters``)."""
        self.run_parameters_pub = self.create_publisher(StringMsg, run_parameters.TOPIC, qos.RUN_PARAMETERS)
        record = {"model_sha256": params_digest(), "joint_names": self.joint_names, "mode": self.mode,
                  "physics_step": float(self.sim.physics_step), "publish_rate": 1e9 / self.sim.period_ns,
                  "payload_mass": float(values["payload_mass"]),
                  "payload_position": [float(v) for v in values["payload_position"]],
                  "initial_positions": self.sim.q_init.tolist(), "initial_velocities": self.sim.qdot_init.tolist(),
                  "torque_limits": self.sim.torque_limit.tolist()}
        self.run_parameters_pub.publish(StringMsg(data=run_parameters.encode(record)))

    # ---- parameters ----------------------------------------------------------------
    def _on_set_parameters(self, values: dict) -> str:
        """Run-time changes (each already checked by the spec): the initial state and torque
        limits must make a simulation; applied at once (the new initial state at the next reset);
        a ``pause_at`` past the paused state resumes the run."""
        try:
            probe = ArmSimulation(self.params, self.sim.physics_step, 1e9 / self.sim.period_ns,
                                  values.get("initial_positions", self.sim.q_init),
                                  values.get("initial_velocities", self.sim.qdot_init),
                                  values.get("torque_limits", self.sim.torque_limit))
        except ValueError as err:
            return str(err)
        refusal = _pause_refusal(self.mode, values["pause_at"]) if "pause_at" in values else ""
        if refusal:
            return refusal
        with self.lock:
            self.sim.set_torque_limit(probe.torque_limit)
            self.sim.set_initial_state(probe.q_init, probe.qdot_init)
            self.lockstep_timeout = values.get("lockstep_timeout", self.lockstep_timeout)
            self.command_timeout = values.get("command_timeout", self.command_timeout)
            if "pause_at" in values:
                self.pause_at_ns = _pause_ns(values["pause_at"])
                if self.paused and not self._pause_due():
                    self.paused = False
                    self.get_logger().info(f"lockstep: resumed at t = {self.sim.time_ns * 1e-9:.3f} s")
                    self._step_and_publish()
        return ""

    def _pause_due(self) -> bool:
        """Lockstep: the state waiting (answered) is at or past ``pause_at``."""
        return self.pause_at_ns is not None and self.sim.time_ns >= self.pause_at_ns

    # ---- commands ------------------------------------------------------------------
    def _on_command(self, data: bytes, writer: bytes) -> None:
        """One serialized effort_commands message from the writer with GID ``writer`` (thread
        sim_commands): refused unless that writer commands the arm or, with none commanding,
        may take over; then applied (``_apply``; lockstep: under the lock, as the watchdog steps too)."""
        if writer != self.commander and (self.commander is not None or not self._may_command(writer)):
            self._refuse_foreign(writer)
            return
        if self.mode == "lockstep":
            with self.lock:
                self._apply(data, writer)
        else:
            self._apply(data, writer)

    def _apply(self, data: bytes, writer: bytes) -> None:
        """A command of a writer that commands or may take over. Lockstep: its stamp first (from
        the bytes), then, for the one answering the waiting state, its content."""
        stamp = None
        if self.mode == "lockstep":
            if self.published_wall is None:
                self.refused("not started", "effort_commands refused: not started: no state published yet")
                return
            stamp = serialized_stamp_ns(data)
            if stamp is not None and not self._answers_the_state(stamp):
                return
        try:
            msg = deserialize_message(data, JointState)
        except Exception as err:              # rclpy raises several kinds on malformed CDR
            self.refused("unreadable", f"effort_commands refused: unreadable: {type(err).__name__}: {err}")
            return
        try:
            tau = check_command(msg.name, msg.effort, self.joint_names)
        except CommandError as err:
            self.refused(err.kind, f"effort_commands refused: {err}")
            return
        if self.mode == "realtime":
            with self.lock:
                if writer != self.commander:
                    if self.commander is not None:    # another writer took over meanwhile
                        self._refuse_foreign(writer)
                        return
                    self._take_command(writer)
                self.command = tau
                self.command_wall = time.monotonic()
                self.commands_accepted += 1
            return
        if stamp is None and not self._answers_the_state(int(msg.header.stamp.sec) * 1_000_000_000
                                                         + int(msg.header.stamp.nanosec)):
            return
        if writer != self.commander:
            self._take_command(writer)
        if self.commands_accepted == 0:
            self.first_command = (time.monotonic(), self.sim.time_ns)
        self.command = tau
        self.commands_accepted += 1
        if self.braked:
            self.braked = False
            self.get_logger().info("lockstep: effort_commands answer again: brakes released")
        if self._pause_due():
            self.paused = True
            self.get_logger().info(f"lockstep: paused at t = {self.sim.time_ns * 1e-9:.3f} s (pause_at); "
                                   "set pause_at later, or negative, to run on")
            return
        self._step_and_publish()

    # ---- the commander -----------------------------------------------------------
    def _writer_name(self, writer: bytes, refresh: bool = False):
        """The fully qualified node name of the writer with GID ``writer``, or None while the graph
        does not know it (looked up once, again with ``refresh``)."""
        if refresh or writer not in self.writer_names:
            self._read_writers()
            self.writer_names.setdefault(writer, None)
        return self.writer_names[writer]

    def _read_writers(self) -> set:
        """Reads effort_commands' writers from the graph into ``writer_names``; their GIDs."""
        present = set()
        for info in self.get_publishers_info_by_topic(self.command_topic):
            gid = bytes(info.endpoint_gid)
            present.add(gid)
            node = endpoint_node(info)
            if node is not None:
                self.writer_names[gid] = node
        return present

    def _label(self, writer) -> str:
        """The writer's node name, else its GID in hex."""
        if writer is None:
            return "none"
        return self.writer_names.get(writer) or f"writer {writer.hex()} (node not known yet)"

    def _may_command(self, writer: bytes) -> bool:
        """With no commander: may this writer take over? Any, unless ``commander`` names a node."""
        if self.named_commander is None:
            return True
        return self._writer_name(writer) == self.named_commander  # not known yet: refused (names refresh)

    def _refuse_foreign(self, writer: bytes) -> None:
        """Count (per writer) and warn, throttled, about a command of a writer that does not command."""
        if writer not in self.writer_names:
            self._writer_name(writer)
        if self.commander is not None:
            why = f"the arm is commanded by {self._label(self.commander)} (one writer at a time)"
        elif self.named_commander is not None:
            why = f"the commander parameter names {self.named_commander}"
        else:
            why = "another writer is taking over"
        self.foreign(writer, f"effort_commands refused: not the commander: {self._label(writer)}: {why}")

    def _take_command(self, writer: bytes) -> None:
        """``writer`` commands the arm from its command being applied now (logged)."""
        self.commander = writer
        self.commanders += 1
        self.commander_in_graph = writer in self._read_writers()
        how = "named by the commander parameter" if self.named_commander else "its command was the first accepted"
        if self.commanders == 1:
            self.get_logger().info(f"effort_commands: {self._label(writer)} commands the arm ({how}); other "
                                   "writers' commands are refused")
        else:
            self.get_logger().warning(f"effort_commands: {self._label(writer)} takes over the arm ({how}), after "
                                      "the brakes held it")

    def _release_command(self, why: str) -> None:
        """The commander went away (``why``): the next writer whose command is accepted may take over."""
        if self.commander is None:
            return
        self.get_logger().warning(f"effort_commands: {self._label(self.commander)} no longer commands the arm "
                                  f"({why}); the brakes hold it until a writer's command is accepted")
        self.commander = None

    def _watch_writers(self) -> None:
        """Every WRITERS_PERIOD: the commander leaving the graph releases the arm; names of writers
        the graph did not know yet."""
        present = self._read_writers()
        with self.lock:
            if self.commander is None:
                return
            if self.commander in present:
                self.commander_in_graph = True
            elif self.commander_in_graph:
                self._release_command("its writer left the graph")

    def _answers_the_state(self, stamp: int) -> bool:
        """Lockstep: whether a command stamped ``stamp`` [ns] answers the state waiting for one;
        if not it is refused (stale or future stamp, logged) or, an answer to a re-sent first
        state, ignored."""
        now = self.sim.time_ns
        if stamp == now:
            return True
        if stamp == 0 and now > 0 and self.startup_duplicates < self.startup_resends:
            self.startup_duplicates += 1      # an answer to a re-sent first state: expected, ignored
            return False
        kind = "stale stamp" if stamp < now else "future stamp"
        self.refused(kind, f"effort_commands refused: {kind}: stamp {stamp} ns but the state "
                           f"waiting for an answer is stamped {now} ns")
        return False

    def _on_reset(self, request, response):
        with self.lock:
            self.reset_pending = True
        response.success = True
        response.message = (f"the next period returns to the initial state "
                            f"{self.sim.q_init.tolist()} rad, velocities {self.sim.qdot_init.tolist()} rad/s")
        self.get_logger().info("~/reset: " + response.message)
        return response

    # ---- stepping ------------------------------------------------------------------
    def _advance(self, braked: bool = False) -> None:
        """One period with the held command (or the pending reset); logs contacts, saturation."""
        if self.reset_pending:
            self.reset_pending = False
            self.sim.reset_step()
            return
        before = self.sim.saturated_commands
        report = self.sim.advance(self.command, braked=braked)
        if self.sim.saturated_commands != before:
            over = [self.joint_names[j] for j in np.nonzero(np.abs(self.command) > self.sim.torque_limit)[0]]
            self.throttled_warning("saturation", f"effort command saturated at the torque limits on {over}")
        for j, side, when in report.contacts:
            self.hard_stop_contacts[j] += 1
            limit = self.params.q_min[j] if side == "lower" else self.params.q_max[j]
            t = (self.sim.time_ns - self.sim.period_ns) * 1e-9 + when
            self.throttled_warning(f"{self.joint_names[j]} {side} hard stop",
                                   f"{self.joint_names[j]} hit its {side} hard stop at q={limit:.6f} rad "
                                   f"(t={t:.4f} s)")

    def _listeners_ready(self) -> bool:
        """True once joint_states has ``start_subscribers`` subscriptions (logged once)."""
        if self.start_subscribers == 0:
            return True
        count = self.state_pub.get_subscription_count()
        if count >= self.start_subscribers:
            return True
        if not self._told_waiting:
            self._told_waiting = True
            self.get_logger().info(f"holding time 0 until joint_states has {self.start_subscribers} "
                                   f"subscriptions (now {count})")
        return False

    def _publish(self) -> None:
        t = self.sim.time_ns
        stamp = time_from_ns(t)
        msg = self.state_msg
        msg.header.stamp = stamp
        msg.position = _doubles(self.sim.q)
        msg.velocity = _doubles(self.sim.qdot)
        msg.effort = _doubles(self.sim.applied)
        self.state_pub.publish(msg)
        self.clock_msg.clock = stamp
        self.clock_pub.publish(self.clock_msg)

    def _step_and_publish(self, braked: bool = False) -> None:
        self._advance(braked=braked)
        self._publish()
        self.published_wall = time.monotonic()

    def _lockstep_watchdog(self) -> None:
        with self.lock:
            self._lockstep_check()

    def _lockstep_check(self) -> None:
        """The first state's start-up, then the lockstep timeout (wall clock).

        The state at time 0 goes out once ``start_subscribers`` (at least one) joint_states
        readers and one effort_commands writer have matched: reliable delivery then brings it
        to each of those readers even if their own side matches later, so it needs no
        repeating. It is sent again (same stamp) only for a reader that matched after it went
        out, or after ``STARTUP_RESEND`` s without an answer (the answer lost), each time
        logged: a recording made meanwhile holds that stamp twice.
        """
        now = time.monotonic()
        readers = self.state_pub.get_subscription_count()
        if self.published_wall is None:
            if not self._listeners_ready() or readers < 1 or not self._commander_matched():
                return
            self._publish()
            self.published_wall = self.resent_wall = now
            self.sent_to = readers
            self.get_logger().info(f"lockstep: state 0 sent to {readers} joint_states readers; waiting for the "
                                   "first effort_commands (stamped 0 ns)")
            return
        if self.commands_accepted == 0:
            late = readers > self.sent_to
            if late or now - self.resent_wall >= STARTUP_RESEND:
                self.get_logger().warning(
                    f"lockstep: re-sending state 0 ({'a joint_states reader matched after it went out' if late else f'no answer within {STARTUP_RESEND} s'})")
                self.resent_wall = now
                self.sent_to = max(self.sent_to, readers)
                self.startup_resends += 1
                self._publish()
            return
        if self.paused:
            return
        if now - self.published_wall > self.lockstep_timeout:
            self.lockstep_timeouts += 1
            if not self.braked:
                self.braked = True
                self.brake_engagements += 1
                self._release_command(f"no answer within lockstep_timeout {self.lockstep_timeout} s")
            self.throttled_warning(
                "lockstep timeout",
                f"lockstep: no effort_commands stamped {self.sim.time_ns} ns within {self.lockstep_timeout} s; "
                f"brakes engaged for the period (joints held), advancing")
            self._step_and_publish(braked=True)

    def _commander_matched(self) -> bool:
        """Lockstep start-up: an effort_commands writer matched (the one ``commander`` names, if set)."""
        if self.command_sub.get_publisher_count() < 1:
            return False
        if self.named_commander is None:
            return True
        self._read_writers()
        return self.named_commander in self.writer_names.values()

    def _realtime_loop(self) -> None:
        """Loop thread of the realtime mode: one period per wall-clock tick (absolute deadlines)."""
        period = self.sim.period_ns * 1e-9
        loop = realtime.apply_to_current_thread(self.realtime_settings)
        for line in loop.report:
            self.get_logger().info("realtime loop: " + line)
        try:
            while self.running and not self._listeners_ready():
                time.sleep(0.01)
            self._publish()
            # A missed deadline re-anchors the schedule: simulated time then lags the wall clock.
            schedule = realtime.PeriodicDeadlines(period, loop.clock.sleep_until)
            while self.running:
                now, interval = schedule.wait()
                self.intervals.append(interval)
                self.missed_deadlines = schedule.missed
                self._realtime_tick(now)
                loop.after_deadline_work(time.monotonic())
        except Exception:                      # publishing after the context shut down ends the loop
            if self.context.ok():
                raise
        finally:
            loop.close()

    def _realtime_tick(self, now: float) -> None:
        with self.lock:
            silent = now - self.command_wall > self.command_timeout
            if silent != self.braked:
                self.braked = silent
                if silent:
                    self.brake_engagements += 1
                    self.get_logger().error(
                        f"no effort_commands for {self.command_timeout} s: brakes engaged (joints held)")
                    self._release_command(f"no command for command_timeout {self.command_timeout} s")
                else:
                    self.get_logger().info("effort_commands resumed: brakes released")
            self._advance(braked=self.braked)
            self._publish()

    # ---- health --------------------------------------------------------------------
    def _fill_diagnostics(self, status) -> None:
        """/diagnostics values (counters since start; thresholds judge their increase per period)."""
        status.add("mode", self.mode)
        status.add("simulated_time", self.sim.time_ns * 1e-9)
        status.counter("commands_accepted", self.commands_accepted)
        status.add("commander", self._label(self.commander))
        status.counter("commanders", self.commanders)
        foreign = self._foreign_counts()
        status.counters("refused_commands", {**self.refused.counts, "not the commander": sum(foreign.values())},
                        "refused_commands")
        status.counters("foreign_commands", foreign)
        status.counter("saturations", self.sim.saturated_commands, "saturations")
        for name, count in zip(self.joint_names, self.sim.saturations.tolist()):
            status.add(f"saturations.{name}", count)
        status.counters("hard_stop_contacts", dict(zip(self.joint_names, self.hard_stop_contacts.tolist())),
                        "hard_stop_contacts")
        status.counter("lockstep_timeouts", self.lockstep_timeouts, "lockstep_timeouts")
        status.counter("missed_deadlines", self.missed_deadlines, "missed_deadlines")
        status.add("brakes_engaged", self.braked)
        status.counter("brake_engagements", self.brake_engagements)
        if self.braked:
            status.flag(WARN, "brakes engaged: no effort_commands in time")

    def _foreign_counts(self) -> dict:
        """Refused commands of writers that did not command, per writer (node name or GID)."""
        counts: dict = {}
        for writer, n in list(self.foreign.counts.items()):
            label = self._label(writer)
            counts[label] = counts.get(label, 0) + n
        return counts

    # ---- shutdown ------------------------------------------------------------------
    def diagnostics(self) -> str:
        """One line of counters (saturations, refusals, timeouts, realtime timing)."""
        text = (f"diagnostics: t={self.sim.time_ns * 1e-9:.4f} s simulated, commands accepted "
                f"{self.commands_accepted}, saturated commands {self.sim.saturated_commands} "
                f"(per joint {self.sim.saturations.tolist()}), refused {self.refused.counts}, "
                f"refused from writers not commanding {self._foreign_counts()}, commander "
                f"{self._label(self.commander)} ({self.commanders} so far), "
                f"hard-stop contacts per joint {self.hard_stop_contacts.tolist()}, "
                f"lockstep timeouts {self.lockstep_timeouts}, brake engagements {self.brake_engagements}")
        if self.first_command is not None:
            wall = time.monotonic() - self.first_command[0]
            simulated = (self.sim.time_ns - self.first_command[1]) * 1e-9
            text += f"; lockstep since the first command: {simulated:.4f} s simulated in {wall:.4f} s wall"
        if self.intervals:
            ms = np.asarray(self.intervals)[1:] * 1e3 if len(self.intervals) > 1 else np.asarray(self.intervals) * 1e3
            text += (f"; realtime periods {ms.size}: p50 {np.percentile(ms, 50):.4f} ms, "
                     f"p99 {np.percentile(ms, 99):.4f} ms, max {ms.max():.4f} ms, "
                     f"missed deadlines {self.missed_deadlines}")
        return text

    def _stop_loop(self) -> None:
        self.running = False

    def destroy_node(self):
        self.running = False
        if self.loop_thread is not None:
            try:
                self.loop_thread.join(timeout=2.0)
            except KeyboardInterrupt:          # a second Ctrl-C while stopping
                pass
        self.command_sub.close()
        self.get_logger().info(self.diagnostics())
        return super().destroy_node()


def main(args=None):
    node_main.command_line(args, "sim [--ros-args -p mode:=lockstep|realtime ...]", __doc__,
                           parameter_spec(load_params()))
    node_main.init(args)
    return node_main.run(SimNode, "cea_arm_sim", events=True)


if __name__ == "__main__":
    main()

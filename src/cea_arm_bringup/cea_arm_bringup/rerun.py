"""``ros2 run cea_arm_bringup rerun BAG [-p NAME:=VALUE ...]``: a recorded run's goals again,
in lockstep, on a new stack with some parameters changed; a new bag.

**What is replayed.** Every goal of the bag (``joint_goal``, ``cartesian_goal``, the recorded
bytes), each at a simulated time (``goal_schedule``): the stamp of the state the planner
planned it from (the plan's first point is that state's positions, bit for bit), or, for a
goal that got no plan, the time it was recorded. The new stack (simulator, controller,
planner, recorder; ``demo_stack``) runs in lockstep; the simulator holds the run at each
goal's time (its ``pause_at``) until the planner has answered the goal, so the plan is made
from that state and takes over one period later, however fast the machine is. A rerun is
therefore deterministic: a rerun of a held run (the demo's, in lockstep on one host, or a
rerun's) with the same parameters is identical to it. A run that was not held (realtime, a
split stack) took each plan over a few periods after the state it was planned from (the
planner's time, while the arm ran on), so its rerun starts those motions earlier by those
periods; ``bag compare --align motions`` lines them up.

**Parameters.** The simulator's come from the bag's run parameters (``cea_arm_sim/run_parameters``:
initial state, step, rate, torque limits, payload); the other nodes' from the parameter
sections the bag's recorder wrote into its custom data (``stack_parameters``; the demo and a
rerun record them), or the installed ``config/stack.yaml`` for a bag without them (said so).
Each ``-p NAME:=VALUE`` goes to every stack node that declares NAME (``law``, ``kp``, ``kd``:
controller and planner), checked against that node's declared rules before anything starts.

**The new bag** (``<bag-dir>/rerun_<source>_<time>.mcap``, with its folder of logs and the
parameter file) records what it is in its custom data (``bag info``): ``rerun_of`` (the
source's file name), ``rerun_of_sha256``, ``rerun_changes`` (the ``-p`` given) and
``stack_parameters``. At the end it prints how the rerun differs from the run (``bag compare``
within 0: identical, or the largest difference per quantity and joint and where it began). Exit
status 0 when every goal was sent at its time and each plan was made from the state it was sent
at; 1 when one was not (the rerun is then not a replay: said which) or, with
``--expect-identical`` (``bag resimulate --closed-loop``), when the rerun differs from the run;
2 for a bag it cannot rerun, a bad parameter or a failed run; 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

EXIT_DONE, EXIT_NOT_REPLAYED, EXIT_FAILED, EXIT_INTERRUPTED = 0, 1, 2, 130
#: The goal topics replayed, relative to the run's namespace, and the type the planner takes on each.
GOAL_TOPICS = {"joint_goal": "trajectory_msgs/msg/JointTrajectoryPoint",
               "cartesian_goal": "geometry_msgs/msg/PointStamped"}
#: The simulator's parameters a rerun takes from the run's record (cea_arm_ros.run_parameters).
RECORDED_SIM_PARAMETERS = ("physics_step", "publish_rate", "initial_positions", "initial_velocities",
                           "torque_limits", "payload_mass", "payload_position")
#: Parameters the rerun sets itself (the launch file's arguments, the simulator's pauses).
OWN_PARAMETERS = ("mode", "pause_at", "start_subscribers", "use_sim_time", "wait_for_subscribers")
#: The stack's containers for a rerun: the loop with the planner, and the recorder (no 3D view).
CONTAINERS = (("controller", "planner", "sim"), ("recorder",))
#: Simulated time [s] a rerun runs on past the source's end for results still missing.
RESULT_GRACE = 10.0


class RerunError(ValueError):
    """The bag cannot be re-run, or a parameter cannot be applied: the reason."""


@dataclass
class ScheduledGoal:
    """One recorded goal: its topic (relative), message bytes, recorded log time [ns], the
    simulated time [ns] a rerun sends it at, and how that time was found."""

    topic: str
    type_name: str
    data: bytes
    log_ns: int
    send_ns: int
    source: str


def goal_schedule(bag, joint_names, period_ns: int, namespace: str = "/") -> list[ScheduledGoal]:
    """The bag's goals in recorded order, each with the simulated time a rerun sends it at (see
    the module docstring). RerunError when the bag has no goals."""
    from cea_arm_bag.run_data import load_joint_stream, load_plans, stamps_ns, stream_topic
    from cea_arm_ros.diagnostics import status_values

    topics = [t for t in (stream_topic(bag, name, namespace) for name in GOAL_TOPICS) if t is not None]
    for topic in topics:
        wanted = GOAL_TOPICS[topic.rsplit("/", 1)[-1]]
        if bag.topics[topic].type_name != wanted:
            raise RerunError(f"{topic} is recorded as {bag.topics[topic].type_name}; the planner takes {wanted}")
    goals = [(topic, log_ns, data) for topic, log_ns, _pub, data in bag.messages(topics)] if topics else []
    if not goals:
        raise RerunError(f"no {' or '.join(GOAL_TOPICS)} recorded under namespace '{namespace}': nothing to re-run")
    accepted = set()
    status_topic = stream_topic(bag, "planner_status", namespace)
    if status_topic is not None:
        for _log, status in bag.deserialized(status_topic):
            values = status_values(status)
            if values.get("phase") == "accepted" and values.get("goal", "").isdigit():
                accepted.add(int(values["goal"]))
    plans = iter(load_plans(bag, joint_names, namespace))
    state_topic = stream_topic(bag, "joint_states", namespace)
    if state_topic is None:
        raise RerunError(f"no joint_states under namespace '{namespace}'")
    states = load_joint_stream(bag, state_topic, joint_names)
    stamps = stamps_ns(states.t)
    out, earliest = [], period_ns
    for number, (topic, log_ns, data) in enumerate(goals, start=1):
        send_ns, source = (log_ns // period_ns) * period_ns, "recorded at"
        plan = next(plans, None) if number in accepted else None
        if plan is not None:
            taken_ns = int(round(plan.t_receive * 1e9))
            same = np.nonzero((stamps <= taken_ns) & (states.position == plan.positions[0]).all(axis=1))[0]
            if len(same):
                send_ns, source = int(stamps[same[-1]]), "planned from the state at"
        send_ns = max(send_ns, earliest)  # the first state's answer starts the loop: goals come after it
        earliest = send_ns
        out.append(ScheduledGoal(topic[len(namespace.rstrip("/")) + 1:], bag.topics[topic].type_name, data, log_ns,
                                 send_ns, source))
    return out


def parse_changes(items) -> dict:
    """``NAME:=VALUE`` texts as ``{name: value}`` (VALUE read as YAML, as ``-p`` is); RerunError for
    a malformed one or a parameter the rerun sets itself."""
    import yaml

    changes = {}
    for item in items:
        name, sep, text = item.partition(":=")
        if not sep or not name:
            raise RerunError(f"-p {item}: expected NAME:=VALUE")
        if name in OWN_PARAMETERS:
            raise RerunError(f"-p {item}: {name} is the rerun's own (it runs in lockstep and pauses the "
                             "simulator at each goal)")
        try:
            changes[name] = yaml.safe_load(text)
        except yaml.YAMLError as err:
            raise RerunError(f"-p {item}: not a value ({err})") from None
    return changes


def node_specs() -> dict:
    """The declared parameters of the nodes a rerun can change, by node name."""
    from cea_arm_control.controller_node import parameter_spec as controller_spec
    from cea_arm_model import load_params
    from cea_arm_planner.planner_node import parameter_spec as planner_spec
    from cea_arm_sim.sim_node import parameter_spec as sim_spec

    from .demo_stack import CONTROLLER_NODE, SIM_NODE

    arm = load_params()
    return {SIM_NODE: sim_spec(arm), CONTROLLER_NODE: controller_spec(arm), "cea_arm_planner": planner_spec()}


def rerun_sections(base: dict, record: dict, changes: dict) -> dict:
    """The rerun's parameter sections: ``base`` (the run's), the simulator's recorded parameters
    (``record``), then ``changes``, each in the /** section when several nodes declare it, else in
    its node's. RerunError naming a parameter no node declares or a value a node refuses."""
    from cea_arm_ros.parameters import ParameterError

    from .demo_stack import SIM_NODE

    sections = {section: dict(values) for section, values in base.items()}
    sim = sections.setdefault(SIM_NODE, {})
    sim.update({name: record[name] for name in RECORDED_SIM_PARAMETERS})
    specs = node_specs()
    for name, value in changes.items():
        owners = [node for node, spec in specs.items() if name in spec.params]
        if not owners:
            raise RerunError(f"-p {name}: no node of the stack declares it (simulator, controller, planner; "
                             "`ros2 param list` on a running stack lists theirs)")
        for node in owners:
            try:
                value = specs[node].check(name, value)
            except ParameterError as err:
                raise RerunError(f"-p {name}: {node} refuses it: {err}") from None
        section = "/**" if len(owners) > 1 else owners[0]
        for node in owners:
            sections.get(node, {}).pop(name, None)
        sections.setdefault(section, {})[name] = value
    return sections


@dataclass
class _Source:
    """What a rerun takes from its bag (``period_ns``: the simulator's period [ns])."""

    sha256: str
    period_ns: int
    record: dict
    base: dict
    base_from: str
    goals: list
    end_ns: int


def read_source(path: Path, namespace: str) -> _Source:
    """The bag's run parameters, parameter sections, goal schedule and last state; RerunError
    (or BagError) naming what is missing or wrong."""
    from cea_arm_bag.reader import BagReader
    from cea_arm_bag.resimulate import read_this_arms_run_parameters
    from cea_arm_model import load_params

    from .demo_stack import STACK_PARAMETERS_KEY, installed_stack_parameters

    params = load_params()
    with BagReader(path) as bag:
        record = read_this_arms_run_parameters(bag, params, namespace)
        period_ns = int(round(1e9 / record["publish_rate"]))
        goals = goal_schedule(bag, params.joint_names, period_ns, namespace)
        stack = bag.custom_data.get(STACK_PARAMETERS_KEY)
        end_ns = bag.end_ns
    if stack is not None:
        try:
            base, base_from = json.loads(stack), "the bag's stack_parameters"
        except json.JSONDecodeError as err:
            raise RerunError(f"the bag's custom data {STACK_PARAMETERS_KEY} is not JSON ({err})") from None
    else:
        base, base_from = installed_stack_parameters(), "the installed config/stack.yaml (the bag records none)"
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return _Source(digest, period_ns, record, base, base_from, goals, (end_ns // period_ns) * period_ns)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ros2 run cea_arm_bringup rerun",
        usage="%(prog)s BAG [-p NAME:=VALUE ...] [options]",
        description="Re-run a recorded run's goals at their simulated times on a new lockstep stack (simulator, "
                    "controller, planner, recorder), with the run's parameters and the changes given; record a new "
                    "bag that says what it was re-run from.")
    parser.add_argument("bag", type=Path, help="the recorded run (MCAP)")
    parser.add_argument("-p", dest="changes", action="append", default=[], metavar="NAME:=VALUE",
                        help="a parameter of the simulator, controller or planner, changed for the rerun "
                             "(repeatable), e.g. -p law:=computed_torque -p payload_mass:=3")
    parser.add_argument("--bag-dir", type=Path, default=None,
                        help="folder for the new bag and its output folder (default: the source bag's folder)")
    parser.add_argument("--namespace", default="/", help="the run's namespace in the bag (default /)")
    parser.add_argument("--expect-identical", action="store_true",
                        help="exit 1 unless the rerun equals the run within 0 (`bag resimulate --closed-loop`)")
    parser.add_argument("--timeout", type=float, default=120.0,
                        help="wall time [s] allowed for start-up and for each goal (default 120)")
    return parser


def _goals_in_phase(client, phase: str) -> set:
    """Numbers (text) of the goals with a planner_status of ``phase`` (accepted, result)."""
    from cea_arm_ros.diagnostics import status_values

    return {status_values(s).get("goal") for s in client.statuses if status_values(s).get("phase") == phase}


def play(client, held, group, source: _Source, timeout: float, progress) -> None:
    """Send each goal while the run holds at its time (``held``: a ``held_run.HeldRun``, the
    simulator held at its first period); run to the source's end, and on while results of
    accepted goals are missing (up to RESULT_GRACE)."""
    from cea_arm_ros.diagnostics import status_values

    from .demo_stack import spin_until
    from .held_run import POLL

    publishers = {"joint_goal": client.joint_goal_pub, "cartesian_goal": client.cartesian_goal_pub}
    held.wait_matched()
    spin_until(client, group, lambda: all(p.get_subscription_count() > 0 for p in publishers.values()), timeout,
               "the planner to read the goal topics")
    for number, goal in enumerate(source.goals, start=1):
        if goal.send_ns != held.clock_ns():
            held.hold_at(goal.send_ns, f"goal {number}")
        publishers[goal.topic].publish(goal.data)
        spin_until(client, group, lambda n=str(number): any(status_values(s).get("goal") == n
                                                             for s in client.statuses),
                   timeout, f"the planner's answer to goal {number}", POLL)
        answer = next(s for s in reversed(client.statuses) if status_values(s).get("goal") == str(number))
        progress(f"goal {number} ({goal.topic}) sent at {goal.send_ns * 1e-9:.3f} s ({goal.source} that time in "
                 f"the run): {answer.message[:100]}")
    period = held.period_ns
    end = max(source.end_ns, held.clock_ns())
    if end != held.clock_ns():
        held.hold_at(end, "the run's end")
    accepted = _goals_in_phase(client, "accepted")
    while not accepted <= _goals_in_phase(client, "result") and end < source.end_ns + RESULT_GRACE * 1e9:
        end += 100 * period
        held.hold_at(end, "the results of the accepted goals")
    progress(f"ran to {end * 1e-9:.3f} s; results of {len(accepted & _goals_in_phase(client, 'result'))} of "
             f"{len(accepted)} accepted goals")


def check_replay(bag_path: Path, source: _Source, namespace: str) -> list[str]:
    """What in the new bag is not a replay: each accepted goal's plan must start from the state
    at the time the goal was sent (bit for bit). The problems, one line each (none: a replay)."""
    from cea_arm_bag.reader import BagReader
    from cea_arm_model import load_params

    params = load_params()
    with BagReader(bag_path) as bag:
        replayed = goal_schedule(bag, params.joint_names, source.period_ns, namespace)
    problems = []
    for number, (want, got) in enumerate(zip(source.goals, replayed), start=1):
        if got.source == "planned from the state at" and got.send_ns != want.send_ns:
            problems.append(f"goal {number} was planned from the state at {got.send_ns * 1e-9:.3f} s, "
                            f"not {want.send_ns * 1e-9:.3f} s")
    if len(replayed) != len(source.goals):
        problems.append(f"the new bag holds {len(replayed)} goals, the run {len(source.goals)}")
    return problems


def run(args) -> int:
    from cea_arm_bag.errors import BagError
    from cea_arm_model.progress import Progress
    from cea_arm_ros.node_main import signals_deferred
    from cea_arm_ros.processes import ProcessGroup, domain_id_from_environment, ros_environment

    from . import demo_stack
    from .demo_client import ScenarioClient
    from .held_run import HeldRun, first_pause
    from .launch_xml import LaunchFileError

    progress = Progress(label="rerun", stream=sys.stdout)
    try:
        source = read_source(args.bag, args.namespace)
        changes = parse_changes(args.changes)
        sections = rerun_sections(source.base, source.record, changes)
    except (RerunError, BagError, OSError) as err:
        print(f"rerun: cannot re-run {args.bag}: {err}", file=sys.stderr, flush=True)
        return EXIT_FAILED
    progress(f"{args.bag}: {len(source.goals)} goals to {source.end_ns * 1e-9:.3f} s; parameters from the run's "
             f"record (simulator) and {source.base_from}; changes: "
             + (" ".join(args.changes) if args.changes else "none"))
    bag, out_dir = demo_stack.run_paths(args.bag_dir or args.bag.parent, f"rerun_{args.bag.stem}")
    custom = {"rerun_of": args.bag.name, "rerun_of_sha256": source.sha256, "rerun_changes": " ".join(args.changes)}
    params_file = demo_stack.write_stack_parameters(
        out_dir / "stack.yaml", sections, f"the parameters of a rerun of {args.bag.name}", custom)
    namespace = "/" + args.namespace.strip("/") if args.namespace.strip("/") else "/"
    ros_args = ["-r", f"__ns:={namespace}"] if namespace != "/" else []
    arguments = demo_stack.launch_arguments(params_file, bag, namespace, "all", "lockstep", False)
    try:
        stack = demo_stack.stack_nodes(arguments)
    except (LaunchFileError, demo_stack.RunFailed) as err:
        print(f"rerun FAILED: {err}", file=sys.stderr, flush=True)
        return EXIT_FAILED
    # The simulator holds at its first period until the rerun follows the controller's answers (play).
    stack = [first_pause(node, source.period_ns) if node.name == demo_stack.SIM_NODE else node for node in stack]
    domain_id, lock = domain_id_from_environment()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # this node's, as every process's it starts
    group = ProcessGroup(env=ros_environment(domain_id), log_dir=out_dir / "logs")
    progress(f"ROS_DOMAIN_ID={domain_id}; new bag {bag}; parameters {params_file}")
    client = None
    with signals_deferred():
        try:
            demo_stack.init_ros(ros_args, domain_id)
            client = ScenarioClient()
            held = HeldRun(client, group, namespace, source.period_ns, args.timeout)
            demo_stack.bring_up(client, group, stack, ros_args, False, args.timeout, progress, containers=CONTAINERS)
            play(client, held, group, source, args.timeout, progress)
            demo_stack.stop_recorder(group, bag, progress)
        except demo_stack.RunFailed as err:
            print(f"rerun FAILED: {err}", file=sys.stderr, flush=True)
            return EXIT_FAILED
        finally:
            demo_stack.end_ros_phase(client, group, lock)
    problems = check_replay(bag, source, namespace)
    for line in problems:
        print(f"rerun: not a replay: {line}", file=sys.stderr, flush=True)
    same = _report_against_the_run(args.bag, bag, namespace)
    print(f"rerun {'done' if not problems else 'NOT A REPLAY'}: {bag} (overlay plots: ros2 run cea_arm_bag bag "
          f"compare {args.bag} {bag})", flush=True)
    if problems or (args.expect_identical and not same):
        return EXIT_NOT_REPLAYED
    return EXIT_DONE


def _report_against_the_run(run: Path, rerun_bag: Path, namespace: str) -> bool:
    """Print how the rerun differs from the run, per quantity and joint (``bag compare``, within 0);
    True when they are the same run."""
    from cea_arm_bag.compare import EXACT, compare_bags, report_lines
    from cea_arm_model import load_params

    params = load_params()
    comparison = compare_bags(run, rerun_bag, params.joint_names, params.torque_limit, EXACT, namespace)
    print("\n".join(report_lines(comparison, params.joint_names, "run", "rerun")), flush=True)
    return comparison.agrees


def main(argv=None) -> int:
    from cea_arm_ros import node_main

    argv = sys.argv if argv is None else argv
    # Not rcl's argument filter: it takes NAME:=VALUE for a (deprecated) remap rule whenever
    # VALUE is a name, e.g. the -p law:=computed_torque this program is for. It takes no ROS
    # arguments (--namespace names the run's namespace): argparse refuses --ros-args.
    args = build_parser().parse_args(argv[1:])
    node_main.install_signal_handlers()
    try:
        code = run(args)
    except KeyboardInterrupt:
        print("rerun interrupted: every process it started has been ended", file=sys.stderr, flush=True)
        code = EXIT_INTERRUPTED
    sys.exit(code)


if __name__ == "__main__":
    main()

"""``ros2 run cea_arm_bringup demo``: the report's scenario on the whole stack, recorded and checked.

Three parts, one module each: start the stack (``demo_stack``: the simulator, controller,
planner, recorder and 3D view as ``stack.launch.xml`` describes them, in two container
processes, ``cea_arm_bringup container``, unless ``--separate-processes``,
on one ROS_DOMAIN_ID, the caller's or a free one), play the scenario (``demo_scenario``: its
goals through the planner's topics, each motion followed on the simulator's ``/clock``) and
judge the run (``demo_analysis``: the summary and verdicts from the recorded bag, the same
``bag check`` gives, plots, ``summary.json``). ``run`` puts them in order; it exits 0 only if
every check holds (1: a check failed; 2: the run itself failed; 130: Ctrl-C or SIGTERM), and
every process it started is ended whatever the reason. Signals follow the policy of every
program (``cea_arm_ros.node_main``): deferred to the next safe point while ROS calls run.

``--law`` and ``--payload`` go into a copy of the stack's parameter file in the run's folder,
which the launch file is given. ``--part robot|workstation`` splits the stack over two hosts
(the launch file's ``part``, doc/two_hosts.md): the robot part starts the simulator and the
controller and ends when the workstation's demo node has come and gone; the workstation part
plays, records and judges the scenario. Its user guide: src/cea_arm_bringup/doc/demo.md.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path

from .demo_stack import PART_NODES, RunFailed, demo_sections, write_stack_parameters

EXIT_PASS, EXIT_CHECKS_FAILED, EXIT_RUN_FAILED, EXIT_INTERRUPTED = 0, 1, 2, 130


def build_parser() -> argparse.ArgumentParser:
    from cea_arm_model.control_law import LAWS
    from cea_arm_ros.processes import DISCOVERY_RANGES

    parser = argparse.ArgumentParser(
        prog="ros2 run cea_arm_bringup demo",
        usage="%(prog)s [options] [--ros-args ...] (--help lists them)",  # a usage error: 2 lines, not 10
        description="Run the report's scenario (quintic q_di->q_df in 0.5 s, minimum-time move to q_i, "
                    "straight line to (0.64, -0.10, 1.14) m at 1 m/s) on the simulator, controller, planner "
                    "and recorder, each its own process; record it to a bag, print the summary, write plots. "
                    "Exit status 0 only if every check holds.")
    parser.add_argument("--realtime", action="store_true",
                        help="pace the simulator by the wall clock (default: lockstep, deterministic)")
    parser.add_argument("--bag-dir", type=Path, default=Path("bags"),
                        help="folder for the run's MCAP bag and its output folder (default: ./bags)")
    parser.add_argument("--settle", type=float, default=0.5,
                        help="simulated time [s] to wait after each motion's planned end (default 0.5)")
    parser.add_argument("--timeout", type=float, default=120.0,
                        help="wall time [s] allowed for start-up and for each motion (default 120)")
    parser.add_argument("--no-plots", action="store_true", help="skip writing the plots and the animation")
    parser.add_argument("--law", choices=LAWS, default=LAWS[0],
                        help="the controller's control law (default %(default)s); the planner's tracking bound "
                             "follows it")
    parser.add_argument("--payload", type=_payload_mass, default=0.0, metavar="KG",
                        help="mass [kg] of a point payload at the tool, in the simulator only (the controller's "
                             "model stays nominal); default 0")
    parser.add_argument("--payload-position", type=float, nargs=3, default=[0.0, 0.0, 0.0], metavar=("X", "Y", "Z"),
                        help="payload position [m] in the tool frame (default 0 0 0)")
    parser.add_argument("--no-markers", action="store_true",
                        help="do not start arm_markers (no arm_markers / robot_description in the bag)")
    parser.add_argument("--separate-processes", action="store_true",
                        help="run every node as a process of its own (as the launch file does) instead of two "
                             "containers, controller + planner + simulator and recorder + arm_markers "
                             "(cea_arm_bringup container; the default with --part all: each state and its "
                             "answer stay in one process, and the stack takes half the memory)")
    parser.add_argument("--part", choices=tuple(PART_NODES), default="all",
                        help="which part of the stack to run here: all (default), robot (simulator and "
                             "controller; ends when the workstation's demo has come and gone) or workstation "
                             "(recorder, planner and the scenario); see doc/two_hosts.md")
    parser.add_argument("--discovery-range", choices=DISCOVERY_RANGES, default="LOCALHOST",
                        help="ROS_AUTOMATIC_DISCOVERY_RANGE of every process: LOCALHOST (default: this machine "
                             "only) or SUBNET (the other host of a split stack)")
    return parser


def _payload_mass(text: str) -> float:
    """argparse type: a finite mass >= 0 [kg]."""
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number of kg: {text!r}") from None
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f"must be a finite mass >= 0 kg, got {text}")
    return value


@dataclass
class _Setup:
    """What the parts of one run share: its files, its stack and where it runs."""

    bag: Path  # the run's MCAP bag (none is written by the robot part)
    out_dir: Path  # the run's folder: parameters, logs, plots, summary.json
    mode: str  # lockstep | realtime
    namespace: str
    markers: bool
    stack: list  # launch_xml nodes, in start order
    period_ns: int | None  # the simulator's period when the run is held (lockstep on one host), else None
    domain_id: int
    lock: object  # the domain's lock file, or None (the caller's ROS_DOMAIN_ID)
    group: object  # cea_arm_ros.processes.ProcessGroup


def run(args, ros_args) -> int:
    """The demo: start the stack, play the scenario, judge the run; the exit status."""
    from cea_arm_model.progress import Progress
    from cea_arm_ros.node_main import signals_deferred

    from . import demo_stack
    from .demo_client import ScenarioClient
    from .demo_scenario import play, report_scenario
    from .held_run import HeldRun

    progress = Progress(label="demo", stream=sys.stdout)
    setup = _set_up(args, ros_args, progress)
    if setup is None:
        return EXIT_RUN_FAILED
    if args.part == "robot":
        try:
            done = demo_stack.serve_robot(ros_args, setup.stack, setup.group, setup.domain_id, args.timeout, progress)
            return EXIT_PASS if done else EXIT_RUN_FAILED
        finally:
            if setup.lock is not None:
                setup.lock.close()

    # Start the stack and play the scenario: the demo's node first, then every process but
    # the simulator, the simulator once they have all found each other (demo_stack).
    client = None
    with signals_deferred():
        try:
            demo_stack.init_ros(ros_args, setup.domain_id)
            client = ScenarioClient()
            held = None if setup.period_ns is None else HeldRun(
                client, setup.group, setup.namespace, setup.period_ns, args.timeout)
            demo_stack.bring_up(client, setup.group, setup.stack, ros_args, setup.markers, args.timeout, progress,
                                containers=() if args.separate_processes or args.part != "all"
                                else demo_stack.CONTAINERS)
            sim_span, wall_span = play(client, setup.group, report_scenario(), args.settle, args.timeout, progress,
                                       held)
            demo_stack.stop_recorder(setup.group, setup.bag, progress)
        except RunFailed as err:
            print(f"demo FAILED: {err}", file=sys.stderr, flush=True)
            return EXIT_RUN_FAILED
        finally:
            demo_stack.end_ros_phase(client, setup.group, setup.lock)
    return _judge(args, setup, sim_span, wall_span, progress)


def _set_up(args, ros_args, progress) -> _Setup | None:
    """The run's folder and parameter file, its stack from the launch file, its domain and
    process group; None (the reason on stderr) if the launch file cannot give the stack."""
    from cea_arm_ros.processes import ProcessGroup, domain_id_from_environment, ros_environment

    from . import demo_stack
    from .launch_xml import LaunchFileError

    bag, out_dir = demo_stack.run_paths(args.bag_dir, "robot" if args.part == "robot" else "demo")  # robot: no bag
    mode = "realtime" if args.realtime else "lockstep"
    namespace = demo_stack.namespace_of(ros_args)
    # Named by its place in the package's share folder: the install's absolute path says nothing
    # the run's record needs (and would tie the output folder to this machine).
    sections = demo_sections(args.law, args.payload, args.payload_position)
    params_file = write_stack_parameters(
        out_dir / "stack.yaml", sections,
        "cea_arm_bringup's config/stack.yaml (package share) with the demo's --law and --payload")
    markers = not args.no_markers
    try:
        stack = demo_stack.stack_nodes(
            demo_stack.launch_arguments(params_file, bag, namespace, args.part, mode, markers), markers)
    except (LaunchFileError, RunFailed) as err:
        print(f"demo FAILED: {err}", file=sys.stderr, flush=True)
        return None
    period_ns = None
    if mode == "lockstep" and args.part == "all":  # held at each goal (held_run): a deterministic run
        from cea_arm_model import load_params
        from cea_arm_sim.sim_node import parameter_spec

        from .held_run import first_pause

        rate = float(sections.get(demo_stack.SIM_NODE, {}).get(
            "publish_rate", parameter_spec(load_params())["publish_rate"].default))
        period_ns = int(round(1e9 / rate))
        stack = [first_pause(node, period_ns) if node.name == demo_stack.SIM_NODE else node for node in stack]
    domain_id, lock = domain_id_from_environment()
    env = ros_environment(domain_id, discovery_range=args.discovery_range)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = args.discovery_range
    progress(f"part {args.part}, mode {mode}, ROS_DOMAIN_ID={domain_id}, "
             f"ROS_AUTOMATIC_DISCOVERY_RANGE={args.discovery_range}; "
             + (f"logs in {out_dir}" if args.part == "robot" else f"bag {bag}; output folder {out_dir}")
             + f"; {_law_and_payload(args)}; parameters {params_file}")
    return _Setup(bag, out_dir, mode, namespace, markers, stack, period_ns, domain_id, lock,
                  ProcessGroup(env=env, log_dir=out_dir / "logs"))


def _judge(args, setup: _Setup, sim_span: float, wall_span: float, progress) -> int:
    """Judge the run from its bag: print the summary and the verdict, write the figures and
    ``summary.json``; the exit status."""
    from cea_arm_model import load_params

    from . import demo_analysis

    params = load_params()
    try:
        run_data, summary = demo_analysis.judge(setup.bag, params, setup.namespace)
    except (RuntimeError, ValueError) as err:
        print(f"demo FAILED: cannot evaluate the run from {setup.bag}: {err}", file=sys.stderr, flush=True)
        return EXIT_RUN_FAILED
    wall_total = progress.elapsed
    print(f"\n{_law_and_payload(args)}", flush=True)
    print(demo_analysis.format_summary(summary, sim_span, wall_span), flush=True)
    print(f"whole demo: {wall_total:.2f} s wall (start-up, scenario, analysis)", flush=True)
    plots = [] if args.no_plots else demo_analysis.write_figures(run_data, setup.bag, setup.out_dir / "plots", params,
                                                                  setup.namespace, progress)
    facts = {"bag": str(setup.bag), "part": args.part, "mode": setup.mode, "domain_id": setup.domain_id,
             "law": args.law, "payload_mass": args.payload, "payload_position": list(args.payload_position)}
    record = demo_analysis.summary_record(summary, facts, sim_span, wall_span, wall_total, plots)
    (setup.out_dir / "summary.json").write_text(json.dumps(record, indent=2))
    if summary.passed:
        print(f"demo PASSED: every check holds; bag {setup.bag}, summary and plots in {setup.out_dir}", flush=True)
        return EXIT_PASS
    failed = ", ".join(c.name for c in summary.checks if not c.passed)
    print(f"demo FAILED: checks not met: {failed}; bag {setup.bag}, details in {setup.out_dir}", file=sys.stderr,
          flush=True)
    return EXIT_CHECKS_FAILED


def _law_and_payload(args) -> str:
    """One line: the law and the payload of the run."""
    payload = (f"payload {args.payload:g} kg at {list(args.payload_position)} m in the tool frame (simulator only; "
               "the controller's model is nominal)" if args.payload > 0 else "no payload")
    return f"law {args.law}; {payload}"


def main(argv=None) -> int:
    from cea_arm_ros import node_main

    argv = sys.argv if argv is None else argv
    own = node_main.without_ros_args(argv, "demo")[1:]
    ros_args = []
    if "--ros-args" in argv:
        ros_args = [a for a in argv[argv.index("--ros-args") + 1:] if a not in ("--ros-args", "--")]
    args = build_parser().parse_args(own)
    node_main.install_signal_handlers()  # a signal raises at once, but in the ROS phases (signals_deferred)
    try:
        code = run(args, ros_args)
    except KeyboardInterrupt:
        print("demo interrupted: every process it started has been ended", file=sys.stderr, flush=True)
        code = EXIT_INTERRUPTED
    sys.exit(code)


if __name__ == "__main__":
    main()

"""``ros2 run cea_arm_bringup demo``: the report's scenario on the whole stack, recorded and checked.

Starts the simulator, controller, planner, recorder and the 3D view (``arm_markers``, which
also publishes ``robot_description``: the demo runs no robot_state_publisher) as separate
processes, as the stack's launch file ``stack.launch.xml`` describes them (read by ``launch_xml``), through
the executables users run (ament index, ``lib/<pkg>/<exe>``), all with
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` on one ROS_DOMAIN_ID (the caller's, or a free
one), plays the scenario through the planner's topics (``demo_scenario``), waits for each
motion on the simulator's ``/clock``, records the run to ``bags/``, then prints the
summary of ``demo_analysis`` computed from the bag and the verdicts ``bag check`` gives
the same bag (``cea_arm_bag.run_check.bag_checks``), writes the run's plots and exits 0
only if every check holds (1: a check failed; 2: the run itself failed; 130: Ctrl-C).
``--law`` (the controller's and the planner's ``law``) and ``--payload`` (the simulator's
``payload_mass``, ``payload_position``: a point mass the controller does not know) go into a
copy of the stack's parameter file in the run's folder, which the launch file is given.
Every process it started is ended when it exits, whatever the reason.

``--part robot|workstation`` splits the stack over two hosts (the launch file's ``part``,
doc/two_hosts.md): the robot part starts the simulator and the controller, starts the
simulator once the workstation's recorder and planner have found the controller, and ends
(exit 0) when the workstation's demo node has come and gone; the workstation part starts the
recorder and the planner and plays, records and judges the scenario as above.
``--discovery-range SUBNET`` lets discovery reach the other host (default LOCALHOST).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import sys
import time
from datetime import datetime
from pathlib import Path

from cea_arm_ros.controller_names import trajectory_reader

EXIT_PASS, EXIT_CHECKS_FAILED, EXIT_RUN_FAILED, EXIT_INTERRUPTED = 0, 1, 2, 130

#: Node names the demo needs from the launch file; the simulator starts last (see ``run``).
SIM_NODE = "cea_arm_sim"
STACK_NODES = ("cea_arm_recorder", "cea_arm_controller", "cea_arm_planner", SIM_NODE)
#: The controller's node that subscribes to joint_trajectory (on a participant of its own:
#: cea_arm_control's README, "Trajectory intake").
TRAJECTORY_READER = trajectory_reader()
#: The 3D view (unless --no-markers): it reads joint_states, joint_trajectory and the goals.
MARKERS_NODE = "cea_arm_markers"
#: What the view adds to the bag.
MARKER_TOPICS = ("arm_markers", "robot_description")
#: The nodes each ``--part`` needs from the launch file (its ``part`` argument).
PART_NODES = {"all": STACK_NODES, "robot": ("cea_arm_controller", SIM_NODE),
              "workstation": ("cea_arm_recorder", "cea_arm_planner")}
#: Topics the verdicts need in the bag: the recorder must be subscribed before motion starts.
RECORDED_TOPICS = ("joint_states", "tracking_error", "joint_trajectory", "cartesian_goal",
                   "joint_goal", "planner_status")
#: Frames per second of the demo's animation: 10 keeps it near 10 s of CPU for the ~6 s run (about 0.1 s a frame).
ANIMATION_FPS = 10.0


class RunFailed(RuntimeError):
    """The run could not be completed (a process died, a goal was refused, time ran out)."""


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


def write_stack_parameters(path: Path, law: str, payload_mass: float, payload_position) -> Path:
    """The installed stack parameter file with ``law`` in its /** section and the payload in the
    simulator's, written to ``path`` (for the launch file's ``params_file``)."""
    import yaml
    from ament_index_python.packages import get_package_share_directory

    source = Path(get_package_share_directory("cea_arm_bringup")) / "config" / "stack.yaml"
    doc = yaml.safe_load(source.read_text())
    for section in ("/**", SIM_NODE):
        if not isinstance(doc.get(section, {}).get("ros__parameters"), dict):
            doc.setdefault(section, {})["ros__parameters"] = {}
    doc["/**"]["ros__parameters"]["law"] = law
    sim = doc[SIM_NODE]["ros__parameters"]
    sim["payload_mass"] = float(payload_mass)
    sim["payload_position"] = [float(v) for v in payload_position]
    # Named by its place in the package's share folder: the install's absolute path says
    # nothing the run's record needs (and would tie the output folder to this machine).
    path.write_text("# cea_arm_bringup's config/stack.yaml (package share) with the demo's --law and --payload\n"
                    + yaml.safe_dump(doc, sort_keys=False))
    return path


class Progress:
    """Timestamped progress lines on stdout (wall time since the demo started)."""

    def __init__(self):
        self.t0 = time.monotonic()

    def __call__(self, text: str) -> None:
        print(f"[demo {time.monotonic() - self.t0:7.2f} s] {text}", flush=True)


def _check_alive(group) -> None:
    """KeyboardInterrupt if a signal came (every wait loop calls this between two rclpy calls),
    RunFailed if a process of ``group`` has exited."""
    if _Interrupt.pending:
        raise KeyboardInterrupt
    for proc in group.processes:
        if not proc.running:
            tail = "\n    ".join(proc.log_text().strip().splitlines()[-15:])
            raise RunFailed(f"process '{proc.name}' exited with status {proc.popen.returncode}; "
                            f"last lines of its log ({proc.log_path}):\n    {tail}")


def _poll(client, period: float = 0.02, burst: int = 50) -> None:
    """Sleep ``period`` [s] of wall time, then run the callbacks that came meanwhile.

    Polling (``/clock`` itself is taken from its passive subscription by
    ``client.refresh_clock``) keeps the demo's own CPU share small, so the two cores go to the simulator and the
    controller.
    """
    import rclpy

    time.sleep(period)
    client.refresh_clock()
    for _ in range(burst):
        before = (len(client.statuses), len(client.trajectories))
        rclpy.spin_once(client, timeout_sec=0.0)
        if (len(client.statuses), len(client.trajectories)) == before:
            break


def _spin_until(client, group, predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise RunFailed(f"timed out after {timeout:.0f} s waiting for {what}")
        _poll(client)
        _check_alive(group)


def _wait_sim_time(client, group, t_end: float, timeout: float, stall: float, progress) -> None:
    """Spin until the simulator's clock reaches ``t_end`` [s]; fail if it stalls for ``stall`` s of wall time."""
    deadline = time.monotonic() + timeout
    last_t, last_change, last_print = client.sim_time, time.monotonic(), time.monotonic()
    while client.sim_time is None or client.sim_time < t_end:
        _poll(client)
        now = time.monotonic()
        if client.sim_time != last_t:
            last_t, last_change = client.sim_time, now
        elif now - last_change > stall:
            raise RunFailed(f"the simulator's clock stopped at t = {last_t} s for {stall:.0f} s of wall time")
        if now > deadline:
            raise RunFailed(f"timed out after {timeout:.0f} s waiting for simulated time {t_end:.3f} s "
                            f"(now {client.sim_time} s)")
        if now - last_print > 2.0:
            last_print = now
            progress(f"  simulated t = {client.sim_time:.3f} s / {t_end:.3f} s")
        _check_alive(group)


def _execute(client, group, motion, args, progress) -> None:
    """Send one motion's goal, wait for the planner's status and for the motion to end."""
    from diagnostic_msgs.msg import DiagnosticStatus

    from cea_arm_ros.messages import to_seconds

    from .demo_client import status_duration
    from .demo_scenario import JointMove

    n_status, n_traj = len(client.statuses), len(client.trajectories)
    if isinstance(motion, JointMove):
        client.send_joint_goal(motion.goal, motion.duration)
    else:
        client.send_cartesian_goal(motion.target)
    _spin_until(client, group, lambda: len(client.statuses) > n_status, args.timeout,
                f"planner_status after the goal '{motion.name}'")
    status = client.statuses[n_status]
    t_begin = client.sim_time
    if status.level != DiagnosticStatus.OK:
        raise RunFailed(f"the planner refused '{motion.name}': {status.message}")
    duration = status_duration(status)
    if duration is None:  # the status carries no duration: take it from the plan itself
        _spin_until(client, group, lambda: len(client.trajectories) > n_traj, 10.0,
                    f"joint_trajectory for '{motion.name}'")
        duration = to_seconds(client.trajectories[-1].points[-1].time_from_start)
    progress(f"planned: {status.message} (duration {duration:.4f} s, starting at t = {t_begin:.3f} s)")
    _wait_sim_time(client, group, t_begin + duration + args.settle, args.timeout, 15.0, progress)


def _write_plots(run_data, folder: Path) -> list:
    """The run's figures, by the bag tool's plot function (``bagfile.run_plot``); returns the files."""
    from cea_arm_model import load_params

    from cea_arm_bag.run_plot import plot_run

    return plot_run(run_data.streams, load_params(), folder)


def _write_animation(bag: Path, folder: Path, namespace: str) -> list:
    """The run's animation (``bag animate``) as ``folder/animation.gif``, at ANIMATION_FPS; returns the files."""
    from cea_arm_model import load_params

    from cea_arm_bag.animate import animate_bag

    return animate_bag(bag, load_params(), folder / "animation.gif", namespace=namespace, fps=ANIMATION_FPS)


def run(args, ros_args) -> int:
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from cea_arm_model import load_params

    from .demo_analysis import evaluate, format_summary, read_run
    from .demo_client import ScenarioClient
    from .demo_scenario import report_scenario
    from .launch_xml import LaunchFileError
    from cea_arm_ros.processes import ProcessGroup, domain_id_from_environment, ros_environment

    progress = Progress()
    wall0 = time.monotonic()
    stamp = datetime.now().strftime("%Y%m%d_%H%M%S")
    args.bag_dir.mkdir(parents=True, exist_ok=True)
    prefix = "robot" if args.part == "robot" else "demo"  # the robot part records nothing
    bag = args.bag_dir / f"{prefix}_{stamp}.mcap"
    k = 1
    while bag.exists() or bag.with_suffix("").exists():
        bag = args.bag_dir / f"{prefix}_{stamp}_{k}.mcap"
        k += 1
    out_dir = bag.with_suffix("")
    out_dir.mkdir(parents=True)

    mode = "realtime" if args.realtime else "lockstep"
    scenario = report_scenario()
    params_file = write_stack_parameters(out_dir / "stack.yaml", args.law, args.payload, args.payload_position)
    markers = not args.no_markers
    try:
        stack = _stack_nodes({
            "params_file": str(params_file.resolve()),
            "namespace": _namespace(ros_args), "part": args.part, "mode": mode, "record": "true",
            "bag": str(bag.resolve()),
            # The 3D view, and arm_markers publishing robot_description: the demo needs no TF,
            # and starts the same processes on every install.
            "markers": str(markers).lower(), "robot_state_publisher": "false",
            # The recorder's log times are simulated time; the controller and the planner
            # never read their node clock, so the launch file does not give it to them.
            "use_sim_time": "true",
            # Time 0 waits until the controller, planner, recorder (and arm_markers) listen to
            # joint_states (the recorder reads /clock from its start), so the bag holds the run
            # from time 0.
            "start_subscribers": str(3 + markers),
            # A plan waits until the readers of joint_trajectory match: the controller, the
            # recorder, the demo's own node (it reads each plan's duration) and arm_markers.
            "wait_for_subscribers": str(3 + markers),
        }, markers)
    except (LaunchFileError, RunFailed) as err:
        print(f"demo FAILED: {err}", file=sys.stderr, flush=True)
        return EXIT_RUN_FAILED
    domain_id, lock = domain_id_from_environment()
    env = ros_environment(domain_id, discovery_range=args.discovery_range)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = args.discovery_range
    progress(f"part {args.part}, mode {mode}, ROS_DOMAIN_ID={domain_id}, "
             f"ROS_AUTOMATIC_DISCOVERY_RANGE={args.discovery_range}; "
             + (f"logs in {out_dir}" if args.part == "robot" else f"bag {bag}; output folder {out_dir}")
             + f"; {_law_and_payload(args)}; parameters {params_file}")
    group = ProcessGroup(env=env, log_dir=out_dir / "logs")
    if args.part == "robot":
        try:
            return _serve_robot(args, ros_args, stack, group, domain_id, progress)
        finally:
            if lock is not None:
                lock.close()
    client = None
    sim_span = wall_span = float("nan")
    with _interrupts_at_safe_points():
        try:
            # The demo's node first, then every process but the simulator; the simulator only once
            # they have all found each other (the recorder subscribed to the controller's and the
            # planner's topics): discovery of a node on rclpy's EventsExecutor can take seconds,
            # and what the 1 kHz streams carry while it goes on is at risk. Not rclpy's signal
            # handlers: they shut the context down from another thread, which can hit a message
            # take (RuntimeError instead of the interrupt); ours (main) raise.
            rclpy.init(args=["demo", "--ros-args", *ros_args] if ros_args else None, domain_id=domain_id,
                       signal_handler_options=SignalHandlerOptions.NO)
            client = ScenarioClient()
            for node in stack:
                if node.name == SIM_NODE:
                    _spin_until(client, group, lambda: _loop_may_start(client),
                                args.timeout, "the recorder, the controller and the planner to find each other")
                    progress("recorder, controller and planner up and connected; starting the simulator")
                proc = group.start(node.package, node.executable, [*node.ros_arguments(), *ros_args])
                progress(f"started {node.package} {node.executable} (pid {proc.popen.pid}, log {proc.log_path})")
            _spin_until(client, group, lambda: client.sim_time is not None and client.sim_time > 0.0, args.timeout,
                        "the simulator's /clock to advance (simulator and controller in the loop)")
            progress(f"simulator running, t = {client.sim_time:.3f} s")
            names = {node.name or node.executable for node in stack}
            recorded = RECORDED_TOPICS + (MARKER_TOPICS if markers else ())
            _spin_until(client, group,
                        lambda: "cea_arm_planner" in client.subscribers_of("cartesian_goal")
                        and "cea_arm_planner" in client.subscribers_of("joint_states")
                        and _recorder_follows(client, recorded)
                        and (not markers or all(MARKERS_NODE in client.subscribers_of(t)
                                                for t in ("joint_goal", "cartesian_goal", "joint_trajectory"))),
                        args.timeout, "the planner, the controller, the recorder (and arm_markers) to subscribe "
                                      "to their topics")
            # The graph shows the endpoints; give the nodes' own matching a moment too (the
            # planner also waits for its readers: wait_for_subscribers).
            t_ready = time.monotonic()
            _spin_until(client, group, lambda: time.monotonic() - t_ready > 0.5, args.timeout, "the nodes to match")
            progress(f"stack up: {', '.join(sorted(names))}; recorder subscribed to {', '.join(recorded)}")
            wall_start, sim_start = time.monotonic(), client.sim_time
            for k, motion in enumerate(scenario.motions, 1):
                progress(f"motion {k}/{len(scenario.motions)}: {motion.name}")
                _execute(client, group, motion, args, progress)
                progress(f"motion {k} done at t = {client.sim_time:.3f} s")
            wall_span, sim_span = time.monotonic() - wall_start, client.sim_time - sim_start
            recorder = next(p for p in group.processes if p.name == "recorder")
            code = group.stop(recorder, timeout=10.0)
            progress(f"recorder stopped (exit {code}); bag {bag}")
        except RunFailed as err:
            print(f"demo FAILED: {err}", file=sys.stderr, flush=True)
            return EXIT_RUN_FAILED
        finally:
            _end_ros_phase(client, group, lock)

    params = load_params()
    try:
        run_data = read_run(bag, params.joint_names, _namespace(ros_args))
        summary = evaluate(run_data, params)
        summary.checks.extend(_bag_check(run_data, params))
    except (RuntimeError, ValueError) as err:
        print(f"demo FAILED: cannot evaluate the run from {bag}: {err}", file=sys.stderr, flush=True)
        return EXIT_RUN_FAILED
    wall_total = time.monotonic() - wall0
    print(f"\n{_law_and_payload(args)}", flush=True)
    print(format_summary(summary, sim_span, wall_span), flush=True)
    print(f"whole demo: {wall_total:.2f} s wall (start-up, scenario, analysis)", flush=True)
    plots = []
    if not args.no_plots:
        try:
            plots = [str(p) for p in _write_plots(run_data, out_dir / "plots")]
            progress(f"plots written to {out_dir / 'plots'} ({len(plots)} files)")
        except Exception as err:  # a plotting failure must not hide the verdicts
            print(f"demo: could not write the plots: {type(err).__name__}: {err}", file=sys.stderr, flush=True)
        try:
            plots += [str(p) for p in _write_animation(bag, out_dir / "plots", _namespace(ros_args))]
            progress(f"animation written to {out_dir / 'plots' / 'animation.gif'}")
        except Exception as err:  # an animation failure must not hide the verdicts either
            print(f"demo: could not write the animation: {type(err).__name__}: {err}", file=sys.stderr, flush=True)
    record = {
        "bag": str(bag), "part": args.part, "mode": mode, "domain_id": domain_id, "passed": summary.passed,
        "law": args.law, "payload_mass": args.payload, "payload_position": list(args.payload_position),
        "max_tracking_error": summary.max_tracking_error.tolist(), "peak_torque": summary.peak_torque.tolist(),
        "torque_limit": summary.torque_limit.tolist(), "path_error": summary.path_error,
        "path_error_bound": summary.path_error_bound,
        "motion_tracking_errors": [e.tolist() for e in summary.motion_errors], "sim_duration_bag": summary.sim_duration,
        "scenario_sim_duration": sim_span, "scenario_wall_duration": wall_span,
        "sim_wall_ratio": sim_span / wall_span, "wall_total": wall_total, "plots": plots,
        "checks": [vars(c) for c in summary.checks],
    }
    (out_dir / "summary.json").write_text(json.dumps(record, indent=2))
    if summary.passed:
        print(f"demo PASSED: every check holds; bag {bag}, summary and plots in {out_dir}", flush=True)
        return EXIT_PASS
    failed = ", ".join(c.name for c in summary.checks if not c.passed)
    print(f"demo FAILED: checks not met: {failed}; bag {bag}, details in {out_dir}", file=sys.stderr, flush=True)
    return EXIT_CHECKS_FAILED


def _serve_robot(args, ros_args, stack, group, domain_id: int, progress) -> int:
    """The robot part: start the controller, then the simulator once the workstation's recorder
    and planner have found it; run until the workstation's demo node has come and gone."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from .demo_client import GraphObserver, ScenarioClient

    with _interrupts_at_safe_points():
        watcher = None
        try:
            rclpy.init(args=["demo", "--ros-args", *ros_args] if ros_args else None, domain_id=domain_id,
                       signal_handler_options=SignalHandlerOptions.NO)
            watcher = GraphObserver("cea_arm_demo_robot")
            for node in stack:
                if node.name == SIM_NODE:
                    _wait_graph(group, lambda: _loop_may_start(watcher), args.timeout,
                                "the workstation's recorder and planner to find the controller")
                    progress("recorder, planner and controller connected across the hosts; starting the simulator")
                proc = group.start(node.package, node.executable, [*node.ros_arguments(), *ros_args])
                progress(f"started {node.package} {node.executable} (pid {proc.popen.pid}, log {proc.log_path})")
            progress(f"robot part running; it ends when the workstation's demo node ({ScenarioClient.NAME}) "
                     "has come and gone, or on Ctrl-C")
            seen = False
            while True:
                time.sleep(0.1)
                _check_alive(group)
                present = ScenarioClient.NAME in watcher.node_names()
                if present and not seen:
                    progress("the workstation's demo node is up")
                    seen = True
                elif seen and not present:
                    progress("the workstation's demo node has left (its run is over): ending the robot part")
                    break
        except RunFailed as err:
            print(f"demo FAILED: {err}", file=sys.stderr, flush=True)
            return EXIT_RUN_FAILED
        finally:
            _end_ros_phase(watcher, group)
    progress("robot part done: every process it started has been ended")
    return EXIT_PASS


def _end_ros_phase(node, group, lock=None) -> None:
    """The end of a ROS phase, failed or not: destroy the demo's ``node`` (if it was made),
    shut rclpy down, end every process of ``group``, release the domain ``lock`` (if any)."""
    import rclpy

    if node is not None:
        node.destroy_node()
    rclpy.try_shutdown()
    group.close()
    if lock is not None:
        lock.close()


def _wait_graph(group, predicate, timeout: float, what: str) -> None:
    """Poll ``predicate()`` (it reads the ROS graph: no spinning needed) until true; RunFailed
    after ``timeout`` [s] or when a process of ``group`` exits."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise RunFailed(f"timed out after {timeout:.0f} s waiting for {what}")
        time.sleep(0.05)
        _check_alive(group)


def _loop_may_start(client) -> bool:
    """The simulator may start: the recorder follows the controller's and the planner's
    outputs, the controller takes the plans and the planner takes goals."""
    return (_recorder_follows(client, ("effort_commands", "tracking_error", "joint_trajectory", "planner_status"))
            and TRAJECTORY_READER in client.subscribers_of("joint_trajectory")
            and "cea_arm_planner" in client.subscribers_of("joint_goal"))



def _bag_check(run_data, params) -> list:
    """The verdicts ``bag check`` gives the run's bag (``cea_arm_bag.run_check.bag_checks`` with its
    defaults: the report's tracking tolerance, the control period), named ``bag check: ...``."""
    import dataclasses

    from cea_arm_bag.run_check import bag_checks
    from cea_arm_model import CONTROL_PERIOD, TRACKING_TOLERANCE

    return [dataclasses.replace(c, name=f"bag check: {c.name}")
            for c in bag_checks(run_data.streams, params.joint_names, params.torque_limit, TRACKING_TOLERANCE,
                                CONTROL_PERIOD)]


def _stack_nodes(arguments: dict, markers: bool = False) -> list:
    """The nodes of ``stack.launch.xml`` with ``arguments``, in the demo's start order: the
    file's order, the simulator moved last. Raises RunFailed if one of the nodes the part
    (``arguments["part"]``, default all) needs (PART_NODES, and MARKERS_NODE if ``markers``
    outside the robot part) is not started with these arguments (LaunchFileError if the file
    names a package that is not installed)."""
    from .launch_xml import load_launch, stack_launch_file

    path = stack_launch_file()
    nodes = load_launch(path, arguments)
    part = arguments.get("part", "all")
    needed = PART_NODES[part] + ((MARKERS_NODE,) if markers and part != "robot" else ())
    missing = [name for name in needed if name not in {node.name for node in nodes}]
    if missing:
        raise RunFailed(f"{path} with {arguments} starts no node named {', '.join(missing)}; "
                        f"the demo needs {', '.join(needed)}")
    return [node for node in nodes if node.name != SIM_NODE] + [node for node in nodes if node.name == SIM_NODE]


def _law_and_payload(args) -> str:
    """One line: the law and the payload of the run."""
    payload = (f"payload {args.payload:g} kg at {list(args.payload_position)} m in the tool frame (simulator only; "
               "the controller's model is nominal)" if args.payload > 0 else "no payload")
    return f"law {args.law}; {payload}"


def _recorder_follows(client, topics) -> bool:
    """True if the recorder is subscribed to every one of ``topics`` (relative names)."""
    return all("cea_arm_recorder" in client.subscribers_of(t) for t in topics)


def _namespace(ros_args) -> str:
    """The namespace a ``-r __ns:=/x`` among ``ros_args`` gives the nodes ('/' without one)."""
    for arg in ros_args:
        if arg.startswith("__ns:="):
            return arg.split(":=", 1)[1] or "/"
    return "/"


class _Interrupt:
    """Whether SIGINT/SIGTERM must wait (``deferred``: ROS calls in progress) and whether one
    came meanwhile (``pending``)."""

    deferred = False
    pending = False


def _raise_interrupt(signum, frame):
    """SIGINT and SIGTERM: KeyboardInterrupt now, or, while ROS calls are in progress, at the
    next safe point (``_check_alive``); a second signal meanwhile raises at once (the way
    out of a wait that hangs)."""
    if _Interrupt.deferred and not _Interrupt.pending:
        _Interrupt.pending = True
        return
    raise KeyboardInterrupt


@contextlib.contextmanager
def _interrupts_at_safe_points():
    """The demo's ROS phase: a signal only records itself, and the wait loops raise
    KeyboardInterrupt between two rclpy calls. Raised anywhere inside one (a message take,
    the conversion of a message in C, which calls back into Python), it would come out
    chained in rclpy's own RuntimeError instead of ending the demo with status 130."""
    before = _Interrupt.deferred
    _Interrupt.deferred = True
    try:
        yield
    finally:
        _Interrupt.deferred = before
    if _Interrupt.pending and not before:
        raise KeyboardInterrupt


#: The signals that end the demo with EXIT_INTERRUPTED.
INTERRUPTS = (signal.SIGINT, signal.SIGTERM)


def _install_signal_handlers() -> None:
    for signum in INTERRUPTS:
        signal.signal(signum, _raise_interrupt)


def main(argv=None) -> int:
    from cea_arm_ros.node_main import without_ros_args

    argv = sys.argv if argv is None else argv
    own = without_ros_args(argv, "demo")[1:]
    ros_args = []
    if "--ros-args" in argv:
        ros_args = [a for a in argv[argv.index("--ros-args") + 1:] if a not in ("--ros-args", "--")]
    args = build_parser().parse_args(own)
    _install_signal_handlers()
    try:
        code = run(args, ros_args)
    except KeyboardInterrupt:
        print("demo interrupted: every process it started has been ended", file=sys.stderr, flush=True)
        code = EXIT_INTERRUPTED
    sys.exit(code)


if __name__ == "__main__":
    main()

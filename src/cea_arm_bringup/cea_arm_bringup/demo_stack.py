"""The demo's stack: its nodes from the launch file, their start in order, and the waits on the graph.

``stack_nodes`` reads ``stack.launch.xml`` (``launch_xml``) with the demo's arguments
(``launch_arguments``) and puts the simulator last; ``start_stack`` starts each node as its
own process (``cea_arm_ros.processes.ProcessGroup``) or several as one container process
(``container_arguments``: the demo's default on one host, ``CONTAINERS``), all at once on one host (the simulator
holds time 0 until the others read ``joint_states``; the recorder gets the first messages of
every other stream from its writer's transient-local history), and ``bring_up`` waits until
they have found each other (``loop_may_start``) and listen to their topics. ``wait_until_ready``
waits until every node listens to its topics; ``serve_robot`` is the robot part of a stack
split over two hosts (``--part robot``). Every wait fails with ``RunFailed`` when a process
exits or time runs out, and is a safe point of the signal policy (``check_alive``).
"""

from __future__ import annotations

import sys
import time
from datetime import datetime
from pathlib import Path

from cea_arm_ros.controller_names import trajectory_reader

#: The demo's processes on one host (``cea_arm_bringup container`` node keys): the 1 kHz loop with
#: the planner (the controller's and the simulator's messages stay in the process; the planner
#: adds its memory, not its interpreter), and the observers.
CONTAINERS = (("controller", "planner", "sim"), ("recorder", "arm_markers"))
#: Node names the demo needs from the launch file; the simulator starts last (``start_stack``).
SIM_NODE = "cea_arm_sim"
CONTROLLER_NODE = "cea_arm_controller"
STACK_NODES = ("cea_arm_recorder", CONTROLLER_NODE, "cea_arm_planner", SIM_NODE)
#: The controller's node that subscribes to joint_trajectory (on a participant of its own:
#: cea_arm_control's README, "Trajectory intake"), which also serves the controller's action.
TRAJECTORY_READER = trajectory_reader()
#: The status topic of the controller's follow_joint_trajectory action (its server, on the intake
#: node, publishes it; the planner's client reads it): the planner's way in with command_interface
#: action (the stack's).
ACTION_STATUS = "cea_arm_controller/follow_joint_trajectory/_action/status"
#: The 3D view (unless --no-markers): it reads joint_states, planned_trajectory and the goals.
MARKERS_NODE = "cea_arm_markers"
#: What the view adds to the bag.
MARKER_TOPICS = ("arm_markers", "robot_description")
#: The nodes each ``--part`` needs from the launch file (its ``part`` argument).
PART_NODES = {"all": STACK_NODES, "robot": ("cea_arm_controller", SIM_NODE),
              "workstation": ("cea_arm_recorder", "cea_arm_planner")}
#: Topics the verdicts need in the bag: the recorder must be subscribed before motion starts.
#: planned_trajectory holds each plan the controller took (the goals' trajectories), so the bag
#: has goals, plans and their answers and results (planner_status) to re-simulate the run from.
RECORDED_TOPICS = ("joint_states", "tracking_error", "planned_trajectory", "cartesian_goal",
                   "joint_goal", "planner_status")


class RunFailed(RuntimeError):
    """The run could not be completed (a process died, a goal was refused, time ran out)."""


def run_paths(bag_dir: Path, prefix: str) -> tuple[Path, Path]:
    """(bag, output folder) of a new run: ``bag_dir/<prefix>_<date>_<time>[_k].mcap`` and the
    folder of the same name, made (``_k`` only when a run of the same second exists)."""
    stamp = datetime.now().strftime("%Y%m%d_%H%M%S")
    bag_dir.mkdir(parents=True, exist_ok=True)
    bag = bag_dir / f"{prefix}_{stamp}.mcap"
    k = 1
    while bag.exists() or bag.with_suffix("").exists():
        bag = bag_dir / f"{prefix}_{stamp}_{k}.mcap"
        k += 1
    out_dir = bag.with_suffix("")
    out_dir.mkdir(parents=True)
    return bag, out_dir


#: The recorder's custom data key for the parameter sections of the run's stack (JSON).
STACK_PARAMETERS_KEY = "stack_parameters"
RECORDER_NODE = "cea_arm_recorder"


def installed_stack_parameters() -> dict:
    """The installed ``config/stack.yaml`` (package share): its sections, each ``{name: value}``."""
    import yaml
    from ament_index_python.packages import get_package_share_directory

    source = Path(get_package_share_directory("cea_arm_bringup")) / "config" / "stack.yaml"
    doc = yaml.safe_load(source.read_text()) or {}
    return {section: dict((body or {}).get("ros__parameters") or {}) for section, body in doc.items()}


def write_stack_parameters(path: Path, sections: dict, what: str, custom_data: dict | None = None) -> Path:
    """Write ``sections`` (``{node name or '/**': {name: value}}``) as a ROS parameter file at
    ``path`` (for the launch file's ``params_file``), headed by ``what`` (a comment line). The
    recorder's section gets ``custom_data``: the sections of the other nodes as JSON under
    STACK_PARAMETERS_KEY (what the run ran with, for ``rerun``), and ``custom_data``'s entries."""
    import json

    import yaml

    ran_with = {section: values for section, values in sections.items() if section != RECORDER_NODE}
    entries = {STACK_PARAMETERS_KEY: json.dumps(ran_with, sort_keys=True), **(custom_data or {})}
    doc = {section: {"ros__parameters": dict(values)} for section, values in sections.items()}
    doc.setdefault(RECORDER_NODE, {"ros__parameters": {}})["ros__parameters"]["custom_data"] = [
        f"{key}={value}" for key, value in entries.items()]
    path.write_text(f"# {what}\n" + yaml.safe_dump(doc, sort_keys=False))
    return path


def demo_sections(law: str, payload_mass: float, payload_position) -> dict:
    """The installed stack parameters with ``law`` in the /** section and the payload in the simulator's."""
    sections = installed_stack_parameters()
    sections.setdefault("/**", {})["law"] = law
    sim = sections.setdefault(SIM_NODE, {})
    sim["payload_mass"] = float(payload_mass)
    sim["payload_position"] = [float(v) for v in payload_position]
    return sections


def launch_arguments(params_file: Path, bag: Path, namespace: str, part: str, mode: str, markers: bool) -> dict:
    """The launch file's arguments for a demo run."""
    return {
        "params_file": str(params_file.resolve()),
        "namespace": namespace, "part": part, "mode": mode, "record": "true",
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
    }


def stack_nodes(arguments: dict, markers: bool = False) -> list:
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


def namespace_of(ros_args) -> str:
    """The namespace a ``-r __ns:=/x`` among ``ros_args`` gives the nodes ('/' without one)."""
    for arg in ros_args:
        if arg.startswith("__ns:="):
            return arg.split(":=", 1)[1] or "/"
    return "/"


def init_ros(ros_args, domain_id: int) -> None:
    """rclpy for the demo's own node on ``domain_id``, under the signal policy of a program
    (``cea_arm_ros.node_main``: signals deferred only inside ``signals_deferred``)."""
    from cea_arm_ros import node_main

    node_main.init(["demo", "--ros-args", *ros_args] if ros_args else None, defer_signals=False,
                   domain_id=domain_id)


def check_alive(group) -> None:
    """A safe point: KeyboardInterrupt if a signal came (every wait loop calls this between two
    rclpy calls), RunFailed if a process of ``group`` has exited."""
    from cea_arm_ros.node_main import check_signals

    check_signals()
    for proc in group.processes:
        if not proc.running:
            tail = "\n    ".join(proc.log_text().strip().splitlines()[-15:])
            raise RunFailed(f"process '{proc.name}' exited with status {proc.popen.returncode}; "
                            f"last lines of its log ({proc.log_path}):\n    {tail}")


def poll(client, period: float = 0.02, burst: int = 50) -> None:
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


def spin_until(client, group, predicate, timeout: float, what: str, period: float = 0.02) -> None:
    """Poll ``client`` every ``period`` [s] until ``predicate()``; RunFailed after ``timeout`` [s] or
    when a process exits."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise RunFailed(f"timed out after {timeout:.0f} s waiting for {what}")
        poll(client, period)
        check_alive(group)


def wait_graph(group, predicate, timeout: float, what: str) -> None:
    """Poll ``predicate()`` (it reads the ROS graph: no spinning needed) until true; RunFailed
    after ``timeout`` [s] or when a process of ``group`` exits."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise RunFailed(f"timed out after {timeout:.0f} s waiting for {what}")
        time.sleep(0.05)
        check_alive(group)


def recorder_follows(client, topics) -> bool:
    """True if the recorder is subscribed to every one of ``topics`` (relative names)."""
    return all("cea_arm_recorder" in client.subscribers_of(t) for t in topics)


def planner_reaches_controller(client) -> bool:
    """The planner can send the controller its plans: its action client and the controller's
    server both on the action (command_interface action), or its joint_trajectory writer and
    the controller's reader both on the topic (command_interface topic)."""
    return (("cea_arm_planner" in client.subscribers_of(ACTION_STATUS)
             and bool({TRAJECTORY_READER, "cea_arm_controller"} & client.publishers_of(ACTION_STATUS)))
            or ("cea_arm_planner" in client.publishers_of("joint_trajectory")
                and TRAJECTORY_READER in client.subscribers_of("joint_trajectory")))


def loop_may_start(client) -> bool:
    """The simulator may start: the recorder follows the controller's and the planner's
    outputs, the planner reaches the controller and takes goals."""
    return (recorder_follows(client, ("effort_commands", "tracking_error", "planned_trajectory", "planner_status"))
            and planner_reaches_controller(client)
            and "cea_arm_planner" in client.subscribers_of("joint_goal"))


def container_arguments(nodes) -> list:
    """The ``--ros-args`` of ``cea_arm_bringup container`` that give each of ``nodes`` (launch-file
    nodes) what its launch-file node gives it: the parameter files (keyed by node name) for all,
    each name/value parameter and remapping scoped to its node (``-p cea_arm_sim:name:=value``,
    ``-r cea_arm_controller:from:=to``). RunFailed if they are in different namespaces or the
    launch file renames one (a container runs each under its own name)."""
    from .container import NODES

    names = {name for name, _ in NODES.values()}
    for node in nodes:
        if node.name not in names:
            raise RunFailed(f"the launch file names the node of {node.package} {node.executable} {node.name!r}; "
                            "a container runs it under its own name (use --separate-processes)")
    if len({node.namespace or "" for node in nodes}) > 1:
        raise RunFailed(f"the nodes {[node.name for node in nodes]} are in different namespaces "
                        "(use --separate-processes)")
    args = ["--ros-args"]
    if nodes[0].namespace:
        args += ["-r", f"__ns:={nodes[0].namespace}"]
    for path in dict.fromkeys(path for node in nodes for path in node.param_files):
        args += ["--params-file", path]
    for node in nodes:
        for name, value in node.params:
            args += ["-p", f"{node.name}:{name}:={value}"]
        for source, target in node.remaps:
            args += ["-r", f"{node.name}:{source}:={target}"]
    return args


def start_stack(group, stack, ros_args, before_simulator, progress, *, containers=()) -> None:
    """Start every node of ``stack`` in order, each with its launch-file command line and
    ``ros_args``; ``before_simulator()`` runs (waits) just before the simulator starts.
    ``containers``: groups of node keys of ``cea_arm_bringup container`` (``container.NODES``);
    the nodes of each group that the stack has run as one container process
    (``container_arguments``), started where the group's last node would be."""
    from .container import NODES

    key_of = {name: key for key, (name, _) in NODES.items()}
    group_of = {key: tuple(g) for g in containers for key in g}

    def container_of(node):
        return group_of.get(key_of.get(node.name))

    members: dict = {}
    for node in stack:
        if container_of(node) is not None:
            members.setdefault(container_of(node), []).append(node)
    members = {g: nodes for g, nodes in members.items() if len(nodes) > 1}
    for node in stack:
        together = members.get(container_of(node))
        if node.name == SIM_NODE:
            before_simulator()
        if together is not None:
            if node is not together[-1]:
                continue
            keys = [key_of[n.name] for n in together]
            proc = group.start("cea_arm_bringup", "container", [*keys, *container_arguments(together), *ros_args],
                               name="+".join(keys))
            progress(f"started cea_arm_bringup container {' '.join(keys)}: "
                     f"{', '.join(n.name for n in together)} in one process (pid {proc.popen.pid}, log {proc.log_path})")
            continue
        proc = group.start(node.package, node.executable, [*node.ros_arguments(), *ros_args])
        progress(f"started {node.package} {node.executable} (pid {proc.popen.pid}, log {proc.log_path})")


def bring_up(client, group, stack, ros_args, markers: bool, timeout: float, progress, *,
             containers=()) -> None:
    """Start the stack (all or workstation part; ``containers``: see ``start_stack``) and wait
    until the simulator runs and every node listens to its topics, the recorder to every one the
    verdicts need."""

    # Every process starts at once: the simulator holds time 0 until the recorder, the
    # controller, the planner (and arm_markers) read joint_states (start_subscribers), so the
    # run is recorded from time 0 however discovery goes.
    start_stack(group, stack, ros_args, lambda: None, progress, containers=containers)
    spin_until(client, group, lambda: loop_may_start(client),
               timeout, "the recorder, the controller and the planner to find each other")
    progress("recorder, controller and planner up and connected")
    spin_until(client, group, lambda: client.sim_time is not None and client.sim_time > 0.0, timeout,
               "the simulator's /clock to advance (simulator and controller in the loop)")
    progress(f"simulator running, t = {client.sim_time:.3f} s")
    names = {node.name or node.executable for node in stack}
    recorded = RECORDED_TOPICS + (MARKER_TOPICS if markers else ())
    spin_until(client, group,
               lambda: "cea_arm_planner" in client.subscribers_of("cartesian_goal")
               and "cea_arm_planner" in client.subscribers_of("joint_states")
               and recorder_follows(client, recorded)
               and (not markers or all(MARKERS_NODE in client.subscribers_of(t)
                                       for t in ("joint_goal", "cartesian_goal", "planned_trajectory"))),
               timeout, "the planner, the controller, the recorder (and arm_markers) to subscribe "
                        "to their topics")
    # The graph shows the endpoints; give the nodes' own matching a moment too (the planner
    # also waits for the controller's action server, and planned_trajectory is transient local:
    # a reader that matches late still gets the plans).
    t_ready = time.monotonic()
    spin_until(client, group, lambda: time.monotonic() - t_ready > 0.5, timeout, "the nodes to match")
    progress(f"stack up: {', '.join(sorted(names))}; recorder subscribed to {', '.join(recorded)}")


def stop_recorder(group, bag: Path, progress) -> None:
    """End the recorder's process (SIGINT: it finishes the bag; a container ends its other nodes
    with it) before any other process."""
    recorder = next(p for p in group.processes if "recorder" in p.name.split("+"))
    code = group.stop(recorder, timeout=10.0)
    progress(f"recorder stopped (exit {code}); bag {bag}")


def serve_robot(ros_args, stack, group, domain_id: int, timeout: float, progress) -> bool:
    """The robot part: start the controller, then the simulator once the workstation's recorder
    and planner have found it; run until the workstation's demo node has come and gone.
    True when done, False (the reason on stderr) when the run failed."""
    from cea_arm_ros.node_main import signals_deferred

    from .demo_client import GraphObserver, ScenarioClient

    with signals_deferred():
        watcher = None
        try:
            init_ros(ros_args, domain_id)
            watcher = GraphObserver("cea_arm_demo_robot")

            def wait_for_workstation():
                wait_graph(group, lambda: loop_may_start(watcher), timeout,
                           "the workstation's recorder and planner to find the controller")
                progress("recorder, planner and controller connected across the hosts; starting the simulator")

            start_stack(group, stack, ros_args, wait_for_workstation, progress)
            progress(f"robot part running; it ends when the workstation's demo node ({ScenarioClient.NAME}) "
                     "has come and gone, or on Ctrl-C")
            seen = False
            while True:
                time.sleep(0.1)
                check_alive(group)
                present = ScenarioClient.NAME in watcher.node_names()
                if present and not seen:
                    progress("the workstation's demo node is up")
                    seen = True
                elif seen and not present:
                    progress("the workstation's demo node has left (its run is over): ending the robot part")
                    break
        except RunFailed as err:
            print(f"demo FAILED: {err}", file=sys.stderr, flush=True)
            return False
        finally:
            end_ros_phase(watcher, group)
    progress("robot part done: every process it started has been ended")
    return True


def end_ros_phase(node, group, lock=None) -> None:
    """The end of a ROS phase, failed or not: destroy the demo's ``node`` (if it was made),
    shut rclpy down, end every process of ``group``, release the domain ``lock`` (if any)."""
    import rclpy

    if node is not None:
        node.destroy_node()
    rclpy.try_shutdown()
    group.close()
    if lock is not None:
        lock.close()

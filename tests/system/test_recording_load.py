"""Zero loss while recording on a loaded machine: sim + controller + recorder, one CPU-bound
process per core beside them, in lockstep and in realtime.

Every message of a reliable topic carries its writer's publication sequence number
(1, 2, 3, ... per writer; one writer per topic), which the recorder stores with it in the
bag: the bag must hold every number from the first recorded to the last on each of them
(from 1 on joint_states, whose time 0 waits for the recorder), and the recorder must not
have reported a loss on them. (``bench/bench_recorder.py
--stress`` is the 60 s version.)
"""

import multiprocessing
import os

import pytest
from rosgraph_msgs.msg import Clock

from cea_arm_bag import BagReader
from cea_arm_ros import qos
from cea_arm_ros.messages import to_seconds
from cea_arm_ros.polled import passive_subscription, take_newest

SIM_SECONDS = 6.0
RELIABLE = ("/joint_states", "/effort_commands", "/tracking_error")


def _spin() -> None:
    while True:
        pass


@pytest.fixture
def cpu_load():
    """One CPU-bound process per core for the test's duration."""
    hogs = [multiprocessing.Process(target=_spin, daemon=True) for _ in range(os.cpu_count() or 1)]
    for h in hogs:
        h.start()
    yield len(hogs)
    for h in hogs:
        h.terminate()
        h.join(timeout=5)


@pytest.mark.slow
@pytest.mark.serial  # it loads every core on purpose
@pytest.mark.timeout(420)
@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_no_recorded_message_lost_under_cpu_load(processes, ros_node, tmp_path, sysh, cpu_load, mode):
    bag_path = tmp_path / f"load_{mode}.mcap"
    recorder = processes.start("cea_arm_bag", "recorder",
                               ["--ros-args", "-p", "use_sim_time:=true", "-p", f"output:={bag_path}"])
    sysh.wait_nodes(ros_node, {"/cea_arm_recorder"}, 90.0, processes)
    procs = sysh.start_stack(processes, mode=mode, sim_args=["-p", "start_subscribers:=2"], with_planner=False)
    clock = passive_subscription(ros_node.node, Clock, "/clock", qos.CLOCK)
    now = [0.0]

    def advanced():
        newest = take_newest(clock)
        if newest is not None:
            now[0] = to_seconds(newest.clock)
        return now[0] >= SIM_SECONDS

    assert ros_node.spin_until(advanced, 360.0), f"simulated time reached only {now[0]} s"
    for name in ("sim", "controller"):
        assert processes.stop(procs[name], timeout=15.0) == 0, f"{name} did not exit cleanly"
    assert processes.stop(recorder, timeout=15.0) == 0
    # The recorder's own report names no reliable topic (/clock is best effort, never repaired:
    # a loss there is reported, and allowed).
    reports = [x for x in recorder.log_text().splitlines() if "never received" in x]
    assert not [x for x in reports if any(t + ":" in x or t + " " in x for t in RELIABLE)], reports
    with BagReader(bag_path) as bag:
        for topic in RELIABLE:
            seqs = sorted(bag.sequences(topic))
            # one state per period; in realtime the controller answers the newest state only
            least = SIM_SECONDS * 900 if topic == "/joint_states" or mode == "lockstep" else 100
            assert len(seqs) > least, f"{topic}: only {len(seqs)} messages"
            # joint_states from its first message (start_subscribers holds time 0 for the recorder);
            # the controller's topics from the first one recorded (one published before the
            # recorder's reader matched it is a start-up race, not a loss while recording)
            first = 1 if topic == "/joint_states" else seqs[0]
            missing = sorted(set(range(first, seqs[-1] + 1)) - set(seqs))
            assert not missing, (f"{topic}: {len(missing)} of {seqs[-1]} published messages not recorded "
                                 f"(first {missing[:10]}), with {cpu_load} CPU-bound processes beside the stack")

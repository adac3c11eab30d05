"""``bag animate``: frames of the sample run, its goals and plans, and one-line refusals of bad input."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from bag_helpers import JOINTS, reliable_qos_yaml, run_bag, write_run  # noqa: E402
from cea_arm_bag.testing import copy_bag  # noqa: E402

from cea_arm_bag import BagReader, BagWriter  # noqa: E402
from cea_arm_bag.animate import FIGSIZE, DPI, frame_times, read_run_view  # noqa: E402
from cea_arm_model import load_params, tool_position  # noqa: E402
from cea_arm_report.scenario import load_report_scenario  # noqa: E402

SAMPLE = Path(__file__).resolve().parents[3] / "bags" / "sample_demo.mcap"
PARAMS = load_params()


def test_frame_times_step_by_speed_over_fps_end_included():
    np.testing.assert_allclose(frame_times(1.0, 2.0, 10.0, 1.0), 1.0 + 0.1 * np.arange(11), atol=1e-12)
    np.testing.assert_allclose(frame_times(0.0, 3.0, 15.0, 3.0), 0.2 * np.arange(16), atol=1e-12)
    assert len(frame_times(0.0, 0.05, 10.0, 1.0)) == 1


def test_sample_run_goals_plans_and_states():
    rep = load_report_scenario()
    with BagReader(SAMPLE) as bag:
        view = read_run_view(bag, PARAMS)
        n_states = bag.topics["/joint_states"].message_count
    assert view.t[0] == 0.0 and np.all(np.diff(view.t) > 0) and view.q.shape == (n_states, 6)
    assert [g[2].split(" ")[0] for g in view.goals] == ["joint", "joint", "straight"]
    np.testing.assert_allclose(view.goals[0][1], tool_position(PARAMS, rep.q_df), atol=1e-12)
    np.testing.assert_allclose(view.goals[1][1], tool_position(PARAMS, rep.q_i), atol=1e-12)
    np.testing.assert_allclose(view.goals[2][1], rep.line_end, atol=1e-12)
    assert "in 0.5 s" in view.goals[0][2] and "minimum time" in view.goals[1][2]
    assert len(view.plans) == 3
    for (t_goal, *_), (t_plan, path) in zip(view.goals, view.plans):
        assert t_goal <= t_plan < t_goal + 0.1          # each plan follows its goal
    np.testing.assert_allclose(view.plans[2][1][-1], rep.line_end, atol=1e-3)   # the line ends on its target


def test_plans_come_from_planned_trajectory_and_from_joint_trajectory_in_older_bags(tmp_path):
    """A bag of the older layout (the plans on joint_trajectory) gives the sample's plans, at the same
    times; with both topics, planned_trajectory is the one read (here it holds the first two plans).
    The three bags hold every 20th of the sample's states (enough to place the plans, and quick to read)."""
    view = ("/joint_states", "/joint_goal", "/cartesian_goal", "/planned_trajectory")
    bags = {name: tmp_path / f"{name}.mcap" for name in ("new", "old", "both")}

    def states(topic, k):
        return topic != "/joint_states" or k % 20 == 0

    copy_bag(SAMPLE, bags["new"], {}, only=view, keep=states)
    copy_bag(SAMPLE, bags["old"], {"/planned_trajectory": ("/joint_trajectory",)}, only=view, keep=states)
    copy_bag(SAMPLE, bags["both"], {"/planned_trajectory": ("/joint_trajectory", "/planned_trajectory")},
             only=view, keep=lambda topic, k: states(topic, k) and (topic != "/planned_trajectory" or k < 2))
    views = {}
    for name, path in bags.items():
        with BagReader(path) as bag:
            assert ("/planned_trajectory" in bag.topics) == (name != "old")
            views[name] = read_run_view(bag, PARAMS)
    new, old, preferred = views["new"], views["old"], views["both"]
    assert len(new.plans) == len(old.plans) == 3 and len(preferred.plans) == 2
    for other in (old, preferred):
        for (t_new, path_new), (t_other, path_other) in zip(new.plans, other.plans):
            assert t_new == t_other
            np.testing.assert_array_equal(path_new, path_other)


def test_animate_sample_window_writes_the_frames(tmp_path):
    from PIL import Image

    out = tmp_path / "window.gif"
    # 2.6-3.2 s: the sample run's straight line (planned at 2.30 s, 1.47 s long).
    result = run_bag("animate", SAMPLE, "-o", out, "--start", "2.6", "--end", "3.2", "--fps", "10", timeout=180)
    assert result.returncode == 0, result.stderr
    assert f"wrote {out}" in result.stdout
    assert "100.0%" in result.stderr                              # the progress bar's last line
    with Image.open(out) as gif:
        assert gif.n_frames == len(frame_times(2.6, 3.2, 10.0, 1.0)) == 7
        assert gif.size == (int(FIGSIZE[0] * DPI), int(FIGSIZE[1] * DPI))
        frames = []
        for k in (0, gif.n_frames - 1):
            gif.seek(k)
            frames.append(np.asarray(gif.convert("RGB"), dtype=int))
    assert np.abs(frames[0] - frames[1]).sum(axis=2).astype(bool).mean() > 0.001   # the arm moved on the line


def test_mp4_needs_ffmpeg(tmp_path):
    out = tmp_path / "clip.gif"
    result = run_bag("animate", SAMPLE, "-o", out, "--start", "3.0", "--end", "3.2", "--mp4", timeout=180)
    assert result.returncode == 0, result.stderr
    assert out.exists()
    if shutil.which("ffmpeg") is None:
        assert "MP4 skipped" in result.stderr and not out.with_suffix(".mp4").exists()
    else:
        assert out.with_suffix(".mp4").stat().st_size > 0


def _bag_with_five_joints(path: Path) -> None:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    with BagWriter(path) as bag:
        ch = bag.add_topic("/joint_states", "sensor_msgs/msg/JointState", offered_qos_yaml=reliable_qos_yaml())
        for i in range(10):
            msg = JointState(name=JOINTS[:5], position=[0.0] * 5, velocity=[0.0] * 5, effort=[0.0] * 5)
            msg.header.stamp.nanosec = i * 1_000_000
            bag.write(ch, serialize_message(msg), i * 1_000_000, i * 1_000_000)


def _bag_without_joint_states(path: Path) -> None:
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    with BagWriter(path) as bag:
        ch = bag.add_topic("/clock", "rosgraph_msgs/msg/Clock", offered_qos_yaml=reliable_qos_yaml())
        bag.write(ch, serialize_message(Clock()), 0, 0)


@pytest.mark.parametrize("make, args, message", [
    (_bag_without_joint_states, (), "no joint_states topic under namespace '/'"),
    (_bag_with_five_joints, (), "missing joints ['joint6']"),
    (None, ("--fps", "0"), "--fps must be in (0, 50]"),
    (None, ("--speed", "-1"), "--speed must be > 0"),
    (None, ("--start", "0.15", "--end", "0.1"), "need 0 <= --start < --end"),
    (None, ("--start", "9"), "is after the run's last state"),
    (None, ("-o", "x.png"), "the output must be a .gif file"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, make, args, message):
    bag = tmp_path / "in.mcap"
    if make is None:
        write_run(bag, n=200)
    else:
        make(bag)
    out = ["-o", tmp_path / "out.gif"] if "-o" not in args else []
    result = run_bag("animate", bag, *out, *args)
    assert result.returncode == 2, result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bag animate: error: ") and message in lines[0], result.stderr
    assert "Traceback" not in result.stderr and not (tmp_path / "out.gif").exists()

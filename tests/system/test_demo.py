"""The demo end to end: it exits 0, and its checks hold when verified from the bag with ``rosbags``.

The bag is read here with the ``rosbags`` library, independently of the demo's own
reader (``mcap`` + rclpy); the numbers come from the report's scenario
(cea_arm_report.scenario), the model (forward kinematics, torque limits) and identities.
"""

import json
import re
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from cea_arm_model import link_frames, load_params, quintic, tool_position
from cea_arm_report.scenario import load_report_scenario
from cea_arm_ros.diagnostics import status_values

PATH_THRESHOLD = 5e-3  # m; the demo's documented Cartesian path threshold (src/cea_arm_bringup/doc/demo.md)


def _demo(processes, tmp_path, *extra, timeout=240):
    proc = processes.start("cea_arm_bringup", "demo", ["--bag-dir", str(tmp_path / "bags"), *extra])
    code = proc.popen.wait(timeout=timeout)
    return proc, code


@pytest.mark.slow
@pytest.mark.timeout(300)
@pytest.mark.parametrize("law", ["pd_gravity", "computed_torque"])
def test_demo_scenario_end_to_end(processes, tmp_path, sysh, law, off_machine_capture):
    # The plots and the animation once (pd_gravity); the capture judges both runs (test_no_network).
    # Two containers (the demo's default) with pd_gravity, every node a process of its own
    # (--separate-processes, as the launch file starts them) with computed_torque.
    separate = law != "pd_gravity"
    proc, code = _demo(processes, tmp_path,
                       *(() if law == "pd_gravity" else ("--law", law, "--no-plots", "--separate-processes")))
    off_machine_capture.demos += 1
    log = proc.log_text()
    assert code in (0, 1), f"the demo did not complete its run (exit {code}):\n{log[-6000:]}"
    bags = sorted((tmp_path / "bags").glob("demo_*.mcap"))
    assert len(bags) == 1, f"expected one bag, found {bags}"
    out_dir = bags[0].with_suffix("")
    summary = json.loads((out_dir / "summary.json").read_text())
    assert summary["passed"] is (code == 0)
    assert summary["law"] == law and summary["payload_mass"] == 0.0 and f"law {law}; no payload" in log
    if law == "pd_gravity":
        pngs = list((out_dir / "plots").glob("*.png"))
        assert pngs, f"no plots in {out_dir / 'plots'}"
    for name in ("max tracking error", "peak torque", "Cartesian path error", "simulated/wall"):
        assert name in log, f"summary line '{name}' missing from the demo's output"

    params = load_params()
    rep = load_report_scenario()
    bag = sysh.read_bag(bags[0])
    assert {"/joint_states", "/tracking_error", "/planned_trajectory", "/planner_status", "/cartesian_goal", "/clock",
            "/arm_markers", "/robot_description", "/diagnostics", "/tf", "/tf_static",
            "/cea_arm_controller/controller_state"} <= set(bag)
    t, q = sysh.joint_rows(bag["/joint_states"])
    _, tau = sysh.joint_rows(bag["/joint_states"], "effort")
    _, err = sysh.joint_rows(bag["/tracking_error"])

    # The stream is complete: one state per 1 ms period, no gap, no duplicate (the lockstep
    # start-up publishes state 0 once: src/cea_arm_sim/doc/sim.md), and so is /clock.
    assert t[0] == 0.0, f"the bag's joint_states start at {t[0]} s, not at simulated time 0"
    dt = np.diff(t)
    assert np.allclose(dt, 1e-3, atol=1e-7), f"joint_states gaps: largest {dt.max()} s, smallest {dt.min()} s"
    clock = np.array([sysh.duration_s(m.clock) for _, m in bag["/clock"]])
    assert np.all(np.diff(clock) > 0), f"{int(np.sum(np.diff(clock) <= 0))} repeated or decreasing /clock stamps"
    # One of the demo's verdicts is `bag check` on its own bag.
    assert any(c["name"].startswith("bag check: no gaps in joint_states") for c in summary["checks"])

    # The same maxima as the demo's reader (two readers, one bag).
    np.testing.assert_allclose(np.abs(err).max(axis=0), summary["max_tracking_error"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.abs(tau).max(axis=0), summary["peak_torque"], rtol=0, atol=1e-9)
    assert np.all(np.abs(tau).max(axis=0) < params.torque_limit)
    assert np.all(q >= params.q_min - 1e-9) and np.all(q <= params.q_max + 1e-9)

    # The planner drove the controller through its action: each plan a goal, answered accepted,
    # then succeeded (planner_status); the bag holds each goal's trajectory on planned_trajectory,
    # stamped when the controller accepted it, and no plan on joint_trajectory.
    assert "/joint_trajectory" not in bag or not bag["/joint_trajectory"]
    statuses = [status_values(m) | {"message": m.message} for _, m in bag["/planner_status"]]
    assert [(s["goal"], s["phase"]) for s in statuses if s["phase"] == "accepted"] == [("1", "accepted"),
                                                                                       ("2", "accepted"),
                                                                                       ("3", "accepted")]
    assert [(s["goal"], s["result"]) for s in statuses if s["phase"] == "result"] == [
        ("1", "succeeded"), ("2", "succeeded"), ("3", "succeeded")], statuses
    trajs = bag["/planned_trajectory"]
    assert len(trajs) == 3
    stamps = [sysh.stamp_s(m.header) for _, m in trajs]
    assert stamps[0] > 0 and np.all(np.diff(stamps) > 0), stamps
    t_recv = [ns * 1e-9 for ns, _ in trajs]
    durations = [sysh.duration_s(m.points[-1].time_from_start) for _, m in trajs]
    assert durations[0] == pytest.approx(rep.t_f, abs=1e-9)
    planned = [ln for ln in log.splitlines() if "planned: accepted: joint move planned" in ln]
    assert len(planned) == 2, planned
    assert len([ln for ln in log.splitlines() if "the controller completed" in ln]) == 3, log[-3000:]
    if law == "computed_torque":  # the minimum-time move: no PD tracking bound stretches it
        assert "no PD tracking bound" in planned[1] and "stretched" not in planned[1], planned[1]

    # Motion 1 is the report's quintic: the desired state (q_d = q + e, e on the same stamps)
    # equals it exactly from the state the controller started it on, a few periods after
    # receipt (the intake thread reads it off the control path), and q tracks it within the
    # report's threshold.
    t_err, _ = sysh.joint_rows(bag["/tracking_error"])
    answered = np.isin(t, t_err)
    assert answered.mean() > 0.99, f"only {answered.sum()} of {len(t)} states have their tracking_error"
    t1, q_d = t[answered], q[answered] + err[np.searchsorted(t_err, t[answered])]

    def mismatch(k):  # largest |q_d - quintic| over motion 1 when it starts on state k
        inside = (t1 >= t1[k]) & (t1 <= t1[k] + rep.t_f)
        return np.abs(q_d[inside] - quintic(rep.q_di, rep.q_df, rep.t_f, t1[inside] - t1[k])[0]).max()

    first = np.searchsorted(t1, t_recv[0] - 0.01)
    k0 = min(range(first, first + 300), key=mismatch)
    assert mismatch(k0) < 1e-9, f"q_d is not the report's quintic from any start (best {mismatch(k0)} rad)"
    start_delay = t1[k0] - t_recv[0]
    assert -0.01 <= start_delay < 0.1, f"motion 1 started {start_delay * 1e3:.1f} ms after its receipt"
    inside = (t >= t1[k0]) & (t <= t1[k0] + rep.t_f)
    q_ref, _, _ = quintic(rep.q_di, rep.q_df, rep.t_f, t[inside] - t1[k0])
    assert np.all(np.abs(q[inside] - q_ref).max(axis=0) < 0.05)

    # Held at each goal (lockstep on one host): motion 1 is taken over one period after the
    # hold of --settle (0.5 s) at q_di, and the run is the recorded sample's (the same demo)
    # again, bit for bit (re-record bags/sample_demo.mcap when a change is meant to change the
    # run: bags/README.md).
    assert t1[k0] == pytest.approx(0.5 + 1e-3, abs=1e-9), f"motion 1 started at {t1[k0]} s"
    if law == "pd_gravity":
        from cea_arm_bag.compare import EXACT, compare_bags, report_lines

        sample = Path(__file__).resolve().parents[2] / "bags" / "sample_demo.mcap"
        same = compare_bags(sample, bags[0], params.joint_names, params.torque_limit, EXACT)
        assert same.agrees, "\n".join(report_lines(same, params.joint_names, "sample", "this run"))

    # Each joint move ends at its goal before the next motion starts.
    for k, goal in ((0, rep.q_df), (1, rep.q_i)):
        at = np.searchsorted(t, t_recv[k + 1]) - 1
        assert np.abs(q[at] - goal).max() < 1e-3, f"motion {k + 1} ended at {q[at]}, goal {goal}"

    # The line: from the tool position at q_i (doc/reference.md: (-0.1, -0.7, 0.3)) to the goal.
    a = tool_position(params, rep.q_i)
    np.testing.assert_allclose(a, rep.line_start, atol=1e-4)
    b = np.array([[m.point.x, m.point.y, m.point.z] for _, m in bag["/cartesian_goal"]])[-1]
    np.testing.assert_allclose(b, rep.line_end, atol=1e-12)
    line = (t >= t_recv[2]) & (t <= t_recv[2] + durations[2])
    x = tool_position(params, q[line])
    s = np.clip((x - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
    dist = np.linalg.norm(x - (a + s[:, None] * (b - a)), axis=1)
    assert dist.max() < PATH_THRESHOLD
    # The demo starts the segment at its plan's first point (the measured state when planned,
    # within ~1e-7 rad of q_i): the same error to well under a micrometre.
    assert dist.max() == pytest.approx(summary["path_error"], abs=1e-6)
    # The line never goes faster on average than the planner's speed (1 m/s), nor crawls.
    length = np.linalg.norm(b - a)
    assert length / rep.line_speed - 2e-3 <= durations[2] <= 2 * length / rep.line_speed
    assert np.linalg.norm(tool_position(params, q[-1]) - b) < 1e-3

    # The 3D view in the bag: the URDF once, and every marker frame where forward kinematics of
    # the recorded state of its stamp puts the links, the joints' axes and the tool.
    from cea_arm_bringup.arm_markers import installed_urdf

    (_, description), = bag["/robot_description"]
    assert description.data == installed_urdf().read_text()
    check_markers_against_states(params, bag["/arm_markers"], t, q)

    # The controller's state (JTC's controller_state), 50 Hz of simulated time: its feedback is
    # the recorded state of its stamp, its reference that state plus the recorded tracking error.
    t_err = sysh.joint_rows(bag["/tracking_error"])[0]
    controller_states = [m for _, m in bag["/cea_arm_controller/controller_state"]]
    assert len(controller_states) >= 0.9 * 50 * (t[-1] - t[0]), f"{len(controller_states)} controller states"
    checked = 0
    for m in controller_states[1::10]:
        stamp = sysh.stamp_s(m.header)
        i, k = np.searchsorted(t, stamp), np.searchsorted(t_err, stamp)
        if i < len(t) and t[i] == stamp and k < len(t_err) and t_err[k] == stamp:
            np.testing.assert_allclose(m.feedback.positions, q[i], rtol=0, atol=1e-12)
            np.testing.assert_allclose(m.reference.positions, q[i] + err[k], rtol=0, atol=1e-12)
            checked += 1
    assert checked >= 0.9 * len(controller_states[1::10]), f"{checked} controller states have their recorded state"

    # The verdicts: the report's tracking criterion on every joint, then the demo's exit status.
    max_err = np.abs(err).max(axis=0)
    assert np.all(max_err < 0.05), f"max tracking error per joint {max_err.round(4).tolist()} rad (report: < 0.05)"
    assert code == 0 and all(c["passed"] for c in summary["checks"]), \
        [c["name"] for c in summary["checks"] if not c["passed"]]

    # A passing run logs no error: neither the start-up nor the end (the simulator stopping
    # before the controller) is a fault, and lockstep has no deadline for the controller's
    # update times to miss (its /diagnostics report them without a level).
    logs = sorted((out_dir / "logs").glob("*.log"))
    assert {p.stem for p in logs} >= ({"sim", "controller", "planner", "recorder", "arm_markers"} if separate
                                      else {"controller+planner+sim", "recorder+arm_markers"}), logs
    assert ("started cea_arm_bringup container controller planner sim: cea_arm_controller, cea_arm_planner, "
            "cea_arm_sim in one process" in log) is not separate, log
    errors = [f"{p.name}: {line}" for p in logs for line in p.read_text().splitlines() if "[ERROR]" in line]
    errors += [f"demo: {line}" for line in log.splitlines() if "[ERROR]" in line]
    assert not errors, "ERROR lines in a passing run:\n" + "\n".join(errors)
    judged = [s.message for _, m in bag["/diagnostics"] for s in m.status
              if s.name.endswith("cea_arm_controller: control") and "update_time" in s.message]
    assert not judged, f"lockstep update times judged against a deadline: {judged[:3]}"


def check_markers_against_states(params, frames, t, q, atol=1e-9) -> None:
    """Every MarkerArray of ``frames`` ((log ns, message) from rosbags) against forward
    kinematics of the joint_states row (``t`` [s], ``q`` (N, 6)) of its stamp: the link
    strip's origins, the joint spheres, each axis arrow's start and direction, the tool."""
    assert len(frames) >= 30, f"only {len(frames)} arm_markers frames in the bag"
    row_of = {round(stamp * 1e9): k for k, stamp in enumerate(t)}
    stamps = set()
    for _, array in frames:
        by = {(m.ns, m.id): m for m in array.markers}
        ns = {round((m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)) for m in array.markers}
        assert len(ns) == 1 and all(m.header.frame_id == "base" for m in array.markers)
        stamp = ns.pop()
        assert stamp in row_of, f"a frame stamped {stamp} ns: no recorded joint_states of that stamp"
        stamps.add(stamp)
        g = link_frames(params, q[row_of[stamp]])
        origins = np.vstack([np.zeros(3), g[:, :3, 3]])
        pts = lambda m: np.array([[p.x, p.y, p.z] for p in m.points])           # noqa: E731
        np.testing.assert_allclose(pts(by["links", 0])[0::2], origins, atol=atol)
        np.testing.assert_allclose(pts(by["joints", 0]), origins[1:7], atol=atol)
        for i in range(6):
            start, end = pts(by["joint_axes", i])
            np.testing.assert_allclose(start, origins[i + 1], atol=atol)
            np.testing.assert_allclose((end - start) / np.linalg.norm(end - start), g[i, :3, 2], atol=atol)
        p = by["tool", 0].pose.position
        np.testing.assert_allclose([p.x, p.y, p.z], origins[-1], atol=atol)
    assert len(stamps) == len(frames), "two frames drew the same state"
    moved = np.ptp(q[[row_of[s] for s in stamps]], axis=0).max()
    assert moved > 0.5, f"the frames show the arm moving by {moved} rad only"


def _alive(pid: int) -> bool:
    """True if ``pid`` is a running (not zombie) process."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


@pytest.mark.slow
@pytest.mark.timeout(180)
# SIGINT here; SIGTERM goes to the same handler (test_demo_signals.py), so one run serves both.
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130)])
def test_demo_interrupted_ends_every_process(processes, tmp_path, sig, code):
    proc = processes.start("cea_arm_bringup", "demo", ["--bag-dir", str(tmp_path / "bags"), "--no-plots"])
    deadline = time.monotonic() + 120
    while "motion 1/3" not in proc.log_text():
        assert proc.running and time.monotonic() < deadline, proc.log_text()[-3000:]
        time.sleep(0.1)
    pids = [int(p) for p in re.findall(r"started \S+ \S+[: ].*?\(pid (\d+)", proc.log_text())]
    assert len(pids) == 2, proc.log_text()           # the containers: controller + planner + sim, recorder + markers
    assert all(_alive(pid) for pid in pids)
    proc.popen.send_signal(sig)
    assert proc.popen.wait(timeout=60) == code, proc.log_text()[-3000:]
    assert "every process it started has been ended" in proc.log_text()
    assert not [pid for pid in pids if _alive(pid)], "processes left running after the demo was interrupted"

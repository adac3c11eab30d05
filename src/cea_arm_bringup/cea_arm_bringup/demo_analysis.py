"""The demo's verdicts, computed from a recorded run (an MCAP bag) and the arm's model.

``read_run(bag)`` reads the topics the verdicts need (``joint_states``,
``tracking_error``, the plans, ``cartesian_goal`` of one namespace) with the
bag tool's reader (``cea_arm_bag``); ``evaluate(run, params)`` turns them
into a ``Summary``: per-joint maxima, the Cartesian path error during the line, and a
list of ``Check`` verdicts with their thresholds; ``judge`` does both and adds the verdicts
``bag check`` gives the same bag. ``write_figures`` and ``summary_record`` make the run's
plots, animation and ``summary.json``. The checks on the run's data (tracking
error, torques, gaps) are ``cea_arm_bag.run_check``'s, the ones ``bag check`` makes; the
scenario's own expectations (three motions, their end errors, the line) are here. Times
[s] are ROS time (the simulator's clock), angles [rad], torques [N·m], positions [m] in
frame 0.

Thresholds (``Thresholds``), chosen before any run and documented in doc/demo.md:

* tracking error <= 0.05 rad on every joint: the report's own criterion for Q20
  (``cea_arm_model.TRACKING_TOLERANCE``);
* peak torque below the joint torque limit tau_max·r_red: a torque at the limit means
  the simulator saturated the command, i.e. the plan or the loop asked for more than
  the drives have;
* Cartesian path error during the line < 5 mm: the planner's plan is within 0.1 mm of
  the segment; the executed path adds the controller's tracking error mapped through the
  Jacobian, |dx| <= sigma_max(Jv)·|e_q|, with sigma_max(Jv) < 1 m/rad along the line
  (0.74 at q_i, 0.93 at q_f). 5 mm therefore allows joint errors of about 5 mrad while
  moving at 1 m/s, a tenth of the joint criterion, and is five times the report's IK
  tolerance (1 mm);
* end of each motion: every joint within 1e-3 rad of its goal (about 1 mm at the tool
  for the arm's ~1 m reach) and the tool within 1 mm of the Cartesian target (the
  report's IK tolerance), after the settling time the demo waits;
* every joint inside [q_min, q_max] (no hard-stop contact);
* no gap in the recorded ``joint_states`` stream longer than 1.5 publish periods.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cea_arm_bag.run_check import Check, check_applied_torques, check_gaps, check_tracking, peak_per_joint
from cea_arm_model import TRACKING_TOLERANCE, ArmParams, jacobian, tool_position
from cea_arm_model.cartesian import segment_distance

TOPICS = ("joint_states", "tracking_error", "cartesian_goal")


class BagReadError(RuntimeError):
    """The bag cannot be read or lacks a topic the verdicts need."""


@dataclass(frozen=True)
class Thresholds:
    """The demo's pass criteria (see the module docstring for the reasons)."""

    tracking_error: float = TRACKING_TOLERANCE  # rad, per joint, whole run
    path_error: float = 5e-3  # m, during the Cartesian line
    final_joint_error: float = 1e-3  # rad, end of each joint move
    final_tool_error: float = 1e-3  # m, end of the line
    gap_periods: float = 1.5  # largest joint_states gap, in publish periods
    limit_excursion: float = 1e-9  # rad past q_min/q_max (q_i itself sits on joint 5's lower limit)


@dataclass
class Run:
    """The recorded run, as arrays ordered by stamp; joint order joint1..joint6."""

    t: np.ndarray  # (N,) joint_states stamps [s]
    q: np.ndarray  # (N, 6) [rad]
    qdot: np.ndarray  # (N, 6) [rad/s]
    effort: np.ndarray  # (N, 6) applied torque [N·m]
    t_error: np.ndarray  # (M,) tracking_error stamps [s]
    error: np.ndarray  # (M, 6) q_d - q [rad]
    trajectories: list  # [cea_arm_bag.run_data.RecordedMotion], in receive order
    cartesian_goals: list  # [(3,) ndarray] [m]
    streams: dict = field(default_factory=dict)  # cea_arm_bag.run_data.load_run's JointStreams (for plot_run)


@dataclass
class Summary:
    """Everything the demo prints, and its verdicts."""

    max_tracking_error: np.ndarray  # (6,) [rad]
    peak_torque: np.ndarray  # (6,) [N·m]
    torque_limit: np.ndarray  # (6,) [N·m]
    path_error: float  # max distance of the tool to the segment during the line [m]
    path_error_bound: float  # plan tolerance + sigma_max(Jv)·|e_q| over the line [m]
    sim_duration: float  # [s]
    motion_errors: list = field(default_factory=list)  # per motion: max |q_d - q| (6,) [rad], start to next start
    checks: list = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return bool(self.checks) and all(c.passed for c in self.checks)


def read_run(bag: str | Path, joint_names, namespace: str = "/") -> Run:
    """Read the verdicts' topics of ``<namespace>/...`` from ``bag`` with the project's bag reader."""
    from cea_arm_bag.errors import BagError
    from cea_arm_bag.reader import BagReader
    from cea_arm_bag.run_data import load_plans, load_run, stream_topic

    try:
        with BagReader(bag) as reader:
            topics = {name: stream_topic(reader, name, namespace) for name in TOPICS}
            missing = [name for name in ("joint_states", "tracking_error") if topics[name] is None]
            if missing:
                raise BagReadError(f"{bag}: no {', '.join(missing)} topic under namespace '{namespace}'")
            streams = load_run(reader, joint_names, namespace)
            js, te = streams["joint_states"], streams["tracking_error"]
            try:
                trajs = load_plans(reader, joint_names, namespace)
            except BagError as err:  # it names the topic, not the bag
                raise BagReadError(f"{bag}: {err}") from err
            goals = []
            if topics["cartesian_goal"] is not None:
                goals = [np.array([m.point.x, m.point.y, m.point.z])
                         for _, m in reader.deserialized(topics["cartesian_goal"])]
    except BagError as err:
        raise BagReadError(str(err)) from err
    if not len(js.t):
        raise BagReadError(f"{bag}: no joint_states messages")
    js_order, te_order = np.argsort(js.t, kind="stable"), np.argsort(te.t, kind="stable")
    return Run(
        t=js.t[js_order], q=js.position[js_order], qdot=js.velocity[js_order], effort=js.effort[js_order],
        t_error=te.t[te_order], error=te.position[te_order],
        trajectories=trajs, cartesian_goals=goals, streams=streams,
    )


def _window(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    return (t >= t0) & (t <= t1)


def evaluate(run: Run, params: ArmParams, thresholds: Thresholds = Thresholds(),
             plan_tolerance: float = 1e-4) -> Summary:
    """The demo's summary and verdicts for the scenario's run (two joint moves, then a line).

    The motions are the recorded plans in order; the last one is
    the Cartesian line, from the tool position at its first point to the last recorded
    ``cartesian_goal``. ``plan_tolerance`` [m]: the planner's own path tolerance.
    """
    names = params.joint_names
    max_err = peak_per_joint(run.error) if len(run.error) else np.full(6, np.nan)
    peak = peak_per_joint(run.effort)
    limit = np.asarray(params.torque_limit, dtype=float)
    checks = check_tracking(run.error, names, thresholds.tracking_error, name="{joint} tracking error")
    checks += check_applied_torques(run.effort, names, limit, name="{joint} peak torque", saturation_fails=True)
    outside = np.maximum(np.asarray(params.q_min) - run.q, run.q - np.asarray(params.q_max)).max()
    checks.append(Check("joint limits (largest excursion past a limit)", float(max(outside, 0.0)),
                        thresholds.limit_excursion, bool(outside <= thresholds.limit_excursion), "rad"))
    dt = np.diff(run.t)
    period = float(np.median(dt)) if len(dt) else np.nan
    checks.append(check_gaps(run.t, period, "largest joint_states gap", tolerance=thresholds.gap_periods - 1.0,
                             allow_repeats=True))

    path_error = np.nan
    bound = np.nan
    motion_errors = []
    trajs = run.trajectories
    checks.append(Check("trajectories executed", float(len(trajs)), 3.0, len(trajs) == 3, ""))
    if len(trajs) == 3 and run.cartesian_goals:
        ends = [tr.t_receive + tr.duration for tr in trajs]
        next_starts = [trajs[1].t_receive, trajs[2].t_receive, run.t[-1]]
        # Joint moves: position at the moment the next motion starts.
        for k in range(2):
            at = int(np.searchsorted(run.t, next_starts[k], side="right")) - 1
            err = float(np.max(np.abs(run.q[max(at, 0)] - trajs[k].positions[-1])))
            checks.append(Check(f"motion {k + 1} end error (max over joints)", err,
                                thresholds.final_joint_error, err < thresholds.final_joint_error, "rad"))
        for k in range(3):
            w = _window(run.t_error, trajs[k].t_receive, next_starts[k])
            motion_errors.append(np.abs(run.error[w]).max(axis=0) if w.any() else np.full(6, np.nan))
        line = trajs[2]
        a = tool_position(params, line.positions[0])
        b = run.cartesian_goals[-1]
        inside = _window(run.t, line.t_receive, ends[2])
        if inside.any():
            x = tool_position(params, run.q[inside])
            path_error = float(segment_distance(x, a, b).max())
            e_in = _window(run.t_error, line.t_receive, ends[2])
            if e_in.any():
                q_e = run.q[np.clip(np.searchsorted(run.t, run.t_error[e_in]), 0, len(run.t) - 1)]
                sigma = np.linalg.svd(jacobian(params, q_e)[:, :3, :], compute_uv=False)[:, 0]
                bound = float(plan_tolerance + np.max(sigma * np.linalg.norm(run.error[e_in], axis=1)))
        checks.append(Check("Cartesian path error during the line", path_error, thresholds.path_error,
                            bool(path_error < thresholds.path_error), "m"))
        final_tool = float(np.linalg.norm(tool_position(params, run.q[-1]) - b))
        checks.append(Check("tool end error at the Cartesian target", final_tool, thresholds.final_tool_error,
                            final_tool < thresholds.final_tool_error, "m"))
    return Summary(max_tracking_error=max_err, peak_torque=peak, torque_limit=limit, path_error=path_error,
                   path_error_bound=bound, sim_duration=float(run.t[-1] - run.t[0]),
                   motion_errors=motion_errors, checks=checks)


def format_summary(summary: Summary, sim_duration: float, wall_duration: float) -> str:
    """The summary table and verdicts as text; durations [s] of the scenario, simulated and wall."""
    lines = ["", "joint   max tracking error [rad]   peak torque [N·m] / limit"]
    for j in range(6):
        lines.append(f"joint{j + 1}   {summary.max_tracking_error[j]:>24.5f}   "
                     f"{summary.peak_torque[j]:>9.1f} / {summary.torque_limit[j]:.0f}")
    for k, e in enumerate(summary.motion_errors, 1):
        lines.append(f"motion {k} max tracking error per joint [rad]: " + " ".join(f"{v:.4f}" for v in e))
    lines.append(f"Cartesian path error during the line: {summary.path_error * 1e3:.3f} mm "
                 f"(plan tolerance + sigma_max(Jv)·|e_q| = {summary.path_error_bound * 1e3:.3f} mm)")
    ratio = sim_duration / wall_duration if wall_duration > 0 else float("nan")
    lines.append(f"scenario: simulated {sim_duration:.3f} s, wall {wall_duration:.3f} s, "
                 f"simulated/wall = {ratio:.3f} (whole bag: {summary.sim_duration:.3f} s simulated)")
    lines.append("")
    for c in summary.checks:
        lines.append(f"[{'PASS' if c.passed else 'FAIL'}] {c.name}: {c.value:.6g} {c.unit} "
                     f"(threshold {c.threshold:.6g} {c.unit})")
    return "\n".join(lines)


#: Frames per second of the demo's animation: 10 keeps its CPU time near that of the run itself.
ANIMATION_FPS = 10.0


def judge(bag: Path, params: ArmParams, namespace: str = "/") -> tuple[Run, Summary]:
    """The run in ``bag`` and its summary: the scenario's verdicts (``evaluate``) and those
    ``bag check`` gives the same bag (``bag_verdicts``)."""
    run = read_run(bag, params.joint_names, namespace)
    summary = evaluate(run, params)
    summary.checks.extend(bag_verdicts(run, params))
    return run, summary


def bag_verdicts(run: Run, params: ArmParams) -> list:
    """The verdicts ``bag check`` gives the run's bag (``cea_arm_bag.run_check.bag_checks`` with its
    defaults: the report's tracking tolerance, the control period), named ``bag check: ...``."""
    import dataclasses

    from cea_arm_bag.run_check import bag_checks
    from cea_arm_model import CONTROL_PERIOD

    return [dataclasses.replace(c, name=f"bag check: {c.name}")
            for c in bag_checks(run.streams, params.joint_names, params.torque_limit, TRACKING_TOLERANCE,
                                CONTROL_PERIOD)]


def write_figures(run: Run, bag: Path, folder: Path, params: ArmParams, namespace: str, progress) -> list:
    """The run's plots (``bag plot``'s ``cea_arm_bag.run_plot``) and animation (``bag animate``,
    ``folder/animation.gif`` at ANIMATION_FPS) in ``folder``; the files written (as strings).
    A failure of either is one line on stderr: it must not hide the verdicts."""
    import sys

    from cea_arm_bag.animate import animate_bag
    from cea_arm_bag.run_plot import plot_run

    files = []
    try:
        files = [str(p) for p in plot_run(run.streams, params, folder)]
        progress(f"plots written to {folder} ({len(files)} files)")
    except Exception as err:  # noqa: BLE001 (any failure of the plots is reported, then the verdicts)
        print(f"demo: could not write the plots: {type(err).__name__}: {err}", file=sys.stderr, flush=True)
    try:
        gif = folder / "animation.gif"
        files += [str(p) for p in animate_bag(bag, params, gif, namespace=namespace, fps=ANIMATION_FPS)]
        progress(f"animation written to {gif}")
    except Exception as err:  # noqa: BLE001 (likewise)
        print(f"demo: could not write the animation: {type(err).__name__}: {err}", file=sys.stderr, flush=True)
    return files


def summary_record(summary: Summary, run_facts: dict, scenario_sim: float, scenario_wall: float,
                   wall_total: float, plots: list) -> dict:
    """``summary.json``: ``run_facts`` (bag, part, mode, domain, law, payload), every number of the
    summary, the scenario's simulated and wall durations [s], the plots, each check."""
    return {
        **run_facts, "passed": summary.passed,
        "max_tracking_error": summary.max_tracking_error.tolist(), "peak_torque": summary.peak_torque.tolist(),
        "torque_limit": summary.torque_limit.tolist(), "path_error": summary.path_error,
        "path_error_bound": summary.path_error_bound,
        "motion_tracking_errors": [e.tolist() for e in summary.motion_errors], "sim_duration_bag": summary.sim_duration,
        "scenario_sim_duration": scenario_sim, "scenario_wall_duration": scenario_wall,
        "sim_wall_ratio": scenario_sim / scenario_wall, "wall_total": wall_total, "plots": plots,
        "checks": [vars(c) for c in summary.checks],
    }

"""``reproduce``: every numbered result of the tutorial report (Q4-Q20), recomputed live.

Prints one table (item, the report's value, the project's value, a note where they
differ and why) and writes the figures a reader of the report looks for as PNG files
into a folder it names (default ``./reproduce_out``)::

    reproduce [--out DIR] [--fine-grid 7] [--no-figures]

The report's inputs come from the ``[report.*]`` tables of the parameter file
(``load_report_scenario``); the "report" column is the text the report prints.
Progress of the long steps goes to stderr, the table to stdout.
"""

from __future__ import annotations

import argparse
import functools
import sys
import tempfile
import textwrap
import time
from dataclasses import dataclass, field
from decimal import ROUND_HALF_UP, Decimal
from pathlib import Path

import numpy as np

from cea_arm_model.bounds import grid_bounds, refine_bounds
from cea_arm_model.cartesian import DEFAULT_ALPHA, limit_margins, plan_cartesian_line, segment_distance
from cea_arm_model.constants import CONTROL_PERIOD, TRACKING_TOLERANCE
from cea_arm_model.control_design import design_pd_gains, stability_report
from cea_arm_model.dynamics import forward_dynamics, gravity_torque, inertia_matrix, inverse_dynamics
from cea_arm_model.inverse_kinematics import solve_ik_position
from cea_arm_model.kinematics import (
    com_jacobians,
    com_positions_from_frames,
    forward_kinematics,
    jacobian,
    link_frames,
    rotation_to_axis_angle,
    tool_position,
    velocity_manipulability,
)
from cea_arm_model.params import ArmParams, load_params
from cea_arm_model.trajectory import check_torques, minimum_time, minimum_time_per_joint, quintic

from .open_loop import open_loop_with_alpha, plan_line_open_loop
from .scenario import ReportScenario, load_report_scenario
from .tracking import simulate_tracking

#: Q11: null-space gains [rad^2/s] of the report's open-loop method beyond its alpha = 1,
#: to check its claim that a larger alpha pushes the joints past their limits again.
OPEN_LOOP_ALPHAS = (2.0, 5.0, 10.0)
#: Q11 closed loop: "after the start" [s], as in the alpha sweep of
#: ``bench/bench_cartesian_line.py --sweep`` (joint 5 starts on its lower limit at q_i).
MARGIN_AFTER = 0.2
#: Q20: RK4 steps [s] (whole divisors of the 1 ms period, one to 20 per period) over which
#: the report's gains at 1 ms are simulated: their saturated joint 6 makes the error
#: depend on the step, so it is given as a range.
PHYSICS_STEPS = (1e-3, 5e-4, 2.5e-4, 2e-4, 1e-4, 5e-5)
#: Widths of the table's columns (question, item, report, project, note); longer cells wrap.
COLUMN_WIDTHS = (3, 50, 44, 52, 60)
_FIELDS = ("question", "item", "report", "project", "note")


@dataclass(frozen=True)
class Row:
    """One line of the table: question, item, the report's text, the project's value, a note."""

    question: str
    item: str
    report: str
    project: str
    note: str = ""


@dataclass
class Reproduction:
    """All rows plus the computed data the figures draw (keys documented in ``compute``)."""

    rows: list = field(default_factory=list)
    data: dict = field(default_factory=dict)

    def add(self, question, item, report, project, note=""):
        self.rows.append(Row(question, item, report, project, note))


def _vec(v, digits: int = 4) -> str:
    vals = np.asarray(v, dtype=float).ravel() + 0.0  # + 0.0: no "-0.0000"
    return "(" + ", ".join(f"{x:.{digits}f}" for x in np.where(np.abs(vals) < 0.5 * 10.0**-digits, 0.0, vals)) + ")"


def _fixed(x: float, digits: int) -> str:
    """x with ``digits`` decimals, rounding its shortest decimal form half up, so that
    134.8875 and 134.88750000000002 (the same maximum found from two grids) print alike."""
    return str(Decimal(repr(float(x))).quantize(Decimal(1).scaleb(-digits), rounding=ROUND_HALF_UP))


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def _joints(indices) -> str:
    """'joint 5', 'joints 1, 2, 3 and 5' for 0-based indices."""
    names = [str(int(j) + 1) for j in indices]
    if len(names) == 1:
        return f"joint {names[0]}"
    return f"joints {', '.join(names[:-1])} and {names[-1]}"


def coinciding_joints(curves: np.ndarray, *, rtol: float = 1e-9) -> list:
    """Groups (lists of 0-based joints, two or more) whose columns of curves (M, 6) are equal."""
    scale = max(float(np.abs(curves).max()), 1.0)
    groups, seen = [], set()
    for j in range(curves.shape[1]):
        if j in seen:
            continue
        same = [k for k in range(j, curves.shape[1])
                if np.allclose(curves[:, k], curves[:, j], rtol=0.0, atol=rtol * scale)]
        seen.update(same)
        if len(same) > 1:
            groups.append(same)
    return groups


def _log(message: str) -> None:
    print(f"[reproduce] {message}", file=sys.stderr, flush=True)


# ----------------------------------------------------------------------------- Q4-Q7
def _geometry(rep: Reproduction, params: ArmParams, sc: ReportScenario) -> None:
    for name, q, rep_p, rep_n in (("q_i", sc.q_i, "(-0.1, -0.7, 0.3)", "(-0.5774, -0.5774, 0.5774), 2.0944"),
                                  ("q_f", sc.q_f, "(0.6364, -0.1, 1.1364)", "(0.2811, 0.6786, -0.6786), 2.5936")):
        g = forward_kinematics(params, q)
        n, phi = rotation_to_axis_angle(g[:3, :3])
        rep.add("Q4", f"p_0E({name}) [m]", rep_p, _vec(g[:3, 3]))
        rep.add("Q4", f"axis n({name}), angle phi [rad]", rep_n, f"{_vec(n)}, {float(phi):.4f}")
        rep.data[f"pose_{name}"] = (np.array(q), g, n, float(phi))
    r_i = forward_kinematics(params, sc.q_i)[:3, :3]
    rep.add("Q5", "R_0E(q_i)", "[[0,0,-1],[1,0,0],[0,-1,0]]",
            "[" + ",".join("[" + ",".join(f"{v:.0f}" if abs(v) > 1e-9 else "0" for v in row) + "]" for row in r_i) + "]",
            "figures pose_q_i.png, pose_q_f.png")
    for name, q, report in (("q_i", sc.q_i, "(0.35, -0.1, 0.6, 0, -1, 0)"),
                            ("q_f", sc.q_f, "(-0.5510, 0.3182, 0.4596, 1.0607, 0, 0.146)")):
        rep.add("Q6", f"twist at {name} for qdot", report, _vec(jacobian(params, q) @ sc.qdot),
                "report rounds the last to 0.146" if name == "q_f" else "")
    for name, q, u1, w in (("q_i", sc.q_i, "(0.3660, -0.3263, 0.8715)", "0.5212"),
                           ("q_f", sc.q_f, "(-0.7114, -0.0975, 0.6959)", "0.9324")):
        m = velocity_manipulability(params, q)
        rep.data[f"ellipsoid_{name}"] = (np.array(q), m)
        rep.add("Q7", f"U1({name})", u1, _vec(m.axes[:, 0]), "sign of a singular vector is free")
        rep.add("Q7", f"singular values of Jv({name}) [m/s per rad/s]", "-", _vec(m.singular_values),
                f"semi-axes of figure ellipsoid_{name}.png")
        s = m.singular_values
        rep.add("Q7", f"manipulability W({name})", w, f"{m.w:.4f}",
                f"report printed {'s1*s2' if name == 'q_i' else 's1'} = "
                f"{(s[0] * s[1] if name == 'q_i' else s[0]):.4f} (loop stopped early); w = s1 s2 s3")
    wi, wf = rep.data["ellipsoid_q_i"][1].w, rep.data["ellipsoid_q_f"][1].w
    rep.add("Q7", "larger manipulability", "q_f", "q_i" if wi > wf else "q_f",
            "the volume measure w ranks q_i first" if wi > wf else "")


# ----------------------------------------------------------------------------- Q8
def _inverse_geometry(rep: Reproduction, params: ArmParams, sc: ReportScenario) -> None:
    reported = {(1, "newton"): ("0.2823", "7.2524"), (1, "gradient"): ("0.9967", "7.3955"),
                (2, "newton"): ("0.1568", "3.4254"), (2, "gradient"): ("12.87", "15.060")}
    for case in (1, 2):
        x_des, q0 = sc.ik_x_des[case - 1], sc.ik_q0[case - 1]
        for method in ("newton", "gradient"):
            kw = dict(method=method, tol=sc.ik_tol, max_iter=sc.ik_max_iter, step=sc.ik_gradient_step)
            res = solve_ik_position(params, x_des, q0, **kw)
            times = []
            for _ in range(20):
                t0 = time.perf_counter()
                solve_ik_position(params, x_des, q0, **kw)
                times.append(time.perf_counter() - t0)
            err, ms = reported[(case, method)]
            label = "Newton-Raphson" if method == "newton" else f"gradient (step {sc.ik_gradient_step:g})"
            note = _plural(res.iterations, "iteration") + ("" if res.converged else f", not converged: {res.reason}")
            if res.outside_limits:
                note += f"; solution outside the joint limits: {res.outside_limits}"
            if res.outside_reach:
                note += f"; {res.outside_reach}"
            rep.add("Q8", f"case {case} {label} error [mm]", err, f"{res.error * 1e3:.4f}", note)
            rep.add("Q8", f"case {case} {label} time [ms]", ms, f"{np.median(times) * 1e3:.4f}",
                    "MATLAB vs this machine: a benchmark, not a result")


# ----------------------------------------------------------------------------- Q9-Q11
def _lines(rep: Reproduction, params: ArmParams, sc: ReportScenario) -> None:
    _log("Q9-Q11: the report's line (IK per sample, open loop) and the closed-loop plan")
    kw = dict(speed=sc.line_speed, sample_period=sc.line_sample_period)
    open_loop = plan_line_open_loop(params, sc.line_start, sc.line_end, sc.q_i, alpha=sc.line_alpha_report,
                                    ik_tol=sc.ik_tol, **kw)
    closed = plan_cartesian_line(params, sc.line_end, sc.q_i, alpha=DEFAULT_ALPHA, **kw)
    rep.data["open_loop"], rep.data["closed_loop"] = open_loop, closed
    length = float(np.linalg.norm(sc.line_end - sc.line_start))
    rep.add("Q9", "line length [m], samples", "-", f"{length:.4f}, {open_loop.t.size}",
            f"at {sc.line_speed:g} m/s every {sc.line_sample_period * 1e3:g} ms; figure line_q9.png")
    x_ik = tool_position(params, open_loop.q_ik)
    rep.data["x_ik"] = x_ik
    rep.add("Q9", "IK path: max distance from the line [mm]", "straight line",
            f"{segment_distance(x_ik, sc.line_start, sc.line_end).max() * 1e3:.3f}", f"Newton to {sc.ik_tol * 1e3:g} mm")
    q5_min = float(open_loop.q_ik[:, 4].min())
    rep.add("Q10", "joint 5 minimum along the line [rad]", '"slightly exceeds" -pi/2',
            f"{q5_min:.4f} ({params.q_min[4] - q5_min:.2f} rad past)", "figure joints_q10.png")
    margins = limit_margins(params, open_loop.q)
    rep.add("Q11", f"report's open loop, alpha = {sc.line_alpha_report:g}: joint 5 past its limit [rad]",
            '"q5 repelled"', f"{max(0.0, -float(margins[:, 4].min())):.4f}",
            "J and grad H taken along the unconstrained q_d,k, integrated open loop")
    rep.add("Q11", "report's open loop: max path error [mm]", "-", f"{open_loop.max_path_error * 1e3:.1f}",
            "the integrated q drifts off the line")
    sweep = {}
    for alpha in OPEN_LOOP_ALPHAS:
        line = open_loop_with_alpha(params, open_loop, alpha)
        sweep[alpha] = line
        m = limit_margins(params, line.q)
        k, j = np.unravel_index(int(np.argmin(m)), m.shape)
        excursion = max(0.0, -float(m[k, j]))
        out_end = np.flatnonzero(m[-1] < 0)
        if out_end.size:
            note = (f"{_joints(out_end)} {'ends' if out_end.size == 1 else 'end'} outside the limits (by "
                    f"{', '.join(f'{-m[-1, i]:.3f}' for i in out_end)} rad)")
        elif excursion > 0:
            note = f"{_joints([j])} leaves its limits on the way, back inside at the end"
        else:
            note = "every joint inside its limits; the drift grows with alpha"
        rep.add("Q11", f"report's open loop, alpha = {alpha:g}: limit excursion [rad], drift [mm]",
                '"past their limits again"',
                f"{excursion:.4f}{f' (joint {j + 1})' if excursion > 0 else ''}, {line.max_path_error * 1e3:.1f}",
                note)
    rep.data["open_loop_sweep"] = sweep
    cm = limit_margins(params, closed.q)
    late = closed.t > MARGIN_AFTER
    k, j = np.unravel_index(int(np.argmin(cm[late])), cm[late].shape)
    after_first = cm[1:].min() if closed.t.size > 1 else float("nan")
    start_on = np.flatnonzero(np.isclose(cm[0], 0.0, atol=1e-12))
    if closed.limit_margin >= 0:
        note = (f"every joint inside its limits; for t > 0 all strictly (smallest {after_first:.4f} rad at "
                f"t = {closed.t[1] * 1e3:g} ms)" + (f": {_joints(start_on)} starts on its limit at q_i"
                                                    if start_on.size else ""))
    else:
        note = closed.reason
    rep.add("Q11", f"closed-loop IK, alpha = {DEFAULT_ALPHA:g}: smallest limit margin after {MARGIN_AFTER:g} s [rad]",
            "-", f"{cm[late][k, j]:.4f} (joint {j + 1})", note)
    refined = (f"refined per sample ({_plural(closed.refine_iterations, 'Newton correction')}); "
               if closed.refine_iterations else "")
    rep.add("Q11", "closed-loop IK: max path error [mm]", "-", f"{closed.max_path_error * 1e3:.4f}",
            f"{refined}a {closed.duration:.3f} s line; figure joints_q11.png")


# ----------------------------------------------------------------------------- Q12-Q17
def _dynamics(rep: Reproduction, params: ArmParams, sc: ReportScenario, fine_grid: int) -> None:
    rng = np.random.default_rng(0)
    q = rng.uniform(params.q_min, params.q_max)
    qd, qdd = rng.normal(size=6), rng.normal(size=6)
    jv, _ = com_jacobians(params, q)
    h = 1e-6
    fd = np.stack([(com_positions_from_frames(params, link_frames(params, q + h * e)[None])[0]
                    - com_positions_from_frames(params, link_frames(params, q - h * e)[None])[0]) / (2 * h)
                   for e in np.eye(6)], axis=-1)  # (6 bodies, 3, 6 joints)
    rep.add("Q12", "centre-of-mass Jacobians vs finite differences", "(method only)",
            f"max |diff| {np.abs(jv - fd).max():.1e}", "random q, seed 0")
    a = inertia_matrix(params, sc.q_di)
    rep.add("Q13", "diag A(q_di) [kg m^2]", "(method only)", _vec(a.diagonal()),
            f"symmetric, min eigenvalue {np.linalg.eigvalsh(a)[0]:.4f} > 0; with rotor inertia")

    _log(f"Q14/Q16: bounds on the {sc.grid_report}^6 and {fine_grid}^6 grids, then local refinement")
    coarse = grid_bounds(params, sc.grid_report)
    fine = grid_bounds(params, fine_grid)
    refined = refine_bounds(params, fine)
    rep.data["bounds"] = (coarse, fine, refined)
    g4, g7 = f"{sc.grid_report}^6", f"{fine_grid}^6"
    rep.add("Q14", f"mu1 [kg m^2], grid {g4} = {coarse.n_points}", "0.0577", _fixed(coarse.mu1, 4),
            "the report's numbers come from this grid")
    rep.add("Q14", f"mu1, grid {g7} = {fine.n_points}", "0.0577 (claims 117,649 points)", _fixed(fine.mu1, 4),
            f"refined by L-BFGS-B: {_fixed(refined.mu1, 4)}")
    rep.add("Q14", f"mu2 [kg m^2], grid {g4} / {g7}", "10.1986", f"{_fixed(coarse.mu2, 4)} / {_fixed(fine.mu2, 4)}",
            f"refined: {_fixed(refined.mu2, 4)}")
    g_err = np.abs(gravity_torque(params, q) - inverse_dynamics(params, q, np.zeros(6), np.zeros(6))).max()
    rep.add("Q15", "G(q) vs Newton-Euler ID(q, 0, 0)", "(method only)", f"max |diff| {g_err:.1e} N m",
            "random q, seed 0")
    rep.add("Q16", f"max ||G||_1 [N m], grid {g4}", "116.816", _fixed(coarse.max_gravity_l1, 3),
            "the report's number comes from this grid")
    rep.add("Q16", f"max ||G||_1, grid {g7}", "116.816 (claims 117,649 points)", _fixed(fine.max_gravity_l1, 3),
            f"a grid gives a lower bound; refined: {_fixed(refined.max_gravity_l1, 3)}")
    tau = inverse_dynamics(params, q, qd, qdd) + params.viscous_friction * qd
    fd_err = np.abs(forward_dynamics(params, q, qd, tau) - qdd).max()
    rep.add("Q17", "forward dynamics inverts inverse dynamics", "(Simulink model)", f"max |diff| {fd_err:.1e} rad/s^2",
            "random state, seed 0; simulated with the model's RK4")


# ----------------------------------------------------------------------------- Q18-Q19
def _trajectory(rep: Reproduction, params: ArmParams, sc: ReportScenario) -> None:
    coarse = rep.data["bounds"][0]
    per_joint = minimum_time_per_joint(params, sc.q_di, sc.q_df, coarse.mu2)
    rep.add("Q18", "minimum time t_f [s]", "0.4102", f"{minimum_time(params, sc.q_di, sc.q_df, coarse.mu2):.4f}",
            "t_fj = sqrt(10|D_j| / (sqrt(3) k_aj)): the report prints it without the root")
    rep.add("Q18", "t_fj per joint [s]", "-", _vec(per_joint), "joints 4-6 bind")
    t = np.arange(0.0, sc.t_f + 1e-12, 1e-3)
    q, qd, qdd = quintic(sc.q_di, sc.q_df, sc.t_f, t)
    rep.data["quintic"] = (t, q, qd, qdd)
    check = check_torques(params, q, qd, qdd)
    same = {name: coinciding_joints(v) for name, v in (("q", q), ("qdot", qd), ("qddot", qdd))}
    rep.data["quintic_coinciding"] = same
    by_group = {}
    for name, groups in same.items():
        for g in groups:
            by_group.setdefault(tuple(g), []).append(name)
    overlap = ", ".join(f"{'all six joints' if len(g) == q.shape[1] else _joints(g)} coincide in "
                        f"{' and '.join(names)}" for g, names in by_group.items())
    rep.add("Q19", f"quintic, t_f = {sc.t_f:g} s: peak |qdot| [rad/s], |qddot| [rad/s^2]", "(figure)",
            f"{np.abs(qd).max():.4f}, {np.abs(qdd).max():.3f}",
            "figure quintic_q19.png" + (f" ({overlap}: one curve each)" if overlap else ""))
    rep.add("Q19", "torque the quintic needs (ID + friction), peak [N m]", "-", _vec(check.peak, 0),
            "inside the limits" if check.ok else "EXCEEDS a limit")


# ----------------------------------------------------------------------------- Q20
def _control(rep: Reproduction, params: ArmParams, sc: ReportScenario) -> None:
    ref = functools.partial(quintic, sc.q_di, sc.q_df, sc.t_f)
    _log("Q20: tracking at 0.1 ms and 1 ms with the report's gains, and with gains designed for 1 ms")
    run = functools.partial(simulate_tracking, params, ref, t_final=sc.t_f, physics_step=sc.control_loop_period)
    fast = run(sc.kp, sc.kd, control_period=sc.control_loop_period)
    slow = run(sc.kp, sc.kd, control_period=CONTROL_PERIOD)
    gains = design_pd_gains(params, CONTROL_PERIOD)
    designed = run(gains.kp, gains.kd, control_period=CONTROL_PERIOD)
    rep.data["tracking"] = {"report_0.1ms": fast, "report_1ms": slow, "designed_1ms": designed}
    rep.data["gains"] = gains
    j = fast.worst_joint
    rep.add("Q20", f"report gains, {sc.control_loop_period * 1e3:g} ms loop: max error [rad]",
            f"< {TRACKING_TOLERANCE:g}",
            f"{fast.max_abs_error[j]:.4f} (joint {j + 1})", f"simulated to t_f = {sc.t_f:g} s, RK4 at 0.1 ms")
    rep.add("Q20", "report gains, 0.1 ms loop: peak |torque| [N m]", "inside (500, 500, 500, 350, 350, 350)",
            _vec(fast.peak_torque, 0), "figure tracking_report_0.1ms.png")
    j = slow.worst_joint
    steps = {h: slow if h == sc.control_loop_period else
             simulate_tracking(params, ref, sc.kp, sc.kd, t_final=sc.t_f, physics_step=h, control_period=CONTROL_PERIOD)
             for h in PHYSICS_STEPS}
    rep.data["report_1ms_steps"] = steps
    worst = sorted({r.worst_joint for r in steps.values()})
    errors = [r.max_abs_error.max() for r in steps.values()]
    sat = sorted({int(r.updates_saturated[j]) for r in steps.values()})
    sat_text = f"{sat[0]}" if len(sat) == 1 else f"{sat[0]}-{sat[-1]}"
    rep.add("Q20", "report gains, 1 ms loop (torque held): max error [rad]", "-",
            f"{_fixed(min(errors), 3)}-{_fixed(max(errors), 3)} ({_joints(worst)})",
            f"over RK4 steps of {', '.join(f'{h * 1e3:g}' for h in PHYSICS_STEPS)} ms (saturated: the error depends on "
            f"the step); joint {j + 1} torque saturated on {sat_text} of {slow.n_updates} updates: not acceptable; "
            f"figure tracking_report_1ms.png (RK4 at {sc.control_loop_period * 1e3:g} ms)")
    stab_report = stability_report(params, sc.kp, sc.kd, CONTROL_PERIOD)
    bad = [i + 1 for i in range(6) if not stab_report.stable[i]]
    rep.add("Q20", "report gains at 1 ms: discrete spectral radius joint 6", "-",
            f"{stab_report.worst_radius[5]:.3f}", f"unstable joints over the box: {bad} (Kd T / A66 = "
            f"{sc.kd[5] * CONTROL_PERIOD / inertia_matrix(params, sc.q_di)[5, 5]:.1f})")
    j = designed.worst_joint
    rep.add("Q20", "designed 1 ms gains Kp", "-", _vec(gains.kp, 0), f"design_pd_gains(params, {CONTROL_PERIOD:g})")
    rep.add("Q20", "designed 1 ms gains Kd", "-", _vec(gains.kd, 1),
            f"worst spectral radius {gains.worst_radius.max():.4f} over the inertia range")
    rep.add("Q20", "designed gains, 1 ms loop: max error [rad], peak |torque| [N m]", "-",
            f"{designed.max_abs_error[j]:.4f} (joint {j + 1}), {_vec(designed.peak_torque, 0)}",
            (f"within {TRACKING_TOLERANCE:g} rad and the limits" if designed.ok(TRACKING_TOLERANCE)
             else f"FAILS {TRACKING_TOLERANCE:g} rad or the limits")
            + "; figure tracking_designed_1ms.png")


def compute(params: ArmParams | None = None, scenario: ReportScenario | None = None, *,
            fine_grid: int | None = None) -> Reproduction:
    """Recompute every row. ``data`` keys: pose_q_i/q_f, ellipsoid_q_i/q_f, open_loop,
    closed_loop, x_ik, bounds, quintic, tracking, gains."""
    params = load_params() if params is None else params
    sc = load_report_scenario() if scenario is None else scenario
    fine_grid = sc.grid_stated if fine_grid is None else int(fine_grid)
    if fine_grid < 2:
        raise ValueError(f"fine_grid: need at least 2 samples per joint, got {fine_grid}")
    rep = Reproduction()
    _geometry(rep, params, sc)
    _inverse_geometry(rep, params, sc)
    _lines(rep, params, sc)
    _dynamics(rep, params, sc, fine_grid)
    _trajectory(rep, params, sc)
    _control(rep, params, sc)
    return rep


def format_table(rows, widths=COLUMN_WIDTHS) -> str:
    """The rows as a fixed-width text table: each column as wide as its longest cell up to
    ``widths`` (characters); a longer cell wraps onto continuation lines inside its own
    column, so every column starts at the same place on every line."""
    head = Row("Q", "item", "report", "project", "note")
    cols = [max(1, min(max(len(getattr(r, f)) for r in [head, *rows]), cap)) for f, cap in zip(_FIELDS, widths)]

    def lines(r):
        cells = [textwrap.wrap(getattr(r, f), w, break_on_hyphens=False) or [""] for f, w in zip(_FIELDS, cols)]
        return ["  ".join((c[i] if i < len(c) else "").ljust(w) for c, w in zip(cells, cols)).rstrip()
                for i in range(max(len(c) for c in cells))]

    rule = "-" * (sum(cols) + 2 * (len(cols) - 1))
    return "\n".join([*lines(head), rule, *(text for r in rows for text in lines(r))])


def parse_table(text: str) -> list:
    """The rows back from ``format_table``'s text (up to its first blank line): a line with
    a question starts a row, continuation lines extend its cells (joined with a space)."""
    lines = text.splitlines()
    starts = [0] + [lines[0].index("  " + name) + 2 for name in ("item", "report", "project", "note")]
    rows = []
    for line in lines[2:]:
        if not line.strip():
            break
        cells = [line[a:b].strip() for a, b in zip(starts, starts[1:] + [None])]
        if cells[0]:
            rows.append(cells)
        else:
            rows[-1] = [f"{old} {new}" if old and new else old or new for old, new in zip(rows[-1], cells)]
    return [Row(*cells) for cells in rows]


# ----------------------------------------------------------------------------- figures
def write_figures(rep: Reproduction, params: ArmParams, sc: ReportScenario, out_dir: Path) -> list:
    """Draw the figures from ``rep.data`` into ``out_dir``; returns the written paths."""
    import matplotlib

    matplotlib.use("Agg")
    from . import figures

    out_dir.mkdir(parents=True, exist_ok=True)
    return figures.draw_all(rep.data, params, sc, out_dir)


def _unwritable(folder: Path) -> str:
    """'' when ``folder`` is (or could be made) a folder this process writes into, else why
    not (tried: creating it, then a probe file in it, removed at once)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".reproduce-probe-"):
            pass
    except OSError as err:
        return f"{err.strerror or err}: {err.filename}" if err.filename else str(err)
    return ""


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="reproduce", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("reproduce_out"), help="folder for the PNG figures")
    parser.add_argument("--fine-grid", type=int, default=None,
                        help="samples per joint of the finer bound grid (default: the report's stated 7)")
    parser.add_argument("--no-figures", action="store_true", help="print the table only")
    args = parser.parse_args(argv)
    if args.fine_grid is not None and args.fine_grid < 2:
        parser.error("--fine-grid: need at least 2 samples per joint")
    if not args.no_figures:
        problem = _unwritable(args.out)
        if problem:
            print(f"reproduce: --out {args.out}: cannot write the figures there ({problem})", file=sys.stderr)
            return 1
    params = load_params()
    sc = load_report_scenario()
    t0 = time.perf_counter()
    rep = compute(params, sc, fine_grid=args.fine_grid)
    print(format_table(rep.rows))
    print(f"\n{rep.data['gains'].describe()}")
    if not args.no_figures:
        _log(f"drawing figures into {args.out}")
        paths = write_figures(rep, params, sc, args.out)
        print(f"\nfigures ({len(paths)} PNG files) written to {args.out.resolve()}")
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

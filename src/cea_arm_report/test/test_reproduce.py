"""The ``reproduce`` console script: the full Q4-Q20 table and the PNG figures.

Runs the INSTALLED executable once (found like ``ros2 run``: package prefix from the
ament index, then lib/cea_arm_report/reproduce) into a temporary folder; the values
checked in its output are doc/reference.md's "correct" column, or recomputed here with the
model library.
"""

import functools
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from ament_index_python.packages import get_package_prefix

from cea_arm_model import load_params
from cea_arm_model.cartesian import DEFAULT_ALPHA, limit_margins, plan_cartesian_line
from cea_arm_model.inverse_kinematics import solve_ik_position
from cea_arm_model.trajectory import quintic
from cea_arm_report.open_loop import plan_line_open_loop
from cea_arm_report.reproduce import OPEN_LOOP_ALPHAS, Row, coinciding_joints, format_table, parse_table
from cea_arm_report.scenario import load_report_scenario
from cea_arm_report.tracking import simulate_tracking

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
EXPECTED_FIGURES = [
    "pose_q_i.png", "pose_q_f.png", "ellipsoid_q_i.png", "ellipsoid_q_f.png", "line_q9.png", "joints_q10.png",
    "joints_q11.png", "quintic_q19.png", "tracking_report_0.1ms.png", "tracking_report_1ms.png",
    "tracking_designed_1ms.png",
]


def _exe() -> Path:
    exe = Path(get_package_prefix("cea_arm_report")) / "lib" / "cea_arm_report" / "reproduce"
    assert exe.is_file(), f"console script not installed: {exe}"
    return exe


@pytest.fixture(scope="module")
def reproduce_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce") / "figures"
    proc = subprocess.run([str(_exe()), "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc, out


def _table(stdout: str) -> list:
    """The table's rows (wrapped cells joined back), from the top of stdout."""
    return parse_table(stdout)


def _rows(stdout: str, question: str) -> list:
    """One line per row of ``question``, the cells joined by two spaces."""
    return ["  ".join((r.question, r.item, r.report, r.project, r.note))
            for r in _table(stdout) if r.question == question]


def _row(stdout: str, question: str, *item_parts: str) -> Row:
    """The one row of ``question`` whose item holds every one of ``item_parts``."""
    (row,) = [r for r in _table(stdout) if r.question == question and all(p in r.item for p in item_parts)]
    return row


@pytest.mark.slow
def test_table_has_every_question(reproduce_run):
    stdout = reproduce_run[0].stdout
    for q in range(4, 21):
        assert _rows(stdout, f"Q{q}"), f"no row for Q{q}"


@pytest.mark.slow
@pytest.mark.parametrize("question, pattern", [
    ("Q4", r"\(0\.6364, -0\.1000, 1\.1364\)"),
    ("Q4", r"\(0\.2811, 0\.6786, -0\.6786\), 2\.5936"),
    ("Q6", r"1\.0607, 0\.0000, 0\.1464\)"),
    ("Q7", r"W\(q_i\)\s+0\.5212\s+0\.1116"),
    ("Q7", r"W\(q_f\)\s+0\.9324\s+0\.0590"),
    ("Q8", r"case 2 gradient.*error \[mm\]\s+12\.87\s+12\.878"),
    ("Q9", r"1\.2701, 1271"),
    ("Q10", r"-1\.9007"),
    ("Q11", r"alpha = 1: joint 5 past its limit \[rad\]\s+\"q5 repelled\"\s+0\.0(49[5-9]|50[0-4])"),  # 0.050
    ("Q14", r"mu1 \[kg m\^2\], grid 4\^6 = 4096\s+0\.0577\s+0\.0577"),
    ("Q14", r"mu1, grid 7\^6 = 117649.*\s0\.0574\s"),
    ("Q14", r"10\.1986 / 10\.1986"),
    ("Q16", r"grid 4\^6\s+116\.816\s+116\.816"),
    ("Q16", r"grid 7\^6.*\s134\.888\s"),
    ("Q18", r"0\.4102\s+0\.4102"),
    ("Q20", r"0\.1 ms loop: max error \[rad\]\s+< 0\.05\s+0\.036\d \(joint 4\)"),
    ("Q20", r"\(233, 386, 87, 38, 38, 37\)"),
    ("Q20", r"1 ms loop \(torque held\): max error \[rad\]\s+-\s+0\.3\d\d-0\.3\d\d \(joint 6\)"),
    ("Q20", r"designed gains, 1 ms loop.*within 0\.05 rad and the limits"),
])
def test_table_values(reproduce_run, question, pattern):
    rows = _rows(reproduce_run[0].stdout, question)
    assert any(re.search(pattern, r) for r in rows), f"{pattern!r} not in:\n" + "\n".join(rows)


@pytest.fixture(scope="module")
def report():
    return load_params(), load_report_scenario()


def _numbers(text: str) -> list:
    return [float(v) for v in re.findall(r"-?\d+\.\d+", text)]


@pytest.mark.slow
def test_closed_loop_margin_after_the_start(reproduce_run, report):
    params, sc = report
    row = _row(reproduce_run[0].stdout, "Q11", "smallest limit margin after")
    after = float(re.search(r"after (\d+(\.\d+)?) s", row.item).group(1))
    plan = plan_cartesian_line(params, sc.line_end, sc.q_i, alpha=DEFAULT_ALPHA,
                               speed=sc.line_speed, sample_period=sc.line_sample_period)
    m = limit_margins(params, plan.q)
    late = m[plan.t > after]
    joint = int(np.argmin(late.min(axis=0))) + 1
    assert row.project == f"{late.min():.4f} (joint {joint})"
    assert late.min() > 0.0  # doc/robot.md: closed loop keeps every joint inside for alpha >= 5
    # the start's own zero margin (joint 5 on its limit at q_i) is said, not printed as the margin
    assert m[0].min() == pytest.approx(0.0, abs=1e-12) and f"{m[1:].min():.4f}" in row.note
    path = _row(reproduce_run[0].stdout, "Q11", "closed-loop IK: max path error")
    assert ("refined per sample" in path.note) == (plan.refine_iterations > 0)


@pytest.mark.slow
def test_open_loop_alpha_rows(reproduce_run, report):
    """Each alpha's excursion, drift and the joints ending outside, against the report's
    method recomputed from scratch (Newton IK per sample, then the open-loop integration)."""
    params, sc = report
    excursions = []
    for alpha in OPEN_LOOP_ALPHAS:
        row = _row(reproduce_run[0].stdout, "Q11", f"alpha = {alpha:g}: limit excursion")
        line = plan_line_open_loop(params, sc.line_start, sc.line_end, sc.q_i, alpha=alpha, ik_tol=sc.ik_tol,
                                   speed=sc.line_speed, sample_period=sc.line_sample_period)
        m = limit_margins(params, line.q)
        excursion, drift = _numbers(row.project)[0], _numbers(row.project)[-1]
        assert excursion == pytest.approx(max(0.0, -m.min()), abs=6e-5)
        assert drift == pytest.approx(line.max_path_error * 1e3, abs=0.06)
        out_end = [j + 1 for j in range(6) if m[-1, j] < 0]
        said = re.match(r"joints? ([\d, and]+?) ends? outside", row.note)
        named = [int(v) for v in re.findall(r"\d+", said.group(1))] if said else []
        assert named == out_end, row.note
        excursions.append(excursion)
    # the report's claim: a larger alpha pushes joints past their limits again
    assert excursions[0] == 0.0 and excursions[-1] > 0.0


@pytest.mark.slow
def test_report_gains_1ms_error_is_a_range_over_physics_steps(reproduce_run, report):
    params, sc = report
    row = _row(reproduce_run[0].stdout, "Q20", "1 ms loop (torque held)")
    lo, hi = (float(v) for v in re.match(r"(\d\.\d{3})-(\d\.\d{3}) \(joint 6\)", row.project).groups())
    steps = [float(v) * 1e-3 for v in re.search(r"RK4 steps of ([\d., ]+) ms", row.note).group(1).split(", ")]
    assert len(steps) >= 3
    ref = functools.partial(quintic, sc.q_di, sc.q_df, sc.t_f)
    errors = [simulate_tracking(params, ref, sc.kp, sc.kd, t_final=sc.t_f, control_period=1e-3,
                                physics_step=h).max_abs_error[5] for h in steps]
    assert (lo, hi) == (round(min(errors), 3), round(max(errors), 3))
    assert lo <= 0.32 + 0.005 and hi >= 0.32 - 0.005  # doc/reference.md: joint 6 error ~ 0.32 rad
    assert "saturated" in row.note


@pytest.mark.slow
def test_q8_iterations_and_limits_said(reproduce_run, report):
    params, sc = report
    for case in (1, 2):
        for method, label in (("newton", "Newton-Raphson"), ("gradient", "gradient")):
            res = solve_ik_position(params, sc.ik_x_des[case - 1], sc.ik_q0[case - 1], method=method, tol=sc.ik_tol,
                                    max_iter=sc.ik_max_iter, step=sc.ik_gradient_step)
            row = _row(reproduce_run[0].stdout, "Q8", f"case {case} {label}", "error")
            words = row.note.split(",")[0].split(";")[0]
            assert words == f"{res.iterations} iteration" + ("" if res.iterations == 1 else "s")
            assert ("outside the joint limits" in row.note) == (not res.within_limits)


@pytest.mark.slow
def test_figure_notes(reproduce_run, report):
    params, sc = report
    stdout = reproduce_run[0].stdout
    for name in ("q_i", "q_f"):
        assert "m/s per rad/s" in _row(stdout, "Q7", f"singular values of Jv({name})").item
    # joints with the same start and goal share a q curve; the same displacement, qdot and qddot
    note = _row(stdout, "Q19", "quintic, t_f").note
    same_q = [j for j in range(6) if sc.q_di[j] == sc.q_di[0] and sc.q_df[j] == sc.q_df[0]]
    assert "joints " + ", ".join(str(j + 1) for j in same_q[:-1]) + f" and {same_q[-1] + 1} coincide in q" in note
    if np.all(sc.q_df - sc.q_di == (sc.q_df - sc.q_di)[0]):
        assert "all six joints coincide in qdot and qddot" in note
    assert "saturated" in _row(stdout, "Q20", "1 ms loop (torque held)").note


@pytest.mark.slow
def test_refined_gravity_bound_rounds_alike_from_any_grid(reproduce_run):
    other = subprocess.run([str(_exe()), "--no-figures", "--fine-grid", "5"], capture_output=True, text=True,
                           timeout=300)
    assert other.returncode == 0, other.stderr[-2000:]

    def refined(stdout):
        return re.search(r"refined: (\S+)$", _row(stdout, "Q16", "max ||G||_1, grid").note).group(1)

    assert refined(other.stdout) == refined(reproduce_run[0].stdout)
    assert float(refined(other.stdout)) == pytest.approx(134.888, abs=6e-4)  # doc/reference.md, 7 per joint


@pytest.mark.slow
def test_figures_are_png_files(reproduce_run):
    proc, out = reproduce_run
    assert str(out.resolve()) in proc.stdout  # the folder is named on stdout
    for name in EXPECTED_FIGURES:
        path = out / name
        assert path.is_file(), f"missing figure {name}"
        data = path.read_bytes()
        assert data.startswith(PNG_SIGNATURE) and len(data) > 10_000, name


@pytest.mark.slow
def test_progress_goes_to_stderr(reproduce_run):
    stderr = reproduce_run[0].stderr
    assert "grid 7^6" in stderr and "100.0%" in stderr


def test_bad_fine_grid_refused():
    proc = subprocess.run([sys.executable, "-m", "cea_arm_report.reproduce", "--fine-grid", "1"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "--fine-grid" in proc.stderr


def test_format_table_aligns_columns():
    rows = [Row("Q4", "item a", "1", "1.0000"), Row("Q20", "item b", "report", "project", "a note")]
    lines = format_table(rows).splitlines()
    assert lines[0].split()[:5] == ["Q", "item", "report", "project", "note"]
    starts = {line.index("1.0000") if "1.0000" in line else line.index("project", 10) for line in lines[2:]}
    assert len(starts) == 1  # the project column starts at the same place on every row


def test_format_table_wraps_long_cells_in_their_column():
    long_item = "an item far longer than its column " * 3
    rows = [Row("Q4", "short", "1", "1.0000", "n"),
            Row("Q11", long_item.strip(), "quoted " * 9 + "text", "(" + ", ".join(["0.1234"] * 12) + ")",
                "a note " * 20 + "end"),
            Row("Q20", "x" * 120, "-", "p", "")]  # one word longer than the column: cut, still aligned
    widths = (3, 30, 20, 25, 40)
    text = format_table(rows, widths)
    lines = text.splitlines()
    head = lines[0]
    starts = [head.index("  " + name) + 2 for name in ("item", "report", "project", "note")]
    for line in lines[2:]:
        assert all(line[s - 2:s].strip() == "" for s in starts), line  # a gap before every column
        cells = [line[a:b] for a, b in zip([0] + starts, starts + [None])]
        assert all(len(c.rstrip()) <= w for c, w in zip(cells, widths)), line
    back = parse_table(text)
    assert back[:2] == rows[:2]  # wrapped at spaces: joined back exactly
    assert back[2].item.replace(" ", "") == rows[2].item


def test_coinciding_joints():
    t = np.linspace(0.0, 1.0, 50)[:, None]
    curves = np.hstack([t, t ** 2, t, t, 2 * t, t ** 2])
    assert coinciding_joints(curves) == [[0, 2, 3], [1, 5]]
    assert coinciding_joints(np.hstack([t * k for k in range(1, 7)])) == []


@pytest.mark.parametrize("where", ["under_a_file", "proc"])
def test_unwritable_out_refused_before_the_work(tmp_path, where):
    if where == "under_a_file":
        blocker = tmp_path / "a_file"
        blocker.write_text("not a folder")
        out = blocker / "figures"
    else:
        out = Path("/proc/self")  # a folder nobody, root included, can create files in
    proc = subprocess.run([sys.executable, "-m", "cea_arm_report.reproduce", "--out", str(out)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1
    assert proc.stdout == ""  # nothing computed
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"reproduce: --out {out}: cannot write"), proc.stderr

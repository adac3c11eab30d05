"""The ``reproduce`` console script: the full Q4-Q20 table and the PNG figures.

Runs the INSTALLED executable once (found like ``ros2 run``: package prefix from the
ament index, then lib/cea_arm_model/reproduce) into a temporary folder; the values
checked in its output are reference.md's "correct" column.
"""

import re
import subprocess
import sys
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix

from cea_arm_model.reproduce import Row, format_table

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
EXPECTED_FIGURES = [
    "pose_q_i.png", "pose_q_f.png", "ellipsoid_q_i.png", "ellipsoid_q_f.png", "line_q9.png", "joints_q10.png",
    "joints_q11.png", "quintic_q19.png", "tracking_report_0.1ms.png", "tracking_report_1ms.png",
    "tracking_designed_1ms.png",
]


@pytest.fixture(scope="module")
def reproduce_run(tmp_path_factory):
    exe = Path(get_package_prefix("cea_arm_model")) / "lib" / "cea_arm_model" / "reproduce"
    assert exe.is_file(), f"console script not installed: {exe}"
    out = tmp_path_factory.mktemp("reproduce") / "figures"
    proc = subprocess.run([str(exe), "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc, out


def _rows(stdout: str, question: str) -> list:
    return [line for line in stdout.splitlines() if line.startswith(question + " ")]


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
    ("Q11", r"joint 5 past its limit \[rad\]\s+\"q5 repelled\"\s+0\.0(49[5-9]|50[0-4])"),  # 0.050
    ("Q14", r"mu1 \[kg m\^2\], grid 4\^6 = 4096\s+0\.0577\s+0\.0577"),
    ("Q14", r"mu1, grid 7\^6 = 117649.*\s0\.0574\s"),
    ("Q14", r"10\.1986 / 10\.1986"),
    ("Q16", r"grid 4\^6\s+116\.816\s+116\.816"),
    ("Q16", r"grid 7\^6.*\s134\.888\s"),
    ("Q18", r"0\.4102\s+0\.4102"),
    ("Q20", r"0\.1 ms loop: max error \[rad\]\s+< 0\.05\s+0\.036\d \(joint 4\)"),
    ("Q20", r"\(233, 386, 87, 38, 38, 37\)"),
    ("Q20", r"1 ms loop \(torque held\): max error \[rad\]\s+-\s+0\.3\d+ \(joint 6\)"),
    ("Q20", r"designed gains, 1 ms loop.*within 0\.05 rad and the limits"),
])
def test_table_values(reproduce_run, question, pattern):
    rows = _rows(reproduce_run[0].stdout, question)
    assert any(re.search(pattern, r) for r in rows), f"{pattern!r} not in:\n" + "\n".join(rows)


@pytest.mark.slow
def test_closed_loop_line_inside_limits(reproduce_run):
    (row,) = [r for r in _rows(reproduce_run[0].stdout, "Q11") if "smallest limit margin" in r]
    margin = float(re.search(r"\s(-?\d+\.\d+)\s", row.split("[rad]", 1)[1]).group(1))
    assert margin >= 0.0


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
    proc = subprocess.run([sys.executable, "-m", "cea_arm_model.reproduce", "--fine-grid", "1"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "--fine-grid" in proc.stderr


def test_format_table_aligns_columns():
    rows = [Row("Q4", "item a", "1", "1.0000"), Row("Q20", "item b", "report", "project", "a note")]
    lines = format_table(rows).splitlines()
    assert lines[0].split()[:5] == ["Q", "item", "report", "project", "note"]
    starts = {line.index("1.0000") if "1.0000" in line else line.index("project", 10) for line in lines[2:]}
    assert len(starts) == 1  # the project column starts at the same place on every row

"""Bounds over the joint box (report Q14/Q16, doc/robot.md item 2), values from doc/reference.md."""

import io

import numpy as np
import pytest

from cea_arm_model import BoxBounds, gravity_torque, grid_bounds, inertia_matrix, joint_grid, refine_bounds
from cea_arm_model.progress import Progress


@pytest.fixture(scope="module")
def grid4(params):
    return grid_bounds(params, 4)


@pytest.fixture(scope="module")
def grid7(params):
    return grid_bounds(params, 7)


def _values_at(params, b: BoxBounds):
    return (np.linalg.eigvalsh(inertia_matrix(params, b.q_mu1))[0],
            np.linalg.eigvalsh(inertia_matrix(params, b.q_mu2))[-1],
            np.abs(gravity_torque(params, b.q_gravity)).sum())


def _inside(params, q):
    return np.all(q >= params.q_min) and np.all(q <= params.q_max)


def test_joint_grid_covers_the_box_with_both_limits(params):
    g = joint_grid(params, 4)
    assert g.shape == (4**6, 6)
    for j in range(6):
        np.testing.assert_allclose(np.unique(g[:, j]), np.linspace(params.q_min[j], params.q_max[j], 4))
    assert len(np.unique(g, axis=0)) == 4**6


def test_grid_4_per_joint_reproduces_the_report(params, grid4):
    assert grid4.n_points == 4096
    assert grid4.mu1 == pytest.approx(0.0577, abs=0.8e-4)
    assert grid4.mu2 == pytest.approx(10.1986, abs=0.8e-4)
    assert grid4.max_gravity_l1 == pytest.approx(116.816, abs=0.8e-3)
    np.testing.assert_allclose(_values_at(params, grid4), (grid4.mu1, grid4.mu2, grid4.max_gravity_l1), rtol=1e-12)


def test_grid_7_per_joint(params, grid7):
    assert grid7.n_points == 7**6
    assert grid7.mu1 == pytest.approx(0.0574, abs=0.8e-4)
    assert grid7.mu2 == pytest.approx(10.1986, abs=0.8e-4)
    assert grid7.max_gravity_l1 == pytest.approx(134.888, abs=0.8e-3)
    np.testing.assert_allclose(_values_at(params, grid7), (grid7.mu1, grid7.mu2, grid7.max_gravity_l1), rtol=1e-12)


def test_grid_matches_a_direct_evaluation(params):
    """The chunked sweep with candidate bookkeeping equals a plain evaluation of all points."""
    q = joint_grid(params, 3)
    eig = np.linalg.eigvalsh(inertia_matrix(params, q))
    g1 = np.abs(gravity_torque(params, q)).sum(axis=1)
    b = grid_bounds(params, 3)
    assert b.mu1 == eig[:, 0].min() and b.mu2 == eig[:, -1].max() and b.max_gravity_l1 == g1.max()


@pytest.mark.parametrize("which", ["grid4", "grid7"])
def test_refine_improves_or_equals_and_stays_in_the_box(params, request, which):
    grid = request.getfixturevalue(which)
    refined = refine_bounds(params, grid)
    assert refined.mu1 <= grid.mu1 and refined.mu2 >= grid.mu2
    assert refined.max_gravity_l1 >= grid.max_gravity_l1
    for q in (refined.q_mu1, refined.q_mu2, refined.q_gravity):
        assert _inside(params, q)
    np.testing.assert_allclose(_values_at(params, refined), (refined.mu1, refined.mu2, refined.max_gravity_l1),
                               rtol=1e-12)
    assert "L-BFGS-B" in refined.method


def test_refining_the_coarse_grid_reaches_the_fine_grid(params, grid4, grid7):
    """From the report's 4-per-joint grid, local optimisation finds bounds at least as good as 7^6."""
    refined = refine_bounds(params, grid4)
    assert refined.mu1 < grid4.mu1 - 1e-4  # the report's 0.0577 was not the minimum
    # 1e-7: L-BFGS-B stops within ~1e-9 of a minimum that here sits on a 7^6 grid point;
    # still 1000x finer than doc/reference.md's last printed digit (1e-4).
    assert refined.mu1 <= grid7.mu1 + 1e-7
    assert refined.max_gravity_l1 >= grid7.max_gravity_l1 - 1e-7


def test_refine_from_explicit_starts_and_counts(params, grid4, rng):
    starts = rng.uniform(params.q_min, params.q_max, size=(2, 6))
    refined = refine_bounds(params, grid4, starts=starts)
    assert refined.mu1 <= grid4.mu1 and refined.max_gravity_l1 >= grid4.max_gravity_l1
    one = refine_bounds(params, grid4, starts=1)
    assert one.mu1 <= grid4.mu1
    with pytest.raises(ValueError, match="starts"):
        refine_bounds(params, grid4, starts=0)
    with pytest.raises(ValueError, match="starts"):
        refine_bounds(params, grid4, starts=np.zeros((2, 5)))


@pytest.mark.parametrize("bad", [1, 0, 2.5, True])
def test_bad_samples_per_joint(params, bad):
    with pytest.raises(ValueError, match="samples_per_joint"):
        grid_bounds(params, bad)


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar_on_a_pipe_writes_a_few_lines():
    out = io.StringIO()
    with Progress(1000, "sweep", stream=out) as bar:
        for k in range(0, 1001, 10):
            bar.update(k)
    lines = out.getvalue().splitlines()
    assert 2 <= len(lines) <= 5 and "\r" not in out.getvalue()
    assert lines[-1].startswith("sweep: 100.0%")


def test_progress_bar_on_a_terminal_rewrites_one_line():
    out = _Tty()
    with Progress(50, "sweep", stream=out, min_interval=0.0) as bar:
        for k in range(51):
            bar.update(k)
    text = out.getvalue()
    assert text.count("\n") == 1 and text.count("\r") >= 50
    assert "100.0%" in text.rsplit("\r", 1)[-1]


def test_progress_lines_are_stamped_with_the_time_since_start(monkeypatch):
    """The demo's progress lines: ``[label elapsed s] text``, the elapsed time of the clock."""
    import cea_arm_model.progress as progress_module

    now = [100.0]
    monkeypatch.setattr(progress_module.time, "perf_counter", lambda: now[0])
    out = io.StringIO()
    progress = Progress(label="demo", stream=out)
    now[0] += 12.25
    progress("stack up")
    now[0] += 0.5
    Progress(stream=out)("no label")
    assert out.getvalue().splitlines() == ["[demo   12.25 s] stack up", "[   0.00 s] no label"]
    with pytest.raises(ValueError, match="no total"):
        progress.update(1)


def test_a_progress_line_on_a_terminal_ends_the_bar_and_the_bar_goes_on():
    out = _Tty()
    with Progress(4, "sweep", stream=out, min_interval=0.0) as bar:
        bar.update(2)
        bar("half way")
        bar.update(4)
    lines = out.getvalue().split("\n")
    assert "50.0%" in lines[0].rsplit("\r", 1)[-1] and " 2/4 " in lines[0]
    assert lines[1].startswith("[sweep ") and lines[1].endswith(" s] half way")
    assert "100.0%" in lines[2].rsplit("\r", 1)[-1] and lines[3] == ""

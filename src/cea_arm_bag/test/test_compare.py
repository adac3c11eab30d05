"""``bag compare A B``: two runs on simulated time, what differs and whether they agree."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from bag_helpers import run_bag, write_run  # noqa: E402
from cea_arm_bag.testing import copy_bag  # noqa: E402
from cea_arm_bag.compare import EXACT, compare_bags  # noqa: E402
from cea_arm_bag.reader import BagReader  # noqa: E402
from cea_arm_bag.run_data import load_run  # noqa: E402
from cea_arm_model import load_params  # noqa: E402

SAMPLE = Path(__file__).resolve().parents[3] / "bags" / "sample_demo.mcap"
ARM = load_params()
N = 400


def _compare(a, b, tolerances=EXACT, **kwargs):
    return compare_bags(a, b, ARM.joint_names, ARM.torque_limit, tolerances, **kwargs)


def test_a_run_against_itself_agrees_within_zero(tmp_path):
    write_run(tmp_path / "a.mcap", N, seed=3)
    write_run(tmp_path / "b.mcap", N, seed=3)
    result = _compare(tmp_path / "a.mcap", tmp_path / "b.mcap")
    assert result.agrees and len(result.differences) == 4
    for d in result.differences:
        assert len(d.t) == N and np.all(d.largest == 0.0) and d.first_beyond is None
    res = run_bag("compare", tmp_path / "a.mcap", tmp_path / "b.mcap", "-o", tmp_path / "plots")
    assert res.returncode == 0 and "AGREE" in res.stdout, res.stdout + res.stderr
    assert sorted(p.name for p in (tmp_path / "plots").glob("*.png")) == [
        "compare_applied_torque.png", "compare_command.png", "compare_position.png", "compare_tracking_error.png"]


def test_the_recorded_sample_against_itself_keeps_its_motions_and_outcomes():
    result = _compare(SAMPLE, SAMPLE)
    assert result.agrees
    facts = result.facts_a
    assert len(facts.motions) == 3 and all(duration > 0 for _, duration in facts.motions)
    assert list(facts.outcomes.values()) == ["succeeded"] * 3
    assert facts.saturations.tolist() == [0] * 6


def test_one_changed_sample_is_found_with_its_size_joint_and_time(tmp_path):
    write_run(tmp_path / "a.mcap", N, seed=3)
    write_run(tmp_path / "b.mcap", N, seed=3, error_joint=2, error=0.3)
    with BagReader(tmp_path / "a.mcap") as bag:
        original = load_run(bag, ARM.joint_names)["tracking_error"]
    expected = abs(0.3 - original.position[N // 2, 2])             # the one sample written differently
    result = _compare(tmp_path / "a.mcap", tmp_path / "b.mcap")
    error = next(d for d in result.differences if d.name == "tracking error")
    assert error.largest[2] == pytest.approx(expected, abs=1e-12)
    assert np.all(np.delete(error.largest, 2) == 0.0)
    assert error.first_beyond == pytest.approx(original.t[N // 2], abs=1e-9)
    assert not result.agrees
    assert all(d.agrees for d in result.differences if d.name != "tracking error")

    res = run_bag("compare", tmp_path / "a.mcap", tmp_path / "b.mcap", "--no-plots")
    assert res.returncode == 1 and "DIFFER" in res.stdout, res.stdout + res.stderr
    res = run_bag("compare", tmp_path / "a.mcap", tmp_path / "b.mcap", "--no-plots", "--error-tol", str(expected * 1.01))
    assert res.returncode == 0 and "AGREE" in res.stdout, res.stdout + res.stderr


def test_missing_stamps_are_counted_and_differ(tmp_path):
    write_run(tmp_path / "a.mcap", N, seed=3)
    copy_bag(tmp_path / "a.mcap", tmp_path / "b.mcap", {}, keep=lambda name, k: k not in (10, 11, 12))
    result = _compare(tmp_path / "a.mcap", tmp_path / "b.mcap")
    assert all(d.only_a == 3 and d.only_b == 0 and len(d.t) == N - 3 for d in result.differences)
    assert all(np.all(d.largest == 0.0) for d in result.differences) and not result.agrees


def test_aligning_on_motions_needs_as_many(tmp_path):
    write_run(tmp_path / "a.mcap", N, seed=3)   # no plans
    res = run_bag("compare", SAMPLE, tmp_path / "a.mcap", "--no-plots", "--align", "motions")
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1 and "as many in both runs, got 3 and 0" in lines[0], res.stderr
    result = _compare(SAMPLE, SAMPLE, align="motions")          # the same run: every motion on itself
    assert result.agrees


def test_bad_inputs_are_one_line_and_exit_2(tmp_path):
    copy_bag(SAMPLE, tmp_path / "clock_only.mcap", {}, only={"/clock"})
    cases = [
        ((tmp_path / "missing.mcap", SAMPLE), "missing.mcap"),
        ((tmp_path / "clock_only.mcap", SAMPLE), "no joint_states messages"),
        ((SAMPLE, SAMPLE, "--torque-tol", "-1"), "--torque-tol must be >= 0"),
    ]
    for args, words in cases:
        res = run_bag("compare", *args, "--no-plots")
        lines = res.stderr.strip().splitlines()
        assert res.returncode == 2 and len(lines) == 1 and words in lines[0] and "Traceback" not in res.stderr, \
            (args, res.stderr)

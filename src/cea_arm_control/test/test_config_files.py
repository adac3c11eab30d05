"""The committed params files are exactly what the generator makes from the model."""

from pathlib import Path

import numpy as np
import pytest

from cea_arm_control import generate_config
from cea_arm_control.gains_files import DESIGNED_GAINS_FILE, REPORT_GAINS_FILE, installed_config, read_gains
from cea_arm_model import CONTROL_PERIOD, load_params
from cea_arm_model.control_design import design_pd_gains
from cea_arm_report.scenario import load_report_scenario

CONFIG = Path(__file__).resolve().parents[1] / "config"


@pytest.fixture(scope="module")
def design():
    return design_pd_gains(load_params(), CONTROL_PERIOD)


def test_committed_default_gains_equal_the_design(design):
    kp, kd = read_gains(CONFIG / DESIGNED_GAINS_FILE)
    # The file holds 12 significant digits: at most half a unit of the 12th digit off.
    np.testing.assert_allclose(kp, design.kp, rtol=5e-12, atol=0)
    np.testing.assert_allclose(kd, design.kd, rtol=5e-12, atol=0)


def test_committed_report_gains_equal_the_report_scenario():
    sc = load_report_scenario()
    kp, kd = read_gains(CONFIG / REPORT_GAINS_FILE)
    np.testing.assert_array_equal(kp, sc.kp)
    np.testing.assert_array_equal(kd, sc.kd)


def test_generator_reproduces_the_committed_files(tmp_path):
    assert generate_config.main(["--output-dir", str(tmp_path)]) == 0
    for name in (DESIGNED_GAINS_FILE, REPORT_GAINS_FILE):
        assert (tmp_path / name).read_text() == (CONFIG / name).read_text(), f"{name} is stale: regenerate it"


def test_installed_files_are_the_committed_ones():
    for name in (DESIGNED_GAINS_FILE, REPORT_GAINS_FILE):
        assert installed_config(name).read_text() == (CONFIG / name).read_text(), f"rebuild: installed {name} differs"


def test_report_gains_file_says_it_is_unstable_at_1khz():
    text = (CONFIG / REPORT_GAINS_FILE).read_text()
    assert "UNSTABLE AT 1 kHz" in text and "joint 6" in text


def test_read_gains_names_a_bad_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("foo: 1\n")
    with pytest.raises(ValueError, match="bad.yaml"):
        read_gains(bad)

"""The committed gain files are exactly what the generator makes from the model, and the
controller's params files install as committed."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from cea_arm_control import generate_config
from cea_arm_control.gains_files import DESIGNED_GAINS_FILE, NODE_KEY, REPORT_GAINS_FILE, installed_config, read_gains
from cea_arm_model.gains import DESIGNED_GAINS_PATH
from cea_arm_report.scenario import load_report_scenario

CONFIG = Path(__file__).resolve().parents[1] / "config"
MODEL_DATA = Path(__file__).resolve().parents[2] / "cea_arm_model" / "cea_arm_model" / "data"


def test_committed_report_gains_equal_the_report_scenario():
    sc = load_report_scenario()
    kp, kd = read_gains(CONFIG / REPORT_GAINS_FILE)
    np.testing.assert_array_equal(kp, sc.kp)
    np.testing.assert_array_equal(kd, sc.kd)


def test_generator_reproduces_the_committed_files(tmp_path):
    """The old command writes both generated files: the model's designed gains and the report's."""
    assert generate_config.main(["--output-dir", str(tmp_path)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([DESIGNED_GAINS_PATH.name, REPORT_GAINS_FILE])
    assert (tmp_path / REPORT_GAINS_FILE).read_text() == (CONFIG / REPORT_GAINS_FILE).read_text(), \
        f"{REPORT_GAINS_FILE} is stale: regenerate it"
    assert (tmp_path / DESIGNED_GAINS_PATH.name).read_text() == (MODEL_DATA / DESIGNED_GAINS_PATH.name).read_text(), \
        f"{DESIGNED_GAINS_PATH.name} is stale: regenerate it"


def test_installed_files_are_the_committed_ones():
    for name in (DESIGNED_GAINS_FILE, REPORT_GAINS_FILE):
        assert installed_config(name).read_text() == (CONFIG / name).read_text(), f"rebuild: installed {name} differs"


def test_default_params_file_names_the_law_and_no_gains():
    """controller.yaml leaves the gains to their declared defaults (the model's designed gains),
    so their numbers are in one generated file only."""
    params = yaml.safe_load((CONFIG / DESIGNED_GAINS_FILE).read_text())[NODE_KEY]["ros__parameters"]
    assert params == {"law": "pd_gravity"}


def test_report_gains_file_says_it_is_unstable_at_1khz():
    text = (CONFIG / REPORT_GAINS_FILE).read_text()
    assert "UNSTABLE AT 1 kHz" in text and "joint 6" in text


def test_read_gains_names_a_bad_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("foo: 1\n")
    with pytest.raises(ValueError, match="bad.yaml"):
        read_gains(bad)

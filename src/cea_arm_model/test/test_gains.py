"""The controller's designed gains as the model's data (data/designed_gains.toml): what the
design gives, the committed file equal to the generator's text, one reader that refuses a bad
file naming it."""

from pathlib import Path

import numpy as np
import pytest

from cea_arm_model import CONTROL_PERIOD, ParamsError, load_params
from cea_arm_model import gains
from cea_arm_model.control_design import design_pd_gains

SOURCE = Path(__file__).resolve().parents[1] / "cea_arm_model" / "data" / gains.DESIGNED_GAINS_PATH.name


@pytest.fixture(scope="module")
def text():
    return gains.gains_text(load_params())


@pytest.mark.parametrize("law", ["pd_gravity", "computed_torque"])
def test_committed_gains_equal_the_design(law):
    design = design_pd_gains(load_params(), CONTROL_PERIOD, law=law)
    kp, kd = gains.designed_gains(law)
    # The file holds 12 significant digits: at most half a unit of the 12th digit off.
    np.testing.assert_allclose(kp, design.kp, rtol=5e-12, atol=0)
    np.testing.assert_allclose(kd, design.kd, rtol=5e-12, atol=0)


def test_generator_reproduces_the_committed_and_the_installed_file(text, tmp_path):
    assert SOURCE.read_text() == text, "designed_gains.toml is stale: python -m cea_arm_model.gains"
    assert gains.DESIGNED_GAINS_PATH.read_text() == text, "rebuild: the installed designed_gains.toml differs"
    out = tmp_path / "g.toml"
    assert gains.main(["-o", str(out)]) == 0 and out.read_text() == text


def test_reader_returns_copies_and_refuses_a_bad_file(text, tmp_path):
    kp, _ = gains.designed_gains()
    kp[0] = -1.0
    assert gains.designed_gains()[0][0] > 0  # the reader's cache is not the caller's array
    with pytest.raises(ValueError, match="law: must be one of"):
        gains.designed_gains("pid")
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("[computed_torque]", "[computed]"))
    with pytest.raises(ParamsError, match=rf"{bad}: no \[computed_torque\] kp, kd gains"):
        gains.designed_gains("pd_gravity", bad)
    negative = tmp_path / "negative.toml"
    negative.write_text(text.replace("kp = [6210", "kp = [-6210"))
    with pytest.raises(ParamsError, match=r"\[pd_gravity\] kp: every gain must be >= 0"):
        gains.designed_gains("pd_gravity", negative)
    with pytest.raises(ParamsError, match="gains file not found"):
        gains.designed_gains("pd_gravity", tmp_path / "missing.toml")

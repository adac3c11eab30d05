"""The report's scenario data (data/report.toml): its values (doc/robot.md: the scenarios of the
report), read-only arrays, and a bad file refused naming the table and key."""

from pathlib import Path

import numpy as np
import pytest

from cea_arm_model import READY, ParamsError, load_params
from cea_arm_report.scenario import load_report_scenario


def test_report_scenario_values(scenario):
    # doc/robot.md: the scenarios of the report
    np.testing.assert_allclose(scenario.q_i, [-np.pi / 2, 0, -np.pi / 2, -np.pi / 2, -np.pi / 2, -np.pi / 2])
    np.testing.assert_allclose(scenario.q_f, [0, np.pi / 4, 0, np.pi / 2, np.pi / 2, 0])
    np.testing.assert_allclose(scenario.kp, [5000, 8000, 5500, 800, 5500, 2500])
    np.testing.assert_allclose(scenario.kd, [1000, 1000, 500, 100, 100, 500])
    assert scenario.ik_max_iter == 100 and scenario.grid_report**6 == 4096 and scenario.grid_stated**6 == 117649
    with pytest.raises(ValueError):
        scenario.kp[0] = 1.0  # read-only


def test_report_scenario_missing_table(tmp_path):
    path = tmp_path / "arm.toml"
    path.write_text('[report.configurations]\nq_i = ["-pi/2", "0", "0", "0", "0", "0"]\n')
    with pytest.raises(ParamsError, match=r"report\.inverse_geometry"):
        load_report_scenario(path)
    packaged = Path(load_report_scenario().source).read_text()
    assert packaged.count("q_i = [") == 1
    path.write_text(packaged.replace("q_i = [", "q_i = [1.0, "))
    with pytest.raises(ParamsError, match=r"q_i: expected shape \(6,\)"):
        load_report_scenario(path)


def test_the_models_ready_configuration_is_the_reports_q_di(scenario):
    """The simulator starts at the model's named configuration READY, which is the report's q_di
    (the start of its Q18-Q20 quintic), so a run of the report starts where the simulator does."""
    np.testing.assert_array_equal(load_params().configuration(READY), scenario.q_di)

"""Shared fixtures of the cea_arm_report tests: the packaged parameters and the report's scenarios."""

import pytest

from cea_arm_model import load_params
from cea_arm_report.scenario import load_report_scenario


@pytest.fixture(scope="session")
def params():
    return load_params()


@pytest.fixture(scope="session")
def scenario():
    return load_report_scenario()

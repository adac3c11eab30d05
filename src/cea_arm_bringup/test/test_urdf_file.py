"""The robot description this package ships (urdf/cea_arm.urdf) is the model's generator output.

Regenerate it with ``python3 -m cea_arm_model.urdf -o src/cea_arm_bringup/urdf/cea_arm.urdf``.
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory

from cea_arm_model import load_params
from cea_arm_model.urdf import urdf_string

COMMITTED = Path(__file__).resolve().parents[1] / "urdf" / "cea_arm.urdf"


def test_committed_file_is_the_generator_output():
    assert COMMITTED.read_text() == urdf_string(load_params()), f"regenerate: python3 -m cea_arm_model.urdf -o {COMMITTED}"


def test_installed_file_is_the_generator_output():
    installed = Path(get_package_share_directory("cea_arm_bringup")) / "urdf" / "cea_arm.urdf"
    assert installed.read_text() == urdf_string(load_params()), f"{installed} is stale: regenerate and rebuild"


def test_the_file_reads_as_one_yaml_string():
    """launch_ros reads a substituted <param value=> as YAML (robot_state_publisher's
    robot_description in launch/stack.launch.xml): the file must come out as one string."""
    import pytest
    import yaml
    from xml.etree import ElementTree as ET

    from cea_arm_model.urdf import _comment

    value = yaml.safe_load(COMMITTED.read_text())
    assert isinstance(value, str)
    assert ET.canonicalize(value, strip_text=True) == ET.canonicalize(COMMITTED.read_text(), strip_text=True)
    for text in ("Regenerate: python3 -m x", "see note #2"):
        with pytest.raises(ValueError, match="would not read as YAML text"):
            _comment(text)

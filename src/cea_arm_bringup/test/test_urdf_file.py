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

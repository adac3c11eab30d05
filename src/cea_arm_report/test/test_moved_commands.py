"""The old command names ``ros2 run cea_arm_model reproduce`` / ``beyond`` still work: one
deprecation line on stderr naming the new command, then the command itself (its --help
here: the installed executable, resolved as ``ros2 run`` does)."""

import subprocess
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix


@pytest.mark.parametrize("command", ["reproduce", "beyond"])
def test_the_old_name_forwards_with_a_deprecation_line(command):
    old = Path(get_package_prefix("cea_arm_model")) / "lib" / "cea_arm_model" / command
    new = Path(get_package_prefix("cea_arm_report")) / "lib" / "cea_arm_report" / command
    ran = {exe: subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=120) for exe in (old, new)}
    assert ran[old].returncode == ran[new].returncode == 0, ran[old].stderr[-2000:]
    assert ran[old].stdout == ran[new].stdout and ran[old].stdout.startswith(f"usage: {command}")
    assert ran[old].stderr.splitlines() == [
        f"{command}: `ros2 run cea_arm_model {command}` is deprecated; run `ros2 run cea_arm_report {command}`"]
    assert ran[new].stderr == ""

"""``ros2 run`` on a fresh install: build the workspace with colcon into a temporary folder,
resolve the executables users start (``EXECUTABLES``) through the ament index exactly as ``ros2 run``
does (package prefix from AMENT_PREFIX_PATH, then ``lib/<pkg>/<exe>``), and start it.

Nodes must come up (their name appears in the ROS graph) and exit 0 on SIGINT; the CLIs
answer ``--help``; ``replay`` plays a tiny bag recorded by the freshly built recorder.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from sensor_msgs.msg import JointState

from cea_arm_ros.processes import ProcessGroup, resolve_executable, ros_environment

REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("cea_arm_model", "cea_arm_report", "cea_arm_ros", "cea_arm_sim", "cea_arm_control", "cea_arm_planner", "cea_arm_bag",
            "cea_arm_bringup")
#: The executables users and launch files start by name (the README's package table lists them).
EXECUTABLES = {
    "cea_arm_sim": ("sim",),
    "cea_arm_bag": ("recorder", "replay", "bag"),
    "cea_arm_bringup": ("demo", "container"),
    "cea_arm_control": ("controller",),
    "cea_arm_planner": ("planner",),
    "cea_arm_report": ("reproduce", "beyond"),
    "cea_arm_model": ("reproduce", "beyond"),  # the old names, forwarding to cea_arm_report
}
NODES = {("cea_arm_sim", "sim"): "cea_arm_sim", ("cea_arm_bag", "recorder"): "cea_arm_recorder",
         ("cea_arm_control", "controller"): "cea_arm_controller", ("cea_arm_planner", "planner"): "cea_arm_planner"}
CLIS = (("cea_arm_bag", "bag"), ("cea_arm_report", "reproduce"), ("cea_arm_report", "beyond"), ("cea_arm_bringup", "demo"),
        ("cea_arm_bringup", "container"))
#: Old command names: they still answer, with one deprecation line naming the new command.
MOVED_CLIS = {("cea_arm_model", "reproduce"): "ros2 run cea_arm_report reproduce",
              ("cea_arm_model", "beyond"): "ros2 run cea_arm_report beyond"}
PYVER = f"python{sys.version_info.major}.{sys.version_info.minor}"


#: The interface packages scripts/build_interfaces.py built on the PyPI set-up: part of the
#: underlay, like the venv's ROS packages (absent where a ROS install provides them).
INTERFACES = REPO / "install" / "interfaces"


def _without_workspace(value: str | None) -> str:
    """A path list without the shared workspace's own packages (the test uses its own install);
    the interface packages stay, as an underlay would."""
    shared = str(REPO / "install")
    return os.pathsep.join(p for p in (value or "").split(os.pathsep)
                           if p and (not p.startswith(shared) or p.startswith(str(INTERFACES))))


def _underlay() -> list[str]:
    """AMENT_PREFIX_PATH entries below the fresh install: the interface packages, the venv."""
    return [*([str(INTERFACES)] if (INTERFACES / "share").is_dir() else []), sys.prefix]


@pytest.fixture(scope="module")
def fresh_install(tmp_path_factory):
    """(install folder, runtime environment) of a colcon build of src/ into a temporary folder."""
    tmp = tmp_path_factory.mktemp("ros2_run")
    colcon = shutil.which("colcon") or str(Path(sys.executable).parent / "colcon")
    env = dict(os.environ)
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(_underlay())
    env["PYTHONPATH"] = _without_workspace(env.get("PYTHONPATH"))
    build = subprocess.run(
        [colcon, "--log-base", str(tmp / "log"), "build", "--base-paths", str(REPO / "src"),
         "--build-base", str(tmp / "build"), "--install-base", str(tmp / "install"),
         "--event-handlers", "console_cohesion-", "summary-"],
        env=env, cwd=tmp, capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, f"colcon build failed:\n{build.stdout[-4000:]}\n{build.stderr[-4000:]}"
    install = tmp / "install"
    run_env = dict(os.environ)
    # numpy path: the kernels and their disk cache are the main install's (set-up warms them);
    # here a cold cache would make the simulator and the controller compile them (about 20 s).
    run_env["CEA_ARM_MODEL_NUMBA"] = "0"
    run_env["AMENT_PREFIX_PATH"] = os.pathsep.join([*(str(install / p) for p in PACKAGES), *_underlay()])
    run_env["PYTHONPATH"] = os.pathsep.join(
        [*(str(install / p / "lib" / PYVER / "site-packages") for p in PACKAGES),
         _without_workspace(os.environ.get("PYTHONPATH"))]).rstrip(os.pathsep)
    return install, run_env


def _resolve(install: Path, run_env: dict, monkeypatch, package: str, executable: str) -> Path:
    """What ``ros2 run package executable`` would run, checked to come from the fresh install."""
    from ament_index_python.packages import get_package_prefix

    monkeypatch.setenv("AMENT_PREFIX_PATH", run_env["AMENT_PREFIX_PATH"])
    prefix = Path(get_package_prefix(package))
    assert prefix == install / package
    path = prefix / "lib" / package / executable
    assert path.is_file() and os.access(path, os.X_OK), f"{path} missing or not executable"
    assert resolve_executable(package, executable) == path
    return path


@pytest.mark.slow
@pytest.mark.timeout(420)
def test_every_executable_runs_from_a_fresh_colcon_install(fresh_install, monkeypatch, ros_domain_id, ros_node,
                                                          tmp_path, sysh):
    install, run_env = fresh_install
    paths = {(pkg, exe): _resolve(install, run_env, monkeypatch, pkg, exe)
             for pkg, exes in EXECUTABLES.items() for exe in exes}

    # CLIs: --help answers with a usage text and exit status 0.
    env = ros_environment(ros_domain_id, base=run_env)
    helps = {key: subprocess.Popen([str(paths[key]), "--help"], env=env, stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True) for key in CLIS}  # all at once
    helps.update({key: subprocess.Popen([str(paths[key]), "--help"], env=env, stdout=subprocess.PIPE,
                                        stderr=subprocess.PIPE, text=True) for key in MOVED_CLIS})
    for key, proc in helps.items():
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, f"{key} --help exited {proc.returncode}: {err[-2000:]}"
        assert "usage" in out.lower(), f"{key} --help printed no usage:\n{out[:500]}"
        if key in MOVED_CLIS:
            assert "deprecated" in err and MOVED_CLIS[key] in err, f"{key}: no deprecation line:\n{err[-500:]}"

    # Nodes: all four at once (recording a tiny bag), up in the graph, then SIGINT -> exit 0.
    bag = tmp_path / "tiny.mcap"
    group = ProcessGroup(env=env, log_dir=tmp_path / "logs")
    try:
        args = {"recorder": ["-p", f"output:={bag}"], "sim": ["-p", "mode:=lockstep"]}
        procs = {key: group.start_command([str(paths[key]), "--ros-args", *args.get(key[1], [])], name=key[1])
                 for key in NODES}
        sysh.wait_nodes(ros_node, {"/" + n for n in NODES.values()}, 120.0, group)
        states = []
        ros_node.node.create_subscription(JointState, "/joint_states", states.append, 100)
        assert ros_node.spin_until(lambda: len(states) > 20, 60.0), "the fresh sim + controller do not run"
        ros_node.spin(0.5)
        for key in (("cea_arm_bag", "recorder"), ("cea_arm_planner", "planner"),
                    ("cea_arm_control", "controller"), ("cea_arm_sim", "sim")):
            code = group.stop(procs[key], timeout=20.0)
            assert code == 0, f"{key} exited {code} on SIGINT:\n{procs[key].log_text()[-3000:]}"

        # replay: the tiny bag back on /joint_states (10 times faster than recorded); it ends by
        # itself with status 0.
        states.clear()
        # wait_for: it plays once our subscription is matched (a tiny bag is over in well under
        # a second, before a graph query could see the node).
        replay = group.start_command([str(paths[("cea_arm_bag", "replay")]), str(bag), "--ros-args",
                                      "-p", "wait_for:=[/joint_states]", "-p", "rate:=10.0"], name="replay")
        assert ros_node.spin_until(lambda: len(states) > 10, 60.0), "replay published no joint_states"
        assert replay.popen.wait(timeout=120) == 0, replay.log_text()[-3000:]
        info = subprocess.run([str(paths[("cea_arm_bag", "bag")]), "info", str(bag)], env=env,
                              capture_output=True, text=True, timeout=120)
        assert info.returncode == 0 and "joint_states" in info.stdout, info.stdout + info.stderr
    finally:
        group.close()


@pytest.mark.parametrize("package", PACKAGES)
def test_package_metadata(package, fresh_install):
    install, _ = fresh_install
    src = REPO / "src" / package
    root = ET.parse(src / "package.xml").getroot()
    assert root.tag == "package" and root.attrib.get("format") == "3"
    assert root.findtext("name") == package
    assert root.findtext("export/build_type") == "ament_python"
    cfg = (src / "setup.cfg").read_text()
    assert f"install_scripts=$base/lib/{package}" in cfg.replace(" ", "")
    assert (src / "resource" / package).is_file()
    assert (install / package / "share" / "ament_index" / "resource_index" / "packages" / package).is_file()
    assert (install / package / "share" / package / "package.xml").is_file()

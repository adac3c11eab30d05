"""Every package declares in its ``package.xml``, by rosdep key, what it imports.

A package's code (``src/<pkg>/<pkg>/**/*.py``) needs an ``exec_depend`` (or ``depend``)
for each import; its tests (``src/<pkg>/test/**/*.py``) need a ``test_depend`` or an
``exec_depend``. Three things a test uses without an import count too: a fixture of
``cea_arm_ros.testing`` (``ros_node``, ``processes``, ...) needs ``cea_arm_ros``; a call
that names a ROS package as its first argument (``processes.start("cea_arm_sim", "sim")``,
``get_package_prefix("cea_arm_model")``) needs that package; a pytest marker of a plugin
(``pytest.mark.timeout``) needs the plugin. Standard-library modules, relative imports,
the package itself and the test directory's own modules are not dependencies.

A ROS package's import name is its rosdep key (rclpy, sensor_msgs, cea_arm_model, ...:
whatever the ament index or ``src/`` holds, and the Jazzy packages this set-up cannot
install, ``JAZZY_PACKAGES_NOT_ON_PYPI``); every other import is looked up in
``ROSDEP_KEYS``. A library without a rosdep key cannot be declared: its package.xml says
so in a comment, ``<!-- exec_depend without a rosdep key: NAME ... -->`` (or
``test_depend``), and README.md lists it.
"""

from __future__ import annotations

import ast
import re
import sys
from functools import lru_cache
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

REPO = Path(__file__).resolve().parents[2]
PACKAGES = sorted(p.parent for p in (REPO / "src").glob("*/package.xml"))

# Import name -> rosdep key (rosdistro's rosdep/python.yaml, or the ROS package that ships
# the module), for every import that is not a ROS package; None: no rosdep key exists.
ROSDEP_KEYS = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "matplotlib": "python3-matplotlib",
    "mpl_toolkits": "python3-matplotlib",  # mplot3d ships inside matplotlib
    "PIL": "python3-pil",
    "yaml": "python3-yaml",
    "numba": "python3-numba",
    "pytest": "python3-pytest",
    "pytest_timeout": "python3-pytest-timeout",
    "pinocchio": "pinocchio",  # ros-jazzy-pinocchio; the PyPI wheel is `pin`
    "mcap": None,  # PyPI mcap
    "rosbags": "python3-rosbags-pip",  # rosdep installs PyPI rosbags with pip
    "pytest_rerunfailures": None,  # PyPI pytest-rerunfailures
}
# pytest markers defined by a plugin -> the plugin's import name (a key of ROSDEP_KEYS).
PLUGIN_MARKERS = {"timeout": "pytest_timeout", "flaky": "pytest_rerunfailures"}
# (package, import) that the package's code imports inside the one function that needs
# it, for its tests and benchmarks only: a test_depend is enough.
TEST_ONLY_IMPORTS = {("cea_arm_model", "pinocchio")}
# (package, import) of a command forwarding, inside the function that runs it, to a package that
# depends on this one: an old command name to the package it moved to (cea_arm_model's
# reproduce), `bag rerun` to cea_arm_bringup's rerun (it starts the stack). Declaring it would be a
# cycle. The package.xml says so in a comment naming the import.
FORWARDED_COMMANDS = {("cea_arm_model", "cea_arm_report"), ("cea_arm_bag", "cea_arm_bringup")}
# ROS 2 Jazzy packages that a Jazzy install has and this repository's PyPI set-up does not
# (so neither its ament index nor src/ knows them): declared by name all the same, as
# rosdep keys. cea_arm_bringup's launch file is read by launch_xml/launch_ros and may start
# robot_state_publisher.
JAZZY_PACKAGES_NOT_ON_PYPI = frozenset({"launch", "launch_ros", "launch_xml", "robot_state_publisher"})
# The package whose fixtures the workspace's conftest.py loads for every test.
FIXTURE_PACKAGE = "cea_arm_ros"

NO_KEY_COMMENT = re.compile(r"\b(exec|test)_depend without a rosdep key: ([A-Za-z0-9_.-]+)")


@lru_cache(maxsize=None)
def ros_packages() -> frozenset:
    """Names of the ROS packages installed (ament index), in ``src/``, or of Jazzy and not
    installable here (``JAZZY_PACKAGES_NOT_ON_PYPI``)."""
    from ament_index_python.packages import get_packages_with_prefixes

    return frozenset(get_packages_with_prefixes()) | {p.name for p in PACKAGES} | JAZZY_PACKAGES_NOT_ON_PYPI


@lru_cache(maxsize=None)
def ros_fixtures() -> frozenset:
    """Names of the fixtures that ``cea_arm_ros.testing`` defines."""
    path = REPO / "src" / FIXTURE_PACKAGE / FIXTURE_PACKAGE / "testing.py"
    tree = ast.parse(path.read_text(), filename=str(path))
    return frozenset(
        node.name for node in tree.body if isinstance(node, ast.FunctionDef)
        and any("fixture" in ast.unparse(d) for d in node.decorator_list))


def uses(path: Path, packages: frozenset, fixtures: frozenset) -> dict[str, int]:
    """What ``path`` needs -> the first line needing it: the top-level module of every
    absolute import, the plugin of every plugin marker, ``FIXTURE_PACKAGE`` for a fixture
    of it taken as an argument, and the ROS package named by a call's first argument."""
    tree = ast.parse(path.read_text(), filename=str(path))
    found: dict[str, int] = {}
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names = [node.module]
        elif (isinstance(node, ast.Attribute) and node.attr in PLUGIN_MARKERS
              and isinstance(node.value, ast.Attribute) and node.value.attr == "mark"):
            names = [PLUGIN_MARKERS[node.attr]]
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            if any(arg.arg in fixtures for arg in node.args.args):
                names = [FIXTURE_PACKAGE]
        elif (isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant)
              and node.args[0].value in packages):
            names = [node.args[0].value]
        for name in names:
            top = name.split(".")[0]
            found[top] = min(found.get(top, node.lineno), node.lineno)
    return found


def manifest_problems(package_dir: Path, packages: frozenset, fixtures: frozenset) -> list[str]:
    """Every use in ``package_dir`` that its package.xml does not declare, and every
    declared key that is neither a ROS package nor a value of ``ROSDEP_KEYS`` (one message each)."""
    manifest = package_dir / "package.xml"
    pkg = parse_package(str(manifest))
    exec_keys = {d.name for d in pkg.exec_depends}
    test_keys = {d.name for d in pkg.test_depends}
    text = manifest.read_text()
    no_key = {(kind, name) for comment in re.findall(r"<!--(.*?)-->", text, re.S)
              for kind, name in NO_KEY_COMMENT.findall(comment)}
    known_keys = set(packages) | {k for k in ROSDEP_KEYS.values() if k}
    problems = [f"{manifest}: declares '{key}', which is neither a ROS package nor a rosdep key of "
                f"ROSDEP_KEYS in {Path(__file__).name}" for key in sorted((exec_keys | test_keys) - known_keys)]
    test_dir = package_dir / "test"
    local_test_modules = {p.stem for p in test_dir.rglob("*.py")}
    sources = [(p, "code") for p in sorted((package_dir / pkg.name).rglob("*.py"))]
    sources += [(p, "test") for p in sorted(test_dir.rglob("*.py"))]
    for path, part in sources:
        for module, line in uses(path, packages, fixtures).items():
            if (module == pkg.name or module in sys.stdlib_module_names
                    or (part == "test" and module in local_test_modules)):
                continue
            where = f"{path}:{line}: '{module}'"
            if module in ROSDEP_KEYS:
                key = ROSDEP_KEYS[module]
            elif module in packages:
                key = module
            else:
                problems.append(f"{where} has no rosdep key in ROSDEP_KEYS of {Path(__file__).name} "
                                f"and is not a ROS package: add its key there, then declare it in {manifest}")
                continue
            if part == "code" and (pkg.name, module) in FORWARDED_COMMANDS:
                if module not in text:
                    problems.append(f"{where} forwards an old command name; {manifest} must say so in a comment")
                continue
            test_ok = part == "test" or (pkg.name, module) in TEST_ONLY_IMPORTS
            kinds = ("exec", "test") if test_ok else ("exec",)
            if key is None:
                if not any((kind, module) in no_key for kind in kinds):
                    problems.append(f"{where} has no rosdep key and {manifest} has no comment "
                                    f"'<!-- {kinds[-1]}_depend without a rosdep key: {module} -->'")
            elif key not in exec_keys and not (test_ok and key in test_keys):
                tag = "test_depend" if test_ok else "exec_depend"
                problems.append(f"{where} (rosdep key '{key}') is not declared in {manifest}: "
                                f"add <{tag}>{key}</{tag}>")
    return problems


@pytest.mark.parametrize("package_dir", PACKAGES, ids=[p.name for p in PACKAGES])
def test_package_declares_what_it_uses(package_dir):
    problems = manifest_problems(package_dir, ros_packages(), ros_fixtures())
    assert not problems, "\n".join(problems)


def test_readme_lists_the_dependencies_without_a_rosdep_key():
    paragraphs = (REPO / "README.md").read_text().split("\n\n")
    listing = "\n".join(p for p in paragraphs if "without a rosdep key" in p)
    for name, key in ROSDEP_KEYS.items():
        if key is None:
            assert f"`{name}`" in listing, f"README.md's paragraph on dependencies without a rosdep key omits `{name}`"
        else:
            assert f"`{name}`" not in listing, f"README.md says `{name}` has no rosdep key; it has {key}"


def _write_package(root: Path, exec_depends=(), test_depends=(), comments=(), code="", test="") -> Path:
    """A package ``demo_pkg`` in ``root``: its package.xml, one module, one test and a test helper."""
    package_dir = root / "demo_pkg"
    (package_dir / "demo_pkg").mkdir(parents=True)
    (package_dir / "test").mkdir()
    deps = [f"<exec_depend>{d}</exec_depend>" for d in exec_depends]
    deps += [f"<test_depend>{d}</test_depend>" for d in test_depends]
    deps += [f"<!-- {c} -->" for c in comments]
    (package_dir / "package.xml").write_text(
        '<?xml version="1.0"?>\n<package format="3">\n  <name>demo_pkg</name>\n  <version>0.1.0</version>\n'
        "  <description>d</description>\n  <maintainer email=\"m@example.com\">m</maintainer>\n"
        "  <license>Apache-2.0</license>\n  " + "\n  ".join(deps) + "\n"
        "  <export><build_type>ament_python</build_type></export>\n</package>\n")
    (package_dir / "demo_pkg" / "__init__.py").write_text(code)
    (package_dir / "test" / "test_demo.py").write_text(test)
    (package_dir / "test" / "helper.py").write_text("")
    return package_dir


CODE = "import os\nfrom . import helper\nimport demo_pkg.sub\nimport numpy as np\nfrom rclpy.node import Node\n"
TEST = ("import pytest\nimport helper\nimport yaml\n\n\n@pytest.mark.timeout(5)\n"
        "def test_x(ros_node, processes):\n    processes.start(\"demo_sim\", \"sim\")\n")
PACKAGES_SEEN = frozenset({"rclpy", "cea_arm_ros", "demo_sim", "demo_pkg"})
FIXTURES = frozenset({"ros_node", "processes"})


def test_an_undeclared_use_fails_and_names_file_import_and_manifest(tmp_path):
    package_dir = _write_package(tmp_path, exec_depends=["rclpy"], code=CODE, test=TEST)
    problems = manifest_problems(package_dir, PACKAGES_SEEN, FIXTURES)
    manifest = package_dir / "package.xml"
    expected = {  # (file:line, use, key, tag)
        ("demo_pkg/__init__.py:4", "numpy", "python3-numpy", "exec_depend"),
        ("test/test_demo.py:1", "pytest", "python3-pytest", "test_depend"),
        ("test/test_demo.py:3", "yaml", "python3-yaml", "test_depend"),
        ("test/test_demo.py:6", "pytest_timeout", "python3-pytest-timeout", "test_depend"),
        ("test/test_demo.py:7", "cea_arm_ros", "cea_arm_ros", "test_depend"),
        ("test/test_demo.py:8", "demo_sim", "demo_sim", "test_depend"),
    }
    assert len(problems) == len(expected), "\n".join(problems)
    for where, use, key, tag in expected:
        assert any(f"{package_dir / where}: '{use}'" in p and f"<{tag}>{key}</{tag}>" in p and str(manifest) in p
                   for p in problems), (where, use, problems)
    # Declared, the same package passes: os, the relative import, demo_pkg itself, rclpy,
    # the test's own helper module were never problems.
    declared = _write_package(tmp_path / "ok", exec_depends=["rclpy", "python3-numpy"],
                              test_depends=["python3-pytest", "python3-yaml", "python3-pytest-timeout",
                                            "cea_arm_ros", "demo_sim"], code=CODE, test=TEST)
    assert manifest_problems(declared, PACKAGES_SEEN, FIXTURES) == []


def test_a_test_depend_does_not_cover_the_package_code(tmp_path):
    package_dir = _write_package(tmp_path, test_depends=["python3-numpy"], code="import numpy\n")
    (problem,) = manifest_problems(package_dir, PACKAGES_SEEN, FIXTURES)
    assert "'numpy'" in problem and "<exec_depend>python3-numpy</exec_depend>" in problem


def test_an_unknown_import_or_key_fails(tmp_path):
    package_dir = _write_package(tmp_path, exec_depends=["python3-mcap"], code="import not_a_known_lib\n")
    problems = manifest_problems(package_dir, PACKAGES_SEEN, FIXTURES)
    assert len(problems) == 2, problems
    assert any("declares 'python3-mcap'" in p for p in problems)
    assert any("'not_a_known_lib' has no rosdep key in ROSDEP_KEYS" in p for p in problems)


def test_a_library_without_rosdep_key_needs_the_comment_of_its_kind(tmp_path):
    code, test = "import mcap\n", "import pytest_rerunfailures\n"
    bare = _write_package(tmp_path / "bare", code=code, test=test)
    problems = manifest_problems(bare, PACKAGES_SEEN, FIXTURES)
    assert len(problems) == 2 and all("has no rosdep key and" in p for p in problems), problems
    swapped = _write_package(tmp_path / "swapped", code=code, test=test,
                             comments=["test_depend without a rosdep key: mcap"])
    (problem,) = [p for p in manifest_problems(swapped, PACKAGES_SEEN, FIXTURES) if "'mcap'" in p]
    assert "exec_depend without a rosdep key: mcap" in problem
    commented = _write_package(tmp_path / "commented", code=code, test=test,
                               comments=["exec_depend without a rosdep key: mcap (PyPI mcap)",
                                         "test_depend without a rosdep key: pytest_rerunfailures"])
    assert manifest_problems(commented, PACKAGES_SEEN, FIXTURES) == []


#: The layers of doc/architecture.md: a package's code may use only packages of a lower layer
#: (the node packages of layer 3 use no other node package; cea_arm_ros and cea_arm_report,
#: both on layer 2, use neither the other).
LAYERS = {"cea_arm_model": 1, "cea_arm_ros": 2, "cea_arm_report": 2, "cea_arm_sim": 3, "cea_arm_control": 3,
          "cea_arm_planner": 3, "cea_arm_bag": 3, "cea_arm_bringup": 4}


def test_every_package_has_a_layer():
    assert sorted(LAYERS) == sorted(p.name for p in PACKAGES), "add the package to LAYERS (and doc/architecture.md)"


@pytest.mark.parametrize("package_dir", PACKAGES, ids=[p.name for p in PACKAGES])
def test_code_uses_only_lower_layers(package_dir):
    """Every package of src/ that the package's code (not its tests) imports, and every one its
    package.xml runs with (exec_depend), lies on a lower layer than its own."""
    pkg = parse_package(str(package_dir / "package.xml"))
    used = {name for path in sorted((package_dir / pkg.name).rglob("*.py"))
            for name in uses(path, frozenset(LAYERS), frozenset()) if name in LAYERS}
    used |= {d.name for d in pkg.exec_depends if d.name in LAYERS}
    used -= {pkg.name} | {module for name, module in FORWARDED_COMMANDS if name == pkg.name}
    wrong = sorted(name for name in used if LAYERS[name] >= LAYERS[pkg.name])
    assert not wrong, f"{pkg.name} (layer {LAYERS[pkg.name]}) uses {wrong}, not below it (doc/architecture.md)"

"""The stack's parameter file (config/stack.yaml) against the nodes' parameter specs.

Every key it sets must be a declared parameter of the node(s) its section targets, with a
value that node accepts; a ``/**`` key must be one several nodes declare; no key is written
twice. The controller and the planner share ``kp``: same name, same default, the design.
"""

from pathlib import Path

import numpy as np
import pytest
import yaml

from cea_arm_bag.recorder import PARAMETERS as RECORDER
from cea_arm_bringup.arm_markers import PARAMETERS as MARKERS
from cea_arm_control.controller_node import parameter_spec as controller_spec
from cea_arm_model import load_params
from cea_arm_model.control_design import design_pd_gains
from cea_arm_planner.planner_node import parameter_spec as planner_spec
from cea_arm_sim.sim_node import parameter_spec as sim_spec

STACK_FILE = Path(__file__).resolve().parents[1] / "config" / "stack.yaml"
#: Parameters rclpy declares on every node.
RCLPY_PARAMETERS = {"use_sim_time": bool, "start_type_description_service": bool}


@pytest.fixture(scope="module")
def specs():
    arm = load_params()
    return {"cea_arm_sim": sim_spec(arm), "cea_arm_controller": controller_spec(arm),
            "cea_arm_planner": planner_spec(), "cea_arm_recorder": RECORDER, "cea_arm_markers": MARKERS}


@pytest.fixture(scope="module")
def stack():
    doc = yaml.safe_load(STACK_FILE.read_text())
    assert isinstance(doc, dict) and set(doc) == {"/**", "cea_arm_sim", "cea_arm_controller", "cea_arm_planner",
                                                  "cea_arm_recorder", "cea_arm_markers"}, f"sections: {list(doc)}"
    sections = {}
    for node, section in doc.items():
        assert set(section) == {"ros__parameters"}, f"{node}: {list(section)}"
        sections[node] = section["ros__parameters"] or {}
    return sections


def _check(spec, name, value):
    """Raises unless ``spec`` (or rclpy) declares ``name`` and accepts ``value``."""
    if name in RCLPY_PARAMETERS:
        assert type(value) is RCLPY_PARAMETERS[name], f"{name}: {value!r}"
    else:
        spec.check(name, value)


def test_every_node_key_is_a_declared_parameter_with_a_value_the_node_accepts(specs, stack):
    for node, values in stack.items():
        if node == "/**":
            continue
        for name, value in values.items():
            assert name in RCLPY_PARAMETERS or name in specs[node].params, f"{node} declares no parameter {name}"
            _check(specs[node], name, value)


def test_every_shared_key_is_declared_by_several_nodes_and_written_once(specs, stack):
    for name, value in stack["/**"].items():
        declaring = [node for node, spec in specs.items() if name in spec.params or name in RCLPY_PARAMETERS]
        assert len(declaring) >= 2, f"/**: {name} is declared by {declaring} only: put it in that node's section"
        for node in declaring:
            _check(specs[node], name, value)
    for node, values in stack.items():
        if node != "/**":
            assert not set(values) & set(stack["/**"]), f"{node} repeats {set(values) & set(stack['/**'])} of /**"


def test_the_installed_stack_file_is_the_committed_one():
    from ament_index_python.packages import get_package_share_directory

    installed = Path(get_package_share_directory("cea_arm_bringup")) / "config" / "stack.yaml"
    assert installed.read_text() == STACK_FILE.read_text(), "rebuild: the installed stack.yaml differs"


def test_the_planner_bound_takes_the_controller_gains(specs):
    """kp: one parameter name and one default for both nodes, the design at 1 ms (an independent
    computation), so a kp set in /** reaches the controller's law and the planner's bound alike."""
    controller, planner = specs["cea_arm_controller"]["kp"], specs["cea_arm_planner"]["kp"]
    assert controller.type == planner.type and controller.default == planner.default
    assert "must equal the controller's kp" in planner.description
    np.testing.assert_allclose(planner.default, design_pd_gains(load_params(), 1e-3).kp, rtol=1e-12)
    controller_law, planner_law = specs["cea_arm_controller"]["law"], specs["cea_arm_planner"]["law"]
    assert (controller_law.type, controller_law.default, controller_law.read_only) == \
        (planner_law.type, planner_law.default, planner_law.read_only) == (str, "pd_gravity", True)


def test_rcl_reads_the_stack_file_as_written(stack, ros_domain_id):
    """rcl's params-file parser gives each node the /** values and those of its own section."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(args=["stack", "--ros-args", "--params-file", str(STACK_FILE)], context=context, domain_id=ros_domain_id)
    try:
        for node_name in ("cea_arm_sim", "cea_arm_controller", "cea_arm_planner", "cea_arm_recorder", "cea_arm_markers"):
            node = rclpy.create_node(node_name, context=context, start_parameter_services=False)
            try:
                overrides = {name: p.value for name, p in node._parameter_overrides.items()}
            finally:
                node.destroy_node()
            assert overrides == {**stack["/**"], **stack[node_name]}, node_name
    finally:
        rclpy.try_shutdown(context=context)

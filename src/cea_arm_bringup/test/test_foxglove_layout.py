"""The shipped Foxglove layout: valid JSON, panels laid out, every topic and field it plots exists."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from cea_arm_bringup.demo_analysis import Thresholds
from cea_arm_model import load_params

LAYOUT = Path(__file__).resolve().parents[1] / "foxglove" / "cea_arm_layout.json"
SAMPLE_BAG = Path(__file__).resolve().parents[3] / "bags" / "sample_demo.mcap"
#: The view's topics (arm_markers): the sample run has them, as every demo bag.
VIEW_TOPICS = {"/arm_markers": "visualization_msgs/msg/MarkerArray", "/robot_description": "std_msgs/msg/String",
               "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray", "/tf": "tf2_msgs/msg/TFMessage",
               "/tf_static": "tf2_msgs/msg/TFMessage"}
PATH = re.compile(r"^(?P<topic>/[A-Za-z0-9_/]+)\.(?P<field>[a-z_]+)\[(?P<index>\d+)\]$")


def demo_topics() -> dict:
    """topic -> type of the demo's bag (the sample run), which holds the view's topics too."""
    from cea_arm_bag import BagReader

    with BagReader(SAMPLE_BAG) as bag:
        topics = {t: s.type_name for t, s in bag.topics.items()}
    assert VIEW_TOPICS.items() <= topics.items(), f"the sample bag lacks the view's topics: {sorted(topics)}"
    return topics


def leaves(node) -> list:
    """Panel ids of a layout tree (a string, or a split with 'first' and 'second')."""
    if isinstance(node, str):
        return [node]
    assert set(node) >= {"first", "second", "direction"}, node
    return leaves(node["first"]) + leaves(node["second"])


@pytest.fixture(scope="module")
def layout():
    return json.loads(LAYOUT.read_text())


def test_every_panel_is_laid_out_and_configured(layout):
    ids = leaves(layout["layout"])
    assert sorted(ids) == sorted(layout["configById"])
    assert {i.split("!")[0] for i in ids} == {"3D", "Plot", "DiagnosticSummary"}


def test_diagnostics_panel_reads_the_stacks_health_topic(layout):
    """Foxglove's diagnostics summary (panel type DiagnosticSummary) on /diagnostics, which
    the demo's bag records (every node's 1 Hz status, cea_arm_ros.diagnostics)."""
    (panel,) = [c for i, c in layout["configById"].items() if i.startswith("DiagnosticSummary!")]
    assert panel["topicToRender"] == "/diagnostics" and panel["minLevel"] == 0
    assert demo_topics()["/diagnostics"] == "diagnostic_msgs/msg/DiagnosticArray"


def test_the_sample_run_is_healthy_on_diagnostics():
    """What the panel shows of the sample run: no node in ERROR (a lockstep run has no
    deadline, so update times carry no level), every node reporting."""
    from cea_arm_bag import BagReader

    levels, names = {}, set()
    with BagReader(SAMPLE_BAG) as bag:
        for _, array in bag.deserialized("/diagnostics"):
            for status in array.status:
                level = status.level[0] if isinstance(status.level, bytes) else status.level
                names.add(status.name.split(":")[0])
                if level >= 2:
                    levels[status.name] = status.message
    assert levels == {}, f"statuses in ERROR or STALE: {levels}"
    assert {"/cea_arm_sim", "/cea_arm_controller", "/cea_arm_planner", "/cea_arm_recorder", "/cea_arm_markers"} <= names


def test_3d_panel_shows_the_markers_in_base(layout):
    (panel,) = [c for i, c in layout["configById"].items() if i.startswith("3D!")]
    assert panel["followTf"] == "base"
    assert panel["topics"] == {"/arm_markers": {"visible": True}}
    assert demo_topics()["/arm_markers"] == "visualization_msgs/msg/MarkerArray"


def test_3d_panel_draws_the_urdf_from_robot_description_and_tf(layout):
    """A URDF layer on the /robot_description topic, posed by /tf and /tf_static (the demo's bag
    has all three), its frames unprefixed as arm_markers publishes them."""
    (panel,) = [c for i, c in layout["configById"].items() if i.startswith("3D!")]
    (urdf,) = [layer for layer in panel["layers"].values() if layer["layerId"] == "foxglove.Urdf"]
    assert urdf["sourceType"] == "topic" and urdf["topic"] == "/robot_description" and urdf["visible"]
    assert urdf["framePrefix"] == ""
    topics = demo_topics()
    assert topics["/tf"] == topics["/tf_static"] == "tf2_msgs/msg/TFMessage"


def test_plotted_topics_and_fields_exist(layout):
    from cea_arm_bag.types import message_class

    topics = demo_topics()
    plotted = set()
    for panel_id, config in layout["configById"].items():
        if not panel_id.startswith("Plot!"):
            continue
        for path in config["paths"]:
            value = path["value"]
            try:
                float(value)             # a number: a reference line
                continue
            except ValueError:
                pass
            m = PATH.match(value)
            assert m, f"{panel_id}: unexpected path {value!r}"
            topic, field, index = m["topic"], m["field"], int(m["index"])
            assert topic in topics, f"{panel_id}: {topic} is not a topic of the demo's bag ({sorted(topics)})"
            fields = message_class(topics[topic]).get_fields_and_field_types()
            assert field in fields, f"{panel_id}: {topics[topic]} has no field {field}"
            assert 0 <= index < 6
            plotted.add((topic, field, index))
    for topic, field in (("/joint_states", "position"), ("/tracking_error", "position"), ("/joint_states", "effort")):
        assert {(topic, field, i) for i in range(6)} <= plotted, f"{topic}.{field}: not every joint plotted"


def reference_lines(config) -> set:
    out = set()
    for path in config["paths"]:
        try:
            out.add(float(path["value"]))
        except ValueError:
            pass
    return out


def test_reference_lines_are_the_band_and_the_torque_limits(layout):
    by_field = {}
    for panel_id, config in layout["configById"].items():
        if panel_id.startswith("Plot!"):
            fields = {PATH.match(p["value"])["topic"] + "." + PATH.match(p["value"])["field"]
                      for p in config["paths"] if PATH.match(p["value"])}
            (field,) = fields
            by_field[field] = reference_lines(config)
    band = Thresholds().tracking_error                                  # the demo's criterion, 0.05 rad
    assert by_field["/tracking_error.position"] == {band, -band}
    limits = np.unique(load_params().torque_limit)
    assert by_field["/joint_states.effort"] == set(limits) | set(-limits)
    assert by_field["/joint_states.position"] == set()

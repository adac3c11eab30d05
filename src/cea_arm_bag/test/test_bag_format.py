"""The bag format (rosbag2's MCAP form) and the bag CLI, on bags written in the test."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from bag_helpers import JOINTS, reliable_qos_yaml, run_bag, write_run  # noqa: E402

from cea_arm_bag import BagError, BagExistsError, BagReader, BagWriter, full_message_definition  # noqa: E402

SEP = "=" * 80 + "\n"


def msg_file(pkg: str, name: str) -> str:
    return (Path(sys.prefix) / "share" / pkg / "msg" / f"{name}.msg").read_text()


def test_schema_text_is_rosbag2_concatenation():
    # Built by hand from the .msg files: JointState -> std_msgs/Header -> builtin_interfaces/Time.
    expected = (msg_file("sensor_msgs", "JointState") + "\n" + SEP + "MSG: std_msgs/Header\n"
                + msg_file("std_msgs", "Header") + "\n" + SEP + "MSG: builtin_interfaces/Time\n"
                + msg_file("builtin_interfaces", "Time"))
    assert full_message_definition("sensor_msgs/msg/JointState") == ("ros2msg", expected)
    # Each dependency only once (Time appears in Header and in the Clock root).
    encoding, text = full_message_definition("trajectory_msgs/msg/JointTrajectory")
    assert encoding == "ros2msg"
    assert text.count("MSG: builtin_interfaces/Time\n") == 1
    assert text.count("MSG: builtin_interfaces/Duration\n") == 1
    assert text.startswith(msg_file("trajectory_msgs", "JointTrajectory"))


def test_schema_parses_and_hash_matches_rosbags(tmp_path):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    _, text = full_message_definition("sensor_msgs/msg/JointState")
    parts = text.split("\n" + SEP)
    names = ["sensor_msgs/msg/JointState"] + [p.split("\n", 1)[0].removeprefix("MSG: ") for p in parts[1:]]
    bodies = [parts[0]] + [p.split("\n", 1)[1] for p in parts[1:]]
    for name, body in zip(names, bodies):
        full = name if "/msg/" in name else name.replace("/", "/msg/")
        parsed = get_types_from_msg(body, full)
        assert [f[0] for f in parsed[full][1]] == [f[0] for f in store.fielddefs[full][1]]


def test_channel_metadata_and_rosbag2_record(tmp_path, ros_domain_id):
    import yaml
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosbags.typesys import Stores, get_typestore

    path = tmp_path / "run.mcap"
    n = write_run(path, 50)
    with BagReader(path) as bag:
        assert bag.header.profile == "ros2"
        meta = bag.topics["/joint_states"].metadata
        assert set(meta) == {"offered_qos_profiles", "topic_type_hash"}
        profile = yaml.safe_load(meta["offered_qos_profiles"])[0]
        assert list(profile) == ["history", "depth", "reliability", "durability", "deadline", "lifespan",
                                 "liveliness", "liveliness_lease_duration", "avoid_ros_namespace_conventions"]
        assert profile["reliability"] == "reliable" and profile["history"] == "keep_last"
        assert profile["deadline"] == {"sec": 0, "nsec": 0}  # rclpy's default: unspecified
        assert not meta["offered_qos_profiles"].endswith("\n")
        info = bag.rosbag2_metadata
        assert info["version"] == 9 and info["ros_distro"] == "jazzy" and info["storage_identifier"] == "mcap"
        assert info["message_count"] == 4 * n == bag.message_count
        counts = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
        assert counts == {"/joint_states": n, "/tracking_error": n, "/effort_commands": n, "/clock": n}
        assert info["relative_file_paths"] == ["run.mcap"]
    # The type hash a live publisher reports equals rosbags' independent RIHS01 computation.
    store = get_typestore(Stores.ROS2_JAZZY)
    import rclpy
    from rclpy.context import Context
    from sensor_msgs.msg import JointState
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain_id)
    try:
        node = rclpy.create_node("hash_probe", context=ctx, start_parameter_services=False)
        node.create_publisher(JointState, "/hash_probe_js", QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        info = node.get_publishers_info_by_topic("/hash_probe_js")
        assert str(info[0].topic_type_hash) == store.hash_rihs01("sensor_msgs/msg/JointState")
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_round_trip_mcap_crc_and_rosbags(tmp_path):
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    path = tmp_path / "run.mcap"
    n = write_run(path, 300)
    with open(path, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        counts = {}
        for _s, ch, _m in reader.iter_messages():
            counts[ch.topic] = counts.get(ch.topic, 0) + 1
        assert reader.get_summary().chunk_indexes and all(
            ci.message_index_length > 0 for ci in reader.get_summary().chunk_indexes)
    assert counts == {"/joint_states": n, "/tracking_error": n, "/effort_commands": n, "/clock": n}
    with AnyReader([path]) as reader:
        seen = 0
        positions = []
        for conn, _t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            seen += 1
            if conn.topic == "/joint_states":
                assert list(msg.name) == JOINTS
                positions.append(msg.position[0])
        assert seen == 4 * n and len(positions) == n


def test_never_overwrites(tmp_path):
    path = tmp_path / "x.mcap"
    path.write_bytes(b"keep")
    with pytest.raises(BagExistsError, match="refusing to overwrite"):
        BagWriter(path)
    assert path.read_bytes() == b"keep"


def test_info_reports_counts_and_rates(tmp_path):
    path = tmp_path / "run.mcap"
    write_run(path, 1001)
    res = run_bag("info", path)
    assert res.returncode == 0, res.stderr
    line = next(x for x in res.stdout.splitlines() if "/joint_states" in x)
    assert "Count: 1001" in line and "Mean rate: 1000.0 Hz" in line
    assert "Duration:          1.000000000s" in res.stdout


def test_check_passes_good_run_and_fails_injected_error(tmp_path):
    good, bad, gappy = tmp_path / "good.mcap", tmp_path / "bad.mcap", tmp_path / "gap.mcap"
    write_run(good, 400)
    write_run(bad, 400, error_joint=2, error=0.08)
    write_run(gappy, 400, skip=(200, 201, 202))
    res = run_bag("check", good)
    assert res.returncode == 0, res.stdout + res.stderr
    res = run_bag("check", bad)
    assert res.returncode == 1
    assert "FAIL  max tracking error joint3: 0.0800" in res.stdout
    assert "PASS  max tracking error joint1" in res.stdout
    res = run_bag("check", gappy)
    assert res.returncode == 1 and "FAIL  no gaps in joint_states" in res.stdout and "1 gaps (~3 missing)" in res.stdout
    assert run_bag("check", bad, "--max-tracking-error", "0.1").returncode == 0


def test_export_and_plot(tmp_path):
    import csv

    path = tmp_path / "run.mcap"
    write_run(path, 120)
    res = run_bag("export", path, "-o", tmp_path / "csv")
    assert res.returncode == 0, res.stderr
    with open(tmp_path / "csv" / "joint_states.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 120 and rows[0]["name.5"] == "joint6" and "position.5" in rows[0]
    res = run_bag("plot", path, "-o", tmp_path / "png")
    assert res.returncode == 0, res.stderr
    for name in ("positions", "velocities", "torques", "tracking_error"):
        assert (tmp_path / "png" / f"{name}.png").stat().st_size > 10_000


def test_recover_truncated_and_corrupt(tmp_path):
    from mcap.reader import make_reader

    path = tmp_path / "run.mcap"
    write_run(path, 3000)
    with open(path, "rb") as fh:
        chunks = make_reader(fh).get_summary().chunk_indexes
    assert len(chunks) >= 3
    cut = chunks[2].chunk_start_offset + chunks[2].chunk_length // 2  # inside the third chunk
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(path.read_bytes()[:cut])
    expected = _messages_in_first_chunks(path, 2)
    res = run_bag("info", truncated)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "truncated" in lines[0] and lines[0].endswith("run `bag recover`"), res.stderr
    assert "RecordLength" not in res.stderr and "EndOfFile" not in res.stderr
    res = run_bag("recover", truncated, "-o", tmp_path / "fixed.mcap")
    assert res.returncode == 0, res.stderr
    assert f"recovered {expected} messages from 2 complete chunks" in res.stdout
    with open(tmp_path / "fixed.mcap", "rb") as fh:
        assert sum(1 for _ in make_reader(fh, validate_crcs=True).iter_messages()) == expected
    # A flipped byte inside chunk 2 drops that chunk only.
    data = bytearray(path.read_bytes())
    data[chunks[1].chunk_start_offset + chunks[1].chunk_length // 2] ^= 0xFF
    (tmp_path / "corrupt.mcap").write_bytes(bytes(data))
    res = run_bag("recover", tmp_path / "corrupt.mcap", "-o", tmp_path / "fixed2.mcap")
    assert res.returncode == 0 and "1 damaged chunks dropped" in res.stdout
    assert run_bag("recover", truncated, "-o", tmp_path / "fixed.mcap").returncode == 2  # never overwrite


def _messages_in_first_chunks(path, k):
    """Messages in the first ``k`` chunk records of the file, counted by mcap's stream reader."""
    from mcap.records import Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk

    chunks = [r for r in StreamReader(str(path), emit_chunks=True).records if isinstance(r, Chunk)][:k]
    return sum(isinstance(r, Message) for c in chunks for r in breakup_chunk(c))


@pytest.mark.parametrize("command", ["info", "plot", "export", "check", "recover"])
def test_bad_input_gives_one_line_error(tmp_path, command):
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"this is not an mcap file at all")
    for target in (tmp_path / "missing.mcap", garbage, tmp_path):
        res = run_bag(command, target)
        assert res.returncode == 2, (command, target, res.stdout)
        assert "Traceback" not in res.stderr
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"bag {command}: error:"), res.stderr
    assert run_bag(command).returncode == 2  # missing argument


def test_reader_error_for_bad_files(tmp_path):
    with pytest.raises(BagError, match="no such file"):
        BagReader(tmp_path / "nope.mcap")
    (tmp_path / "empty.mcap").write_bytes(b"")
    with pytest.raises(BagError, match="bad magic"):
        BagReader(tmp_path / "empty.mcap")
    assert reliable_qos_yaml().startswith("- history: keep_last\n  depth: 10\n  reliability: reliable")

"""MCAP bags written rosbag2-style and read back by an independent reader (rosbags)."""
from __future__ import annotations


import pytest

import rclpy  # noqa: F401  (the ros extra pins it: broken, it fails; it never skips)

from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from primlafd_ros.recording.bags import BagError, BagReader, BagWriter, ros2msg_schema, serialize  # noqa: E402


def _joint_state(i: int) -> JointState:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = i // 1000, (i % 1000) * 1_000_000
    m.header.frame_id = "base_link"
    m.name = [f"joint_{k}" for k in range(1, 7)]
    m.position = [0.001 * i * k for k in range(6)]
    m.velocity = [0.5] * 6
    m.effort = [float(i)] * 6
    return m


def test_schema_carries_nested_definitions_like_rosbag2():
    s = ros2msg_schema("geometry_msgs/msg/WrenchStamped")
    sep = "=" * 80
    assert s.count(sep) == 4   # Header, Time, Wrench, Vector3
    for dep in ("MSG: std_msgs/Header", "MSG: builtin_interfaces/Time", "MSG: geometry_msgs/Wrench",
                "MSG: geometry_msgs/Vector3"):
        assert f"{sep}\n{dep}\n" in s


def test_serialize_is_exact_cdr():
    m = _joint_state(7)
    data = serialize(m)
    assert deserialize_message(data, JointState) == m
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    assert ts.deserialize_cdr(data, "sensor_msgs/msg/JointState").effort.tolist() == [7.0] * 6


def test_written_bag_is_read_intact_by_rosbags(tmp_path):
    from rosbags.highlevel import AnyReader
    path = tmp_path / "trial.mcap"
    sent = []
    with BagWriter(path) as w:
        for i in range(300):
            js = _joint_state(i)
            w.write("/joint_states", js, 1_000_000 * i)
            wr = WrenchStamped()
            wr.wrench.force.z = -0.01 * i
            w.write("/ft_sensor/wrench", wr, 1_000_000 * i + 10)
            sent.append(js)
    with AnyReader([path]) as reader:
        conns = {c.topic: c.msgtype for c in reader.connections}
        assert conns == {"/joint_states": "sensor_msgs/msg/JointState",
                         "/ft_sensor/wrench": "geometry_msgs/msg/WrenchStamped"}
        got = [(c.topic, t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()]
    js = [m for topic, _, m in got if topic == "/joint_states"]
    assert len(js) == 300 and len(got) == 600
    for a, b in zip(sent, js):
        assert list(b.position) == list(a.position) and list(b.effort) == list(a.effort)
        assert b.name == a.name and b.header.frame_id == "base_link"
        assert (b.header.stamp.sec, b.header.stamp.nanosec) == (a.header.stamp.sec, a.header.stamp.nanosec)
    assert [t for _, t, _ in got] == sorted(t for _, t, _ in got)
    # and by ours
    r = BagReader(path)
    assert r.topics()["/joint_states"] == "sensor_msgs/msg/JointState"
    first = next(r.messages(["/joint_states"])).decode()
    assert first == sent[0]


def test_truncated_bag_is_refused_clearly_and_its_flushed_part_is_readable(tmp_path):
    path = tmp_path / "live.mcap"
    w = BagWriter(path, flush_period=1e9)
    for i in range(100):
        w.write("/joint_states", _joint_state(i), 1_000_000 * i)
        if i == 59:
            w.flush()
    # what a kill -9 now would leave on disk: the file as it is, 40 messages still in memory
    cut = tmp_path / "killed.mcap"
    cut.write_bytes(path.read_bytes())
    w.close()
    with pytest.raises(BagError, match="truncated.*60 complete messages"):
        BagReader(cut)
    msgs = list(BagReader(cut, allow_truncated=True).messages())
    assert len(msgs) == 60, "everything up to the last flush"
    assert msgs[-1].decode() == _joint_state(59)
    # a file cut in the middle of its second chunk keeps the first
    data = path.read_bytes()
    half = tmp_path / "half.mcap"
    half.write_bytes(data[: len(cut.read_bytes()) + 100])
    assert len(list(BagReader(half, allow_truncated=True).messages())) == 60
    assert BagReader(path).count() == 100


@pytest.mark.parametrize("content,needle", [(b"not a bag at all", "not an MCAP file"), (None, "does not exist")])
def test_unreadable_bags_get_clear_errors(tmp_path, content, needle):
    path = tmp_path / "bad.mcap"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(BagError, match=needle):
        BagReader(path)

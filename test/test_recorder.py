"""bag_recorder as its own process: start/stop, complete files, refusals, kill -9."""
from __future__ import annotations

import json
import os
import re
import signal
import time

import pytest

import rclpy  # noqa: F401  (the ros extra pins it: broken, it fails; it never skips)

from std_srvs.srv import Trigger  # noqa: E402

from primlafd_ros.recording.bags import BagError, BagReader  # noqa: E402


def test_recorder_start_stop_and_refusals(start_node, ros_client, tmp_path):
    from rosbags.highlevel import AnyReader
    out = tmp_path / "bags"
    start_node("mujoco_bridge", task="round", lockstep=False)      # real time: publishes on its own
    rec = start_node("bag_recorder", output_dir=str(out), file_name="run1.mcap",
                     topics=["/joint_states", "/clock"])
    ans = ros_client.call(Trigger, "/bag_recorder/start", timeout=30)
    assert ans.success and ans.message.endswith("run1.mcap"), ans.message
    again = ros_client.call(Trigger, "/bag_recorder/start")
    assert not again.success and "already recording" in again.message
    ros_client.spin_for(1.5)
    info = json.loads(ros_client.call(Trigger, "/bag_recorder/stop").message)
    assert info["messages"] > 200
    with AnyReader([out / "run1.mcap"]) as reader:
        topics = {c.topic for c in reader.connections}
        n = sum(1 for c, t, raw in reader.messages() if reader.deserialize(raw, c.msgtype) is not None)
    assert topics == {"/joint_states", "/clock"} and n == info["messages"]
    # a file name that escapes the output directory is refused; the node keeps running
    ros_client.set_parameters("bag_recorder", file_name="../escape.mcap")
    ans = ros_client.call(Trigger, "/bag_recorder/start")
    assert not ans.success and "outside output_dir" in ans.message
    assert not (tmp_path / "escape.mcap").exists() and rec.alive()
    assert not ros_client.call(Trigger, "/bag_recorder/stop").success


def test_a_recording_holds_what_is_published_the_moment_start_answers(start_node, ros_client, tmp_path):
    """The recorder's subscriptions live between recordings: one message published right after
    ``~/start`` answers is in the file (a subscription made at start misses it until DDS matches
    it on the publisher's side); a latched topic's last message opens every recording; nothing
    published while idle is recorded."""
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from std_msgs.msg import String
    node = ros_client.node
    pub = node.create_publisher(String, "/marker", 10)
    latched = node.create_publisher(String, "/latched_marker",
                                    QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    latched.publish(String(data="hole A"))
    start_node("bag_recorder", output_dir=str(tmp_path), topics=["/marker", "/latched_marker"])
    ros_client.spin_until(lambda: pub.get_subscription_count() >= 1 and latched.get_subscription_count() >= 1,
                          30, "the idle recorder subscribing")
    pub.publish(String(data="while idle"))
    ros_client.spin_for(0.3)
    got = []
    for k, name in enumerate(("first.mcap", "second.mcap")):
        ros_client.set_parameters("bag_recorder", file_name=name)
        assert ros_client.call(Trigger, "/bag_recorder/start", timeout=30).success
        pub.publish(String(data=f"at start {k}"))
        if k == 0:
            latched.publish(String(data="hole B"))
        ros_client.spin_for(0.3)
        assert ros_client.call(Trigger, "/bag_recorder/stop").success
        got.append([(m.topic, m.decode().data) for m in BagReader(tmp_path / name).messages()])
    assert got[0][0] == ("/latched_marker", "hole A")
    assert sorted(got[0][1:]) == [("/latched_marker", "hole B"), ("/marker", "at start 0")]
    assert got[1] == [("/latched_marker", "hole B"), ("/marker", "at start 1")]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_recorder_file_survives_signals(start_node, ros_client, tmp_path, sig):
    start_node("mujoco_bridge", task="round", lockstep=False)
    rec = start_node("bag_recorder", output_dir=str(tmp_path), file_name="live.mcap",
                     topics=["/joint_states"], flush_period=0.2)
    assert ros_client.call(Trigger, "/bag_recorder/start", timeout=30).success
    ros_client.spin_for(1.5)
    os.kill(rec.pid, sig)
    rec.proc.wait(10)
    path = tmp_path / "live.mcap"
    if sig == signal.SIGTERM:
        assert BagReader(path).count() > 200, "complete file after SIGTERM"
    else:
        with pytest.raises(BagError, match="truncated"):
            BagReader(path)
        assert BagReader(path, allow_truncated=True).count() > 100, "flushed messages survive kill -9"


def test_player_replays_in_order_with_original_timing_rate_topics_and_stop(start_node, ros_client, tmp_path):
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from primlafd_ros.recording.bags import BagWriter
    path = tmp_path / "demo.mcap"
    with BagWriter(path) as w:
        for i in range(150):                      # 1.5 s of 100 Hz joint states
            m = JointState(name=["joint_1"], position=[float(i)])
            w.write("/replayed_joints", m, 10_000_000 * i)
            if i % 10 == 0:
                w.write("/other_topic", String(data=str(i)), 10_000_000 * i + 1)
    start_node("bag_player", bag=str(path), rate=1.0)
    got = []
    ros_client.node.create_subscription(JointState, "/replayed_joints",
                                        lambda m: got.append((time.monotonic(), m.position[0])), 200)
    ans = ros_client.call(Trigger, "/bag_player/play", timeout=30)
    assert ans.success, ans.message
    info = json.loads(ans.message)
    assert info["messages"] == 165 and info["duration_s"] == pytest.approx(1.49)
    assert info["topics"] == ["/other_topic", "/replayed_joints"]
    ros_client.spin_until(lambda: len(got) >= 150 or (got and time.monotonic() - got[-1][0] > 2), 15, "replay")
    values = [v for _, v in got]
    assert values == [float(i) for i in range(150)], "every message, in order"
    span = got[-1][0] - got[0][0]
    expected = (values[-1] - values[0]) * 0.01
    assert span == pytest.approx(expected, rel=0.10), f"replayed over {span:.3f} s, recorded {expected:.3f} s"
    # topics: only those named; rate 2: twice as fast
    got.clear()
    assert all(r.successful for r in ros_client.set_parameters("bag_player", rate=2.0, topics=["/replayed_joints"]))
    info = json.loads(ros_client.call(Trigger, "/bag_player/play", timeout=30).message)
    assert info == {"messages": 150, "duration_s": pytest.approx(0.745), "topics": ["/replayed_joints"]}
    ros_client.spin_until(lambda: len(got) >= 150 or (got and time.monotonic() - got[-1][0] > 2), 15, "replay x2")
    assert [v for _, v in got] == [float(i) for i in range(150)]
    span = got[-1][0] - got[0][0]
    assert span == pytest.approx(1.49 / 2, rel=0.15), f"replayed at rate 2 over {span:.3f} s"
    # ~/stop: a replay at rate 0.25 (6 s) stopped after its first messages publishes no more
    got.clear()
    ros_client.set_parameters("bag_player", rate=0.25)
    assert ros_client.call(Trigger, "/bag_player/play", timeout=30).success
    ros_client.spin_until(lambda: len(got) >= 5, 15, "the first replayed messages")
    stop = ros_client.call(Trigger, "/bag_player/stop", timeout=10)
    n = int(re.fullmatch(r"stopped after (\d+) messages", stop.message).group(1))
    assert stop.success and 5 <= n < 150, stop.message
    ros_client.spin_for(1.0)                                        # a quiet second
    assert len(got) == n, f"{len(got) - n} messages after ~/stop"
    again = ros_client.call(Trigger, "/bag_player/stop", timeout=10)
    assert not again.success and again.message == "not playing"
    ros_client.set_parameters("bag_player", rate=0.0)
    ans = ros_client.call(Trigger, "/bag_player/play")
    assert not ans.success and "rate must be > 0, got 0.0" in ans.message
    ros_client.set_parameters("bag_player", rate=1.0)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"junk")
    ros_client.set_parameters("bag_player", bag=str(bad))
    ans = ros_client.call(Trigger, "/bag_player/play")
    assert not ans.success and "not an MCAP file" in ans.message

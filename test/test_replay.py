"""MCAP replay tests on the shipped bag (bags/paper_crossing, made by `make bag`) and on
a fresh recording.

* an independent reader (rosbags) finds every topic, type, count and stamp expected, and
  the decoded Imu samples equal the simulator's offline output sample for sample;
* playing the bag into a freshly started identifier (separate processes) gives the
  frequencies the identifier found live, each within 0.5 %;
* a crossing recorded now (bridge_sim's pre-serialized messages, the recorder's raw
  takes) decodes with rosbags to every field the simulator's messages must hold.
"""
import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
import yaml  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from ros_helpers import apply_env, ros_env, ros_test_node, spin_until, start_process, wait_exit  # noqa: E402
from vbi_ros.params import load_parameter_file  # noqa: E402
from vbi_ros.scenario import BRIDGE_SIM_SCHEMA, stepper_from_params  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / "bags" / "paper_crossing"
CONFIG = ROOT / "config" / "paper.yaml"
N = 6001  # samples of the paper crossing: 30 m at 5 m/s, 1 kHz, t = 0..6 s


def read_bag(path):
    out = {}
    with AnyReader([Path(path)]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for conn, _, raw in reader.messages():
            out.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    return types, out


def stamp(msg):
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


@pytest.fixture(scope="module")
def shipped():
    assert (BAG / "metadata.yaml").is_file(), "shipped bag missing: run `make bag`"
    return read_bag(BAG)


def test_shipped_bag_topics_types_counts(shipped):
    types, msgs = shipped
    expected = {"/vehicle/body/imu": ("sensor_msgs/msg/Imu", N), "/vehicle/axle/imu": ("sensor_msgs/msg/Imu", N),
                "/clock": ("rosgraph_msgs/msg/Clock", N), "/bridge/midspan": ("geometry_msgs/msg/Vector3Stamped", N),
                "/vehicle/odom": ("nav_msgs/msg/Odometry", 601),
                "/bridge/modal_frequencies": ("std_msgs/msg/Float64MultiArray", 1),
                "/identification/crossing_frequencies": ("std_msgs/msg/Float64MultiArray", 1)}
    for topic, (typ, count) in expected.items():
        assert types[topic] == typ
        assert len(msgs[topic]) == count, topic
    for topic in ("/vehicle/body/imu", "/vehicle/axle/imu", "/bridge/midspan", "/vehicle/odom"):
        t = np.array([stamp(m) for m in msgs[topic]])
        assert t[0] == pytest.approx(0.0, abs=1e-9) and t[-1] == pytest.approx(6.0, abs=1e-9), topic
        assert np.all(np.diff(t) > 0), topic
    assert len(msgs["/identification/frequencies"]) >= 10   # a hop every 0.5 s
    assert "/diagnostics" in msgs


def test_shipped_imu_matches_the_simulator(shipped):
    _, msgs = shipped
    params = load_parameter_file(CONFIG, BRIDGE_SIM_SCHEMA)
    ref = stepper_from_params(params).run()
    g = params["gravity"]
    for topic, name in (("/vehicle/body/imu", "body_acc"), ("/vehicle/axle/imu", "axle_acc")):
        m = msgs[topic]
        z = np.array([x.linear_acceleration.z for x in m])
        # a fresh run reproduces the recording (make bag) to round-off: on another CPU the
        # compiled kernel's rounding differs (fused multiply-adds, vector width; an AMD znver3
        # against the recording machine: up to 1.1e-9 m/s² on the axle, at half the samples,
        # the numpy path 0.8e-9), so 1e-8 m/s², which still catches float32 storage (~1e-6)
        np.testing.assert_allclose(z, ref[name] + g, rtol=0, atol=1e-8, err_msg=topic)
        t = np.array([stamp(x) for x in m])
        np.testing.assert_allclose(t, ref["t"], atol=1e-9)
        assert all(x.orientation_covariance[0] == -1.0 for x in m[:10])


@pytest.mark.ros
def test_replay_into_fresh_identifier_gives_live_frequencies(shipped, tmp_path):
    _, msgs = shipped
    live = list(msgs["/identification/crossing_frequencies"][-1].data)
    assert len(live) >= 3
    env = ros_env()
    apply_env(env)
    got = []
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    with ros_test_node("replay_test", env) as (node, ex):
        node.create_subscription(Float64MultiArray, "/identification/crossing_frequencies",
                                 lambda m: got.append(list(m.data)), latched)
        ident = start_process([sys.executable, "-m", "vbi_ros.nodes.identifier", "--ros-args",
                               "--params-file", str(CONFIG)], env, tmp_path)
        player = None
        try:
            player = start_process([sys.executable, "-m", "vbi_ros.nodes.player", str(BAG), "--ros-args",
                                    "-p", "topics:=[/vehicle/body/imu, /vehicle/odom]", "-p", "rate:=2.0",
                                    "-p", "wait_for_subscribers:=1"], env, tmp_path)
            assert wait_exit(player, 60) == 0, player.output()[1]
            assert spin_until(ex, lambda: bool(got), 15.0), "no crossing estimate from the replay"
        finally:
            for p in (player, ident):
                if p is not None and p.alive():
                    p.popen.send_signal(signal.SIGINT)
                    try:
                        p.popen.wait(10)
                    except subprocess.TimeoutExpired:
                        p.popen.kill()
    replayed = got[-1]
    assert len(replayed) == len(live), (live, replayed)
    for f_live, f_replay in zip(live, replayed):
        assert f_replay == pytest.approx(f_live, rel=5e-3)


@pytest.mark.ros
def test_fresh_recording_decodes_to_the_simulators_messages(tmp_path):
    """A 1 s crossing through vbi-scan --record, read back by rosbags: every sample of
    every stream, each field as bridge_sim documents it, values from the offline run."""
    overrides = {"vehicle": {"start_position": 25.0}, "simulation": {"real_time_factor": 2.0},
                 "imu": {"body_frame_id": "körper", "noise_density": 0.0}}
    doc = yaml.safe_load(CONFIG.read_text())
    params = doc["/**/bridge_sim"]["ros__parameters"]
    for section, values in overrides.items():
        params.setdefault(section, {}).update(values)
    cfg = tmp_path / "scan.yaml"
    cfg.write_text(yaml.safe_dump(doc, allow_unicode=True))
    bag = tmp_path / "bag"
    res = subprocess.run([sys.executable, "-m", "vbi_ros.cli.scan", str(cfg), "--record", str(bag),
                          "--json", str(tmp_path / "scan.json"), "--timeout", "120"],
                         env=ros_env(), capture_output=True, text=True, timeout=200)
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stdout + res.stderr
    assert json.loads((tmp_path / "scan.json").read_text())
    _, msgs = read_bag(bag)
    ref = stepper_from_params(load_parameter_file(cfg, BRIDGE_SIM_SCHEMA)).run()
    n, g = ref["t"].size, 9.81
    assert n == 1001
    for topic, frame, name in (("/vehicle/body/imu", "körper", "body_acc"),
                               ("/vehicle/axle/imu", "vehicle_axle", "axle_acc")):
        m = msgs[topic]
        assert len(m) == n, topic
        np.testing.assert_allclose([stamp(x) for x in m], ref["t"], rtol=0, atol=1e-9)
        np.testing.assert_allclose([x.linear_acceleration.z for x in m], ref[name] + g, rtol=0, atol=1e-9)
        for x in m:
            assert x.header.frame_id == frame
            assert (x.linear_acceleration.x, x.linear_acceleration.y) == (0.0, 0.0)
            assert list(x.orientation_covariance) == [-1.0] + [0.0] * 8
            assert list(x.angular_velocity_covariance) == [-1.0] + [0.0] * 8
            assert list(x.linear_acceleration_covariance) == [0.0] * 9
            assert (x.orientation.x, x.orientation.y, x.orientation.z, x.orientation.w) == (0.0, 0.0, 0.0, 1.0)
            assert (x.angular_velocity.x, x.angular_velocity.y, x.angular_velocity.z) == (0.0, 0.0, 0.0)
    clock = msgs["/clock"]
    assert len(clock) == n
    np.testing.assert_allclose([c.clock.sec + 1e-9 * c.clock.nanosec for c in clock], ref["t"], atol=1e-9)
    mid = msgs["/bridge/midspan"]
    assert len(mid) == n and all(x.header.frame_id == "bridge" for x in mid)
    np.testing.assert_allclose([stamp(x) for x in mid], ref["t"], atol=1e-9)
    for axis, name in (("x", "bridge_mid_disp"), ("y", "bridge_mid_vel"), ("z", "bridge_mid_acc")):
        np.testing.assert_allclose([getattr(x.vector, axis) for x in mid], ref[name], rtol=0, atol=1e-12)
    odom = msgs["/vehicle/odom"]
    assert len(odom) == 101                                   # odom.rate 100 Hz, every 10th sample
    for k, x in enumerate(odom):
        assert (x.header.frame_id, x.child_frame_id) == ("bridge", "base_link")
        assert stamp(x) == pytest.approx(ref["t"][10 * k], abs=1e-9)
        p, q = x.pose.pose.position, x.pose.pose.orientation
        assert p.x == pytest.approx(25.0 + 5.0 * stamp(x), abs=1e-9) and p.y == 0.0
        assert p.z == pytest.approx(ref["body_disp"][10 * k], abs=1e-12)
        assert (q.x, q.y, q.z, q.w) == (0.0, 0.0, 0.0, 1.0)
        assert x.twist.twist.linear.x == 5.0 and x.twist.twist.angular.z == 0.0
        assert list(x.pose.covariance) == [0.0] * 36 and list(x.twist.covariance) == [0.0] * 36

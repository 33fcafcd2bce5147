"""Recording and playing rosbag2 MCAP bags (vbi_ros.bag, recorder, player, vbi-bag).

The recorder and the simulator run as separate processes; the bags are read back with
``rosbags`` (an independent rosbag2 reader) and the ``mcap`` library, and compared with the
simulator's offline output.  The player plays to a subscriber in this process."""
from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ros_helpers import default_sigint
from vbi_ros import bag as bagmod
from vbi_ros.ros_glue import has_message_type

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "config" / "paper.yaml"
IMU_TOPICS = ("/vehicle/body/imu", "/vehicle/axle/imu")


# ------------------------------------------------------------------ helpers
def _ros():
    return pytest.importorskip("rclpy")


def sim_args(start_position: float):
    return [sys.executable, "-m", "vbi_ros.nodes.bridge_sim", "--ros-args", "--params-file", str(PAPER),
            "-p", "simulation.real_time_factor:=1.0", "-p", f"vehicle.start_position:={start_position!r}",
            "-p", "simulation.wait_for_subscribers:=1"]


def start_recorder(env, log_dir, **params):
    from ros_helpers import start_node_module
    return start_node_module("vbi_ros.nodes.recorder", params, env, log_dir)


def wait_subscribed(proc, timeout=30.0):
    from ros_helpers import wait_for_output
    assert wait_for_output(proc, "subscribed to /vehicle/body/imu", timeout), proc.output()[1]


def offline(start_position: float):
    """The simulator's offline samples for the same parameters: (t, body_acc+g, axle_acc+g)."""
    from vbi_ros.params import load_parameter_file
    from vbi_ros.scenario import BRIDGE_SIM_SCHEMA, stepper_from_params
    p = load_parameter_file(PAPER, BRIDGE_SIM_SCHEMA, [f"vehicle.start_position={start_position!r}"])
    st = stepper_from_params(p)
    t, body, axle = [], [], []
    while (s := st.advance()) is not None:
        t.append(s.t)
        body.append(s.body_acc + p["gravity"])
        axle.append(s.axle_acc + p["gravity"])
    return np.array(t), np.array(body), np.array(axle)


def read_rosbags(path):
    """{topic: (msgtype, [decoded msgs in log-time order], [log times])} via rosbags."""
    from rosbags.highlevel import AnyReader
    out = {}
    with AnyReader([Path(path)]) as reader:
        for c in reader.connections:
            out[c.topic] = (c.msgtype, [], [])
        for c, t, raw in reader.messages():
            entry = out[c.topic]
            entry[1].append(reader.deserialize(raw, c.msgtype))
            entry[2].append(t)
    return out


def stamps_ns(msgs):
    return np.array([m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in msgs])


def assert_contiguous_from_zero(msgs):
    s = stamps_ns(msgs)
    assert len(s) > 0
    assert np.array_equal(s, np.arange(len(s)) * 1_000_000), (s[:5], np.flatnonzero(np.diff(s) != 1_000_000)[:5])


def stop(proc, sig=signal.SIGINT, timeout=20.0):
    from ros_helpers import stop_process
    return stop_process(proc, sig, timeout)


def end_quietly(proc):
    if proc.alive():
        proc.popen.send_signal(signal.SIGINT)
        try:
            proc.popen.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.popen.kill()
            proc.popen.wait()


# ------------------------------------------------------------------ one recorded crossing
START = 27.0            # 3 m to go at 5 m/s: 601 samples


@pytest.fixture(scope="module")
def crossing(env, tmp_path_factory):
    from ros_helpers import start_process, wait_exit
    d = tmp_path_factory.mktemp("crossing")
    out = d / "bag"
    rec = start_recorder(env, d, output=str(out), compression="zstd")
    sim = None
    try:
        wait_for_recorder_ready(rec)
        sim = start_process(sim_args(START), env, d)
        assert wait_exit(sim, 60.0) == 0, sim.output()[1]
        time.sleep(0.5)                        # the last samples in flight
        _, err = stop(rec)
    finally:
        end_quietly(rec)
        if sim is not None:
            end_quietly(sim)
    sim_out, sim_err = sim.output()
    return out, sim_out + sim_err, err


def wait_for_recorder_ready(rec):
    from ros_helpers import wait_for_output
    assert wait_for_output(rec, "recording ", 30.0), rec.output()[1]


@pytest.mark.ros
def test_recorded_crossing_reads_back_with_rosbags(crossing):
    path, sim_log, rec_log = crossing
    assert (path / "metadata.yaml").is_file() and (path / "bag_0.mcap").is_file()
    data = read_rosbags(path)
    t, body, axle = offline(START)
    n = len(t)
    assert n == 601 and f"{n} samples published" in sim_log
    expect = {"/vehicle/body/imu": ("sensor_msgs/msg/Imu", n), "/vehicle/axle/imu": ("sensor_msgs/msg/Imu", n),
              "/clock": ("rosgraph_msgs/msg/Clock", n), "/bridge/midspan": ("geometry_msgs/msg/Vector3Stamped", n),
              "/vehicle/odom": ("nav_msgs/msg/Odometry", None),
              "/bridge/modal_frequencies": ("std_msgs/msg/Float64MultiArray", 1),
              "/robot_description": ("std_msgs/msg/String", 1), "/tf_static": ("tf2_msgs/msg/TFMessage", 1)}
    if has_message_type("tf2_msgs/msg/TFMessage"):     # then bridge_sim publishes /tf too
        expect["/tf"] = ("tf2_msgs/msg/TFMessage", None)
    assert set(data) == set(expect)
    for topic, (msgtype, count) in expect.items():
        assert data[topic][0] == msgtype
        if count is not None:
            assert len(data[topic][1]) == count, topic          # recording loss = 0
    for topic, ref in (("/vehicle/body/imu", body), ("/vehicle/axle/imu", axle)):
        msgs = data[topic][1]
        assert_contiguous_from_zero(msgs)                      # stamps k * 1 ms, first to last
        z = np.array([m.linear_acceleration.z for m in msgs])
        assert np.max(np.abs(z - ref)) < 1e-9, topic
        assert np.all(np.diff(data[topic][2]) >= 0)
    clock = np.array([m.clock.sec * 10**9 + m.clock.nanosec for m in data["/clock"][1]])
    assert np.array_equal(clock, np.arange(n) * 1_000_000)
    freqs = data["/bridge/modal_frequencies"][1][0].data
    assert np.allclose(freqs[:2], [3.829, 15.315], atol=2e-3)  # the latched message (transient local)
    assert "601" in rec_log and "Traceback" not in rec_log
    # log_time auto, no use_sim_time: /clock was published, so the log times are the
    # simulated time (stamps; unstamped messages the last /clock, 0 before the first)
    assert "log time: sim (auto: /clock is published)" in rec_log
    for topic in IMU_TOPICS + ("/bridge/midspan",):
        assert np.array_equal(data[topic][2], stamps_ns(data[topic][1])), topic
    assert np.array_equal(data["/clock"][2], clock)
    for topic in ("/bridge/modal_frequencies", "/robot_description", "/tf_static"):
        assert 0 <= data[topic][2][0] <= clock[-1], topic
    # /tf_static: the fixed joints of robot_description (bridge_sim's URDF of the vehicle)
    (tf,) = data["/tf_static"][1]
    assert [(t.header.frame_id, t.child_frame_id, t.transform.translation.z) for t in tf.transforms] == \
        [("base_link", "vehicle_axle", 0.3), ("base_link", "vehicle_body", 0.3)]


@pytest.mark.ros
def test_recorded_crossing_is_native_mcap(crossing):
    from mcap.reader import make_reader
    path, _, _ = crossing
    with open(path / "bag_0.mcap", "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        st = summary.statistics
        assert st.message_count == sum(st.channel_message_counts.values()) > 4 * 601
        assert st.chunk_count == len(summary.chunk_indexes) >= 1
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
        for ch in summary.channels.values():
            assert ch.message_encoding == "cdr"
            assert set(ch.metadata) == {"offered_qos_profiles", "topic_type_hash"}
            assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
            assert ch.metadata["offered_qos_profiles"].startswith("- history: ")
        for schema in summary.schemas.values():
            assert schema.encoding == "ros2msg"
        imu = next(s for s in summary.schemas.values() if s.name == "sensor_msgs/msg/Imu")
        text = imu.data.decode()
        assert text.startswith("# This is a message to hold data from an IMU")
        assert "\n" + "=" * 80 + "\nMSG: std_msgs/Header\n" in text
        assert "\nMSG: builtin_interfaces/Time\n" in text
        meta = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        assert meta and "storage_identifier: mcap" in meta[0].metadata["serialized_metadata"]
        imu_ch = next(c for c in summary.channels.values() if c.topic == "/vehicle/body/imu")
        assert imu_ch.metadata["topic_type_hash"] == bagmod.type_hash("sensor_msgs/msg/Imu")
    import yaml
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["bag_0.mcap"]
    assert info["message_count"] == st.message_count
    assert info["starting_time"]["nanoseconds_since_epoch"] == st.message_start_time
    assert info["duration"]["nanoseconds"] == st.message_end_time - st.message_start_time
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    for t in info["topics_with_message_count"]:
        md = t["topic_metadata"]
        assert md["type_description_hash"].startswith("RIHS01_") and md["serialization_format"] == "cdr"
        assert md["offered_qos_profiles"][0]["reliability"] == "reliable"
    durab = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"][0]["durability"]
             for t in info["topics_with_message_count"]}
    assert durab["/bridge/modal_frequencies"] == "transient_local" and durab["/vehicle/body/imu"] == "volatile"


@pytest.mark.ros
def test_bag_cli_info(crossing):
    path, _, _ = crossing
    r = subprocess.run([sys.executable, "-m", "vbi_ros.cli.bag", "info", str(path)], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "Topic: /vehicle/body/imu | Type: sensor_msgs/msg/Imu | Count: 601" in r.stdout
    assert "Log time:         sim\n" in r.stdout


# ------------------------------------------------------------------ signals
def record_until_signal(env, d, sig, **params):
    """Record part of a 6 s crossing and stop the recorder with ``sig`` after ~2 s of data."""
    from ros_helpers import UDP_ONLY, start_process
    if sig == signal.SIGKILL:
        env = dict(env, **UDP_ONLY)
    out = d / "bag"
    rec = start_recorder(env, d, output=str(out), **params)
    sim = None
    try:
        wait_for_recorder_ready(rec)
        sim = start_process(sim_args(0.0), env, d)
        wait_subscribed(rec)
        time.sleep(2.5)
        if sig == signal.SIGKILL:
            rec.popen.send_signal(sig)
            rec.popen.wait(timeout=10)
        else:
            stop(rec, sig)
    finally:
        end_quietly(rec)
        if sim is not None:
            end_quietly(sim)
    return out


@pytest.mark.ros
def test_sigterm_mid_crossing_leaves_a_valid_bag(env, tmp_path):
    out = record_until_signal(env, tmp_path, signal.SIGTERM, compression="lz4")
    data = read_rosbags(out)
    for topic in IMU_TOPICS:
        msgs = data[topic][1]
        assert 1000 <= len(msgs) < 6001, len(msgs)        # mid-crossing, >= 1 s of data
        assert_contiguous_from_zero(msgs)                  # every sample up to the signal
    from mcap.reader import make_reader
    with open(out / "bag_0.mcap", "rb") as f:
        assert {c.compression for c in make_reader(f).get_summary().chunk_indexes} == {"lz4"}


def complete_chunk_messages(path):
    """Messages in the complete chunks of a damaged file, counted with the mcap library."""
    from mcap.records import Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk
    n = 0
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f, emit_chunks=True).records:
                if isinstance(rec, Chunk):
                    n += sum(isinstance(r, Message) for r in breakup_chunk(rec))
        except Exception:   # noqa: BLE001 - the truncation
            pass
    return n


@pytest.mark.ros
def test_sigkill_then_recover(env, tmp_path):
    out = record_until_signal(env, tmp_path, signal.SIGKILL, chunk_size=65536, flush_period=0.5)
    broken = out / "bag_0.mcap"
    assert not (out / "metadata.yaml").exists()
    with pytest.raises(bagmod.BagError, match="bag_0.mcap"):
        bagmod.BagReader(broken)
    in_chunks = complete_chunk_messages(broken)
    assert in_chunks > 3000                                # ~2.5 s x 4 kHz minus the open chunk
    fixed = tmp_path / "fixed"
    r = subprocess.run([sys.executable, "-m", "vbi_ros.cli.bag", "recover", str(broken), str(fixed)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    data = read_rosbags(fixed)
    assert sum(len(v[1]) for v in data.values()) >= in_chunks
    for topic in IMU_TOPICS:
        assert_contiguous_from_zero(data[topic][1])
    assert bagmod.BagReader(fixed).message_count >= in_chunks


def test_writer_refuses_existing_output(tmp_path):
    (tmp_path / "x").mkdir()
    with pytest.raises(bagmod.BagError, match="already exists"):
        bagmod.BagWriter(tmp_path / "x")


@pytest.mark.ros
def test_recorder_refuses_existing_output(env, tmp_path):
    from ros_helpers import wait_exit
    (tmp_path / "exists").mkdir()
    rec = start_recorder(env, tmp_path, output=str(tmp_path / "exists"))
    code = wait_exit(rec, 30.0)
    out, err = rec.output()
    assert code != 0 and "already exists" in out + err and "Traceback" not in out + err


# ------------------------------------------------------------------ player
@pytest.fixture(scope="module")
def ros(env):
    _ros()
    from ros_helpers import ros_test_node

    with ros_test_node("bag_test", env) as pair:
        yield pair


def start_player(env, log_dir, bag, **params):
    from ros_helpers import start_process
    args = [sys.executable, "-m", "vbi_ros.nodes.player", str(bag), "--ros-args"]
    for k, v in params.items():
        args += ["-p", f"{k}:={v}"]
    return start_process(args, env, log_dir)


@pytest.mark.ros
@pytest.mark.realtime
@pytest.mark.parametrize("rate,clock", [(1.0, True), (2.0, False)], ids=["rate1-clock", "rate2"])
def test_player_replays_in_order_with_original_spacing(crossing, ros, env, tmp_path, rate, clock):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu

    from ros_helpers import Recorder, spin_until, wait_exit
    node, ex = ros
    path, _, _ = crossing
    qos = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    imu = SentTimes(node, Imu, "/vehicle/body/imu", qos)
    clk = Recorder(node, Clock, "/clock", qos)
    params = {"rate": rate, "wait_for_subscribers": 1, "topics": "[/vehicle/body/imu,/clock]"}
    if clock:
        params["clock_rate"] = 200.0
    player = start_player(env, tmp_path, path, **params)
    try:
        assert spin_until(ex, lambda: len(imu) >= 601 or not player.alive(), 40.0)
        spin_until(ex, lambda: not player.alive(), 15.0)
        assert wait_exit(player, 10.0) == 0, player.output()[1]
    finally:
        end_quietly(player)
    spin_until(ex, lambda: False, 0.2)
    ref = read_rosbags(path)["/vehicle/body/imu"]
    assert len(imu) == 601
    assert np.array_equal(stamps_ns(imu.msgs), stamps_ns(ref[1]))            # all, in order
    assert [m.linear_acceleration.z for m in imu.msgs] == [m.linear_acceleration.z for m in ref[1]]
    # original spacing: the player's send times (DDS source timestamps) vs log time / rate
    log = (np.array(ref[2]) - ref[2][0]) / 1e9 / rate
    sent = (np.array(imu.sent) - imu.sent[0]) / 1e9
    recorded_span = log[-1] * rate
    # s; a shared 2-core machine: allow rare scheduling hiccups.  At rate 2 the 0.6 s bag
    # plays in 0.3 s, so one 40 ms stall of the player (seen in a clean CI run: p90 29 ms,
    # median 0.8 ms) delays more than 10 % of the messages; the median holds the spacing.
    dev = np.abs(sent - log)
    assert np.median(dev) < 0.002 and np.percentile(dev, 90) < 0.05 and dev.max() < 0.25, \
        (np.median(dev), np.percentile(dev, 90), dev.max())
    assert sent[-1] == pytest.approx(log[-1], abs=0.05)
    if clock:          # generated /clock: bag time, monotonic, inside the bag's time range
        c = np.array([m.clock.sec * 10**9 + m.clock.nanosec for m in clk.msgs])
        assert len(c) > 50 and np.all(np.diff(c) >= 0)
        assert c[0] >= ref[2][0] - 10**9 and c[-1] <= ref[2][-1] + 10**9
        assert (c[-1] - c[0]) / 1e9 == pytest.approx(recorded_span, rel=0.3)
    else:              # the recorded /clock replayed: sim time 0 .. 0.6 s
        c = np.array([m.clock.sec * 10**9 + m.clock.nanosec for m in clk.msgs])
        assert np.array_equal(c, np.arange(601) * 1_000_000)
    node.destroy_subscription(imu.sub)
    node.destroy_subscription(clk.sub)


class SentTimes:
    """Messages with their DDS source timestamps (when the player published them)."""

    def __init__(self, node, msg_type, topic, qos):
        self.msgs, self.sent = [], []
        self.sub = node.create_subscription(msg_type, topic, self._cb, qos)

    def _cb(self, msg, info):
        self.msgs.append(msg)
        self.sent.append(info["source_timestamp"])

    def __len__(self):
        return len(self.msgs)


def _flip(src, dst):
    data = bytearray(src.read_bytes())
    data[len(data) // 2] ^= 0x10
    dst.write_bytes(bytes(data))


@pytest.mark.ros
@pytest.mark.parametrize("case", ["missing", "empty", "truncated", "bitflip", "not-mcap", "unknown-type"])
def test_player_rejects_bad_input(crossing, env, tmp_path, case):
    from ros_helpers import wait_exit
    src = crossing[0] / "bag_0.mcap"
    target = tmp_path / f"{case}.mcap"
    reason = {"missing": "no such file", "empty": "empty", "truncated": "truncated", "bitflip": "corrupt",
              "not-mcap": "not an MCAP", "unknown-type": "nothing to play"}[case]
    if case == "empty":
        target.write_bytes(b"")
    elif case == "truncated":
        target.write_bytes(src.read_bytes()[: src.stat().st_size * 2 // 3])
    elif case == "bitflip":
        _flip(src, target)
    elif case == "not-mcap":
        target.write_text("rosbag2_bagfile_information: {}\n")
    elif case == "unknown-type":
        target = tmp_path / "unknown"
        with bagmod.BagWriter(target) as w:
            cid = w.add_topic("/x", "nonexistent_msgs/msg/Thing", definition="int32 a\n",
                              type_description_hash="")
            w.write(cid, 1, b"\x00\x01\x00\x00\x01\x00\x00\x00")
    player = start_player(env, tmp_path, target)
    code = wait_exit(player, 30.0)
    out, err = player.output()
    assert code != 0
    assert "Traceback" not in out + err
    line = [ln for ln in err.splitlines() if ln.startswith("player: error: ")]
    assert len(line) == 1, err
    assert target.name in line[0] and reason in line[0], line[0]
    if case == "unknown-type":
        assert "nonexistent_msgs/msg/Thing" in out + err


def test_qos_text_round_trip():
    q = {"history": "keep_last", "depth": 10, "reliability": "best_effort", "durability": "transient_local",
         "deadline": {"sec": 1, "nsec": 2}, "liveliness": "automatic", "avoid_ros_namespace_conventions": False}
    text = bagmod.format_qos_profiles([q])
    assert text.splitlines()[0] == "- history: keep_last" and "\n  deadline:\n    sec: 1\n    nsec: 2" in text
    back = bagmod.parse_qos_profiles(text)[0]
    assert back["reliability"] == "best_effort" and back["lifespan"] == bagmod.INFINITE


def test_recover_intact_and_missing(tmp_path):
    with bagmod.BagWriter(tmp_path / "a", compression="none") as w:
        cid = w.add_topic("/t", "std_msgs/msg/Float64MultiArray")
        for k in range(10):
            w.write(cid, k, b"\x00\x01\x00\x00" + bytes(16))
    writer, damage = bagmod.recover_bag(tmp_path / "a" / "a_0.mcap", tmp_path / "b")
    assert damage == "" and writer.message_count == 10
    with pytest.raises(bagmod.BagError, match="no such file"):
        bagmod.recover_bag(tmp_path / "nope.mcap", tmp_path / "c")
    shutil.rmtree(tmp_path / "b")



#: vbi-bag recover with a signal sent to itself at the 5th message it writes
RECOVER_INTERRUPTED = """
import os, signal, sys
from vbi_ros.bag.writer import BagWriter
from vbi_ros.cli.bag import main
sig, real, count = getattr(signal, sys.argv[1]), BagWriter.write, [0]
def write(self, *args):
    count[0] += 1
    if count[0] == 5:
        os.kill(os.getpid(), sig)
    return real(self, *args)
BagWriter.write = write
sys.exit(main(sys.argv[2:]))
"""


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_recover_interrupted_leaves_no_output(tmp_path, sig):
    """Ctrl-C or SIGTERM in the middle of ``vbi-bag recover``: exit status 130, one line, no
    traceback, and no half-written OUT_DIR (a recovery is kept only complete)."""
    with bagmod.BagWriter(tmp_path / "a", compression="none") as w:
        cid = w.add_topic("/t", "std_msgs/msg/Float64MultiArray")
        for k in range(10):
            w.write(cid, k, b"\x00\x01\x00\x00" + bytes(16))
    out = tmp_path / "b"
    r = subprocess.run([sys.executable, "-c", RECOVER_INTERRUPTED, sig, "recover", str(tmp_path / "a"), str(out)],
                       capture_output=True, text=True, timeout=60, cwd=REPO,
                       preexec_fn=default_sigint)
    assert r.returncode == 130, r.stderr
    assert r.stderr.strip() == f"vbi-bag: interrupted; {out} not written", r.stderr
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["a"]


# ------------------------------------------------------------------ damage no CRC covers
def _foreign_mcap(path: Path, *, qos: str = "[]", stray_channel: bool = False, repeat_channels: bool = True):
    """A ros2-profile MCAP as other writers may leave it: no CRCs at all (the MCAP spec makes
    them optional), optionally without the summary's copies of the channels."""
    from mcap.writer import Writer
    with open(path, "wb") as f:
        w = Writer(f, enable_crcs=False, enable_data_crcs=False, repeat_channels=repeat_channels)
        w.start(profile="ros2", library="test")
        schema = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data\n")
        cid = w.register_channel("/a", "cdr", schema, {"offered_qos_profiles": qos, "topic_type_hash": ""})
        w.add_message(cid, 1, b"\x00\x01\x00\x00\x02\x00\x00\x00x\x00", 1)
        if stray_channel:
            w.add_message(cid + 98, 2, b"\x00\x01\x00\x00", 2)
        w.finish()
    return path


def test_reader_refuses_damage_no_crc_covers_in_one_line(tmp_path):
    """Without CRCs a damaged channel reference or QoS text reaches the parsers: each must
    be a one-line BagError naming the file."""
    stray = _foreign_mcap(tmp_path / "stray_0.mcap", stray_channel=True)
    with pytest.raises(bagmod.BagError, match=r"stray_0\.mcap: messages refer to channel 99, which the file"):
        bagmod.BagReader(stray)
    bad_qos = _foreign_mcap(tmp_path / "qos_0.mcap", qos="- history: keep_last\n  depth: [\x00")
    with pytest.raises(bagmod.BagError, match=r"qos_0\.mcap: topic /a: offered_qos_profiles is not YAML") as exc:
        bagmod.BagReader(bad_qos)
    assert "\n" not in str(exc.value)
    deep = _foreign_mcap(tmp_path / "depth_0.mcap", qos="- history: keep_last\n  depth: 1O")
    with pytest.raises(bagmod.BagError, match=r"depth_0\.mcap: topic /a: QoS profile 1: depth = '1O' is not"):
        bagmod.BagReader(deep)
    # recovery keeps the messages of a channel whose QoS text is damaged
    writer, damage = bagmod.recover_bag(bad_qos, tmp_path / "rescued")
    assert damage == "" and writer.message_count == 1 and writer.topics["/a"].offered_qos_profiles == []
    # a metadata.yaml that is not YAML: the parser's multi-line message joined into one line
    meta = writer.path / "metadata.yaml"
    meta.write_text(meta.read_text().replace("version: 9", "version: [9"))
    with pytest.raises(bagmod.BagError, match=r"metadata\.yaml: unreadable metadata\.yaml \(") as exc:
        bagmod.BagReader(writer.path)
    assert "\n" not in str(exc.value)


def test_reader_completes_a_summary_without_channel_copies(tmp_path):
    """The summary may omit its copies of the channels (MCAP spec); the messages are still read."""
    path = _foreign_mcap(tmp_path / "lean_0.mcap", repeat_channels=False)
    got = [(topic, m.log_time) for topic, m in bagmod.BagReader(path).messages()]
    assert got == [("/a", 1)]

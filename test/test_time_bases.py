"""One time base across a recorded scan and its replay (docs/conventions.md, "Time bases").

One short crossing (3 m, 601 samples) runs as separate processes: ``bridge_sim``, an
``identifier`` with ``use_sim_time`` (as vbi-scan starts it), recorder A with
``use_sim_time`` and the default ``log_time: auto`` (as vbi-scan starts it) and recorder B
with ``log_time: receive`` (rosbag2's behaviour), while this process listens to
``/clock`` with a best-effort depth-1 subscription (what rclpy's TimeSource asks for), a
reliable one, and a ``use_sim_time`` node's own clock.  Checked:

* bag A: log times are the header stamps (and the /clock values), unstamped messages lie
  on the same clock; bag B: log times on the system clock, stamps simulated;
* the identifier's /diagnostics are stamped in simulated time;
* ``/clock`` from bridge_sim and from the player reaches best-effort and reliable
  subscribers;
* ``player -p clock_rate:=...`` on either bag publishes a ``/clock`` that agrees with the
  replayed stamps (a ``use_sim_time`` node's clock reads each Imu's stamp when it arrives),
  where bag time would be decades away for bag B.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402

from ros_helpers import (  # noqa: E402
    Recorder,
    reap,
    ros_test_node,
    spin_until,
    stamp_ns,
    start_node_module,
    start_process,
    stop_process,
    wait_exit,
    wait_for_output,
)
from vbi_ros import bag as bagmod  # noqa: E402

pytestmark = pytest.mark.ros
REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "config" / "paper.yaml"
N = 601                                       # samples: 3 m at 5 m/s, 1 kHz
LAST_NS = (N - 1) * 1_000_000
#: what rclpy's TimeSource and rclcpp's ClockQoS subscribe with
BEST_EFFORT_1 = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                           durability=DurabilityPolicy.VOLATILE)
RELIABLE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
DAY_NS = 86_400 * 1_000_000_000


def sim_time_node(node: Node, name: str) -> Node:
    """A node in ``node``'s context whose clock follows /clock (rclpy's TimeSource)."""
    return Node(name, context=node.context, parameter_overrides=[Parameter("use_sim_time", value=True)])


def read(path):
    """{topic: [(log_time, message)]} via rosbags (independent reader)."""
    from rosbags.highlevel import AnyReader
    out: dict[str, list] = {}
    with AnyReader([Path(path)]) as reader:
        for c, t, raw in reader.messages():
            out.setdefault(c.topic, []).append((t, reader.deserialize(raw, c.msgtype)))
    return out


@pytest.fixture(scope="module")
def scan(env, tmp_path_factory):
    """The crossing: bags A (sim time) and B (receive time), what this process heard."""
    d = tmp_path_factory.mktemp("time_bases")
    bags = {"A": d / "bag_sim", "B": d / "bag_receive"}
    procs = []
    with ros_test_node("time_bases_test", env) as (node, ex):
        probe = sim_time_node(node, "sim_time_probe")
        ex.add_node(probe)
        best_effort = Recorder(node, Clock, "/clock", BEST_EFFORT_1)
        reliable = Recorder(node, Clock, "/clock", RELIABLE)
        Recorder(node, Imu, "/vehicle/body/imu", RELIABLE)   # so the simulator waits for this process too
        try:
            ident = start_node_module("vbi_ros.nodes.identifier", {"use_sim_time": True, "diagnostics_period": 0.2},
                                      env, d, ["--params-file", str(PAPER)])
            rec_a = start_node_module("vbi_ros.nodes.recorder", {"use_sim_time": True, "output": str(bags["A"])},
                                      env, d)
            rec_b = start_node_module("vbi_ros.nodes.recorder", {"log_time": "receive", "output": str(bags["B"])},
                                      env, d)
            procs += [ident, rec_a, rec_b]
            for p in (rec_a, rec_b):
                assert wait_for_output(p, "recording ", 30.0), p.output()[1]
            sim = start_process([sys.executable, "-m", "vbi_ros.nodes.bridge_sim", "--ros-args", "--params-file",
                                 str(PAPER), "-p", "vehicle.start_position:=27.0",
                                 "-p", "simulation.wait_for_subscribers:=4"], env, d)
            procs.append(sim)
            spin_until(ex, lambda: not sim.alive(), 90.0)     # this process listens meanwhile
            assert wait_exit(sim, 10.0) == 0, sim.output()[1]
            spin_until(ex, lambda: False, 1.0)          # the identifier's last diagnostics, in flight
            probe_now = probe.get_clock().now().nanoseconds
            logs = {k: stop_process(p)[1] for k, p in (("A", rec_a), ("B", rec_b))}
            stop_process(ident)
        finally:
            reap(procs)
            ex.remove_node(probe)
            probe.destroy_node()
        clocks = {"best_effort": [stamp_ns(m.clock) for m in best_effort.msgs],
                  "reliable": [stamp_ns(m.clock) for m in reliable.msgs]}
    return {"bags": bags, "logs": logs, "clocks": clocks, "probe_now": probe_now}


def test_a_bag_logged_in_sim_time_shares_the_stamps_time_base(scan):
    a = read(scan["bags"]["A"])
    assert "log time: sim (auto: use_sim_time)" in scan["logs"]["A"]
    assert bagmod.BagReader(scan["bags"]["A"]).custom_data.get("log_time") == "sim"
    for topic in ("/vehicle/body/imu", "/vehicle/axle/imu", "/bridge/midspan", "/vehicle/odom", "/diagnostics"):
        logs = [t for t, _ in a[topic]]
        stamps = [stamp_ns(m.header.stamp) for _, m in a[topic]]
        assert logs == stamps, topic
    assert [t for t, _ in a["/clock"]] == [stamp_ns(m.clock) for _, m in a["/clock"]] == \
        [k * 1_000_000 for k in range(N)]
    for topic in ("/bridge/modal_frequencies", "/robot_description", "/tf_static"):
        assert all(0 <= t <= LAST_NS for t, _ in a[topic]), topic
    start, end = bagmod.BagReader(scan["bags"]["A"]).time_range()
    assert 0 <= start and end <= LAST_NS + 1_000_000_000     # the whole bag within the crossing's sim time


def test_a_bag_logged_in_receive_time_keeps_rosbag2s_convention(scan):
    b = read(scan["bags"]["B"])
    assert bagmod.BagReader(scan["bags"]["B"]).custom_data.get("log_time") == "receive"
    logs = np.array([t for t, _ in b["/vehicle/body/imu"]])
    stamps = np.array([stamp_ns(m.header.stamp) for _, m in b["/vehicle/body/imu"]])
    assert np.array_equal(stamps, np.arange(N) * 1_000_000)
    assert np.all(np.abs(logs - time.time_ns()) < DAY_NS)       # the system clock
    assert np.all(np.diff(logs) >= 0)


def test_identifier_diagnostics_are_stamped_in_sim_time(scan):
    """The identifier runs with use_sim_time: its /diagnostics stamps are /clock values
    (0 before the first, the last one after the crossing), never wall time."""
    for name in ("A", "B"):
        diag = [stamp_ns(m.header.stamp) for _, m in read(scan["bags"][name])["/diagnostics"]]
        assert len(diag) >= 3, name
        assert all(0 <= s <= LAST_NS for s in diag), (name, diag)
        assert max(diag) >= LAST_NS // 2, (name, diag)          # it followed /clock during the crossing


def test_bridge_sim_clock_reaches_best_effort_and_reliable_subscribers(scan):
    c = scan["clocks"]
    assert c["reliable"] == [k * 1_000_000 for k in range(N)]      # reliable, deep: every sample
    assert len(c["best_effort"]) >= 10 and c["best_effort"] == sorted(c["best_effort"])
    assert c["best_effort"][-1] >= LAST_NS - 100_000_000
    assert LAST_NS - 100_000_000 <= scan["probe_now"] <= LAST_NS    # rclpy's TimeSource followed it


@pytest.mark.realtime
@pytest.mark.parametrize("name", ["A", "B"])
def test_player_clock_agrees_with_the_replayed_stamps(scan, env, tmp_path, name):
    """clock_rate 200 Hz, rate 1: at each replayed Imu a use_sim_time node's clock reads that
    Imu's stamp (to within the /clock period and scheduling), on both bags; best-effort
    depth-1 and reliable /clock subscribers both receive the player's /clock."""
    bag = scan["bags"][name]
    seen: list[tuple[int, int]] = []       # (Imu stamp, sim clock when it arrived)
    with ros_test_node("player_clock_test", env) as (node, ex):
        probe = sim_time_node(node, "player_clock_probe")
        ex.add_node(probe)
        best_effort = Recorder(node, Clock, "/clock", BEST_EFFORT_1)
        reliable = Recorder(node, Clock, "/clock", RELIABLE)
        node.create_subscription(Imu, "/vehicle/body/imu",
                                 lambda m: seen.append((stamp_ns(m.header.stamp), probe.get_clock().now().nanoseconds)),
                                 RELIABLE)
        player = start_process([sys.executable, "-m", "vbi_ros.nodes.player", str(bag), "--ros-args",
                                "-p", "topics:=[/vehicle/body/imu]", "-p", "clock_rate:=200.0",
                                "-p", "wait_for_subscribers:=1", "-p", "start_delay:=0.3"], env, tmp_path)
        try:
            assert spin_until(ex, lambda: len(seen) >= N or not player.alive(), 60.0)
            assert wait_exit(player, 30.0) == 0, player.output()[1]
            spin_until(ex, lambda: False, 0.2)
        finally:
            reap([player])
            ex.remove_node(probe)
            probe.destroy_node()
        out, err = player.output()
    expect = "bag time" if name == "A" else "the stamps of /clock"
    assert expect in out + err, out + err
    assert len(seen) == N
    stamps = np.array([s for s, _ in seen])
    clock = np.array([c for _, c in seen])
    late = clock - stamps
    print(f"bag {name}: use_sim_time clock - replayed stamp, ms: p5/median/p95 "
          f"{np.percentile(late, [5, 50, 95]) / 1e6}; /clock received best effort {len(best_effort)}, "
          f"reliable {len(reliable)}")
    # /clock every 5 ms; a loaded machine delays a callback by tens of ms now and then
    assert np.median(np.abs(late)) < 15e6 and np.percentile(np.abs(late), 95) < 100e6, np.percentile(late, [5, 50, 95])
    assert np.all(np.abs(late) < 1e9), (late.min(), late.max())
    for sub in (best_effort, reliable):
        values = [stamp_ns(m.clock) for m in sub.msgs]
        assert len(values) >= 20 and values == sorted(values)
        assert -10e6 <= values[0] and values[-1] <= LAST_NS + 100e6
    assert len(reliable) >= len(best_effort)


def test_wait_for_readers_waits_until_every_count_settles(monkeypatch):
    """The publishers' start rule (bridge_sim, player): after the awaited readers match,
    a third reader's ``/clock`` subscription that arrives late restarts the settle time;
    the wait ends SETTLE s after the last change.  Without the awaited readers it gives
    up at the timeout and says so (False)."""
    from vbi_ros.nodes import launcher

    monkeypatch.setattr(launcher, "running", lambda: True)
    t0 = time.monotonic()
    # (s after start, count): the Imu readers and /clock's three readers matching one by one
    imu_counts = [(0.05, 1), (0.10, 2)]
    clock_counts = [(0.08, 1), (0.15, 2), (0.40, 3)]

    class Pub:
        def __init__(self, timeline):
            self.timeline = timeline

        def get_subscription_count(self):
            now = time.monotonic() - t0
            return max([c for at, c in self.timeline if at <= now], default=0)

    imu, clock = Pub(imu_counts), Pub(clock_counts)
    assert launcher.wait_for_readers(lambda: imu.get_subscription_count() >= 2, [imu, clock], 5.0,
                                     lambda: time.sleep(0.01))
    waited = time.monotonic() - t0
    assert clock.get_subscription_count() == 3
    assert 0.40 + launcher.SETTLE <= waited < 0.40 + launcher.SETTLE + 1.0, waited
    t1 = time.monotonic()
    assert not launcher.wait_for_readers(lambda: False, [imu, clock], 0.2, lambda: time.sleep(0.01))
    assert 0.2 <= time.monotonic() - t1 < 1.2


def test_recorder_sim_log_time_rules(tmp_path):
    """The recorder's ``sim`` rule on hand-made messages (in this process, no graph): what
    comes before the first /clock is held and logged at it (a recorder joining a running
    simulation), unstamped types get the last /clock, a wall-clock stamp is refused as not
    simulated time (logged at the last /clock, one warning), and with no /clock at all the
    held messages keep their stamps (0 for unstamped)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray

    from vbi_ros.nodes import recorder as recmod

    def run(name, messages):
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=0)
        rec = recmod.Recorder(context=ctx, parameter_overrides=[
            Parameter("output", value=str(tmp_path / name)), Parameter("log_time", value="sim")])
        topics = {}
        for topic, type_name, stamped in (("/clock", "rosgraph_msgs/msg/Clock", True),
                                           ("/vehicle/body/imu", "sensor_msgs/msg/Imu", True),
                                           ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", True),
                                           ("/bridge/modal_frequencies", "std_msgs/msg/Float64MultiArray", False)):
            t = recmod._Topic()
            t.name, t.type_name, t.count, t.sub, t.msg_type, t.stamped = topic, type_name, 0, None, None, stamped
            t.channel = rec.writer.add_topic(topic, type_name)
            topics[topic] = t
        for topic, msg in messages:
            rec._handle(topics[topic], serialize_message(msg), None)
        rec.close()
        rec.destroy_node()
        ctx.try_shutdown()
        return {t: [log for log, _ in v] for t, v in read(tmp_path / name).items()}

    def clock(ns):
        c = Clock()
        c.clock.sec, c.clock.nanosec = divmod(ns, 10**9)
        return c

    def stamped(cls, ns):
        m = cls()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(ns, 10**9)
        return m

    joined = 7_200 * 10**9 + 5_000_000            # 2 h into a simulation
    wall = time.time_ns()
    got = run("joined", [("/bridge/modal_frequencies", Float64MultiArray(data=[1.0])),   # latched, first
                         ("/vehicle/body/imu", stamped(Imu, joined)),
                         ("/clock", clock(joined)),
                         ("/vehicle/body/imu", stamped(Imu, joined + 1_000_000)),
                         ("/clock", clock(joined + 1_000_000)),
                         ("/diagnostics", stamped(DiagnosticArray, wall)),             # not on sim time
                         ("/bridge/modal_frequencies", Float64MultiArray(data=[2.0]))])
    assert got["/bridge/modal_frequencies"] == [joined, joined + 1_000_000]
    assert got["/vehicle/body/imu"] == [joined, joined + 1_000_000]
    assert got["/clock"] == [joined, joined + 1_000_000]
    assert got["/diagnostics"] == [joined + 1_000_000]
    # no /clock ever: written at close, at their stamps
    got = run("no_clock", [("/bridge/modal_frequencies", Float64MultiArray(data=[1.0])),
                           ("/vehicle/body/imu", stamped(Imu, 3_000_000))])
    assert got == {"/bridge/modal_frequencies": [0], "/vehicle/body/imu": [3_000_000]}

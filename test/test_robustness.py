"""Robustness (issue 6): bad input, faults and abrupt ends, each injected on purpose.

Every node runs as a separate process (own ROS_DOMAIN_ID, LOCALHOST discovery, see
ros_helpers); the checks are made by independent subscribers in this process, by reading
the bags back (vbi_ros.bag and rosbags) and from the processes' exit codes and logs.

* simulator vs a *stalled* monitoring subscriber (reliable, depth 10, never spins);
* a subscriber joining mid-crossing;
* identifier: the publisher disappears and a new stream comes back; the clock jumps
  backwards (the same stream replayed, like a bag in a loop); a stream at half the
  nominal ``sample_rate``;
* recorder: SIGINT, SIGTERM and SIGKILL at seeded random points while recording a
  running simulator;
* player fed bags truncated at seeded random offsets.

All loops are bounded in count and time; the whole module takes about a minute here.
"""
from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from ros_helpers import (  # noqa: E402
    UDP_ONLY,
    Recorder,
    fast_executor,
    kill,
    spin_until,
    stamp_ns,
    start_node_module,
    start_process,
    stop_process,
    wait_exit,
    wait_for_output,
)
from test_identifier_node import Collector, diag_values, imu, signal_samples  # noqa: E402
from vbi_ros import bag as bagmod  # noqa: E402
from vbi_ros.nodes.launcher import NODES  # noqa: E402

pytestmark = pytest.mark.ros
REPO = Path(__file__).resolve().parents[1]
VERIFICATION = REPO / "config" / "paper_verification.yaml"
SHIPPED_BAG = REPO / "bags" / "paper_crossing" / "paper_crossing_0.mcap"
DT_NS = 1_000_000
START_TIMEOUT = 30.0
DEEP = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                  durability=DurabilityPolicy.VOLATILE)
LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


# ---------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def ros(env):
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("robustness_test", context=ctx)
    executor = fast_executor(ctx)
    executor.add_node(node)
    yield node, executor
    executor.shutdown()
    node.destroy_node()
    ctx.try_shutdown()


@pytest.fixture
def procs():
    """Processes started by a test; whatever is still alive at the end is stopped (by pid)."""
    started = []
    yield started
    for p in started:
        if p.alive():
            p.popen.send_signal(signal.SIGINT)
            try:
                p.popen.wait(timeout=10)
            except subprocess.TimeoutExpired:
                kill(p)


def start_sim(env, log_dir, procs, **params):
    """``python -m vbi_ros.nodes.bridge_sim`` with paper_verification.yaml and ``params``."""
    args = [sys.executable, "-m", "vbi_ros.nodes.bridge_sim", "--ros-args", "--params-file", str(VERIFICATION)]
    for key, value in params.items():
        args += ["-p", f"{key}:={value!r}" if isinstance(value, float) else f"{key}:={value}"]
    p = start_process(args, env, log_dir)
    procs.append(p)
    return p


def stamps(msgs) -> np.ndarray:
    return np.array([stamp_ns(m.header.stamp) for m in msgs], dtype=np.int64)


#: the first stamps a new reliable reader gets may have holes while Fast DDS is still
#: matching it to the running writer (a volatile late joiner: seen here as 2-3 ms holes
#: among the first 40 ms of the axle topic, once in a few runs); that is before the
#: recorder holds anything, so contiguity is checked from MATCHING_NS after the first stamp
MATCHING_NS = 100_000_000


def contiguous(s: np.ndarray, settle_ns: int = 0) -> bool:
    """Stamps exactly 1 ms apart (±1 µs) from ``settle_ns`` after the first to the last."""
    if len(s) == 0:
        return False
    s = s[s >= s[0] + settle_ns]
    return bool(np.all(np.abs(np.diff(s) - DT_NS) <= 1000))


def steps(s: np.ndarray):
    d = np.diff(s)
    bad = np.flatnonzero(np.abs(d - DT_NS) > 1000)
    return [(int(i), int(d[i])) for i in bad[:5]]


#: rclpy's own SIGINT handler would only shut the context down and leave the sleep running
#: (the fixture then SIGKILLed it after 10 s, a shared-memory participant killed in this
#: module's domain, see ros_helpers.UDP_ONLY): without it, and with Python's handler set
#: explicitly (a suite started in the background of a non-interactive shell inherits SIGINT
#: ignored), SIGINT ends the sleep and the node is destroyed before the shutdown
STALLED_SUBSCRIBER = """
import signal, sys, time
import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import Imu
signal.signal(signal.SIGINT, signal.default_int_handler)
rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
node = rclpy.create_node("stalled_monitor")
qos = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
node.create_subscription(Imu, "vehicle/body/imu", lambda msg: None, qos)
print("stalled_monitor: subscribed, never spinning", flush=True)
try:
    time.sleep(float(sys.argv[1]))    # never spins: its reader queue fills and stays full
except KeyboardInterrupt:
    pass
node.destroy_node()
rclpy.try_shutdown()
"""


# ---------------------------------------------------------------------------- simulator
CROSSING_1S = {"vehicle.start_position": 25.0, "simulation.real_time_factor": 1.0}


@pytest.mark.realtime
def test_simulator_unaffected_by_a_stalled_subscriber(ros, env, tmp_path, procs):
    """A reliable depth-10 subscriber that never spins (its own process) must not slow the
    simulator down nor starve a healthy subscriber: exit 0 within the 1 s crossing, the
    end's wait for acknowledgements (launcher.ACK_TIMEOUT, which a stalled reader may use
    up: 1-2 s seen) and 1 s (start-up excluded: from the first sample), all 1001 samples to
    the healthy one."""
    from vbi_ros.nodes.launcher import ACK_TIMEOUT

    node, ex = ros
    exit_bound = 1.0 + ACK_TIMEOUT + 1.0
    stalled = start_process([sys.executable, "-c", STALLED_SUBSCRIBER, "60"], env, tmp_path)
    procs.append(stalled)
    assert wait_for_output(stalled, "never spinning", START_TIMEOUT), stalled.output()[1]
    healthy = Recorder(node, Imu, "vehicle/body/imu", DEEP)
    try:
        sim = start_sim(env, tmp_path, procs, **CROSSING_1S, **{"simulation.wait_for_subscribers": 2})
        assert spin_until(ex, lambda: len(healthy) > 0 or not sim.alive(), START_TIMEOUT), sim.output()[1]
        first = healthy.received[0]
        spin_until(ex, lambda: not sim.alive(), exit_bound)
        ended = time.monotonic()
        last = healthy.received[-1]
        code = wait_exit(sim, 10.0)
        spin_until(ex, lambda: len(healthy) >= 1001, 1.0)
    finally:
        node.destroy_subscription(healthy.sub)
    out, err = sim.output()
    assert code == 0, err
    assert "subscribers after" not in out + err          # it did wait for both of them
    assert stalled.alive(), "the stalled subscriber should still be sleeping"
    s = stamps(healthy.msgs)
    published = re.search(r"1001 in ([0-9.]+) s of wall time", out + err)
    assert published, out + err
    print(f"stalled subscriber: the simulator published for {published[1]} s; last sample received "
          f"{last - first:.3f} s and simulator exit {ended - first:.2f} s after the first sample; "
          f"healthy subscriber got {len(s)} samples, wall rate "
          f"{(len(s) - 1) / (healthy.received[-1] - healthy.received[0]):.1f} Hz")
    # the publishing itself, timed by the simulator (this process's own stalls on a loaded
    # host delayed its receipt of the last sample by 0.11 s once); the healthy reader
    # within 0.25 s of it
    assert float(published[1]) == pytest.approx(1.0, abs=0.05), "the stalled reader slowed the publishing down"
    assert last - first <= float(published[1]) + 0.25, "the healthy reader fell behind"
    assert ended - first <= exit_bound, f"simulator took {ended - first:.2f} s for a 1 s crossing"
    assert len(s) == 1001 and s[0] == 0 and contiguous(s), (len(s), steps(s))
    assert "1001 samples published" in out + err


CLOCK_COUNTER = """
import signal, sys, time
import rclpy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from vbi_ros.nodes.time_bases import cdr_stamp_ns
from vbi_ros.ros_glue import clock_qos
signal.signal(signal.SIGINT, signal.default_int_handler)
rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
node = rclpy.create_node("clock_counter")
stamps, last_at = [], [time.monotonic() + float(sys.argv[2])]


def on_clock(data):
    stamps.append(cdr_stamp_ns(data))
    last_at[0] = time.monotonic()
    if len(stamps) == 1:
        print("clock_counter: first message", flush=True)


node.create_subscription(Clock, "/clock", on_clock, clock_qos(10000), raw=True)
print("clock_counter: subscribed", flush=True)
try:    # until argv[1] s without a message (the first one expected within argv[2] s)
    while time.monotonic() - last_at[0] < float(sys.argv[1]):
        rclpy.spin_once(node, timeout_sec=0.05)
except KeyboardInterrupt:
    pass
steps = {b - a for a, b in zip(stamps, stamps[1:])}
print(f"clock_counter: {len(stamps)} messages, {stamps[0] if stamps else -1} to {stamps[-1] if stamps else -1} ns, "
      f"steps {sorted(steps)[:5]} ns", flush=True)
node.destroy_node()
rclpy.try_shutdown()
"""


def test_simulator_waits_for_a_stopped_clock_reader(ros, env, tmp_path, procs):
    """A reliable ``/clock`` reader whose process is stopped (SIGSTOP: a recorder that
    gets no core) at its first message of a 6 s crossing at 5x real time, and continued
    1 s after the stream's end, gets a contiguous ``/clock`` from 0 and more than 1000
    messages: the simulator waits at the end for ``/clock``'s acknowledgements
    (launcher.ACK_TIMEOUT) as for the sensor streams', so what the stopped reader's
    transport dropped is resent.  Measured: 6001 of 6001 in 12 of 14 runs, 3815 and 5115;
    before the fix the simulator left once this process's body IMU reader had
    acknowledged, and the reader got 3-24 (3 runs).  Whether it catches up the whole tail
    within ACK_TIMEOUT depends on Fast DDS's heartbeats, so the full count is not
    asserted.  The first message is the cue because only data shows
    that the writer has matched the reader.  The simulator and the reader talk UDP: a
    stopped reader's shared-memory port fills, and Fast DDS may drop it as unresponsive."""
    from vbi_ros.nodes.launcher import ACK_TIMEOUT

    node, ex = ros
    env = dict(env, **UDP_ONLY)
    counter = start_process([sys.executable, "-c", CLOCK_COUNTER, "6.0", "30.0"], env, tmp_path)
    procs.append(counter)
    assert wait_for_output(counter, "subscribed", START_TIMEOUT), counter.output()[1]
    taken = []          # the simulator's awaited reader: raw, so that it keeps up and acknowledges
    body = node.create_subscription(Imu, "vehicle/body/imu", taken.append, DEEP, raw=True)
    try:
        sim = start_sim(env, tmp_path, procs, **{"simulation.real_time_factor": 5.0,
                                                 "simulation.wait_for_subscribers": 1})
        assert spin_until(ex, lambda: "first message" in counter.output()[0] or not sim.alive(), START_TIMEOUT,
                          step=0.005), counter.output()
        counter.popen.send_signal(signal.SIGSTOP)
        try:
            assert spin_until(ex, lambda: "pass 1 done" in "".join(sim.output()) or not sim.alive(), 30.0)
            spin_until(ex, lambda: len(taken) >= 6001, 1.0)
            assert len(taken) == 6001, len(taken)
        finally:
            counter.popen.send_signal(signal.SIGCONT)
        assert spin_until(ex, lambda: not sim.alive(), ACK_TIMEOUT + 5.0), sim.output()[1]
        assert wait_exit(sim, 1.0) == 0, sim.output()[1]
        assert wait_exit(counter, 20.0) == 0, counter.output()[1]
    finally:
        node.destroy_subscription(body)
    out = "".join(counter.output())
    got = re.search(r"clock_counter: (\d+) messages, (-?\d+) to (-?\d+) ns, steps \[([0-9, ]*)\]", out)
    assert got, out
    count, first, last = int(got[1]), int(got[2]), int(got[3])
    print(f"stopped /clock reader: {count} messages, {first / 1e9:.3f} to {last / 1e9:.3f} s")
    assert first == 0 and got[4] == str(DT_NS) and count == last // DT_NS + 1, out
    assert count > 1000, f"the stopped reader got {count} of 6001 /clock messages: nothing was resent"


def test_subscriber_joining_mid_crossing(ros, env, tmp_path, procs):
    """A subscriber created ~0.5 s after the first sample gets every sample from its first
    one to the end of the crossing (volatile: nothing before it joined)."""
    node, ex = ros
    early = Recorder(node, Imu, "vehicle/body/imu", DEEP)
    late = None
    try:
        sim = start_sim(env, tmp_path, procs, **CROSSING_1S, **{"simulation.wait_for_subscribers": 1})
        assert spin_until(ex, lambda: len(early) > 0 or not sim.alive(), START_TIMEOUT), sim.output()[1]
        spin_until(ex, lambda: not sim.alive(), 0.5)
        joined_at = stamp_ns(early.msgs[-1].header.stamp)
        late = Recorder(node, Imu, "vehicle/body/imu", DEEP)
        spin_until(ex, lambda: not sim.alive(), 10.0)
        assert wait_exit(sim, 10.0) == 0, sim.output()[1]
        spin_until(ex, lambda: len(early) >= 1001 and len(late) and stamps(late.msgs)[-1] >= 1000 * DT_NS, 2.0)
    finally:
        node.destroy_subscription(early.sub)
        if late is not None:
            node.destroy_subscription(late.sub)
    s = stamps(late.msgs)
    print(f"late joiner: created at sim stamp {joined_at / 1e6:.0f} ms, first sample {s[0] / 1e6:.0f} ms, "
          f"{len(s)} samples to {s[-1] / 1e6:.0f} ms")
    assert len(s) > 0, "the late subscriber got nothing"
    assert s[0] >= joined_at, "a volatile subscriber got samples from before it existed"
    assert s[0] - joined_at < 400 * DT_NS, "matching took more than 0.4 s"
    assert s[-1] == 1000 * DT_NS and contiguous(s), (s[0], s[-1], steps(s))
    assert len(s) == (s[-1] - s[0]) // DT_NS + 1
    assert len(early) == 1001


# ---------------------------------------------------------------------------- identifier
TONES_A = [(6.1, 1.0), (17.3, 0.1), (42.7, 0.01)]
TONES_B = [(8.3, 1.0), (23.9, 0.1), (51.1, 0.01)]


def reference_estimate(samples, sample_rate=1000.0):
    """What the identifier's own code makes of the same samples offline (the reference)."""
    from vbi_ros.identification import IdentifierConfig, SlidingIdentifier
    ident = SlidingIdentifier(IdentifierConfig(), sample_rate)
    for t, z in samples:
        ident.push(t, z)
    return ident.end_crossing().frequencies


def publish(node, ex, pub, samples, speed=2.0, burst=20, rate=1000.0):
    """Publish ``samples`` [(t, z)] at ``speed`` x their stamp rate ``rate`` (bounded)."""
    t0 = time.monotonic()
    for i, (t, z) in enumerate(samples):
        pub.publish(imu(t, z))
        if i % burst == burst - 1:
            ex.spin_once(timeout_sec=0.0)
            ahead = (i + 1) / (rate * speed) - (time.monotonic() - t0)
            if ahead > 0:
                time.sleep(ahead)


def _wait_for_identifier(ex, proc, on_graph, timeout):
    """Spin until ``on_graph()`` or the identifier process ended; it must be alive, then
    discovery gets 0.5 s to settle on the node's side too."""
    assert spin_until(ex, lambda: on_graph() or not proc.alive(), timeout) and proc.alive(), (
        f"identifier did not come up:\n{proc.output()[1]}")
    spin_until(ex, lambda: False, 0.5)


def wait_connected(node, ex, pub, proc, timeout=START_TIMEOUT):
    """Until the *identifier's* subscription matched ``pub`` (a subscription count alone can be
    a process of an earlier test that the graph still lists)."""
    def matched():
        names = {i.node_name for i in node.get_subscriptions_info_by_topic(pub.topic_name)}
        return "identifier" in names and pub.get_subscription_count() > 0
    _wait_for_identifier(ex, proc, matched, timeout)


def wait_publishing_to(node, ex, collector, proc, timeout=START_TIMEOUT):
    """Until the *identifier's* publisher of ``collector``'s topic is on the graph: a
    volatile collector misses what is published before the two have matched (the first
    crossing of a fast-starting simulator, 1.5 s after the identifier came up, was lost
    once on a loaded machine)."""
    topic = collector.sub.topic_name
    _wait_for_identifier(ex, proc, lambda: "identifier" in {
        i.node_name for i in node.get_publishers_info_by_topic(topic)}, timeout)


def assert_tones(found, tones, rel=2e-3):
    found = np.asarray(found)
    assert len(found) == len(tones), found
    for f, _ in tones:
        assert np.min(np.abs(found - f)) / f < rel, (f, found)


@pytest.fixture
def entities(ros):
    """``entities.pub(topic)`` / ``entities.collect(type, topic, qos)``: publishers and
    collectors of this test, destroyed at its end (a publisher left behind would be taken
    for the simulator by a later test's recorder)."""
    node, _ = ros

    class Entities:
        def __init__(self):
            self.pubs, self.subs = [], []

        def pub(self, topic="vehicle/body/imu"):
            p = node.create_publisher(Imu, topic, DEEP)
            self.pubs.append(p)
            return p

        def collect(self, msg_type, topic, qos):
            c = Collector(node, msg_type, topic, qos)
            self.subs.append(c.sub)
            return c

    e = Entities()
    yield e
    for p in e.pubs:
        node.destroy_publisher(p)          # False (no-op) if the test destroyed it already
    for sub in e.subs:
        node.destroy_subscription(sub)


@pytest.fixture
def identifier(env, tmp_path, procs):
    def _start(**params):
        p = start_node_module("vbi_ros.nodes.identifier", dict(input_reliability="reliable", **params),
                              env, tmp_path)
        procs.append(p)
        return p
    return _start


def test_identifier_publisher_disappears_and_comes_back(ros, identifier, entities):
    """Publisher destroyed for > input_timeout: the first crossing ends (input timeout);
    a new publisher with a new stream: a second, correct crossing; diagnostics count 2."""
    node, ex = ros
    proc = identifier(input_timeout=0.3)
    crossing = entities.collect(Float64MultiArray, "identification/crossing_frequencies", LATCHED)
    diags = entities.collect(DiagnosticArray, "/diagnostics", 50)
    a = signal_samples(2.0, TONES_A, t0=1000.0)
    b = signal_samples(2.0, TONES_B, t0=5000.0, seed=1)
    pub = entities.pub()
    wait_connected(node, ex, pub, proc)
    publish(node, ex, pub, a)
    node.destroy_publisher(pub)                                   # the publisher disappears
    assert spin_until(ex, lambda: len(crossing.msgs) >= 1, 5.0), proc.output()[1]
    assert proc.alive()
    spin_until(ex, lambda: False, 0.5)
    pub = entities.pub()    # and comes back
    wait_connected(node, ex, pub, proc)
    publish(node, ex, pub, b)
    assert spin_until(ex, lambda: len(crossing.msgs) >= 2 and diags.msgs
                      and diag_values(diags.msgs[-1])["crossings"] == "2", 5.0), proc.output()[1]
    v = diag_values(diags.msgs[-1])
    node.destroy_publisher(pub)
    out, err = stop_process(proc)
    first, second = (np.array(m.data) for m in crossing.msgs[:2])
    print(f"publisher gone/back: crossings {v['crossings']}, estimates {first.round(3)} / {second.round(3)}; "
          f"received {v['samples_received']}, gaps {v['gaps']}, restarts {v['stamp_restarts']}")
    assert len(crossing.msgs) == 2
    assert_tones(first, TONES_A)
    assert_tones(second, TONES_B)
    np.testing.assert_allclose(first, reference_estimate(a), rtol=1e-9)
    np.testing.assert_allclose(second, reference_estimate(b), rtol=1e-9)
    assert out.count("(input timeout)") + err.count("(input timeout)") == 2
    assert v["gaps"] == "0" and v["stamp_restarts"] == "0" and v["samples_received"] == "4000"


def test_identifier_clock_jumping_backwards(ros, identifier, entities):
    """The same 2 s stream twice in a row (a bag played in a loop): the stamps jump back by
    2 s > restart_jump: one stamp restart, two crossings, both estimates correct."""
    node, ex = ros
    proc = identifier(input_timeout=0.3)
    crossing = entities.collect(Float64MultiArray, "identification/crossing_frequencies", LATCHED)
    diags = entities.collect(DiagnosticArray, "/diagnostics", 50)
    a = signal_samples(2.0, TONES_A, t0=1000.0)
    pub = entities.pub()
    wait_connected(node, ex, pub, proc)
    publish(node, ex, pub, a + a)                                 # no pause between the two
    assert spin_until(ex, lambda: len(crossing.msgs) >= 2 and diags.msgs
                      and diag_values(diags.msgs[-1])["crossings"] == "2", 5.0), proc.output()[1]
    v = diag_values(diags.msgs[-1])
    node.destroy_publisher(pub)
    out, err = stop_process(proc)
    print(f"clock jump: restarts {v['stamp_restarts']}, crossings {v['crossings']}, "
          f"out of order {v['out_of_order']}, estimates {[[round(f, 3) for f in m.data] for m in crossing.msgs]}")
    assert v["stamp_restarts"] == "1" and v["out_of_order"] == "0" and v["crossings"] == "2"
    assert "(stamp discontinuity)" in out + err and "(input timeout)" in out + err
    ref = reference_estimate(a)
    for m in crossing.msgs[:2]:
        assert_tones(m.data, TONES_A)
        np.testing.assert_allclose(np.array(m.data), ref, rtol=1e-9)
    assert int(v["samples_accepted"]) == int(v["samples_received"]) == 4000


def test_identifier_stream_at_half_the_sample_rate(ros, identifier, entities):
    """500 Hz stamps into a node told sample_rate 1000.  What happens (by design of
    SlidingIdentifier.push): every 2 ms step is a "gap" of one missing sample, short
    enough (<= gap_fill_max) to be filled by linear interpolation, so the record is the
    stream upsampled to 1 kHz; gaps = gap_samples_filled = N - 1, the status is WARN
    (anomalies), effective_rate_hz reports the real 500 Hz, and the tones (below 150 Hz,
    far from the interpolation's images at 500 - f Hz) are still identified."""
    node, ex = ros
    proc = identifier(input_timeout=0.3, sample_rate=1000.0)
    crossing = entities.collect(Float64MultiArray, "identification/crossing_frequencies", LATCHED)
    diags = entities.collect(DiagnosticArray, "/diagnostics", 50)
    n = 1500                                                       # 3 s at 500 Hz
    t = 1000.0 + np.arange(n) / 500.0
    z = 9.81 + sum(a * np.sin(2 * np.pi * f * (t - 1000.0) + 0.4) for f, a in TONES_A)
    samples = list(zip(t, z))
    pub = entities.pub()
    wait_connected(node, ex, pub, proc)
    publish(node, ex, pub, samples, rate=500.0)
    assert spin_until(ex, lambda: crossing.msgs and diags.msgs
                      and diag_values(diags.msgs[-1])["crossings"] == "1", 5.0), proc.output()[1]
    spin_until(ex, lambda: False, 1.2)                            # a periodic diagnostics too
    assert proc.alive(), proc.output()[1]
    last = diags.msgs[-1]
    v = diag_values(last)
    stop_process(proc)
    est = np.array(crossing.msgs[-1].data)
    print(f"500 Hz stream, sample_rate 1000: received {v['samples_received']}, accepted "
          f"{v['samples_accepted']}, gaps {v['gaps']}, filled {v['gap_samples_filled']}, "
          f"effective_rate_hz {v['effective_rate_hz']}, record {v.get('crossing_record_s')} s, "
          f"level {last.status[0].level!r}, estimate {est.round(3)}")
    assert v["samples_received"] == v["samples_accepted"] == str(n)
    assert v["gaps"] == str(n - 1) and v["gap_samples_filled"] == str(n - 1)
    assert float(v["effective_rate_hz"]) == pytest.approx(500.0, rel=1e-3)
    assert last.status[0].level == DiagnosticStatus.WARN and f"{n - 1} gaps" in last.status[0].message
    assert_tones(est, TONES_A, rel=5e-3)


def test_identifier_held_up_counts_queued_input_as_input(ros, env):
    """A stalled identifier process (here: never spun) that wakes after input_timeout with
    messages queued takes them before deciding the input stopped: no crossing split.  Real
    silence still ends the crossing."""
    from rclpy.parameter import Parameter

    from vbi_ros.nodes.identifier import Identifier

    node, ex = ros
    ident = Identifier(context=node.context, namespace="/held_up", parameter_overrides=[
        Parameter("use_odometry", value=False), Parameter("input_timeout", value=0.2),
        Parameter("window_length", value=0.2), Parameter("hop", value=0.05)])
    try:
        pub = node.create_publisher(Imu, "/held_up/vehicle/body/imu", DEEP)
        assert spin_until(ex, lambda: pub.get_subscription_count() > 0, 10.0)
        samples = signal_samples(0.4, TONES_A)
        for t, z in samples[:200]:
            pub.publish(imu(t, z))

        def taken_200():
            ident._take_batch()
            return ident._ident.stats.received >= 200

        assert spin_until(ex, taken_200, 5.0)
        assert ident._ident.in_crossing
        for t, z in samples[200:]:
            pub.publish(imu(t, z))
        time.sleep(0.5)                           # held up for more than input_timeout
        ident._check_timeout()                    # the executor runs ready timers first
        assert ident._ident.in_crossing and ident._ident.stats.received == len(samples)
        time.sleep(0.3)                           # now silence
        ident._check_timeout()
        assert not ident._ident.in_crossing and ident._ident.stats.crossings == 1
        node.destroy_publisher(pub)
    finally:
        ident.destroy_node()


def test_identifier_odometry_separates_passes_in_a_row(ros, env, tmp_path, procs, entities):
    """bridge_sim with simulation.passes 2 (two 1 s crossings in a row, x = 25..30 m each)
    into the identifier with use_odometry: two crossings.  The odometry jumps from
    bridge_end straight back to 25 m, never off the bridge; the boundary is seen only because
    the first sample of pass 2 is judged with the last odometry of pass 1 extrapolated past
    bridge_end (the odometry of a sample is published after its Imu).  The samples judged
    that way (until pass 2's first odometry arrives) are dropped: a few ms per crossing."""
    node, ex = ros
    crossing = entities.collect(Float64MultiArray, "identification/crossing_frequencies", DEEP)
    diags = entities.collect(DiagnosticArray, "/diagnostics", 50)
    ident = start_node_module("vbi_ros.nodes.identifier", {
        "input_reliability": "reliable", "use_odometry": True, "bridge_start": 0.0, "bridge_end": 30.0,
        "input_timeout": 0.5, "f_min": 2.0}, env, tmp_path)
    procs.append(ident)
    assert wait_for_output(ident, "identifying on", START_TIMEOUT), ident.output()[1]
    wait_publishing_to(node, ex, crossing, ident)      # DEEP is volatile: both crossings are needed
    sim = start_sim(env, tmp_path, procs, **CROSSING_1S, **{"simulation.passes": 2,
                                                            "simulation.wait_for_subscribers": 1})
    assert wait_exit(sim, 60.0) == 0, sim.output()[1]
    # both crossings' estimates (a loaded identifier may still be in pass 2 when the
    # simulator exits: "any crossing, not in one" also holds between the two)
    spin_until(ex, lambda: len(crossing.msgs) >= 2 and diags.msgs
               and diag_values(diags.msgs[-1])["in_crossing"] == "false", 5.0)
    spin_until(ex, lambda: False, 1.2)
    out, err = stop_process(ident)
    v = diag_values(diags.msgs[-1])
    ended = [ln.split("]: ", 1)[1] for ln in (out + err).splitlines() if "ended (" in ln]
    print(f"passes 2 with odometry: crossings {v['crossings']}, off_bridge {v['off_bridge']}, "
          f"received {v['samples_received']}; {ended}")
    assert "2002 samples published" in "".join(sim.output())
    assert v["crossings"] == "2" and len(crossing.msgs) == 2, ended
    assert "left the bridge" in ended[0], ended
    n = [int(e.split(" samples")[0].rsplit(" ", 1)[1]) for e in ended]
    assert 950 <= n[0] <= 1001 and 950 <= n[1] <= 1001, ended       # <= 50 ms dropped per crossing
    assert int(v["samples_received"]) + int(v["off_bridge"]) == 2002


# ---------------------------------------------------------------------------- recorder
class LastStamp:
    """Cheap subscriber: count and newest stamp of the body IMU (the simulator's progress)."""

    def __init__(self, node):
        self.count, self.last_ns = 0, -1
        self.sub = node.create_subscription(Imu, "vehicle/body/imu", self._cb, DEEP)

    def _cb(self, msg):
        self.count += 1
        self.last_ns = max(self.last_ns, stamp_ns(msg.header.stamp))


def read_imu_stamps(bag_dir: Path) -> dict[str, np.ndarray]:
    """Imu stamps per topic, via rosbags (an independent rosbag2 reader)."""
    from rosbags.highlevel import AnyReader
    out = {}
    with AnyReader([bag_dir]) as reader:
        conns = [c for c in reader.connections if c.msgtype == "sensor_msgs/msg/Imu"]
        for c in conns:
            out[c.topic] = []
        for c, _t, raw in reader.messages(connections=conns):
            m = reader.deserialize(raw, c.msgtype)
            out[c.topic].append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)
    return {k: np.array(v, dtype=np.int64) for k, v in out.items()}


def chunk_imu_counts(path: Path) -> list[int]:
    """Body-IMU messages in each complete chunk of a (possibly truncated) MCAP file."""
    from mcap.records import Channel, Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk
    counts, body = [], set()
    if not path.is_file():
        return counts
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f, emit_chunks=True).records:
                if isinstance(rec, Channel) and rec.topic == "/vehicle/body/imu":
                    body.add(rec.id)
                if isinstance(rec, Chunk):
                    recs = breakup_chunk(rec)
                    body |= {r.id for r in recs if isinstance(r, Channel) and r.topic == "/vehicle/body/imu"}
                    counts.append(sum(isinstance(r, Message) and r.channel_id in body for r in recs))
        except Exception:  # noqa: BLE001 - the truncation
            pass
    return counts


FLUSH_PERIOD = 0.5
#: Fast DDS participant profile with a 2 s lease (the recorder trials' processes)
SHORT_LEASE_PROFILE = Path(__file__).resolve().parent / "fastdds_short_lease.xml"
READY = ("/vehicle/body/imu", "/vehicle/axle/imu", "/bridge/midspan")
#: longest wait for a new recorder's first data (Fast-DDS issues #5053, #2811: a reader
#: restarted after a crash can stay matched without data; seen here for 1.2-4 s, and under
#: heavy load for over 15 s after two SIGKILLed readers): beyond Fast DDS's default
#: participant lease (20 s), after which the killed readers are dropped
DATA_STALL = 25.0
#: published by the simulator but not yet written by the recorder when it is signalled:
#: the reader queue and the DDS pipe, 0.15 s at 1 kHz (measured here: 0-40 samples)
IN_FLIGHT = 150
#: the longest wait for a core (run delay) of one of the recorder's threads in this last
#: stretch before the signal is added to the bounds: a recorder that is not scheduled
#: cannot take (on the shared 2-core machine one such wait of its main thread lasted
#: 290 ms, with 1 ms of CPU meanwhile), nor receive (its middleware threads: once the
#: recorder was 250 samples behind with its main thread's wait at 21 ms)
SCHEDULING_WINDOW = 0.5


def scheduling_ns(pid: int) -> dict[int, tuple[int, int]]:
    """Thread id -> (CPU time, run delay) so far of every thread of process ``pid``, ns
    (``/proc/<pid>/task/<tid>/schedstat``; run delay: runnable but waiting for a core)."""
    out = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            fields = (task / "schedstat").read_text().split()
        except OSError:         # the thread ended meanwhile
            continue
        out[int(task.name)] = (int(fields[0]), int(fields[1]))
    return out


def scheduling_between(before: dict, after: dict, pid: int) -> tuple[int, int]:
    """(the main thread's CPU time, the longest run delay of any thread) between two
    :func:`scheduling_ns` readings, ns: a reader whose middleware thread waits for a core
    receives nothing meanwhile, whatever its main thread does."""
    cpu = after[pid][0] - before[pid][0]
    waits = [after[t][1] - before[t][1] for t in after.keys() & before.keys()]
    return cpu, max(waits, default=0)


def test_recorder_signals_at_random_points(ros, env, tmp_path, procs):
    """SIGINT, SIGTERM, SIGKILL, 3 trials each, at seeded random points 0.3-2.0 s after the
    first chunk of the recording of a running simulator is on disk (real time, unlimited
    passes).  SIGINT/SIGTERM: exit 0,
    a valid bag (BagReader and rosbags), contiguous Imu stamps (after MATCHING_NS), up to the
    signal (within IN_FLIGHT samples).  SIGKILL: ``vbi-bag recover`` rescues a bag with
    contiguous stamps, losing at most the unfinished chunk (<= the largest chunk's body-IMU
    count, itself <= flush_period x 1 kHz) plus IN_FLIGHT samples.  Both bounds add the
    longest time one of the recorder's threads (its main thread, or a middleware thread
    that receives) waited for a core in the SCHEDULING_WINDOW before the signal (the
    machine's other load; the recorder's own stalls are CPU time or blocking, not run
    delay, and still count against it); the report line gives its main thread's CPU time
    and that wait."""
    node, ex = ros
    # Fast DDS's shared-memory transport (its default on one host) can leave a reader started
    # after a SIGKILLed one matched but without any data for > 15 s (seen here after 2-3
    # kills; Fast-DDS issues #5469, #5053, #2811): the middleware's fault, not the
    # recorder's, so the simulator and the recorders talk UDP here (the test's own
    # subscriber keeps both transports)
    # ... and announce a 2 s lease, so that the killed recorders are dropped soon (after the
    # default 20 s a new reader was still seen without data under heavy load)
    env = dict(env, **UDP_ONLY, FASTRTPS_DEFAULT_PROFILES_FILE=str(SHORT_LEASE_PROFILE))
    rng = np.random.default_rng(6)
    trials = [(sig, float(rng.uniform(0.3, 2.0)))
              for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL) for _ in range(3)]
    rng.shuffle(trials)
    progress = LastStamp(node)
    report = []
    try:
        sim = start_sim(env, tmp_path, procs, **{"simulation.real_time_factor": 1.0, "simulation.passes": 0,
                                                 "simulation.wait_for_subscribers": 1})
        assert spin_until(ex, lambda: progress.count > 0 or not sim.alive(), START_TIMEOUT), sim.output()[1]
        deadline = time.monotonic() + 80.0 + 2 * DATA_STALL
        for i, (sig, delay) in enumerate(trials):
            assert time.monotonic() < deadline, f"recorder trials over time after {i}: {report}"
            out = tmp_path / f"bag{i}"
            rec = start_node_module("vbi_ros.nodes.recorder", {"output": str(out), "chunk_size": 131072,
                                                              "flush_period": FLUSH_PERIOD}, env, tmp_path)
            procs.append(rec)
            # ready: subscribed to the IMUs and to a topic only the simulator publishes, and
            # the first chunk with body-IMU messages is on disk (data really flows: after a
            # SIGKILLed reader, Fast DDS's shared-memory transport can leave the next reader
            # matched but without data for seconds, see DATA_STALL)
            t_start = time.monotonic()
            assert spin_until(ex, lambda: all(f"subscribed to {t} " in "".join(rec.output()) for t in READY)
                              or not rec.alive(), START_TIMEOUT), rec.output()[1]
            mcap = out / f"{out.name}_0.mcap"
            assert spin_until(ex, lambda: sum(chunk_imu_counts(mcap)) > 0 or not rec.alive(), DATA_STALL,
                              step=0.1), (f"trial {i}: recorder subscribed but got no data in {DATA_STALL} s",
                                          report, rec.output()[1][-2000:])
            ready_s = time.monotonic() - t_start
            count0 = progress.count
            early = max(0.0, delay - SCHEDULING_WINDOW)
            spin_until(ex, lambda: False, early)
            sched0 = scheduling_ns(rec.popen.pid)
            spin_until(ex, lambda: False, delay - early)
            ex.spin_once(timeout_sec=0.0)
            at_signal = progress.last_ns
            cpu, wait = scheduling_between(sched0, scheduling_ns(rec.popen.pid), rec.popen.pid)
            waited = wait // DT_NS                  # in samples (ms at 1 kHz)
            sim_ran = progress.count - count0       # the simulator's progress meanwhile
            name = signal.Signals(sig).name
            if sig == signal.SIGKILL:
                rec.popen.send_signal(sig)
                rec.popen.wait(timeout=10)
                broken = out / f"{out.name}_0.mcap"
                assert not (out / "metadata.yaml").exists()
                with pytest.raises(bagmod.BagError, match=broken.name):
                    bagmod.BagReader(broken)
                chunks = chunk_imu_counts(broken)
                fixed = tmp_path / f"fixed{i}"
                r = subprocess.run([sys.executable, "-m", "vbi_ros.cli.bag", "recover", str(broken), str(fixed)],
                                   capture_output=True, text=True, timeout=60)
                assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
                bag_dir = fixed
            else:
                stop_process(rec, sig, timeout=20.0)
                chunks = []
                bag_dir = out
            reader = bagmod.BagReader(bag_dir)
            data = read_imu_stamps(bag_dir)
            body = data.get("/vehicle/body/imu", np.zeros(0, np.int64))
            axle = data.get("/vehicle/axle/imu", np.zeros(0, np.int64))
            if len(body):
                assert reader.topics["/vehicle/body/imu"].message_count == len(body)
            lost = (at_signal - body[-1]) // DT_NS if len(body) else None
            report.append(f"{name} {delay:.2f} s after data flowed (recorder ready in {ready_s:.1f} s): "
                          f"{len(body)} body Imu "
                          f"[{body[0] / 1e9 if len(body) else 0:.3f}..{body[-1] / 1e9 if len(body) else 0:.3f} s], "
                          f"{lost} behind the simulator ({sim_ran} published meanwhile; recorder in the last "
                          f"{delay - early:.2f} s: {cpu / 1e6:.0f} ms CPU, a thread waited up to {waited} ms "
                          f"for a core)"
                          + (f", {len(chunks)} complete chunks of <= {max(chunks, default=0)} body Imu" if chunks or
                             sig == signal.SIGKILL else ""))
            for s in (body, axle):
                assert contiguous(s, MATCHING_NS), (name, delay, len(s), steps(s), sim_ran,
                                                    rec.output()[1][-3000:])
            if sig == signal.SIGKILL:
                assert len(body) == sum(chunks)
                bound = min(max(chunks, default=0), int(FLUSH_PERIOD * 1000)) + IN_FLIGHT + waited
                if not chunks:        # killed before the first chunk closed: all of it lost
                    bound = int(FLUSH_PERIOD * 1000) + IN_FLIGHT + waited
                    lost = (at_signal - 0) // DT_NS if not len(body) else lost
                assert lost is None or lost <= bound, (name, delay, lost, bound, chunks)
            else:
                assert len(body) >= 200 and lost <= IN_FLIGHT + waited, (name, delay, len(body), lost, waited)
                # the topics are subscribed one by one as discovered: they start apart; each ends
                # within IN_FLIGHT of the signal
                assert (at_signal - axle[-1]) // DT_NS <= IN_FLIGHT + waited, (name, axle[-1], body[-1], waited)
        assert sim.alive(), sim.output()[1]
        stop_process(sim)
    finally:
        node.destroy_subscription(progress.sub)
        print("recorder signals:\n  " + "\n  ".join(report))


# ---------------------------------------------------------------------------- player
def test_player_rejects_randomly_truncated_bags(env, tmp_path, procs):
    """The shipped bag cut at seeded random offsets (plus one inside the magic): exit 1,
    exactly one ``player: error:`` line naming the file, no traceback."""
    data = SHIPPED_BAG.read_bytes()
    rng = np.random.default_rng(66)
    # + inside the magic, the footer and the closing magic (the summary section is lost)
    offsets = sorted({5, len(data) - 30, len(data) - 1, *(int(x) for x in rng.integers(8, len(data), 6))})
    players = []
    for off in offsets:
        cut = tmp_path / f"cut_at_{off}.mcap"
        cut.write_bytes(data[:off])
        p = start_process([sys.executable, "-m", "vbi_ros.nodes.player", str(cut)], env, tmp_path)
        procs.append(p)
        players.append((off, cut, p))
    lines = []
    for off, cut, p in players:                   # all run at once; each is bounded
        code = wait_exit(p, 60.0)
        out, err = p.output()
        errors = [ln for ln in err.splitlines() if ln.startswith("player: error: ")]
        lines.append(f"{off:>8} B ({off / len(data):5.1%}): exit {code}: {errors[0] if errors else err[-200:]}")
        assert code == 1, (off, code, err)
        assert "Traceback" not in out + err, err
        assert len(errors) == 1 and cut.name in errors[0], (off, err)
    print("truncated bags:\n  " + "\n  ".join(lines))


@pytest.mark.ros
def test_signals_during_start_up_are_never_lost(env, tmp_path, procs):
    """SIGINT or SIGTERM at seeded random moments of a node's first 1.5 s (while it is
    still importing rclpy and scipy, declaring parameters, or already spinning) must end
    it with exit status 0 and no traceback.  Before vbi_ros.nodes.launcher, a SIGINT caught
    inside an import was swallowed and the identifier then ran until killed."""
    rng = np.random.default_rng(1214)
    cases = []
    for i in range(8):
        name = ("identifier", "bridge_sim")[i % 2]
        exe = [sys.executable, "-m", NODES[name]] if i % 4 < 2 else [str(Path(sys.executable).parent / name)]
        sig = (signal.SIGINT, signal.SIGTERM)[(i // 2) % 2]
        cases.append((exe, sig, float(rng.uniform(0.15, 1.5))))
    for exe, sig, delay in cases:
        if not Path(exe[0]).exists():
            pytest.skip(f"{exe[0]} not installed")
        p = start_process(exe + ["--ros-args", "-p", "simulation.real_time_factor:=1.0"]
                          if "bridge_sim" in " ".join(exe) else exe, env, tmp_path)
        procs.append(p)
        time.sleep(delay)
        p.popen.send_signal(sig)
        code = wait_exit(p, 30.0)
        out, err = p.output()
        assert code == 0, (exe, signal.Signals(sig).name, f"{delay:.2f} s", code, err[-1500:])
        assert "Traceback" not in out + err, err


@pytest.mark.ros
def test_player_signals_at_random_points(env, tmp_path, procs):
    """The player, looping over the shipped bag, stopped by SIGINT or SIGTERM at seeded
    random moments (before, during and between loops): exit status 0 within a few
    seconds, no traceback, nothing written."""
    rng = np.random.default_rng(605)
    before = set(tmp_path.iterdir())
    for i in range(6):
        sig = (signal.SIGINT, signal.SIGTERM)[i % 2]
        delay = float(rng.uniform(0.2, 4.0))
        p = start_process([sys.executable, "-m", "vbi_ros.nodes.player", str(SHIPPED_BAG), "--ros-args",
                           "-p", "loop:=true", "-p", "rate:=4.0"], env, tmp_path / f"logs{i}")
        procs.append(p)
        time.sleep(delay)
        t0 = time.monotonic()
        p.popen.send_signal(sig)
        code = wait_exit(p, 30.0)
        out, err = p.output()
        assert code == 0, (signal.Signals(sig).name, f"{delay:.2f} s", code, err[-1500:])
        assert "Traceback" not in out + err, err
        assert time.monotonic() - t0 < 10.0
    assert {q for q in tmp_path.iterdir() if not q.name.startswith("logs")} == before

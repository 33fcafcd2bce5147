"""Cross-process tests of the identifier node: the node runs as a separate process; this
process publishes synthetic Imu (1 kHz stamps, a synthetic clock, faster than real time)
and checks what independent subscribers receive."""
import math
import signal
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from ros_helpers import reap, ros_test_node, spin_until, start_node_module, stop_process, wait_exit  # noqa: E402

pytestmark = pytest.mark.ros
MODULE = "vbi_ros.nodes.identifier"
FS = 1000.0
RELIABLE = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.fixture(scope="module")
def ros(env):
    with ros_test_node("identifier_test", env) as pair:
        yield pair


@pytest.fixture
def start(env, tmp_path):
    procs = []

    def _start(**params):
        p = start_node_module(MODULE, params, env, tmp_path)
        procs.append(p)
        return p

    yield _start
    reap(procs)                          # tests stop their node; clean up after failures


class Collector:
    def __init__(self, node, msg_type, topic, qos):
        self.msgs = []
        self.sub = node.create_subscription(msg_type, topic, self.msgs.append, qos)


def diag_values(msg):
    return {kv.key: kv.value for kv in msg.status[0].values}


def imu(t, z, frame="body"):
    m = Imu()
    m.header.frame_id = frame
    sec = math.floor(t)
    m.header.stamp.sec = int(sec)
    m.header.stamp.nanosec = int(round((t - sec) * 1e9)) % 1_000_000_000
    m.linear_acceleration.z = float(z)
    return m


def feed(node, executor, pub, samples, speed=2.0, burst=20, extra=None):
    """Publish ``samples`` [(t, z), ...] at ``speed`` x real time (bursts of ``burst``);
    ``extra(t)`` may publish other messages (odometry) along the way."""
    t0 = time.monotonic()
    for i, (t, z) in enumerate(samples):
        pub.publish(imu(t, z))
        if extra is not None:
            extra(t)
        if i % burst == burst - 1:
            executor.spin_once(timeout_sec=0.0)
            ahead = (i + 1) / (FS * speed) - (time.monotonic() - t0)
            if ahead > 0:
                time.sleep(ahead)


def odometry(pub, t0, x0, v, first=0):
    """``extra`` of :func:`feed`: 50 Hz odometry on ``pub`` of a vehicle at x = x0 + v (t − t0)
    (m, m/s), from the sample ``first`` (index from t0) on."""
    def publish(ti):
        k = int(round((ti - t0) * FS))
        if k >= first and k % 20 == 0:
            m = Odometry()
            m.header.stamp = imu(ti, 0.0).header.stamp
            m.pose.pose.position.x = x0 + v * (ti - t0)
            m.twist.twist.linear.x = v
            pub.publish(m)
    return publish


def wait_connected(node, executor, pub, proc, timeout=20.0):
    ok = spin_until(executor, lambda: pub.get_subscription_count() > 0 or not proc.alive(), timeout)
    assert ok and proc.alive(), f"node did not come up:\n{proc.output()[1]}"
    spin_until(executor, lambda: False, 0.5)     # let discovery settle on the node's side too


def signal_samples(T, freqs_amps, t0=1000.0, seed=0):
    t = t0 + np.arange(int(round(T * FS))) / FS
    x = 9.81 + 1e-7 * np.random.default_rng(seed).standard_normal(t.size)
    for f, a in freqs_amps:
        x += a * np.sin(2 * np.pi * f * (t - t0) + 0.4)
    return list(zip(t, x))


TONES = [(6.1, 1.0), (17.3, 0.1), (42.7, 0.01)]


def identifier_with_outputs(ros, start):
    """An identifier process (input_timeout 0.3 s), this process's Imu publisher to it and
    collectors of its frequencies and spectrum, connected: (proc, pub, freqs, spec)."""
    node, ex = ros
    proc = start(input_timeout=0.3)
    pub = node.create_publisher(Imu, "vehicle/body/imu", RELIABLE)
    freqs = Collector(node, Float64MultiArray, "identification/frequencies", 50)
    spec = Collector(node, Float64MultiArray, "identification/spectrum", 50)
    wait_connected(node, ex, pub, proc)
    return proc, pub, freqs, spec


def test_identifies_frequencies_and_latches_crossing_result(ros, start):
    node, ex = ros
    proc, pub, freqs, spec = identifier_with_outputs(ros, start)
    assert spin_until(ex, lambda: node.count_publishers("/identification/frequencies") > 0, 10.0)
    feed(node, ex, pub, signal_samples(4.0, TONES))
    assert spin_until(ex, lambda: len(freqs.msgs) >= 8, 10.0), len(freqs.msgs)
    last = freqs.msgs[-1]
    assert last.layout.dim[0].label == "frequency_hz"
    assert last.layout.dim[0].size == len(last.data)
    assert list(last.data) == sorted(last.data)
    for f, _ in TONES:
        assert min(abs(np.array(last.data) - f)) / f < 2e-3, list(last.data)
    assert spin_until(ex, lambda: len(spec.msgs) > 0, 5.0)
    s = spec.msgs[-1]
    assert [d.label for d in s.layout.dim] == ["row", "bin"] and s.layout.dim[0].size == 2
    n = s.layout.dim[1].size
    f_axis, mag = np.array(s.data[:n]), np.array(s.data[n:])
    assert len(s.data) == 2 * n and np.all(np.diff(f_axis) > 0)
    assert f_axis[np.argmax(mag)] == pytest.approx(6.1, abs=0.05)
    assert mag.max() == pytest.approx(1.0, rel=0.05)

    # the crossing ends after input_timeout without input; a late subscriber still gets it
    time.sleep(1.0)
    late = Collector(node, Float64MultiArray, "identification/crossing_frequencies", LATCHED)
    assert spin_until(ex, lambda: len(late.msgs) > 0, 10.0), proc.output()[1]
    result = np.array(late.msgs[-1].data)
    assert late.msgs[-1].layout.dim[0].label == "frequency_hz"
    assert len(result) == len(TONES), result
    for f, _ in TONES:
        assert min(abs(result - f)) / f < 1e-3, result
    out, err = stop_process(proc)
    assert "crossing 1 ended" in out + err


def test_diagnostics_count_malformed_input(ros, start):
    node, ex = ros
    proc = start(input_timeout=0.3, input_reliability="reliable")
    pub = node.create_publisher(Imu, "vehicle/body/imu", RELIABLE)
    diags = Collector(node, DiagnosticArray, "/diagnostics", 50)
    wait_connected(node, ex, pub, proc)
    clean = signal_samples(2.0, [(11.0, 1.0)])
    samples = []
    for i, (t, z) in enumerate(clean):
        if i in (100, 300, 500, 700, 900):
            samples.append((t, float("nan")))           # non-finite value
        elif i in (1000, 1100, 1200):
            samples.append((t, z))
            samples.append((t - 0.004, z))              # out of order
        elif i in (1300, 1400):
            samples.append((t, z))
            samples.append((t, z))                      # duplicate stamp
        else:
            samples.append((t, z))
    feed(node, ex, pub, samples)

    # the crossing ends by input timeout; the diagnostics published then hold the totals
    assert spin_until(ex, lambda: diags.msgs and diag_values(diags.msgs[-1]).get("crossings") == "1",
                      10.0), [diag_values(m) for m in diags.msgs[-1:]]
    v = diag_values(diags.msgs[-1])
    assert diags.msgs[-1].status[0].name == "identifier: input"
    assert (v["non_finite"], v["out_of_order"], v["duplicates"]) == ("5", "3", "2")
    assert v["gaps"] == "5" and v["gap_samples_filled"] == "5"       # the NaN holes
    received = int(v["samples_received"])
    assert len(samples) - 50 <= received <= len(samples)      # discovery may eat the first few
    assert int(v["samples_accepted"]) == received - 10
    assert float(v["effective_rate_hz"]) == pytest.approx(FS, rel=5e-3)
    assert diags.msgs[-1].status[0].level == DiagnosticStatus.WARN   # anomalies seen
    assert "11.0" in v["last_crossing_frequencies_hz"]
    stop_process(proc)


def test_messages_in_the_wrong_frame_are_counted_and_skipped(ros, start):
    node, ex = ros
    proc = start(input_timeout=0.3, input_reliability="reliable", expected_frame_id="body")
    pub = node.create_publisher(Imu, "vehicle/body/imu", RELIABLE)
    diags = Collector(node, DiagnosticArray, "/diagnostics", 50)
    crossing = Collector(node, Float64MultiArray, "identification/crossing_frequencies", LATCHED)
    wait_connected(node, ex, pub, proc)
    t0 = time.monotonic()
    for i, (t, z) in enumerate(signal_samples(2.0, [(11.0, 1.0)])):
        pub.publish(imu(t, z))
        if i % 100 == 50:
            pub.publish(imu(t + 0.0005, 100.0, frame="axle"))   # another sensor's sample
        if i % 20 == 19:
            ex.spin_once(timeout_sec=0.0)
            ahead = (i + 1) / (FS * 2.0) - (time.monotonic() - t0)
            if ahead > 0:
                time.sleep(ahead)
    assert spin_until(ex, lambda: crossing.msgs and diags.msgs
                      and diag_values(diags.msgs[-1]).get("crossings") == "1", 10.0)
    v = diag_values(diags.msgs[-1])
    assert v["wrong_frame"] == "20" and v["out_of_order"] == "0" and v["gaps"] == "0", v
    assert any(abs(f - 11.0) < 0.05 for f in crossing.msgs[-1].data), crossing.msgs[-1].data
    stop_process(proc)


def test_odometry_defines_the_crossing_and_its_speed(ros, start):
    """The odometry delimits the crossing and gives its speed: on the bridge the signal is
    the pair 9 -+ 3 v/(2L) of a mode n = 3 (v = 5 m/s by odometry, L = 10 m), which the
    node reports once, at 9 Hz, although its vehicle_speed parameter (2 m/s) is wrong;
    identification/crossing_peaks carries it with its confidence and pair in the
    documented 5 x N layout."""
    node, ex = ros
    proc = start(use_odometry=True, bridge_start=10.0, bridge_end=20.0, input_timeout=5.0, vehicle_speed=2.0)
    pub = node.create_publisher(Imu, "vehicle/body/imu", RELIABLE)
    odom_pub = node.create_publisher(Odometry, "vehicle/odom", 50)
    late = Collector(node, Float64MultiArray, "identification/crossing_frequencies", LATCHED)
    peaks = Collector(node, Float64MultiArray, "identification/crossing_peaks", LATCHED)
    wait_connected(node, ex, pub, proc)
    spin_until(ex, lambda: odom_pub.get_subscription_count() > 0, 10.0)
    t0, v, x0 = 1000.0, 5.0, 5.0              # x = 5 m + 5 m/s: on the bridge for t0+1 .. t0+3 s
    t = t0 + np.arange(4000) / FS
    on = (x0 + v * (t - t0) >= 10.0) & (x0 + v * (t - t0) <= 20.0)
    half = 3 * v / (2 * 10.0)
    z = 9.81 + np.where(on, np.sin(2 * np.pi * (9.0 - half) * t) + np.sin(2 * np.pi * (9.0 + half) * t + 0.5),
                        np.sin(2 * np.pi * 23.0 * t))

    feed(node, ex, pub, list(zip(t, z)), extra=odometry(odom_pub, t0, x0, v))
    # ends when the odometry says the vehicle left the bridge, not by the 5 s timeout
    assert spin_until(ex, lambda: len(late.msgs) > 0 and len(peaks.msgs) > 0, 3.0), proc.output()[1]
    assert np.array(late.msgs[-1].data) == pytest.approx([9.0], rel=1e-3)
    table = peaks.msgs[-1]
    assert [d.label for d in table.layout.dim] == ["field", "peak"]
    rows, n = table.layout.dim[0].size, table.layout.dim[1].size
    assert rows == 5 and table.layout.dim[0].stride == 5 * n and len(table.data) == 5 * n
    field = dict(zip(("frequency_hz", "confidence", "height_db", "pair_mode", "stability"),
                     np.array(table.data).reshape(5, n)))
    best = int(np.argmax(field["confidence"]))
    assert field["frequency_hz"][best] == pytest.approx(9.0, rel=1e-3)
    assert field["pair_mode"][best] == 3 and field["confidence"][best] > 0.99
    out, err = stop_process(proc)
    assert "left the bridge" in out + err


def test_samples_before_the_first_odometry_wait_for_it(ros, start):
    """The odometry starts 0.4 s after the Imu stream (as when the node's odometry reader
    matches its writer late): the samples of those 0.4 s wait for the first fix and are
    placed by it, so the crossing holds every sample whose position lies on the bridge."""
    node, ex = ros
    proc = start(use_odometry=True, bridge_start=0.0, bridge_end=10.0, input_timeout=5.0)
    pub = node.create_publisher(Imu, "vehicle/body/imu", RELIABLE)
    odom_pub = node.create_publisher(Odometry, "vehicle/odom", 50)
    diags = Collector(node, DiagnosticArray, "/diagnostics", 50)
    wait_connected(node, ex, pub, proc)
    spin_until(ex, lambda: odom_pub.get_subscription_count() > 0, 10.0)
    t0, v, x0 = 1000.0, 5.0, -0.2512          # enters the bridge 50 ms in, leaves it 2 s later
    t = t0 + np.arange(2600) / FS
    x = x0 + v * (t - t0)
    on = int(np.count_nonzero((x >= 0.0) & (x <= 10.0)))
    z = 9.81 + np.sin(2 * np.pi * 7.0 * t)

    feed(node, ex, pub, list(zip(t, z)), extra=odometry(odom_pub, t0, x0, v, first=400))   # from t0 + 0.4 s
    assert spin_until(ex, lambda: any(diag_values(m)["crossings"] == "1" and diag_values(m)["off_bridge"] ==
                                      str(t.size - on) for m in diags.msgs), 5.0), \
        (proc.output()[1], [diag_values(m)["off_bridge"] for m in diags.msgs[-3:]])
    assert diag_values(diags.msgs[-1])["held_for_odometry"] == "0"
    out, err = stop_process(proc)
    assert f"crossing 1 ended (left the bridge): 2.00 s, {on} samples" in out + err, out + err


@pytest.mark.parametrize("params,expect", [
    ({"window_length": -1.0}, ["window_length", "-1.0"]),
    ({"window_lenght": 2.0}, ["window_lenght", "window_length"]),      # typo: did you mean
    ({"exclusion_bands": [3.0]}, ["exclusion_bands"]),
], ids=["out-of-range", "unknown", "odd-bands"])
def test_invalid_parameter_exits_nonzero(start, params, expect):
    proc = start(**params)
    code = wait_exit(proc, 20.0)
    out, err = proc.output()
    assert code != 0
    for text in expect:
        assert text in out + err
    assert "Traceback" not in out + err


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_clean_shutdown_on_signal(ros, start, sig):
    node, ex = ros
    proc = start()
    pub = node.create_publisher(Imu, "vehicle/body/imu", RELIABLE)
    wait_connected(node, ex, pub, proc)
    feed(node, ex, pub, signal_samples(0.6, [(8.0, 1.0)]))      # busy with data when stopped
    stop_process(proc, sig)
    node.destroy_publisher(pub)


def test_set_parameters_at_run_time(ros, start):
    """A run-time (analysis) parameter is applied to what the node computes next; a value
    out of range, one that breaks a cross-field rule, one of the wrong type and a change
    to a read-only parameter are refused with a reason (naming the parameter, except for
    the type, which rclpy refuses itself), and the node keeps its old value and keeps
    identifying."""
    from rcl_interfaces.msg import ParameterType
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    node, ex = ros
    proc, pub, freqs, spec = identifier_with_outputs(ros, start)
    client = AsyncParameterClient(node, "identifier")
    assert client.wait_for_services(10.0), "parameter services of /identifier not available"

    def set_one(name, value):
        fut = client.set_parameters([Parameter(name, value=value)])
        assert spin_until(ex, fut.done, 10.0), "no set_parameters response"
        return fut.result().results[0]

    for name, value in (("f_min", 2.0), ("f_max", 30.0)):
        ok = set_one(name, value)
        assert ok.successful, ok.reason
    for name, value, words in [("f_max", 1.0, ["f_max"]),              # below f_min = 2 Hz
                               ("f_max", -5.0, ["f_max"]),             # out of range
                               ("threshold_db", "loud", ["DOUBLE"]),   # wrong type (rclpy says so)
                               ("window_length", 2.0, [])]:             # read-only
        bad = set_one(name, value)
        assert not bad.successful, (name, value)
        for w in words:
            assert w in bad.reason, (name, bad.reason)
    got = client.get_parameters(["f_max"])
    assert spin_until(ex, got.done, 10.0)
    value = got.result().values[0]
    assert value.type == ParameterType.PARAMETER_DOUBLE and value.double_value == 30.0

    feed(node, ex, pub, signal_samples(4.0, TONES))
    assert spin_until(ex, lambda: len(spec.msgs) > 0 and len(freqs.msgs) >= 2, 10.0), proc.output()[1]
    s = spec.msgs[-1]
    n = s.layout.dim[1].size
    assert np.array(s.data[:n]).max() <= 30.0 + 0.5                      # the new band
    found = np.array(freqs.msgs[-1].data)
    assert len(found) == 2 and np.all(np.abs(found - [6.1, 17.3]) < 0.05), found   # 42.7 Hz now out
    stop_process(proc)

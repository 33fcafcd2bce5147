"""Cross-process tests of the ``bridge_sim`` node.

The node runs as a separate process: the executable installed by ``colcon build`` (the
session fixture ``colcon_ws``), started by a shell that sourced ``install/setup.sh``,
with the installed ``paper_verification.yaml`` plus a parameter file written by the
test.  Independent subscribers in this process check what arrives; the reference for
the numbers is the offline simulation (``vbi-simulate``'s :func:`simulate`) of the same
parameters.
"""
import math
import signal
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rcl_interfaces.msg import ParameterType  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.parameter_client import AsyncParameterClient  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from colcon_ws import REPO, executable, installed_env, share, sourced  # noqa: E402
from references import PAPER_FREQUENCIES  # noqa: E402
from ros_helpers import (  # noqa: E402
    Recorder,
    _ros_value,
    fast_executor,
    reap,
    ros_test_node,
    spin_until,
    stamp_ns,
    start_process,
    stop_process,
    wait_exit,
)

pytestmark = pytest.mark.ros
G = 9.81
DT_NS = 1_000_000
LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
DEEP = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
#: a node start (interpreter, rclpy, numba cache) takes 1-3 s here; generous for load
START_TIMEOUT = 30.0


# ---------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def env(env):
    """conftest's env, with the colcon workspace's install/ sourced."""
    return installed_env(env)


@pytest.fixture(scope="module")
def ros(env):
    with ros_test_node("bridge_sim_test", env, fast_executor) as pair:
        yield pair


def param_file(path, params):
    """A ``bridge_sim: ros__parameters:`` YAML file of flat dotted ``params``."""
    lines = ["/**/bridge_sim:", "  ros__parameters:"]     # applies in any namespace
    lines += [f"    {key}: {_ros_value(value)}" for key, value in params.items()]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def start(colcon_ws, env, tmp_path):
    """``start(params, ros_args=(), cli=())``: the installed bridge_sim with the installed
    paper_verification.yaml, then a file of ``params``, then ``cli`` arguments."""
    procs = []

    def _start(params=None, ros_args=(), cli=()):
        f = param_file(tmp_path / f"params{len(procs)}.yaml", params or {})
        args = [executable(colcon_ws, "bridge_sim"), "--ros-args",
                "--params-file", share(colcon_ws, "config", "paper_verification.yaml"),
                "--params-file", f, *cli, *ros_args]
        p = start_process(sourced(colcon_ws, args), env, tmp_path)
        procs.append(p)
        return p

    yield _start
    reap(procs)                          # tests stop their node; clean up after failures


def offline(**overrides):
    """The offline ``vbi-simulate`` result of paper_verification.yaml with ``overrides``."""
    from vbi_ros.cli.simulate import simulate
    from vbi_ros.params import load_parameter_file
    from vbi_ros.scenario import BRIDGE_SIM_SCHEMA

    sets = [f"{k}={_ros_value(v)}" for k, v in overrides.items()]
    return simulate(load_parameter_file(REPO / "config/paper_verification.yaml", BRIDGE_SIM_SCHEMA, sets))


def run_to_end(ex, proc, done, timeout=START_TIMEOUT):
    """Spin until the node exits (or ``done()``), then collect what is still in flight."""
    spin_until(ex, lambda: not proc.alive() or done(), timeout)
    code = wait_exit(proc, 10.0)
    spin_until(ex, done, 1.0)
    return code


def imu_z(rec):
    return np.array([m.linear_acceleration.z for m in rec.msgs])


def stamps(rec):
    return np.array([stamp_ns(m.header.stamp) for m in rec.msgs], dtype=np.int64)


def assert_every_sample(rec, n, first_ns=0):
    """``n`` messages, in order, 1 ms apart (±1 µs), the first at ``first_ns``."""
    s = stamps(rec)
    assert len(s) == n, f"{rec.topic}: {len(s)} of {n} samples received"
    assert abs(s[0] - first_ns) <= 1000, s[:3]
    d = np.diff(s)
    assert np.all(np.abs(d - DT_NS) <= 1000), f"{rec.topic}: stamp steps {sorted(set(d.tolist()))[:5]} ns"


def wall_rate(rec):
    r = rec.received
    return (len(r) - 1) / (r[-1] - r[0])


# ---------------------------------------------------------------------------- tests
CROSSING = {"vehicle.start_position": 25.0, "simulation.real_time_factor": 1.0,
            "simulation.wait_for_subscribers": 1, "imu.body_frame_id": "truck_body",
            "imu.axle_frame_id": "truck_axle", "odom.frame_id": "deck", "odom.child_frame_id": "wheel"}


def crossing(ros, start):
    node, ex = ros
    body = Recorder(node, Imu, "vehicle/body/imu", 10)          # default QoS, as a user would
    axle = Recorder(node, Imu, "vehicle/axle/imu", 10)
    clock = Recorder(node, Clock, "/clock", DEEP)
    odom = Recorder(node, Odometry, "vehicle/odom", DEEP)
    mid = Recorder(node, Vector3Stamped, "bridge/midspan", DEEP)
    late = []
    try:
        proc = start(CROSSING)
        assert spin_until(ex, lambda: len(body) > 0 or not proc.alive(), START_TIMEOUT), proc.output()[1]
        # a subscriber that joins after the start still gets the (latched) frequencies
        late.append(Recorder(node, Float64MultiArray, "bridge/modal_frequencies", LATCHED))
        code = run_to_end(ex, proc, lambda: len(body) >= 1001 and len(axle) >= 1001 and len(late[0]) > 0)
        assert code == 0, proc.output()[1]
        return body, axle, clock, odom, mid, late[0], proc
    finally:
        for rec in (body, axle, clock, odom, mid, *late):
            node.destroy_subscription(rec.sub)


@pytest.mark.realtime
def test_crossing_in_real_time(ros, start):
    """1 s crossing at real time: every sample of both IMUs, 1 ms stamps, 1 kHz wall rate,
    REP 145 fields, the offline simulation's numbers; clock, odometry, midspan, frequencies."""
    attempts = []
    for _ in range(3):      # two retries: on this loaded 2-core machine a test process stalled
        body, axle, clock, odom, mid, freqs, proc = crossing(ros, start)   # >10 ms overflows depth 10
        attempts.append(f"{len(body)}/{len(axle)} samples, {wall_rate(body):.2f} Hz")
        if len(body) == len(axle) == 1001 and abs(wall_rate(body) / 1000.0 - 1.0) <= 0.01:
            break
    rates = [wall_rate(body)]
    ref = offline(**{"vehicle.start_position": 25.0})
    n = ref["t"].size
    assert n == 1001
    for rec in (body, axle):
        assert len(rec) == n, f"{rec.topic}: {attempts}"
        assert_every_sample(rec, n)
    assert abs(rates[-1] / 1000.0 - 1.0) <= 0.01, f"wall-clock rate: {attempts}, expected 1000 Hz ± 1 %"

    for rec, frame, acc in ((body, "truck_body", ref["body_acc"]), (axle, "truck_axle", ref["axle_acc"])):
        m0 = rec.msgs[0]
        assert m0.header.frame_id == frame and all(m.header.frame_id == frame for m in rec.msgs)
        assert m0.orientation_covariance[0] == -1.0 and m0.angular_velocity_covariance[0] == -1.0
        assert list(m0.linear_acceleration_covariance) == [0.0] * 9          # no noise: unknown
        np.testing.assert_allclose(imu_z(rec), acc + G, rtol=0, atol=1e-9)
        assert all(m.linear_acceleration.x == 0.0 and m.linear_acceleration.y == 0.0 for m in rec.msgs)
    assert np.ptp(ref["body_acc"]) > 1e-3          # the comparison is not trivial: the bridge moves

    c = np.array([stamp_ns(m.clock) for m in clock.msgs])
    assert len(c) > 0.9 * n and np.all(np.diff(c) > 0) and c[-1] == stamps(body)[-1]

    assert 95 <= len(odom) <= 101, len(odom)            # odom.rate 100 Hz
    for m in odom.msgs:
        t = stamp_ns(m.header.stamp) * 1e-9
        assert (m.header.frame_id, m.child_frame_id) == ("deck", "wheel")
        assert m.pose.pose.position.x == pytest.approx(25.0 + 5.0 * t, abs=1e-9)
        assert m.twist.twist.linear.x == 5.0

    assert len(mid) > 0.9 * n and all(m.header.frame_id == "deck" for m in mid.msgs)
    k = np.rint(np.array([stamp_ns(m.header.stamp) for m in mid.msgs]) / DT_NS).astype(int)
    np.testing.assert_allclose([m.vector.x for m in mid.msgs], ref["bridge_mid_disp"][k], rtol=0, atol=1e-12)
    np.testing.assert_allclose([m.vector.z for m in mid.msgs], ref["bridge_mid_acc"][k], rtol=0, atol=1e-9)

    assert len(freqs) == 1
    f = np.array(freqs.msgs[0].data)
    assert freqs.msgs[0].layout.dim[0].label == "frequency_hz" and freqs.msgs[0].layout.dim[0].size == 5
    assert np.all(np.diff(f) > 0)
    np.testing.assert_allclose(f, PAPER_FREQUENCIES, rtol=1e-3)
    log = "".join(proc.output())
    assert "damping ratios of modes 1-5: 0 %, 0 %, 0 %, 0 %, 0 %" in log, log   # start-up log
    assert "v/l_e = 6.667 Hz inside the band" in log, log        # the paper's 40 elements: comb warning
    print(f"bridge_sim 1 kHz crossing: {'; '.join(attempts)}")


#: a 7.5 t two-axle truck on paper_verification.yaml's bridge, rigid front wheel, tyred rear
TWO_AXLE = {"vehicle.model": "two_axle", "vehicle.sprung_mass": 6300.0, "vehicle.pitch_inertia": 12000.0,
            "vehicle.axle_spacing": 3.6, "vehicle.front_axle_distance": 1.98, "vehicle.unsprung_mass": 500.0,
            "vehicle.suspension_stiffness": 360000.0, "vehicle.damping_ratio": 0.1,
            "vehicle.rear.unsprung_mass": 700.0, "vehicle.rear.suspension_stiffness": 550000.0,
            "vehicle.rear.damping_ratio": 0.1, "vehicle.rear.tyre_stiffness": 3.2e6,
            "vehicle.rear.tyre_damping_ratio": 0.03, "vehicle.start_position": -1.0, "simulation.duration": 0.5}


def test_two_axle_topics(ros, start):
    """two_axle: vehicle/front_axle/imu and vehicle/rear_axle/imu instead of vehicle/axle/imu,
    the body IMU at the body centre fixed to the pitching body (specific force
    (−sin θ, 0, cos θ)(q̈ + g), angular_velocity.y = θ̇, its covariance given: zero = unknown
    without gyro noise), odometry at the body centre with the pitch as its orientation;
    every number the offline simulation's."""
    node, ex = ros
    recs = {name: Recorder(node, Imu, f"vehicle/{name}/imu", DEEP) for name in ("body", "front_axle", "rear_axle",
                                                                                 "axle")}
    odom = Recorder(node, Odometry, "vehicle/odom", DEEP)
    try:
        proc = start(dict(TWO_AXLE, **{"simulation.real_time_factor": 0.0, "simulation.wait_for_subscribers": 1,
                                       "odom.rate": 0.0}))
        # spin until the node exits: its reliable writers wait for our acknowledgements
        code = run_to_end(ex, proc, lambda: False)
    finally:
        for rec in (*recs.values(), odom):
            node.destroy_subscription(rec.sub)
    assert code == 0, proc.output()[1]
    ref = offline(**TWO_AXLE)
    n = ref["t"].size
    assert n == 501 and np.ptp(ref["pitch"]) > 1e-6 and len(recs["axle"]) == 0
    for name, frame in (("front_axle", "vehicle_front_axle"), ("rear_axle", "vehicle_rear_axle")):
        rec = recs[name]
        assert_every_sample(rec, n)
        assert all(m.header.frame_id == frame for m in rec.msgs)
        assert rec.msgs[0].angular_velocity_covariance[0] == -1.0
        np.testing.assert_allclose(imu_z(rec), ref[f"{name}_acc"] + G, rtol=0, atol=1e-9)
    body = recs["body"]
    assert_every_sample(body, n)
    m0 = body.msgs[0]
    assert m0.header.frame_id == "vehicle_body" and m0.orientation_covariance[0] == -1.0
    assert list(m0.angular_velocity_covariance) == [0.0] * 9
    force = ref["body_acc"] + G
    np.testing.assert_allclose(imu_z(body), np.cos(ref["pitch"]) * force, rtol=0, atol=1e-9)
    np.testing.assert_allclose([m.linear_acceleration.x for m in body.msgs], -np.sin(ref["pitch"]) * force,
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose([m.angular_velocity.y for m in body.msgs], ref["pitch_rate"], rtol=0, atol=1e-12)
    assert all(m.angular_velocity.x == 0.0 and m.angular_velocity.z == 0.0 for m in body.msgs)
    assert len(odom) == n
    np.testing.assert_allclose([m.pose.pose.position.x for m in odom.msgs], ref["x_center"], atol=1e-9)
    np.testing.assert_allclose(ref["x_center"], -1.0 - 1.98 + 5.0 * ref["t"], atol=1e-9)   # the body centre
    np.testing.assert_allclose([2 * math.asin(m.pose.pose.orientation.y) for m in odom.msgs], ref["pitch"],
                               atol=1e-12)
    np.testing.assert_allclose([m.twist.twist.angular.y for m in odom.msgs], ref["pitch_rate"], atol=1e-12)


def test_two_passes(ros, start):
    """passes 2: stamps keep running 1 ms apart across the passes; each pass starts again
    from the initial state (same samples); at rest before the bridge z is exactly g."""
    node, ex = ros
    # a deep reader queue: a stall of this process (the suite runs two ROS tests at once)
    # must not drop samples, which keep-last 10 at 1 kHz does after 10 ms
    body = Recorder(node, Imu, "vehicle/body/imu", DEEP)
    proc = start({"vehicle.start_position": -0.5, "simulation.duration": 0.3, "simulation.passes": 2,
                  "simulation.real_time_factor": 1.0, "simulation.wait_for_subscribers": 1})
    code = run_to_end(ex, proc, lambda: len(body) >= 602)
    node.destroy_subscription(body.sub)
    out, err = proc.output()
    assert code == 0, err
    assert_every_sample(body, 602)
    z = imu_z(body)
    np.testing.assert_array_equal(z[:301], z[301:])
    assert np.all(z[:90] == G)                                   # wheel still before the bridge
    assert np.ptp(z[110:301]) > 1e-4                             # and then on it
    assert "pass 2 done: 602 samples published" in out + err


def test_noise(ros, start):
    """noise_density 0.01 m/s²/√Hz at 1 kHz: σ = 0.01·√500; covariance diagonal σ²."""
    node, ex = ros
    # a deep reader queue: the statistics need the samples, and a stall of this process (two
    # ROS tests run at once) overflows keep-last 10 at 1 kHz after 10 ms (CI lost 155 so)
    body = Recorder(node, Imu, "vehicle/body/imu", DEEP)
    proc = start({"vehicle.start_position": -5.0, "simulation.duration": 0.5, "imu.noise_density": 0.01,
                  "simulation.real_time_factor": 1.0, "simulation.wait_for_subscribers": 1})
    code = run_to_end(ex, proc, lambda: len(body) >= 501)
    node.destroy_subscription(body.sub)
    assert code == 0, proc.output()[1]
    assert len(body) > 400, len(body)
    sigma = 0.01 * math.sqrt(1.0 / (2 * 0.001))
    cov = np.array(body.msgs[0].linear_acceleration_covariance).reshape(3, 3)
    np.testing.assert_allclose(cov, np.diag([sigma**2] * 3), rtol=1e-12, atol=0)
    z = imu_z(body)
    xs = np.array([m.linear_acceleration.x for m in body.msgs])
    assert np.std(z, ddof=1) == pytest.approx(sigma, rel=0.1)
    assert np.std(xs, ddof=1) == pytest.approx(sigma, rel=0.1)
    assert abs(z.mean() - G) < 4 * sigma / math.sqrt(z.size)
    assert body.msgs[0].orientation_covariance[0] == -1.0


@pytest.mark.parametrize("cli,expect", [
    (["-p", "vehicle.sprung_mass:=-1.0"], ["vehicle.sprung_mass", "-1.0"]),
    (["-p", "vehicle.speed:=5"], ["vehicle.speed", "5.0"]),                 # int for a double
    (["-p", "solver.time_step:=0.01"], ["solver.time_step", "0.01"]),        # cannot resolve mode 5
    (["-p", "vehicle.sped:=1.0"], ["vehicle.sped", "vehicle.speed"]),        # typo: did you mean
], ids=["negative-mass", "int-for-double", "time-step", "unknown"])
def test_invalid_parameter_refused(ros, start, cli, expect):
    node, ex = ros
    body = Recorder(node, Imu, "vehicle/body/imu", 10)
    freqs = Recorder(node, Float64MultiArray, "bridge/modal_frequencies", LATCHED)
    # wait_for_subscribers: a node that went on anyway would wait for us and publish
    proc = start({"simulation.wait_for_subscribers": 1, "simulation.wait_timeout": 5.0}, cli=cli)
    spin_until(ex, lambda: not proc.alive(), START_TIMEOUT)
    code = wait_exit(proc, 10.0)
    spin_until(ex, lambda: False, 0.5)
    node.destroy_subscription(body.sub)
    node.destroy_subscription(freqs.sub)
    out, err = proc.output()
    assert code != 0, err
    for text in expect:
        assert text in out + err, err
    assert "Traceback" not in out + err, err
    assert len(body) == 0 and len(freqs) == 0, "published despite an invalid parameter"


# names unique to this test run, so that no other publisher on the domain can feed them
_RUN = f"{__import__('os').getpid()}"


@pytest.mark.parametrize("ros_args,topic", [
    (["-r", f"__ns:=/truck{_RUN}"], f"/truck{_RUN}/vehicle/body/imu"),
    (["-r", f"vehicle/body/imu:=/imu_remapped{_RUN}"], f"/imu_remapped{_RUN}"),
], ids=["namespace", "remap"])
def test_namespace_and_remap(ros, start, ros_args, topic):
    node, ex = ros
    moved = Recorder(node, Imu, topic, DEEP)
    default = Recorder(node, Imu, "/vehicle/body/imu", DEEP)
    proc = start({"simulation.duration": 0.1, "simulation.real_time_factor": 0.0,
                  "simulation.wait_for_subscribers": 1, "simulation.wait_timeout": 20.0}, ros_args=ros_args)
    code = run_to_end(ex, proc, lambda: len(moved) >= 101)
    node.destroy_subscription(moved.sub)
    node.destroy_subscription(default.sub)
    out, err = proc.output()
    assert code == 0, err
    assert "subscribers after" not in out + err, err          # it did not start on a timeout
    assert_every_sample(moved, 101)
    assert len(default) == 0


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_clean_shutdown_mid_crossing(ros, start, sig):
    node, ex = ros
    body = Recorder(node, Imu, "vehicle/body/imu", 10)
    proc = start({"simulation.duration": 60.0, "simulation.real_time_factor": 1.0,
                  "simulation.wait_for_subscribers": 1})
    assert spin_until(ex, lambda: len(body) >= 300 or not proc.alive(), START_TIMEOUT), proc.output()[1]
    t0 = time.monotonic()
    stop_process(proc, sig, timeout=5.0)        # asserts exit code 0 and no traceback
    elapsed = time.monotonic() - t0
    node.destroy_subscription(body.sub)
    assert elapsed < 5.0
    print(f"bridge_sim {signal.Signals(sig).name}: exited in {elapsed:.3f} s")


@pytest.mark.realtime
def test_set_real_time_factor_at_run_time(ros, start):
    node, ex = ros
    body = Recorder(node, Imu, "vehicle/body/imu", 10)
    proc = start({"simulation.duration": 60.0, "simulation.real_time_factor": 1.0,
                  "simulation.wait_for_subscribers": 1})
    client = AsyncParameterClient(node, "bridge_sim")
    try:
        assert spin_until(ex, lambda: len(body) >= 100 or not proc.alive(), START_TIMEOUT), proc.output()[1]
        assert client.services_are_ready(), "parameter services of /bridge_sim not available"

        def set_rtf(value):
            fut = client.set_parameters([Parameter("simulation.real_time_factor", value=value)])
            assert spin_until(ex, fut.done, 10.0), "no set_parameters response"
            return fut.result().results[0]

        ok = set_rtf(0.5)
        assert ok.successful, ok.reason
        spin_until(ex, lambda: False, 0.2)               # the node re-anchors its schedule
        i0, w0 = len(body), time.monotonic()
        spin_until(ex, lambda: False, 0.8)
        i1, w1 = len(body), time.monotonic()
        sim = (stamp_ns(body.msgs[i1 - 1].header.stamp) - stamp_ns(body.msgs[i0 - 1].header.stamp)) * 1e-9
        assert sim / (w1 - w0) == pytest.approx(0.5, rel=0.15), (sim, w1 - w0)

        bad = set_rtf(-1.0)
        assert not bad.successful and "real_time_factor" in bad.reason, bad.reason
        ro = client.set_parameters([Parameter("vehicle.speed", value=10.0)])
        assert spin_until(ex, ro.done, 10.0)
        assert not ro.result().results[0].successful                       # read-only
        got = client.get_parameters(["simulation.real_time_factor"])
        assert spin_until(ex, got.done, 10.0)
        value = got.result().values[0]
        assert value.type == ParameterType.PARAMETER_DOUBLE and value.double_value == 0.5
        stop_process(proc)
    finally:
        node.destroy_subscription(body.sub)


@pytest.mark.parametrize("dt,rtf", [(0.001, 1.0), (0.001, 0.5), (0.001, 0.2), (0.001, 10.0), (1e-4, 1.0),
                                    (0.002, 1.0), (0.001, 1.7), (0.001, 0.0)])
def test_release_groups_bound_the_burst_and_the_delay(dt, rtf):
    """A paced group holds at most RELEASE_GROUP samples and its first sample waits at
    most RELEASE_WINDOW minus one period (3 ms at 1 kHz); no grouping unpaced."""
    from vbi_ros.nodes.bridge_sim import RELEASE_GROUP, RELEASE_WINDOW, release_group

    g = release_group(dt, rtf)
    assert 1 <= g <= RELEASE_GROUP
    if rtf == 0.0:
        assert g == 1
    else:
        period = dt / rtf
        assert (g - 1) * period <= RELEASE_WINDOW - period + 1e-12 or g == 1
        assert g == RELEASE_GROUP or (g + 1) * period > RELEASE_WINDOW    # as large as allowed


DAMAGE = {"bridge.damage.start": [13.5], "bridge.damage.end": [16.5], "bridge.damage.stiffness_loss": [0.3]}


def test_damage_changed_at_run_time_applies_at_the_next_pass(ros, start):
    """bridge.damage.* set during pass 1 of 2: a partial change (unequal lengths, or the three
    set one by one as rclpy's set_parameters does) and an invalid combined state are refused
    with the reason; the three in one set_parameters_atomically call are taken.  Pass 1
    stays the healthy bridge's to the end, pass 2 is the damaged one's (midspan deflection
    of every sample against the offline simulations of both), bridge/modal_frequencies is
    republished with the stepped-beam solution's damaged frequencies."""
    from references import stepped_beam_frequencies

    node, ex = ros
    body = Recorder(node, Imu, "vehicle/body/imu", 10)           # what the node waits for
    mid = Recorder(node, Vector3Stamped, "bridge/midspan", DEEP)
    freqs = Recorder(node, Float64MultiArray, "bridge/modal_frequencies", LATCHED)
    run = {"vehicle.start_position": 5.0, "simulation.duration": 1.5, "simulation.passes": 2,
           "simulation.real_time_factor": 1.0, "simulation.wait_for_subscribers": 1}
    proc = start(run)
    client = AsyncParameterClient(node, "bridge_sim")
    try:
        assert spin_until(ex, lambda: len(mid) >= 100 or not proc.alive(), START_TIMEOUT), proc.output()[1]
        assert client.services_are_ready(), "parameter services of /bridge_sim not available"

        def call(fut):
            assert spin_until(ex, fut.done, 10.0), "no parameter service response"
            return fut.result()

        def typed(values):
            return [Parameter(k, Parameter.Type.DOUBLE_ARRAY, v) for k, v in values.items()]

        one = call(client.set_parameters(typed({"bridge.damage.start": [13.5]}))).results[0]
        assert not one.successful and "equal lengths" in one.reason, one.reason
        each = call(client.set_parameters(typed(DAMAGE))).results          # validated one at a time
        assert not any(r.successful for r in each) and all("equal lengths" in r.reason for r in each)
        beyond = call(client.set_parameters_atomically(typed({**DAMAGE, "bridge.damage.end": [31.0]}))).result
        assert not beyond.successful and "bridge.damage.end" in beyond.reason and "beyond the span" in beyond.reason
        sent_at = max(stamp_ns(m.header.stamp) for m in mid.msgs)
        ok = call(client.set_parameters_atomically(typed(DAMAGE))).result
        assert ok.successful, ok.reason
        # with the zone there, one array of the same length may change on its own
        same = call(client.set_parameters(typed({"bridge.damage.stiffness_loss": [0.3]}))).results[0]
        assert same.successful, same.reason
        got = call(client.get_parameters(list(DAMAGE)))
        assert [list(v.double_array_value) for v in got.values] == list(DAMAGE.values())
        n = 1501                                                        # samples per pass
        assert sent_at < (n - 200) * DT_NS, "the change did not arrive early in pass 1"
        code = run_to_end(ex, proc, lambda: len(mid) >= 2 * n and len(freqs) >= 2)
    finally:
        for rec in (body, mid, freqs):
            node.destroy_subscription(rec.sub)
    out, err = proc.output()
    assert code == 0, err
    assert "pass 2: bridge rebuilt, EI -30 % on [13.5, 16.5] m" in out + err, err

    one_pass = {"vehicle.start_position": 5.0, "simulation.duration": 1.5}
    healthy, damaged = offline(**one_pass), offline(**one_pass, **DAMAGE)
    assert healthy["t"].size == n
    k = np.rint(np.array([stamp_ns(m.header.stamp) for m in mid.msgs]) / DT_NS).astype(int)
    w = np.array([m.vector.x for m in mid.msgs])
    first, second = k < n, k >= n
    assert first.sum() > 0.9 * n and second.sum() > 0.9 * n, (first.sum(), second.sum())
    np.testing.assert_allclose(w[first], healthy["bridge_mid_disp"][k[first]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(w[second], damaged["bridge_mid_disp"][k[second] - n], rtol=0, atol=1e-12)
    # the damage shows: the deck deflects more under the same vehicle (1e-5 m scale)
    assert np.max(np.abs(damaged["bridge_mid_disp"] - healthy["bridge_mid_disp"])) > 1e-5

    beam = {"length": 30.0, "elastic_modulus": 27.5e9, "second_moment_of_area": 0.175, "mass_per_length": 1000.0}
    np.testing.assert_allclose(freqs.msgs[0].data, stepped_beam_frequencies(beam, (), 5), rtol=1e-4)
    np.testing.assert_allclose(freqs.msgs[-1].data, stepped_beam_frequencies(beam, [(13.5, 16.5, 0.3)], 5),
                               rtol=1e-4)

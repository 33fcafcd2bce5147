"""The CDR fast paths (vbi_ros.nodes.wire) against rclpy's own (de)serialization.

* CdrTemplate: for arbitrary frames and field values, the patched template deserializes
  (``rclpy.serialization.deserialize_message``) to the message built field by field;
  bridge_sim's ``publish_sample`` sends what its earlier field-by-field code built.
* RawReader: on serialized messages it returns what deserialization gives; on arbitrary,
  truncated and bit-flipped bytes it returns None exactly when deserialization refuses
  them, else the deserialized values.  Never an exception.

Messages are compared field by field after deserialization, never as raw CDR bytes
(padding bytes are not defined).
"""
import math
import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

pytest.importorskip("rclpy")

from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402

from test_fuzz import damaged, scaled  # noqa: E402
from vbi_ros.nodes.wire import CdrTemplate, RawReader, take_in_order  # noqa: E402

int32 = st.integers(-2**31, 2**31 - 1)
uint32 = st.integers(0, 2**32 - 1)
nanosec = st.integers(0, 999_999_999)
finite = st.floats(allow_nan=False, allow_infinity=True)
any_float = st.floats(allow_nan=True, allow_infinity=True)
text = st.text(max_size=24)
WIRE = settings(max_examples=scaled(150), deadline=None, suppress_health_check=[HealthCheck.too_slow])


def same(a, b) -> bool:
    """Equal, with NaN equal to NaN (tuples of values)."""
    return len(a) == len(b) and all(
        (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y)) or x == y
        for x, y in zip(a, b))


# ------------------------------------------------------------------------ templates
def imu(frame: str, var: float) -> Imu:
    m = Imu()
    m.header.frame_id = frame
    m.orientation_covariance[0] = m.angular_velocity_covariance[0] = -1.0
    m.linear_acceleration_covariance[0] = m.linear_acceleration_covariance[4] = var
    m.linear_acceleration_covariance[8] = var
    return m


def odometry(frame: str, child: str) -> Odometry:
    m = Odometry()
    m.header.frame_id, m.child_frame_id = frame, child
    m.pose.pose.orientation.w = 1.0
    return m


def stamped(frame: str) -> Vector3Stamped:
    m = Vector3Stamped()
    m.header.frame_id = frame
    return m


TEMPLATES = {
    "imu": (lambda f1, f2, v: imu(f1, v), ("linear_acceleration.x", "linear_acceleration.y",
                                          "linear_acceleration.z"), "header.stamp"),
    "odometry": (lambda f1, f2, v: odometry(f1, f2), ("pose.pose.position.x", "pose.pose.position.z",
                                                      "twist.twist.linear.x"), "header.stamp"),
    "midspan": (lambda f1, f2, v: stamped(f1), ("vector.x", "vector.y", "vector.z"), "header.stamp"),
    "clock": (lambda f1, f2, v: Clock(), (), "clock"),
}


@pytest.mark.parametrize("kind", sorted(TEMPLATES))
@WIRE
@given(frame=text, child=text, var=finite, sec=int32, nsec=uint32,
       values=st.lists(finite, min_size=3, max_size=3))
def test_patched_template_deserializes_to_the_message_built_field_by_field(kind, frame, child, var, sec,
                                                                          nsec, values):
    make, fields, stamp = TEMPLATES[kind]
    template = CdrTemplate(make(frame, child, var), fields, stamp=stamp)
    values = values[:len(fields)]
    got = deserialize_message(template.pack(sec, nsec, *values), type(template.msg))
    assert got == template.message(sec, nsec, *values)
    # the message built without the template's help, as bridge_sim built it before
    ref = make(frame, child, var)
    t = ref.clock if stamp == "clock" else ref.header.stamp
    t.sec, t.nanosec = sec, nsec
    for name, v in zip(fields, values):
        obj = ref
        *parents, last = name.split(".")
        for part in parents:
            obj = getattr(obj, part)
        setattr(obj, last, v)
    # what the slow path put on the wire (rclpy's own round trip: a frame_id with a NUL
    # is cut there by rclpy either way)
    assert got == deserialize_message(serialize_message(ref), type(ref))


def test_template_keeps_nan_and_signed_zero():
    template = CdrTemplate(imu("body", 0.0), ("linear_acceleration.x", "linear_acceleration.y",
                                              "linear_acceleration.z"))
    got = deserialize_message(template.pack(0, 0, math.nan, -0.0, math.inf), Imu).linear_acceleration
    assert math.isnan(got.x) and math.copysign(1.0, got.y) == -1.0 and got.z == math.inf


def test_template_refuses_a_field_it_cannot_find():
    with pytest.raises(RuntimeError, match="CDR layout"):
        CdrTemplate(imu("body", 0.0), ("linear_acceleration.z", "linear_acceleration.z"))


# ------------------------------------------------------------------- bridge_sim output
@pytest.fixture(scope="module")
def bridge_sim():
    import rclpy
    from rclpy.parameter import Parameter

    from ros_helpers import ros_env
    from vbi_ros.nodes.bridge_sim import BridgeSim

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(ros_env()["ROS_DOMAIN_ID"]))
    node = BridgeSim(context=ctx, parameter_overrides=[
        Parameter("road.profile", value="smooth"), Parameter("simulation.duration", value=0.05),
        Parameter("imu.noise_density", value=0.01), Parameter("imu.seed", value=7),
        Parameter("imu.body_frame_id", value="körper"), Parameter("odom.rate", value=500.0)])
    yield node
    node.destroy_node()
    ctx.try_shutdown()


class Capture:
    """Stands in for a publisher: what bridge_sim sends through its handle's ``publish_raw``."""

    def __init__(self):
        self.sent = []

    @property
    def handle(self):
        return self

    def publish_raw(self, data):
        assert isinstance(data, bytes)
        self.sent.append(data)


def test_bridge_sim_publishes_what_field_by_field_messages_held(bridge_sim):
    """publish_sample's bytes deserialize to the messages the node's earlier code built
    field by field (noise drawn from the same generator, stamps by ros_glue.time_msg)."""
    from vbi_ros.ros_glue import time_msg

    node = bridge_sim
    pubs = {name: Capture() for name in ("clock_pub", "body_pub", "axle_pub", "mid_pub", "odom_pub")}
    for name, cap in pubs.items():
        setattr(node, name, cap)
    node.axle_pubs = [pubs["axle_pub"]]      # the only axle's (two_axle: front and rear)
    node.bind_publishers()
    node.rng = np.random.default_rng(11)
    ref_rng = np.random.default_rng(11)
    node.stepper.reset()
    samples = []
    index = 0
    while (s := node.stepper.advance()) is not None:
        t = 1234.0 + s.t          # a later pass: sim_offset + s.t
        node.publish_sample(s, t, index)
        samples.append((s, t, index))
        index += 1
    assert len(samples) == 51 and len(pubs["odom_pub"].sent) == 26
    g, odom_k = node.gravity, 0
    for k, (s, t, i) in enumerate(samples):
        st_ = time_msg(t)
        n = ref_rng.normal(0.0, node.noise_sigma, 6)
        for cap, frame, acc, nk in ((pubs["body_pub"], "körper", s.body_acc, n[:3]),
                                    (pubs["axle_pub"], "vehicle_axle", s.axle_acc, n[3:])):
            ref = imu(frame, node.noise_sigma ** 2)
            ref.header.stamp = st_
            la = ref.linear_acceleration
            la.x, la.y, la.z = nk[0], nk[1], acc + g + nk[2]
            assert deserialize_message(cap.sent[k], Imu) == ref
        clock = Clock()
        clock.clock = st_
        assert deserialize_message(pubs["clock_pub"].sent[k], Clock) == clock
        mid = stamped("bridge")
        mid.header.stamp = st_
        mid.vector.x, mid.vector.y, mid.vector.z = s.bridge_mid_disp, s.bridge_mid_vel, s.bridge_mid_acc
        assert deserialize_message(pubs["mid_pub"].sent[k], Vector3Stamped) == mid
        if i % node.odom_every == 0:
            od = odometry("bridge", "base_link")
            od.header.stamp = st_
            od.pose.pose.position.x, od.pose.pose.position.z = s.x_center, s.body_disp
            od.twist.twist.linear.x = s.speed
            assert deserialize_message(pubs["odom_pub"].sent[odom_k], Odometry) == od
            odom_k += 1
    assert np.ptp([deserialize_message(b, Imu).linear_acceleration.z for b in pubs["body_pub"].sent]) > 0


# --------------------------------------------------------------------------- readers
IMU_READER = RawReader(Imu, ("header.frame_id",), ("linear_acceleration.z",))
ODOM_READER = RawReader(Odometry, ("header.frame_id", "child_frame_id"),
                        ("pose.pose.position.x", "twist.twist.linear.x"))


def deserialized(reader, data):
    """What the reader must return: deserialization's values, or None if it refuses."""
    try:
        msg = deserialize_message(data, reader.msg_type)
    except Exception:  # noqa: BLE001
        return None
    return reader.fields_of(msg)


@WIRE
@given(frame=text, sec=int32, nsec=uint32, z=any_float, others=st.lists(any_float, min_size=3, max_size=3))
def test_imu_reader_returns_the_deserialized_values(frame, sec, nsec, z, others):
    m = imu(frame, others[0])
    m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
    m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = others[1], others[2], z
    data = serialize_message(m)
    got = IMU_READER.read(data)
    assert got is not None and same(got, deserialized(IMU_READER, data))
    assert same(got, (sec, nsec, frame.split("\0")[0], z))


@WIRE
@given(frame=text, child=text, sec=int32, nsec=uint32, x=any_float, vx=any_float)
def test_odometry_reader_returns_the_deserialized_values(frame, child, sec, nsec, x, vx):
    m = odometry(frame, child)
    m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
    m.pose.pose.position.x, m.twist.twist.linear.x = x, vx
    m.pose.pose.position.y = m.twist.twist.linear.y = 3.5
    data = serialize_message(m)
    got = ODOM_READER.read(data)
    assert got is not None and same(got, deserialized(ODOM_READER, data))
    assert same(got, (sec, nsec, frame.split("\0")[0], child.split("\0")[0], x, vx))


damage = st.one_of(st.tuples(st.just("cut"), st.integers(0, 800)),
                   st.tuples(st.just("flip"), st.integers(0, 8 * 800)))


@pytest.mark.parametrize("reader", [IMU_READER, ODOM_READER], ids=["imu", "odometry"])
@WIRE
@given(frame=text, data=st.data())
def test_reader_refuses_exactly_what_deserialization_refuses(reader, frame, data):
    m = reader.msg_type()
    m.header.frame_id = frame
    m.header.stamp.sec = data.draw(int32)
    for name in reader.fields:
        obj = m
        *parents, last = name.split(".")
        for part in parents:
            obj = getattr(obj, part)
        setattr(obj, last, data.draw(any_float))
    raw = damaged(serialize_message(m), data.draw(damage))
    want = deserialized(reader, raw)
    got = reader.read(raw)
    assert (got is None) == (want is None), (raw.hex(), got, want)
    assert got is None or same(got, want)


@pytest.mark.parametrize("reader", [IMU_READER, ODOM_READER], ids=["imu", "odometry"])
@WIRE
@given(prefix=st.sampled_from([b"", b"\x00\x01\x00\x00", b"\x00\x00\x00\x00", b"\x00\x01"]),
       junk=st.binary(max_size=800))
def test_reader_on_arbitrary_bytes(reader, prefix, junk):
    raw = prefix + junk
    got, want = reader.read(raw), deserialized(reader, raw)
    assert (got is None) == (want is None) and (got is None or same(got, want))


@pytest.mark.parametrize("cut", [0, 1, 3, 4, 11, 12, 15, 16, 29, 40, -1])
def test_short_and_truncated_imu_refused(cut):
    data = serialize_message(imu("vehicle_body", 0.0))
    assert IMU_READER.read(data) is not None
    assert IMU_READER.read(data[:cut]) is None
    assert IMU_READER.read(data + b"\x00" * 3) is not None        # trailing bytes: as rclpy


def test_big_endian_goes_to_rclpy():
    """Another encapsulation is rclpy's to decode; a little-endian body marked big
    endian does not deserialize, so it is refused."""
    data = bytearray(serialize_message(imu("b", 0.0)))
    data[1] = 0
    assert IMU_READER.read(bytes(data)) is None
    # a real big-endian Imu: every field swapped (built here by hand: rclpy writes LE only)
    frame = b"ab\x00"
    be = bytearray(b"\x00\x00\x00\x00" + struct.pack(">iII", 5, 6, len(frame)) + frame)
    be += b"\x00" * (-(len(be) - 4) % 8)
    be += struct.pack(">37d", *([0.0] * 25 + [1.0, 2.0, 9.81] + [0.0] * 9))
    want = deserialized(IMU_READER, bytes(be))
    assert want == (5, 6, "ab", 9.81)
    assert IMU_READER.read(bytes(be)) == want


class _Queue:
    """A raw subscription's queue as :func:`wire.take_all` uses it: ``handle`` (a context
    manager) with ``take_message(type, raw)`` giving ``(bytes, info)`` or None."""

    msg_type = Imu

    def __init__(self, received):
        self.handle = self
        self._items = [(f"m{t}".encode(), {"received_timestamp": t}) for t in received]

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def take_message(self, msg_type, raw):
        assert raw
        return self._items.pop(0) if self._items else None


def test_take_in_order_merges_streams_by_receive_time():
    """Every message once, in receive order; at equal times the earlier stream first; the
    message the executor took comes before its stream's queue; ``limit`` per stream."""
    odom, imu = _Queue([5, 20, 40]), _Queue([1, 5, 6, 30, 41, 50])
    first = ("imu", (b"m0", {"received_timestamp": 0}))
    batch = take_in_order([("odom", odom), ("imu", imu)], 5, first)
    assert [(k, info["received_timestamp"]) for k, (_d, info) in batch] == [
        ("imu", 0), ("imu", 1), ("odom", 5), ("imu", 5), ("imu", 6), ("odom", 20), ("imu", 30), ("odom", 40),
        ("imu", 41)]
    assert [d for _k, (d, _i) in take_in_order([("odom", odom), ("imu", imu)], 5)] == [b"m50"]

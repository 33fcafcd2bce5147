"""Property-based fuzzing (hypothesis), bounded so CI stays fast.

* The configuration loader, fed arbitrary YAML documents built from the schema's own
  names and from junk, either returns a fully validated parameter set or raises
  ParameterError (whose message names a parameter); nothing else escapes.
* The identifier's input handling, fed arbitrary sample streams (NaN/Inf, duplicated,
  reordered, jumping stamps), never raises and accounts for every sample: in the
  library (SlidingIdentifier) and in the node's own handlers of serialized Imu/Odometry
  messages (arbitrary stamps, frames, values; truncated, bit-flipped and arbitrary
  bytes; timeouts and diagnostics interleaved).

VBI_FUZZ_SCALE=100 multiplies every example budget (the long run quoted in the README).
"""
import math
import os

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vbi_ros.identification import IdentifierConfig, SlidingIdentifier
from vbi_ros.params import ParameterError, load_parameter_file
from vbi_ros.scenario import BRIDGE_SIM_SCHEMA

NAMES = [p.name for p in BRIDGE_SIM_SCHEMA]
scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**12, 10**12),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
                    st.lists(st.integers(-5, 5), max_size=3))
keys = st.one_of(st.sampled_from(NAMES), st.text(min_size=1, max_size=10))


def nest(flat):
    tree = {}
    for name, value in flat.items():
        node = tree
        parts = name.split(".")
        for part in parts[:-1]:
            nxt = node.setdefault(part, {})
            if not isinstance(nxt, dict):
                break
            node = nxt
        else:
            node[parts[-1]] = value
    return tree


def scaled(examples: int) -> int:
    """``examples`` × VBI_FUZZ_SCALE (default 1: the CI budget; the long run in the README
    used 100)."""
    return max(1, round(examples * float(os.environ.get("VBI_FUZZ_SCALE", "1"))))


FUZZ = settings(max_examples=scaled(150), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.mark.filterwarnings("error::RuntimeWarning")    # no overflow or 0-division either
@FUZZ
@given(st.dictionaries(keys, scalars, max_size=6))
def test_config_loader_accepts_or_refuses_clearly(tmp_path, flat):
    path = tmp_path / "fuzz.yaml"
    path.write_text(yaml.safe_dump({"bridge_sim": {"ros__parameters": nest(flat)}}))
    try:
        values = load_parameter_file(path, BRIDGE_SIM_SCHEMA)
    except ParameterError as exc:
        assert exc.name and exc.name in str(exc)
        return
    assert set(values) == set(NAMES)
    for p in BRIDGE_SIM_SCHEMA:
        assert p.check(values[p.name]) == values[p.name]


@pytest.mark.filterwarnings("error::RuntimeWarning")
@FUZZ
@given(st.text(max_size=200))
def test_config_loader_survives_arbitrary_text(tmp_path, text):
    path = tmp_path / "fuzz.yaml"
    path.write_text(text)
    try:
        load_parameter_file(path, BRIDGE_SIM_SCHEMA)
    except ParameterError:
        pass


samples = st.lists(st.tuples(st.sampled_from(["next", "dup", "back", "jump_back", "gap", "nan_t"]),
                             st.one_of(st.floats(-50, 50), st.sampled_from([math.nan, math.inf, -math.inf]))),
                   min_size=1, max_size=400)


@settings(max_examples=scaled(60), deadline=None)
@given(samples)
def test_identifier_input_never_raises_and_counts_everything(stream):
    cfg = IdentifierConfig(window_length=0.2, hop=0.05, max_record_length=1.0)
    ident = SlidingIdentifier(cfg, 1000.0)
    t = 0.0
    for kind, value in stream:
        if kind == "next":
            t += 1e-3
        elif kind == "back":
            t -= 2e-3
        elif kind == "jump_back":
            t -= 5.0
        elif kind == "gap":
            t += 0.3
        stamp = math.nan if kind == "nan_t" else t
        ident.push(stamp, value)
    s = ident.stats
    assert s.received == len(stream)
    assert s.accepted + s.non_finite + s.out_of_order + s.duplicates == s.received
    assert ident.record_length <= int(1.0 * 1000) + 1
    est = ident.end_crossing()
    assert est is None or all(np.isfinite(est.frequencies))


# ---------------------------------------------------------------- the identifier node
# Serialized Imu and Odometry messages with arbitrary stamps, frames and values, some
# truncated or bit-flipped, and arbitrary bytes, handed to the node's own handlers of raw
# messages (what its subscriptions' takes feed), with its timers' work (input timeout,
# /diagnostics) interleaved.  The node is built in this process on a private context; it
# is never spun, so nothing depends on DDS timing.
FRAME = "vehicle_body"
int32 = st.integers(-2**31, 2**31 - 1)
uint32 = st.integers(0, 2**32 - 1)
any_float = st.floats(allow_nan=True, allow_infinity=True)
frames = st.one_of(st.sampled_from([FRAME, FRAME, FRAME, "", "vehicle_axle", "Vehicle_Body "]), st.text(max_size=20))
#: what happens to the serialized bytes: kept, cut at a position, one bit flipped
damage = st.one_of(st.just(None), st.tuples(st.just("cut"), st.integers(0, 800)),
                   st.tuples(st.just("flip"), st.integers(0, 8 * 800)))
events = st.lists(st.one_of(
    st.tuples(st.just("imu"), frames, st.one_of(st.integers(0, 40), int32), uint32,
              st.one_of(st.floats(-30, 30), any_float), damage),
    st.tuples(st.just("odom"), st.one_of(st.integers(0, 40), int32), uint32,
              st.one_of(st.floats(-5, 40), any_float), st.one_of(st.floats(-10, 10), any_float), damage),
    st.tuples(st.just("imu_bytes"), st.binary(max_size=400)),
    st.tuples(st.just("odom_bytes"), st.binary(max_size=800)),
    st.tuples(st.just("tick"))), max_size=300)


def damaged(data: bytes, how) -> bytes:
    if how is None:
        return data
    kind, at = how
    if kind == "cut":
        return data[:at]
    buf = bytearray(data)
    buf[(at // 8) % len(buf)] ^= 1 << (at % 8)
    return bytes(buf)


@pytest.fixture(scope="module", params=[True, False], ids=["odometry", "timeout"])
def identifier_node(request):
    rclpy = pytest.importorskip("rclpy")
    from rclpy.parameter import Parameter

    from ros_helpers import ros_env
    from vbi_ros.nodes.identifier import Identifier

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(ros_env()["ROS_DOMAIN_ID"]))
    node = Identifier(context=ctx, parameter_overrides=[
        Parameter("use_odometry", value=request.param), Parameter("expected_frame_id", value=FRAME),
        Parameter("window_length", value=0.2), Parameter("hop", value=0.05),
        Parameter("input_timeout", value=0.01)])
    yield node
    node.destroy_node()
    ctx.try_shutdown()


@settings(max_examples=scaled(40), deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(events)
def test_identifier_node_handles_any_message_stream(identifier_node, stream):
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu

    node = identifier_node

    def counted():
        return (node._ident.stats.received + node._off_bridge + node._wrong_frame + node._malformed
                + node._gate.held)

    before, imus = counted(), 0
    for event in stream:
        if event[0] == "imu":
            _, frame, sec, nanosec, z, how = event
            msg = Imu()
            msg.header.frame_id, msg.header.stamp.sec, msg.header.stamp.nanosec = frame, sec, nanosec
            msg.linear_acceleration.z = z
            node._handle_imu(damaged(serialize_message(msg), how))
            imus += 1
        elif event[0] == "odom":
            _, sec, nanosec, x, vx, how = event
            msg = Odometry()
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
            msg.pose.pose.position.x, msg.twist.twist.linear.x = x, vx
            node._handle_odom(damaged(serialize_message(msg), how))
        elif event[0] == "imu_bytes":
            node._handle_imu(event[1])
            imus += 1
        elif event[0] == "odom_bytes":
            node._handle_odom(event[1])
        else:
            node._check_timeout()
            node._publish_diagnostics()
    assert counted() - before == imus
    node._publish_diagnostics()
    assert all(math.isfinite(f) for f in node._last_estimate)

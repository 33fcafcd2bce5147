"""The ``monitor`` node across processes: two vehicle namespaces, a SIGKILL in the middle
of the campaign (no committed crossing lost), a restart that continues the database, a
malformed message counted, a foreign database refused."""
from __future__ import annotations

import signal
import sqlite3

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from std_msgs.msg import Float64MultiArray, MultiArrayDimension  # noqa: E402

from ros_helpers import (  # noqa: E402
    UDP_ONLY,
    fast_executor,
    kill,
    ros_test_node,
    spin_until,
    start_node_module,
    stop_process,
    wait_exit,
)
from vbi_ros.ros_glue import latched_qos  # noqa: E402

pytestmark = pytest.mark.ros

LATCHED = latched_qos()      # as the identifier publishes its crossings
MODES = np.array([3.84, 15.27, 34.35, 61.03])
SOURCES = ["/truck1", "/truck2"]
START_TIMEOUT = 60.0


@pytest.fixture
def ros(env):
    with ros_test_node("monitor_test", env, fast_executor) as pair:
        yield pair


def crossing_msg(freqs, confidences=None) -> Float64MultiArray:
    msg = Float64MultiArray()
    if confidences is None:
        msg.layout.dim = [MultiArrayDimension(label="frequency_hz", size=len(freqs), stride=len(freqs))]
        msg.data = [float(f) for f in freqs]
    else:
        n = len(freqs)
        msg.layout.dim = [MultiArrayDimension(label="row", size=2, stride=2 * n),
                          MultiArrayDimension(label="peak", size=n, stride=n)]
        msg.data = [float(f) for f in freqs] + [float(c) for c in confidences]
    return msg


def stored(path) -> list[tuple]:
    if not path.exists():
        return []
    db = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=5)
    try:
        return db.execute("SELECT id, source, speed, accepted FROM crossings ORDER BY id").fetchall()
    except sqlite3.OperationalError:
        return []
    finally:
        db.close()


def test_monitor_node_sigkill_mid_campaign(ros, env, tmp_path):
    node, ex = ros
    env = dict(env, **UDP_ONLY)          # its processes are SIGKILLed
    path = tmp_path / "monitoring.db"
    params = {"database": str(path), "sources": SOURCES, "baseline_crossings": 10, "false_alarm_rate": 1e-3,
              "status_period": 0.5}
    pubs = {s: node.create_publisher(Float64MultiArray, f"{s}/identification/crossing_frequencies", LATCHED)
            for s in SOURCES}
    odom = node.create_publisher(Odometry, "/truck1/vehicle/odom", 10)
    statuses: list = []
    node.create_subscription(DiagnosticArray, "/monitoring/status", statuses.append, LATCHED)
    rng = np.random.default_rng(3)

    def start():
        proc = start_node_module("vbi_ros.nodes.monitor", params, env, tmp_path)
        ok = spin_until(ex, lambda: all(p.get_subscription_count() >= 1 for p in [*pubs.values(), odom]),
                        START_TIMEOUT)
        assert ok, proc.output()[1]
        spin_until(ex, lambda: False, 0.5)       # let the node's side of the matching finish too
        return proc

    def send(k, drop=0.0):
        src = SOURCES[k % 2]
        f = MODES * (1.0 + 0.002 * rng.standard_normal(4))
        f[0] *= 1.0 - drop
        if src == "/truck1":
            m = Odometry()
            m.twist.twist.linear.x = 5.0
            for _ in range(3):
                odom.publish(m)
        spin_until(ex, lambda: False, 0.05)
        pubs[src].publish(crossing_msg(f, [0.9] * 4 if k % 3 == 0 else None))

    proc = start()
    try:
        for k in range(30):
            send(k)
            assert spin_until(ex, lambda: len(stored(path)) == k + 1, 20.0), (k, proc.output()[1][-2000:])
        pubs["/truck2"].publish(crossing_msg([3.8, float("nan")]))          # malformed
        assert spin_until(ex, lambda: len(stored(path)) == 31, 20.0)
        before = stored(path)
        proc.popen.send_signal(signal.SIGKILL)
        wait_exit(proc, 10)
        after = stored(path)
        assert after == before                       # every committed crossing survived
        assert sum(1 for r in after if r[3] == 0) == 1
        speeds = {r[2] for r in after if r[1] == "/truck1" and r[3]}
        assert speeds == {5.0}, [r for r in after if r[1] == "/truck1"][:6]
        assert all(r[2] is None for r in after if r[1] == "/truck2")
        # restart: the latched last estimates are not stored again; the campaign goes on
        proc = start()
        spin_until(ex, lambda: False, 1.0)
        assert stored(path) == before
        for k in range(31, 51):
            send(k, drop=0.03)
            assert spin_until(ex, lambda: len(stored(path)) == k + 1, 20.0), (k, proc.output()[1][-2000:])
        def alarmed():
            return statuses and any(s.name == "monitor: mode 1" and s.level == b"\x02" for s in statuses[-1].status)
        assert spin_until(ex, alarmed, 10.0), [s.message for s in statuses[-1].status] if statuses else "none"
        last = {s.name: s for s in statuses[-1].status}
        assert "drop detected" in last["monitor: mode 1"].message
        kv = {x.key: x.value for x in last["monitor: mode 1"].values}
        assert float(kv["shift_percent"]) == pytest.approx(-3.0, abs=0.5)
        assert int(kv["crossings_since_change"]) >= 1
        assert {x.key: x.value for x in last["monitor: crossings"].values}["malformed"] == "1"
        stop_process(proc)
    finally:
        kill(proc)
    db = sqlite3.connect(path)
    assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    assert db.execute("SELECT COUNT(*) FROM crossings").fetchone()[0] == 51


def test_monitor_node_refuses_a_foreign_database(env, tmp_path):
    path = tmp_path / "notes.db"
    db = sqlite3.connect(path)
    db.execute("CREATE TABLE notes (text TEXT)")
    db.commit()
    db.close()
    before = path.read_bytes()
    proc = start_node_module("vbi_ros.nodes.monitor", {"database": str(path)}, env, tmp_path)
    code = wait_exit(proc, 60)
    out, err = proc.output()
    assert code == 2, err
    assert str(path) in err and "Traceback" not in err
    assert path.read_bytes() == before


def test_parse_crossing_layouts():
    """The identifier's crossing message today (one dimension, ``float_array(freqs,
    "frequency_hz")`` as identifier.py builds it) and the 2 × N layout with a confidence
    row; anything else is a malformed layout, with the reason."""
    from vbi_ros.nodes.monitor import parse_crossing
    from vbi_ros.ros_glue import float_array

    freqs, conf = [3.84, 15.27, 34.35], [0.9, 0.5, 0.7]
    assert parse_crossing(float_array(freqs, "frequency_hz")) == (freqs, None, None)
    assert parse_crossing(float_array([], "frequency_hz")) == ([], None, None)          # nothing found
    assert parse_crossing(Float64MultiArray(data=freqs)) == (freqs, None, None)         # no layout
    assert parse_crossing(float_array([freqs, conf], "row", "peak", shape=(2, 3))) == (freqs, conf, None)
    assert parse_crossing(float_array([[], []], "row", "peak", shape=(2, 0))) == ([], [], None)
    for bad in (float_array(list(zip(freqs, conf)), "peak", "field", shape=(3, 2)),      # peaks x 2
                float_array([freqs, conf, conf], "row", "peak", shape=(3, 3))):
        _, _, reason = parse_crossing(bad)
        assert reason is not None and reason.startswith("unknown layout"), reason
    wrong = float_array(freqs, "frequency_hz")
    wrong.layout.dim[0].size = 5                                                        # says 5, holds 3
    assert parse_crossing(wrong)[2] is not None

"""ROS 2 node ``monitor``: bridge health over many crossings, from the identifiers' estimates.

A thin adapter over :class:`vbi_ros.monitoring.Monitor` (association, baselines, change
detection, the SQLite database: all in the library, which ``vbi-campaign`` runs too).
Parameters: :data:`vbi_ros.monitoring.MONITOR_SCHEMA`.

Subscribes, for every namespace ``ns`` in ``sources`` (default ``['/']``)
    ``<ns>/identification/crossing_frequencies`` (std_msgs/Float64MultiArray, reliable,
        transient local): one crossing's estimate, Hz ascending.  Layouts read
        (:func:`parse_crossing`): one dimension of frequencies (``"frequency_hz"``, the
        identifier's today); or two, ``dim[0]`` of size 2 (row 0 frequencies in Hz, row 1
        a confidence per peak) by ``dim[1]`` peaks.  Anything
        else, a NaN or an absurd frequency: the crossing is stored as malformed, counted,
        and ignored.  The latched last estimate a restarted monitor receives again is
        recognised (equal to the last one stored from that source) and not stored twice.
    ``<ns>/vehicle/odom`` (nav_msgs/Odometry) if ``use_odometry_speed``: the crossing's
        speed is the mean ``twist.twist.linear.x`` received since the previous crossing
        (taken raw, only that field read: :class:`~vbi_ros.nodes.wire.RawReader`; bytes
        that do not deserialize are skipped).

Process start and stop: :mod:`vbi_ros.nodes.launcher` (``run_node``).

Publishes
    ``/diagnostics`` and ``monitoring/status`` (diagnostic_msgs/DiagnosticArray; the
        second reliable and transient local, so a late subscriber gets the current state)
        after every crossing and every ``status_period``: one status ``monitor: mode <n>``
        per mode (level OK / WARN / ERROR, the message with the shift in % and the
        crossings since the change was first seen, key-values ``estimate_hz``,
        ``estimate_sigma_hz``, ``baseline_hz``, ``shift_percent``, ``shift_sigma_percent``,
        ``cusum``, ``threshold``, ``change_crossing``, ``crossings_since_change``,
        ``alarm_crossing``, ``observations``, ``last_seen_crossing``) and one
        ``monitor: crossings`` (stored, malformed, sources, database).
    ``monitoring/estimates`` (std_msgs/Float64MultiArray, reliable, transient local): the
        per-mode estimates, a modes × 7 row-major array, ``dim[0]`` label ``"mode"``,
        ``dim[1]`` label ``"mode_id,estimate_hz,estimate_sigma_hz,baseline_hz,shift,
        shift_sigma,level"`` (shift as a fraction; NaN where not yet known).

The database is opened in ``__init__``: one that is not a vbi_ros monitoring database, is
corrupt or of a newer schema is refused (exit status 2, its path in the message) and left
untouched.  Every crossing is one committed transaction: a SIGKILL loses at most the
crossing being written.
"""
from __future__ import annotations

if __name__ == "__main__":  # a node process: catch SIGINT/SIGTERM before the heavy imports
    from vbi_ros.nodes import launcher
    launcher.install()

import json
import math
import sys

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from vbi_ros.monitoring import MONITOR_SCHEMA, OK, WARN, Monitor, MonitoringStore, StoreError
from vbi_ros.nodes.launcher import run_node, spin_until_stopped
from vbi_ros.nodes.ros_parameters import declare_schema
from vbi_ros.nodes.wire import RawReader
from vbi_ros.params import ParameterError
from vbi_ros.ros_glue import CROSSING_DEPTH, float_array, latched_qos

ESTIMATE_FIELDS = "mode_id,estimate_hz,estimate_sigma_hz,baseline_hz,shift,shift_sigma,level"


def parse_crossing(msg: Float64MultiArray) -> tuple[list[float], list[float] | None, str | None]:
    """``(frequencies, confidences or None, reason)`` of a crossing message; ``reason``
    is not None for a layout this node cannot read.

    Layouts (labels are not interpreted): no ``dim`` or one ``dim`` of size len(data)
    (the identifier's today: ``"frequency_hz"``); or two, ``dim[0]`` of size 2 and
    ``dim[1]`` of size N with 2N values, row-major: N frequencies (Hz), then N
    confidences.  A peaks × 2 (N × 2) array is not read (with N = 2 it would be read
    as 2 × N)."""
    data = list(msg.data)
    dims = list(msg.layout.dim)
    if not dims or (len(dims) == 1 and dims[0].size == len(data)):
        return data, None, None
    if len(dims) == 2 and dims[0].size == 2 and 2 * dims[1].size == len(data):
        n = dims[1].size
        return data[:n], data[n:], None
    return data, None, (f"unknown layout: {len(dims)} dimensions "
                        f"({', '.join(f'{d.label}[{d.size}]' for d in dims)}) for {len(data)} values")


def _topic(namespace: str, name: str) -> str:
    return namespace.rstrip("/") + "/" + name


def _pct(x):
    return None if x is None else 100.0 * x


def _fmt(x, spec: str = ".6g") -> str:
    return "nan" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


class MonitorNode(Node):
    """Bridge health monitor (see the module docstring)."""

    NAME = "monitor"

    def __init__(self, **kwargs):
        """``kwargs`` go to :class:`rclpy.node.Node` (``context``, ``parameter_overrides`` ...)."""
        super().__init__(self.NAME, **kwargs)
        self._values = v = declare_schema(self, MONITOR_SCHEMA)
        try:
            self._store = MonitoringStore(v["database"])
            self._monitor = Monitor(self._store, v)
        except StoreError as exc:
            raise ParameterError("database", v["database"], "a vbi_ros monitoring database, or a new file",
                                 exc.reason) from None
        self._pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._pub_status = self.create_publisher(DiagnosticArray, "monitoring/status", latched_qos())
        self._pub_estimates = self.create_publisher(Float64MultiArray, "monitoring/estimates", latched_qos())
        self._speeds: dict[str, list[float]] = {}
        # (sec, nanosec, frame_id, child_frame_id, twist.twist.linear.x) of the odometry
        self._odom_fields = RawReader(Odometry, ("header.frame_id", "child_frame_id"), ("twist.twist.linear.x",))
        self._last_stored = {src: self._last_frequencies(src) for src in v["sources"]}
        for src in v["sources"]:
            self.create_subscription(Float64MultiArray, _topic(src, "identification/crossing_frequencies"),
                                     lambda msg, s=src: self._on_crossing(s, msg), latched_qos(CROSSING_DEPTH))
            if v["use_odometry_speed"]:
                self._speeds[src] = [0.0, 0]
                self.create_subscription(Odometry, _topic(src, "vehicle/odom"),
                                         lambda data, s=src: self._on_odom(s, data), 50, raw=True)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(v["status_period"], self._publish, clock=steady)
        counts = self._store.counts()
        self.get_logger().info(
            f"monitoring {', '.join(v['sources'])} into {v['database']} ({counts['accepted']} crossings, "
            f"{counts['modes']} modes so far); baseline {v['baseline_crossings']} crossings, false-alarm rate "
            f"{v['false_alarm_rate']:g} per crossing and mode")
        self._publish()

    def run(self, executor) -> None:
        """Service the callbacks until stopped (everything happens in them)."""
        spin_until_stopped(executor)

    def close(self) -> None:
        """Close the database (every crossing is committed already)."""
        self._store.close()

    def _last_frequencies(self, source: str) -> list[float] | None:
        """The frequencies of the last crossing stored from ``source`` (as received, also
        when it was malformed), or None."""
        rows = self._store.query("SELECT id, accepted, raw FROM crossings WHERE source = ? ORDER BY id DESC "
                                 "LIMIT 1", (source,))
        if not rows:
            return None
        crossing, accepted, raw = rows[0]
        if not accepted:
            return json.loads(raw)["frequencies"] if raw else None
        return [r[0] for r in self._store.query("SELECT frequency FROM peaks WHERE crossing = ? ORDER BY rank",
                                                (crossing,))]

    @staticmethod
    def _same(a, b) -> bool:
        a, b = np.sort(np.asarray(a, dtype=float)), np.sort(np.asarray(b, dtype=float))
        return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=True))

    # ------------------------------------------------------------------ input
    def _on_odom(self, source: str, data: bytes) -> None:
        fields = self._odom_fields.read(data)
        vx = fields[-1] if fields is not None else math.nan
        if math.isfinite(vx):
            acc = self._speeds[source]
            acc[0] += vx
            acc[1] += 1

    def _on_crossing(self, source: str, msg: Float64MultiArray) -> None:
        freqs, conf, reason = parse_crossing(msg)
        last = self._last_stored.pop(source, None)
        if last is not None and self._same(freqs, last):
            self.get_logger().info(f"{source}: the latched last crossing, already stored; skipped")
            return
        speed = None
        if source in self._speeds:
            total, n = self._speeds[source]
            speed = total / n if n else None
            self._speeds[source] = [0.0, 0]
        now = self.get_clock().now().nanoseconds * 1e-9
        result = self._monitor.add_crossing(freqs, conf, source=source, time_s=now, speed=speed, malformed=reason)
        if not result.accepted:
            self.get_logger().warning(f"{source}: malformed crossing estimate ignored ({reason or result.reason}); "
                                      f"{self._monitor.rejected} so far")
        else:
            worst = max((s.level for s in result.statuses), default=0)
            new = f", new modes {result.new_modes}" if result.new_modes else ""
            alarm = f", ALARM on modes {result.alarms}" if result.alarms else ""
            self.get_logger().info(f"{source}: crossing {result.crossing} stored ({len(freqs)} peaks, "
                                   f"{len(result.assignments)} modes seen{new}{alarm}); level {worst}")
            for st in result.statuses:
                if st.mode in result.alarms:
                    self.get_logger().error(f"mode {st.mode}: {st.message}")
        self._publish()

    # ------------------------------------------------------------------ output
    def _publish(self) -> None:
        statuses = self._monitor.statuses()
        v = self._values
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        for st in statuses:
            d = DiagnosticStatus(name=f"monitor: mode {st.mode}", hardware_id=v["database"], level=bytes([st.level]),
                                 message=st.message)
            values = {
                "estimate_hz": _fmt(st.estimate), "estimate_sigma_hz": _fmt(st.estimate_sigma),
                "baseline_hz": _fmt(st.baseline), "shift_percent": _fmt(_pct(st.shift), ".4f"),
                "shift_sigma_percent": _fmt(_pct(st.shift_sigma), ".4f"), "cusum": _fmt(st.statistic, ".3f"),
                "threshold": _fmt(st.threshold, ".3f"),
                "change_crossing": "" if st.change_crossing is None else str(st.change_crossing),
                "crossings_since_change": "" if st.crossings_since_change is None else str(st.crossings_since_change),
                "alarm_crossing": "" if st.alarm_crossing is None else str(st.alarm_crossing),
                "observations": str(st.observations),
                "last_seen_crossing": "" if st.last_seen is None else str(st.last_seen),
            }
            d.values = [KeyValue(key=k, value=val) for k, val in values.items()]
            arr.status.append(d)
        m = self._monitor
        summary = DiagnosticStatus(name="monitor: crossings", hardware_id=v["database"])
        summary.level = bytes([WARN if m.rejected else OK])
        summary.message = (f"{m.accepted} crossings stored, {m.rejected} malformed ignored, "
                           f"{len(statuses)} modes")
        summary.values = [KeyValue(key="crossings", value=str(m.accepted)),
                          KeyValue(key="malformed", value=str(m.rejected)),
                          KeyValue(key="last_crossing", value=str(m.last_crossing)),
                          KeyValue(key="sources", value=" ".join(v["sources"])),
                          KeyValue(key="database", value=v["database"])]
        arr.status.append(summary)
        self._pub_diag.publish(arr)
        self._pub_status.publish(arr)
        nan = float("nan")
        rows = [[float(st.mode)] + [nan if x is None else float(x) for x in
                                    (st.estimate, st.estimate_sigma, st.baseline, st.shift, st.shift_sigma)]
                + [float(st.level)] for st in statuses]
        self._pub_estimates.publish(float_array(rows, "mode", ESTIMATE_FIELDS, shape=(len(rows), 7)))


def main(args=None) -> int:
    return run_node(MonitorNode, args)


if __name__ == "__main__":
    sys.exit(main())

"""ROS 2 node ``identifier``: sliding-FFT bridge-frequency identification.

A thin adapter over :mod:`vbi_ros.identification` (all the signal processing lives there).
Parameters: :data:`vbi_ros.nodes.identifier_schema.IDENTIFIER_NODE_SCHEMA` (the
``identifier:`` section of ``config/paper.yaml``); the analysis parameters, the vehicle
frequencies, the bridge interval, ``input_timeout`` and ``publish_spectrum`` may change at
run time.  Process start and stop: :mod:`vbi_ros.nodes.launcher`.

Subscribes
    ``<input_topic>`` (sensor_msgs/Imu, default ``vehicle/body/imu``): ``linear_acceleration.z``
    (REP 145: includes +9.81 m/s^2 of gravity at rest, removed by detrending) and
    ``header.stamp`` (sample time).  QoS: keep-last ``input_depth`` (10000), volatile,
    ``input_reliability`` (best effort by default, which also matches a reliable publisher).
    ``<odom_topic>`` (nav_msgs/Odometry, default ``vehicle/odom``) if ``use_odometry``:
    ``header.stamp``, ``pose.pose.position.x``, ``twist.twist.linear.x``.
    Both raw: only those fields are read from the CDR bytes (:class:`~vbi_ros.nodes.wire.RawReader`);
    bytes that do not deserialize are counted (``malformed``) and skipped.  The node wakes
    at most every :data:`~vbi_ros.nodes.wire.BATCH_PERIOD` (20 ms; at once when a batch
    fills a quarter of ``input_depth``) and takes what queued meanwhile, both topics in
    the order the messages were received.

    ``signal`` contact or residual (:mod:`vbi_ros.identification.signals`): also the axle
    IMUs (``axle_topic``, or ``front_axle_topic`` and ``rear_axle_topic`` for two axles),
    joined with the body IMU by stamp; the body IMU gives its specific force
    |(a_x, a_z)| and pitch rate angular_velocity.y, each axle IMU its a_z.  The derived
    sample lies at the front (contact) or rear (residual) wheel: the odometry position plus
    :func:`~vbi_ros.identification.position_offset` decides whether it is on the bridge.
Publishes
    ``identification/frequencies`` (std_msgs/Float64MultiArray) at every hop: the
        confident frequencies (confidence >= ``min_confidence``) so far in the current
        crossing, Hz ascending, ``layout.dim[0].label = "frequency_hz"``.
    ``identification/spectrum`` (std_msgs/Float64MultiArray) at every hop: the spectrum of
        the last ``window_length`` seconds within [f_min, f_max], a 2 x N row-major array:
        ``dim[0]`` label ``"row"`` (size 2: row 0 = frequency in Hz, row 1 = amplitude in
        m/s^2, a sinusoid of amplitude A reads A), ``dim[1]`` label ``"bin"`` (size N).
    ``identification/crossing_frequencies`` (std_msgs/Float64MultiArray, reliable,
        transient local, depth 1) at the end of each crossing: the crossing's final
        estimate, the modes with confidence >= ``min_confidence``, same layout as
        ``identification/frequencies``; late subscribers get the last one.  Before it
        replaces the previous estimate, the readers have acknowledged that one (at most
        :data:`CROSSING_ACK_WAIT` s of waiting), so none misses a crossing.
    ``identification/peaks`` (std_msgs/Float64MultiArray) at every hop and
    ``identification/crossing_peaks`` (reliable, transient local, depth 1) at the end of
        each crossing: *every* mode found so far / in the crossing, confident or not, a
        5 x N row-major array: ``dim[0]`` label ``"field"`` (size 5, the rows of
        :data:`PEAK_FIELDS`: frequency in Hz, confidence 0..1, height above the local floor
        in dB, the mode number n whose pair f ± n·v/(2L) was found and centred (0: none),
        stability 0..1 (share of three half-length segments of the crossing showing it;
        NaN at a hop)), ``dim[1]`` label ``"peak"`` (size N, frequencies ascending).
    ``/diagnostics`` (diagnostic_msgs/DiagnosticArray) at every hop and every
        ``diagnostics_period``: samples received/accepted, non-finite, out-of-order,
        duplicates, gaps, malformed, wrong frame, off the bridge, held for the odometry,
        effective rate, crossings.  ``header.stamp``
        is the node clock's time: simulated time under ``use_sim_time`` (as vbi-scan and
        the launch file run it; docs/conventions.md, "Time bases").

Crossings
    With ``use_odometry`` a sample belongs to the crossing while the wheel-centre position
    (the last odometry, extrapolated to the sample stamp with twist.linear.x) lies in
    [bridge_start, bridge_end], and the odometry's twist.linear.x over the crossing is its
    speed (else ``vehicle_speed``, else unknown: the library then takes v/L = 1/record
    length).  Samples that arrive before the first odometry wait for it (at most
    :data:`~vbi_ros.identification.ODOMETRY_REACH` s of them; ``held_for_odometry`` in the
    diagnostics) and are placed by it: :class:`~vbi_ros.identification.OdometryGate`.
    Without odometry a crossing ends when no sample arrived for ``input_timeout`` seconds
    of wall-clock time, when the stamps jump backwards by more than ``restart_jump`` or
    have a gap longer than ``gap_fill_max``.
"""
from __future__ import annotations

if __name__ == "__main__":  # a node process: catch SIGINT/SIGTERM before the heavy imports
    from vbi_ros.nodes import launcher
    launcher.install()

import math
import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64MultiArray

from vbi_ros.identification import (
    ODOMETRY_REACH,
    OdometryGate,
    SignalBuilder,
    SlidingIdentifier,
    VehicleKnowledge,
    config_from_parameters,
    position_offset,
)
from vbi_ros.identification.signals import StampJoin
from vbi_ros.nodes.identifier_schema import IDENTIFIER_NODE_SCHEMA, axle_topics
from vbi_ros.nodes.launcher import run_node
from vbi_ros.nodes.ros_parameters import declare_schema
from vbi_ros.nodes.wire import RawReader, spin_batched, take_in_order
from vbi_ros.ros_glue import float_array, latched_qos, stream_qos

#: most queued messages of a topic taken in one go (keeps timers and services responsive)
DRAIN_MAX = 2000
#: keep-last depth of the odometry subscription (10 s at bridge_sim's 100 Hz)
ODOM_DEPTH = 1000
#: longest wait (s) for the reliable readers to acknowledge the last crossing estimate
#: before the next one goes out: the latched topics keep one message, so a loaded
#: identifier that ends two crossings back to back would otherwise replace an estimate
#: no reader has received yet (a monitor would lose that crossing)
CROSSING_ACK_WAIT = 0.5
#: the rows of identification/peaks and identification/crossing_peaks
PEAK_FIELDS = ("frequency_hz", "confidence", "height_db", "pair_mode", "stability")


def peaks_array(peaks):
    """A 5 x N Float64MultiArray of ``peaks`` (:data:`PEAK_FIELDS` rows, one column per peak)."""
    rows = [[getattr(p, name) for p in peaks] for name in ("frequency", "confidence", "height_db",
                                                            "pair_mode", "stability")]
    return float_array(rows, "field", "peak", shape=(len(PEAK_FIELDS), len(peaks)))


class Identifier(Node):
    """Bridge-frequency identifier node (see the module docstring)."""

    NAME = "identifier"

    def __init__(self, **kwargs):
        """``kwargs`` go to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``,
        ``namespace`` ...), e.g. to run the node inside a test process."""
        super().__init__(self.NAME, **kwargs)
        self._values = v = declare_schema(self, IDENTIFIER_NODE_SCHEMA, on_change=self._on_parameters)
        config, rate = config_from_parameters(v)
        self._ident = SlidingIdentifier(config, rate)

        self._pub_freq = self.create_publisher(Float64MultiArray, "identification/frequencies", 10)
        self._pub_spec = self.create_publisher(Float64MultiArray, "identification/spectrum", 10)
        self._pub_crossing = self.create_publisher(
            Float64MultiArray, "identification/crossing_frequencies", latched_qos())
        self._pub_peaks = self.create_publisher(Float64MultiArray, "identification/peaks", 10)
        self._pub_crossing_peaks = self.create_publisher(
            Float64MultiArray, "identification/crossing_peaks", latched_qos())
        self._pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)

        # like qos_profile_sensor_data, but deep enough for a 1 kHz stream
        sensor_qos = stream_qos(v["input_depth"], reliable=v["input_reliability"] == "reliable")
        # what the node reads of its inputs: (sec, nanosec, frame_id, linear_acceleration.z)
        # and (sec, nanosec, frame_id, child_frame_id, pose.pose.position.x, twist.twist.linear.x)
        self._imu_fields = RawReader(Imu, ("header.frame_id",), ("linear_acceleration.z",))
        self._odom_fields = RawReader(Odometry, ("header.frame_id", "child_frame_id"),
                                      ("pose.pose.position.x", "twist.twist.linear.x"))
        # where each sample lies (samples before the first fix wait for it)
        self._gate = OdometryGate(max_held=int(2 * ODOMETRY_REACH * rate) + 16)
        self._on_bridge = False
        self._off_bridge = 0       # samples dropped because the odometry said off-bridge
        self._wrong_frame = 0      # samples skipped: frame_id is not expected_frame_id
        self._malformed = 0        # Imu messages skipped: bytes that do not deserialize
        self._malformed_odom = 0   # the same for Odometry
        self._odom_sub = None
        self._taken = 0            # messages taken since the run loop last asked
        if v["use_odometry"]:   # before the Imu subscription, whose match starts bridge_sim's stream
            self._odom_sub = self.create_subscription(Odometry, v["odom_topic"], self._on_odom, ODOM_DEPTH,
                                                      raw=True)
        self._imu_sub = self.create_subscription(Imu, v["input_topic"], self._on_imu, sensor_qos, raw=True)
        #: (handler, raw subscription) of each input, odometry first (at equal receive times)
        self._inputs = ([(self._handle_odom, self._odom_sub)] if self._odom_sub is not None else []) + [
            (self._handle_imu, self._imu_sub)]
        # contact / residual: the axle IMUs too, joined with the body's by stamp
        self._derived = None
        self._offset = 0.0
        if v["signal"] != "body":
            knowledge = VehicleKnowledge.from_mapping(v)
            self._derived = SignalBuilder(v["signal"], knowledge, rate, v["vehicle_speed"] or math.nan,
                                          v["max_record_length"])
            self._offset = position_offset(v["signal"], knowledge)
            self._body_fields = RawReader(Imu, ("header.frame_id",), ("linear_acceleration.x",
                                                                     "linear_acceleration.z", "angular_velocity.y"))
            topics = axle_topics(v)
            self._join = StampJoin(1 + len(topics), 4 * v["input_depth"])
            self._joined = []      # (stamp_ns, values by channel) complete, not yet analysed
            for j, topic in enumerate(topics, start=1):
                self._subscribe_axle(j, topic, sensor_qos)

        self._last_input = None    # steady time of the last Imu message
        self._last_estimate = []
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(min(0.1, v["input_timeout"] / 2), self._check_timeout, clock=steady)
        self.create_timer(v["diagnostics_period"], self._publish_diagnostics, clock=steady)
        self.get_logger().info(
            f"identifying on '{self.resolve_topic_name(v['input_topic'])}' at {rate:g} Hz, "
            f"window {config.window_length:g} s, hop {config.hop:g} s, "
            f"band [{config.f_min or 'auto'}, {config.f_max or 'auto'}] Hz, span {config.span:g} m, "
            f"crossings by {'odometry' if v['use_odometry'] else 'input timeout'}")

    def run(self, executor) -> None:
        """Service the callbacks until stopped, the input streams in batches."""
        spin_batched(executor, self._take_batch, busy=max(1, self._values["input_depth"] // 4))

    # -- parameters --------------------------------------------------------------------
    def _on_parameters(self, names: list[str]) -> None:
        """``self._values`` holds the new values (read where used); the analysis takes a
        new config (only analysis entries are changeable, not buffer sizes)."""
        self._ident.config, _ = config_from_parameters(self._values)
        self.get_logger().info("parameters changed: " + ", ".join(names))

    # -- input -------------------------------------------------------------------------
    def _on_imu(self, data: bytes, info) -> None:
        self._take_inputs((self._handle_imu, (data, info)))

    def _on_odom(self, data: bytes, info) -> None:
        self._take_inputs((self._handle_odom, (data, info)))

    def _take_inputs(self, first=None) -> None:
        """Take up to ``DRAIN_MAX`` queued messages of each input directly from the
        subscriptions, without the executor's per-message cost (docs/design-notes.md,
        "Nodes and processes"), and handle them in the order they were received (the
        odometry that places an Imu sample is the one received before it).  ``first``:
        ``(handler, (bytes, info))`` of a message the executor took already."""
        batch = take_in_order(self._inputs, DRAIN_MAX, first)
        self._taken += len(batch)
        for handle, (data, _info) in batch:
            handle(data)
        if self._derived is not None and self._joined:
            self._analyse_joined()

    def _take_batch(self) -> int:
        """Take the queues; how many messages were taken since the last call."""
        self._take_inputs()
        taken, self._taken = self._taken, 0
        return taken

    def _read_imu(self, data: bytes):
        """(sec, nanosec, frame_id, linear_acceleration.z) of serialized Imu bytes; None
        (counted as malformed) for bytes that do not deserialize."""
        self._last_input = time.monotonic()
        fields = self._imu_fields.read(data)
        if fields is None:
            self._malformed += 1
        return fields

    def _handle_imu(self, data: bytes) -> None:
        """One serialized Imu message."""
        fields = self._read_imu(data)
        if fields is None:
            return
        sec, nanosec, frame_id, value = fields
        frame = self._values["expected_frame_id"]
        if frame and frame_id != frame:
            self._wrong_frame += 1
            return
        if self._derived is not None:
            body = self._body_fields.read(data)
            self._joined += self._join.add(0, sec * 1_000_000_000 + nanosec, (math.hypot(body[3], body[4]), body[5]))
            return
        self._handle_sample(sec + 1e-9 * nanosec, value)    # ros_glue.to_seconds of the stamp

    def _subscribe_axle(self, channel: int, topic: str, qos) -> None:
        """Axle IMU ``channel`` (1 = front or only): one more raw input, taken in order with the others."""
        def handle(data: bytes) -> None:
            self._handle_axle(channel, data)

        sub = self.create_subscription(Imu, topic, lambda data, info: self._take_inputs((handle, (data, info))),
                                       qos, raw=True)
        self._inputs.append((handle, sub))

    def _handle_axle(self, channel: int, data: bytes) -> None:
        """One serialized axle Imu message (channel 1 = front or only) into the stamp join."""
        fields = self._read_imu(data)
        if fields is None:
            return
        sec, nanosec, _frame, value = fields
        self._joined += self._join.add(channel, sec * 1_000_000_000 + nanosec, value)

    def _analyse_joined(self) -> None:
        """The derived signal of the stamps the last batch completed, sample by sample."""
        rows, self._joined = self._joined, []
        t = [stamp_ns * 1e-9 for stamp_ns, _ in rows]
        columns = np.array([[row[0][0], row[0][1]] + row[1:] for _, row in rows], dtype=float).T
        t, values = self._derived.push(t, columns[0], columns[1], columns[2:])
        for ti, xi in zip(t, values):
            self._handle_sample(float(ti), float(xi))

    def _handle_sample(self, t: float, value: float) -> None:
        """One sample of the analysed signal (stamp ``t`` s): placed by the odometry
        (held until its first fix), then into the identifier."""
        if not self._values["use_odometry"]:
            self._analyse(t, value)
        elif self._gate.fix is not None:        # the stream's usual case: no list made
            self._gated_sample(t, value)
        else:
            for sample in self._gate.push(t, value):
                self._gated_sample(*sample)

    def _gated_sample(self, t: float, value: float) -> None:
        """A sample the odometry has placed: analysed on the bridge; leaving it ends the crossing."""
        v = self._values
        if not v["bridge_start"] <= self._gate.position(t) + self._offset <= v["bridge_end"]:
            self._off_bridge += 1
            if self._on_bridge:
                self._on_bridge = False
                self._finish_crossing("left the bridge")
            return
        self._on_bridge = True
        self._analyse(t, value)

    def _analyse(self, t: float, value: float) -> None:
        results = self._ident.push(t, value)
        for est in self._ident.pop_completed():
            self._publish_estimate(est, "stamp discontinuity")
        for r in results:
            self._publish_hop(r)

    def _handle_odom(self, data: bytes) -> None:
        """One serialized Odometry message (bytes that do not deserialize are counted and skipped)."""
        fields = self._odom_fields.read(data)
        if fields is None:
            self._malformed_odom += 1
            return
        sec, nanosec, _frame, _child, x, vx = fields
        t = sec + 1e-9 * nanosec
        if not (math.isfinite(x) and math.isfinite(t)):
            return
        speed = abs(vx) if math.isfinite(vx) else math.nan
        if self._derived is not None:
            self._derived.set_speed(speed)
        if self._values["bridge_start"] <= x <= self._values["bridge_end"]:
            self._ident.observe_speed(speed)
        for sample in self._gate.set_fix(t, x, vx):
            self._gated_sample(*sample)

    def _check_timeout(self) -> None:
        """End the crossing after ``input_timeout`` s without input.  Messages queued while
        this process was held up are input, not silence: they are taken first (the
        executor runs ready timers before ready subscriptions)."""
        if self._last_input is None or not self._ident.in_crossing:
            return
        if time.monotonic() - self._last_input > self._values["input_timeout"]:
            self._take_inputs()
            if self._ident.in_crossing and time.monotonic() - self._last_input > self._values["input_timeout"]:
                self._on_bridge = False
                self._finish_crossing("input timeout")

    # -- output ------------------------------------------------------------------------
    def _finish_crossing(self, why: str) -> None:
        est = self._ident.end_crossing()
        if est is not None:
            self._publish_estimate(est, why)

    def _publish_estimate(self, est, why: str) -> None:
        freqs = est.frequencies
        self._last_estimate = list(freqs)
        self.get_logger().info(
            f"crossing {self._ident.stats.crossings} ended ({why}): {est.duration:.2f} s, "
            f"{est.n_samples} samples{' (truncated)' if est.truncated else ''}; "
            f"frequencies [Hz]: {', '.join(f'{f:.3f}' for f in freqs) or 'none'}")
        for pub in (self._pub_crossing, self._pub_crossing_peaks):
            pub.wait_for_all_acked(Duration(seconds=CROSSING_ACK_WAIT))
        self._pub_crossing.publish(float_array(freqs, "frequency_hz"))
        self._pub_crossing_peaks.publish(peaks_array(est.peaks))
        self._publish_diagnostics()

    def _publish_hop(self, r) -> None:
        self._pub_freq.publish(float_array(r.frequencies, "frequency_hz"))
        self._pub_peaks.publish(peaks_array(r.crossing_peaks))
        if self._values["publish_spectrum"]:
            spec = r.window
            band = spec.frequencies <= r.context.f_high      # the analysis runs a margin beyond
            self._pub_spec.publish(float_array([spec.frequencies[band], spec.magnitude[band]], "row", "bin",
                                               shape=(2, int(np.count_nonzero(band)))))
        self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        s = self._ident.stats
        problems = s.non_finite + s.out_of_order + s.duplicates + s.gaps + self._wrong_frame + self._malformed
        status = DiagnosticStatus(
            name="identifier: input", hardware_id=self.resolve_topic_name(self._values["input_topic"]))
        if s.received == 0:
            status.level, status.message = DiagnosticStatus.WARN, "no input received"
        elif problems:
            status.level, status.message = DiagnosticStatus.WARN, (
                f"input anomalies: {s.non_finite} non-finite, {s.out_of_order} out of order, "
                f"{s.duplicates} duplicates, {s.gaps} gaps, {self._wrong_frame} in the wrong frame, "
                f"{self._malformed} malformed")
        else:
            status.level, status.message = DiagnosticStatus.OK, "ok"
        rate = s.effective_rate()
        values = {
            "samples_received": s.received, "samples_accepted": s.accepted,
            "non_finite": s.non_finite, "out_of_order": s.out_of_order,
            "duplicates": s.duplicates, "gaps": s.gaps, "gap_samples_filled": s.filled,
            "stamp_restarts": s.restarts, "off_bridge": self._off_bridge,
            "held_for_odometry": self._gate.held,
            "wrong_frame": self._wrong_frame, "malformed": self._malformed,
            "unmatched_stamps": self._join.unmatched if self._derived is not None else 0,
            "malformed_odometry": self._malformed_odom,
            "effective_rate_hz": f"{rate:.3f}" if math.isfinite(rate) else "nan",
            "crossings": s.crossings,
            "in_crossing": str(self._ident.in_crossing).lower(),
            "crossing_record_s": f"{self._ident.record_length / self._ident.sample_rate:.3f}",
            "last_crossing_frequencies_hz": " ".join(f"{f:.4f}" for f in self._last_estimate),
        }
        status.values = [KeyValue(key=k, value=str(val)) for k, val in values.items()]
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [status]
        self._pub_diag.publish(msg)


def main(args=None) -> int:
    return run_node(Identifier, args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""ROS 2 node ``recorder``: records topics into a rosbag2-compatible MCAP bag (vbi_ros.bag).

Subscribes to every topic of ``topics`` as soon as a publisher appears on the graph (the
type comes from the graph), receives the SERIALIZED messages (``raw=True``: no decode /
re-encode) and writes them to the bag directory ``output`` (``<output>/<name>_0.mcap`` +
``metadata.yaml``, see :mod:`vbi_ros.bag`).

QoS, as ``ros2 bag record`` adapts it to the offers: reliable if every publisher of the
topic is reliable (else best effort), transient local if every publisher is (latched
topics such as ``bridge/modal_frequencies``), keep-last ``queue_depth`` (10000: 10 s of a
1 kHz stream).  The node wakes at most every :data:`~vbi_ros.nodes.wire.BATCH_PERIOD`
(20 ms; at once when a batch fills a quarter of ``queue_depth``) and then takes every
topic's backlog directly (``handle.take_message(type,
True)`` in a loop, :func:`~vbi_ros.nodes.wire.take_all`) and writes it in the order the
messages were received: the executor's cost is paid per batch, not per message.

Log time (``log_time``, :mod:`vbi_ros.nodes.time_bases`): ``receive`` = when the
message was received, on the node's clock (system clock, or the simulated clock under
``use_sim_time``), as ``ros2 bag record`` logs it; ``sim`` = the message's simulated time:
its ``header.stamp`` (``Clock.clock`` for ``/clock``), for types without a stamp the last
``/clock`` received (0 before the first); ``auto`` (default) = ``sim`` when the recorder
runs with ``use_sim_time`` (as ``vbi-scan`` and the launch file start it) or ``/clock``
has a publisher when the first message comes, else ``receive``.  The choice is made once
per bag, logged, and kept in ``metadata.yaml`` (``custom_data.log_time``), so bag log
times and header stamps share one time base.  With ``sim``, what comes before the first
``/clock`` is held (at most :data:`HOLD_MAX` messages) and logged once it comes, so a
recorder joining a running simulation logs the latched topics at that ``/clock``, not at 0.
Publish time = the DDS source timestamp (the publisher's system clock), sequence = the
publication sequence number.

``/tf_static``: where tf2_msgs is not installed (the PyPI ROS wheels), no node can
publish it on the graph; the recorder then writes it itself, as a latched
``tf2_msgs/msg/TFMessage`` (serialized by :func:`vbi_ros.frames.tf_message_cdr`) of the
fixed joints of every ``robot_description`` it records (``bridge_sim`` publishes the
vehicle's), at that message's log time.  With tf2_msgs, ``/tf_static`` and ``/tf`` are
recorded from the graph like any topic.

SIGINT / SIGTERM: take what is still queued, finish the MCAP (summary, footer), write
metadata.yaml, exit 0.  SIGKILL: every chunk finished so far is on disk (chunks close at
``chunk_size`` bytes or every ``flush_period`` s); ``vbi-bag recover`` rescues them.
An existing ``output`` is never overwritten (exit 1 with the reason).  Process start and
stop: :mod:`vbi_ros.nodes.launcher`.
"""
from __future__ import annotations

if __name__ == "__main__":  # a node process: catch SIGINT/SIGTERM before the heavy imports
    from vbi_ros.nodes import launcher
    launcher.install()

import os
import sys
import time

from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from vbi_ros import bag as bagmod
from vbi_ros import frames
from vbi_ros.nodes.launcher import NodeFailure, run_node
from vbi_ros.nodes.ros_parameters import declare_schema
from vbi_ros.nodes.time_bases import LOG_TIME_CHOICES, SimTime, cdr_stamp_ns, resolve_log_time, stamp_first
from vbi_ros.nodes.wire import spin_batched, take_in_order
from vbi_ros.params import Parameter, ParameterSchema, StringArrayParameter
from vbi_ros.ros_glue import has_message_type, latched_qos, matched_qos, message_class, qos_to_dict

#: every topic vbi_ros publishes (relative names resolve in the recorder's namespace)
VBI_TOPICS = ("vehicle/body/imu", "vehicle/axle/imu", "vehicle/front_axle/imu", "vehicle/rear_axle/imu",
              "vehicle/odom", "bridge/midspan",
              "bridge/modal_frequencies", "identification/frequencies",
              "identification/crossing_frequencies", "identification/spectrum", "identification/peaks",
              "identification/crossing_peaks", "/diagnostics",
              "/clock", frames.ROBOT_DESCRIPTION_TOPIC, frames.TF_STATIC_TOPIC, frames.TF_TOPIC)
#: topics ``*`` never records
HIDDEN = ("/rosout", "/parameter_events")

P = Parameter
RECORDER_SCHEMA = ParameterSchema("recorder", [
    StringArrayParameter("topics", tuple, VBI_TOPICS, "", "Topics to record ('*' = every topic "
                         "on the graph except /rosout and /parameter_events)"),
    P("output", str, "", "", "Bag directory to create (must not exist); '' = "
      "bags/vbi_YYYY_MM_DD-HH_MM_SS"),
    P("compression", str, "zstd", "", "MCAP chunk compression", choices=bagmod.COMPRESSIONS),
    P("chunk_size", int, bagmod.DEFAULT_CHUNK_SIZE, "B", "Uncompressed chunk size that closes a chunk",
      minimum=1024, maximum=1 << 30),
    P("flush_period", float, 1.0, "s", "Close the current chunk at least this often (wall clock; "
      "bounds what a SIGKILL loses); 0 = only by size", minimum=0.0, maximum=3600.0),
    P("log_time", str, "auto", "", "MCAP log time: receive = receive time on the node clock; sim = "
      "header stamp, or the last /clock for unstamped types; auto = sim under use_sim_time or when "
      "/clock is published, else receive", choices=LOG_TIME_CHOICES),
    P("queue_depth", int, 10000, "1", "Keep-last depth of every subscription", minimum=1, maximum=1_000_000),
    P("discovery_period", float, 0.05, "s", "How often the graph is checked for new topics",
      minimum=0.001, maximum=10.0),
])

#: most queued messages of a topic taken in one go
DRAIN_MAX = 5000
#: most messages held before the first /clock (log_time sim); beyond, they are written at
#: their stamps (0 for unstamped types)
HOLD_MAX = 10000


def default_output() -> str:
    return os.path.join("bags", time.strftime("vbi_%Y_%m_%d-%H_%M_%S"))


class _Topic:
    __slots__ = ("name", "type_name", "msg_type", "sub", "channel", "stamped", "count")


class _SynthesizedTfStatic:
    """``/tf_static`` written by the recorder from the ``robot_description`` it records
    (module docstring): one latched TFMessage per description, at its log time."""

    def __init__(self, node: "Recorder") -> None:
        self.node = node
        self.source = node.resolve_topic_name(frames.ROBOT_DESCRIPTION_TOPIC)
        self.channel: int | None = None
        self.count = 0
        self.failed = False

    def write(self, data: bytes, log_time: int, publish_time: int, sequence: int) -> None:
        try:
            transforms = frames.transforms_from_urdf(frames.string_from_cdr(data))
        except ValueError as exc:
            if not self.failed:
                self.node.get_logger().warning(f"{self.source} is not a URDF ({exc}): no {frames.TF_STATIC_TOPIC}")
                self.failed = True
            return
        if self.channel is None:
            self.channel = self.node.writer.add_topic(frames.TF_STATIC_TOPIC, frames.TF_MESSAGE_TYPE,
                                                      [qos_to_dict(latched_qos())])
            self.node.get_logger().info(
                f"tf2_msgs is not installed: writing {frames.TF_STATIC_TOPIC} from {self.source} "
                f"({len(transforms)} fixed joints)")
        self.node.writer.write(self.channel, log_time, frames.tf_message_cdr(transforms, log_time),
                               publish_time, sequence)
        self.count += 1


class Recorder(Node):
    """See the module docstring."""

    NAME = "recorder"

    def __init__(self, **kwargs):
        """``kwargs`` go to :class:`rclpy.node.Node` (``context``, ``parameter_overrides`` ...)."""
        super().__init__(self.NAME, **kwargs)
        self.values = v = declare_schema(self, RECORDER_SCHEMA)
        self.use_sim_time = self.get_parameter("use_sim_time").value
        self.log_base: str | None = None if v["log_time"] == "auto" else v["log_time"]
        self.sim_time = SimTime()
        self.off_clock_topics: set[str] = set()     # warned: stamps not on the simulated clock
        self.held: list[tuple] = []                 # sim log time: messages before the first /clock
        output = v["output"] or default_output()
        try:
            self.writer = bagmod.BagWriter(output, compression=v["compression"], chunk_size=v["chunk_size"],
                                           flush_period=v["flush_period"])
        except bagmod.BagError as exc:
            raise NodeFailure(f"cannot record: {exc}") from None
        if self.log_base is not None:
            self.writer.custom_data["log_time"] = self.log_base
        self.all_topics = "*" in v["topics"]
        self.wanted = {self.resolve_topic_name(t) for t in v["topics"] if t != "*"}
        self.topics: dict[str, _Topic] = {}
        wants_tf = self.all_topics or frames.TF_STATIC_TOPIC in self.wanted
        self.tf_static = (_SynthesizedTfStatic(self) if wants_tf and not has_message_type(frames.TF_MESSAGE_TYPE)
                          else None)
        self.received = 0
        self._taken = 0            # messages taken since the run loop last asked
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(v["discovery_period"], self.discover, clock=steady)
        self.get_logger().info(
            f"recording {'every topic' if self.all_topics else ', '.join(sorted(self.wanted))} "
            f"to '{self.writer.path}' ({v['compression']}, chunks of {v['chunk_size']} B, "
            f"log time {v['log_time']})")
        self.discover()

    def run(self, executor) -> None:
        """Record until stopped, then take what is still queued (the context is still
        valid: the signal only set the stop flag).  An error (e.g. the disk is full) stops
        the recording; :meth:`close` still finishes the bag."""
        try:
            spin_batched(executor, self._take_and_flush, busy=max(1, self.values["queue_depth"] // 4),
                         timeout_sec=0.05)
            self.drain_all()
        except ExternalShutdownException:
            return
        except Exception as exc:  # noqa: BLE001 - reported in one line, the bag is still closed
            raise NodeFailure(f"recording stopped by an error: {type(exc).__name__}: {exc}") from exc

    def close(self) -> None:
        """Finish the bag: last chunk, summary, footer, ``metadata.yaml``."""
        try:
            self.write_held()
            self.writer.close()
        except Exception as exc:  # noqa: BLE001
            raise NodeFailure(f"could not finish the bag: {exc}") from exc
        counts = ", ".join(f"{t.name} {t.count}" for t in self.topics.values() if t.sub is not None)
        if self.tf_static is not None and self.tf_static.count:
            counts += f", {frames.TF_STATIC_TOPIC} {self.tf_static.count} (from {self.tf_static.source})"
        self.get_logger().info(f"bag '{self.writer.path}' closed: {self.writer.message_count} messages "
                               f"({counts or 'no topics'})")

    # -- graph -------------------------------------------------------------------
    def discover(self) -> None:
        """Subscribe to the wanted topics that have appeared on the graph (once each)."""
        if not self.all_topics and self.wanted <= self.topics.keys():
            return                  # every wanted topic is subscribed: nothing left to find
        for name, types in self.get_topic_names_and_types():
            if name in self.topics:
                continue
            if not (name in self.wanted or (self.all_topics and name not in HIDDEN)):
                continue
            infos = self.get_publishers_info_by_topic(name)
            if not infos:
                continue
            self._subscribe(name, types, infos)

    def _subscribe(self, name: str, types, infos) -> None:
        type_name = infos[0].topic_type
        if len(set(types)) > 1:
            self.get_logger().warning(f"topic {name} has several types {types}; recording {type_name}")
        infos = [i for i in infos if i.topic_type == type_name]
        t = _Topic()
        t.name, t.type_name, t.count = name, type_name, 0
        self.topics[name] = t          # also marks failures: tried once
        try:
            t.msg_type = message_class(type_name)
            definition = bagmod.message_definition(type_name)
        except (ImportError, AttributeError, ValueError, LookupError, OSError) as exc:
            self.get_logger().error(f"cannot record {name}: type {type_name} not available ({exc})")
            t.sub = None
            return
        t.stamped = stamp_first(definition)
        offered = [qos_to_dict(i.qos_profile) for i in infos]
        hashes = {str(i.topic_type_hash) for i in infos} - {"", "INVALID"}
        type_hash = next(iter(hashes)) if len(hashes) == 1 else bagmod.type_hash(type_name)
        qos = matched_qos(offered, self.values["queue_depth"])
        reliable = qos.reliability == ReliabilityPolicy.RELIABLE
        latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
        t.channel = self.writer.add_topic(name, type_name, offered, type_description_hash=type_hash,
                                          definition=definition)
        t.sub = None

        def callback(msg, info, t=t):
            self.take_topics((t, (msg, info)))

        t.sub = self.create_subscription(t.msg_type, name, callback, qos, raw=True)
        self.get_logger().info(
            f"subscribed to {name} [{type_name}] ({'reliable' if reliable else 'best effort'}"
            f"{', transient local' if latched else ''})")

    # -- messages ----------------------------------------------------------------
    def _handle(self, t: _Topic, data: bytes, info) -> None:
        stamp = cdr_stamp_ns(data) if t.stamped else None
        if t.name == "/clock" and stamp is not None:
            if self.sim_time.clock_ns is None and self.log_base == "receive" and self.values["log_time"] == "auto":
                self.get_logger().warning("/clock appeared after the first message: this bag keeps receive "
                                          "time (-p log_time:=sim or use_sim_time logs simulated time)")
            self.sim_time.on_clock(stamp)
        if self.log_base is None:
            self._resolve_log_base()
        if info:
            src = info.get("source_timestamp") or 0
            seq = info.get("publication_sequence_number") or 0
        else:
            src = seq = 0
        if self.log_base == "sim":
            self._write_sim(t, data, stamp, src, seq)
            return
        recv = info.get("received_timestamp") if info else None
        if self.use_sim_time or not recv:
            recv = self.get_clock().now().nanoseconds
        self._write(t, data, recv, src, seq)

    def _write_sim(self, t: _Topic, data: bytes, stamp: int | None, src: int, seq: int) -> None:
        """Log at the simulated time; before the first /clock, hold the message (up to
        :data:`HOLD_MAX`) until one comes, so a recorder joining a running simulation logs
        the latched messages at the /clock it joins at, not at 0."""
        if self.use_sim_time and "/clock" not in self.topics:   # /clock not recorded: the node's clock
            now = self.get_clock().now().nanoseconds
            if now > 0:
                self.sim_time.on_clock(now)
        if self.sim_time.clock_ns is None and len(self.held) < HOLD_MAX:
            self.held.append((t, data, stamp, src, seq))
            return
        if self.held:
            self.write_held()
        log_time, off_clock = self.sim_time.of(stamp)
        if off_clock and t.name not in self.off_clock_topics:
            self.off_clock_topics.add(t.name)
            self.get_logger().warning(
                f"{t.name}: header stamp {stamp / 1e9:.3f} s is not on the simulated clock "
                f"(/clock {log_time / 1e9:.3f} s; its publisher does not use sim time): logged at the last /clock")
        self._write(t, data, log_time, src, seq)

    def write_held(self) -> None:
        """Write the messages held before the first /clock (at close: with no /clock, at
        their stamps, 0 for unstamped types)."""
        held, self.held = self.held, []
        for t, data, stamp, src, seq in held:
            log_time, _ = self.sim_time.of(stamp)
            self._write(t, data, log_time, src, seq)

    def _write(self, t: _Topic, data: bytes, log_time: int, src: int, seq: int) -> None:
        self.writer.write(t.channel, log_time, data, src or log_time, seq)
        t.count += 1
        self.received += 1
        if self.tf_static is not None and t.name == self.tf_static.source:
            self.tf_static.write(data, log_time, src or log_time, seq)

    def _resolve_log_base(self) -> None:
        """``auto``: the time base of the bag, fixed at its first message (module docstring)."""
        base, why = resolve_log_time(self.values["log_time"], self.use_sim_time,
                                     self.count_publishers("/clock") > 0)
        self.log_base = base
        self.writer.custom_data["log_time"] = base
        self.get_logger().info(f"log time: {base} ({why})")

    def take_topics(self, first=None) -> int:
        """Take up to ``DRAIN_MAX`` queued messages of every topic and write them in the
        order they were received; ``first``: ``(topic, (bytes, info))`` the executor took
        already.  Returns how many were written."""
        streams = [(t, t.sub) for t in list(self.topics.values()) if t.sub is not None]
        batch = take_in_order(streams, DRAIN_MAX, first)
        for t, (data, info) in batch:
            self._handle(t, data, info)
        self._taken += len(batch)
        return len(batch)

    def _take_and_flush(self) -> int:
        """Take every topic's queue, close a chunk if due; how many messages were taken
        since the last call (the callbacks' included)."""
        self.take_topics()
        self.writer.maybe_flush()
        taken, self._taken = self._taken, 0
        return taken

    def drain_all(self) -> None:
        """Take whatever is still queued (at shutdown)."""
        try:
            while self.take_topics():
                pass
        except Exception:  # noqa: BLE001 - context already gone: nothing more to take
            pass


def main(args=None) -> int:
    return run_node(Recorder, args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

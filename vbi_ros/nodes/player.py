"""ROS 2 node ``player``: plays a rosbag2 MCAP bag (a bag directory or a single ``.mcap``).

    player BAG [--ros-args -p rate:=2.0 -p clock_rate:=100.0 -p loop:=true
                -p topics:=[/vehicle/body/imu] -r /vehicle/body/imu:=/replay/imu]

(``-p bag:=BAG`` works too.)  Messages go out on their original topics, with their
original type, as the recorded serialized bytes (no decode), spaced by their log-time
differences divided by ``rate``.  Publisher QoS follows the recorded
``offered_qos_profiles`` (reliability, durability; keep-last ``queue_depth``).  Topic names
are the recorded absolute names, so standard ``-r from:=to`` remapping applies.

``clock_rate`` > 0 publishes ``/clock`` (rosgraph_msgs/Clock) at that rate, on the time
base of the messages' stamps (docs/conventions.md, "Time bases"); a recorded ``/clock``
topic is then not replayed.  The *reference* is the bag's recorded ``/clock``, or else
its stamped topic with the most messages:

* a bag whose log times are on the reference's clock (logged in sim time, or a real
  system's receive times next to wall-clock stamps): ``/clock`` = the playback position
  in log time (``ros2 bag play --clock``);
* a bag logged in receive time around simulated stamps (log times on the system clock,
  stamps from 0): ``/clock`` = the simulated time the recording had reached at the
  playback position, i.e. the value of the last reference message played (the first
  one's before it), so ``/clock`` and the replayed stamps agree where ``bag time`` would
  be decades away.

Which case, :func:`clock_source` decides from the first reference messages (the same
1-hour rule as :mod:`vbi_ros.nodes.time_bases`) and the log says.  ``/clock`` is
published reliable (:func:`vbi_ros.ros_glue.clock_qos`): rclpy's best-effort depth-1
time source and reliable subscribers both receive it.  ``wait_for_subscribers`` waits
until every publisher has that many subscribers, and then until no match count,
``/clock``'s included, has changed for a settle time, before the first message.

The whole bag is validated before anything is published; a missing, empty, truncated
or corrupt file prints ``player: error: <file>: <reason>`` on stderr and exits 1, never a
traceback.  A topic whose type is not installed is skipped with a warning.  No bag given,
or a refused parameter: exit 2.  Process start and stop: :mod:`vbi_ros.nodes.launcher`.
"""
from __future__ import annotations

if __name__ == "__main__":  # a node process: catch SIGINT/SIGTERM before the heavy imports
    from vbi_ros.nodes import launcher
    launcher.install()

import itertools
import queue
import sys
import threading
import time

from rclpy.node import Node
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock

from vbi_ros import bag as bagmod
from vbi_ros.nodes.launcher import NodeFailure, run_node, running, wait_acked, wait_for_readers
from vbi_ros.nodes.ros_parameters import declare_schema
from vbi_ros.nodes.time_bases import cdr_stamp_ns, same_time_base, stamp_first
from vbi_ros.params import Parameter, ParameterError, ParameterSchema, StringArrayParameter
from vbi_ros.ros_glue import clock_qos, matched_qos, message_class, time_msg_from_ns

P = Parameter
PLAYER_SCHEMA = ParameterSchema("player", [
    P("bag", str, "", "", "Bag directory or .mcap file to play (or the first command-line argument)"),
    P("rate", float, 1.0, "1", "Playback speed factor", minimum=0.0, exclusive_minimum=True, maximum=1000.0),
    P("loop", bool, False, "", "Start again at the end"),
    StringArrayParameter("topics", tuple, ("*",), "", "Topics to play ('*' = all topics of the bag)"),
    P("clock_rate", float, 0.0, "Hz", "Publish /clock at this rate, on the time base of the messages' "
      "stamps (bag time when the log times are on it); 0 = no /clock",
      minimum=0.0, maximum=10000.0),
    P("queue_depth", int, 1000, "1", "Keep-last depth of the publishers", minimum=1, maximum=1_000_000),
    P("wait_for_subscribers", int, 0, "1", "Before playing, wait until every publisher has this many "
      "subscribers", minimum=0, maximum=1000),
    P("wait_timeout", float, 30.0, "s", "Longest wait for those subscribers", minimum=0.0, maximum=3600.0),
    P("start_delay", float, 0.0, "s", "Pause between creating the publishers and the first message",
      minimum=0.0, maximum=3600.0),
])


#: messages read ahead of playback by the reader thread
PREFETCH_DEPTH = 200_000
#: reference messages compared (log time vs stamp) to tell a bag's time bases apart
CLOCK_PROBE = 100


def clock_source(bag: bagmod.BagReader) -> tuple[str | None, int | None]:
    """What the player's ``/clock`` follows (module docstring): ``(None, None)`` when the
    bag's log times are on its stamps' clock (``/clock`` = bag time), else ``(reference
    topic, its first stamp in ns)``."""
    topics = bag.topics
    ref = "/clock" if "/clock" in topics else None
    if ref is None:
        stamped = []
        for name, info in topics.items():
            try:
                if stamp_first(bagmod.message_definition(info.type)):
                    stamped.append((-info.message_count, name))
            except (LookupError, ValueError):
                continue
        ref = min(stamped)[1] if stamped else None
    if ref is None:
        return None, None
    pairs = [(m.log_time, cdr_stamp_ns(bytes(m.data))) for _, m in itertools.islice(bag.messages([ref]), CLOCK_PROBE)]
    pairs = [(log, stamp) for log, stamp in pairs if stamp is not None]
    if not pairs or all(same_time_base(log, stamp) for log, stamp in pairs):
        return None, None
    return ref, pairs[0][1]


class Player(Node):
    """See the module docstring."""

    NAME = "player"

    def __init__(self, argv=None, **kwargs):
        """``argv``: the command line (default ``sys.argv``), whose first non-ROS argument
        is the bag unless ``-p bag:=`` gives one; ``kwargs`` go to :class:`rclpy.node.Node`."""
        super().__init__(self.NAME, **kwargs)
        self.values = v = declare_schema(self, PLAYER_SCHEMA)
        extra = remove_ros_args(list(sys.argv if argv is None else argv))[1:]
        path = v["bag"] or (extra[0] if extra else "")
        if not path:
            raise ParameterError("bag", "", "a bag directory or .mcap file",
                                 "no bag given (player BAG, or -p bag:=BAG)")
        try:
            self.bag = bagmod.BagReader(path)
        except bagmod.BagError as exc:
            raise NodeFailure(str(exc)) from None
        log = self.get_logger()
        wanted = None if "*" in v["topics"] else {t if t.startswith("/") else "/" + t for t in v["topics"]}
        self.pubs = {}
        for name, info in sorted(self.bag.topics.items()):
            if wanted is not None and name not in wanted:
                continue
            if v["clock_rate"] > 0 and name == "/clock":
                log.info("not replaying the recorded /clock: clock_rate publishes /clock")
                continue
            try:
                msg_type = message_class(info.type)
            except (ImportError, AttributeError, ValueError) as exc:
                log.warning(f"{self.bag.path}: skipping {name}: type {info.type} cannot be published here ({exc})")
                continue
            self.pubs[name] = self.create_publisher(msg_type, name, matched_qos(info.offered_qos_profiles,
                                                                                v["queue_depth"]))
        if wanted is not None:
            for name in sorted(wanted - set(self.bag.topics)):
                log.warning(f"{self.bag.path}: topic {name} is not in the bag")
        if not self.pubs:
            raise NodeFailure(f"{self.bag.path}: nothing to play (no publishable topic selected)")
        self.clock_pub = None
        self.clock_ref, self.clock_start = None, None
        if v["clock_rate"] > 0:
            self.clock_pub = self.create_publisher(Clock, "/clock", clock_qos(100))
            self.clock_ref, self.clock_start = clock_source(self.bag)
            log.info(f"/clock at {v['clock_rate']:g} Hz: " + (
                "bag time (the log times are on the stamps' clock)" if self.clock_ref is None else
                f"the stamps of {self.clock_ref} (the log times are on another clock: receive time)"))
        self.published = {n: 0 for n in self.pubs}

    def run(self, executor) -> None:
        """Wait for the subscribers, then play (in a loop with ``loop``) until the end or a stop."""
        self._wait_for_subscribers()
        if self.values["start_delay"] > 0:
            time.sleep(self.values["start_delay"])
        log = self.get_logger()
        log.info(f"playing {self.bag.path} ({self.bag.message_count} messages, topics {', '.join(self.pubs)}) "
                 f"at rate {self.values['rate']:g}")
        try:
            while running():
                if not self._play_once() or not self.values["loop"]:
                    break
        except bagmod.BagError as exc:
            raise NodeFailure(str(exc)) from None
        wait_acked(self.all_publishers())
        log.info("played " + ", ".join(f"{n} {c}" for n, c in self.published.items()))

    def all_publishers(self) -> list:
        """The bag's topics' publishers, and the player's own ``/clock`` if it makes one."""
        return [*self.pubs.values(), *([self.clock_pub] if self.clock_pub is not None else [])]

    def _wait_for_subscribers(self) -> None:
        """Wait until every publisher has ``wait_for_subscribers`` readers, then until no
        publisher's match count, ``/clock``'s included, has changed for ``launcher.SETTLE``
        s (:func:`~vbi_ros.nodes.launcher.wait_for_readers`); at most ``wait_timeout`` s."""
        want, timeout = self.values["wait_for_subscribers"], self.values["wait_timeout"]
        if want <= 0:
            return
        pubs = self.all_publishers()
        if not wait_for_readers(lambda: all(p.get_subscription_count() >= want for p in self.pubs.values()),
                                pubs, timeout, lambda: time.sleep(0.02)):
            self.get_logger().warning(
                f"not every topic has {want} subscriber(s) after {timeout:g} s; playing anyway")

    def _play_once(self) -> bool:
        """One pass over the bag: message k goes out at ``wall0 + (log_time_k - log_time_0) / rate``,
        with ``/clock`` every 1/clock_rate s in between: the bag time at that wall time, or
        the last reference stamp played (:func:`clock_source`).  False if the bag had
        nothing to play."""
        rate, clock_rate = self.values["rate"], self.values["clock_rate"]
        ref = self.clock_ref
        sim = self.clock_start
        wall0 = None
        t0 = 0
        next_clock = time.monotonic()
        topics = list(self.pubs) + ([ref] if ref is not None and ref not in self.pubs else [])
        for topic, m in _prefetch(self.bag, topics):
            if not running():
                break
            if wall0 is None:
                wall0, t0 = time.monotonic(), m.log_time
            target = wall0 + (m.log_time - t0) / 1e9 / rate
            while True:
                now = time.monotonic()
                if self.clock_pub is not None and now >= next_clock:
                    clock = Clock()
                    clock.clock = time_msg_from_ns(t0 + int((now - wall0) * rate * 1e9) if ref is None else sim)
                    self.clock_pub.publish(clock)
                    next_clock += 1.0 / clock_rate
                    if next_clock < now:
                        next_clock = now + 1.0 / clock_rate
                if now >= target or not running():
                    break
                wake = target if self.clock_pub is None else min(target, next_clock)
                time.sleep(max(0.0, min(wake - now, 0.05)))
            if topic == ref:
                stamp = cdr_stamp_ns(bytes(m.data))
                if stamp is not None:
                    sim = stamp
            if topic in self.pubs:
                self.pubs[topic].publish(bytes(m.data))
                self.published[topic] += 1
        return wall0 is not None


def _prefetch(bag: bagmod.BagReader, topics, depth: int = PREFETCH_DEPTH):
    """bag.messages() read ahead by a thread (chunk decompression never delays playback)."""
    q: queue.Queue = queue.Queue(maxsize=depth)
    done = object()

    def produce():
        try:
            for item in bag.messages(topics):
                while running():
                    try:
                        q.put(item, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if not running():
                    return
            q.put(done)
        except bagmod.BagError as exc:
            q.put(exc)

    thread = threading.Thread(target=produce, daemon=True, name="bag-reader")
    thread.start()
    # read ahead before the first message goes out (up to 2 s or a full queue)
    deadline = time.monotonic() + 2.0
    while thread.is_alive() and not q.full() and time.monotonic() < deadline:
        time.sleep(0.01)
    while True:
        item = q.get()
        if item is done:
            return
        if isinstance(item, bagmod.BagError):
            raise item
        yield item


def main(args=None) -> int:
    argv = list(sys.argv if args is None else args)
    return run_node(Player, argv, argv=argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""Time bases of received messages: what the recorder logs, what foxglove_bridge shows and
what the player's ``/clock`` follows (docs/conventions.md, "Time bases"; no ROS imports).

Two clocks meet in a scan: the *simulated* clock (``bridge_sim``'s ``/clock`` and the
header stamps of everything stamped in sim time) and the *system* clock (receive times,
DDS source timestamps).  A log time is on one of them:

* ``receive``: when the node received the message, on the node's clock (the system
  clock, or the simulated clock under ``use_sim_time``), as ``ros2 bag record`` logs it;
* ``sim``: the message's own simulated time (:meth:`SimTime.of`): its header stamp
  (``Clock.clock`` for ``/clock``), or, for a type without a stamp, the last ``/clock``
  received (0 before the first, as a ``use_sim_time`` clock reads then; the recorder
  holds such messages until the first ``/clock`` comes);
* ``auto``: ``sim`` when the node runs with ``use_sim_time`` or ``/clock`` has a
  publisher when the first message comes, else ``receive`` (decided once:
  :func:`resolve_log_time`).

A stamp more than :data:`SAME_BASE_TOLERANCE_NS` from the last ``/clock`` (once one has
come) is not on the simulated clock (its publisher does not run on sim time, e.g. a node stamping in wall
time): such a message gets the last ``/clock`` instead, so one bag never mixes clocks.
"""
from __future__ import annotations

import struct

__all__ = ["LOG_TIME_CHOICES", "SAME_BASE_TOLERANCE_NS", "SimTime", "cdr_stamp_ns", "resolve_log_time",
           "same_time_base", "stamp_first"]

#: values of the recorder's ``log_time`` parameter
LOG_TIME_CHOICES = ("auto", "receive", "sim")
#: two times farther apart than this (1 h) are on different clocks: a simulated crossing's
#: stamps lag its /clock by milliseconds, a wall-clock stamp is decades from a sim clock
#: that starts at 0
SAME_BASE_TOLERANCE_NS = 3600 * 1_000_000_000


def stamp_first(definition: str) -> bool:
    """True if a type's first field is a Header or a Time (its stamp at CDR offset 4), from
    its ``ros2msg`` definition text."""
    for line in definition.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        if line.startswith("="):
            return False
        return line.split()[0] in ("std_msgs/Header", "Header", "builtin_interfaces/Time")
    return False


_STAMP_LE, _STAMP_BE = struct.Struct("<iI"), struct.Struct(">iI")


def cdr_stamp_ns(data: bytes) -> int | None:
    """sec/nanosec at the start of a CDR message (after the 4-byte encapsulation), in ns."""
    if len(data) < 12:
        return None
    sec, nsec = (_STAMP_LE if data[1] & 1 else _STAMP_BE).unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec


def same_time_base(a_ns: int, b_ns: int) -> bool:
    """Whether two times (ns) can be on the same clock (within :data:`SAME_BASE_TOLERANCE_NS`)."""
    return abs(int(a_ns) - int(b_ns)) <= SAME_BASE_TOLERANCE_NS


def resolve_log_time(mode: str, use_sim_time: bool, clock_published: bool) -> tuple[str, str]:
    """``receive`` or ``sim`` for a ``log_time`` parameter value, and why (for the log)."""
    if mode != "auto":
        return mode, f"log_time {mode}"
    if use_sim_time:
        return "sim", "auto: use_sim_time"
    if clock_published:
        return "sim", "auto: /clock is published"
    return "receive", "auto: no /clock"


class SimTime:
    """The simulated time of received messages (the ``sim`` rule of the module docstring)."""

    __slots__ = ("clock_ns",)

    def __init__(self) -> None:
        #: the last /clock received (ns), None before the first
        self.clock_ns: int | None = None

    def on_clock(self, clock_ns: int) -> None:
        self.clock_ns = clock_ns

    def of(self, stamp_ns: int | None) -> tuple[int, bool]:
        """(sim time in ns, whether a stamp was refused as not on the simulated clock) of a
        message whose header stamp is ``stamp_ns`` (None for a type without a stamp)."""
        if self.clock_ns is None:           # nothing to judge a stamp by yet
            return (0 if stamp_ns is None else stamp_ns), False
        if stamp_ns is None:
            return self.clock_ns, False
        if -SAME_BASE_TOLERANCE_NS <= stamp_ns - self.clock_ns <= SAME_BASE_TOLERANCE_NS:   # same_time_base
            return stamp_ns, False
        return self.clock_ns, True

"""Small ROS 2 helpers shared by the nodes and the tools (one copy of each).

rclpy and the message packages are imported inside the functions that need them, so the
rclpy-free parts (the bag library, ``vbi-plot`` before it decodes, the install-layout
lookups) can import this module on a machine without ROS.

Time
    :func:`to_seconds` (a ``builtin_interfaces/Time``, or anything with ``sec`` and
    ``nanosec``, -> float s), :func:`time_msg` (float s -> Time, nanoseconds rounded to
    the nearest, carried into ``sec``; :func:`stamp_parts` gives its ``(sec, nanosec)``),
    :func:`time_msg_from_ns` (integer ns -> Time).
Messages
    :func:`float_array`: a ``std_msgs/Float64MultiArray`` with labelled dimensions;
    :func:`message_class`: ``pkg/msg/Type`` (or ``pkg/Type``) -> the Python class;
    :func:`has_message_type`: whether that class is installed;
    :func:`transform_stamped`, :func:`tf_message`: a ``geometry_msgs/TransformStamped``,
    a ``tf2_msgs/TFMessage`` of :class:`vbi_ros.frames.Transform` s.
QoS
    :func:`latched_qos` (reliable, transient local, keep last 1: late subscribers get the
    last message), :func:`stream_qos` (keep last ``depth``, volatile),
    :func:`clock_qos` (what ``/clock`` is published with: reliable, so best-effort
    time sources and reliable recorders both receive it),
    :func:`qos_to_dict` (an rclpy QoSProfile as the rosbag2 ``offered_qos_profiles``
    mapping), :func:`matched_qos` (the QoS that receives from, or replays, every offer).
Install layout (ament)
    :func:`ament_prefixes`, :func:`share_dirs`, :func:`package_file` (a file of the
    vbi_ros package: source checkout first, then the installed share directories),
    :func:`package_executable` (``lib/vbi_ros/<name>`` of an install prefix).
"""
from __future__ import annotations

import functools
import importlib
import math
import os
import sys
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

PACKAGE = "vbi_ros"
_NS_PER_S = 1_000_000_000
#: the largest int64 nanosecond count: rmw's "infinite" duration
_INFINITE_NS = 9_223_372_036_854_775_807

__all__ = [
    "CROSSING_DEPTH", "ament_prefixes", "clock_qos", "float_array", "has_message_type", "latched_qos", "matched_qos",
    "message_class", "package_executable", "package_file", "qos_to_dict", "share_dirs", "stamp_parts",
    "stream_qos", "tf_message", "time_msg", "time_msg_from_ns", "to_seconds", "transform_stamped",
]


@functools.lru_cache(maxsize=None)
def _class(module: str, name: str):
    """A message class, imported on first use (keeps this module importable without ROS)."""
    return getattr(importlib.import_module(module), name)


# ------------------------------------------------------------------------------- time
def to_seconds(stamp) -> float:
    """``sec + 1e-9 nanosec`` of a ``builtin_interfaces/Time`` (s)."""
    return stamp.sec + 1e-9 * stamp.nanosec


def stamp_parts(t: float) -> tuple[int, int]:
    """``(sec, nanosec)`` of ``t`` seconds: ``sec = floor(t)``, ``nanosec`` the rest
    rounded to the nearest nanosecond (a rest that rounds to 1 s is carried)."""
    sec = math.floor(t)
    nsec = int(round((t - sec) * 1e9))
    if nsec >= _NS_PER_S:
        sec, nsec = sec + 1, nsec - _NS_PER_S
    return int(sec), nsec


def time_msg(t: float):
    """``builtin_interfaces/Time`` of ``t`` seconds (:func:`stamp_parts`)."""
    sec, nsec = stamp_parts(t)
    return _class("builtin_interfaces.msg", "Time")(sec=sec, nanosec=nsec)


def time_msg_from_ns(ns: int):
    """``builtin_interfaces/Time`` of ``ns`` integer nanoseconds (negative clamps to 0)."""
    sec, nsec = divmod(max(int(ns), 0), _NS_PER_S)
    return _class("builtin_interfaces.msg", "Time")(sec=sec, nanosec=nsec)


# --------------------------------------------------------------------------- messages
def float_array(values, *labels: str, shape: Sequence[int] | None = None):
    """A ``std_msgs/Float64MultiArray`` of ``values`` (flattened row-major).

    One ``layout.dim`` per label; ``shape`` gives their sizes (default: one dimension of
    ``len(values)``), strides are row-major (``dim[i].stride`` = product of the sizes
    from ``i`` on), as std_msgs/MultiArrayLayout defines them.
    """
    dimension = _class("std_msgs.msg", "MultiArrayDimension")
    data = np.asarray(values, dtype=float).ravel()
    sizes = [int(data.size)] if shape is None else [int(s) for s in shape]
    if len(sizes) != len(labels):
        raise ValueError(f"{len(labels)} labels for a shape of {len(sizes)} dimensions")
    if math.prod(sizes) != data.size:
        raise ValueError(f"shape {tuple(sizes)} does not hold {data.size} values")
    msg = _class("std_msgs.msg", "Float64MultiArray")()
    msg.layout.dim = [dimension(label=label, size=size, stride=math.prod(sizes[i:]))
                      for i, (label, size) in enumerate(zip(labels, sizes))]
    msg.data = data.tolist()
    return msg


def message_class(type_name: str):
    """The Python class of ``pkg/msg/Type`` (``pkg/Type`` means ``pkg/msg/Type``).

    Raises ValueError for a malformed name, ImportError / AttributeError when the type is
    not installed.
    """
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"type name {type_name!r} is not pkg/msg/Type")
    return _class(f"{parts[0]}.{parts[1]}", parts[2])


def has_message_type(type_name: str) -> bool:
    """Whether the Python class (and so the type support) of ``pkg/msg/Type`` is installed."""
    try:
        message_class(type_name)
    except (ImportError, AttributeError, ValueError):
        return False
    return True


def transform_stamped(t, stamp_ns: int):
    """A ``geometry_msgs/msg/TransformStamped`` of a :class:`vbi_ros.frames.Transform`."""
    m = _class("geometry_msgs.msg", "TransformStamped")()
    m.header.stamp = time_msg_from_ns(stamp_ns)
    m.header.frame_id, m.child_frame_id = t.parent, t.child
    tr, rot = m.transform.translation, m.transform.rotation
    tr.x, tr.y, tr.z = t.translation
    rot.x, rot.y, rot.z, rot.w = t.rotation
    return m


def tf_message(transforms, stamp_ns: int):
    """A ``tf2_msgs/msg/TFMessage`` of :class:`vbi_ros.frames.Transform` s, each stamped
    ``stamp_ns`` (needs tf2_msgs: :func:`has_message_type`)."""
    return message_class("tf2_msgs/msg/TFMessage")(transforms=[transform_stamped(t, stamp_ns) for t in transforms])


# -------------------------------------------------------------------------------- QoS
#: keep-last depth of the readers of ``identification/crossing_frequencies`` (the monitor,
#: vbi-scan's listener): two estimates the identifier ends back to back are both kept
CROSSING_DEPTH = 10


def latched_qos(depth: int = 1):
    """Reliable, transient local, keep last ``depth``: a late subscriber gets the last
    ``depth`` messages (``bridge/modal_frequencies``, ``identification/crossing_frequencies``)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def stream_qos(depth: int, reliable: bool = True):
    """Keep last ``depth``, volatile, reliable or best effort: a sensor stream.  A
    best-effort subscription also matches a reliable publisher."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def clock_qos(depth: int = 1000):
    """The QoS ``/clock`` is published with: reliable, volatile, keep last ``depth``.

    rclpy's TimeSource (rclpy/time_source.py) and rclcpp's ``ClockQoS`` subscribe best
    effort, depth 1; a best-effort reader matches a reliable writer, so they receive it,
    and so does a reliable reader (the recorder, a monitoring tool).  rosbag2's player
    publishes with ``ClockQoS`` (best effort), which a reliable reader cannot match."""
    return stream_qos(depth, reliable=True)


def qos_to_dict(qos) -> dict[str, Any]:
    """An rclpy QoSProfile as a rosbag2 ``offered_qos_profiles`` entry (v9 names:
    ``reliability: reliable`` ..., durations ``{sec, nsec}``, infinite = int64 max ns)."""
    from rclpy.duration import Infinite

    from . import bag

    def duration(d) -> dict[str, int]:
        if d is None or d == Infinite or d.nanoseconds >= _INFINITE_NS:
            return dict(bag.INFINITE)
        s, ns = divmod(int(d.nanoseconds), _NS_PER_S)
        return {"sec": s, "nsec": ns}

    raw = {"history": int(qos.history), "depth": int(qos.depth), "reliability": int(qos.reliability),
           "durability": int(qos.durability), "deadline": duration(qos.deadline),
           "lifespan": duration(qos.lifespan), "liveliness": int(qos.liveliness),
           "liveliness_lease_duration": duration(qos.liveliness_lease_duration),
           "avoid_ros_namespace_conventions": bool(qos.avoid_ros_namespace_conventions)}
    return bag.parse_qos_profiles([raw])[0]


def matched_qos(offered: Sequence[Mapping[str, Any]], depth: int):
    """The QoS that receives from every offered profile (``ros2 bag record``'s rule),
    also used to replay them: reliable if every offer is reliable, else best effort;
    transient local if every offer is, else volatile; keep last ``depth``.  No offer:
    reliable and volatile.  ``offered``: rosbag2 mappings (:func:`qos_to_dict`)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    reliable = all(q.get("reliability") == "reliable" for q in offered)
    latched = bool(offered) and all(q.get("durability") == "transient_local" for q in offered)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


# --------------------------------------------------------------------- install layout
def ament_prefixes() -> list[Path]:
    """The install prefixes of ``AMENT_PREFIX_PATH`` (what ``setup.sh`` of a colcon
    workspace sets), in order."""
    return [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]


def share_dirs() -> list[Path]:
    """Where packages' share directories live: ``<prefix>/share`` of every ament prefix,
    then of this Python environment (``sys.prefix``, and its base for a virtualenv)."""
    dirs = [prefix / "share" for prefix in ament_prefixes()]
    dirs.append(Path(sys.prefix) / "share")
    if sys.base_prefix != sys.prefix:
        dirs.append(Path(sys.base_prefix) / "share")
    return dirs


def package_file(*parts: str) -> Path | None:
    """A file of the vbi_ros package, e.g. ``package_file("config", "paper.yaml")``:
    in the source checkout this module runs from, else in ``share/vbi_ros/`` of
    :func:`share_dirs`; None if none has it."""
    candidates = [Path(__file__).resolve().parents[1].joinpath(*parts)]
    candidates += [share / PACKAGE / Path(*parts) for share in share_dirs()]
    return next((c for c in candidates if c.is_file()), None)


def package_executable(name: str) -> Path | None:
    """``<prefix>/lib/vbi_ros/<name>`` of the first ament prefix that has it executable
    (what ``ros2 run vbi_ros <name>`` runs), or None."""
    for prefix in ament_prefixes():
        path = prefix / "lib" / PACKAGE / name
        if path.is_file() and os.access(path, os.X_OK):
            return path
    return None

"""Process start and stop of the vbi_ros nodes: entry points, signals, the one ``main()``.

Entry points
    The console scripts ``bridge_sim``, ``identifier``, ``recorder``, ``player``,
    ``foxglove_bridge`` and ``monitor`` (setup.py) are the functions of the same names
    here; ``python -m <module>`` of a node calls :func:`install` before its own
    imports.  :data:`NODES` maps each executable to its module, for the console scripts,
    ``vbi-scan`` and ``bench/soak.py``.

Signals
    :func:`install` makes SIGINT and SIGTERM set ``STOP["signal"]`` and do nothing else.
    It runs before rclpy, numpy or scipy are imported (this module imports none of them
    at import time), so a signal that arrives during the imports is kept rather than
    raised as a KeyboardInterrupt that an import may swallow.  rclpy is initialised
    without its own signal handlers: the main thread sees :func:`running` turn false,
    leaves its loop and tears the node down itself, with the context still valid
    (docs/design-notes.md, "Nodes and processes").

``main()`` of every node: ``return run_node(NodeClass)``
    1. ``rclpy.init(args)`` without signal handlers; ``faulthandler`` on (a crash in
       native code prints the Python stack).
    2. ``node = NodeClass(**kwargs)``: the node declares and validates its parameters and
       makes its resources.  A :class:`~vbi_ros.params.ParameterError` ends the process
       with exit status 2 and one FATAL log line ``invalid parameter: <name, value,
       allowed range>``; a :class:`NodeFailure` with status 1 and one line
       ``<node>: error: <reason>`` on stderr.  Either way the node it had built so far
       is destroyed before the context is shut down.
    3. ``node.run(executor)`` in the main thread (a ``SingleThreadedExecutor`` holding
       the node): returns at the node's normal end, or soon after :func:`running` turns
       false.  A :class:`NodeFailure` raised there: status 1, the same one line.
    4. Always: ``node.close()`` if the node has one (the context is still valid: the
       recorder takes what is queued and closes its bag), then the executor is shut
       down, the node destroyed and the context shut down.

    Exit status 0 at the normal end and after SIGINT or SIGTERM, however early.  An
    exception raised once the context is shut down from outside is such a stop; any
    other exception is a bug and propagates (traceback, status 1).

``-h`` / ``--help``
    Before any ``--ros-args``: prints the node's usage and its parameters from its schema
    and exits 0 without starting ROS (:func:`print_help`).
"""
from __future__ import annotations

import importlib
import signal
import sys
import time

from ..threads import one_blas_thread

#: ``{"signal": None}`` until SIGINT or SIGTERM arrives, then that signal's number
STOP: dict = {"signal": None}
#: before a publishing node's first message, its publishers' match counts must stay
#: unchanged this long (s): :func:`wait_for_readers`.  A loaded subscriber's process
#: announces its readers one by one; gaps of 0.46 s between them were seen (a 2-core
#: host at load 2-3), so 1 s, paid once per start
SETTLE = 1.0
#: at a publishing node's normal end, the longest wait (s) in all for its reliable
#: readers to acknowledge everything (:func:`wait_acked`): as fast as possible a slow
#: reader is seconds behind when the last message goes
ACK_TIMEOUT = 5.0

#: node executable name -> module (``python -m <module>`` runs the same node); the one
#: table used by the console scripts, ``vbi-scan`` and ``bench/soak.py``
NODES = {
    "bridge_sim": "vbi_ros.nodes.bridge_sim",
    "identifier": "vbi_ros.nodes.identifier",
    "recorder": "vbi_ros.nodes.recorder",
    "player": "vbi_ros.nodes.player",
    "foxglove_bridge": "vbi_ros.nodes.foxglove_bridge",
    "monitor": "vbi_ros.nodes.monitor",
}

#: node executable -> (its parameter schema as "module:attribute", usage, what it does);
#: read by ``--help`` only, so the schemas are imported lazily
HELP = {
    "bridge_sim": ("vbi_ros.scenario:BRIDGE_SIM_SCHEMA", "bridge_sim [--ros-args ...]",
                   "Simulates the vehicle crossing the bridge and publishes its accelerometers "
                   "(vehicle/body/imu, vehicle/axle/imu; two_axle: vehicle/front_axle/imu, "
                   "vehicle/rear_axle/imu), vehicle/odom, bridge/midspan, "
                   "bridge/modal_frequencies and /clock, stamped with simulated time."),
    "identifier": ("vbi_ros.nodes.identifier_schema:IDENTIFIER_NODE_SCHEMA", "identifier [--ros-args ...]",
                   "Identifies the bridge frequencies from the body IMU (signal body), the wheel's contact "
                   "path (signal contact) or the two-axle residual (signal residual, with the axle IMUs; "
                   "sliding FFT) and publishes "
                   "identification/frequencies, identification/spectrum, identification/peaks, "
                   "identification/crossing_frequencies, identification/crossing_peaks and /diagnostics."),
    "recorder": ("vbi_ros.nodes.recorder:RECORDER_SCHEMA", "recorder [--ros-args ...]",
                 "Records topics into a rosbag2-format MCAP bag (serialized messages, no decode)."),
    "player": ("vbi_ros.nodes.player:PLAYER_SCHEMA", "player BAG [--ros-args ...]",
               "Plays a rosbag2 MCAP bag (directory or .mcap) with its original timing."),
    "foxglove_bridge": ("vbi_ros.nodes.foxglove_bridge:FOXGLOVE_BRIDGE_SCHEMA",
                        "foxglove_bridge [--ros-args ...]",
                        "Forwards the scan's topics to a Foxglove WebSocket server (live view in "
                        "the Foxglove app; needs `pip install vbi_ros[foxglove]`)."),
    "monitor": ("vbi_ros.monitoring:MONITOR_SCHEMA", "monitor [--ros-args ...]",
                "Stores every crossing estimate (identification/crossing_frequencies) of the vehicles in "
                "`sources` in an SQLite database, tracks the modes and detects a change of each; publishes "
                "/diagnostics, monitoring/status and monitoring/estimates."),
}

__all__ = ["ACK_TIMEOUT", "NODES", "SETTLE", "STOP", "NodeFailure", "install", "run_node", "running",
           "spin_until_stopped", "wait_acked", "wait_for_readers"]


class NodeFailure(Exception):
    """A run-time failure a node reports in one line and ends with exit status 1 (a
    missing or damaged bag, an output that exists, a write error)."""


def _on_signal(signum, _frame) -> None:
    STOP["signal"] = signum


def install() -> dict:
    """Make SIGINT and SIGTERM set :data:`STOP` (idempotent); returns it.  Also one BLAS
    thread for the process unless the user set one (:mod:`vbi_ros.threads`): this runs
    before numpy is imported."""
    one_blas_thread()
    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    return STOP


def stopped() -> bool:
    """SIGINT or SIGTERM has arrived (after :func:`install`)."""
    return STOP["signal"] is not None


def running() -> bool:
    """No SIGINT/SIGTERM yet and the default context is still valid."""
    import rclpy

    return not stopped() and rclpy.ok()


def spin_until_stopped(executor, timeout_sec: float = 0.1) -> None:
    """Service the executor's callbacks until :func:`running` turns false."""
    while running():
        executor.spin_once(timeout_sec=timeout_sec)


def wait_for_readers(ready, publishers, timeout: float, pause) -> bool:
    """Wait until ``ready()`` (the readers a node was told to wait for are matched), then
    until no publisher in ``publishers`` has changed its subscription count for
    :data:`SETTLE` s: the same readers subscribe to the node's other topics (``/clock``,
    the other streams) one by one as discovery finds them.  ``pause()`` is called between
    looks (spin the executor, or sleep).  All within ``timeout`` s; returns False if
    ``ready()`` did not hold by then (the caller warns and starts anyway), True otherwise
    (also when a stop arrives or the settling runs out of time)."""
    deadline = time.monotonic() + timeout
    while running() and not ready():
        if time.monotonic() > deadline:
            return False
        pause()
    counts, changed = None, time.monotonic()
    while running() and time.monotonic() < deadline:
        now = [pub.get_subscription_count() for pub in publishers]
        if now != counts:
            counts, changed = now, time.monotonic()
        elif time.monotonic() - changed >= SETTLE:
            break
        pause()
    return True


def wait_acked(publishers, timeout: float = ACK_TIMEOUT) -> bool:
    """At a node's normal end: wait until every reliable reader of ``publishers`` has
    acknowledged what was published, at most ``timeout`` s in all (not per publisher: a
    reader that died stays matched until its lease ends, and never acknowledges), and not
    at all once a stop is requested.  True if everything was acknowledged."""
    from rclpy.duration import Duration

    deadline = time.monotonic() + timeout
    for pub in publishers:
        left = deadline - time.monotonic()
        if not running() or left <= 0.0 or not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
            return False
    return True


def _report(name: str, exc: NodeFailure) -> None:
    sys.stderr.write(f"{name}: error: {exc}\n")
    sys.stderr.flush()


def _partial_node(exc: BaseException, node_class):
    """The node whose ``__init__`` raised ``exc`` (the ``self`` of a frame of its
    traceback), or None.  It exists as an rcl node once ``Node.__init__`` has run."""
    tb = exc.__traceback__
    while tb is not None:
        candidate = tb.tb_frame.f_locals.get("self")
        if isinstance(candidate, node_class):
            return candidate
        tb = tb.tb_next
    return None


def _destroy_partial(exc: BaseException, node_class) -> None:
    """Destroy the node a failed ``__init__`` left behind, before the context is shut
    down: as at a normal end, rather than by the garbage collector at interpreter exit,
    after the shutdown (the order in which rclpy and Fast DDS have been seen to hang, see
    docs/design-notes.md)."""
    node = _partial_node(exc, node_class)
    if node is None:
        return
    try:
        node.destroy_node()
    except Exception:   # half-built (Node.__init__ itself failed): nothing to destroy
        pass


def run_node(node_class, args=None, **kwargs) -> int:
    """The ``main()`` of a node (see the module docstring); the process exit status.

    ``node_class`` has a ``NAME`` (the node name, for messages before it exists), takes
    ``kwargs`` and has ``run(executor)``; ``close()`` is optional.
    """
    import faulthandler

    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from ..params import ParameterError

    faulthandler.enable()
    install()  # already done by the entry points; a signal may be pending
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = node_class(**kwargs)
    except ParameterError as exc:
        rclpy.logging.get_logger(node_class.NAME).fatal(f"invalid parameter: {exc}")
        _destroy_partial(exc, node_class)
        rclpy.try_shutdown()
        return 2
    except NodeFailure as exc:
        _report(node_class.NAME, exc)
        _destroy_partial(exc, node_class)
        rclpy.try_shutdown()
        return 1
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    code = 0
    try:
        node.run(executor)
    except NodeFailure as exc:
        _report(node_class.NAME, exc)
        code = 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise
    finally:
        try:
            close = getattr(node, "close", None)
            if close is not None:
                close()
        except NodeFailure as exc:
            _report(node_class.NAME, exc)
            code = 1
        finally:
            executor.shutdown(timeout_sec=0.0)
            node.destroy_node()
            rclpy.try_shutdown()
    return code


def wants_help(argv: list[str]) -> bool:
    """``-h`` or ``--help`` among the node's own arguments (those before ``--ros-args``)."""
    own = argv[:argv.index("--ros-args")] if "--ros-args" in argv else argv
    return any(a in ("-h", "--help") for a in own)


def print_help(name: str, file=None) -> None:
    """Usage and the parameter list of node ``name`` (from its schema)."""
    from ..params import parameter_help

    where, usage, what = HELP[name]
    module, attribute = where.split(":")
    schema = getattr(importlib.import_module(module), attribute)
    print(f"usage: {usage}\n\n{what}\n\n"
          "ROS arguments: --ros-args --params-file FILE, -p NAME:=VALUE, -r FROM:=TO, "
          "-r __ns:=/NAMESPACE, --log-level LEVEL\n"
          f"(the parameter file's '{schema.node_name}:' or '/**/{schema.node_name}:' section)\n\n"
          f"parameters of node '{schema.node_name}':\n{parameter_help(schema)}", file=file or sys.stdout)


def _run(name: str) -> int:
    install()
    if wants_help(sys.argv[1:]):
        print_help(name)
        return 0
    return importlib.import_module(NODES[name]).main()


def bridge_sim() -> int:
    return _run("bridge_sim")


def identifier() -> int:
    return _run("identifier")


def recorder() -> int:
    return _run("recorder")


def player() -> int:
    return _run("player")


def foxglove_bridge() -> int:
    return _run("foxglove_bridge")


def monitor() -> int:
    return _run("monitor")

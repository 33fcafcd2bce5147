"""The scan pipeline as separate ROS 2 processes: start, watch, collect, stop.

:func:`run_scan` is what ``vbi-scan`` runs (the stand-in for ``ros2 launch``, which is
not on PyPI; ``launch/scan.launch.py`` mirrors it).  From one parameter file it starts

1. ``identifier`` (section ``identifier:``), listening to the body IMU,
2. ``recorder`` when a bag directory is given, ``monitor`` (section ``monitor:``) when a
   monitoring database is given (started first; the scan waits until it listens),
3. ``foxglove_bridge`` when asked for (the live view),
4. ``bridge_sim`` (section ``bridge_sim:``), told to wait for those subscribers,

(every node but the simulator with ``use_sim_time``: :mod:`vbi_ros.nodes.scan_processes`),

waits until the simulator has finished its passes and the identifier has published every
pass's estimate on ``identification/crossing_frequencies`` (at most
:data:`~vbi_ros.nodes.scan_processes.RESULT_WAIT` after the simulator exits), stops the rest (SIGINT,
then SIGTERM, then SIGKILL) and returns a :class:`ScanResult`: the true bridge
frequencies (``bridge/modal_frequencies``, ground truth the identifier never sees), the
identified ones, exit codes, CPU seconds and the identifier's last diagnostics.  With a
monitor, every crossing it stores is logged as it comes (the database growing, each mode's
level).  With ``damage_at_pass`` K the simulator starts on the healthy bridge and a
parameter client (:class:`DamageSwitch`) sets the file's ``bridge.damage.*`` zones during
pass K, so that the simulator applies them from pass K+1.

Executables are taken from the ROS install layout when an ament prefix has
``lib/vbi_ros/<name>`` (what ``ros2 run vbi_ros <name>`` runs after sourcing
``install/setup.sh``), otherwise run as ``python -m <module>`` (:data:`NODES`).
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..ros_glue import CROSSING_DEPTH, latched_qos, package_executable
from .launcher import NODES
from .scan_processes import RESULT_WAIT, scan_processes

__all__ = ["CHILD_CPU_SECONDS", "DamageSwitch", "PipelineListener", "ScanResult", "configured_passes", "executable",
           "poll_child", "run_scan", "stop_child"]


def executable(name: str) -> list[str]:
    """Command for one of the package's executables (install layout first)."""
    path = package_executable(name)
    return [str(path)] if path is not None else [sys.executable, "-m", NODES[name]]


@dataclass
class ScanResult:
    true_frequencies: list[float] = field(default_factory=list)
    identified: list[float] = field(default_factory=list)
    exit_codes: dict[str, int] = field(default_factory=dict)
    #: CPU time (user + system, s) of each process
    cpu_seconds: dict[str, float] = field(default_factory=dict)
    #: the identifier's last /diagnostics key-values (samples received, gaps, ...)
    identifier_diagnostics: dict[str, str] = field(default_factory=dict)
    #: with a monitor: crossings in its database and the last status of each mode
    monitor_crossings: int = 0
    monitor_statuses: list[str] = field(default_factory=list)
    #: with damage_at_pass: the bridge's frequencies before the switch, the pass during
    #: which the zones were set, and bridge_sim's answer (None: never sent)
    healthy_frequencies: list[float] = field(default_factory=list)
    damage_set_in_pass: int | None = None
    damage_result: str | None = None
    #: the run was cut short by ``stopped()`` (vbi-scan: SIGINT or SIGTERM)
    interrupted: bool = False


class PipelineListener:
    """In-process subscriber (its own spinning thread, on the default context and the
    environment's ROS_DOMAIN_ID) collecting what a scan produces: ``truth`` (the
    simulator's bridge/modal_frequencies), ``crossings`` (every
    identification/crossing_frequencies) and ``diagnostics`` (the identifier's last
    /diagnostics values).  Also used by bench/soak.py."""

    def __init__(self, namespace: str = "/", setup=None):
        """``setup(listener)``, if given, adds to the node before it spins (its result is
        ``self.extra``)."""
        import rclpy
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions
        from std_msgs.msg import Float64MultiArray

        self.rclpy = rclpy
        # no rclpy signal handlers: the caller decides what SIGINT and SIGTERM do (rclpy's
        # would shut this context down and leave the scan's wait loops running)
        rclpy.init(args=None, signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node("vbi_scan_listener", namespace=namespace)
        latched = latched_qos()
        self.truth: list[float] = []
        self.crossings: list[list[float]] = []
        self.truth_history: list[list[float]] = []
        self.node.create_subscription(Float64MultiArray, "bridge/modal_frequencies", self._on_truth, latched)
        self.node.create_subscription(Float64MultiArray, "identification/crossing_frequencies",
                                      lambda m: self.crossings.append(list(m.data)), latched_qos(CROSSING_DEPTH))
        from diagnostic_msgs.msg import DiagnosticArray

        self.diagnostics: dict[str, str] = {}
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.extra = setup(self) if setup is not None else None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on_truth(self, msg) -> None:
        self.truth = list(msg.data)
        self.truth_history.append(self.truth)

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            if status.name.startswith("identifier"):
                self.diagnostics = {kv.key: kv.value for kv in status.values}

    def _spin(self):
        from rclpy.executors import SingleThreadedExecutor

        ex = SingleThreadedExecutor()
        ex.add_node(self.node)
        while not self._stop.is_set() and self.rclpy.ok():
            ex.spin_once(timeout_sec=0.05)

    def close(self):
        self._stop.set()
        self._thread.join(timeout=2)
        self.node.destroy_node()
        self.rclpy.try_shutdown()


class DamageSwitch:
    """Sets ``bridge.damage.*`` of the simulator during pass ``at_pass`` (1-based), in one
    ``set_parameters_atomically`` request, so that it applies them from the next pass.

    The pass is counted from ``vehicle/odom``: the wheel-centre position restarts from
    ``vehicle.start_position`` at every pass.  Runs in the listener's spinning thread
    (subscription and parameter client on its node).  ``result``: None until bridge_sim
    answered, then ``"ok"`` or the reason it refused."""

    def __init__(self, listener: PipelineListener, zones: dict, at_pass: int, log=print):
        from nav_msgs.msg import Odometry
        from rclpy.parameter import Parameter
        from rclpy.parameter_client import AsyncParameterClient

        from ..ros_glue import stream_qos

        self.at_pass, self.log = at_pass, log
        self.parameters = [Parameter(name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in values])
                           for name, values in zones.items()]
        self.client = AsyncParameterClient(listener.node, "bridge_sim")
        self.pass_index = 0
        self.sent_in_pass: int | None = None
        self.result: str | None = None
        self._last_x: float | None = None
        listener.node.create_subscription(Odometry, "vehicle/odom", self._on_odom, stream_qos(100))

    def _on_odom(self, msg) -> None:
        x = msg.pose.pose.position.x
        if self._last_x is None or x < self._last_x:
            self.pass_index += 1
        self._last_x = x
        if self.pass_index >= self.at_pass and self.sent_in_pass is None and self.client.services_are_ready():
            self.sent_in_pass = self.pass_index
            self.client.set_parameters_atomically(self.parameters).add_done_callback(self._done)

    def _done(self, future) -> None:
        try:
            answer = future.result().result
            self.result = "ok" if answer.successful else (answer.reason or "refused")
        except Exception as exc:    # noqa: BLE001  (a failed service call: report it, never raise here)
            self.result = f"no answer: {exc}"
        self.log(f"vbi-scan: damage zones sent to bridge_sim during pass {self.sent_in_pass}: "
                 + ("applied from the next pass" if self.result == "ok" else f"refused: {self.result}"))


#: CPU seconds (user + system) of each finished child, by pid (filled by poll_child)
CHILD_CPU_SECONDS: dict[int, float] = {}


def poll_child(proc: subprocess.Popen) -> int | None:
    """``proc.poll()`` that also keeps the child's CPU time (``os.wait4`` rusage)."""
    if proc.returncode is None:
        try:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
        except ChildProcessError:
            return proc.poll()
        if pid:
            CHILD_CPU_SECONDS[proc.pid] = usage.ru_utime + usage.ru_stime
            proc.returncode = os.waitstatus_to_exitcode(status)
    return proc.returncode


def _wait(proc: subprocess.Popen, timeout: float) -> int | None:
    end = time.monotonic() + timeout
    while poll_child(proc) is None and time.monotonic() < end:
        time.sleep(0.02)
    return proc.returncode


def stop_child(proc: subprocess.Popen, timeout: float = 10.0) -> int:
    """SIGINT, then SIGTERM, then SIGKILL; the exit code."""
    for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
        if poll_child(proc) is not None:
            break
        proc.send_signal(sig)
        _wait(proc, wait)
    return proc.returncode


def monitor_state(database: str | Path) -> tuple[int, list[str]]:
    """Crossings stored in a monitoring database and the last status line of each mode
    ((0, []) while it does not exist yet)."""
    from ..monitoring import LEVEL_NAMES, MonitoringStore, StoreError

    try:
        with MonitoringStore(database, read_only=True) as store:
            rows = store.query("SELECT mode, level, message FROM mode_status WHERE crossing = "
                               "(SELECT MAX(crossing) FROM mode_status) ORDER BY mode")
            return store.counts()["crossings"], [f"mode {m}: {LEVEL_NAMES[lv]} {msg}" for m, lv, msg in rows]
    except StoreError:
        return 0, []


def monitor_progress(database: str | Path) -> tuple[int, str]:
    """Crossings stored in a monitoring database and one line on its last: each mode's
    level and shift, e.g. ``"mode 1 ERROR -3.94 %, mode 2 OK +0.01 %"``."""
    from ..monitoring import LEVEL_NAMES, MonitoringStore, StoreError

    try:
        with MonitoringStore(database, read_only=True) as store:
            rows = store.query("SELECT mode, level, shift FROM mode_status WHERE crossing = "
                               "(SELECT MAX(crossing) FROM mode_status) ORDER BY mode")
            count = store.counts()["crossings"]
    except StoreError:
        return 0, ""
    return count, ", ".join(f"mode {m} {LEVEL_NAMES[lv]}" + ("" if shift is None else f" {100 * shift:+.2f} %")
                            for m, lv, shift in rows)


def configured_passes(config: str) -> int:
    """``simulation.passes`` of a parameter file's bridge_sim section (1 if the file is
    refused: bridge_sim then reports why and exits)."""
    from ..params import ParameterError, load_parameter_file
    from ..scenario import BRIDGE_SIM_SCHEMA

    try:
        return int(load_parameter_file(config, BRIDGE_SIM_SCHEMA)["simulation.passes"])
    except (ParameterError, OSError):
        return 1


def run_scan(config: str, *, record: str | None = None, foxglove: bool = False, timeout: float = 600.0,
             ros_args=(), namespace: str = "/", passes: int | None = None, real_time_factor: float | None = None,
             monitor: str | None = None, damage_at_pass: int | None = None, damage_zones: dict | None = None,
             log=print, stopped=lambda: False) -> ScanResult:
    """Start the scan's processes, wait for the result, stop them; the collected result.

    ``damage_at_pass`` K with ``damage_zones`` (``{"bridge.damage.start": [...], ...}``):
    the simulator starts on the healthy bridge and gets the zones during pass K.
    ``stopped()`` true (looked at every 0.05-0.1 s): stop waiting, stop the processes and
    return what was collected, with ``interrupted`` set."""
    cfg = str(Path(config).resolve())
    extra = list(ros_args)
    ns_args = [] if namespace in ("", "/") else ["-r", f"__ns:={namespace}"]
    setup = (lambda lis: DamageSwitch(lis, damage_zones, damage_at_pass, log)) if damage_at_pass else None
    listener = PipelineListener(namespace if namespace else "/", setup)
    switch = listener.extra
    procs: dict[str, subprocess.Popen] = {}
    result = ScanResult()
    stored = 0

    def wait_until(done, seconds: float, step: float) -> None:
        """Until ``done()``, ``seconds`` have passed or ``stopped()``."""
        end = time.monotonic() + seconds
        while not done() and time.monotonic() < end and not stopped():
            time.sleep(step)

    def show_monitor() -> None:
        nonlocal stored
        count, line = monitor_progress(monitor)
        if count > stored:
            stored = count
            log(f"monitor: {count} crossings in {monitor}; {line or 'no mode yet'}")

    try:
        if monitor:
            monitor = str(Path(monitor).resolve())
        for spec in scan_processes(record, foxglove=foxglove, passes=passes, real_time_factor=real_time_factor,
                                   monitor=monitor, namespace=namespace, healthy_start=switch is not None):
            procs[spec.executable] = subprocess.Popen(
                executable(spec.executable) + spec.ros_arguments(cfg) + ns_args + extra)
            if spec.executable == "monitor":     # it must listen before the first crossing ends
                topic = namespace.rstrip("/") + "/identification/crossing_frequencies"
                wait_until(lambda: (listener.node.count_subscribers(topic) >= 2
                                    or poll_child(procs["monitor"]) is not None), 60.0, 0.05)
            if stopped():
                break
        deadline = time.monotonic() + timeout
        sim = procs.get("bridge_sim")
        while sim is not None and poll_child(sim) is None and time.monotonic() < deadline and not stopped():
            if any(poll_child(p) not in (None, 0) for n, p in procs.items() if n != "bridge_sim"):
                break
            if monitor:
                show_monitor()
            time.sleep(0.1)
        if stopped():
            log("vbi-scan: interrupted; stopping the nodes")
        elif poll_child(sim) is None:
            log("vbi-scan: simulator did not finish in time; stopping")
        elif sim.returncode == 0:
            # the identifier closes a crossing when the wheel leaves the bridge or the
            # stream stops, and may still be working through the last pass's samples:
            # wait for the estimate of every pass (a loaded machine may take seconds)
            expected = passes if passes is not None else configured_passes(cfg)
            wait_until(lambda: len(listener.crossings) >= expected or poll_child(procs["identifier"]) is not None,
                       RESULT_WAIT, 0.05)
            wait_until(lambda: False, 1.2, 0.05)     # one more diagnostics period after the crossing
            if monitor:                              # the monitor stores what the listener saw
                wait_until(lambda: (monitor_state(monitor)[0] >= len(listener.crossings)
                                    or poll_child(procs["monitor"]) is not None), RESULT_WAIT, 0.1)
                show_monitor()
        result.interrupted = stopped()
        result.true_frequencies = list(listener.truth)
        if switch is not None:
            result.healthy_frequencies = list(listener.truth_history[0]) if listener.truth_history else []
            result.damage_set_in_pass, result.damage_result = switch.sent_in_pass, switch.result
        result.identified = list(listener.crossings[-1]) if listener.crossings else []
        result.identifier_diagnostics = dict(listener.diagnostics)
    finally:
        # the simulator first (if still running), then the others in reverse start order
        for name in ["bridge_sim"] + [n for n in reversed(procs) if n != "bridge_sim"]:
            if name in procs:
                result.exit_codes[name] = stop_child(procs[name])
                result.cpu_seconds[name] = CHILD_CPU_SECONDS.get(procs[name].pid, float("nan"))
        listener.close()
    if monitor:
        result.monitor_crossings, result.monitor_statuses = monitor_state(monitor)
    return result

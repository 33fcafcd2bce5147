"""Helpers for cross-process ROS 2 tests (reusable by every node test).

* :func:`claim_domain_id` - a ``ROS_DOMAIN_ID`` in 1..100 that no other test run on this
  machine holds, a new one at every call (derived from the pid, collisions resolved with
  ``flock`` lock files, so a killed run never leaves a stale claim).
* :data:`UDP_ONLY` - the environment of processes a test SIGKILLs.
* :func:`ros_env` - the environment for child processes: that domain id,
  ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, unbuffered Python output.
* :func:`start_process` / :func:`start_node_module` - start a node as a separate process,
  stdout/stderr to files (a full pipe can never block the child).
* :func:`stop_process` - SIGINT (or another signal), wait, assert exit code 0 and no
  Python traceback in stderr.
* :func:`spin_until` - spin an executor until a predicate holds or a timeout expires.
* :func:`processes_with` - the processes whose environment holds a marker (what a
  test's process left running, children included).
* :func:`default_sigint` / :func:`signal_when` - start a tool with SIGINT at its default
  and signal it at a chosen moment (the interruption tests of the command-line tools).
"""
from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping, Sequence

LOCK_DIR = Path(tempfile.gettempdir()) / "vbi_ros_test_domains"
_claimed: dict[int, int] = {}   # domain id -> open lock fd (held for the process lifetime)


def claim_domain_id() -> int:
    """A ROS_DOMAIN_ID in 1..100 that no live claimant holds and this process has not
    used before (every call a new one: a module, or a test, never inherits a domain in
    which an earlier test SIGKILLed a node, see :data:`UDP_ONLY`)."""
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    start = os.getpid() % 100
    for i in range(100):
        domain = (start + i) % 100 + 1
        if domain in _claimed:
            continue
        fd = os.open(LOCK_DIR / f"{domain}.lock", os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        _claimed[domain] = fd
        return domain
    raise RuntimeError("no free ROS_DOMAIN_ID in 1..100")


#: for the processes of a test that SIGKILLs ROS nodes: after a SIGKILL, Fast DDS's
#: shared-memory transport (its default on one host) can leave the next participants of
#: that domain without data for seconds (Fast-DDS issues #5469, #5053, #2811); measured
#: here: 3 SIGKILLed participants before the live monitoring scan delayed its first
#: crossing estimate by 0.36-0.86 s in 2 runs of 6, never in 24 runs without them or
#: with them on UDP, and that test failed in CI with one crossing lost
UDP_ONLY = {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}


def ros_env(domain_id: int | None = None, extra: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment for ROS child processes (and for this process, see :func:`apply_env`)."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(claim_domain_id() if domain_id is None else domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_STATIC_PEERS", None)
    env.pop("ROS_LOCALHOST_ONLY", None)      # deprecated; conflicts with the range setting
    env["PYTHONUNBUFFERED"] = "1"
    env["RCUTILS_LOGGING_BUFFERED_STREAM"] = "0"
    env["RCUTILS_COLORIZED_OUTPUT"] = "0"
    repo = str(Path(__file__).resolve().parents[1])
    env["PYTHONPATH"] = repo + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    if extra:
        env.update(extra)
    return env


def apply_env(env: Mapping[str, str]) -> None:
    """Put the ROS variables of ``env`` into this process (before ``rclpy.init``)."""
    for key in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE"):
        os.environ[key] = env[key]
    os.environ.pop("ROS_LOCALHOST_ONLY", None)
    os.environ.pop("ROS_STATIC_PEERS", None)


@dataclass
class Process:
    popen: subprocess.Popen
    stdout_path: Path
    stderr_path: Path
    args: Sequence[str]

    def output(self) -> tuple[str, str]:
        return (self.stdout_path.read_text(errors="replace"),
                self.stderr_path.read_text(errors="replace"))

    def alive(self) -> bool:
        return self.popen.poll() is None


def start_process(args: Sequence[str], env: Mapping[str, str], log_dir: Path | str) -> Process:
    log_dir = Path(log_dir)
    log_dir.mkdir(parents=True, exist_ok=True)
    stem = Path(args[0]).name + f"-{time.monotonic_ns()}"
    out = log_dir / f"{stem}.out"
    err = log_dir / f"{stem}.err"
    with open(out, "wb") as fo, open(err, "wb") as fe:
        popen = subprocess.Popen(list(args), env=dict(env), stdout=fo, stderr=fe,
                                 stdin=subprocess.DEVNULL, start_new_session=True)
    return Process(popen, out, err, list(args))


def start_node_module(module: str, params: Mapping[str, object] | None, env: Mapping[str, str],
                      log_dir: Path | str, ros_args: Sequence[str] = ()) -> Process:
    """``python -m module --ros-args -p k:=v ...`` as a separate process."""
    args = [sys.executable, "-m", module, "--ros-args"]
    for key, value in (params or {}).items():
        args += ["-p", f"{key}:={_ros_value(value)}"]
    args += list(ros_args)
    return start_process(args, env, log_dir)


def _ros_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(_ros_value(v) for v in value) + "]"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def wait_exit(proc: Process, timeout: float) -> int:
    try:
        return proc.popen.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        kill(proc)
        raise AssertionError(f"{proc.args} did not exit within {timeout} s; "
                             f"stderr:\n{proc.output()[1]}") from None


def kill(proc: Process) -> None:
    """Last resort: SIGKILL the process (only this one, by pid) and reap it."""
    if proc.alive():
        proc.popen.send_signal(signal.SIGKILL)
        proc.popen.wait(timeout=10)


def stop_process(proc: Process, sig: int = signal.SIGINT, timeout: float = 10.0) -> tuple[str, str]:
    """Send ``sig``, wait; assert a clean exit (code 0, no traceback).  Returns (out, err)."""
    assert proc.alive(), f"process exited early with {proc.popen.returncode}:\n{proc.output()[1]}"
    proc.popen.send_signal(sig)
    code = wait_exit(proc, timeout)
    out, err = proc.output()
    assert code == 0, f"exit code {code} after {signal.Signals(sig).name}; stderr:\n{err}"
    assert "Traceback" not in err and "Traceback" not in out, f"traceback in output:\n{err}\n{out}"
    return out, err


def spin_until(executor, predicate: Callable[[], bool], timeout: float, step: float = 0.02) -> bool:
    """Spin ``executor`` until ``predicate()`` is true (returns True) or ``timeout`` s pass."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=step)
    return predicate()


class Recorder:
    """A subscription that keeps every message with its receipt time (``time.monotonic``)."""

    def __init__(self, node, msg_type, topic: str, qos=10):
        self.msgs: list = []
        self.received: list[float] = []
        self.topic = topic
        self.sub = node.create_subscription(msg_type, topic, self._callback, qos)

    def _callback(self, msg) -> None:
        self.received.append(time.monotonic())
        self.msgs.append(msg)

    def __len__(self) -> int:
        return len(self.msgs)


def stamp_ns(stamp) -> int:
    """A builtin_interfaces/Time as integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def processes_with(marker: str) -> list[int]:
    """The pids of the processes whose environment holds ``marker`` (Linux /proc)."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/environ", "rb") as f:
                    if marker.encode() in f.read():
                        found.append(int(entry))
            except OSError:
                pass
    return found


def default_sigint() -> None:
    """``preexec_fn`` of a child that must see SIGINT: a suite started in the background of
    a non-interactive shell inherits it ignored, and so would every child."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def signal_when(args: Sequence[str], ready: Callable[[], bool], sig: int, *, delay: float = 0.0,
                timeout: float = 120.0) -> tuple[int, str]:
    """Start ``args`` (SIGINT at its default), wait until ``ready()`` (at most ``timeout``),
    then ``delay`` s, send ``sig``; (exit status, stderr).  Killed on the way out if it is
    still running."""
    proc = subprocess.Popen(list(args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=default_sigint)
    try:
        deadline = time.monotonic() + timeout
        while not ready() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert ready(), proc.communicate()[1][-3000:]
        time.sleep(delay)
        proc.send_signal(sig)
        return proc.wait(timeout=60), proc.communicate()[1]
    finally:
        if proc.poll() is None:
            proc.kill()


def wait_for_output(proc: Process, text: str, timeout: float, step: float = 0.05) -> bool:
    """Wait until ``text`` appears in the process's stdout or stderr (or it exits)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        out, err = proc.output()
        if text in out or text in err:
            return True
        if not proc.alive():
            return False
        time.sleep(step)
    return False


def fast_executor(context):
    """rclpy's C++ EventsExecutor when there is one, else a SingleThreadedExecutor.

    A subscriber that must receive every 1 kHz sample through the default queue depth
    of 10 cannot afford the Python executor's ~0.2 ms per message on a loaded machine
    (measured here: 85-100 % of the samples arrive; with the EventsExecutor all)."""
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:                       # pragma: no cover - older rclpy
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor(context=context)
    return EventsExecutor(context=context)


@contextmanager
def ros_test_node(name: str, env: Mapping[str, str], executor_factory=None):
    """``(node, executor)`` in a private rclpy context on ``env``'s ROS_DOMAIN_ID;
    torn down on exit.  ``executor_factory(context)`` defaults to a SingleThreadedExecutor."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
    node = rclpy.create_node(name, context=ctx)
    executor = (executor_factory or (lambda c: SingleThreadedExecutor(context=c)))(ctx)
    executor.add_node(node)
    try:
        yield node, executor
    finally:
        executor.shutdown()
        node.destroy_node()
        ctx.try_shutdown()


def reap(procs) -> None:
    """After a test: SIGINT what is still running, kill what does not stop in 10 s."""
    for p in procs:
        if p is not None and p.alive():
            p.popen.send_signal(signal.SIGINT)
            try:
                p.popen.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.popen.kill()
                p.popen.wait(timeout=10)

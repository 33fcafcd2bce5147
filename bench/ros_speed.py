#!/usr/bin/env python3
"""CPU cost of the ROS pipeline, and rclpy's own floor (a benchmark, not a test: prints tables).

Runs, interleaved and repeated (``--repeats``) in one session on this machine:

``pipeline``
    vbi-scan's processes (:func:`vbi_ros.nodes.pipeline.run_scan`: identifier, recorder,
    bridge_sim) on config/paper.yaml, one crossing, at real-time factor 1 and 0.
``floor``
    The same process shape with nothing done with the messages: a publisher of the
    simulator's topics, types, QoS (reliable, keep last ``SENSOR_DEPTH``) and rates (4 topics at
    1 kHz, odometry at 100 Hz), pre-serialized bytes, paced by the simulator's own
    sleep-and-spin loop; a subscriber to the identifier's two topics and one to the
    recorder's five, raw, on simulated time as the nodes are (rclpy's TimeSource
    subscribes /clock), doing nothing with what they take.  Two subscriber styles:
    ``callback`` (rclpy's executor, one callback per message: what rclpy costs as
    written in its tutorials) and ``batched`` (:func:`vbi_ros.nodes.wire.spin_batched`
    and bulk takes, the style the nodes use).
``floor pair``
    The minimal case, measured the same way: one publisher of the body IMU alone (1 kHz,
    paced the same way) and one raw subscriber of it (reported as ``identifier``), not
    on simulated time; both subscriber styles.
``--baseline DIR``
    Also the pipeline of another checkout (e.g. ``git archive <commit> | tar -x -C DIR``),
    its nodes run from DIR (``PYTHONPATH``): before/after in the same session.

CPU share = CPU time of the process (all its threads, ``/proc/<pid>/task/*/schedstat``)
during the stream window / the window's wall time (also: its main thread alone, the
thread that runs the node's Python, and the main thread's wait for a core, the
``schedstat`` run delay: what the machine's other load took from it); window = first to last body-IMU
sample (pipeline: their publish times in the recorder's bag, DDS source timestamps on the
system clock, since the bag's log times are simulated time; floor: the publisher's first
and last publication).  Start-up and shutdown are outside it.  Achieved real-time
factor = simulated time of the crossing / window.  Losses = samples published minus
samples the identifier accounted for (its /diagnostics) and minus samples in the bag.

``bridge_sim`` per sample without the physics: its CPU per sample minus
``VbiStepper.advance``'s, timed in this process on the same configuration.

Usage: python bench/ros_speed.py [--repeats 3] [--baseline DIR] [--skip-rtf0 | --only-rtf0]
"""
from __future__ import annotations

import argparse
import contextlib
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

PAPER = ROOT / "config" / "paper.yaml"
#: the floor's publication: sensor period, duration, odometry every this many samples
FLOOR_DT, FLOOR_SAMPLES, FLOOR_ODOM_EVERY = 0.001, 6001, 10
IDENTIFIER_TOPICS = ("vehicle/body/imu", "vehicle/odom")
RECORDER_TOPICS = ("/clock", "vehicle/body/imu", "vehicle/axle/imu", "bridge/midspan", "vehicle/odom")
ROLES = ("bridge_sim", "identifier", "recorder")


# ----------------------------------------------------------------------- CPU sampling
def _cpu_ns(pid: int) -> tuple[int, int, int] | None:
    """CPU time (ns) of every live thread of ``pid``, of its main thread, and the main
    thread's run delay (ns waiting for a core while runnable)."""
    total = main = delay = 0
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return None
    for tid in tasks:
        try:
            with open(f"/proc/{pid}/task/{tid}/schedstat") as f:
                fields = f.read().split()
            total += int(fields[0])
            if tid == str(pid):
                main, delay = int(fields[0]), int(fields[1])
        except (OSError, ValueError, IndexError):
            pass
    return total, main, delay


class CpuSampler:
    """Samples the CPU time of named processes every ``period`` s (wall clock
    ``time.time_ns``, the clock of DDS receive timestamps); :meth:`share` interpolates it
    over a window."""

    def __init__(self, find, period: float = 0.02):
        self._find = find                       # () -> {name: pid}
        self.samples: dict[str, list[tuple[int, int]]] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(period,), daemon=True)
        self._thread.start()

    def _run(self, period: float) -> None:
        while not self._stop.is_set():
            now = time.time_ns()
            for name, pid in self._find().items():
                cpu = _cpu_ns(pid)
                if cpu is not None:
                    self.samples.setdefault(name, []).append((now, cpu))
            time.sleep(period)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()

    def cpu_between(self, name: str, t0: int, t1: int, field: int = 0) -> float:
        """CPU seconds of ``name`` between wall times ``t0`` and ``t1`` (ns); ``field`` 1:
        of its main thread, 2: the main thread's run delay."""
        return (self._at(name, t1, field) - self._at(name, t0, field)) * 1e-9

    def cpu_at(self, name: str, t: int) -> float:
        """CPU seconds of ``name`` from its start to wall time ``t`` (ns)."""
        return self._at(name, t) * 1e-9

    def _at(self, name: str, t: int, field: int = 0) -> float:
        s = self.samples.get(name, [])
        for (ta, ca), (tb, cb) in zip(s, s[1:]):
            if ta <= t <= tb:
                return ca[field] + (cb[field] - ca[field]) * (t - ta) / max(tb - ta, 1)
        return float("nan")

    def share(self, name: str, t0: int, t1: int, field: int = 0) -> float:
        return self.cpu_between(name, t0, t1, field) / ((t1 - t0) * 1e-9)


def _children() -> dict[str, int]:
    """Node processes that are children of this process, by node name."""
    me = str(os.getpid())
    found = {}
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open(f"/proc/{pid}/stat") as f:
                ppid = f.read().rsplit(")", 1)[1].split()[1]
            if ppid != me:
                continue
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                cmd = f.read().replace(b"\0", b" ").decode(errors="replace")
        except (OSError, IndexError):
            continue
        m = re.search(r"vbi_ros\.nodes\.(\w+)|--role (\w+)", cmd)
        if m:
            found[m.group(1) or m.group(2)] = int(pid)
    return found


@contextlib.contextmanager
def _quiet(path: Path):
    """Send this process's stdout/stderr (and its children's) to ``path``."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with open(path, "ab") as f:
        os.dup2(f.fileno(), 1)
        os.dup2(f.fileno(), 2)
    try:
        yield
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        os.close(saved[0])
        os.close(saved[1])


# --------------------------------------------------------------------------- pipeline
def run_pipeline(rtf: float, tmp: Path, baseline: str | None = None) -> dict:
    """One crossing of vbi-scan's processes; CPU shares over the stream window."""
    from vbi_ros.bag import BagReader
    from vbi_ros.nodes.pipeline import run_scan

    bag = tmp / f"bag_{time.monotonic_ns()}"
    log = tmp / "pipeline.log"
    log.write_bytes(b"")
    old_path, old_cwd = os.environ.get("PYTHONPATH"), os.getcwd()
    if baseline:        # ``python -m`` puts the working directory first on sys.path
        os.environ["PYTHONPATH"] = baseline
        os.chdir(baseline)
    sampler = CpuSampler(_children)
    try:
        with _quiet(log):
            res = run_scan(str(PAPER), record=str(bag), real_time_factor=rtf, log=lambda *a: None)
    finally:
        sampler.stop()
        os.chdir(old_cwd)
        if baseline:
            if old_path is None:
                os.environ.pop("PYTHONPATH", None)
            else:
                os.environ["PYTHONPATH"] = old_path
    reader = BagReader(bag)
    times = [m.publish_time for _topic, m in reader.messages(["/vehicle/body/imu"])]
    recorded, span = {}, {}          # span: first and last log time of each topic
    for topic, m in reader.messages(["/" + t.lstrip("/") for t in RECORDER_TOPICS]):
        recorded[topic] = recorded.get(topic, 0) + 1
        first, last = span.get(topic, (m.log_time, m.log_time))
        span[topic] = (min(first, m.log_time), max(last, m.log_time))
    text = log.read_text(errors="replace")
    published = [int(n) for n in re.findall(r"pass \d+ done: (\d+) samples published", text)]
    n = published[-1] if published else float("nan")
    d = res.identifier_diagnostics
    got = sum(int(d.get(k, 0)) for k in ("samples_received", "off_bridge", "wrong_frame", "malformed"))
    t0, t1 = min(times), max(times)
    wall = (t1 - t0) * 1e-9
    expected_rec = 4 * n + (n + FLOOR_ODOM_EVERY - 1) // FLOOR_ODOM_EVERY if published else float("nan")
    return {
        "wall": wall, "rtf": (len(times) - 1) * FLOOR_DT / wall if len(times) > 1 else float("nan"),
        "published": n, "identifier_got": got, "imu_recorded": len(times),
        "recorded": sum(recorded.values()), "expected_recorded": expected_rec,
        # a short topic: its count and where its recording starts and ends against the whole
        # bag's (ms of log time), so a late subscription tells from a drop in the stream
        "short_topics": {k: (v, round(1e-6 * (span[k][0] - min(a for a, _ in span.values())), 1),
                             round(1e-6 * (max(b for _, b in span.values()) - span[k][1]), 1))
                         for k, v in recorded.items()
                         if v != (n if k != "/vehicle/odom" else (n + FLOOR_ODOM_EVERY - 1) // FLOOR_ODOM_EVERY)},
        "cpu": {r: sampler.share(r, t0, t1) for r in ROLES},
        "main": {r: sampler.share(r, t0, t1, 1) for r in ROLES},
        "waited": {r: sampler.share(r, t0, t1, 2) for r in ROLES},
        "startup_s": {r: sampler.cpu_at(r, t0) for r in ROLES},
        "total_s": {r: res.cpu_seconds.get(r, float("nan")) for r in ROLES},
        "exit": res.exit_codes, "identified": res.identified,
    }


# ------------------------------------------------------------------------------ floor
def floor_publisher(rtf: float, subscribers: int, group: int = 0, pair: bool = False) -> int:
    """The floor's publisher process: the simulator's topics, QoS and pacing, nothing else
    (``pair``: the body IMU only)."""
    import rclpy
    from geometry_msgs.msg import Vector3Stamped
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu

    from vbi_ros.nodes.bridge_sim import CATCH_UP, SENSOR_DEPTH, release_group, wait_for_release
    from vbi_ros.nodes.launcher import wait_acked, wait_for_readers
    from vbi_ros.ros_glue import clock_qos, stream_qos

    rclpy.init()
    node = rclpy.create_node("floor_publisher")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    qos = stream_qos(SENSOR_DEPTH, reliable=True)
    imu = Imu()
    imu.header.frame_id = "vehicle_body"
    mid = Vector3Stamped()
    mid.header.frame_id = "bridge"
    odom = Odometry()
    odom.header.frame_id, odom.child_frame_id = "bridge", "base_link"
    streams = [(node.create_publisher(Clock, "/clock", clock_qos(SENSOR_DEPTH)), serialize_message(Clock())),
               (node.create_publisher(Imu, "vehicle/body/imu", qos), serialize_message(imu)),
               (node.create_publisher(Imu, "vehicle/axle/imu", qos), serialize_message(imu)),
               (node.create_publisher(Vector3Stamped, "bridge/midspan", qos), serialize_message(mid))]
    odom_pub, odom_bytes = node.create_publisher(Odometry, "vehicle/odom", qos), serialize_message(odom)
    if pair:
        streams, odom_every = streams[1:2], FLOOR_SAMPLES + 1
    else:
        odom_every = FLOOR_ODOM_EVERY
    body = streams[0][0] if pair else streams[1][0]
    publishers = [pub for pub, _ in streams] + ([] if pair else [odom_pub])
    # bridge_sim's start: its readers matched, then every publisher's match count settled
    # (a subscriber process announces its readers one by one)
    wait_for_readers(lambda: body.get_subscription_count() >= subscribers and (
        pair or odom_pub.get_subscription_count() >= subscribers),
        publishers, 60.0, lambda: ex.spin_once(timeout_sec=0.05))
    # bridge_sim's pacing loop (BridgeSim.cross) without the physics: groups of
    # release_group() samples, each group released at its last sample's time
    dt = FLOOR_DT
    group = release_group(dt, rtf) if group <= 0 else group
    first = time.time_ns()
    wall0 = last_spin = last_pub = time.monotonic()
    for k in range(FLOOR_SAMPLES):
        if rtf > 0.0 and k % group == 0:
            size = min(group, FLOOR_SAMPLES - k)
            target = max(wall0 + (k + size - 1) * dt / rtf, last_pub + size * dt / (rtf * CATCH_UP))
            last_spin = wait_for_release(ex, target, last_spin)
            last_pub = time.monotonic()
        for pub, data in streams:
            pub.publish(data)
        if k % odom_every == 0 and not pair:
            odom_pub.publish(odom_bytes)
        if rtf == 0.0 and k % 200 == 199:
            ex.spin_once(timeout_sec=0.0)
    last = time.time_ns()
    wait_acked(publishers)      # bridge_sim's end
    print(f"window {first} {last}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def floor_subscriber(role: str, style: str, pair: bool = False) -> int:
    """The floor's subscriber process: raw subscriptions to ``role``'s topics, nothing done."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from vbi_ros.nodes import launcher, wire
    from vbi_ros.ros_glue import message_class, stream_qos

    launcher.install()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    # on simulated time, as the nodes run in vbi-scan: rclpy's TimeSource subscribes /clock
    # (not in the minimal pair, which has no /clock)
    node = rclpy.create_node(f"floor_{role}", parameter_overrides=[Parameter("use_sim_time", value=not pair)])
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    types = {"/clock": "rosgraph_msgs/msg/Clock", "vehicle/body/imu": "sensor_msgs/msg/Imu",
             "vehicle/axle/imu": "sensor_msgs/msg/Imu", "bridge/midspan": "geometry_msgs/msg/Vector3Stamped",
             "vehicle/odom": "nav_msgs/msg/Odometry"}
    topics = ("vehicle/body/imu",) if pair else IDENTIFIER_TOPICS if role == "identifier" else RECORDER_TOPICS
    count = [0]
    subs = []

    def take() -> int:
        n = sum(len(wire.take_all(sub, 5000)) for sub in subs)
        count[0] += n
        return n

    def callback(_msg, _info=None) -> None:
        count[0] += 1
        if style == "batched":
            take()

    for topic in topics:
        subs.append(node.create_subscription(message_class(types[topic]), topic, callback,
                                             stream_qos(10000 if role == "recorder" else 1000), raw=True))
    if style == "batched":
        last = [0]

        def batch() -> int:       # messages taken since the last call, the callbacks' included
            take()
            n, last[0] = count[0] - last[0], count[0]
            return n

        wire.spin_batched(ex, batch, busy=(10000 if role == "recorder" else 1000) // 4)
    else:
        launcher.spin_until_stopped(ex)
    before = -1
    while count[0] != before:      # what is still queued at the stop
        before = count[0]
        take()
    print(f"received {count[0]}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def run_floor(style: str, tmp: Path, rtf: float = 1.0, group: int = 0, pair: bool = False) -> dict:
    """One floor run: publisher + identifier-shaped + recorder-shaped subscribers; ``pair``:
    a publisher of the body IMU alone and one subscriber (reported as the identifier)."""
    me = [sys.executable, str(Path(__file__).resolve())]
    log = tmp / "floor.log"
    procs = {}
    subscribers = ("identifier",) if pair else ("identifier", "recorder")
    flag = ["--pair"] if pair else []
    with open(log, "wb") as f:
        for role in subscribers:
            procs[role] = subprocess.Popen(me + ["--role", role, "--style", style] + flag, stdout=subprocess.PIPE,
                                           stderr=f, text=True)
        sampler = CpuSampler(_children)
        procs["bridge_sim"] = subprocess.Popen(
            me + ["--role", "bridge_sim", "--rtf", str(rtf), "--group", str(group)] + flag,
            stdout=subprocess.PIPE, stderr=f, text=True)
        out, _ = procs["bridge_sim"].communicate(timeout=120)
        time.sleep(0.3)
        received = {"recorder": 0}
        for role in subscribers:
            procs[role].send_signal(signal.SIGINT)
            text, _ = procs[role].communicate(timeout=30)
            received[role] = int(re.search(r"received (\d+)", text).group(1))
        sampler.stop()
    t0, t1 = (int(x) for x in re.search(r"window (\d+) (\d+)", out).groups())
    wall = (t1 - t0) * 1e-9
    n = FLOOR_SAMPLES
    odom = (n + FLOOR_ODOM_EVERY - 1) // FLOOR_ODOM_EVERY
    sent = ({"bridge_sim": n, "identifier": n, "recorder": 0} if pair else
            {"bridge_sim": 4 * n + odom, "identifier": n + odom, "recorder": 4 * n + odom})
    cpu = {r: sampler.share(r, t0, t1) for r in ROLES}
    per_msg = {r: 1e6 * sampler.cpu_between(r, t0, t1) / sent[r] if sent[r] else float("nan") for r in ROLES}
    return {"wall": wall, "rtf": (n - 1) * FLOOR_DT / wall, "cpu": cpu, "per_msg_us": per_msg,
            "received": received, "sent": sent}


# ----------------------------------------------------------------------------- report
def _range(values, fmt="{:.0f}", scale=1.0) -> str:
    v = sorted(x * scale for x in values if x == x)
    if not v:
        return "-"
    lo, hi = fmt.format(v[0]), fmt.format(v[-1])
    return lo if lo == hi else f"{lo}-{hi}"


def report(results: dict[str, list[dict]]) -> None:
    print()
    print("CPU per process over the stream window, % of one core (range over the repeats);")
    print("achieved real-time factor; samples published / accounted for by the identifier / in the bag")
    head = f"{'variant':<34} {'RTF':>9} {'bridge_sim':>11} {'identifier':>11} {'recorder':>9}  losses"
    print(head)
    print("-" * len(head))
    for name, runs in results.items():
        if not runs:
            continue
        cpu = {r: _range([x["cpu"][r] for x in runs], scale=100) for r in ROLES}
        rtf = _range([x["rtf"] for x in runs], "{:.2f}")
        if "published" in runs[0]:
            loss = "; ".join(f"{x['published']}/{x['identifier_got']}/{x['imu_recorded']} "
                             f"(all topics {x['recorded']}/{x['expected_recorded']}"
                             f"{' short: ' + str(x['short_topics']) if x['short_topics'] else ''})" for x in runs)
        else:
            loss = "; ".join(f"id {x['received']['identifier']}/{x['sent']['identifier']} "
                             f"rec {x['received']['recorder']}/{x['sent']['recorder']}" for x in runs)
        print(f"{name:<34} {rtf:>9} {cpu['bridge_sim']:>10}% {cpu['identifier']:>10}% "
              f"{cpu['recorder']:>8}%  {loss}")
    runs_of = [(n, r) for n, r in results.items() if not n.startswith("floor") and r]
    if runs_of:
        print()
        print("Start-up and whole life: CPU seconds before the first sample (start-up: imports, "
              "model, discovery); whole-process CPU / crossing wall time (start-up included, as "
              "the README's earlier table)")
        for name, runs in runs_of:
            print(f"{name:<34} " + " ".join(
                f"{r} {_range([x['startup_s'][r] for x in runs], '{:.2f}')} s, "
                f"{_range([x['total_s'][r] / x['wall'] for x in runs], scale=100)}%;" for r in ROLES))
    if runs_of:
        print()
        print("CPU µs per body-IMU sample over the stream window (with its 4 other messages; all threads), "
              "which the machine's other load changes less than the shares; achieved real-time factor of each run")
        for name, runs in runs_of:
            per = {r: [x["cpu"][r] * x["wall"] * 1e6 / x["published"] for x in runs] for r in ROLES}
            total = [sum(v) for v in zip(*per.values())]
            print(f"{name:<34} " + " ".join(f"{r} {_range(per[r])};" for r in ROLES)
                  + f" total {_range(total)}; RTF " + ", ".join(f"{x['rtf']:.2f}" for x in runs)
                  + f" (>= 5 in {sum(x['rtf'] >= 5.0 for x in runs)} of {len(runs)})")
        print()
        print("Main thread (the node's Python and what rclpy/rmw do in it), CPU µs per body-IMU sample, and its "
              "wait for a core (run delay) in % of the window; bridge_sim without VbiStepper.advance "
              "(all threads, minus advance's CPU per sample timed in this process)")
        advance = advance_us()
        for name, runs in runs_of:
            main = {r: [x["main"][r] * x["wall"] * 1e6 / x["published"] for x in runs] for r in ROLES}
            waited = {r: [x["waited"][r] for x in runs] for r in ROLES}
            ros = [x["cpu"]["bridge_sim"] * x["wall"] * 1e6 / x["published"] - advance for x in runs]
            print(f"{name:<34} " + " ".join(f"{r} {_range(main[r])} (waited {_range(waited[r], scale=100)}%);"
                                            for r in ROLES)
                  + f" bridge_sim without advance ({advance:.1f}) {_range(ros)}")
    floors = [(n, r) for n, r in results.items() if n.startswith("floor") and r]
    if floors:
        print()
        print("rclpy floor, CPU µs per message (publisher: per message published; subscribers: per "
              "message taken)")
        for name, runs in floors:
            print(f"{name:<34} " + " ".join(
                f"{r} {_range([x['per_msg_us'][r] for x in runs], '{:.1f}')}" for r in ROLES))


def advance_us(repeats: int = 3) -> float:
    """CPU µs per sample of ``VbiStepper.advance`` on config/paper.yaml (best of ``repeats``
    passes, after a warm-up step)."""
    from vbi_ros.params import load_parameter_file
    from vbi_ros.scenario import BRIDGE_SIM_SCHEMA, stepper_from_params

    stepper = stepper_from_params(load_parameter_file(PAPER, BRIDGE_SIM_SCHEMA))
    stepper.advance()
    best = float("inf")
    for _ in range(repeats):
        stepper.reset()
        n, t0 = 0, time.process_time()
        while stepper.advance() is not None:
            n += 1
        best = min(best, (time.process_time() - t0) / n)
    return best * 1e6


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--baseline", help="checkout whose nodes run as the 'before' pipeline")
    ap.add_argument("--skip-rtf0", action="store_true", help="real-time factor 1 only")
    ap.add_argument("--only-rtf0", action="store_true", help="real-time factor 0 only")
    ap.add_argument("--skip-floor", action="store_true")
    ap.add_argument("--role", help=argparse.SUPPRESS)
    ap.add_argument("--style", default="callback", help=argparse.SUPPRESS)
    ap.add_argument("--rtf", type=float, default=1.0, help=argparse.SUPPRESS)
    ap.add_argument("--group", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--pair", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if "ROS_DOMAIN_ID" not in os.environ:       # one no test run on this machine holds
        sys.path.insert(0, str(ROOT / "test"))
        from ros_helpers import claim_domain_id
        os.environ["ROS_DOMAIN_ID"] = str(claim_domain_id())
    if args.role == "bridge_sim":
        return floor_publisher(args.rtf, subscribers=1 if args.pair else 2, group=args.group, pair=args.pair)
    if args.role:
        return floor_subscriber(args.role, args.style, args.pair)

    variants = []
    for rtf in (1.0,) if args.skip_rtf0 else (0.0,) if args.only_rtf0 else (1.0, 0.0):
        if args.baseline:
            variants.append((f"before: pipeline RTF {rtf:g}", lambda tmp, r=rtf: run_pipeline(r, tmp, args.baseline)))
        variants.append((f"pipeline RTF {rtf:g}", lambda tmp, r=rtf: run_pipeline(r, tmp)))
        if rtf == 1.0 and not args.skip_floor:
            variants.append(("floor RTF 1, callback", lambda tmp: run_floor("callback", tmp)))
            variants.append(("floor RTF 1, batched", lambda tmp: run_floor("batched", tmp)))
            variants.append(("floor pair RTF 1, callback", lambda tmp: run_floor("callback", tmp, pair=True)))
            variants.append(("floor pair RTF 1, batched", lambda tmp: run_floor("batched", tmp, pair=True)))
    if not args.skip_rtf0 and not args.skip_floor:
        variants.append(("floor RTF 0, batched", lambda tmp: run_floor("batched", tmp, rtf=0.0)))
    results: dict[str, list[dict]] = {name: [] for name, _ in variants}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(args.repeats):
            order = variants[rep % len(variants):] + variants[:rep % len(variants)]   # rotate
            for name, run in order:
                print(f"[{rep + 1}/{args.repeats}] {name} ...", file=sys.stderr, flush=True)
                try:
                    results[name].append(run(Path(tmp)))
                except Exception as exc:  # noqa: BLE001 - a failed run is reported, the rest goes on
                    print(f"  failed: {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
    report(results)
    return 0


if __name__ == "__main__":
    sys.exit(main())

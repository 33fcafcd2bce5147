"""ROS 2 node ``bridge_sim``: a test vehicle crossing a bridge, as its sensors see it.

A thin adapter over :class:`vbi_ros.physics.vbi.VbiStepper`: the node runs its own
stepping loop (a sim-time timer would skip periods), stamps every message with the
simulated time t and schedules sample k of a pass at wall time
``wall0 + (t_k - t0) / real_time_factor``.  Samples are released in groups of up to
``RELEASE_GROUP`` (4) spanning at most ``RELEASE_WINDOW`` (4 ms) of that schedule, at the
scheduled time of the group's last sample: a sample goes out at most 3 ms after its
time, never before it (one wake-up of this node and of every subscriber per group rather
than per sample, the main cost of a 1 kHz stream here).  The stepper is warmed up before
the first pass, so the schedule starts on time.  Samples behind schedule (this process
stalled) go out at most ``CATCH_UP`` times faster than real time until the schedule is
met again, never in one burst that would overflow a subscriber's queue (the default
depth 10 holds 10 ms at 1 kHz).  Callbacks (parameter services) are serviced when a
release is more than ``SPIN_SLACK`` away, and at least every ``SPIN_PERIOD``.  At
real-time factor 0 the node publishes as fast as it can step, servicing callbacks at least
every ``SPIN_PERIOD``, and waits for the reliable readers' acknowledgements only at the
end of the passes; a reader that does not keep up drops samples from its KEEP_LAST queue.
``simulation.real_time_factor`` may change at run time (the schedule is re-anchored at
the next sample).  So may the damage zones
``bridge.damage.start``, ``.end`` and ``.stiffness_loss``: a change is validated as the
combined new state (three arrays of equal length; otherwise refused with the reason, the
old zones kept) and applied at the start of the next pass, never inside one: the stepper
is rebuilt from the current parameters, ``bridge/modal_frequencies`` republished and the
change logged.  Adding or removing a zone changes all three lengths, so it takes one
``set_parameters_atomically`` call (rclpy's ``set_parameters`` validates its parameters
one at a time).
Process start and stop (signals, exit status 0 / 2 / 1): :mod:`vbi_ros.nodes.launcher`.
Parameters: :data:`vbi_ros.scenario.BRIDGE_SIM_SCHEMA` (see ``config/paper.yaml``);
conventions: docs/conventions.md.

Publishes (all reliable, volatile unless noted; depth ``SENSOR_DEPTH`` 10000 for the sensor streams)
    ``vehicle/body/imu``, ``vehicle/axle/imu`` (sensor_msgs/Imu) every ``solver.time_step``:
        REP 145 / REP 103: ``linear_acceleration.z`` = q̈ (at the instant, or its mean over
        the period: ``imu.sampling``) + g (+9.81 m/s² at rest) + noise,
        x and y zero (constant speed, no pitch model) plus the noise, orientation and angular velocity not
        provided (``orientation_covariance[0] = angular_velocity_covariance[0] = -1``),
        ``linear_acceleration_covariance`` = σ² on the diagonal with
        σ = imu.noise_density·√(1/(2Δt)) (all zero = unknown, when there is no noise).
        ``two_axle``: ``vehicle/front_axle/imu`` and ``vehicle/rear_axle/imu`` instead of
        the axle's (the same fields), and ``vehicle/body/imu`` at the body centre, fixed to
        the body that pitches by θ (about +y, positive nose down): ``linear_acceleration``
        = (−sin θ, 0, cos θ)(q̈ + g) + noise, ``angular_velocity.y`` = θ̇ (+ noise of
        ``imu.gyro_noise_density``; x, z zero: no roll or yaw), its covariance σ_g² on the
        diagonal; orientation not provided (θ is in ``vehicle/odom``).
    ``/clock`` (rosgraph_msgs/Clock) every sample, for ``use_sim_time`` consumers.
    ``vehicle/odom`` (nav_msgs/Odometry) at ``odom.rate``: ``pose.pose.position.x`` =
        wheel-centre position x_c along the bridge (m, 0 at the left support),
        ``pose.pose.position.z`` = body displacement q_v (m), ``twist.twist.linear.x`` =
        speed v (m/s); ``two_axle``: position of the body centre, ``pose.pose.orientation``
        the pitch θ about +y and ``twist.twist.angular.y`` = θ̇.
    ``bridge/midspan`` (geometry_msgs/Vector3Stamped) every sample, ground truth:
        ``vector.x`` = midspan deflection w (m, upward positive), ``vector.y`` = its
        velocity (m/s), ``vector.z`` = its acceleration (m/s²); frame ``odom.frame_id``.
    ``bridge/modal_frequencies`` (std_msgs/Float64MultiArray, transient local, depth 1):
        the bridge model's first five natural frequencies (of the damaged bridge if
        ``bridge.damage`` is set), Hz ascending, at start-up and again at the start of
        the pass that applies a change of the damage zones.
    ``robot_description`` (std_msgs/String, transient local, depth 1), once at start-up:
        the vehicle's static frames as URDF (:func:`vbi_ros.frames.robot_description`).
    ``/tf_static`` (transient local) once and ``/tf`` with every odometry message
        (``bridge`` -> ``base_link``), only where tf2_msgs is installed (it is not among
        the PyPI wheels; the start-up log says so).  Frames: docs/conventions.md, "Frames".
    ``/clock`` is reliable (:func:`vbi_ros.ros_glue.clock_qos`): rclpy's best-effort,
    depth-1 time source and reliable recorders both receive it.

The sensor streams go out pre-serialized: each message's CDR bytes are built once from a
template message and only the stamp and the changing float64 fields are patched per
sample (:class:`~vbi_ros.nodes.wire.CdrTemplate`); they deserialize to the messages that
building each one field by field gives.  They go to the publishers' rcl handles
(``publish_raw``), entered once for the whole crossing, not through ``Publisher.publish``
(which enters the handle and checks the type for every message: half of the node's Python
cost per sample).
"""
from __future__ import annotations

if __name__ == "__main__":  # a node process: catch SIGINT/SIGTERM before the heavy imports
    from vbi_ros.nodes import launcher
    launcher.install()

import contextlib
import math
import sys
import time

import numpy as np
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64MultiArray, String

from vbi_ros import frames
from vbi_ros.nodes.launcher import run_node, running, spin_until_stopped, wait_acked, wait_for_readers
from vbi_ros.nodes.ros_parameters import declare_schema
from vbi_ros.nodes.wire import CdrTemplate
from vbi_ros.physics.vehicle import TWO_AXLE_MODELS
from vbi_ros.ros_glue import (
    clock_qos,
    float_array,
    has_message_type,
    latched_qos,
    message_class,
    stamp_parts,
    stream_qos,
    tf_message,
)
from vbi_ros.scenario import (
    BRIDGE_SIM_SCHEMA,
    DAMAGE_PARAMETERS,
    REPORTED_MODES,
    bridge_summary,
    bridge_warnings,
    damage_description,
    stepper_from_params,
)

#: keep-last depth of the sensor streams and /clock: how far (in samples) a reliable reader may
#: fall behind before samples it has not received are overwritten (10 s at 1 kHz, divided by
#: the achieved factor at real-time factor 0; the subscribers' own queue depth)
SENSOR_DEPTH = 10000
#: after a stall, samples go out at most this many times faster than real time until on schedule
CATCH_UP = 2.0
#: longest wall time (s) between two executor spins, paced or not (each costs 0.2-0.5 ms),
#: and the wait before a release long enough to spin anyway
SPIN_PERIOD = 0.1
SPIN_SLACK = 0.01
#: most samples released together while paced, and the longest stretch of the schedule
#: (s of wall time) one group may span: bounds both the burst and the lateness
RELEASE_GROUP = 4
RELEASE_WINDOW = 0.004
#: the float64 fields patched per sample (values in this order)
LINEAR_ACCELERATION = ("linear_acceleration.x", "linear_acceleration.y", "linear_acceleration.z")
MIDSPAN = ("vector.x", "vector.y", "vector.z")
ODOMETRY = ("pose.pose.position.x", "pose.pose.position.z", "twist.twist.linear.x")
#: a two-axle body IMU also reports its pitch rate; its odometry the pitch
PITCHING_IMU = LINEAR_ACCELERATION + ("angular_velocity.x", "angular_velocity.y", "angular_velocity.z")
PITCHING_ODOMETRY = ODOMETRY + ("pose.pose.orientation.x", "pose.pose.orientation.y", "pose.pose.orientation.z",
                                "pose.pose.orientation.w", "twist.twist.angular.y")
_NO_NOISE = (0.0,) * 6


class BridgeSim(Node):
    """Publishes what the test vehicle's accelerometers feel while crossing the bridge."""

    NAME = "bridge_sim"

    def __init__(self, **kwargs) -> None:
        """``kwargs`` go to :class:`rclpy.node.Node` (``context``, ``parameter_overrides`` ...)."""
        super().__init__(self.NAME, **kwargs)
        self.params = p = declare_schema(self, BRIDGE_SIM_SCHEMA, on_change=self._on_parameters)
        self.real_time_factor = p["simulation.real_time_factor"]
        self.stepper = stepper_from_params(p)
        # warm up: the first step loads (or compiles) the numba kernel; inside the paced
        # loop that stall would put the schedule behind and force a catch-up burst
        self.stepper.advance()
        self.stepper.advance()
        self.stepper.reset()
        #: the damage zones changed at run time: rebuild the stepper at the next pass start
        self.bridge_changed = False
        self.pass_index = 0
        self.dt = p["solver.time_step"]
        self.gravity = p["gravity"]
        self.passes = p["simulation.passes"]
        sigma = p["imu.noise_density"] * math.sqrt(1.0 / (2.0 * self.dt))
        self.noise_sigma = sigma
        self.two_axle = p["vehicle.model"] in TWO_AXLE_MODELS
        gyro_sigma = p["imu.gyro_noise_density"] * math.sqrt(1.0 / (2.0 * self.dt)) if self.two_axle else None
        self.gyro_sigma = gyro_sigma or 0.0
        self.rng = np.random.default_rng(p["imu.seed"])
        every = p["odom.rate"]
        self.odom_every = 1 if every <= 0 else max(1, int(round(1.0 / (every * self.dt))))

        sensor_qos = stream_qos(SENSOR_DEPTH, reliable=True)
        self.body_pub = self.create_publisher(Imu, "vehicle/body/imu", sensor_qos)
        # one accelerometer per axle: (topic, frame_id)
        axles = ([("vehicle/front_axle/imu", p["imu.front_axle_frame_id"]),
                  ("vehicle/rear_axle/imu", p["imu.rear_axle_frame_id"])] if self.two_axle
                 else [("vehicle/axle/imu", p["imu.axle_frame_id"])])
        self.axle_pubs = [self.create_publisher(Imu, topic, sensor_qos) for topic, _ in axles]
        self.clock_pub = self.create_publisher(Clock, "/clock", clock_qos(SENSOR_DEPTH))
        self.odom_pub = self.create_publisher(Odometry, "vehicle/odom", sensor_qos)
        self.mid_pub = self.create_publisher(Vector3Stamped, "bridge/midspan", sensor_qos)
        self.freq_pub = self.create_publisher(Float64MultiArray, "bridge/modal_frequencies", latched_qos())
        #: the per-sample streams (wait_for_subscribers lets their matches settle)
        self.stream_pubs = (self.body_pub, *self.axle_pubs, self.clock_pub, self.odom_pub, self.mid_pub)
        self.bind_publishers()

        self.body_cdr = CdrTemplate(self._imu_template(p["imu.body_frame_id"], sigma, gyro_sigma),
                                    PITCHING_IMU if self.two_axle else LINEAR_ACCELERATION)
        self.axle_cdrs = [CdrTemplate(self._imu_template(frame, sigma), LINEAR_ACCELERATION) for _, frame in axles]
        self.clock_cdr = CdrTemplate(Clock(), stamp="clock")
        mid = Vector3Stamped()
        mid.header.frame_id = p["odom.frame_id"]
        self.mid_cdr = CdrTemplate(mid, MIDSPAN)
        odom = Odometry()
        odom.header.frame_id = p["odom.frame_id"]
        odom.child_frame_id = p["odom.child_frame_id"]
        odom.pose.pose.orientation.w = 1.0
        self.odom_cdr = CdrTemplate(odom, PITCHING_ODOMETRY if self.two_axle else ODOMETRY)

        freqs = self.stepper.bridge.frequencies(REPORTED_MODES)
        self.freq_pub.publish(float_array(freqs, "frequency_hz"))
        self._publish_frames(p)
        self.samples_published = 0
        self.get_logger().info(
            f"{p['vehicle.model']} at {p['vehicle.speed']:g} m/s over a {p['bridge.length']:g} m bridge, "
            f"{self.stepper.n_samples} samples per pass at {1.0 / self.dt:g} Hz, "
            f"real-time factor {self.real_time_factor:g}, passes {self.passes or 'unlimited'}; "
            f"bridge frequencies " + ", ".join(f"{f:.3f}" for f in freqs) + " Hz")
        self.get_logger().info(bridge_summary(self.stepper.bridge, p))
        for warning in bridge_warnings(p):
            self.get_logger().warning(warning)

    def _publish_frames(self, p) -> None:
        """``robot_description`` and, with tf2_msgs, ``/tf_static`` (stamped 0, the start of
        simulated time) and the ``/tf`` publisher (module docstring)."""
        self.description_pub = self.create_publisher(String, frames.ROBOT_DESCRIPTION_TOPIC, latched_qos())
        self.description_pub.publish(String(data=frames.robot_description(p)))
        self.tf_pub = None
        if not has_message_type(frames.TF_MESSAGE_TYPE):
            self.get_logger().info(
                "tf2_msgs is not installed: no /tf_static or /tf on the graph; robot_description carries "
                "the static frames (the recorder and foxglove_bridge write /tf_static from it)")
            return
        tf_type = message_class(frames.TF_MESSAGE_TYPE)
        self.tf_static_pub = self.create_publisher(tf_type, frames.TF_STATIC_TOPIC, latched_qos())
        self.tf_static_pub.publish(tf_message(frames.static_transforms(p), 0))
        self.tf_pub = self.create_publisher(tf_type, frames.TF_TOPIC, stream_qos(100))

    def _publish_odometry_tf(self, s, stamp_ns: int) -> None:
        """``bridge`` -> ``base_link`` of one sample on ``/tf`` (the odometry's pose)."""
        self.tf_pub.publish(tf_message([frames.odometry_transform(self.params, s.x_center, s.body_disp, s.pitch)],
                                       stamp_ns))

    def _on_parameters(self, names: list[str]) -> None:
        self.real_time_factor = self.params["simulation.real_time_factor"]
        if any(name in DAMAGE_PARAMETERS for name in names):
            self.bridge_changed = True
            self.get_logger().info(f"bridge damage set to {damage_description(self.params)}; applied at the "
                                   f"start of pass {self.pass_index + 1}")

    def _rebuild_bridge(self) -> None:
        """A new stepper for the current parameters (the damage zones changed), its
        frequencies on ``bridge/modal_frequencies``; called between passes only."""
        self.bridge_changed = False
        self.stepper = stepper_from_params(self.params)
        freqs = self.stepper.bridge.frequencies(REPORTED_MODES)
        self.freq_pub.publish(float_array(freqs, "frequency_hz"))
        self.get_logger().info(f"pass {self.pass_index + 1}: bridge rebuilt, {damage_description(self.params)}; "
                               f"bridge frequencies " + ", ".join(f"{f:.3f}" for f in freqs) + " Hz")

    @staticmethod
    def _imu_template(frame_id: str, sigma: float, gyro_sigma: float | None = None) -> Imu:
        """An Imu with the REP 145 covariances: orientation not provided; angular velocity
        not provided unless ``gyro_sigma`` is given (then σ_g² on the diagonal)."""
        m = Imu()
        m.header.frame_id = frame_id
        m.orientation_covariance[0] = -1.0
        if gyro_sigma is None:
            m.angular_velocity_covariance[0] = -1.0
        else:
            for i in (0, 4, 8):
                m.angular_velocity_covariance[i] = gyro_sigma * gyro_sigma
        var = sigma * sigma
        m.linear_acceleration_covariance[0] = var
        m.linear_acceleration_covariance[4] = var
        m.linear_acceleration_covariance[8] = var
        return m

    # ------------------------------------------------------------------ output
    def bind_publishers(self) -> None:
        """Take the per-sample senders (``publish_raw`` of each stream publisher's handle)
        from the ``*_pub`` attributes; call again after replacing one of them."""
        self._send_clock = self.clock_pub.handle.publish_raw
        self._send_body = self.body_pub.handle.publish_raw
        self._send_axles = [pub.handle.publish_raw for pub in self.axle_pubs]
        self._send_mid = self.mid_pub.handle.publish_raw
        self._send_odom = self.odom_pub.handle.publish_raw

    def publish_sample(self, s, t: float, index: int) -> None:
        """Publish one sensor sample ``s`` stamped with sim time ``t`` (s)."""
        sec, nsec = stamp_parts(t)
        g = self.gravity
        self._send_clock(self.clock_cdr.pack(sec, nsec))
        # the noise as Python floats: one conversion, not a numpy scalar per field
        if not self.two_axle:
            n = self.rng.normal(0.0, self.noise_sigma, 6).tolist() if self.noise_sigma > 0.0 else _NO_NOISE
            self._send_body(self.body_cdr.pack(sec, nsec, n[0], n[1], s.body_acc + g + n[2]))
            self._send_axles[0](self.axle_cdrs[0].pack(sec, nsec, n[3], n[4], s.axle_acc + g + n[5]))
        else:   # the body IMU pitches with the body: specific force in its frame, and its gyro
            n = self.rng.normal(0.0, self.noise_sigma, 9).tolist() if self.noise_sigma > 0.0 else (0.0,) * 9
            ng = self.rng.normal(0.0, self.gyro_sigma, 3).tolist() if self.gyro_sigma > 0.0 else (0.0,) * 3
            force = s.body_acc + g
            self._send_body(self.body_cdr.pack(sec, nsec, -math.sin(s.pitch) * force + n[0], n[1],
                                               math.cos(s.pitch) * force + n[2], ng[0],
                                               s.pitch_rate + ng[1], ng[2]))
            for j, (send, cdr, axle) in enumerate(zip(self._send_axles, self.axle_cdrs, s.axles), start=1):
                send(cdr.pack(sec, nsec, n[3 * j], n[3 * j + 1], axle.axle_acc + g + n[3 * j + 2]))
        self._send_mid(self.mid_cdr.pack(sec, nsec, s.bridge_mid_disp, s.bridge_mid_vel, s.bridge_mid_acc))
        if index % self.odom_every == 0:
            if self.two_axle:
                self._send_odom(self.odom_cdr.pack(sec, nsec, s.x_center, s.body_disp, s.speed,
                                                   *frames.pitch_quaternion(s.pitch), s.pitch_rate))
            else:
                self._send_odom(self.odom_cdr.pack(sec, nsec, s.x_center, s.body_disp, s.speed))
            if self.tf_pub is not None:
                self._publish_odometry_tf(s, sec * 1_000_000_000 + nsec)
        self.samples_published += 1

    # ------------------------------------------------------------------ loop
    def wait_for_subscribers(self, executor) -> None:
        """Spin until ``simulation.wait_for_subscribers`` readers listen to the body IMU
        (at most ``simulation.wait_timeout``), then until no sensor stream's match count
        has changed for ``launcher.SETTLE`` s (:func:`~vbi_ros.nodes.launcher.wait_for_readers`)."""
        want = self.params["simulation.wait_for_subscribers"]
        if want <= 0:
            return
        timeout = self.params["simulation.wait_timeout"]
        if not wait_for_readers(lambda: self.body_pub.get_subscription_count() >= want, self.stream_pubs,
                                timeout, lambda: executor.spin_once(timeout_sec=0.05)):
            self.get_logger().warning(
                f"only {self.body_pub.get_subscription_count()} of {want} subscribers after "
                f"{timeout:g} s; starting anyway")

    def run(self, executor) -> None:
        """Every pass: step, publish, pace; callbacks serviced in between.  Then, unless
        ``simulation.exit_when_done``, keep servicing them until stopped."""
        self.cross(executor)
        if not self.params["simulation.exit_when_done"]:
            spin_until_stopped(executor)

    def cross(self, executor) -> None:
        """All ``simulation.passes`` crossings, paced by ``real_time_factor``; the stream
        publishers' handles are held (entered) meanwhile, as ``Publisher.publish`` holds
        one for each message."""
        self.wait_for_subscribers(executor)
        with contextlib.ExitStack() as held:
            for pub in self.stream_pubs:
                held.enter_context(pub.handle)
            self._passes(executor)
        wait_acked(self.stream_pubs)      # /clock's too: a recorder logs it

    def _passes(self, executor) -> None:
        sim_offset = 0.0
        self.pass_index = 0
        wall0 = time.monotonic()
        sim0 = 0.0
        rtf_seen = None
        group = in_group = 0
        last_spin = last_pub = wall0
        while running() and (self.passes == 0 or self.pass_index < self.passes):
            if self.bridge_changed:
                self._rebuild_bridge()
                rtf_seen = None                 # re-anchor the schedule after the rebuild
            elif self.pass_index:
                self.stepper.reset()
            index = 0
            first_pub = None                    # wall time of the pass's first sample
            while running():
                s = self.stepper.advance()
                if s is None:
                    break
                t = sim_offset + s.t
                rtf = self.real_time_factor
                if rtf != rtf_seen:  # (re)anchor the pacing schedule
                    wall0, sim0, rtf_seen = time.monotonic(), t, rtf
                    group = release_group(self.dt, rtf)
                    in_group = 0
                if rtf > 0.0 and in_group == 0:
                    # a new group: wait for the scheduled time of its last sample; behind
                    # schedule (a stall of this process) catch up at CATCH_UP x the rate,
                    # not in one burst that would overflow small subscriber queues
                    size = min(group, self.stepper.n_samples - index)
                    target = max(wall0 + (t + (size - 1) * self.dt - sim0) / rtf,
                                 last_pub + size * self.dt / (rtf * CATCH_UP))
                    last_spin = wait_for_release(executor, target, last_spin)
                    last_pub = time.monotonic()     # release time of this group
                in_group = (in_group + 1) % group
                self.publish_sample(s, t, index)
                if index == 0:
                    first_pub = time.monotonic()
                index += 1
                if rtf == 0.0 and time.monotonic() - last_spin > SPIN_PERIOD:
                    executor.spin_once(timeout_sec=0.0)
                    executor.spin_once(timeout_sec=0.0)
                    last_spin = time.monotonic()
            sim_offset += (self.stepper.n_samples) * self.dt
            self.pass_index += 1
            in_group = 0                        # a pass starts a group
            self.get_logger().info(f"pass {self.pass_index} done: {self.samples_published} samples published"
                                   + pass_timing(index, self.dt, first_pub))


def pass_timing(samples: int, dt: float, first_pub: float | None) -> str:
    """The end of a pass's log line: the wall time from its first to its last sample
    (s) and the real-time factor achieved over them, e.g. ``" (this pass: 1001 in 1.000 s
    of wall time, real-time factor 1.00)"``; empty for a pass of fewer than two samples."""
    if first_pub is None or samples < 2:
        return ""
    wall = time.monotonic() - first_pub
    rate = f"{(samples - 1) * dt / wall:.2f}" if wall > 0.0 else "inf"
    return f" (this pass: {samples} in {wall:.3f} s of wall time, real-time factor {rate})"


def wait_for_release(executor, target: float, last_spin: float) -> float:
    """Sleep until ``target`` (``time.monotonic`` s), servicing callbacks first if the wait
    is longer than ``SPIN_SLACK`` or the last spin (``last_spin``) is ``SPIN_PERIOD`` old;
    returns the time of the last spin."""
    now = time.monotonic()
    if target - now > SPIN_SLACK or now - last_spin > SPIN_PERIOD:
        executor.spin_once(timeout_sec=0.0)
        last_spin = time.monotonic()
    delay = target - time.monotonic()
    if delay > 0:
        time.sleep(delay)
    return last_spin


def release_group(dt: float, real_time_factor: float) -> int:
    """Samples released together at this pace: at most ``RELEASE_GROUP``, spanning at most
    ``RELEASE_WINDOW`` of wall time (1 when a sample period alone is longer); 1 at real-time
    factor 0 (no pacing)."""
    if real_time_factor <= 0.0:
        return 1
    period = dt / real_time_factor
    return max(1, min(RELEASE_GROUP, int(RELEASE_WINDOW / period + 1e-9)))


def main(args=None) -> int:
    return run_node(BridgeSim, args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

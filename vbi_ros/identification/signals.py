"""The signal the identifier analyses: the body's acceleration, the contact points', or
the two-axle residual that cancels the road (pure numpy/scipy, no ROS).

``signal`` (:data:`SIGNALS`, docs/identifier.md "Signals"):

``body``
    the body accelerometer's vertical specific force as it comes (the paper's signal).
``contact``
    the acceleration ü_j of the (front, or only) wheel's contact path, the deck under the
    wheel plus the wheel lift, recovered from the vehicle's own IMUs and the operator's
    vehicle parameters (:class:`VehicleKnowledge`; docs/physics.md §3):

        body bounce and pitch:  M A = F_f + F_r,   I_y α = −d_f F_f + d_r F_r
        (one axle: M A = F),    so  F_f = (d_r M A − I_y α)/a,  F_r = (d_f M A + I_y α)/a,
        axle j:                 F_t,j = m_u,j A_u,j + F_j          (tyre force)
        tyre j:                 k_t,j δ_j + c_t,j δ̇_j = F_t,j,      ü_j = A_u,j + δ̈_j,

    A the body IMU's specific force at the body centre (|(a_x, a_z)|: the body IMU pitches
    with the body), α = dθ̇/dt from its gyro (angular_velocity.y), A_u,j the axle IMUs'
    vertical specific force, F_j the suspension force on the body above axle j, δ_j the
    tyre's compression (u_j − q_u,j).  A rigid wheel (k_t,j = 0) has δ_j = 0: its axle IMU
    is the contact path.  The wheel path carries the deck and the road but not the
    vehicle's resonances (the body's suspension response is subtracted by F_j, the axle's
    by the tyre), so the vehicle's own frequencies leave the spectrum.  Gravity needs no
    handling: the static parts give δ_j = W_j/k_t,j, constant, and δ̈_j = 0 (the filter
    starts in that steady state).
``residual``
    front minus rear contact response, the front one delayed by τ = a/v (a the axle
    spacing, v the speed from odometry or ``vehicle_speed``), so both terms are the
    contact path at the same place x of the road:

        ρ(t) = ü_f(t − τ) − ü_r(t).

    The wheel lift r̄(x) is the same for both wheels of one radius, so the road's content
    v² r̄'' cancels; the deck's vibration w(x, t − τ) − w(x, t) does not: a mode of
    frequency f passes with the gain |1 − e^(−2πifτ)| = 2|sin(πfτ)|, zero at f = k·v/a.
    Its samples are stamped with the rear contact's time and lie at the rear wheel's
    position.

Discretisation (sample period Δt): α and δ̈ are central differences; δ solves the tyre
law by the trapezoidal rule (scipy.signal.lfilter of its bilinear transform, a stable
first-order filter; an undamped tyre gives δ = F_t/k_t), so ``contact`` lags its inputs
by :data:`CONTACT_DELAY_SAMPLES`; the delay τ of ``residual`` is a cubic Lagrange
interpolation of the front series between samples.  :class:`SignalBuilder` does all this
sample block by sample block (the node feeds it as messages come), :func:`derived_signal`
on whole records; both run the same code.
"""
from __future__ import annotations

import collections
import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from ..params import Parameter, ParameterError

__all__ = ["CONTACT_DELAY_SAMPLES", "ODOMETRY_REACH", "SIGNALS", "SIGNAL_PARAMETERS", "OdometryGate", "SignalBuilder",
           "StampJoin", "VehicleKnowledge", "derived_signal", "check_signal", "position_offset"]

#: what the identifier can analyse (``signal``)
SIGNALS = ("body", "contact", "residual")
#: samples by which the contact series lags its inputs (one central difference for the
#: pitch acceleration, one for the tyre's δ̈)
CONTACT_DELAY_SAMPLES = 2
#: longest time (s) an odometry fix is carried to a sample's stamp with its speed
#: (:class:`OdometryGate`); also the longest stretch of stamps held before the first fix
ODOMETRY_REACH = 1.0

#: The parameters of the signal (identifier section; with ``sprung_mass`` and
#: ``unsprung_mass`` of the mass correction, the body's and the (front) axle's): what the
#: operator knows of the vehicle, never the simulator's truth.
SIGNAL_PARAMETERS = [
    Parameter("signal", str, "body", "1",
              "what is analysed: body (the body IMU), contact (the front, or only, wheel's contact-path "
              "acceleration recovered from the body and axle IMUs and the vehicle parameters: no vehicle "
              "frequencies) or residual (front minus rear contact response, the front delayed by "
              "axle_spacing / speed: no road; two axles)", choices=SIGNALS),
    Parameter("axle_spacing", float, 0.0, "m",
              "distance a between the front and the rear axle; 0 = a single-axle vehicle", 0.0, 100.0),
    Parameter("front_axle_distance", float, 0.0, "m",
              "two axles: the front axle's distance d_f ahead of the body centre, in (0, axle_spacing)",
              0.0, 100.0),
    Parameter("pitch_inertia", float, 0.0, "kg m^2",
              "two axles with tyres: the body's pitch moment of inertia about its centre", 0.0, None),
    Parameter("tyre_stiffness", float, 0.0, "N/m",
              "the (front) tyre's stiffness k_t; 0 = a rigid wheel (its axle IMU is the contact path)", 0.0, None),
    Parameter("tyre_damping_ratio", float, 0.0, "1",
              "the (front) tyre's damping ratio c_t / (2 sqrt(k_t unsprung_mass))", 0.0, 10.0),
    Parameter("rear_unsprung_mass", float, 0.0, "kg", "two axles: the rear axle's mass", 0.0, None),
    Parameter("rear_tyre_stiffness", float, 0.0, "N/m", "two axles: the rear tyre's stiffness; 0 = rigid wheel",
              0.0, None),
    Parameter("rear_tyre_damping_ratio", float, 0.0, "1",
              "two axles: the rear tyre's damping ratio c_t / (2 sqrt(k_t rear_unsprung_mass))", 0.0, 10.0),
]


@dataclass(frozen=True)
class VehicleKnowledge:
    """What the operator knows of the vehicle (SI units), read from the identifier's
    parameters (:meth:`from_mapping`), never from the simulator.

    ``sprung_mass`` M (kg, the whole body), ``axle_spacing`` a (m; 0 = one axle),
    ``front_axle_distance`` d_f (m, front axle ahead of the body centre), ``pitch_inertia``
    I_y (kg m², about the body centre), per axle (front first) ``unsprung_masses`` m_u,j
    (kg), ``tyre_stiffness`` k_t,j (N/m, 0 = rigid wheel) and ``tyre_damping_ratio``
    ζ_t,j = c_t,j / (2 √(k_t,j m_u,j)).
    """

    sprung_mass: float = 0.0
    axle_spacing: float = 0.0
    front_axle_distance: float = 0.0
    pitch_inertia: float = 0.0
    unsprung_masses: tuple[float, ...] = (0.0,)
    tyre_stiffness: tuple[float, ...] = (0.0,)
    tyre_damping_ratio: tuple[float, ...] = (0.0,)

    @classmethod
    def from_mapping(cls, v: Mapping[str, Any]) -> "VehicleKnowledge":
        """From the identifier's parameters (``sprung_mass``, ``unsprung_mass``,
        ``axle_spacing``, ``front_axle_distance``, ``pitch_inertia``, ``tyre_stiffness``,
        ``tyre_damping_ratio`` and the ``rear_`` ones)."""
        two = v["axle_spacing"] > 0.0
        masses = (v["unsprung_mass"],) + ((v["rear_unsprung_mass"],) if two else ())
        kt = (v["tyre_stiffness"],) + ((v["rear_tyre_stiffness"],) if two else ())
        zt = (v["tyre_damping_ratio"],) + ((v["rear_tyre_damping_ratio"],) if two else ())
        return cls(float(v["sprung_mass"]), float(v["axle_spacing"]), float(v["front_axle_distance"]),
                   float(v["pitch_inertia"]), tuple(map(float, masses)), tuple(map(float, kt)),
                   tuple(map(float, zt)))

    @property
    def two_axle(self) -> bool:
        return self.axle_spacing > 0.0

    @property
    def axles(self) -> int:
        return 2 if self.two_axle else 1

    def tyre_damping(self, j: int) -> float:
        """c_t,j = 2 ζ_t,j √(k_t,j m_u,j) (N s/m)."""
        return 2.0 * self.tyre_damping_ratio[j] * math.sqrt(self.tyre_stiffness[j] * self.unsprung_masses[j])

    def suspension_forces(self, body: np.ndarray, pitch_acc: np.ndarray | None) -> list[np.ndarray]:
        """F_j (N) on the body above each axle from its specific force ``body`` A (m/s²)
        and pitch acceleration α (rad/s²; two axles): the module docstring's equations."""
        if not self.two_axle:
            return [self.sprung_mass * body]
        a, df = self.axle_spacing, self.front_axle_distance
        dr = a - df
        ma, ia = self.sprung_mass * body, self.pitch_inertia * pitch_acc
        return [(dr * ma - ia) / a, (df * ma + ia) / a]


def check_signal(v: Mapping[str, Any]) -> None:
    """Start-up rules of ``signal`` (a :class:`~vbi_ros.params.ParameterSchema` check): the
    residual needs two axles; a tyred axle's contact needs the masses and the tyre; two
    axles need their geometry and the pitch inertia."""
    name = v["signal"]
    if name == "body":
        return
    a = v["axle_spacing"]
    if name == "residual" and not a > 0.0:
        raise ParameterError("axle_spacing", a, "double > 0 m for signal residual",
                             "the residual subtracts a rear axle's contact response: a single-axle vehicle "
                             "has none")
    if a > 0.0 and not 0.0 < v["front_axle_distance"] < a:
        raise ParameterError("front_axle_distance", v["front_axle_distance"],
                             f"double in (0, axle_spacing = {a:g}) m", "the body centre must lie between the axles")
    tyred = v["tyre_stiffness"] > 0.0 or (a > 0.0 and v["rear_tyre_stiffness"] > 0.0)
    if not tyred:
        return   # rigid wheels: the axle IMUs are the contact paths
    if not v["sprung_mass"] > 0.0:
        raise ParameterError("sprung_mass", v["sprung_mass"], f"double > 0 kg for signal {name} with tyres",
                             "the suspension forces come from the body's mass")
    if a > 0.0 and not v["pitch_inertia"] > 0.0:
        raise ParameterError("pitch_inertia", v["pitch_inertia"], f"double > 0 kg m^2 for signal {name} with "
                             "two axles", "the suspension forces come from the body's pitch inertia")
    for prefix in ("", "rear_") if a > 0.0 else ("",):
        if v[prefix + "tyre_stiffness"] > 0.0 and not v[prefix + "unsprung_mass"] > 0.0:
            raise ParameterError(prefix + "unsprung_mass", v[prefix + "unsprung_mass"],
                                 f"double > 0 kg with {prefix}tyre_stiffness > 0",
                                 "the tyre force needs the axle's mass")


def position_offset(name: str, knowledge: VehicleKnowledge) -> float:
    """Where along the road a sample of signal ``name`` lies relative to the odometry's
    position (m): the odometry reports the wheel centre of one axle, the body centre of
    two (docs/conventions.md); ``contact`` is the front wheel's, ``residual`` the rear's."""
    if not knowledge.two_axle or name == "body":
        return 0.0
    if name == "contact":
        return knowledge.front_axle_distance
    return knowledge.front_axle_distance - knowledge.axle_spacing


class OdometryGate:
    """Where a sample lies along the road, from the vehicle's odometry.

    :meth:`set_fix` gives a fix (stamp t_f s, position x_f m, speed v_f m/s);
    :meth:`position` at a sample stamp t is x_f + v_f (t − t_f) from the last fix, x_f
    alone if |t − t_f| ≥ :data:`ODOMETRY_REACH` (a stale fix is not carried far), NaN
    before the first fix or for a non-finite t.

    Samples that come before the first fix are held, not judged: a subscriber's odometry
    can match its publisher later than its samples do (each DDS reader discovers its
    writer on its own), or the odometry source can start after the IMU.  :meth:`push`
    returns the samples that can be placed now (in order); the first fix releases the
    held ones, placed by that fix.  At most :data:`ODOMETRY_REACH` s of stamps (and
    ``max_held`` samples) are held; older ones come out unplaced (position NaN: off the
    bridge) as newer ones arrive."""

    def __init__(self, max_held: int):
        self.max_held = int(max_held)
        self.fix: tuple[float, float, float] | None = None
        self._held: collections.deque[tuple[float, float]] = collections.deque()

    @property
    def held(self) -> int:
        """Samples waiting for the first fix."""
        return len(self._held)

    def set_fix(self, t: float, x: float, speed: float) -> list[tuple[float, float]]:
        """A fix (t s, x m, speed m/s; a non-finite speed counts as 0); the samples it releases."""
        self.fix = (t, x, speed if math.isfinite(speed) else 0.0)
        released = list(self._held)
        self._held.clear()
        return released

    def push(self, t: float, value: float) -> list[tuple[float, float]]:
        """One sample (stamp t s); the samples that can be placed now, oldest first."""
        if self.fix is not None or not math.isfinite(t):
            return [(t, value)]
        self._held.append((t, value))
        out = []
        while len(self._held) > self.max_held or t - self._held[0][0] > ODOMETRY_REACH:
            out.append(self._held.popleft())
        return out

    def position(self, t: float) -> float:
        """The position (m) at stamp t (the class docstring)."""
        if self.fix is None or not math.isfinite(t):
            return math.nan
        t_fix, x, speed = self.fix
        if abs(t - t_fix) < ODOMETRY_REACH:
            x += speed * (t - t_fix)
        return x


class _Stencil:
    """A stream seen through 3-point stencils: each block comes back behind the last two
    columns of the previous one, so ``full[..., 1:-1]`` are the centres not yet returned."""

    def __init__(self):
        self.tail = None

    def push(self, rows: np.ndarray) -> np.ndarray:
        full = rows if self.tail is None else np.concatenate([self.tail, rows], axis=-1)
        self.tail = full[..., -2:]
        return full


def _tyre_compression(force: np.ndarray, stiffness: float, damping: float, dt: float, state):
    """δ of k δ + c δ̇ = F (trapezoidal rule, scipy.signal.lfilter of the bilinear transform;
    started in the steady state δ = F_0/k) and the filter state to carry on with."""
    if damping <= 0.0:
        return force / stiffness, None
    from scipy import signal as sps

    b, a = sps.bilinear([1.0], [damping, stiffness], fs=1.0 / dt)
    if state is None:
        state = sps.lfilter_zi(b, a) * force[0]
    return sps.lfilter(b, a, force, zi=state)


class SignalBuilder:
    """Streaming construction of signal ``name`` (module docstring) from IMU samples.

    :meth:`push` takes a block of samples on one uniform grid of period 1/``sample_rate``
    (stamps ``t`` s; the body's specific force ``body`` and pitch rate ``pitch_rate``,
    rad/s, and the axle IMUs' ``axles``, one row per axle, front first, m/s²) and returns
    the (stamps, values) of the derived signal now known.  ``body`` passes ``body``
    through; ``contact`` lags by :data:`CONTACT_DELAY_SAMPLES`; ``residual`` also waits
    τ = a/v for the front series (``speed`` m/s, :meth:`set_speed`; nothing comes out
    without one).  A stamp step other than one period (a lost sample, a new pass) starts
    the history again there, as :meth:`reset` does.
    """

    def __init__(self, name: str, knowledge: VehicleKnowledge, sample_rate: float, speed: float = math.nan,
                 max_delay: float = 120.0):
        if name not in SIGNALS:
            raise ValueError(f"signal must be one of {SIGNALS}, got {name!r}")
        if name == "residual" and not knowledge.two_axle:
            raise ValueError("signal residual needs two axles (axle_spacing > 0)")
        self.name, self.knowledge = name, knowledge
        self.dt = 1.0 / float(sample_rate)
        self.speed = float(speed)
        self.max_delay = float(max_delay)
        self.reset()

    def set_speed(self, speed: float) -> None:
        """The vehicle's speed (m/s, odometry); non-finite or non-positive ignored."""
        if math.isfinite(speed) and speed > 0.0:
            self.speed = float(speed)

    def reset(self) -> None:
        k = self.knowledge
        self._inputs = _Stencil()                         # (t, body, pitch rate, axles ...)
        self._axles = [_Stencil() for _ in range(k.axles)]  # (t, A_u, δ) per axle
        self._filters = [None] * k.axles
        self._front_t = np.zeros(0)  # the front contact series kept for the residual's delay
        self._front = np.zeros(0)
        self._last_t = math.nan      # stamp of the last input sample

    def push(self, t, body, pitch_rate=None, axles=()) -> tuple[np.ndarray, np.ndarray]:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        body = np.atleast_1d(np.asarray(body, dtype=float))
        if self.name == "body":
            return t, body
        k = self.knowledge
        rate = np.zeros_like(t) if pitch_rate is None else np.atleast_1d(np.asarray(pitch_rate, dtype=float))
        axles = np.asarray(axles, dtype=float).reshape(k.axles, t.size)
        # a stamp step off the grid (a lost sample, a new pass) starts the history again
        steps = np.diff(np.concatenate([[self._last_t], t]))
        cuts = np.flatnonzero(~((steps > 0.5 * self.dt) & (steps < 1.5 * self.dt)))
        if not cuts.size:
            out = self._push_uniform(t, body, rate, axles)
        else:
            parts = [self._push_uniform(t[:cuts[0]], body[:cuts[0]], rate[:cuts[0]], axles[:, :cuts[0]])]
            for i, j in zip(cuts, list(cuts[1:]) + [t.size]):
                self.reset()
                parts.append(self._push_uniform(t[i:j], body[i:j], rate[i:j], axles[:, i:j]))
            out = np.concatenate([q[0] for q in parts]), np.concatenate([q[1] for q in parts])
        if t.size:
            self._last_t = float(t[-1])
        return out

    def _push_uniform(self, t, body, rate, axles) -> tuple[np.ndarray, np.ndarray]:
        k = self.knowledge
        # stage 1 (lag 1): pitch acceleration α (central difference), suspension and tyre forces
        full = self._inputs.push(np.vstack([t, body, rate, axles]))
        mid = full[:, 1:-1]
        pitch_acc = (full[2, 2:] - full[2, :-2]) / (2.0 * self.dt)
        springs = k.suspension_forces(mid[1], pitch_acc)
        contacts = []
        for j in range(k.axles):
            axle = mid[3 + j]
            if k.tyre_stiffness[j] > 0.0 and axle.size:
                delta, self._filters[j] = _tyre_compression(k.unsprung_masses[j] * axle + springs[j],
                                                            k.tyre_stiffness[j], k.tyre_damping(j), self.dt,
                                                            self._filters[j])
            else:
                delta = np.zeros_like(axle)
            # stage 2 (lag 2): ü = A_u + δ̈, δ̈ by a central difference
            rows = self._axles[j].push(np.vstack([mid[0], axle, delta]))
            d = rows[2]
            contacts.append(rows[:2, 1:-1] + np.vstack([np.zeros(max(d.size - 2, 0)),
                                                         (d[2:] - 2.0 * d[1:-1] + d[:-2]) / self.dt ** 2]))
        tt = contacts[0][0]
        if self.name == "contact":
            return tt, contacts[0][1]
        return self._residual(tt, contacts[0][1], contacts[1][1])

    def _residual(self, t: np.ndarray, front: np.ndarray, rear: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """ρ = ü_f(t − τ) − ü_r(t) (cubic Lagrange interpolation of the kept front series)."""
        self._front_t = np.concatenate([self._front_t, t])
        self._front = np.concatenate([self._front, front])
        if not (math.isfinite(self.speed) and self.speed > 0.0) or t.size == 0:
            self._trim(math.inf)
            return np.zeros(0), np.zeros(0)
        delay = self.knowledge.axle_spacing / self.speed / self.dt        # τ in samples
        # position of t_i − τ in the kept series (uniform grid from its first stamp)
        pos = (t - self._front_t[0]) / self.dt - delay
        ok = (pos >= 1.0) & (pos <= self._front.size - 3.0)
        i = np.floor(pos[ok]).astype(np.int64)
        f = pos[ok] - i
        y = self._front
        w = (-f * (f - 1) * (f - 2) / 6, (f + 1) * (f - 1) * (f - 2) / 2, -(f + 1) * f * (f - 2) / 2,
             (f + 1) * f * (f - 1) / 6)
        shifted = w[0] * y[i - 1] + w[1] * y[i] + w[2] * y[i + 1] + w[3] * y[i + 2]
        self._trim(delay)
        return t[ok], shifted - rear[ok]

    def _trim(self, delay: float) -> None:
        """Keep the front series τ + a few samples long (at most ``max_delay`` s)."""
        keep = int(min(delay, self.max_delay / self.dt)) + 8 if math.isfinite(delay) else \
            int(self.max_delay / self.dt)
        if self._front.size > keep:
            self._front_t, self._front = self._front_t[-keep:], self._front[-keep:]


def derived_signal(name: str, knowledge: VehicleKnowledge, sample_rate: float, t: Sequence[float],
                   body: Sequence[float], pitch_rate: Sequence[float] | None = None, axles=(),
                   speed: float = math.nan) -> tuple[np.ndarray, np.ndarray]:
    """Signal ``name`` of a whole record (:class:`SignalBuilder` fed with one block):
    (stamps, values)."""
    return SignalBuilder(name, knowledge, sample_rate, speed).push(t, body, pitch_rate, axles)


class StampJoin:
    """Samples of ``channels`` streams joined by their stamp (the node's IMU topics: one
    simulator step stamps every IMU alike).  :meth:`add` one channel's value; a stamp is
    complete when every channel has given it, and complete stamps come out in order.
    Each stream arrives in stamp order, so a stamp older than a complete one that is
    still missing a channel will never complete: it is dropped and counted in
    ``unmatched``; at most ``max_pending`` stamps wait."""

    def __init__(self, channels: int, max_pending: int = 10000):
        self.channels = int(channels)
        self.max_pending = int(max_pending)
        self._pending: dict[int, list] = {}
        self.unmatched = 0

    def add(self, channel: int, stamp_ns: int, value) -> list[tuple[int, list]]:
        """Value of ``channel`` at ``stamp_ns``; the (stamp_ns, values by channel) completed."""
        row = self._pending.get(stamp_ns)
        if row is None:
            if len(self._pending) >= self.max_pending:
                del self._pending[min(self._pending)]
                self.unmatched += 1
            row = self._pending[stamp_ns] = [None] * self.channels
        row[channel] = value
        if any(x is None for x in row):
            return []
        del self._pending[stamp_ns]
        older = [s for s in self._pending if s < stamp_ns]
        for s in older:
            del self._pending[s]
        self.unmatched += len(older)
        return [(stamp_ns, row)]

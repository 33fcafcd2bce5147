"""Test vehicle models: the paper's wheel-size two-mass model, the classic ones, a tyred
quarter car and a two-axle vehicle with pitch.

=================  =====================================================================
model              what it is
=================  =====================================================================
``sprung_mass``    single sprung mass m_v on a spring-dashpot, point contact (m_u = 0,
                   R = 0): the classic SDOF moving oscillator.
``two_mass``       sprung mass m_v over an unsprung (axle) mass m_u, point contact (R = 0).
``wheel_two_mass`` the paper's model (Fig. 22.1): m_v over m_u riding on a rigid wheel of
                   radius R whose centre follows the envelope of the road (Eq. 22.5).
``quarter_car``    m_v over m_u, and a tyre spring-dashpot k_t, c_t between the axle and a
                   massless contact that follows the deck and the road envelope of a wheel
                   of radius R (R = 0: point contact).  The axle is a free DOF.
``two_axle``       a rigid body of mass M and pitch inertia I_y (bounce and pitch) on two
                   axles a = ``axle_spacing`` apart, the front one ``front_axle_distance``
                   ahead of the body centre; each axle has its own unsprung mass,
                   suspension and wheel (rigid wheel of radius R when its tyre stiffness
                   is 0, a tyre as ``quarter_car`` otherwise).
=================  =====================================================================

For ``sprung_mass`` the ``unsprung_mass`` and ``wheel_radius`` parameters are ignored,
for ``two_mass`` the ``wheel_radius`` is ignored (see :attr:`Vehicle.axle_mass`,
:attr:`Vehicle.radius`); the tyre parameters are used by ``quarter_car`` and
``two_axle`` only, the pitch and axle geometry and ``rear`` by ``two_axle`` only.

Every model is one linear system, :meth:`Vehicle.dynamics` (docs/physics.md §3):

    internal DOFs z:   M_z z̈ + C_z ż + K_z z = E_k u + E_c u̇
    contact forces:    f = W + F_k z + F_c ż + Ψ_k u + Ψ_c u̇ + Ψ_m ü   (Ψ diagonal)

u_j being the displacement of contact j's wheel path (the deck under the wheel plus the
wheel lift, upward positive) and f_j its contact force (compressive positive, W_j the
static wheel load).  A rigid wheel's axle follows u_j (it is not a DOF; its mass enters
f_j through Ψ_m); a tyred axle is a DOF of z, coupled to u_j by the tyre.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

__all__ = ["Axle", "Vehicle", "VehicleDynamics", "VEHICLE_MODELS", "TYRE_MODELS", "TWO_AXLE_MODELS"]

VEHICLE_MODELS = ("sprung_mass", "two_mass", "wheel_two_mass", "quarter_car", "two_axle")
#: models whose wheels may carry a tyre (``tyre_stiffness``); quarter_car must
TYRE_MODELS = ("quarter_car", "two_axle")
#: models with two axles
TWO_AXLE_MODELS = ("two_axle",)


@dataclass(frozen=True)
class Axle:
    """The second (rear) axle of a ``two_axle`` vehicle (SI units): the same quantities as
    the front axle's fields of :class:`Vehicle` (``unsprung_mass`` m_u kg,
    ``suspension_stiffness`` k N/m, ``damping_ratio`` ζ, ``wheel_radius`` R m,
    ``tyre_stiffness`` k_t N/m (0 = rigid wheel), ``tyre_damping_ratio`` ζ_t)."""

    unsprung_mass: float = 150.0
    suspension_stiffness: float = 170e3
    damping_ratio: float = 0.0
    wheel_radius: float = 0.3
    tyre_stiffness: float = 0.0
    tyre_damping_ratio: float = 0.0


@dataclass(frozen=True)
class VehicleDynamics:
    """One vehicle as the linear system of the module docstring (SI units).

    ``dofs`` names the internal DOFs z (``body`` bounce of the body centre, m; ``pitch``
    rotation about +y, rad, positive nose down (REP 103); ``axle``, ``front_axle``,
    ``rear_axle`` tyred axles, m); ``mass``, ``damping``, ``stiffness`` M_z, C_z, K_z
    (m × m); ``contact_stiffness``, ``contact_damping`` E_k, E_c (m × r);
    ``force_stiffness``, ``force_damping`` F_k, F_c (r × m); ``direct_stiffness``,
    ``direct_damping``, ``direct_mass`` the diagonals of Ψ_k, Ψ_c, Ψ_m (r); ``static_load``
    W (r, N).  Per contact j: ``contact_position`` its wheel centre relative to the
    vehicle's reference point (the front, or only, axle; m, +x forward), ``radius`` the
    wheel radius R_j (m), ``axle_dof`` the index in z of its axle (-1: a rigid wheel, the
    axle follows u_j), ``axle_names`` ("" for a single axle, else "front", "rear").
    ``reference_offset``: the body centre relative to the reference point (m; 0 for one
    axle, −``front_axle_distance`` for two).
    """

    dofs: tuple[str, ...]
    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    contact_stiffness: np.ndarray
    contact_damping: np.ndarray
    force_stiffness: np.ndarray
    force_damping: np.ndarray
    direct_stiffness: np.ndarray
    direct_damping: np.ndarray
    direct_mass: np.ndarray
    static_load: np.ndarray
    contact_position: np.ndarray
    radius: np.ndarray
    axle_dof: np.ndarray
    axle_names: tuple[str, ...]
    reference_offset: float

    @property
    def n_dofs(self) -> int:
        return len(self.dofs)

    def frequencies(self) -> np.ndarray:
        """Undamped natural frequencies (Hz, ascending) of the vehicle on a rigid road
        (every u = 0): bounce and pitch of the body, hop of its tyred axles."""
        from .linalg import eigvalsh_generalized

        return np.sqrt(np.abs(eigvalsh_generalized(self.stiffness, self.mass))) / (2 * math.pi)

    @property
    def n_contacts(self) -> int:
        return len(self.axle_names)


@dataclass(frozen=True)
class Vehicle:
    """Parameters of a vehicle (SI units).

    ``sprung_mass`` m_v (kg; the whole body for ``two_axle``), ``unsprung_mass`` m_u (kg),
    ``suspension_stiffness`` k_v (N/m), ``damping_ratio`` ζ = c_v / (2 √(k_v m_v)) (-),
    ``wheel_radius`` R (m), ``speed`` v (m/s, constant, in +x), ``start_position`` x_c
    at t = 0 (m; the front axle's wheel centre for ``two_axle``).
    ``contact_moment`` switches the paper's contact moment M_c = f_c Δx (Eq. 22.4) and
    the Δx terms of Eqs. (22.7)-(22.10) on or off.
    ``tyre_stiffness`` k_t (N/m; 0 = rigid wheel) and ``tyre_damping_ratio``
    ζ_t = c_t / (2 √(k_t m_u)): the (front) tyre of ``quarter_car`` and ``two_axle``.
    ``two_axle`` only: ``pitch_inertia`` I_y (kg·m², about the body centre),
    ``axle_spacing`` a (m), ``front_axle_distance`` d_f (m, front axle ahead of the body
    centre; the rear axle is d_r = a − d_f behind it), ``rear`` the rear :class:`Axle`.
    The unprefixed axle fields are then the front axle's, and each suspension's damping
    ratio is relative to the body mass it carries at rest: ζ_f = c_f / (2 √(k_f M d_r/a)),
    ζ_r = c_r / (2 √(k_r M d_f/a)).
    """

    model: str
    sprung_mass: float
    unsprung_mass: float
    suspension_stiffness: float
    damping_ratio: float
    wheel_radius: float
    speed: float
    start_position: float = 0.0
    contact_moment: bool = True
    tyre_stiffness: float = 0.0
    tyre_damping_ratio: float = 0.0
    pitch_inertia: float = 0.0
    axle_spacing: float = 0.0
    front_axle_distance: float = 0.0
    rear: Axle = Axle()

    def __post_init__(self) -> None:
        if self.model not in VEHICLE_MODELS:
            raise ValueError(f"vehicle model {self.model!r} not in {VEHICLE_MODELS}")
        if self.model == "quarter_car" and not self.tyre_stiffness > 0.0:
            raise ValueError(f"quarter_car needs a tyre: tyre_stiffness > 0 N/m, got {self.tyre_stiffness!r}")
        if self.model in TYRE_MODELS:
            for where, axle in self._axles():
                if axle.tyre_stiffness > 0.0 and not axle.unsprung_mass > 0.0:
                    raise ValueError(f"{where}a tyred axle needs unsprung_mass > 0 kg, got {axle.unsprung_mass!r}")
        if self.model == "two_axle":
            if not self.axle_spacing > 0.0:
                raise ValueError(f"two_axle: axle_spacing must be > 0 m, got {self.axle_spacing!r}")
            if not 0.0 < self.front_axle_distance < self.axle_spacing:
                raise ValueError(f"two_axle: front_axle_distance must be in (0, axle_spacing = "
                                 f"{self.axle_spacing:g}) m (the body centre between the axles), got "
                                 f"{self.front_axle_distance!r}")
            if not self.pitch_inertia > 0.0:
                raise ValueError(f"two_axle: pitch_inertia must be > 0 kg m^2, got {self.pitch_inertia!r}")

    def _axles(self) -> list[tuple[str, Axle]]:
        """("where", Axle) of each axle, front (or only) first."""
        front = Axle(self.unsprung_mass, self.suspension_stiffness, self.damping_ratio, self.wheel_radius,
                     self.tyre_stiffness, self.tyre_damping_ratio)
        if self.model in TWO_AXLE_MODELS:
            return [("front axle: ", front), ("rear axle: ", self.rear)]
        return [("", front)]

    @property
    def axle_mass(self) -> float:
        """Unsprung mass m_u used by the model (kg): 0 for ``sprung_mass``."""
        return 0.0 if self.model == "sprung_mass" else float(self.unsprung_mass)

    @property
    def radius(self) -> float:
        """(Front) wheel radius R used by the model (m): 0 (point contact) for
        ``sprung_mass`` and ``two_mass``."""
        return float(self.wheel_radius) if self.model in ("wheel_two_mass", "quarter_car", "two_axle") else 0.0

    @property
    def suspension_damping(self) -> float:
        """c_v = 2 ζ √(k_v m_v) in N·s/m (single-axle models; the front axle of
        ``two_axle``: see :meth:`dynamics`)."""
        return 2.0 * self.damping_ratio * math.sqrt(self.suspension_stiffness * self.sprung_mass)

    @property
    def body_frequency(self) -> float:
        """√(k_v / m_v) / 2π in Hz: the body on rigid axles (bounce: √(Σk / M) / 2π for
        ``two_axle``)."""
        k = self.suspension_stiffness + (self.rear.suspension_stiffness if self.model in TWO_AXLE_MODELS else 0.0)
        return math.sqrt(k / self.sprung_mass) / (2 * math.pi)

    @property
    def total_mass(self) -> float:
        """All the vehicle's mass (kg)."""
        rear = self.rear.unsprung_mass if self.model in TWO_AXLE_MODELS else 0.0
        return self.sprung_mass + self.axle_mass + rear

    @property
    def axle_span(self) -> float:
        """Distance from the front to the last axle (m): ``axle_spacing`` or 0."""
        return float(self.axle_spacing) if self.model in TWO_AXLE_MODELS else 0.0

    def scaled(self, total_mass: float, speed: float, start_position: float) -> "Vehicle":
        """The same vehicle scaled to ``total_mass`` (kg): every mass, the pitch inertia,
        every stiffness by the same factor, so frequencies and damping ratios are kept;
        new ``speed`` and ``start_position``.  (Traffic of the scanning vehicle's model.)"""
        s = float(total_mass) / self.total_mass
        rear = replace(self.rear, unsprung_mass=self.rear.unsprung_mass * s,
                       suspension_stiffness=self.rear.suspension_stiffness * s,
                       tyre_stiffness=self.rear.tyre_stiffness * s)
        return replace(self, sprung_mass=self.sprung_mass * s, unsprung_mass=self.unsprung_mass * s,
                       suspension_stiffness=self.suspension_stiffness * s, tyre_stiffness=self.tyre_stiffness * s,
                       pitch_inertia=self.pitch_inertia * s, rear=rear, speed=float(speed),
                       start_position=float(start_position))

    def dynamics(self, gravity: float) -> VehicleDynamics:
        """This vehicle as M_z, C_z, K_z, E_k, E_c, F_k, F_c, Ψ, W (module docstring;
        docs/physics.md §3 has the matrices of each model).

        Body DOFs: the bounce z_c of the body centre, and for two axles the pitch θ (about
        +y, positive nose down): the body point above axle j moves by z_c + s_j θ, with
        lever s_j = −d_f (front) and +d_r (rear).  Axle j's suspension force (pushing the
        body up) is F_s,j = k_j (q_u,j − z_c − s_j θ) + c_j (q̇_u,j − ż_c − s_j θ̇), q_u,j
        the axle's displacement: u_j for a rigid wheel, its own DOF with a tyre, whose
        force is F_t,j = k_t,j (u_j − q_u,j) + c_t,j (u̇_j − q̇_u,j).  Contact force: rigid
        wheel f_j = W_j + m_u,j ü_j + F_s,j (the axle's Newton's law); tyre f_j = W_j + F_t,j.
        """
        axles = [a for _, a in self._axles()]
        two = self.model in TWO_AXLE_MODELS
        mv = float(self.sprung_mass)
        if two:
            a, df = float(self.axle_spacing), float(self.front_axle_distance)
            levers = [-df, a - df]
            shares = [(a - df) / a, df / a]   # static share of the body's weight per axle
            positions = [0.0, -a]
            names = ("front", "rear")
            body_dofs = ["body", "pitch"]
        else:
            levers, shares, positions, names, body_dofs = [0.0], [1.0], [0.0], ("",), ["body"]
        tyred = [self.model in TYRE_MODELS and ax.tyre_stiffness > 0.0 for ax in axles]
        dofs = list(body_dofs)
        axle_dof = []
        for name, has_tyre in zip(names, tyred):
            axle_dof.append(len(dofs) if has_tyre else -1)
            if has_tyre:
                dofs.append(f"{name}_axle" if name else "axle")
        m, r = len(dofs), len(axles)
        M, C, K = (np.zeros((m, m)) for _ in range(3))
        Ek, Ec = np.zeros((m, r)), np.zeros((m, r))
        Fk, Fc = np.zeros((r, m)), np.zeros((r, m))
        psi_k, psi_c, psi_m, weight = (np.zeros(r) for _ in range(4))
        M[0, 0] = mv
        if two:
            M[1, 1] = float(self.pitch_inertia)
        for j, (ax, s, share, has_tyre) in enumerate(zip(axles, levers, shares, tyred)):
            mu = 0.0 if self.model == "sprung_mass" else float(ax.unsprung_mass)
            k = float(ax.suspension_stiffness)
            c = 2.0 * float(ax.damping_ratio) * math.sqrt(k * mv * share)
            body = np.zeros(m)         # z_c + s_j θ = body · z
            body[0] = 1.0
            if two:
                body[1] = s
            weight[j] = (mv * share + mu) * gravity
            if has_tyre:
                kt = float(ax.tyre_stiffness)
                ct = 2.0 * float(ax.tyre_damping_ratio) * math.sqrt(kt * mu)
                i = axle_dof[j]
                travel = -body            # q_u − z_c − s θ = travel · z
                travel[i] += 1.0
                K += k * np.outer(travel, travel)
                C += c * np.outer(travel, travel)
                M[i, i] = mu
                K[i, i] += kt
                C[i, i] += ct
                Ek[i, j], Ec[i, j] = kt, ct
                Fk[j, i], Fc[j, i] = -kt, -ct
                psi_k[j], psi_c[j] = kt, ct
            else:
                K += k * np.outer(body, body)
                C += c * np.outer(body, body)
                Ek[:, j], Ec[:, j] = k * body, c * body
                Fk[j, :], Fc[j, :] = -k * body, -c * body
                psi_k[j], psi_c[j], psi_m[j] = k, c, mu
        radius = self.radius
        radii = [radius] + ([float(self.rear.wheel_radius)] if two else [])
        return VehicleDynamics(
            dofs=tuple(dofs), mass=M, damping=C, stiffness=K, contact_stiffness=Ek, contact_damping=Ec,
            force_stiffness=Fk, force_damping=Fc, direct_stiffness=psi_k, direct_damping=psi_c,
            direct_mass=psi_m, static_load=weight, contact_position=np.array(positions),
            radius=np.array(radii), axle_dof=np.array(axle_dof, dtype=np.int64), axle_names=names,
            reference_offset=-float(self.front_axle_distance) if two else 0.0)

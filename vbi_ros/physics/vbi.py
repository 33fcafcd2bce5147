"""Coupled vehicle-bridge interaction: Newmark integration of vehicles crossing a bridge.

Every vehicle (:meth:`Vehicle.dynamics <vbi_ros.physics.vehicle.Vehicle.dynamics>`) is a
linear system of internal DOFs z coupled to the bridge at its contacts j (one per wheel),

    vehicle:         M_z z̈ + C_z ż + K_z z = E_k u + E_c u̇
    contact force:   f_j = W_j + F_k z + F_c ż + Ψ_k,j u_j + Ψ_c,j u̇_j + Ψ_m,j ü_j
    bridge:          [m_b]{q̈_b} + [c_b]{q̇_b} + [k_b]{q_b} = −Σ_j f_j {p_j}

where u_j is the displacement of contact j's wheel path, the deck under the wheel plus
its lift (Eq. 22.5),

    u_j = {N_j}ᵀ{q_b} + r̄_j,
    u̇_j = {N_j}ᵀ{q̇_b} + v_j{N_j'}ᵀ{q_b} + v_j r̄_j',
    ü_j = {N_j}ᵀ{q̈_b} + 2v_j{N_j'}ᵀ{q̇_b} + v_j²{N_j''}ᵀ{q_b} + v_j² r̄_j'',

(docs/physics.md §3; dx̄_c/dt is taken as v, as the paper does), {N_j} the bridge's shape
functions at the contact point x̄_j and {p_j} = {N_j} + Δx_j{N_j'} its load vector (the
contact moment M_c = f_c Δx of Eq. 22.4; {p} = {N} when ``Vehicle.contact_moment`` is
off), f_j compressive positive.  The load acts only while the contact point is on the
deck.  For the paper's vehicle (one rigid wheel: z = q_v, f = (m_v + m_u)g + m_v q̈_v +
m_u q̈_u) this is exactly the matrix form M, C, K, F of Eqs. (22.7)-(22.10), which
:meth:`VbiStepper.paper_matrices` builds literally; :meth:`VbiStepper.system_matrices`
assembles the general form densely.  The first vehicle is the scanning one (its sensors
are reported), the others are traffic.

The bridge is any :class:`~vbi_ros.physics.bridge.BridgeModel`: finite elements
(:class:`~vbi_ros.physics.beam.Bridge`, {N} the Hermitian shape functions of the contact
element's 4 DOFs) or modal (:class:`~vbi_ros.physics.modal.ModalBridge`, {N} the mode
shapes at x̄_c, every mode).

Solution per internal step (Newmark average acceleration, β = 1/4, γ = 1/2; ``method``
"fast" runs the same arithmetic compiled by numba in :mod:`._fast`, "banded" in numpy/
LAPACK, "dense" by a dense solve of the assembled system): the effective matrix is the
constant banded bridge matrix K̂_b = a0[m_b] + a1[c_b] + [k_b] (factorised once, LAPACK
``dpbtrf``; diagonal for the modal bridge) plus the vehicles' coupling.  Each vehicle is
condensed (its effective matrix a0 M_z + a1 C_z + K_z is constant), which makes every
contact force affine in the new bridge state, f = c + Gᵀ{q_b}: the r_a contacts on the
deck add the rank-r_a update P Gᵀ (P = [p_1 … p_r_a]).  The Woodbury formula solves
(K̂_b + P Gᵀ) q = b exactly from r_a + 1 banded solves (b and each {p_j}, ``dpbtrs``) and
an r_a × r_a capacitance matrix I + Gᵀ K̂_b⁻¹ P (for one contact, the Sherman-Morrison
formula of the paper's case), so the cost per step stays O(DOFs) (docs/physics.md §4).
The stiffness-proportional part β_K[k_b] of the damping never multiplies a vector: with
[c_b] = a_M[m_b] + β_K[k_b] + D (Rayleigh and explicit parts, BridgeModel) and
s = 1/(1 + a1β_K), β = β_K s,

    K̂_b⁻¹([m_b]ā + [c_b]v̄) = K̂_b⁻¹([m_b](ā + (s a_M − a0 β) v̄) + s D v̄) + β v̄

(exact algebra; [k_b]v̄ of a fine mesh cancels to a few digits, which raised the noise
floor of the contact response tenfold at 1500 elements).

Road input: the wheel lift r̄ and offset Δx of each contact come from
:mod:`vbi_ros.physics.envelope` at every internal step's wheel-centre position; r̄' and
r̄'' are central differences at spacing v·Δt_int (which also turns a slope kink of the
envelope into the right impulse).  For point contact (R = 0) the profile's own r, r', r''
are used (:func:`~vbi_ros.physics.road.profile_derivatives`), unless the profile
has slope kinks on the path (a linear-interpolated file road: ``road.breakpoints``); then
r' and r'' are the same central differences of r, so each kink's Dirac mass in r'' enters
as the right impulse instead of being dropped.

Conventions: docs/conventions.md.  Accelerations reported are kinematic (no gravity).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Callable, Sequence

import numpy as np

from .linalg import cho_solve_banded, cholesky_banded

if TYPE_CHECKING:  # pragma: no cover
    from .bridge import BridgeModel
    from .road import RoadProfile
from .vehicle import Vehicle

__all__ = ["AxleSample", "SensorSample", "VbiStepper", "SAMPLE_FIELDS", "AXLE_FIELDS", "SENSOR_SAMPLING",
           "resolved_method", "samples_from_columns"]

# Newmark average acceleration
BETA = 0.25
GAMMA = 0.5


@dataclass
class AxleSample:
    """One axle of a two-axle scanning vehicle at a sensor instant (SI, upward positive).

    ``x_center`` its wheel centre (m); ``x_contact`` its contact point x̄ (m);
    ``wheel_lift`` r̄ (m); ``axle_disp``/``axle_vel``/``axle_acc`` the axle's q_u, q̇_u and
    what its accelerometer reports (m, m/s, m/s²; kinematic, ``sensor_sampling``);
    ``contact_force`` f (N, compressive positive, includes the weight on the wheel);
    ``contact_disp``/``contact_acc`` the wheel path u = {N}ᵀ{q_b} + r̄ and its ü (m,
    m/s²; ü sampled as the accelerometers, ``sensor_sampling``): the same as the axle's
    for a rigid wheel, the far end of the tyre for a tyred one.
    """

    x_center: float
    x_contact: float
    wheel_lift: float
    axle_disp: float
    axle_vel: float
    axle_acc: float
    contact_force: float
    contact_disp: float
    contact_acc: float


@dataclass
class SensorSample:
    """State of the vehicle-bridge system at one sensor instant (SI, upward positive).

    ``t`` s; ``x_center`` the vehicle's reference position (m): the wheel centre x_c of
    a single-axle vehicle, the body centre of a two-axle one; ``x_contact`` contact
    point x̄_c (m); ``wheel_lift`` r̄(x_c) (m); ``body_disp``/``axle_disp`` q_v/q_u (m,
    from the static equilibrium on a flat rigid road; q_v of the body centre);
    ``body_acc``/``axle_acc`` what the accelerometers report (m/s², kinematic, no
    gravity): q̈_v/q̈_u at the instant t with ``sensor_sampling="point"``, through the
    anti-alias filter with ``"filtered"``, their mean over the sensor period (t − Δt, t]
    with ``"average"``; ``body_vel``/``axle_vel`` q̇_v/q̇_u (m/s; for a rigid wheel q̇_u
    = {N}ᵀ{q̇_b} + v{N′}ᵀ{q_b} + v r̄′, the time derivative of Eq. 22.5);
    ``contact_force`` f_c (N, compressive positive, includes the weight, from the
    instantaneous state); ``bridge_mid_disp``/``bridge_mid_vel``/``bridge_mid_acc``
    midspan w, ẇ, ẅ (m, m/s, m/s²); ``speed`` v (m/s); ``on_bridge`` whether a contact
    point of the vehicle is on the bridge; ``contact_disp``/``contact_acc`` the wheel
    path u and ü (:class:`AxleSample`).  For a two-axle vehicle the axle fields are the
    front axle's, ``axles`` holds both (front, rear) and ``pitch`` θ (rad, about +y:
    positive nose down, REP 103), ``pitch_rate`` θ̇ (rad/s; filtered as the
    accelerometers, with ``"average"`` its mean over the period, as an integrating gyro)
    and ``pitch_acc`` θ̈ (rad/s²) are set (0 for one axle).
    """

    t: float
    x_center: float
    x_contact: float
    wheel_lift: float
    body_disp: float
    body_acc: float
    axle_disp: float
    axle_acc: float
    body_vel: float
    axle_vel: float
    contact_force: float
    bridge_mid_disp: float
    bridge_mid_vel: float
    bridge_mid_acc: float
    speed: float
    on_bridge: bool
    contact_disp: float = 0.0
    contact_acc: float = 0.0
    pitch: float = 0.0
    pitch_rate: float = 0.0
    pitch_acc: float = 0.0
    axles: tuple[AxleSample, ...] = ()


#: the scalar fields of a SensorSample (the arrays of :meth:`VbiStepper.run`)
SAMPLE_FIELDS = tuple(f.name for f in fields(SensorSample) if f.name != "axles")
#: the fields of an AxleSample (``run`` names them ``<axle>_<field>``: ``front_axle_acc``)
AXLE_FIELDS = tuple(f.name for f in fields(AxleSample))
#: samples integrated between two progress reports of :meth:`VbiStepper.run`
PROGRESS_CHUNK = 65536
#: samples :meth:`VbiStepper.advance` integrates at once
STREAM_BLOCK = 64
#: what the accelerometers report: through the anti-alias filter, the instantaneous
#: value, or the mean over the period (:class:`VbiStepper`)
SENSOR_SAMPLING = ("filtered", "point", "average")


def samples_from_columns(columns, axle_names: Sequence[str]) -> list[SensorSample]:
    """Every row of ``columns`` (the outputs of :meth:`VbiStepper.run` as lists of Python
    values, named as :attr:`VbiStepper.output_fields`) as a :class:`SensorSample`;
    ``axle_names`` the prefixes of its per-axle columns (``front``, ``rear``; empty for one
    axle).  Built positionally, a whole block at once (the streaming path)."""
    scalars = [columns[name] for name in SAMPLE_FIELDS]
    if axle_names:
        per_axle = [list(map(AxleSample, *[columns[f"{a}_{f}"] for f in AXLE_FIELDS])) for a in axle_names]
        axles = list(zip(*per_axle))
    else:
        axles = [()] * len(columns["t"])
    return list(map(SensorSample, *scalars, axles))


def resolved_method(method: str) -> str:
    """``method`` with ``"auto"`` resolved: ``"fast"`` (the compiled kernel) if numba can be
    imported, else ``"banded"``; any other value as given."""
    if method == "auto":
        from ._fast import fast_available

        return "fast" if fast_available() else "banded"
    return method


def _block_diagonal(blocks: Sequence[np.ndarray]) -> np.ndarray:
    """The block-diagonal matrix of 2-D ``blocks`` (float64; the block itself when one):
    ``scipy.linalg.block_diag``, which a run would otherwise import (0.2-0.3 s) for this
    alone (physics/linalg.py)."""
    if len(blocks) == 1:
        return np.array(blocks[0], dtype=float, ndmin=2)
    blocks = [np.array(b, dtype=float, ndmin=2) for b in blocks]
    out = np.zeros((sum(b.shape[0] for b in blocks), sum(b.shape[1] for b in blocks)))
    i = j = 0
    for b in blocks:
        out[i:i + b.shape[0], j:j + b.shape[1]] = b
        i += b.shape[0]
        j += b.shape[1]
    return out


class VbiStepper:
    """Streaming integrator of vehicles crossing a bridge.

    ``vehicle`` is the scanning vehicle, ``traffic`` more vehicles on the same bridge in
    the same run (each with its own speed and start position; coupled to the bridge in
    the same step, not reported).  ``time_step`` is the sensor period (s); each sensor
    period is integrated in ``substeps`` equal internal Newmark steps.  ``duration`` (s)
    fixes the pass length; 0 means until the scanning vehicle's last wheel centre leaves
    the bridge (x_c > L).  Use :meth:`advance` for sample-by-sample streaming (a ROS
    node) or :meth:`run` for a whole pass as arrays; both run the same code.
    :meth:`reset` starts the pass again from the initial state: bridge at rest, every
    vehicle in static equilibrium on the road under its wheels, its body at rest and any
    tyred axle moving with its wheel path (:meth:`reset`).

    ``sensor_sampling`` is what the accelerometers report at each sensor instant t:
    ``"point"`` the instantaneous accelerations (the paper's Newmark output);
    ``"filtered"`` the accelerations (and a two-axle body's gyro) through the sensor's
    anti-alias low-pass (:func:`~vbi_ros.physics.sensor.anti_alias_sos`) run at the
    integrator's rate, every internal step's value its input, its state set to steady
    state for the first sample's values (the sensor had been running before t = 0); with
    one sub-step it is the point value (nothing above the sensor's Nyquist frequency to
    remove); or ``"average"`` their mean over the preceding sensor period, Δq̇/Δt (an
    integrating accelerometer: gain |sinc(fΔt)|, zero at every multiple of 1/Δt; delay
    Δt/2; the sample at t = 0 is a point value).  Positions, velocities, forces and the
    bridge's midspan truth are instantaneous in every mode.
    """

    def __init__(self, bridge: BridgeModel, vehicle: Vehicle, road: RoadProfile, *, time_step: float = 1e-3,
                 substeps: int = 1, gravity: float = 9.81, duration: float = 0.0,
                 method: str = "auto", sensor_sampling: str = "point", traffic: Sequence[Vehicle] = ()) -> None:
        if time_step <= 0 or substeps < 1:
            raise ValueError("time_step must be > 0 and substeps >= 1")
        if sensor_sampling not in SENSOR_SAMPLING:
            raise ValueError(f"sensor_sampling must be one of {SENSOR_SAMPLING}, got {sensor_sampling!r}")
        self.sensor_sampling = sensor_sampling
        method = resolved_method(method)
        if method not in ("fast", "banded", "dense"):
            raise ValueError("method must be 'auto', 'fast', 'banded' or 'dense'")
        self.bridge = bridge
        self.vehicle = vehicle
        self.traffic = tuple(traffic)
        self.road = road
        self.time_step = float(time_step)
        self.substeps = int(substeps)
        self.gravity = float(gravity)
        self.method = method
        self.dt = self.time_step / self.substeps
        v = vehicle.speed
        if duration > 0:
            self.n_samples = int(round(duration / self.time_step)) + 1
        else:
            travel = bridge.length + vehicle.axle_span - vehicle.start_position
            if travel <= 0:
                raise ValueError("start_position is beyond the bridge; give a duration")
            self.n_samples = int(math.floor(travel / v / self.time_step + 1e-9)) + 1
        self.n_steps = (self.n_samples - 1) * self.substeps

        # Newmark constants
        dt = self.dt
        self.a0 = 1.0 / (BETA * dt * dt)
        self.a1 = GAMMA / (BETA * dt)
        self.a2 = 1.0 / (BETA * dt)
        self.a3 = 1.0 / (2 * BETA) - 1.0
        self.a4 = GAMMA / BETA - 1.0
        self.a5 = dt * (GAMMA / (2 * BETA) - 1.0)

        # constant effective bridge matrix K̂_b = (a0 + a1 a_M) M + a1 D + (1 + a1 β_K) K,
        # banded Cholesky ([c_b] = a_M M + β_K K + D: BridgeModel)
        a_m, beta_k = float(bridge.damping_mass_factor), float(bridge.damping_stiffness_factor)
        self._has_damping = bool(np.any(bridge.damping_banded != 0.0))
        self._damping_scale = 1.0 / (1.0 + self.a1 * beta_k)
        self._velocity_shift = beta_k * self._damping_scale
        self._mass_shift = self.a0 * self._velocity_shift - self._damping_scale * a_m
        keff = bridge.stiffness_banded * (1.0 + self.a1 * beta_k) + bridge.mass_banded * (self.a0 + self.a1 * a_m)
        if self._has_damping:
            keff = keff + bridge.damping_banded * self.a1
        try:
            self._keff_chol = cholesky_banded(keff)
        except np.linalg.LinAlgError as exc:
            raise np.linalg.LinAlgError(f"effective bridge matrix not positive definite ({exc})") from None
        try:
            self._mass_chol = cholesky_banded(bridge.mass_banded)
        except np.linalg.LinAlgError as exc:
            raise np.linalg.LinAlgError(f"bridge mass matrix not positive definite ({exc})") from None
        self._mid = bridge.interpolation(0.5 * bridge.length)
        self._vehicle_tables()
        self._sensor_filter_design()
        self._road_input()
        self.reset()

    # ------------------------------------------------------------ vehicles
    def _vehicle_tables(self) -> None:
        """Every vehicle's matrices stacked (DOFs and contacts of the scanning vehicle
        first) and the constants of its condensation (StepperTables, docs/physics.md §4)."""
        self.vehicles = (self.vehicle, *self.traffic)
        dyn = [veh.dynamics(self.gravity) for veh in self.vehicles]
        self.scan = dyn[0]
        r = sum(d.n_contacts for d in dyn)
        m = sum(d.n_dofs for d in dyn)
        self._mass_z = _block_diagonal([d.mass for d in dyn])
        self._damping_z = _block_diagonal([d.damping for d in dyn])
        self._stiffness_z = _block_diagonal([d.stiffness for d in dyn])
        self._contact_stiffness = _block_diagonal([d.contact_stiffness for d in dyn])
        self._contact_damping = _block_diagonal([d.contact_damping for d in dyn])
        self._force_stiffness = _block_diagonal([d.force_stiffness for d in dyn])
        self._force_damping = _block_diagonal([d.force_damping for d in dyn])
        self._direct = np.stack([np.concatenate([d.direct_stiffness for d in dyn]),
                                 np.concatenate([d.direct_damping for d in dyn]),
                                 np.concatenate([d.direct_mass for d in dyn])], axis=1)
        self._weight = np.concatenate([d.static_load for d in dyn])
        self._speed = np.concatenate([np.full(d.n_contacts, veh.speed) for veh, d in zip(self.vehicles, dyn)])
        self._x0 = np.concatenate([veh.start_position + d.contact_position for veh, d in zip(self.vehicles, dyn)])
        self._radius = np.concatenate([d.radius for d in dyn])
        self._moment = np.concatenate([np.full(d.n_contacts, bool(veh.contact_moment))
                                       for veh, d in zip(self.vehicles, dyn)])
        offsets = np.cumsum([0] + [d.n_dofs for d in dyn])
        #: per contact, the index in z of its (tyred) axle, -1 for a rigid wheel
        self._axle_dof = np.concatenate([np.where(d.axle_dof >= 0, d.axle_dof + o, -1) for d, o in zip(dyn, offsets)])
        # condensation: A = a0 M_z + a1 C_z + K_z (block diagonal, inverted per vehicle)
        a0, a1 = self.a0, self.a1
        self._ainv = _block_diagonal([np.linalg.inv(a0 * d.mass + a1 * d.damping + d.stiffness) for d in dyn])
        self._response = np.stack([self._ainv @ self._contact_stiffness, self._ainv @ self._contact_damping], axis=2)
        self._phi = self._force_stiffness + a1 * self._force_damping
        self._coupling = np.zeros((r, r, 3))
        self._coupling[:, :, 0] = self._phi @ self._response[:, :, 0] + np.diag(self._direct[:, 0])
        self._coupling[:, :, 1] = self._phi @ self._response[:, :, 1] + np.diag(self._direct[:, 1])
        self._coupling[:, :, 2] = np.diag(self._direct[:, 2])
        self.n_contacts, self.n_vehicle_dofs = r, m
        #: the prefixes of the per-axle output fields (two axles: front, rear; else none)
        self._axle_prefixes = tuple(a for a in self.scan.axle_names if a)
        self._zs = np.zeros((3, m))          # (z, ż, z̈) of every vehicle DOF

    def _sensor_filter_design(self) -> None:
        """The anti-alias sections and the sample-row columns they filter (``filtered``
        with sub-steps): every z̈ and each contact's ü of the scanning vehicle (the
        ``*_acc`` sensor fields), and the body's pitch rate when it has one
        (:func:`~vbi_ros.physics.sensor.sensor_fields`)."""
        self._filter_sos = None
        if self.sensor_sampling != "filtered" or self.substeps == 1:
            return
        from .sensor import anti_alias_sos, anti_alias_steady_state

        ms, rs = self.scan.n_dofs, self.scan.n_contacts
        columns = list(range(2 * ms, 3 * ms)) + [3 * ms + 4 * j + 2 for j in range(rs)]
        if "pitch" in self.scan.dofs:
            columns.append(ms + self.scan.dofs.index("pitch"))
        self._filter_sos = np.ascontiguousarray(anti_alias_sos(1.0 / self.time_step, self.substeps))
        self._filter_zi_unit = anti_alias_steady_state(1.0 / self.time_step, self.substeps)
        self._filter_columns = np.array(sorted(columns), dtype=np.int64)

    # ------------------------------------------------------------ road input
    def _road_input(self) -> None:
        """Wheel lift, its derivatives and Δx of every contact at every internal step."""
        k = np.arange(-1, self.n_steps + 2)
        # (steps, contacts) each, without the guard points used for differencing
        fields = [np.empty((self.n_steps + 1, self.n_contacts)) for _ in range(5)]
        for j in range(self.n_contacts):
            for field, column in zip(fields, self._contact_road(j, k)):
                field[:, j] = column[1:-1]
        self.contact_center, self.lift, self.lift_slope, self.lift_curvature, self.contact_offset = fields
        self.moment_offset = np.where(self._moment[None, :], self.contact_offset, 0.0)
        #: the scanning vehicle's reference position (wheel centre, or body centre of two axles)
        self.x_center = self.vehicle.start_position + self.scan.reference_offset + \
            self.vehicle.speed * self.dt * k[1:-1]
        self._contact_tables()
        self._fast_args = None

    def _contact_road(self, j: int, k: np.ndarray):
        """(x_c, r̄, r̄', r̄'', Δx) of contact j at internal steps k."""
        v = float(self._speed[j])
        xc = self._x0[j] + v * self.dt * k
        radius = float(self._radius[j])
        if radius > 0.0:
            from .envelope import lift_derivatives, wheel_envelope

            path = wheel_envelope(self.road, xc, radius)
            d1, d2 = lift_derivatives(path.wheel_lift, v * self.dt)
            return xc, path.wheel_lift, d1, d2, path.contact_offset
        # roads need not derive from RoadProfile: one without breakpoints() has no kinks
        breakpoints = getattr(self.road, "breakpoints", None)
        if breakpoints is not None and breakpoints(float(xc[0]), float(xc[-1])).size:
            # slope kinks (a linear-interpolated file): r'' is a sum of Dirac masses
            # there, which road.curvature() cannot return; differencing r along the
            # path spreads each over one step with the right impulse (the point
            # follows the polyline in velocity as well as in position)
            from .envelope import lift_derivatives

            lift = self.road.height(xc)
            d1, d2 = lift_derivatives(lift, v * self.dt)
        else:
            from .road import profile_derivatives

            # r, r', r'' (Taylor tiles of a smooth road: within 1e-15 m of the sums)
            lift, d1, d2 = profile_derivatives(self.road, xc, 2)
        return xc, lift, d1, d2, np.zeros_like(xc)

    def _contact_tables(self) -> None:
        """The contact points x̄_c + Δx of every internal step (``_contact_x``, (steps,
        contacts)) and {N}, {N'}, {N''} there ({p}: :attr:`_p`).

        Stored as (steps, contacts, width) arrays over the contact DOFs
        (``bridge.contact_shapes``: width 4 for finite elements, all modes for the modal
        bridge).  Constrained DOFs and contacts off the bridge point at the "ground"
        index n (state vectors carry one extra, always-zero entry) with zero weight, so
        no step needs a special case.  For a bridge of sine modes (``sine_modes``: the
        undamaged modal bridge) or of Hermitian elements (``hermite_elements``: the finite
        element one) the compiled step evaluates them at the contact point itself
        (``_shapes_in_step``), and the tables are made only if something else asks for
        them (the numpy paths).
        """
        b = self.bridge
        xbar = self.contact_center + self.contact_offset
        self._contact_x = np.ascontiguousarray(xbar)
        self._shape_tables = None
        self._load_vectors = None
        self._on_bridge = (xbar >= 0.0) & (xbar <= b.length)
        self._shapes_in_step = self.method == "fast" and bool(getattr(b, "sine_modes", False)
                                                              or getattr(b, "hermite_elements", False))
        if not self._shapes_in_step:
            self._contact_shape_tables()

    def _contact_shape_tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(dofs, N, N1, N2), each (steps, contacts, width): :meth:`_contact_tables`."""
        if self._shape_tables is None:
            steps, r = self._contact_x.shape
            dofs, N, N1, N2 = self.bridge.contact_shapes(self._contact_x.ravel())
            shape = (steps, r, dofs.shape[1])
            self._shape_tables = tuple(a.reshape(shape) for a in (dofs, N, N1, N2))
        return self._shape_tables

    #: the tables one by one: DOF index, {N}, {N'}, {N''} (steps, contacts, width)
    _dofs = property(lambda self: self._contact_shape_tables()[0])
    _N = property(lambda self: self._contact_shape_tables()[1])
    _N1 = property(lambda self: self._contact_shape_tables()[2])
    _N2 = property(lambda self: self._contact_shape_tables()[3])

    @property
    def _p(self) -> np.ndarray:
        """{p} = {N} + Δx{N'} at every contact point of every internal step (steps,
        contacts, width), formed when first asked for (the numpy paths; the compiled
        kernel forms it in the step)."""
        if self._load_vectors is None:
            p = np.multiply(self._N1, self.moment_offset[:, :, None])
            p += self._N
            self._load_vectors = p
        return self._load_vectors

    # ------------------------------------------------------------ state
    def reset(self) -> None:
        """Initial state of a pass (t = 0): see the class docstring.

        Vehicles: K_z z = E_k u (springs at their static length over the road), the body at
        rest and a tyred axle moving with its wheel path (ż = u̇_j = v_j r̄_j', the tyre
        neither deflected nor deflecting: a rigid wheel's start in the limit of a stiff
        tyre), M_z z̈ = E_c u̇ − C_z ż.
        Bridge at rest; its acceleration from ([m_b] + Σ_j Ψ_m,j {p_j}{N_j}ᵀ){q̈_b} = −Σ_j f_j⁰{p_j},
        f_j⁰ = W_j + F_k z + Ψ_k,j u_j + Ψ_c,j u̇_j + Ψ_m,j v_j² r̄_j'' (the contacts on the
        deck; a Woodbury solve on the banded mass).
        """
        n = self.bridge.n_dof
        self.k = 0
        self._last_sensor: dict | None = None   # the last sample's velocities ("average")
        self._filter = None                     # the anti-alias state, set by the first sample
        self._block: dict[str, list] | None = None   # samples advance() integrated ahead
        self._block_next = 0
        self._block_samples: list[SensorSample] = []
        # one extra "ground" entry (index n) that stays 0: see _contact_tables
        self.u = np.zeros(n + 1)
        self.vel = np.zeros(n + 1)
        self.acc = np.zeros(n + 1)
        self._modal_state = None                # the compiled modal-basis step's (q, q̇, q̈)
        u0 = self.lift[0]
        ud0 = self._speed * self.lift_slope[0]
        zs = self._zs
        zs[0] = np.linalg.solve(self._stiffness_z, self._contact_stiffness @ u0)
        zs[1] = 0.0
        tyred = self._axle_dof >= 0
        zs[1, self._axle_dof[tyred]] = ud0[tyred]
        zs[2] = np.linalg.solve(self._mass_z, self._contact_damping @ ud0 - self._damping_z @ zs[1])
        act = np.flatnonzero(self._on_bridge[0])
        if act.size:
            psi_k, psi_c, psi_m = self._direct.T
            f0 = (self._weight + self._force_stiffness @ zs[0] + psi_k * u0 + psi_c * ud0
                  + psi_m * self._speed**2 * self.lift_curvature[0])[act]
            if self._shape_tables is not None:
                dofs, N, N1 = self._dofs[0, act], self._N[0, act], self._N1[0, act]
            else:       # the sine modes without tables: the values their first row would hold
                dofs, N, N1, _ = self.bridge.contact_shapes(self._contact_x[0, act])
            p = N + self.moment_offset[0, act, None] * N1
            rhs = np.zeros((n + 1, act.size))
            for col in range(act.size):
                np.add.at(rhs[:, col], dofs[col], p[col])
            w = cho_solve_banded(self._mass_chol, rhs[:n])
            w = np.vstack([w, np.zeros((1, act.size))])
            y = -(w @ f0)
            g = psi_m[act, None] * N                           # rows of Gᵀ on the contact DOFs
            cap = np.eye(act.size) + np.stack([np.einsum("jw,jw->j", g, w[dofs, b]) for b in range(act.size)],
                                              axis=1)
            lam = np.linalg.solve(cap, np.einsum("jw,jw->j", g, y[dofs]))
            self.acc = y - w @ lam
        self._sample_ready = True

    @property
    def z(self) -> np.ndarray:
        """Displacements of every vehicle DOF (the scanning vehicle's first), m or rad."""
        return self._zs[0]

    @property
    def zd(self) -> np.ndarray:
        return self._zs[1]

    @property
    def zdd(self) -> np.ndarray:
        return self._zs[2]

    @property
    def qv(self) -> float:
        """Body displacement q_v of the scanning vehicle (its body centre), m."""
        return float(self._zs[0, 0])

    @property
    def vv(self) -> float:
        return float(self._zs[1, 0])

    @property
    def av(self) -> float:
        return float(self._zs[2, 0])

    @property
    def time(self) -> float:
        return self.k * self.dt

    @property
    def finished(self) -> bool:
        """True when every sample of the pass has been returned."""
        pending = self._block is not None and self._block_next < len(self._block["t"])
        return self.k >= self.n_steps and not self._sample_ready and not pending

    # ------------------------------------------------------------ stepping
    def _step(self) -> None:
        """One internal Newmark step k -> k+1 (banded + Woodbury; :mod:`._fast` docstring)."""
        from scipy.linalg import blas, lapack  # the reference path: scipy's BLAS and LAPACK

        a0, a1, a2, a3, a4, a5 = self.a0, self.a1, self.a2, self.a3, self.a4, self.a5
        u, vel, acc = self.u, self.vel, self.acc
        abar = a0 * u + a2 * vel + a3 * acc
        vbar = a1 * u + a4 * vel + a5 * acc
        # [m_b] ā + [c_b] v̄ with [c_b] = a_M [m_b] + β_K [k_b] + D, [k_b] v̄ kept implicit
        # (module docstring)
        u_band = self.bridge.bandwidth
        rhs = blas.dsbmv(u_band, 1.0, self.bridge.mass_banded, abar - self._mass_shift * vbar)
        if self._has_damping:
            rhs = blas.dsbmv(u_band, self._damping_scale, self.bridge.damping_banded, vbar, beta=1.0, y=rhs)
        k1 = self.k + 1
        dofs, N, N1, N2, p = self._dofs[k1], self._N[k1], self._N1[k1], self._N2[k1], self._p[k1]
        v = self._speed
        # parts of each contact's (u, u̇, ü) from the old state and the road
        uh = np.stack([self.lift[k1],
                       v * self.lift_slope[k1] - np.einsum("jw,jw->j", N, vbar[dofs]),
                       v * v * self.lift_curvature[k1] - np.einsum("jw,jw->j", N, abar[dofs])
                       - 2.0 * v * np.einsum("jw,jw->j", N1, vbar[dofs])], axis=1)
        z, zd, zdd = self._zs
        az = a0 * z + a2 * zd + a3 * zdd
        vz = a1 * z + a4 * zd + a5 * zdd
        zh = self._ainv @ (self._mass_z @ az + self._damping_z @ vz) + self._response[:, :, 0] @ uh[:, 0] \
            + self._response[:, :, 1] @ uh[:, 1]
        c = self._weight - self._force_damping @ vz + self._phi @ zh + np.einsum("jt,jt->j", self._direct, uh)
        act = np.flatnonzero(self._on_bridge[k1])
        n = rhs.size
        nq = np.zeros((self.n_contacts, 3))
        if act.size:
            rr = np.zeros((n + 1, act.size + 1))
            rr[:n, 0] = rhs
            for col, j in enumerate(act, start=1):
                np.add.at(rr[:, col], dofs[j], p[j])
            sol, _ = lapack.dpbtrs(self._keff_chol, rr[:n])
            sol = np.vstack([sol, np.zeros((1, act.size + 1))])
            w = sol[:, 1:]
            yhat = sol[:, 0] + self._velocity_shift * vbar - w @ c[act]
            va = v[act, None]
            rows = np.stack([N[act], a1 * N[act] + va * N1[act],
                             a0 * N[act] + 2.0 * a1 * va * N1[act] + va * va * N2[act]], axis=1)  # (l, 3, w)
            d = dofs[act]
            ky = np.einsum("ltw,lw->lt", rows, yhat[d])
            kw = np.einsum("ltw,lwb->blt", rows, w[d])
            coupling = self._coupling[np.ix_(act, act)]
            cap = np.eye(act.size) + np.einsum("jlt,blt->jb", coupling, kw)
            lam = np.linalg.solve(cap, np.einsum("jlt,lt->j", coupling, ky))
            u_new = yhat - w @ lam
            nq[act] = ky - np.einsum("b,blt->lt", lam, kw)
        else:
            zz, _ = lapack.dpbtrs(self._keff_chol, rhs[:, None], overwrite_b=1)
            u_new = np.append(zz[:, 0], 0.0) + self._velocity_shift * vbar
        z_new = zh + self._response[:, :, 0] @ nq[:, 0] + self._response[:, :, 1] @ nq[:, 1]
        self._newmark_update(u_new, z_new)
        self.k = k1

    def _newmark_update(self, u_new: np.ndarray, z_new: np.ndarray) -> None:
        """Accelerations and velocities of the new bridge and vehicle displacements."""
        a0, a1, a2, a3, a4, a5 = self.a0, self.a1, self.a2, self.a3, self.a4, self.a5
        du = u_new - self.u
        acc = a0 * du - a2 * self.vel - a3 * self.acc
        self.vel = a1 * du - a4 * self.vel - a5 * self.acc
        self.acc = acc
        self.u = u_new
        z, zd, zdd = self._zs
        dq = z_new - z
        zdd_new = a0 * dq - a2 * zd - a3 * zdd
        self._zs[1] = a1 * dq - a4 * zd - a5 * zdd
        self._zs[2] = zdd_new
        self._zs[0] = z_new

    def _step_dense(self) -> None:
        """The same step by a dense solve of the assembled system (reference/bench)."""
        k1 = self.k + 1
        M, C, K, F = self.system_matrices(k1)
        a0, a1, a2, a3, a4, a5 = self.a0, self.a1, self.a2, self.a3, self.a4, self.a5
        n, m = self.bridge.n_dof, self.n_vehicle_dofs
        x = np.concatenate([self._zs[0], self.u[:n]])
        xd = np.concatenate([self._zs[1], self.vel[:n]])
        xdd = np.concatenate([self._zs[2], self.acc[:n]])
        lhs = a0 * M + a1 * C + K
        rhs = F + M @ (a0 * x + a2 * xd + a3 * xdd) + C @ (a1 * x + a4 * xd + a5 * xdd)
        x_new = np.linalg.solve(lhs, rhs)
        self._newmark_update(np.append(x_new[m:], 0.0), x_new[:m])
        self.k = k1

    def _contact_vectors(self, k: int, j: int):
        """{N}, {N'}, {N''}, {p} of contact j at step k as full bridge-DOF vectors."""
        n = self.bridge.n_dof
        out = []
        for table in (self._N, self._N1, self._N2, self._p):
            full = np.zeros(n + 1)
            np.add.at(full, self._dofs[k, j], table[k, j])
            out.append(full[:n])
        return out

    def system_matrices(self, k: int):
        """Dense M, C, K, F at internal step k of the assembled system, unknowns
        (z of every vehicle, {q_b}) (docs/physics.md §3):

        vehicle rows  M_z z̈ + C_z ż + K_z z − E_k u − E_c u̇ = 0, u_j = {N_j}ᵀq + r̄_j;
        bridge rows   [m_b]q̈ + [c_b]q̇ + [k_b]q + Σ_j f_j {p_j} = 0 with
        f_j = W_j + F_k z + F_c ż + Ψ_k u_j + Ψ_c u̇_j + Ψ_m ü_j and u̇_j, ü_j the time
        derivatives of the wheel path (module docstring), every term written out.
        """
        b = self.bridge
        n, m = b.n_dof, self.n_vehicle_dofs
        M, C, K = (np.zeros((m + n, m + n)) for _ in range(3))
        F = np.zeros(m + n)
        M[:m, :m], C[:m, :m], K[:m, :m] = self._mass_z, self._damping_z, self._stiffness_z
        M[m:, m:] = b.mass.toarray()
        C[m:, m:] = b.damping.toarray()
        K[m:, m:] = b.stiffness.toarray()
        for j in range(self.n_contacts):
            v = self._speed[j]
            lift, slope, curv = self.lift[k, j], self.lift_slope[k, j], self.lift_curvature[k, j]
            Nf, N1f, N2f, pf = self._contact_vectors(k, j)
            ek, ec = self._contact_stiffness[:, j], self._contact_damping[:, j]
            psi_k, psi_c, psi_m = self._direct[j]
            C[:m, m:] -= np.outer(ec, Nf)
            K[:m, m:] -= np.outer(ek, Nf) + v * np.outer(ec, N1f)
            F[:m] += ek * lift + ec * v * slope
            M[m:, m:] += psi_m * np.outer(pf, Nf)
            C[m:, :m] += np.outer(pf, self._force_damping[j])
            C[m:, m:] += np.outer(pf, psi_c * Nf + 2 * v * psi_m * N1f)
            K[m:, :m] += np.outer(pf, self._force_stiffness[j])
            K[m:, m:] += np.outer(pf, psi_k * Nf + v * psi_c * N1f + v * v * psi_m * N2f)
            F[m:] -= (self._weight[j] + psi_k * lift + psi_c * v * slope + psi_m * v * v * curv) * pf
        return M, C, K, F

    def paper_matrices(self, k: int):
        """The paper's dense M, C, K, F (Eqs. 22.6-22.10) at internal step k, unknowns
        (q_v, {q_b}), for a single-axle vehicle on rigid wheels without traffic:

        M = [[m_v, 0], [m_v{p}, [m_b] + m_u{p}{N}^T]],
        C = [[c_v, −c_v{N}^T], [0, [c_b] + 2v m_u{p}{N'}^T]],
        K = [[k_v, −c_v v{N'}^T − k_v{N}^T], [0, [k_b] + v² m_u{p}{N''}^T]],
        F = [c_v v r̄' + k_v r̄, −((m_v + m_u) g + m_u v² r̄''){p}],  {p} = {N} + Δx{N'}.
        """
        if self.traffic or self.n_contacts != 1 or self.n_vehicle_dofs != 1:
            raise ValueError("paper_matrices: the paper's form is for one single-axle vehicle on a rigid wheel")
        b = self.bridge
        n = b.n_dof
        veh = self.vehicle
        v = veh.speed
        mv, mu, cv, kv = veh.sprung_mass, veh.axle_mass, veh.suspension_damping, veh.suspension_stiffness
        Nf, N1f, N2f, pf = self._contact_vectors(k, 0)
        M = np.zeros((n + 1, n + 1))
        C = np.zeros_like(M)
        K = np.zeros_like(M)
        M[0, 0] = mv
        M[1:, 0] = mv * pf
        M[1:, 1:] = b.mass.toarray() + mu * np.outer(pf, Nf)
        C[0, 0] = cv
        C[0, 1:] = -cv * Nf
        C[1:, 1:] = b.damping.toarray() + 2 * v * mu * np.outer(pf, N1f)
        K[0, 0] = kv
        K[0, 1:] = -cv * v * N1f - kv * Nf
        K[1:, 1:] = b.stiffness.toarray() + v * v * mu * np.outer(pf, N2f)
        F = np.zeros(n + 1)
        F[0] = cv * v * self.lift_slope[k, 0] + kv * self.lift[k, 0]
        F[1:] = -((mv + mu) * self.gravity + mu * v * v * self.lift_curvature[k, 0]) * pf
        return M, C, K, F

    # ------------------------------------------------------------ sensors
    @property
    def output_fields(self) -> tuple[str, ...]:
        """The arrays of :meth:`run`: :data:`SAMPLE_FIELDS`, and for a two-axle vehicle
        ``<axle>_<field>`` for each of its axles (``front``, ``rear``) and :data:`AXLE_FIELDS`."""
        extra = tuple(f"{a}_{f}" for a in self._axle_prefixes for f in AXLE_FIELDS)
        return SAMPLE_FIELDS + extra

    def _tables(self):
        from ._fast import stepper_tables

        if self._fast_args is None:
            self._fast_args = stepper_tables(self)
        return self._fast_args

    def _rows(self, count: int) -> np.ndarray:
        """Advance ``count`` sensor periods (0: none, the current sample) and return the
        sample row (:func:`._fast.sample_row`) after each, float64 (max(count, 1), columns);
        ``filtered``: the sensor columns through the anti-alias filter, fed with the row
        of every internal step (the compiled kernel does it inside its loop)."""
        from ._fast import SensorFilter, from_modal, record_samples, sample_columns, sample_row, sosfilt_row, to_modal

        tables = self._tables()
        out = np.empty((max(count, 1), sample_columns(self.scan.n_dofs, self.scan.n_contacts)))
        mid = np.ascontiguousarray(self._mid[0], dtype=np.int64), np.ascontiguousarray(self._mid[1])
        filt = self._filter
        if count == 0:
            sample_row(self.k, self._zs, self.u, self.vel, self.acc, *mid, out[0], tables)
            if self._filter_sos is not None:
                # steady state for the first sample's values, then that sample through it
                state = self._filter_zi_unit[:, :, None] * out[0, self._filter_columns][None, None, :]
                self._filter = SensorFilter(self._filter_sos, np.ascontiguousarray(state), self._filter_columns)
                sosfilt_row(*self._filter, out[0])
            return out
        if self.method == "fast" and tables.modal_fe:
            # the bridge's state lives in its modes from call to call (a run in pieces is
            # the run in one call, bit for bit); u, vel, acc follow it for their readers
            if self._modal_state is None:
                self._modal_state = to_modal(tables, self.u, self.vel, self.acc)
            record_samples(self.k, count, self.substeps, self._zs, *self._modal_state, *mid, out, tables, filt, True)
            for q, a in zip(self._modal_state, (self.u, self.vel, self.acc)):
                from_modal(tables, q, a)
            self.k += count * self.substeps
            return out
        if self.method == "fast":
            record_samples(self.k, count, self.substeps, self._zs, self.u, self.vel, self.acc, *mid, out, tables,
                           filt)
            self.k += count * self.substeps
            return out
        step = self._step if self.method == "banded" else self._step_dense
        for i in range(count):
            for _ in range(self.substeps):
                step()
                if filt is not None:
                    sample_row(self.k, self._zs, self.u, self.vel, self.acc, *mid, out[i], tables)
                    sosfilt_row(*filt, out[i])
            if filt is None:
                sample_row(self.k, self._zs, self.u, self.vel, self.acc, *mid, out[i], tables)
        return out

    def _outputs(self, rows: np.ndarray, ks: np.ndarray) -> dict[str, np.ndarray]:
        """The named sensor arrays of sample rows taken at internal steps ``ks``
        (:attr:`output_fields`), period means formed for ``"average"``."""
        scan = self.scan
        ms, rs = scan.n_dofs, scan.n_contacts
        z, zd, zdd = rows[:, :ms], rows[:, ms:2 * ms], rows[:, 2 * ms:3 * ms]
        kin = rows[:, 3 * ms:3 * ms + 4 * rs].reshape(-1, rs, 4)
        mid = rows[:, 3 * ms + 4 * rs:]
        out = dict(t=ks * self.dt, x_center=self.x_center[ks], body_disp=z[:, 0], body_vel=zd[:, 0],
                   body_acc=zdd[:, 0], bridge_mid_disp=mid[:, 0], bridge_mid_vel=mid[:, 1],
                   bridge_mid_acc=mid[:, 2], speed=np.full(ks.size, self.vehicle.speed),
                   on_bridge=self._on_bridge[ks, :rs].any(axis=1))
        if "pitch" in scan.dofs:
            i = scan.dofs.index("pitch")
            out.update(pitch=z[:, i], pitch_rate=zd[:, i], pitch_acc=zdd[:, i])
        else:
            zero = np.zeros(ks.size)
            out.update(pitch=zero, pitch_rate=zero, pitch_acc=zero)
        sensors = {"body_acc": out["body_vel"], "pitch_rate": out["pitch"], "pitch_acc": out["pitch_rate"]}
        for j, name in enumerate(scan.axle_names):
            dof = int(scan.axle_dof[j])
            axle = dict(x_center=self.contact_center[ks, j],
                        x_contact=self.contact_center[ks, j] + self.contact_offset[ks, j],
                        wheel_lift=self.lift[ks, j], contact_force=kin[:, j, 3],
                        contact_disp=kin[:, j, 0], contact_acc=kin[:, j, 2])
            if dof < 0:
                axle.update(axle_disp=kin[:, j, 0], axle_vel=kin[:, j, 1], axle_acc=kin[:, j, 2])
            else:
                axle.update(axle_disp=z[:, dof], axle_vel=zd[:, dof], axle_acc=zdd[:, dof])
            if j == 0:   # the unprefixed axle fields: the only, or the front, axle
                out.update((f, axle[f]) for f in AXLE_FIELDS if f != "x_center" or not name)
                sensors["axle_acc"] = axle["axle_vel"]
            if name:
                out.update((f"{name}_{f}", axle[f]) for f in AXLE_FIELDS)
                sensors[f"{name}_axle_acc"] = axle["axle_vel"]
        if self.sensor_sampling == "average":
            # period means Δ(velocity)/Δt; the first sample of a pass is a point value
            prev = self._last_sensor
            for key, series in sensors.items():
                head = prev[key] if prev is not None else None
                if head is not None:
                    out[key] = np.diff(series, prepend=head) / self.time_step
                elif series.size > 1:
                    out[key] = np.concatenate([out[key][:1], np.diff(series) / self.time_step])
            self._last_sensor = {key: float(series[-1]) for key, series in sensors.items()}
        return out

    def advance(self) -> SensorSample | None:
        """Return the next sensor sample (the first call gives t = 0), None at the end.

        Integrates up to :data:`STREAM_BLOCK` samples at once when it runs out (the
        per-sample cost of a node stays a few µs) and hands them out one per call: the
        state (``k``, ``time``, ``z``, ``u`` ...) is that of the last sample integrated,
        up to STREAM_BLOCK - 1 samples ahead of the one returned.  The values are those
        of :meth:`run`."""
        block = self._block
        if block is None or self._block_next >= len(block["t"]):
            cols = self.run(max_samples=STREAM_BLOCK)
            if len(cols["t"]) == 0:
                return None
            self._block = block = {k: v.tolist() for k, v in cols.items()}
            self._block_samples = samples_from_columns(block, self._axle_prefixes)
            self._block_next = 0
        i = self._block_next
        self._block_next += 1
        return self._block_samples[i]

    def run(self, progress: Callable[[int], None] | None = None,
            max_samples: int | None = None) -> dict[str, np.ndarray]:
        """Integrate the rest of the pass (at most ``max_samples`` more sensor samples when
        given; a later call goes on from there); arrays of every sensor sample, one row each
        (:attr:`output_fields`).  ``progress(n)`` is called as samples are done (n new
        samples each call); the integration runs in chunks of :data:`PROGRESS_CHUNK`
        samples between reports."""
        head = self._take_block(max_samples)
        if head is not None and max_samples is not None:
            max_samples -= len(head["t"])
        rows, ks = [], []
        if self._sample_ready and max_samples != 0:
            self._sample_ready = False
            ks.append(np.array([self.k]))
            rows.append(self._rows(0))
            if progress is not None:
                progress(1)
        remaining = (self.n_steps - self.k) // self.substeps
        if max_samples is not None:
            remaining = max(0, min(remaining, max_samples - len(rows)))
        for start in range(0, remaining, PROGRESS_CHUNK):
            count = min(PROGRESS_CHUNK, remaining - start)
            ks.append(self.k + self.substeps * np.arange(1, count + 1))
            rows.append(self._rows(count))
            if progress is not None:
                progress(count)
        if not rows:
            out = {name: np.zeros(0, dtype=bool if name == "on_bridge" else float) for name in self.output_fields}
        else:
            out = self._outputs(np.concatenate(rows) if len(rows) > 1 else rows[0], np.concatenate(ks))
        if head is not None:
            return {name: np.concatenate([head[name], out[name]]) for name in self.output_fields}
        return {name: np.ascontiguousarray(out[name]) for name in self.output_fields}

    def _take_block(self, most: int | None = None) -> dict[str, np.ndarray] | None:
        """Up to ``most`` (all when None) of the samples :meth:`advance` integrated and has
        not handed out, as arrays (handed out now); None when there are none."""
        block, i = self._block, self._block_next
        if block is None or i >= len(block["t"]):
            return None
        end = len(block["t"]) if most is None else min(len(block["t"]), i + most)
        self._block_next = end
        return {name: np.asarray(block[name][i:end], dtype=bool if name == "on_bridge" else float)
                for name in self.output_fields}

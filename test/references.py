"""Independent references for the tests and the benchmarks (docs/physics.md §8).

Every function here solves the physics its own way, with numpy and scipy only: nothing
from ``vbi_ros`` is imported, so a test that compares the simulator with these compares
two implementations, not the simulator with itself (test_import_boundaries.py checks
it).  Parameters are plain mappings with the names of the simulator's dataclasses:

* ``bridge``: ``length`` L (m), ``elastic_modulus`` E (Pa), ``second_moment_of_area``
  I (m⁴), ``mass_per_length`` m̄ (kg/m); other keys (``elements``) are ignored;
* ``vehicle``: ``sprung_mass`` m_v (kg), ``unsprung_mass`` m_u (kg, 0 for the single
  sprung mass), ``suspension_stiffness`` k_v (N/m), ``damping_ratio`` ζ, ``speed`` v
  (m/s), ``start_position`` x_c at t = 0 (m, default 0); :func:`vehicle_modal_reference`
  takes more (tyres, two axles with pitch: its docstring).

SI units, displacements upward positive (docs/conventions.md).
"""
from __future__ import annotations

import math
from typing import Mapping

import numba
import numpy as np
import scipy.linalg
from scipy.integrate import solve_ivp

__all__ = ["PAPER_BRIDGE", "PAPER_FREQUENCIES", "GRAVITY", "SineProfile", "modal_reference",
           "vehicle_modal_reference", "moving_force_series", "moving_forces_series", "biggs_body",
           "loaded_frequencies", "hermite_beam_frequencies", "stepped_beam_frequencies"]

#: the paper's bridge (Yang & Cao, Sect. 22.3.1), with its 40 elements
PAPER_BRIDGE = dict(length=30.0, elastic_modulus=27.5e9, second_moment_of_area=0.175,
                    mass_per_length=1000.0, elements=40)
#: f_n = (n²π/2L²)√(EI/m̄) of the paper's bridge, n = 1..5 (Hz), as tabled in
#: docs/physics.md §9
PAPER_FREQUENCIES = np.array([3.8288, 15.3152, 34.4592, 61.2608, 95.7200])
#: gravitational acceleration, m/s²
GRAVITY = 9.81


class SineProfile:
    """r(x) = A sin(2πx/λ) (m): an analytic road with exact slope and curvature.

    Duck-typed (not a ``vbi_ros`` RoadProfile): it has only ``height``, ``slope`` and
    ``curvature``, which is all a point-contact vehicle needs.
    """

    def __init__(self, amplitude: float, wavelength: float):
        self.a, self.k = amplitude, 2 * np.pi / wavelength

    def height(self, x):
        return self.a * np.sin(self.k * np.asarray(x, float))

    def slope(self, x):
        return self.a * self.k * np.cos(self.k * np.asarray(x, float))

    def curvature(self, x):
        return -self.a * self.k**2 * np.sin(self.k * np.asarray(x, float))


def _beam(bridge: Mapping) -> tuple[float, float, float]:
    """L (m), EI (N·m²), m̄ (kg/m) of a bridge mapping."""
    return (float(bridge["length"]), float(bridge["elastic_modulus"]) * float(bridge["second_moment_of_area"]),
            float(bridge["mass_per_length"]))


def modal_reference(t_eval: np.ndarray, bridge: Mapping, vehicle: Mapping, road=None, *,
                    gravity: float = GRAVITY, modes: int = 12, rtol: float = 1e-9) -> dict:
    """A point-contact vehicle crossing the bridge, in modal coordinates, by ``solve_ivp``.

    The bridge is w(x, t) = Σ_n Y_n(t) sin(nπx/L) (``modes`` analytic modes of the simply
    supported beam, modal mass m̄L/2, ω_n = (nπ/L)²√(EI/m̄)); the vehicle is a body m_v on
    a spring-dashpot over an axle m_u that follows the bridge and the road at the wheel,
    q_u = w(x_c, t) + r(x_c), x_c = x_0 + vt (docs/physics.md §3 with R = 0).  The modal
    equations (m̄L/2 I + m_u φφᵀ) Ÿ = b are solved by the Sherman-Morrison formula and the
    whole system is integrated by DOP853 at ``rtol`` (atol 1e-12).  Initial state: bridge
    at rest, body at rest at the road height q_v = r(x_0).  ``road`` needs ``height``,
    ``slope`` and ``curvature``; None is a smooth road.

    Same physics as the simulator, different discretisation in space (modes instead of
    finite elements) and time (adaptive Runge-Kutta instead of Newmark).  Returns a dict of
    arrays at ``t_eval``: ``body_disp`` q_v (m), ``body_acc`` q̈_v (m/s²),
    ``bridge_mid_disp`` w(L/2) (m) and ``bridge_mid_acc`` ẅ(L/2) (m/s²).
    """
    length, ei, mbar = _beam(bridge)
    mv, mu = float(vehicle["sprung_mass"]), float(vehicle["unsprung_mass"])
    kv, v = float(vehicle["suspension_stiffness"]), float(vehicle["speed"])
    cv = 2.0 * float(vehicle["damping_ratio"]) * math.sqrt(kv * mv)
    x0 = float(vehicle.get("start_position", 0.0))
    n = np.arange(1, modes + 1)
    k = n * np.pi / length
    wn2 = k**4 * ei / mbar
    mn = mbar * length / 2

    def road_at(x):
        if road is None:
            return 0.0, 0.0, 0.0
        xa = np.array([x])
        return road.height(xa)[0], road.slope(xa)[0], road.curvature(xa)[0]

    consts = np.array([v, length, mv, mu, kv, cv, mn, gravity])

    def rhs(t, y):
        x = x0 + v * t
        return _modal_rhs(x, y, k, wn2, consts, *road_at(x))

    def accelerations(t, y):
        dy = rhs(t, y)
        return dy[1], dy[2 + modes:]

    y0 = np.zeros(2 + 2 * modes)
    y0[0] = road_at(x0)[0]
    sol = solve_ivp(rhs, (0.0, float(t_eval[-1])), y0, method="DOP853", t_eval=t_eval, rtol=rtol,
                    atol=1e-12)
    if not sol.success:
        raise RuntimeError(f"modal reference failed: {sol.message}")
    mid = np.sin(n * np.pi / 2)
    acc = [accelerations(t, y) for t, y in zip(sol.t, sol.y.T)]
    return {"body_disp": sol.y[0], "body_acc": np.array([a[0] for a in acc]),
            "bridge_mid_disp": mid @ sol.y[2:2 + modes], "bridge_mid_acc": np.array([mid @ a[1] for a in acc])}


@numba.njit(cache=True)
def _modal_rhs(x, y, k, wn2, consts, r, dr, ddr):
    """dy/dt of :func:`modal_reference`'s state y = (q_v, q̇_v, Y, Ẏ) with the contact
    point at x = x_0 + vt and the road (r, r', r'') there.  Shapes φ_n = sin(k_n x),
    zero off the bridge; q_u = φ·Y + r, q̇_u = φ·Ẏ + v φ'·Y + v r';
    q̈_v = (−c_v (q̇_v − q̇_u) − k_v (q_v − q_u)) / m_v; (m_n I + m_u φφᵀ) Ÿ = b with
    b = −φ[(m_v+m_u)g + m_v q̈_v + m_u(2vφ'·Ẏ + v²φ''·Y + v² r'')] − m_n ω² Y, solved by
    the Sherman-Morrison formula."""
    v, length, mv, mu, kv, cv, mn, gravity = consts
    modes = k.shape[0]
    qv, dqv = y[0], y[1]
    phi = np.zeros(modes)
    dphi = np.zeros(modes)
    ddphi = np.zeros(modes)
    if 0.0 <= x <= length:
        for i in range(modes):
            s = math.sin(k[i] * x)
            phi[i] = s
            dphi[i] = k[i] * math.cos(k[i] * x)
            ddphi[i] = -k[i] * k[i] * s
    pY = pdY = dpY = dpdY = ddpY = pp = 0.0
    for i in range(modes):
        pY += phi[i] * y[2 + i]
        pdY += phi[i] * y[2 + modes + i]
        dpY += dphi[i] * y[2 + i]
        dpdY += dphi[i] * y[2 + modes + i]
        ddpY += ddphi[i] * y[2 + i]
        pp += phi[i] * phi[i]
    qu = pY + r
    dqu = pdY + v * dpY + v * dr
    ddqv = (-cv * (dqv - dqu) - kv * (qv - qu)) / mv
    known = (mv + mu) * gravity + mv * ddqv + mu * (2 * v * dpdY + v * v * ddpY + v * v * ddr)
    dy = np.empty_like(y)
    dy[0] = dqv
    dy[1] = ddqv
    pb = 0.0
    b = np.empty(modes)
    for i in range(modes):
        b[i] = -phi[i] * known - mn * wn2[i] * y[2 + i]
        pb += phi[i] * b[i]
    corr = mu * pb / mn**2 / (1 + mu * pp / mn)
    for i in range(modes):
        dy[2 + i] = y[2 + modes + i]
        dy[2 + modes + i] = b[i] / mn - phi[i] * corr
    return dy


def vehicle_modal_reference(t_eval: np.ndarray, bridge: Mapping, vehicle: Mapping, road=None, *,
                            gravity: float = GRAVITY, modes: int = 12, rtol: float = 1e-9,
                            atol: float = 1e-12) -> dict:
    """A vehicle of one or more axles, rigid or tyred, crossing the bridge in modal
    coordinates, by ``solve_ivp`` (point contact: each wheel touches the road at its centre's x).

    ``vehicle`` keys: ``body_mass`` M (kg), ``speed`` v (m/s), ``start_position`` x of the
    first axle at t = 0 (m); per axle (sequences, front first): ``axle_x`` the axle's x
    relative to the body centre (m, forward positive; one axle: [0.0]), ``unsprung_mass``
    m_u (kg), ``suspension_stiffness`` k (N/m), ``suspension_damping`` c (N·s/m),
    ``tyre_stiffness`` k_t (N/m, 0 = rigid wheel: the axle rides the road), ``tyre_damping``
    c_t (N·s/m); with more than one axle ``pitch_inertia`` I (kg·m², about the body centre).

    Here the body's pitch φ is positive **nose up** (the body point at axle j is at
    z + x_j φ), the textbook convention; the returned ``pitch`` is converted to REP 103's
    rotation about +y (positive nose down) as −φ.  Equations, written from the free-body
    diagrams: suspension force F_j = k_j (a_j − z − x_j φ) + c_j (ȧ_j − ż − x_j φ̇) on the
    body (a_j the axle), M z̈ = Σ F_j, I φ̈ = Σ x_j F_j; a tyred axle m_u ä_j = F_t,j − F_j,
    F_t,j = k_t (s_j − a_j) + c_t (ṡ_j − ȧ_j), s_j = w(x_j, t) + r(x_j) the road under the
    wheel; a rigid wheel a_j = s_j.  Wheel load on the deck: the static share of the weight
    plus F_t,j (tyre) or plus m_u s̈_j + F_j (rigid); the bridge modes
    (m̄L/2) (Ÿ_n + ω_n² Y_n) = −Σ_j f_j sin(nπx_j/L) over the wheels on the deck, the rigid
    wheels' m_u s̈_j moved to the left-hand side and the modal system solved densely.
    Initial state: bridge at rest, springs at their static length over the road, the body
    at rest and a tyred axle moving with the road under its wheel (ȧ_j = v r'(x_j)).

    Returns arrays at ``t_eval``: ``body_disp`` z, ``body_acc`` z̈, ``pitch``, ``pitch_acc``
    (REP 103 sign), ``axle_disp``/``axle_acc`` (one column per axle), ``contact_force``
    (one column per axle, compressive positive, N), ``bridge_mid_disp``, ``bridge_mid_acc``.
    """
    length, ei, mbar = _beam(bridge)
    big_m, v = float(vehicle["body_mass"]), float(vehicle["speed"])
    ax = np.asarray(vehicle["axle_x"], float)
    na = ax.size
    mu = np.asarray(vehicle["unsprung_mass"], float)
    ks = np.asarray(vehicle["suspension_stiffness"], float)
    cs = np.asarray(vehicle["suspension_damping"], float)
    kt = np.asarray(vehicle.get("tyre_stiffness", np.zeros(na)), float)
    ct = np.asarray(vehicle.get("tyre_damping", np.zeros(na)), float)
    inertia = float(vehicle.get("pitch_inertia", 0.0))
    pitched = na > 1
    tyre = kt > 0
    # x of each wheel at t = 0: the first axle at start_position
    x_start = float(vehicle.get("start_position", 0.0)) + ax - ax[0]
    # static share of the body weight per axle: moments about the body centre vanish
    if na == 1:
        share = np.ones(1)
    elif na == 2:
        front, rear = ax
        share = np.array([-rear / (front - rear), front / (front - rear)])
    else:
        raise ValueError("one or two axles")
    weight = (big_m * share + mu) * gravity
    n = np.arange(1, modes + 1)
    k = n * np.pi / length
    mn = mbar * length / 2
    wn2 = k**4 * ei / mbar

    def road_at(x):
        """r, r', r'' under every wheel (arrays over the wheels)."""
        if road is None:
            return np.zeros((3, na))
        return np.array([road.height(x), road.slope(x), road.curvature(x)])

    # state: z, φ, a_j (tyred axles), then their velocities, then Y, Ẏ
    it = np.flatnonzero(tyre)
    nv = 2 + it.size
    slot = {int(j): 2 + i for i, j in enumerate(it)}       # wheel -> index of its axle in the state
    eye = mn * np.eye(modes)

    def accelerations(t, y):
        z, phi, dz, dphi = y[0], y[1], y[nv], y[nv + 1]
        Y, dY = y[2 * nv:2 * nv + modes], y[2 * nv + modes:]
        xw = x_start + v * t
        road_w = road_at(xw)
        ddz = ddphi = 0.0
        lhs = eye
        b = -mn * wn2 * Y
        per_wheel = []
        for j in range(na):
            x = xw[j]
            if 0.0 <= x <= length:
                sh = np.sin(k * x)
                cs1 = k * np.cos(k * x)
                s = sh @ Y + road_w[0, j]
                ds = sh @ dY + v * (cs1 @ Y) + v * road_w[1, j]
                dds_known = 2 * v * (cs1 @ dY) - v * v * ((k * k * sh) @ Y) + v * v * road_w[2, j]
            else:
                sh = None
                s, ds, dds_known = road_w[0, j], v * road_w[1, j], v * v * road_w[2, j]
            if tyre[j]:
                a_j, da_j = y[slot[j]], y[nv + slot[j]]
            else:
                a_j, da_j = s, ds
            f_s = ks[j] * (a_j - z - ax[j] * phi) + cs[j] * (da_j - dz - ax[j] * dphi)
            ddz += f_s / big_m
            if pitched:
                ddphi += ax[j] * f_s / inertia
            if tyre[j]:
                f_t = kt[j] * (s - a_j) + ct[j] * (ds - da_j)
                known = weight[j] + f_t
                dda_t = (f_t - f_s) / mu[j]
            else:
                # the rigid wheel's load W + F_s + m_u s̈, s̈ = Φ·Ÿ + the rest: m_u ΦΦᵀ to the left
                known = weight[j] + f_s + mu[j] * dds_known
                dda_t = 0.0
                if sh is not None:
                    lhs = lhs + mu[j] * np.outer(sh, sh)
            if sh is not None:
                b = b - known * sh
            per_wheel.append((sh, s, dds_known, known, dda_t, f_s))
        ddY = np.linalg.solve(lhs, b) if lhs is not eye else b / mn
        axle_disp, axle_acc, force = [], [], []
        for j, (sh, s, dds_known, known, dda_t, f_s) in enumerate(per_wheel):
            dds = dds_known + (sh @ ddY if sh is not None else 0.0)
            if tyre[j]:
                axle_disp.append(y[slot[j]])
                axle_acc.append(dda_t)
                force.append(known)
            else:
                axle_disp.append(s)
                axle_acc.append(dds)
                force.append(weight[j] + f_s + mu[j] * dds)
        dda_t = np.array([per_wheel[j][4] for j in it])
        return ddz, ddphi, dda_t, ddY, np.array(axle_disp), np.array(axle_acc), np.array(force)

    def rhs(t, y):
        ddz, ddphi, dda_t, ddY, *_ = accelerations(t, y)
        return np.concatenate((y[nv:2 * nv], [ddz, ddphi], dda_t, y[2 * nv + modes:], ddY))

    y0 = np.zeros(2 * nv + 2 * modes)
    r0 = road_at(x_start)[0]
    if na == 1:
        y0[0] = r0[0]
    else:   # body points over the axles at the road: z + x_j φ = r_j
        phi0 = (r0[0] - r0[-1]) / (ax[0] - ax[-1])
        y0[0], y0[1] = r0[0] - ax[0] * phi0, phi0
    y0[2:nv] = r0[it]
    y0[nv + 2:2 * nv] = v * road_at(x_start)[1][it]
    sol = solve_ivp(rhs, (0.0, float(t_eval[-1])), y0, method="DOP853", t_eval=t_eval, rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"modal reference failed: {sol.message}")
    mid = np.sin(n * np.pi / 2)
    acc = [accelerations(t, y) for t, y in zip(sol.t, sol.y.T)]
    return {"body_disp": sol.y[0], "body_acc": np.array([a[0] for a in acc]),
            "pitch": -sol.y[1], "pitch_acc": -np.array([a[1] for a in acc]),
            "axle_disp": np.array([a[4] for a in acc]), "axle_acc": np.array([a[5] for a in acc]),
            "contact_force": np.array([a[6] for a in acc]),
            "bridge_mid_disp": mid @ sol.y[2 * nv:2 * nv + modes],
            "bridge_mid_acc": np.array([mid @ a[3] for a in acc])}


def moving_forces_series(x: float, t: np.ndarray, forces, start_positions, speeds, bridge: Mapping,
                         terms: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """Deflection w(x, t) (m) and acceleration (m/s²) of the undamped simply supported beam
    under several constant downward forces P_i (N), force i at x = ``start_positions[i]``
    at t = 0 moving at ``speeds[i]`` (m/s), for any t >= 0 (a force off the deck does
    nothing; one that has left leaves the beam in free vibration).

    Superposition of the single-force modal solution (:func:`moving_force_series`):
    while force i is on the deck, τ = t − t_i ∈ [0, L/v_i] after its entry t_i, mode n has
    Y_n = −C_n [sin(a_n τ) − S_n sin(ω_n τ)]; after its exit the free vibration
    Y_n(T) cos ω_n(τ − T) + Ẏ_n(T)/ω_n sin ω_n(τ − T), T = L/v_i.  w = Σ_n sin(nπx/L) Σ_i Y_n.
    """
    length = float(bridge["length"])
    t = np.asarray(t, dtype=float)
    w = np.zeros_like(t)
    a = np.zeros_like(t)
    for force, x0, speed in zip(forces, start_positions, speeds):
        t_in = -float(x0) / float(speed)
        tau = t - t_in
        crossing = length / float(speed)
        on = (tau >= 0) & (tau <= crossing)
        after = tau > crossing
        for n, wn, an, s, c in _moving_force_terms(bridge, float(force), float(speed), terms):
            c = c * math.sin(n * np.pi * x / length)
            y_on = -c * (np.sin(an * tau) - s * np.sin(wn * tau))
            acc_on = -c * (-an * an * np.sin(an * tau) + s * wn * wn * np.sin(wn * tau))
            y_t = -c * (math.sin(an * crossing) - s * math.sin(wn * crossing))
            dy_t = -c * (an * math.cos(an * crossing) - s * wn * math.cos(wn * crossing))
            free = y_t * np.cos(wn * (tau - crossing)) + dy_t / wn * np.sin(wn * (tau - crossing))
            w += np.where(on, y_on, 0.0) + np.where(after, free, 0.0)
            a += np.where(on, acc_on, 0.0) + np.where(after, -wn * wn * free, 0.0)
    return w, a


def moving_force_series(x: float, t: np.ndarray, force: float, speed: float, bridge: Mapping,
                        terms: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """Deflection w(x, t) (m) and acceleration ∂²w/∂t² (m/s²) of the undamped simply
    supported beam under a constant downward force P = ``force`` (N) entering at x = 0 at
    t = 0 and moving at v = ``speed`` (m/s), for 0 <= t <= L/v (docs/physics.md §8):

        w(x, t) = −Σ_n 2PL³ / (π⁴EI n⁴ (1 − S_n²)) · sin(nπx/L) · [sin(nπvt/L) − S_n sin(ω_n t)],

    ω_n = (nπ/L)²√(EI/m̄), S_n = nπv/(Lω_n), n = 1..``terms``.
    """
    length = float(bridge["length"])
    t = np.asarray(t, dtype=float)
    w = np.zeros_like(t)
    a = np.zeros_like(t)
    for n, wn, an, s, c in _moving_force_terms(bridge, force, speed, terms):
        c = c * math.sin(n * np.pi * x / length)
        w -= c * (np.sin(an * t) - s * np.sin(wn * t))
        a -= c * (-an * an * np.sin(an * t) + s * wn * wn * np.sin(wn * t))
    return w, a


def _moving_force_terms(bridge: Mapping, force: float, speed: float, terms: int):
    """Per mode n = 1..terms of the moving-force series: (n, ω_n, a_n = nπv/L, S_n = a_n/ω_n,
    C_n = 2PL³ / (π⁴EI n⁴ (1 − S_n²)))."""
    length, ei, mbar = _beam(bridge)
    for n in range(1, terms + 1):
        wn = (n * np.pi / length) ** 2 * math.sqrt(ei / mbar)
        an = n * np.pi * speed / length
        s = an / wn
        yield n, wn, an, s, 2 * force * length**3 / (np.pi**4 * ei * n**4 * (1 - s * s))


def biggs_body(t: np.ndarray, bridge: Mapping, vehicle: Mapping, *, gravity: float = GRAVITY,
               terms: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """Biggs-type closed form of the body: displacement q_v (m) and acceleration q̈_v (m/s²).

    The undamped body on its spring, m_v q̈_v + k_v (q_v − w(vt, t)) = 0, driven by the
    moving-force deflection under the wheel (P = (m_v + m_u) g, :func:`moving_force_series`;
    the vehicle's inertia does not act on the bridge), q_v(0) = q̇_v(0) = 0.
    w(vt, t) = −Σ C_n [sin²(a_n t) − S_n sin(ω_n t) sin(a_n t)], a_n = nπv/L, is a sum of
    cosines b cos(Ωt); each adds b ω_v²/(ω_v² − Ω²) (cos Ωt − cos ω_v t), ω_v² = k_v/m_v.
    The first-mode form is Biggs (1964); here all ``terms`` modes are kept.
    """
    mv, mu = float(vehicle["sprung_mass"]), float(vehicle["unsprung_mass"])
    force = (mv + mu) * gravity
    wv2 = float(vehicle["suspension_stiffness"]) / mv
    t = np.asarray(t, dtype=float)
    q = np.zeros_like(t)
    acc = np.zeros_like(t)
    for _, wn, an, s, c in _moving_force_terms(bridge, force, float(vehicle["speed"]), terms):
        for b, om in ((-c / 2, 0.0), (c / 2, 2 * an), (c * s / 2, wn - an), (-c * s / 2, wn + an)):
            gain = b * wv2 / (wv2 - om * om)
            q += gain * (np.cos(om * t) - np.cos(math.sqrt(wv2) * t))
            acc += gain * (-om * om * np.cos(om * t) + wv2 * np.cos(math.sqrt(wv2) * t))
    return q, acc


# ---------------------------------------------------------------- stepped simply supported beam
# an exact piecewise solution that shares no code with the simulator's FE assembly or its
# Rayleigh-Ritz modal bridge


def _stepped_beam_segments(length, zones):
    """[(x0, x1, EI factor)] covering [0, L] for damage zones [(start, end, loss)]."""
    cuts = sorted({0.0, float(length), *(float(a) for a, _, _ in zones), *(float(b) for _, b, _ in zones)})
    segments = []
    for x0, x1 in zip(cuts[:-1], cuts[1:]):
        if x1 - x0 <= 0.0:
            continue
        mid = 0.5 * (x0 + x1)
        factor = 1.0
        for a, b, loss in zones:
            if a <= mid <= b:
                factor = 1.0 - float(loss)
        segments.append((x0, x1, factor))
    return segments


def _stepped_beam_determinant(omega, length, ei, mbar, segments):
    """Determinant of the end and continuity conditions of a stepped simply supported beam.

    In each uniform segment [x0, x1] (EI = f EI₀, β⁴ = ω² m̄ / EI) the exact Euler-Bernoulli
    solution is w = A cos βξ + B sin βξ + C exp(−βξ) + D exp(−β(l − ξ)), ξ = x − x0,
    l = x1 − x0: every term is O(1) on its segment, so the matrix stays well conditioned up
    to high modes (products of cosh/sinh transfer matrices lose digits there).  Rows: w and
    its second derivative vanish at both supports; w, its slope, the moment EI w″ and the
    shear EI w‴ are continuous at every step in EI.  Derivatives are scaled by powers of
    the undamaged beam's β₀ so that the rows are O(1).  det = 0 at the natural circular
    frequencies ω (rad/s).
    """
    import numpy as np

    nseg = len(segments)
    beta0 = (omega * omega * mbar / ei) ** 0.25
    a = np.zeros((4 * nseg, 4 * nseg))

    def values(beta, xi, l):
        """Rows d^k w / (β₀^k dx^k), k = 0..3, of the four basis functions at ξ."""
        r = beta / beta0
        c, s = np.cos(beta * xi), np.sin(beta * xi)
        e1, e2 = np.exp(-beta * xi), np.exp(-beta * (l - xi))
        return np.array([[c, s, e1, e2],
                         [-r * s, r * c, -r * e1, r * e2],
                         [-r**2 * c, -r**2 * s, r**2 * e1, r**2 * e2],
                         [r**3 * s, -r**3 * c, -r**3 * e1, r**3 * e2]])

    row = 0
    for i, (x0, x1, f) in enumerate(segments):
        l = x1 - x0
        beta = (omega * omega * mbar / (ei * f)) ** 0.25
        left, right = values(beta, 0.0, l), values(beta, l, l)
        cols = slice(4 * i, 4 * i + 4)
        scale = np.array([1.0, 1.0, f, f])[:, None]   # w, w', EI w'', EI w''' in units of EI₀
        if i == 0:                                     # w(0) = w''(0) = 0
            a[row, cols], a[row + 1, cols] = left[0], left[2]
            row += 2
        else:                                          # continuity with the segment on the left
            a[row:row + 4, cols] = -left * scale
            row += 4
        if i == nseg - 1:                              # w(L) = w''(L) = 0
            a[row, cols], a[row + 1, cols] = right[0], right[2]
        else:
            a[row:row + 4, cols] = right * scale
    return np.linalg.det(a)


def hermite_beam_frequencies(bridge: Mapping, elements: int, modes: int = 5) -> np.ndarray:
    """Natural frequencies (Hz) of the *discrete* model: a simply supported beam of
    ``elements`` equal consistent-mass Hermitian elements, in closed form (to rounding).

    The mesh's mode n is exactly w_j = A sin(jφ), θ_j = B cos(jφ) at node j, φ = nπ/N
    (the support rotation rows are half the interior ones and hold with it).  An interior
    node's two rows reduce to a 2×2 problem K_r x = λ M_r x in (A, B·l_e), with
    s = sin(φ/2):

        K_r = EI/l_e³ · [[48 s², −12 sin φ], [−12 sin φ, 12 − 8 s²]],  det = 192 s⁴ (EI/l_e³)²
        M_r = m̄ l_e/420 · [[312 + 108 cos φ, 26 sin φ], [26 sin φ, 8 − 6 cos φ]]

    The lower root of det(K_r − λ M_r) = a λ² − b λ + c is taken as 2c/(b + √(b² − 4ac)),
    which has no cancellation, so the lowest modes are exact to ~ε where an eigensolver of
    the assembled matrices loses ε·λ_max/λ (the standard numerical check of FE eigenvalues
    against a dispersion relation)."""
    L, ei, mbar = _beam(bridge)
    le = L / elements
    n = np.arange(1, modes + 1, dtype=float)
    phi = n * np.pi / elements
    s2 = np.sin(phi / 2) ** 2
    k11, k12, k22 = 48.0 * s2, -12.0 * np.sin(phi), 12.0 - 8.0 * s2
    m11, m12, m22 = 312.0 + 108.0 * np.cos(phi), 26.0 * np.sin(phi), 8.0 - 6.0 * np.cos(phi)
    a = m11 * m22 - m12**2
    b = k11 * m22 + k22 * m11 - 2.0 * k12 * m12
    c = 192.0 * s2**2
    lam = 2.0 * c / (b + np.sqrt(b * b - 4.0 * a * c)) * (ei / le**3) / (mbar * le / 420.0)
    return np.sqrt(lam) / (2.0 * np.pi)


def stepped_beam_frequencies(bridge, zones=(), modes=5):
    """Natural frequencies (Hz) of a simply supported Euler-Bernoulli beam with damage zones.

    ``bridge``: mapping with ``length`` L, ``elastic_modulus`` E, ``second_moment_of_area``
    I, ``mass_per_length`` m̄; ``zones``: [(start, end, stiffness_loss)] (m, m, fraction of
    EI lost).  Piecewise analytic solution: the exact Euler-Bernoulli solution in each
    uniform segment, joined by the transfer (continuity) conditions of w, w', M and Q at the
    steps (:func:`_stepped_beam_determinant`); the frequency equation det = 0 is scanned for
    sign changes on a grid a fortieth of the first mode's ω apart (modes of a simply
    supported beam are simple and at least that far apart) and each root refined with
    Brent's method to ~1e-13.
    """
    import numpy as np
    from scipy.optimize import brentq

    L = float(bridge["length"])
    ei = float(bridge["elastic_modulus"]) * float(bridge["second_moment_of_area"])
    mbar = float(bridge["mass_per_length"])
    segments = _stepped_beam_segments(L, zones)
    w1 = (np.pi / L) ** 2 * np.sqrt(ei / mbar)
    # damage only lowers frequencies: scan from a fraction of the softest beam's first
    # mode to just above the undamaged beam's last wanted mode
    softest = min(f for _, _, f in segments)
    lo = 0.5 * w1 * np.sqrt(softest)
    hi = (modes + 0.5) ** 2 * w1
    grid = np.linspace(lo, hi, int(40 * (modes + 1) ** 2))
    det = np.array([_stepped_beam_determinant(w, L, ei, mbar, segments) for w in grid])
    roots = []
    for a, b, da, db in zip(grid[:-1], grid[1:], det[:-1], det[1:]):
        if da == 0.0:
            roots.append(a)
        elif da * db < 0.0:
            roots.append(brentq(_stepped_beam_determinant, a, b, args=(L, ei, mbar, segments),
                                xtol=1e-13 * b, rtol=1e-15, maxiter=200))
        if len(roots) == modes:
            break
    if len(roots) < modes:
        raise RuntimeError(f"found {len(roots)} of {modes} roots below {hi / (2 * np.pi):.4g} Hz")
    return np.array(roots) / (2.0 * np.pi)

def loaded_frequencies(bridge: Mapping, vehicle: Mapping, modes: int = 10, positions: int = 64) -> np.ndarray:
    """The bridge's first ``modes`` frequencies (Hz) while it carries the vehicle, averaged
    over the crossing: for the vehicle parked at ``positions`` points x of (0, L), the
    undamped eigenvalues of the coupled system in the beam's sine modes (modal mass m̄L/2,
    ω_n = (nπ/L)²√(EI/m̄)) plus the body on its spring, with the axle on the deck:

        M = [[m_v, 0], [0, m̄L/2·I + m_u φφᵀ]],  K = [[k_v, −k_v φᵀ], [−k_v φ, diag(ω_n² m̄L/2) + k_v φφᵀ]],

    φ = sin(nπx/L).  The eigenvector with the largest body share is the vehicle's mode;
    the others, ascending, are the bridge's modes 1, 2, ...  Exact for the parked vehicle
    (no speed or damping effects); the mean over x is what a slow crossing sees."""
    length, ei, mbar = _beam(bridge)
    mv, mu = float(vehicle["sprung_mass"]), float(vehicle["unsprung_mass"])
    kv = float(vehicle["suspension_stiffness"])
    basis = modes + 6
    n = np.arange(1, basis + 1)
    mn = mbar * length / 2
    kn = (n * np.pi / length) ** 4 * ei / mbar * mn
    out = []
    for x in (np.arange(positions) + 0.5) / positions * length:
        phi = np.sin(n * np.pi * x / length)
        m = np.zeros((basis + 1, basis + 1))
        k = np.zeros_like(m)
        m[0, 0] = mv
        m[1:, 1:] = mn * np.eye(basis) + mu * np.outer(phi, phi)
        k[0, 0] = kv
        k[0, 1:] = k[1:, 0] = -kv * phi
        k[1:, 1:] = np.diag(kn) + kv * np.outer(phi, phi)
        w2, vec = scipy.linalg.eigh(k, m)
        body = np.abs(vec[0]) * np.sqrt(mv) / np.sqrt(np.einsum("ij,ij->j", vec, m @ vec))
        bridge_modes = np.delete(np.arange(w2.size), int(np.argmax(body)))
        out.append(np.sqrt(np.abs(w2[bridge_modes[:modes]])) / (2 * np.pi))
    return np.mean(out, axis=0)

"""Bridge FE model and Newmark integration against closed-form references.

1. FE eigenfrequencies vs analytical f_n (modes 1-5).
2. Moving constant force vs the series solution (docs/physics.md §8).
4. Apparent frequency of mode 5 in free vibration vs Newmark's period error formula.
7. A vehicle parked at midspan deflects the bridge by P L³ / 48 E I.
"""
import numpy as np
import pytest

from references import PAPER_BRIDGE, PAPER_FREQUENCIES, moving_force_series
from vbi_ros.physics.beam import Bridge, analytical_frequencies, hermite_shape_functions
from vbi_ros.physics.road import SmoothRoad as Flat
from vbi_ros.physics.vbi import VbiStepper
from vbi_ros.physics.vehicle import Vehicle

L, E, I, MBAR = (PAPER_BRIDGE[k] for k in ("length", "elastic_modulus", "second_moment_of_area",
                                           "mass_per_length"))


def test_fe_frequencies_match_analytical(paper_bridge):
    """40 consistent-mass Hermitian elements: f_1..f_5 within 0.01 % of (n²π/2L²)√(EI/m̄)."""
    fe = paper_bridge.frequencies(5)
    exact = analytical_frequencies(L, E, I, MBAR, 5)
    np.testing.assert_allclose(exact, PAPER_FREQUENCIES, rtol=2e-5)  # the tabled numbers (docs/physics.md §9)
    np.testing.assert_allclose(fe, exact, rtol=1e-4)
    assert np.all(fe >= exact * (1 - 1e-12))  # consistent mass: Rayleigh-Ritz upper bounds


def test_large_mesh_uses_sparse_eigensolver_consistently():
    b = Bridge(**{**PAPER_BRIDGE, "elements": 400})
    np.testing.assert_allclose(b.frequencies(5), analytical_frequencies(L, E, I, MBAR, 5), rtol=1e-7)


def test_shape_functions_interpolate_cubic_exactly():
    """Hermitian cubics reproduce any cubic w(s) from end values and slopes, and its derivatives."""
    l = 0.75

    def w(s):
        return 0.3 - 1.2 * s + 0.7 * s**2 + 2.1 * s**3

    def dw(s):
        return -1.2 + 1.4 * s + 6.3 * s**2

    def d2w(s):
        return 1.4 + 12.6 * s

    q = np.array([w(0), dw(0), w(l), dw(l)])
    xi = np.linspace(0, 1, 11)
    n, d1, d2 = hermite_shape_functions(xi, l)
    np.testing.assert_allclose(n @ q, w(xi * l), atol=1e-12)
    np.testing.assert_allclose(d1 @ q, dw(xi * l), atol=1e-12)
    np.testing.assert_allclose(d2 @ q, d2w(xi * l), atol=1e-12)


def test_contact_tables_are_the_shape_functions_of_each_element():
    """Bridge.contact_shapes (compiled, physics/_fast.py) at positions on and off
    the deck, on nodes and in a damaged (non-uniform) mesh: for each position the element
    holding it, hermite_shape_functions at its local coordinate on that element's 4 DOFs,
    bit for bit; the pinned supports' w-DOFs and positions off the deck point at the
    ground index with zero weight."""
    from vbi_ros.physics.bridge import DamageZone

    beam = dict(length=30.0, elastic_modulus=27.5e9, second_moment_of_area=0.175, mass_per_length=1000.0)
    rng = np.random.default_rng(7)
    for b in (Bridge(**beam, elements=40), Bridge(**beam, elements=40, damage=(DamageZone(10.0, 12.3, 0.3),))):
        x = np.concatenate([rng.uniform(-2.0, 32.0, 400), b.nodes, [-1e-12, 30.0 + 1e-12]])
        dofs, N, N1, N2 = b.contact_shapes(x)
        element, xi, length = b._locate(x)
        length = np.broadcast_to(length, x.shape)
        for j, xj in enumerate(x):
            if not 0.0 <= xj <= 30.0:
                assert np.all(dofs[j] == b.n_dof) and not np.any(N[j]) and not np.any(N2[j])
                continue
            e = element[j]
            assert b.nodes[e] - 1e-12 <= xj <= b.nodes[e + 1] + 1e-12
            free = b.free_index[2 * e + np.arange(4)]
            for got, want in zip((N[j], N1[j], N2[j]), hermite_shape_functions(xi[j], length[j])):
                np.testing.assert_array_equal(got, np.where(free >= 0, want, 0.0))
            np.testing.assert_array_equal(dofs[j], np.where(free >= 0, free, b.n_dof))



@pytest.mark.parametrize("speed", [5.0, 20.0])
def test_moving_constant_force_matches_series_solution(paper_bridge, speed):
    """A sprung mass on a 1 N/m spring is a constant force m_v g to ~1e-7 (its body barely
    moves); its midspan deflection over the whole crossing matches the 50-term series
    within 0.3 % of the peak deflection."""
    m = 1650.0
    veh = Vehicle("sprung_mass", m, 0.0, 1.0, 0.0, 0.0, speed, 0.0)
    st = VbiStepper(paper_bridge, veh, Flat(), time_step=1e-3, substeps=2)
    r = st.run()
    ref, _ = moving_force_series(L / 2, r["t"], m * 9.81, speed, PAPER_BRIDGE)
    peak = np.abs(ref).max()
    assert peak > 1.5e-3
    assert np.abs(r["bridge_mid_disp"] - ref).max() < 3e-3 * peak
    # and the contact force stays the weight
    np.testing.assert_allclose(r["contact_force"], m * 9.81, rtol=1e-6)


def _mode5_free_vibration(bridge, substeps, duration=1.0):
    """Midspan free vibration starting from the FE mode-5 shape; vehicle far off the bridge."""
    import scipy.linalg

    w2, phi = scipy.linalg.eigh(bridge.stiffness.toarray(), bridge.mass.toarray(), subset_by_index=[4, 4])
    veh = Vehicle("sprung_mass", 1500.0, 0.0, 170e3, 0.0, 0.0, 5.0, -1000.0)
    st = VbiStepper(bridge, veh, Flat(), time_step=1e-3, substeps=substeps, duration=duration)
    n = bridge.n_dof
    st.u[:n] = phi[:, 0]
    st.acc[:n] = -w2[0] * phi[:, 0]
    r = st.run()
    return r["t"], r["bridge_mid_disp"], np.sqrt(w2[0])


def _zero_crossing_frequency(t, y):
    s = np.flatnonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0)
    tz = t[s] - y[s] * (t[s + 1] - t[s]) / (y[s + 1] - y[s])
    return (tz.size - 1) / (2 * (tz[-1] - tz[0]))


def test_newmark_period_error_of_mode5(paper_bridge):
    """At 1 sub-step mode 5 oscillates at (2/Δt)·arctan(ωΔt/2)/2π (−2.86 % at Δt = 1 ms,
    docs/physics.md §4), within 0.05 %; more sub-steps approach the true frequency."""
    errors = []
    for sub in (1, 2, 4, 8):
        t, y, omega = _mode5_free_vibration(paper_bridge, sub)
        f_apparent = _zero_crossing_frequency(t, y)
        dt = 1e-3 / sub
        f_newmark = (2 / dt) * np.arctan(omega * dt / 2) / (2 * np.pi)
        assert f_apparent == pytest.approx(f_newmark, rel=5e-4)
        errors.append(f_apparent / (omega / (2 * np.pi)) - 1)
    assert errors[0] == pytest.approx(-0.0286, abs=0.001)
    assert all(abs(b) < abs(a) for a, b in zip(errors, errors[1:]))
    assert abs(errors[-1]) < 0.001


@pytest.mark.parametrize("model", ["sprung_mass", "two_mass", "wheel_two_mass"])
def test_parked_vehicle_static_deflection(model):
    """v → 0 at midspan, damped bridge and suspension: the midspan settles at PL³/48EI
    (1.892 mm for 1650 kg, docs/physics.md §9) within 0.1 %, the body with it, and the
    contact force equals the weight."""
    bridge = Bridge(**{**PAPER_BRIDGE, "damping_ratio": 0.1})
    veh = Vehicle(model, 1500.0, 150.0, 170e3, 0.7, 0.3, 1e-9, L / 2)
    st = VbiStepper(bridge, veh, Flat(), time_step=1e-3, substeps=1, duration=15.0)
    r = st.run()
    p = veh.total_mass * 9.81
    static = -p * L**3 / (48 * E * I)
    if model != "sprung_mass":
        assert static == pytest.approx(-1.892e-3, rel=1e-3)
    assert r["bridge_mid_disp"][-1] == pytest.approx(static, rel=1e-3)
    assert r["body_disp"][-1] == pytest.approx(static, rel=1e-3)
    # mean over the last second: with one sub-step, average-acceleration Newmark keeps a
    # small Nyquist-rate ripple of the stiff axle-on-deck mode excited by the sudden load
    assert r["contact_force"][-1000:].mean() == pytest.approx(p, rel=1e-4)


def _newmark_moving_force(solve, mass, force, dt, dtype):
    """Average-acceleration Newmark from rest under force[k] (N by DOF) at step k:
    [m_b] ü + [k_b] u = f, ``solve(rhs)`` = K̂⁻¹ rhs with K̂ = [k_b] + (4/Δt²)[m_b]; the
    displacements of every step."""
    a0, a2 = dtype(4.0 / dt**2), dtype(4.0 / dt)
    n = mass.shape[0]
    u, vel, acc = (np.zeros(n, dtype) for _ in range(3))
    out = np.zeros((force.shape[0], n), dtype)
    for k in range(1, force.shape[0]):
        new = solve(force[k] + mass @ (a0 * u + a2 * vel + acc))
        new_acc = a0 * (new - u) - a2 * vel - acc
        vel = vel + (dtype(dt) / 2) * (acc + new_acc)
        u, acc = new, new_acc
        out[k] = u
    return out


@pytest.mark.skipif(np.finfo(np.longdouble).eps > 1e-18, reason="numpy's longdouble is no wider than float64 here")
def test_modal_basis_against_extended_precision(paper_bridge):
    """Bridge.modal_basis on the paper mesh against the mesh's own matrices in extended
    precision (numpy longdouble, a 64-bit mantissa):

    * λ_i within 1e-12 of the Rayleigh quotient φ_iᵀKφ_i / φ_iᵀMφ_i, and the first five
      modes mixing in others by < 1e-13, |φ_jᵀ(K − λ_i M)φ_i| / |λ_j − λ_i|; Φᵀ M Φ = I;
    * a moving force over the paper crossing (8 kN at 5 m/s, Δt = 0.25 ms, 24 000 steps)
      by Newmark in the modes within 3e-11 of the midspan deflection's peak from the
      exact discrete solution (the nodal run in extended precision, K̂ formed in it too),
      and the banded nodal run in float64 (what the numpy path does) within 3e-10 of it:
      the margin test_fast_kernel gives the modal basis's free run against the numpy path.
    """
    import scipy.linalg

    from vbi_ros.physics.linalg import symmetric_from_banded

    b = paper_bridge
    lam, phi = b.modal_basis()
    n = b.n_dof
    ld = np.longdouble
    mass, stiff = symmetric_from_banded(b.mass_banded), symmetric_from_banded(b.stiffness_banded)
    ml, kl, pl = mass.astype(ld), stiff.astype(ld), phi.astype(ld)
    a, m = pl.T @ (kl @ pl), pl.T @ (ml @ pl)
    quotient = np.diag(a) / np.diag(m)
    assert np.max(np.abs(lam - quotient.astype(float)) / lam) < 1e-12
    mix = np.abs((a - m * quotient[None, :]).astype(float) / (lam[None, :] - lam[:, None] + np.eye(n)))
    np.fill_diagonal(mix, 0.0)
    assert mix[:, :5].max() < 1e-13
    assert np.abs(m.astype(float) - np.eye(n)).max() < 1e-13

    dt, speed, steps = 0.25e-3, 5.0, int(round(L / 5.0 / 0.25e-3))
    force = np.zeros((steps + 1, n))
    for k in range(steps + 1):
        dofs, shape, _, _ = b.interpolation(min(speed * k * dt, L))
        force[k, dofs] = -8e3 * shape
    keff = kl + ld(4.0 / dt**2) * ml

    # K̂⁻¹ in extended precision by Gauss-Jordan (numpy's solvers are double only)
    aug = np.concatenate([keff, np.eye(n, dtype=ld)], axis=1)
    for i in range(n):
        aug[i] /= aug[i, i]
        col = aug[:, i].copy()
        col[i] = 0
        aug -= col[:, None] * aug[i][None, :]
    inverse = aug[:, n:]
    exact = _newmark_moving_force(lambda r: inverse @ r, ml, force.astype(ld), dt, ld).astype(float)
    factor = scipy.linalg.cho_factor(stiff + 4.0 / dt**2 * mass)
    nodal = _newmark_moving_force(lambda r: scipy.linalg.cho_solve(factor, r), mass, force, dt, np.float64)
    modal = _newmark_moving_force(lambda r: r / (4.0 / dt**2 + lam), np.eye(n), force @ phi, dt, np.float64) @ phi.T

    mid_dofs, mid_shape, _, _ = b.interpolation(L / 2)
    def deflection(u):
        return u[:, mid_dofs] @ mid_shape
    peak = np.abs(deflection(exact)).max()
    assert np.abs(deflection(modal) - deflection(exact)).max() < 3e-11 * peak
    assert np.abs(deflection(nodal) - deflection(exact)).max() < 3e-10 * peak


def test_modal_basis_is_kept_per_mesh():
    """A process computes a mesh's modal basis once: an equal mesh gets the same (read-only)
    arrays, another mesh (a damage zone) its own."""
    from vbi_ros.physics.bridge import DamageZone

    one = Bridge(**{**PAPER_BRIDGE, "elements": 12}).modal_basis()
    again = Bridge(**{**PAPER_BRIDGE, "elements": 12}).modal_basis()
    assert again[0] is one[0] and again[1] is one[1]
    assert not one[1].flags.writeable
    with pytest.raises(ValueError):
        one[1][0, 0] = 1.0
    damaged = Bridge(**{**PAPER_BRIDGE, "elements": 12}, damage=(DamageZone(10.0, 12.5, 0.3),)).modal_basis()
    assert damaged[0].shape != one[0].shape or not np.array_equal(damaged[0], one[0])

"""The numba kernel ``vbi_ros.physics._fast.advance_steps`` against ``VbiStepper._step``.

The kernel is driven from a ``VbiStepper``'s own tables and state (it is not wired into
``vbi.py`` here), and compared step by step with the numpy/LAPACK path:

* *one-step* check: at every internal step the kernel starts from the numpy state, so
  any difference in the equations shows up at once (agreement to ~1e-13);
* *free-running* check: kernel and numpy each integrate the whole crossing on their
  own.  The two differ only in BLAS/LAPACK summation order, but round-off is amplified
  by the undamped high-frequency modes of the average-acceleration scheme (a 1e-15
  relative perturbation of the numpy path's own initial state gives the same spread:
  ~1e-11 in displacements for 40 elements, ~1e-9 for 160), hence the per-size
  tolerances below.

``pytest -s`` also prints µs/step for the numpy path and the kernel.
"""
from __future__ import annotations

import time

import numpy as np
import pytest

numba = pytest.importorskip("numba")

from scipy.linalg import blas, lapack  # noqa: E402

from references import SineProfile  # noqa: E402
from vbi_ros.physics._fast import (  # noqa: E402
    advance_steps,
    fast_available,
    sample_columns,
    sample_row,
    sbmv_upper,
    stepper_tables,
    unit_factor,
    unit_solve,
    unit_solve2,
)
from vbi_ros.physics.beam import BANDWIDTH, Bridge  # noqa: E402
from vbi_ros.physics.vbi import VbiStepper  # noqa: E402
from vbi_ros.physics.vehicle import Vehicle  # noqa: E402


class Flat(SineProfile):
    """Perfectly smooth road (duck-typed, like SineProfile: not a RoadProfile)."""

    def __init__(self):
        super().__init__(0.0, 1.0)


def make_stepper(elements=40, bridge_zeta=0.0, vehicle_zeta=0.0, road=None, start=0.0,
                 duration=0.0, substeps=1, bridge=None, vehicle_model="two_mass"):
    b = bridge if bridge is not None else Bridge(30.0, 27.5e9, 0.175, 1000.0, elements, bridge_zeta)
    veh = Vehicle(vehicle_model, 1500.0, 150.0, 170e3, vehicle_zeta, 0.3, 5.0, start)
    return VbiStepper(b, veh, road if road is not None else Flat(), time_step=1e-3,
                      substeps=substeps, duration=duration, method="banded")


def kernel_state(st):
    """Copies of a stepper's state in the kernel's layout."""
    return st._zs.copy(), st.u.copy(), st.vel.copy(), st.acc.copy()


QUANTITIES = ("qv", "vv", "av", "u", "vel", "acc", "mid_disp", "mid_acc")


def snapshot(st, state, u, vel, acc):
    """The compared quantities: body state, all bridge DOFs and the midspan sensor."""
    md, mn = st._mid[0], st._mid[1]
    return dict(qv=state[0, 0], vv=state[1, 0], av=state[2, 0], u=u, vel=vel, acc=acc,
                mid_disp=mn @ u[md], mid_acc=mn @ acc[md])


def compare_crossing(st, modal_basis=True):
    """Integrate the whole pass both ways; max errors relative to each quantity's peak.

    Returns (free-running errors, one-step errors), dicts over QUANTITIES.  The
    free-running kernel is called once per sensor sample with ``count = substeps``, as
    ``advance`` would; the one-step kernel starts every internal step from the numpy state.
    ``modal_basis``: as :func:`stepper_tables` (False: the banded step on the nodal DOFs).
    """
    args = stepper_tables(st, modal_basis)
    free = kernel_state(st)
    err_free = dict.fromkeys(QUANTITIES, 0.0)
    err_local = dict.fromkeys(QUANTITIES, 0.0)
    scale = dict.fromkeys(QUANTITIES, 0.0)

    def accumulate(err, ref, got):
        for q in QUANTITIES:
            err[q] = max(err[q], float(np.max(np.abs(got[q] - ref[q]))))

    for sample in range(st.n_samples - 1):
        for _ in range(st.substeps):
            local = kernel_state(st)
            advance_steps(st.k, 1, *local, args)
            st._step()
            ref = snapshot(st, st._zs, st.u, st.vel, st.acc)
            for q in QUANTITIES:
                scale[q] = max(scale[q], float(np.max(np.abs(ref[q]))))
            accumulate(err_local, ref, snapshot(st, *local))
        advance_steps(sample * st.substeps, st.substeps, *free, args)
        accumulate(err_free, ref, snapshot(st, *free))
    assert st.k == st.n_steps
    return ({q: err_free[q] / scale[q] for q in QUANTITIES},
            {q: err_local[q] / scale[q] for q in QUANTITIES})


# Relative tolerances (error / peak of the quantity over the crossing).  Observed values
# are ~10-30x smaller; accelerations (a0 Δu − a2 v − a3 a, a0 = 4/Δt²) and 160 elements
# (stiffer rotation modes, cond(K̂) ∝ 1/l⁴) carry the most round-off, for the numpy path
# itself as much as for the kernel (a 1-ulp perturbation of the numpy input gives the
# same spread).
_DISP = ("qv", "u", "mid_disp")
_ACC = ("acc", "mid_acc")
FREE_SMALL = dict(dict.fromkeys(_DISP, 1e-10), vv=1e-9, vel=1e-8, av=1e-8, **dict.fromkeys(_ACC, 1e-6))
FREE_160 = dict(dict.fromkeys(_DISP, 3e-8), vv=3e-8, vel=1e-6, av=3e-8, **dict.fromkeys(_ACC, 1e-5))
STEP_SMALL = dict(dict.fromkeys(_DISP, 1e-13), vv=3e-12, vel=1e-9, av=1e-9, **dict.fromkeys(_ACC, 1e-7))
STEP_160 = dict(dict.fromkeys(_DISP, 2e-11), vv=1e-11, vel=1e-7, av=1e-9, **dict.fromkeys(_ACC, 1e-5))
# A finite element bridge in its own modal basis (the compiled default up to
# MODAL_FE_MAX_DOFS) does not share the numpy path's rounding: the numpy path forms
# K̂ = K + a0 M, whose rounding (ε·a0 M) shifts the first mode's stiffness by ~2e-11,
# and drifts from the exact discrete solution by 1.1e-10 of the deflection over the
# paper crossing, where the modal basis drifts by 7e-12 (test_beam, extended precision).
# The free-running difference of the displacements is then the numpy path's own drift.
FREE_MODAL_DISP = 3e-10


def check(st, free_tol=FREE_SMALL, step_tol=STEP_SMALL, modal_basis=True):
    """Compare a crossing both ways (:func:`compare_crossing`) within the tolerances; the
    displacements of the modal basis's free run within :data:`FREE_MODAL_DISP` at least."""
    if stepper_tables(st, modal_basis).modal_fe:
        free_tol = dict(free_tol, **{q: max(free_tol[q], FREE_MODAL_DISP) for q in _DISP})
    free, local = compare_crossing(st, modal_basis)
    size = f"{st.bridge.n_dof:4d} DOFs"
    print(f"\n{size} free: " + " ".join(f"{q}={free[q]:.1e}" for q in QUANTITIES))
    print(f"{size} step: " + " ".join(f"{q}={local[q]:.1e}" for q in QUANTITIES))
    for q in QUANTITIES:
        assert local[q] <= step_tol[q], ("one step", q, local[q])
        assert free[q] <= free_tol[q], ("whole crossing", q, free[q])


# ------------------------------------------------------------------ building blocks
def test_fast_available():
    assert fast_available() is True


def ref_dsbmv_upper(k, alpha, a, x, y):
    """Reference BLAS dsbmv, UPLO='U', INCX=INCY=1, BETA=1: a literal transcription."""
    n = a.shape[1]
    for j in range(n):
        temp1 = alpha * x[j]
        temp2 = 0.0
        l = k - j
        for i in range(max(0, j - k), j):
            y[i] = y[i] + temp1 * a[l + i, j]
            temp2 = temp2 + a[l + i, j] * x[i]
        y[j] = y[j] + temp1 * a[k, j] + alpha * temp2


def ref_dpbtrs_upper(k, a, x):
    """Reference LAPACK dpbtrs, UPLO='U': dtbsv('U','T','N') then dtbsv('U','N','N')."""
    n = a.shape[1]
    for j in range(n):
        temp = x[j]
        l = k - j
        for i in range(max(0, j - k), j):
            temp = temp - a[l + i, j] * x[i]
        x[j] = temp / a[k, j]
    for j in range(n - 1, -1, -1):
        if x[j] != 0.0:
            l = k - j
            x[j] = x[j] / a[k, j]
            temp = x[j]
            for i in range(j - 1, max(0, j - k) - 1, -1):
                x[i] = x[i] - temp * a[l + i, j]


def random_band(n, rng, u=BANDWIDTH):
    """A random SPD band matrix (dense) and its upper banded storage."""
    dense = rng.standard_normal((n, n))
    band = np.triu(np.tril(dense + dense.T, u), -u)
    band += (2 * u + 2) * np.abs(band).max() * np.eye(n)      # diagonally dominant: SPD
    ab = np.zeros((u + 1, n))
    for k in range(min(u, n - 1) + 1):
        ab[u - k, k:] = np.diagonal(band, k)
    return band, ab


@pytest.mark.parametrize("u", [BANDWIDTH, 0], ids=["fe-band", "diagonal"])
@pytest.mark.parametrize("n", [1, 2, 3, 4, 7, 40])
def test_banded_blocks(n, u):
    """The mat-vec bit-identical to reference BLAS, the solves equal to reference and
    scipy's LAPACK to round-off.  Half-bandwidth 3 (finite element bridge) and 0 (modal
    bridge), n below and above the 4 rows the register path of half-bandwidth 3 needs."""
    rng = np.random.default_rng(n)
    band, ab = random_band(n, rng, u)
    x = rng.standard_normal(n + 1)  # one extra "ground" entry, as in the stepper
    # mat-vec, BETA = 0 and BETA = 1
    y = np.zeros(n + 1)
    sbmv_upper(1.0, ab, x, y)
    ref = np.zeros(n + 1)
    ref_dsbmv_upper(u, 1.0, ab, x, ref)
    assert np.array_equal(y, ref) and y[n] == 0.0
    np.testing.assert_allclose(y[:n], blas.dsbmv(u, 1.0, ab, x), rtol=1e-13, atol=1e-13)
    y0 = rng.standard_normal(n)
    y, ref = y0.copy(), y0.copy()
    sbmv_upper(0.7, ab, x, y)
    ref_dsbmv_upper(u, 0.7, ab, x, ref)
    assert np.array_equal(y, ref)
    np.testing.assert_allclose(y, blas.dsbmv(u, 0.7, ab, x, beta=1.0, y=y0.copy()), rtol=1e-13, atol=1e-13)
    # Cholesky solves, one and two columns: the kernel's V, 1/D² form of LAPACK's factor
    # against reference dpbtrs and scipy's LAPACK (to round-off: reciprocal, not division)
    chol, info = lapack.dpbtrf(ab)
    assert info == 0
    chol = np.ascontiguousarray(chol)
    vf, pinv = unit_factor(chol)
    z = rng.standard_normal(n + 1)
    x[min(1, n - 1)] = 0.0
    ref_x, ref_z = x.copy(), z.copy()
    ref_dpbtrs_upper(u, chol, ref_x)
    ref_dpbtrs_upper(u, chol, ref_z)
    sol = x.copy()
    unit_solve(vf, pinv, sol)
    assert sol[n] == x[n]
    np.testing.assert_allclose(sol[:n], ref_x[:n], rtol=1e-12, atol=1e-14)
    s1, s2 = x.copy(), z.copy()
    unit_solve2(vf, pinv, s1, s2)
    assert np.array_equal(s1, sol) and s1[n] == x[n] and s2[n] == z[n]
    np.testing.assert_allclose(s2[:n], ref_z[:n], rtol=1e-12, atol=1e-14)
    lap, info = lapack.dpbtrs(chol, np.stack([x[:n], z[:n]], axis=1))
    assert info == 0
    np.testing.assert_allclose(np.stack([s1[:n], s2[:n]], axis=1), lap, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(band @ s1[:n], x[:n], rtol=1e-10, atol=1e-12)


def test_mismatched_tables_are_rejected():
    """Banded matrices of different shapes (a damping matrix of another bandwidth) or
    state vectors of the wrong size are refused, not read out of bounds."""
    st = make_stepper(elements=4, bridge_zeta=0.02)
    args = stepper_tables(st, modal_basis=False)
    with pytest.raises(ValueError):
        advance_steps(0, 1, *kernel_state(st), args._replace(damping=np.ascontiguousarray(args.damping[:1])))
    state, u, vel, acc = kernel_state(st)
    with pytest.raises(ValueError):
        advance_steps(0, 1, state, u[:-1], vel[:-1], acc[:-1], args)


def test_step_range_is_checked():
    st = make_stepper(elements=4)
    args = stepper_tables(st)
    with pytest.raises(ValueError):
        advance_steps(st.n_steps, 1, *kernel_state(st), args)
    with pytest.raises(ValueError):
        advance_steps(0, -1, *kernel_state(st), args)


# ------------------------------------------------------------------ whole crossings
@pytest.mark.parametrize("modal_basis", [True, False], ids=["modal basis", "banded"])
def test_undamped_smooth_road(modal_basis):
    st = make_stepper(elements=40, road=Flat())
    assert st._mass_shift == 0.0 and st._velocity_shift == 0.0 and st.vehicle.suspension_damping == 0.0
    assert stepper_tables(st, modal_basis).modal_fe == modal_basis
    check(st, modal_basis=modal_basis)


@pytest.mark.parametrize("modal_basis", [True, False], ids=["modal basis", "banded"])
def test_damped_bridge_and_vehicle_sine_road(modal_basis):
    st = make_stepper(elements=40, bridge_zeta=0.02, vehicle_zeta=0.2, road=SineProfile(0.001, 2.0))
    assert st._mass_shift != 0.0 and st._velocity_shift != 0.0 and st.vehicle.suspension_damping > 0.0
    check(st, modal_basis=modal_basis)


@pytest.mark.parametrize("elements, tol", [(1, (FREE_SMALL, STEP_SMALL)), (40, (FREE_SMALL, STEP_SMALL)),
                                            (160, (FREE_160, STEP_160))])
def test_entering_and_leaving(elements, tol):
    st = make_stepper(elements=elements, bridge_zeta=0.02, vehicle_zeta=0.2, road=SineProfile(0.001, 2.0),
                      start=-2.0, duration=8.0)
    on = st._on_bridge[:, 0]
    assert not on[0] and on.any() and not on[-1]
    assert np.count_nonzero(np.diff(on.astype(int))) == 2  # enters once, leaves once
    check(st, *tol)


def test_modal_bridge():
    """Diagonal bridge (bandwidth 0), contact over all 10 modes, explicit per-mode damping
    matrix, entering and leaving the bridge, damaged (Ritz) mode shapes."""
    from vbi_ros.physics.bridge import DamageZone
    from vbi_ros.physics.modal import ModalBridge

    b = ModalBridge(30.0, 27.5e9, 0.175, 1000.0, 10, 0.02, (DamageZone(13.5, 16.5, 0.3),))
    st = make_stepper(bridge=b, vehicle_zeta=0.2, road=SineProfile(0.001, 2.0), start=-2.0, duration=8.0)
    assert st.bridge.bandwidth == 0 and st._dofs.shape[2] == 10 and st._has_damping
    assert stepper_tables(st).keff_chol.shape == (1, 10)
    check(st)


def test_modal_bridge_sines_evaluated_in_the_step():
    """The undamaged modal bridge on the compiled path: the step evaluates sin(iπx/L) and
    its derivatives at the contact point (no tables made), and integrates the crossing the
    numpy path integrates from the tables, entering and leaving the bridge."""
    from vbi_ros.physics.modal import ModalBridge

    b = ModalBridge(30.0, 27.5e9, 0.175, 1000.0, 10, 0.02)
    assert b.sine_modes
    veh = Vehicle("two_mass", 1500.0, 150.0, 170e3, 0.2, 0.3, 5.0, -2.0)
    fast = VbiStepper(b, veh, SineProfile(0.001, 2.0), time_step=1e-3, duration=8.0, method="fast")
    args = stepper_tables(fast)
    assert fast._shapes_in_step and fast._shape_tables is None and args.sine_shapes
    assert args.N.shape == (1, 1, 10) and args.contact_x.shape == args.lift.shape
    st = make_stepper(bridge=b, vehicle_zeta=0.2, road=SineProfile(0.001, 2.0), start=-2.0, duration=8.0)
    assert not st._shapes_in_step
    st._shapes_in_step = True       # the compiled path's tables, the numpy path on the full ones
    assert stepper_tables(st).sine_shapes and st._dofs.shape == (st.n_steps + 1, 1, 10)
    check(st)


@pytest.mark.parametrize("modal_basis", [True, False], ids=["modal basis", "banded"])
def test_damaged_fe_bridge_wheel_model(modal_basis):
    """A mesh conforming to a damage zone (elements of unequal length) and the wheel model's
    contact moment (load vector {N} + Δx{N'} differs from {N})."""
    from vbi_ros.physics.bridge import DamageZone
    from vbi_ros.physics.road import SineRoad

    b = Bridge(30.0, 27.5e9, 0.175, 1000.0, 40, 0.02, damage=(DamageZone(7.1, 9.4, 0.5),))
    assert not b.uniform and b.n_elements > 40
    st = make_stepper(bridge=b, vehicle_zeta=0.2, road=SineRoad(0.002, 0.4), start=-1.0, duration=3.0,
                      substeps=2, vehicle_model="wheel_two_mass")
    assert np.abs(st.moment_offset).max() > 1e-3          # the contact moment is at work
    check(st, modal_basis=modal_basis)


def test_fe_bridge_runs_in_its_modal_basis_up_to_a_size():
    """The compiled step takes a mesh of at most MODAL_FE_MAX_DOFS DOFs in its modal basis
    (the state goes in as Φᵀ[m_b]u and comes back as Φq, the identity to round-off); a
    finer mesh, or ``modal_basis=False``, takes the banded step."""
    from vbi_ros.physics._fast import MODAL_FE_MAX_DOFS

    st = make_stepper(elements=40)
    args = stepper_tables(st)
    n = st.bridge.n_dof
    assert args.modal_fe and args.modes.shape == (n + 1, n) and args.to_modal.shape == (n, n)
    u = np.random.default_rng(3).standard_normal(n)
    assert np.allclose(args.modes[:n] @ (args.to_modal @ u), u, rtol=0, atol=1e-13 * np.abs(u).max())
    assert not stepper_tables(st, modal_basis=False).modal_fe
    fine = make_stepper(elements=MODAL_FE_MAX_DOFS // 2 + 1)
    assert fine.bridge.n_dof > MODAL_FE_MAX_DOFS and not stepper_tables(fine).modal_fe


def test_fe_shapes_evaluated_in_the_step():
    """The finite element bridge on the compiled path makes no contact tables: the step
    locates each contact point in its element and evaluates the Hermitian shapes there
    (uniform and conforming meshes).  The step's shapes are the tables' bits: the sample
    row from them equals the one from the tables at the start (off the deck), on it and
    at the end; the crossings above compare the compiled step with the numpy path."""
    from vbi_ros.physics.bridge import DamageZone

    for b in (Bridge(30.0, 27.5e9, 0.175, 1000.0, 40, 0.02),
              Bridge(30.0, 27.5e9, 0.175, 1000.0, 40, 0.02, damage=(DamageZone(7.1, 9.4, 0.5),))):
        veh = Vehicle("two_mass", 1500.0, 150.0, 170e3, 0.2, 0.3, 5.0, -2.0)
        fast = VbiStepper(b, veh, SineProfile(0.001, 2.0), time_step=1e-3, duration=8.0, method="fast")
        args = stepper_tables(fast, modal_basis=False)
        assert fast._shapes_in_step and fast._shape_tables is None and args.hermite_shapes
        assert args.N.shape == (1, 1, 4) and args.nodes.shape == b.nodes.shape
        assert (args.element_length > 0.0) == b.uniform
        tables = [a[:, None, :].copy() for a in b.contact_shapes(fast._contact_x.ravel())]
        tabled = args._replace(hermite_shapes=False, dofs=tables[0], N=tables[1], N1=tables[2], N2=tables[3])
        fast.run(max_samples=4000)
        state = kernel_state(fast)
        mid = np.ascontiguousarray(fast._mid[0], dtype=np.int64), np.ascontiguousarray(fast._mid[1])
        for k in (0, 1, 2000, 4000, 5999, fast.n_steps):
            row = np.empty(sample_columns(fast.scan.n_dofs, fast.scan.n_contacts))
            ref = np.empty_like(row)
            sample_row(k, *state, *mid, row, args)
            sample_row(k, *state, *mid, ref, tabled)
            assert np.array_equal(row, ref) and np.any(row[-3:] != 0.0)


def test_substeps_and_single_call():
    """count > 1 per call (substeps = 4), and the whole pass in one call."""
    st = make_stepper(elements=20, bridge_zeta=0.02, vehicle_zeta=0.2, road=SineProfile(0.001, 2.0),
                      start=-1.0, duration=3.0, substeps=4)
    whole = kernel_state(st)
    args = stepper_tables(st)
    advance_steps(0, st.n_steps, *whole, args)
    check(st)  # leaves st at the end of the pass
    end = snapshot(st, st._zs, st.u, st.vel, st.acc)
    got = snapshot(st, *whole)
    for q in ("qv", "vv", "u", "vel", "mid_disp"):
        np.testing.assert_allclose(got[q], end[q], rtol=0, atol=1e-9 * np.max(np.abs(end[q])) + 1e-300)


# ------------------------------------------------------------------ timing (print only)
def _best(fn, repeats=3):
    """Smallest CPU time (process_time, robust to other load on the machine) of fn()."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def test_print_timings():
    """µs per internal step: numpy ``_step``, kernel in one call, kernel one step per call."""
    rows = []
    for elements in (40, 160, 640, 2560):
        st = make_stepper(elements=elements, bridge_zeta=0.02, vehicle_zeta=0.2, road=SineProfile(0.001, 2.0))
        args = stepper_tables(st)
        state0 = kernel_state(st)
        m = 1000 if elements <= 160 else 200

        def numpy_steps():
            st.reset()
            for _ in range(m):
                st._step()

        def kernel_bulk():
            advance_steps(0, m, *[a.copy() for a in state0], args)

        def kernel_single():
            state = [a.copy() for a in state0]
            for k in range(m):
                advance_steps(k, 1, *state, args)

        rows.append((elements, *(1e6 * _best(f) / m for f in (numpy_steps, kernel_bulk, kernel_single))))
    print("\nCPU µs per internal step (time_step 1 ms, damped bridge and vehicle)")
    print("elements   numpy _step   kernel, one call   kernel, count=1 per call")
    for r in rows:
        print(f"{r[0]:8d}  {r[1]:12.1f}  {r[2]:17.2f}  {r[3]:25.2f}")


def test_solver_method_parameter_chooses_the_implementation():
    """``solver.method`` (vbi-simulate --set solver.method=banded) picks the numpy/LAPACK
    reference path; it integrates the same crossing as the kernel (round-off apart)."""
    from pathlib import Path

    from vbi_ros.params import ParameterError, load_parameter_file
    from vbi_ros.scenario import BRIDGE_SIM_SCHEMA, stepper_from_params

    paper = Path(__file__).resolve().parents[1] / "config" / "paper.yaml"
    runs = {}
    for method in ("fast", "banded"):
        p = load_parameter_file(paper, BRIDGE_SIM_SCHEMA, [f"solver.method={method}", "simulation.duration=0.2"])
        st = stepper_from_params(p)
        assert st.method == method
        runs[method] = st.run()["body_acc"]
    np.testing.assert_allclose(runs["fast"], runs["banded"], rtol=0, atol=1e-9 * np.abs(runs["banded"]).max())
    with pytest.raises(ParameterError, match="solver.method"):
        load_parameter_file(paper, BRIDGE_SIM_SCHEMA, ["solver.method=quick"])

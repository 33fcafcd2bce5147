#!/usr/bin/env python3
"""What the compiled finite element step's parts cost, one at a time (a benchmark, not a
test: prints a table).

The whole-run profile of the paper case (docs/performance.md, eighth round) puts most of
the compiled step in three loops over the bridge DOFs.  Each is timed here on its own,
in a numba loop of many calls on the paper bridge's matrices, next to one internal step
of the paper crossing itself, all in this run:

``two solves``
    K̂_b⁻¹ of the right-hand side and of {p} at once (``_fast._unit_solve2``, ku = 3): two
    triangular chains of n rows each way, interleaved.
``one solve``
    one column through the loop for any half-bandwidth (``_fast._unit_solve``), whose
    previous rows go through a store and a load: what the chain costs without the
    registers ``_unit_solve2`` keeps them in.
``mass product``
    [m_b]x, row by row (``_fast._sbmv_row``, the reference ``dsbmv`` order).
``Newmark update``
    the update of every bridge DOF and the next step's predictors (``_fast._newmark``,
    ``_fast._predict``).
``whole step``
    the paper crossing's integration (``VbiStepper.run`` on config/paper.yaml with 4
    sub-steps, the compiled kernel) per internal step, road and tables made beforehand.

Then a prototype, for comparison: the bridge part of a step in the mesh's own modal
basis (every mode of K φ = λ M φ, M-orthonormal), where mass, damping and K̂_b are
diagonal and no solve chain is left.  Per step: the contact vectors from the 4 rows of
Φ of the contact's element, the predictors, the sums of the contact's parts, the
Sherman-Morrison sums, the Newmark update and the sensor's sums, over every mode.  It
is timed as the kernel would compile it (sums in order) and with the sums reassociated
(vectorised), both with reciprocals of the modal K̂_b.  It computes the step's
arithmetic on the real matrices but is not a kernel: timing only.

ns per call, for the paper mesh (40 elements, 80 DOFs) and four times as fine.  The
parts overlap in the real step (the CPU runs independent work side by side), so they do
not add up to it.  Usage: python bench/step_parts.py
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vbi_ros.params import load_parameter_file  # noqa: E402
from vbi_ros.physics import _compile, _fast  # noqa: E402
from vbi_ros.scenario import BRIDGE_SIM_SCHEMA, stepper_from_params  # noqa: E402

#: calls per timing, and timings per part (the median is reported)
CALLS = 100_000
REPEATS = 5


def _loops():
    """The numba loops that time each part (compiled here: the parts are inlined helpers)."""
    numba = _compile.use_compiler()
    jit = numba.njit(fastmath={"contract"})
    unit_solve2, unit_solve, sbmv_row = _fast._unit_solve2, _fast._unit_solve, _fast._sbmv_row
    newmark, predict = _fast._newmark, _fast._predict

    @jit
    def two_solves(calls, vf, pinv, x, z):
        for _ in range(calls):
            unit_solve2(vf, pinv, x, z, 3)
            x[0] += 1.0          # a dependence between calls, as between steps

    @jit
    def one_solve(calls, vf, pinv, x):
        for _ in range(calls):
            unit_solve(vf, pinv, x, 3)
            x[0] += 1.0

    @jit
    def mass_product(calls, ab, x, y):
        n = ab.shape[1]
        for _ in range(calls):
            for j in range(n):
                y[j] = sbmv_row(1.0, ab, x, 0.0, j, 3)
            x[0] += y[1] * 1e-30

    @jit
    def newmark_update(calls, u, vel, acc, abar, vbar, xm, y, c):
        n = u.shape[0]
        for _ in range(calls):
            for i in range(n):
                newmark(u, vel, acc, i, y[i] + c[6] * vbar[i], c[0], c[1], c[2], c[3], c[4], c[5])
                predict(u, vel, acc, abar, vbar, xm, i, c[0], c[1], c[2], c[3], c[4], c[5], c[6])
            y[0] += xm[1] * 1e-30

    return two_solves, one_solve, mass_product, newmark_update


def _modal_basis_part(numba, fastmath):
    """The bridge part of a step in the mesh's modal basis (module docstring), compiled
    with ``fastmath``; c = (a0, a1, a2, a3, a4, a5, mass_shift, velocity_shift, speed)."""

    @numba.njit(fastmath=fastmath)
    def part(calls, phi, k_inv, q, qd, qdd, dofs, shapes, c):
        a0, a1, a2, a3, a4, a5, mass_shift, velocity_shift, v = c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8]
        n = k_inv.shape[0]
        s0, s1, s2 = np.empty(n), np.empty(n), np.empty(n)
        abar, vbar, y, w = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
        d0, d1, d2, d3 = dofs[0], dofs[1], dofs[2], dofs[3]
        total = 0.0
        for _ in range(calls):
            for i in range(n):          # contact vectors, predictors
                s0[i] = ((shapes[0, 0] * phi[d0, i] + shapes[0, 1] * phi[d1, i]) + shapes[0, 2] * phi[d2, i]) \
                    + shapes[0, 3] * phi[d3, i]
                s1[i] = ((shapes[1, 0] * phi[d0, i] + shapes[1, 1] * phi[d1, i]) + shapes[1, 2] * phi[d2, i]) \
                    + shapes[1, 3] * phi[d3, i]
                s2[i] = ((shapes[2, 0] * phi[d0, i] + shapes[2, 1] * phi[d1, i]) + shapes[2, 2] * phi[d2, i]) \
                    + shapes[2, 3] * phi[d3, i]
                abar[i] = a0 * q[i] + a2 * qd[i] + a3 * qdd[i]
                vbar[i] = a1 * q[i] + a4 * qd[i] + a5 * qdd[i]
            n_vb, n_ab, n1_vb = 0.0, 0.0, 0.0
            for i in range(n):          # the contact's parts from the old state
                n_vb += s0[i] * vbar[i]
                n_ab += s0[i] * abar[i]
                n1_vb += s1[i] * vbar[i]
            force = 1e3 + 1e-3 * (n_vb + n_ab + n1_vb)
            for i in range(n):          # K̂⁻¹ of the right-hand side and of {p}
                y[i] = (abar[i] - mass_shift * vbar[i]) * k_inv[i]
                w[i] = s0[i] * k_inv[i]
            y0, y1, y2, w0, w1, w2 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
            for i in range(n):          # Sherman-Morrison sums
                r1 = a1 * s0[i] + v * s1[i]
                r2 = a0 * s0[i] + 2.0 * a1 * v * s1[i] + v * v * s2[i]
                yd = y[i] + velocity_shift * vbar[i] - force * w[i]
                y0 += s0[i] * yd
                y1 += r1 * yd
                y2 += r2 * yd
                w0 += s0[i] * w[i]
                w1 += r1 * w[i]
                w2 += r2 * w[i]
            lam = (y0 + 1e-9 * y1 + 1e-12 * y2) / (1.0 + w0 + 1e-9 * w1 + 1e-12 * w2)
            for i in range(n):          # Newmark update
                un = y[i] + velocity_shift * vbar[i] - (force + lam) * w[i]
                du = un - q[i]
                acc_new = a0 * du - a2 * qd[i] - a3 * qdd[i]
                qd[i] = a1 * du - a4 * qd[i] - a5 * qdd[i]
                qdd[i] = acc_new
                q[i] = un
            sensor = 0.0
            for i in range(n):          # the sensor's sums
                sensor += s0[i] * qdd[i] + 2.0 * v * s1[i] * qd[i] + v * v * s2[i] * q[i]
            total += sensor
        return total

    return part


def modal_basis_ns(numba, st) -> tuple[float, float]:
    """ns per step of :func:`_modal_basis_part` on stepper ``st``'s mesh: sums in order,
    and reassociated."""
    from vbi_ros.physics.linalg import symmetric_from_banded

    b = st.bridge
    lower = np.linalg.cholesky(symmetric_from_banded(b.mass_banded))
    reduced = np.linalg.solve(lower, np.linalg.solve(lower, symmetric_from_banded(b.stiffness_banded)).T)
    lam, vectors = np.linalg.eigh(0.5 * (reduced + reduced.T))
    n = b.n_dof
    phi = np.zeros((n + 1, n))
    phi[:n] = np.linalg.solve(lower.T, vectors)          # M-orthonormal modes, a zero ground row
    a_m, beta_k = b.damping_mass_factor, b.damping_stiffness_factor
    k_inv = 1.0 / ((st.a0 + st.a1 * a_m) + (1.0 + st.a1 * beta_k) * lam)
    c = np.array([st.a0, st.a1, st.a2, st.a3, st.a4, st.a5, st._mass_shift, st._velocity_shift,
                  st.vehicle.speed])
    dofs = np.array([n // 2 - 2, n // 2 - 1, n // 2, n // 2 + 1], dtype=np.int64)
    shapes = np.array([[0.5, 0.1, 0.5, -0.1], [-0.2, 0.3, 0.2, 0.3], [4.0, 1.0, -4.0, -1.0]])
    times = []
    for fastmath in ({"contract"}, {"contract", "reassoc", "nsz"}):
        part = _modal_basis_part(numba, fastmath)
        q, qd, qdd = (1e-6 * np.ones(n) for _ in range(3))
        times.append(_median_ns(part, phi, k_inv, q, qd, qdd, dofs, shapes, c))
    return times[0], times[1]


def _median_ns(fn, *args) -> float:
    fn(10, *args)
    times = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        fn(CALLS, *args)
        times.append((time.perf_counter() - t0) / CALLS)
    return 1e9 * float(np.median(times))


def whole_step_ns(params: dict) -> float:
    """Median integration time per internal step of the crossing of ``params``."""
    times = []
    for _ in range(REPEATS + 1):
        stepper = stepper_from_params(params, method="fast")
        t0 = time.perf_counter()
        stepper.run()
        times.append((time.perf_counter() - t0) / stepper.n_steps)
    return 1e9 * float(np.median(times[1:]))


def main() -> int:
    two_solves, one_solve, mass_product, newmark_update = _loops()
    base = load_parameter_file(ROOT / "config/paper.yaml", BRIDGE_SIM_SCHEMA)
    rng = np.random.default_rng(0)
    print(f"Parts of the compiled finite element step (ns per call, median of {REPEATS} x {CALLS} calls)")
    print(f"{'elements':>8} {'DOFs':>5} {'two solves':>11} {'one solve':>10} {'mass product':>13} "
          f"{'Newmark update':>15} {'whole step':>11}")
    for elements in (40, 160):
        params = dict(base, **{"solver.substeps": 4, "bridge.elements": elements})
        st = stepper_from_params(params, method="fast")
        vf, pinv = _fast.unit_factor(st._keff_chol)
        n = st.bridge.n_dof
        x, z = rng.standard_normal(n + 1), rng.standard_normal(n + 1)
        mass = np.ascontiguousarray(st.bridge.mass_banded)
        c = np.array([st.a0, st.a1, st.a2, st.a3, st.a4, st.a5, st._velocity_shift])
        state = [1e-6 * rng.standard_normal(n + 1) for _ in range(7)]
        row = (f"{elements:>8} {n:>5} {_median_ns(two_solves, vf, pinv, x, z):>11.0f} "
               f"{_median_ns(one_solve, vf, pinv, x.copy()):>10.0f} "
               f"{_median_ns(mass_product, mass, x.copy(), np.zeros(n + 1)):>13.0f} "
               f"{_median_ns(newmark_update, *state, c):>15.0f} {whole_step_ns(params):>11.0f}")
        print(row)
    print("The parts overlap inside the step, so they do not add up to it.")
    numba = _compile.use_compiler()
    print("\nPrototype: the bridge part of a step in the mesh's own modal basis (ns per step; timing only)")
    print(f"{'elements':>8} {'modes':>5} {'sums in order':>14} {'sums reassociated':>18}")
    for elements in (40, 160):
        st = stepper_from_params(dict(base, **{"solver.substeps": 4, "bridge.elements": elements}), method="fast")
        ordered, reassociated = modal_basis_ns(numba, st)
        print(f"{elements:>8} {st.bridge.n_dof:>5} {ordered:>14.0f} {reassociated:>18.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

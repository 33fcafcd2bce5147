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
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Numba-compiled Newmark stepping of the coupled vehicle-bridge system.

Compiled twin of :meth:`vbi_ros.physics.vbi.VbiStepper._step` (banded path): the same
equations in the same order, run for many internal steps per call so that the Python /
numpy call overhead of a step is paid once per call instead of once per step.

Building blocks (compiled, ``numba.njit(cache=True)``; banded matrices are in LAPACK *upper*
storage ``ab[u + i - j, j] = A[i, j]``, shape ``(u + 1, n)``, the half-bandwidth u read
from the shape: 3 for the finite element bridge, 0 for the diagonal modal one):

* :func:`sbmv_upper` — y = α A x + y, the loop of reference BLAS ``dsbmv`` (UPLO='U'),
  bit-identical to it (scipy's OpenBLAS sums in other orders and with FMA, so kernel and
  numpy path agree to round-off, ~1e-14 relative in one step);
* :func:`unit_factor`, :func:`unit_solve` / :func:`unit_solve2` — K̂⁻¹x from LAPACK's
  Cholesky factor used as VᵀD²V (no division on the solve's dependency chain: see the
  comment above them), equal to ``dpbtrs`` to round-off;
* :func:`sine_multiples`, :func:`sine_contact_shapes` — sin(iθ), cos(iθ) by rotation and
  the undamaged modal bridge's contact tables from them; the step itself evaluates the
  same rows at the contact point instead of reading tables (``StepperTables.sine_shapes``);
* :func:`hermite_values`, :func:`hermite_contact_shapes` — the
  finite element bridge's Hermitian shapes at a deck position and its contact tables; the
  step evaluates them at the contact point (``StepperTables.hermite_shapes``);
* :func:`sample_row` — the sensor quantities of the current state (every method uses it);
* :func:`advance_steps` — ``count`` internal steps of ``VbiStepper._step``, and
  :func:`record_samples` — whole sensor periods of steps, recording a sample after each:
  Python entry points that check their arguments and run the steps in one compiled call
  (:func:`_run`).

Over a whole crossing the round-off differences from the numpy path are amplified by the
undamped high-frequency modes of the average-acceleration scheme just as a 1-ulp
perturbation of the numpy path itself is (see the test module).  The compiled run allows
floating-point contraction (a*b + c as one fused multiply-add), nothing else, except:

* a finite element mesh of at most :data:`MODAL_FE_MAX_DOFS` DOFs without an explicit
  damping matrix is stepped in its own modal basis (``Bridge.modal_basis``, every mode:
  the same discrete model), where mass, damping and K̂ are diagonal and no solve chain is
  left (:func:`_run_modal_fe`, whose sums may be reassociated so that they vectorise).
  The state goes in as q = Φᵀ[m_b]u and comes back as u = Φq (:func:`to_modal`,
  :func:`from_modal`; ``VbiStepper`` keeps q between calls).  This run is closer to the
  exact discrete solution than the numpy path (which rounds K̂ = K + a0 M as it forms
  it): 7e-12 against 1.1e-10 of the deflection over the paper crossing (test_beam).

:func:`stepper_tables` collects the tables and constants of a ``VbiStepper`` in one
:class:`StepperTables`; :func:`fast_available` tells whether numba can be imported, so
that callers can fall back to the numpy path.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ._compile import compiler_available, use_compiler
from ._compile import inline as _inline
from ._compile import njit as _njit
from ._compile import njit_contract as _njit_contract
from ._compile import njit_vector as _njit_vector

__all__ = ["fast_available", "start_compiler", "advance_steps", "record_samples", "sample_row", "StepperTables",
           "stepper_tables", "SensorFilter", "sosfilt_row", "sample_columns", "sbmv_upper", "unit_factor", "unit_solve",
           "unit_solve2", "sine_multiples", "sine_contact_shapes", "MODE_BLOCK", "hermite_values",
           "hermite_contact_shapes", "to_modal", "from_modal"]


class StepperTables(NamedTuple):
    """Everything the compiled step reads, from one ``VbiStepper`` (SI units).

    r contacts (every wheel of every vehicle, the scanning vehicle's first), m vehicle
    DOFs (all vehicles' internal DOFs z stacked, the scanning vehicle's first), ``width``
    contact DOFs of the bridge (``contact_width``: 4 for the FE bridge, ``modes`` for the
    modal one).  docs/physics.md §3-§4 has the equations.

    Per internal step k and contact j (from ``VbiStepper._contact_tables`` and
    ``_road_input``): ``dofs`` int64 (steps, r, width) contact DOFs (ground index n off
    the bridge), ``N``, ``N1``, ``N2`` float64 (steps, r, width) {N}, {N'}, {N''} there,
    ``moment_offset`` Δx float64 (steps, r) of the load vector {p} = {N} + Δx{N'} (formed
    in the step; 0 without the contact moment); ``on_bridge`` bool (steps, r); ``lift``,
    ``lift_slope``, ``lift_curvature`` r̄, r̄', r̄'' float64 (steps, r); ``contact_x``
    float64 (steps, r) the contact points x̄_c + Δx on the deck (m).  With
    ``sine_shapes`` (the undamaged modal bridge of span ``bridge_length``) the step
    evaluates φ_i = sin(iπx̄/L) and its derivatives at ``contact_x`` itself
    (:func:`_sine_step`, the arithmetic of :func:`sine_contact_shapes`) and ``dofs``,
    ``N``, ``N1``, ``N2`` are (1, r, width) placeholders: a crossing's tables of every
    mode would be tens of MB to write and read.  With ``hermite_shapes`` (the finite
    element bridge, always) the same for its Hermitian elements (:func:`_hermite_step`,
    the functions of :func:`hermite_contact_shapes`): ``element_length`` l_e of the
    uniform mesh or 0, ``nodes`` float64 the node positions (m), ``free_index`` int64 the
    free index of each nodal DOF (< 0 constrained); empty for other bridges.

    Constants: Newmark ``a0``…``a5``.  Per contact: ``speed`` v_j, ``static_load`` W_j,
    ``direct`` (r, 3) the diagonals of Ψ_k, Ψ_c, Ψ_m.  Vehicles, with the effective
    matrix A = a0 M_z + a1 C_z + K_z (block diagonal): ``mass_response``,
    ``damping_response`` A⁻¹M_z, A⁻¹C_z (m, m) (how z answers the Newmark predictors),
    ``response`` (m, r, 2) = A⁻¹[E_k, E_c] (how z answers u_j and u̇_j),
    ``force_stiffness``, ``force_damping`` F_k, F_c (r, m), ``phi`` = F_k + a1 F_c,
    ``coupling`` (r, r, 3): T[j, l] = (φ·response[:, l, 0] + Ψ_k δ_jl, φ·response[:, l, 1]
    + Ψ_c δ_jl, Ψ_m δ_jl), the contact force f_j per unit of contact l's
    (u, u̇, ü)-parts that depend on the new bridge state; ``scan_dofs``,
    ``scan_contacts`` how many of the first DOFs and contacts are the scanning vehicle's
    (:func:`sample_row` reports those).

    Bridge, banded upper storage (u + 1, n): ``mass`` [m_b], ``damping`` D and
    ``keff_chol`` the Cholesky factor of K̂_b = a0[m_b] + a1[c_b] + [k_b], where the
    damping matrix is [c_b] = a_M[m_b] + β_K[k_b] + D (the bridge's
    ``damping_mass_factor``, ``damping_stiffness_factor`` and ``damping_banded``).  The
    step never forms [k_b]{v̄}: with s = 1/(1 + a1 β_K),

        K̂_b⁻¹([m_b]ā + [c_b]v̄) = K̂_b⁻¹([m_b](ā − ``mass_shift``·v̄) + s·D v̄)
                                  + ``velocity_shift``·v̄,

    ``damping_scale`` = s, ``velocity_shift`` = β_K s, ``mass_shift`` = a0 β_K s − s a_M;
    ``has_damping`` says whether D ≠ 0 (else its product is skipped).
    """

    dofs: np.ndarray
    N: np.ndarray
    N1: np.ndarray
    N2: np.ndarray
    moment_offset: np.ndarray
    on_bridge: np.ndarray
    lift: np.ndarray
    lift_slope: np.ndarray
    lift_curvature: np.ndarray
    contact_x: np.ndarray
    sine_shapes: bool
    hermite_shapes: bool
    element_length: float
    nodes: np.ndarray
    free_index: np.ndarray
    bridge_length: float
    a0: float
    a1: float
    a2: float
    a3: float
    a4: float
    a5: float
    speed: np.ndarray
    static_load: np.ndarray
    direct: np.ndarray
    mass_response: np.ndarray
    damping_response: np.ndarray
    response: np.ndarray
    force_stiffness: np.ndarray
    force_damping: np.ndarray
    phi: np.ndarray
    coupling: np.ndarray
    scan_dofs: int
    scan_contacts: int
    mass: np.ndarray
    damping: np.ndarray
    keff_chol: np.ndarray
    unit_factor: np.ndarray
    pivot_inverse: np.ndarray
    modal_fe: bool
    modes: np.ndarray
    to_modal: np.ndarray
    has_damping: bool
    mass_shift: float
    damping_scale: float
    velocity_shift: float


def fast_available() -> bool:
    """True if the compiled kernel can be used (numba is installed; :mod:`._compile`)."""
    return compiler_available()


def start_compiler() -> None:
    """The one-time set-up of the compiled kernels that the first call of a process does
    otherwise, so that a caller can time it apart from the run: loading the prebuilt
    module where there is one for these sources (:mod:`._prebuilt`, a few ms), else
    bringing up numba and its CPU target (its typing and lowering registries; 0.5-1 s
    here with ``import numba``).  Nothing after the first call or without numba."""
    from . import _prebuilt

    if not compiler_available() or _prebuilt.loaded():
        return
    use_compiler()
    try:        # numba's own API for it (stable since 0.4x); without it the first call does it
        from numba.core.registry import cpu_target

        cpu_target.target_context.refresh()
    except (ImportError, AttributeError):  # pragma: no cover
        pass


# ------------------------------------------------------------------ the sine modes
# sin(iθ), cos(iθ) for i = 1 … count: the phasor e^{iθ} raised by rotation,
# (c + js)·(cos θ + j sin θ), and computed directly (math.sin, math.cos) at every
# MODE_BLOCK-th multiple: each rotation adds about 2 ulp of rounding, so the values stay
# within ~2·MODE_BLOCK ulp (≤ 1e-14) of the directly evaluated functions, at a few
# multiplications per value instead of two transcendental calls.  Here, with the step
# that inlines them (a kernel's cache is invalidated by changes to its own file only).

#: multiples between two direct evaluations of the phasor (rotations in between)
MODE_BLOCK = 32


@_inline
def _multiples_row(th, k, j, sin_out, cos_out):
    """Row [k, j] of 3-D outputs: sin((i + 1)·θ), cos((i + 1)·θ), i < sin_out.shape[2], by
    rotation, the direct evaluation at every MODE_BLOCK-th multiple."""
    c1 = math.cos(th)
    s1 = math.sin(th)
    c = 1.0
    s = 0.0
    for i in range(sin_out.shape[2]):
        if i % MODE_BLOCK == MODE_BLOCK - 1:
            c = math.cos((i + 1) * th)
            s = math.sin((i + 1) * th)
        else:
            c, s = c * c1 - s * s1, s * c1 + c * s1
        sin_out[k, j, i] = s
        cos_out[k, j, i] = c


@_inline
def _sine_row(x, length, k, j, dofs, shape, slope, curvature):
    """Row [k, j] of 3-D outputs of :func:`sine_contact_shapes`, at position x (m)."""
    count = shape.shape[2]
    if x < 0.0 or x > length:
        for i in range(count):
            dofs[k, j, i] = count
            shape[k, j, i] = 0.0
            slope[k, j, i] = 0.0
            curvature[k, j, i] = 0.0
        return
    step = math.pi / length
    _multiples_row(x * step, k, j, shape, slope)          # sin, cos of k_i x
    for i in range(count):
        ki = (i + 1) * step
        dofs[k, j, i] = i
        curvature[k, j, i] = -(ki * ki) * shape[k, j, i]
        slope[k, j, i] = ki * slope[k, j, i]


@_njit
def sine_multiples(theta, sin_out, cos_out):
    """sin_out[j, i] = sin((i + 1)·theta[j]), cos_out[j, i] = cos((i + 1)·theta[j]) for
    i < sin_out.shape[1] (by rotation: the comment above)."""
    s3 = sin_out.reshape(1, sin_out.shape[0], sin_out.shape[1])
    c3 = cos_out.reshape(1, cos_out.shape[0], cos_out.shape[1])
    for j in range(theta.shape[0]):
        _multiples_row(theta[j], 0, j, s3, c3)


@_njit
def sine_contact_shapes(x, length, dofs, shape, slope, curvature):
    """The contact tables of the sine modes φ_i = sin(k_i x), k_i = iπ/L, at positions x (m):
    ``shape`` φ_i, ``slope`` k_i cos(k_i x), ``curvature`` −k_i² sin(k_i x) and ``dofs`` i − 1,
    each (len(x), modes); a position off the deck (x < 0 or x > ``length``) gets the ground
    index ``modes`` and zero weight (:class:`~vbi_ros.physics.bridge.BridgeModel`).  The
    sines and cosines as :func:`sine_multiples`."""
    n, m = shape.shape[0], shape.shape[1]
    d3, s3 = dofs.reshape(1, n, m), shape.reshape(1, n, m)
    sl3, c3 = slope.reshape(1, n, m), curvature.reshape(1, n, m)
    for j in range(x.shape[0]):
        _sine_row(x[j], length, 0, j, d3, s3, sl3, c3)


@_inline
def _sine_step(k, row, contact_x, length, dofs, N, N1, N2):
    """The sine modes' DOFs and {N}, {N'}, {N''} of every contact at internal step k
    (positions ``contact_x[k]``, span ``length``) into row ``row`` of the (·, r, modes)
    arrays ``dofs``, ``N``, ``N1``, ``N2``: what the tables' row k would hold."""
    for j in range(dofs.shape[1]):
        _sine_row(contact_x[k, j], length, row, j, dofs, N, N1, N2)


# ------------------------------------------------------------------ the Hermitian elements
# The finite element bridge's {N}, {N'}, {N''} at a deck position: the position located in
# its element as ``Bridge._locate`` does, then the cubic Hermitian functions of
# :func:`vbi_ros.physics.beam.hermite_shape_functions`.  The step evaluates them at its
# contact points (``StepperTables.hermite_shapes``) instead of reading tables of a whole
# crossing (128 bytes per step and contact); the tables, where the numpy paths need them,
# come from the same functions.  The arithmetic that contraction could change (ξ's
# product and sum, the cubics) is in two functions of scalars compiled on their own, not
# inlined: the step allows contraction and the tables do not, and a value must be the
# same bits in both.  The step's loop writes the rest of :func:`_hermite_step` out (an
# inlined helper that takes arrays costs atomic reference counts per call there).


@_njit
def _uniform_coordinate(x, e, l):
    """ξ = (x − e·l)/l of position x (m) in element e of a uniform mesh of elements l (m)."""
    return (x - e * l) / l


@_njit
def hermite_values(x, l):
    """((N_i, N_i', N_i'') for i = 0 … 3) at local coordinate x = ξ of an element of length
    l (m), DOFs [w_1, θ_1, w_2, θ_2]: the expressions of ``hermite_shape_functions``."""
    x2 = x * x
    x3 = x2 * x
    n0 = 1 - 3 * x2 + 2 * x3
    n1 = l * (x - 2 * x2 + x3)
    n2 = 3 * x2 - 2 * x3
    n3 = l * (x3 - x2)
    s0 = (6 * x2 - 6 * x) / l
    s1 = 1 - 4 * x + 3 * x2
    s2 = (6 * x - 6 * x2) / l
    s3 = 3 * x2 - 2 * x
    ll = l * l
    c0 = (12 * x - 6) / ll
    c1 = (6 * x - 4) / l
    c2 = (6 - 12 * x) / ll
    c3 = (6 * x - 2) / l
    return (n0, s0, c0), (n1, s1, c1), (n2, s2, c2), (n3, s3, c3)


@_inline
def _hermite_element(x, element_length, nodes):
    """(element e, its length l, local coordinate ξ in [0, 1]) of deck position x (m), as
    ``Bridge._locate`` finds them (a node belongs to the element on its right, the last
    node to the last element): ``element_length`` l > 0, the uniform mesh, e = ⌊x/l⌋
    clipped and ξ = (x − e·l)/l; 0, the mesh of ``nodes``, e the last node ≤ x (clipped)
    and ξ = (x − x_e)/(x_{e+1} − x_e); ξ clipped to [0, 1]."""
    last = nodes.shape[0] - 2
    if element_length > 0.0:
        e = min(max(int(x / element_length), 0), last)
        l = element_length
        xi = _uniform_coordinate(x, e, l)
    else:
        lo = 0
        hi = nodes.shape[0]
        while lo < hi:            # searchsorted(nodes, x, side="right")
            mid = (lo + hi) // 2
            if nodes[mid] <= x:
                lo = mid + 1
            else:
                hi = mid
        e = min(max(lo - 1, 0), last)
        l = nodes[e + 1] - nodes[e]
        xi = (x - nodes[e]) / l
    return e, l, min(max(xi, 0.0), 1.0)


@_inline
def _hermite_step(k, row, contact_x, length, element_length, nodes, free_index, ground, dofs, N, N1, N2):
    """The finite element bridge's contact DOFs and {N}, {N'}, {N''} of every contact at
    internal step k (positions x = ``contact_x[k]``) into row ``row`` of the (·, r, 4)
    arrays ``dofs``, ``N``, ``N1``, ``N2``: what the tables' row k would hold.

    Each position is located in its element (:func:`_hermite_element`), then
    :func:`hermite_values` on the element's DOFs ``free_index[2e … 2e+3]``; a constrained
    DOF (< 0) or a position off the deck of span ``length`` gets index ``ground`` and zero
    weight."""
    for j in range(dofs.shape[1]):
        x = contact_x[k, j]
        on = x >= 0.0 and x <= length
        e, l, xi = _hermite_element(x, element_length, nodes)
        values = hermite_values(xi, l)
        for i in range(4):
            d = free_index[2 * e + i]
            if d < 0 or not on:
                dofs[row, j, i] = ground
                N[row, j, i] = 0.0
                N1[row, j, i] = 0.0
                N2[row, j, i] = 0.0
            else:
                dofs[row, j, i] = d
                N[row, j, i] = values[i][0]
                N1[row, j, i] = values[i][1]
                N2[row, j, i] = values[i][2]


@_njit
def hermite_contact_shapes(x, length, element_length, nodes, free_index, ground, dofs, shape, slope, curvature):
    """The finite element bridge's contact tables at deck positions x (m), each (len(x), 4):
    ``dofs`` the free index of the 4 DOFs [w_1, θ_1, w_2, θ_2] of each position's element,
    ``shape``, ``slope``, ``curvature`` {N}, {N'}, {N''} there (:func:`_hermite_step`, the
    same functions the step evaluates)."""
    n = x.shape[0]
    x2 = x.reshape(n, 1)
    d3, s3 = dofs.reshape(n, 1, 4), shape.reshape(n, 1, 4)
    sl3, c3 = slope.reshape(n, 1, 4), curvature.reshape(n, 1, 4)
    for k in range(n):
        _hermite_step(k, k, x2, length, element_length, nodes, free_index, ground, d3, s3, sl3, c3)


# ------------------------------------------------------------------ banded BLAS/LAPACK
# The loops below are the reference BLAS/LAPACK algorithms rewritten row by row: every
# entry of the result gets the same floating-point operations in the same order as in
# the reference (column-oriented) loops, so results are bit-identical to reference BLAS
# (checked in test/test_fast_kernel.py); only the memory traffic differs (each entry is
# finished in a register, which lets the CPU pipeline independent rows/columns).  The
# half-bandwidth ku = ab.shape[0] - 1; in-band tests (``if i >= 0`` …) handle the first
# and last ku rows.


@_inline
def _sbmv_row(alpha, ab, x, yj, j, ku):
    """Entry j of y + α A x, A symmetric banded in upper storage (reference ``dsbmv``).

    Reference order for row j: ``temp2 = Σ_{i<j} A[i,j] x[i]`` (i ascending),
    ``y_j += α x_j A[j,j] + α temp2`` (column j), then ``y_j += (α x_m) A[j,m]`` for the
    columns m = j+1 … j+ku that follow.  ``ku`` = ab.shape[0] - 1 (a literal where
    possible, see :func:`_inline`).
    """
    n = ab.shape[1]
    temp2 = 0.0
    for m in range(ku, 0, -1):
        i = j - m
        if i >= 0:
            temp2 += ab[ku - m, j] * x[i]
    yj = yj + (alpha * x[j]) * ab[ku, j] + alpha * temp2
    for m in range(1, ku + 1):
        jm = j + m
        if jm < n:
            yj += (alpha * x[jm]) * ab[ku - m, jm]
    return yj


@_njit
def sbmv_upper(alpha, ab, x, y):
    """y ← α A x + y for symmetric banded A in upper storage (in place on ``y``).

    Reference BLAS ``dsbmv`` with UPLO='U', BETA=1 (zero ``y`` first for BETA=0): the
    ``blas.dsbmv(u, 1.0, mass_banded, …)`` calls of ``VbiStepper._step``.  Only the
    first ``n = ab.shape[1]`` entries of ``x`` and ``y`` are used.
    """
    ku = ab.shape[0] - 1
    for j in range(ab.shape[1]):
        y[j] = _sbmv_row(alpha, ab, x, y[j], j, ku)


# ------------------------------------------------------------------ the step's solves
# K̂_b = UᵀU (LAPACK's factor) = Vᵀ D² V with V = D⁻¹U unit upper triangular, D = diag U:
# V's off-diagonal entries in ``unit_factor`` (same banded layout as U, ones on the
# diagonal row) and 1/D² in ``pivot_inverse`` (:func:`unit_factor`).  A solve is then
# t = V⁻ᵀb (forward, no division), x = V⁻¹(t/D²) (backward): each row waits only for one
# multiply-subtract on the row before it, instead of a multiply-subtract and a division
# (a triangular solve is a chain of n dependent rows: its latency is the step's floor).
# For half-bandwidth 3 the three previous results ride in registers (a store and reload
# per row would lengthen the chain again).  Rounding differs from ``dpbtrs`` by the
# reciprocal (≤ 1 ulp per row): equal to round-off (test/test_fast_kernel.py).


def unit_factor(chol: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(V, 1/D²) of an upper banded Cholesky factor U = ``chol`` (from ``lapack.dpbtrf``):
    V = D⁻¹U in the same upper banded storage, D = diag U (see the comment above)."""
    ku = chol.shape[0] - 1
    d = chol[ku]
    vf = np.array(chol, dtype=np.float64, order="C")
    for m in range(1, ku + 1):            # vf[ku - m, j] = U[j - m, j] / U[j - m, j - m]
        vf[ku - m, m:] = chol[ku - m, m:] / d[:-m]
    vf[ku] = 1.0
    return vf, np.ascontiguousarray(1.0 / (d * d))


@_inline
def _unit_solve(vf, pinv, x, ku):
    """x ← K̂⁻¹x (first n entries) from V and 1/D² (:func:`unit_factor`), any ``ku``."""
    n = vf.shape[1]
    if ku == 0:     # diagonal: the same products, in a loop that vectorises (a backward one does not)
        for i in range(n):
            x[i] = x[i] * pinv[i]
        return
    for j in range(n):
        tx = x[j]
        for m in range(ku, 0, -1):
            i = j - m
            if i >= 0:
                tx -= vf[ku - m, j] * x[i]
        x[j] = tx
    for i in range(n - 1, -1, -1):
        tx = x[i] * pinv[i]
        for mm in range(ku, 0, -1):
            m = i + mm
            if m < n:
                tx -= x[m] * vf[ku - mm, m]
        x[i] = tx


@_inline
def _unit_solve2(vf, pinv, x, z, ku):
    """x, z ← K̂⁻¹x, K̂⁻¹z: :func:`_unit_solve` on two columns, their chains interleaved
    (for ``ku`` = 3 with the previous rows in registers)."""
    n = vf.shape[1]
    if ku == 0:     # as in _unit_solve
        for i in range(n):
            x[i] = x[i] * pinv[i]
            z[i] = z[i] * pinv[i]
        return
    if ku != 3 or n < 4:
        for j in range(n):
            tx = x[j]
            tz = z[j]
            for m in range(ku, 0, -1):
                i = j - m
                if i >= 0:
                    a = vf[ku - m, j]
                    tx -= a * x[i]
                    tz -= a * z[i]
            x[j] = tx
            z[j] = tz
        for i in range(n - 1, -1, -1):
            tx = x[i] * pinv[i]
            tz = z[i] * pinv[i]
            for mm in range(ku, 0, -1):
                m = i + mm
                if m < n:
                    a = vf[ku - mm, m]
                    tx -= x[m] * a
                    tz -= z[m] * a
            x[i] = tx
            z[i] = tz
        return
    # forward: rows 0-2, then x_j = ((b_j − V[j-3,j] x_{j-3}) − V[j-2,j] x_{j-2}) − V[j-1,j] x_{j-1}
    x1 = x[0]
    z1 = z[0]
    x2 = x[1] - vf[2, 1] * x1
    z2 = z[1] - vf[2, 1] * z1
    x[1] = x2
    z[1] = z2
    x3 = (x[2] - vf[1, 2] * x1) - vf[2, 2] * x2
    z3 = (z[2] - vf[1, 2] * z1) - vf[2, 2] * z2
    x[2] = x3
    z[2] = z3
    # (x1, x2, x3) = rows j-3, j-2, j-1
    for j in range(3, n):
        tx = ((x[j] - vf[0, j] * x1) - vf[1, j] * x2) - vf[2, j] * x3
        tz = ((z[j] - vf[0, j] * z1) - vf[1, j] * z2) - vf[2, j] * z3
        x[j] = tx
        z[j] = tz
        x1, x2, x3 = x2, x3, tx
        z1, z2, z3 = z2, z3, tz
    # backward: rows n-1 … n-3, then x_i = ((s_i − V[i,i+3] x_{i+3}) − V[i,i+2] x_{i+2}) − V[i,i+1] x_{i+1}
    x1 = x[n - 1] * pinv[n - 1]
    z1 = z[n - 1] * pinv[n - 1]
    x[n - 1] = x1
    z[n - 1] = z1
    x2 = x[n - 2] * pinv[n - 2] - x1 * vf[2, n - 1]
    z2 = z[n - 2] * pinv[n - 2] - z1 * vf[2, n - 1]
    x[n - 2] = x2
    z[n - 2] = z2
    x3 = (x[n - 3] * pinv[n - 3] - x1 * vf[1, n - 1]) - x2 * vf[2, n - 2]
    z3 = (z[n - 3] * pinv[n - 3] - z1 * vf[1, n - 1]) - z2 * vf[2, n - 2]
    x[n - 3] = x3
    z[n - 3] = z3
    # (x1, x2, x3) = rows i+3, i+2, i+1
    for i in range(n - 4, -1, -1):
        tx = ((x[i] * pinv[i] - x1 * vf[0, i + 3]) - x2 * vf[1, i + 2]) - x3 * vf[2, i + 1]
        tz = ((z[i] * pinv[i] - z1 * vf[0, i + 3]) - z2 * vf[1, i + 2]) - z3 * vf[2, i + 1]
        x[i] = tx
        z[i] = tz
        x1, x2, x3 = x2, x3, tx
        z1, z2, z3 = z2, z3, tz


@_njit
def unit_solve(vf, pinv, x):
    """x ← K̂⁻¹x in place (first n entries) from :func:`unit_factor`'s (V, 1/D²)."""
    _unit_solve(vf, pinv, x, vf.shape[0] - 1)


@_njit
def unit_solve2(vf, pinv, x, z):
    """:func:`unit_solve` on two columns (the step's right-hand side and {p})."""
    ku = vf.shape[0] - 1
    if ku == 3:
        _unit_solve2(vf, pinv, x, z, 3)
    else:
        _unit_solve2(vf, pinv, x, z, ku)


# ------------------------------------------------------------------ the step
def _check(count, k_start, state, u, vel, acc, t):
    """Raise unless the tables, state vectors and step range fit together (plain Python:
    a few µs per call, and one cached kernel less for a fresh process to load)."""
    n = t.mass.shape[1]
    r = t.dofs.shape[1]
    m = t.mass_response.shape[0]
    in_step = t.sine_shapes or t.hermite_shapes
    if t.contact_x.shape != t.lift.shape or (not in_step and t.dofs.shape[0] != t.lift.shape[0]):
        raise ValueError("advance_steps: contact tables of different lengths")
    if t.damping.shape != t.mass.shape or t.keff_chol.shape != t.mass.shape or t.unit_factor.shape != t.mass.shape \
            or t.pivot_inverse.shape[0] != n:
        raise ValueError("advance_steps: banded matrices of different shapes")
    if k_start < 0 or count < 0 or k_start + count >= t.lift.shape[0]:
        raise ValueError("advance_steps: step range outside the tables")
    if u.shape[0] != n + 1 or vel.shape[0] != n + 1 or acc.shape[0] != n + 1:
        raise ValueError("advance_steps: state vectors must have n_dof + 1 entries")
    if state.shape[0] != 3 or state.shape[1] != m:
        raise ValueError("advance_steps: the vehicle state must be (3, vehicle DOFs)")
    if t.N.shape != t.dofs.shape or t.N1.shape != t.dofs.shape or t.N2.shape != t.dofs.shape \
            or t.moment_offset.shape != t.lift.shape or t.lift.shape[1] != r or t.on_bridge.shape[1] != r:
        raise ValueError("advance_steps: contact tables of different shapes")
    if t.speed.shape[0] != r or t.coupling.shape[0] != r or t.coupling.shape[1] != r \
            or t.response.shape[0] != m or t.response.shape[1] != r or t.phi.shape[0] != r \
            or t.phi.shape[1] != m or t.damping_response.shape[0] != m:
        raise ValueError("advance_steps: vehicle tables of different sizes")


def advance_steps(k_start, count, state, u, vel, acc, t):
    """Run ``count`` internal Newmark steps k → k+1 for k = k_start … k_start+count-1.

    Exactly ``VbiStepper._step`` repeated ``count`` times (so ``stepper.k`` becomes
    ``k_start + count``).  Updated in place:

    * ``state`` float64 (3, m) = (z, ż, z̈) of every vehicle DOF  ↔  ``self.z, self.zd, self.zdd``;
    * ``u, vel, acc`` float64[n+1]  ↔  ``self.u, self.vel, self.acc`` (entry n is the
      always-zero "ground" DOF of ``_contact_tables``).

    ``t`` is the stepper's :class:`StepperTables` (:func:`stepper_tables`; C-contiguous
    arrays, so that no call recompiles).

    Per step, as in ``_step`` (docs/physics.md §4 for the equations): Newmark predictors
    of bridge and vehicles; rhs = [m_b](ā − mass_shift v̄) + damping_scale D v̄; per
    contact the parts of (u, u̇, ü) that do not depend on the new bridge state; the
    vehicles condensed (z = zh + response·(new parts)), so every contact force is
    f_j = c_j + Σ_l T[j, l]·(new parts of contact l); on the bridge the r_a contacts there
    make a rank-r_a update P Gᵀ of K̂_b, solved by the Woodbury formula from r_a + 1 banded
    solves (the right-hand side and each {p_j}) and an r_a × r_a capacitance matrix
    I + Gᵀ K̂_b⁻¹ P; then z, and the Newmark updates of bridge and vehicles.

    The steps run in one compiled call (:func:`_run`: one compiled function per
    bandwidth class, 3 for finite elements and 0 for the modal bridge with the bandwidth
    as a constant, any other as a run-time value).
    """
    _check(count, k_start, state, u, vel, acc, t)
    if t.modal_fe:
        q = to_modal(t, u, vel, acc)
        _run(k_start, 1, count, state, *q, np.empty(0, np.int64), np.empty(0), np.empty((1, 0)), False, t,
             _NO_FILTER)
        for qi, a in zip(q, (u, vel, acc)):
            from_modal(t, qi, a)
        return
    _run(k_start, 1, count, state, u, vel, acc, np.empty(0, np.int64), np.empty(0), np.empty((1, 0)), False, t,
         _NO_FILTER)


#: where :func:`_advance` takes each step's contact shapes from (a compile-time constant):
#: the tables, the sine modes evaluated in the step, the Hermitian elements evaluated in it
TABLE_SHAPES, SINE_SHAPES, HERMITE_SHAPES, MODAL_FE_SHAPES = 0, 1, 2, 3


def _run(k_start, n_samples, substeps, state, u, vel, acc, mid_dofs, mid_n, out, record, t, filt):
    """``n_samples`` × ``substeps`` steps from ``k_start`` in one compiled call (the work
    arrays made once), a :func:`sample_row` into ``out[i]`` after sample i if ``record``.

    One compiled function per bandwidth class: 3 (finite elements, the Hermitian shapes
    evaluated in the step, ``t.hermite_shapes``) and 0 (modal, with its contact shapes
    from tables or, ``t.sine_shapes``, evaluated in the step) with the bandwidth and the
    shapes' source as constants (the band loops unroll, the other sources' code is not
    compiled in), any other bandwidth, or tables, as a run-time value; chosen here, in
    Python, so that a run compiles only the class it uses."""
    ku = t.mass.shape[0] - 1
    if t.modal_fe:
        run = _run_modal_fe
    elif ku == 0:
        run = _run_sine if t.sine_shapes else _run_diagonal
    else:
        run = _run_band3 if ku == 3 and t.hermite_shapes else _run_band
    run(k_start, n_samples, substeps, state, u, vel, acc, mid_dofs, mid_n, out, record, t, filt)


@_njit_contract
def _run_band3(k_start, n_samples, substeps, state, u, vel, acc, mid_dofs, mid_n, out, record, t, filt):
    """:func:`_run` for the finite element bridge: half-bandwidth 3, its Hermitian shapes
    evaluated in the step."""
    _advance(k_start, n_samples, substeps, state, u, vel, acc, mid_dofs, mid_n, out, record, t, filt, 3,
             HERMITE_SHAPES)


@_njit_vector
def _run_modal_fe(k_start, n_samples, substeps, state, u, vel, acc, mid_dofs, mid_n, out, record, t, filt):
    """:func:`_run` for the finite element bridge in its own modal basis: diagonal, dense
    contact vectors from the Hermitian shapes and the modes, sums reassociated."""
    _advance(k_start, n_samples, substeps, state, u, vel, acc, mid_dofs, mid_n, out, record, t, filt, 0,
             MODAL_FE_SHAPES)


@_njit_contract
def _run_diagonal(k_start, n_samples, substeps, state, u, vel, acc, mid_dofs, mid_n, out, record, t, filt):
    """:func:`_run` for a diagonal bridge with contact tables (the damaged modal one)."""
    _advance(k_start, n_samples, substeps, state, u, vel, acc, mid_dofs, mid_n, out, record, t, filt, 0,
             TABLE_SHAPES)


@_njit_contract
def _run_sine(k_start, n_samples, substeps, state, u, vel, acc, mid_dofs, mid_n, out, record, t, filt):
    """:func:`_run` for the bridge of sine modes (the undamaged modal one): diagonal, its
    shapes evaluated in the step."""
    _advance(k_start, n_samples, substeps, state, u, vel, acc, mid_dofs, mid_n, out, record, t, filt, 0,
             SINE_SHAPES)


@_njit_contract
def _run_band(k_start, n_samples, substeps, state, u, vel, acc, mid_dofs, mid_n, out, record, t, filt):
    """:func:`_run` for any other half-bandwidth (a run-time value) or contact tables."""
    _advance(k_start, n_samples, substeps, state, u, vel, acc, mid_dofs, mid_n, out, record, t, filt,
             t.mass.shape[0] - 1, TABLE_SHAPES)


@_inline
def _workspace(n, r, m):
    """The work arrays of :func:`_advance` for n bridge DOFs, r contacts, m vehicle DOFs."""
    return (np.empty(n + 1), np.empty(n + 1), np.empty(n + 1), np.zeros((r + 1, n + 1)), np.empty(m), np.empty(m),
            np.empty(m), np.empty((r, 3)), np.zeros((r, 3)), np.empty(r), np.empty(r), np.empty(r, np.int64),
            np.empty((r, 3)), np.empty((r, r, 3)), np.empty((r, r)), np.empty(r), np.empty(r))


@_inline
def _solve_small(a, b, x, size):
    """x[:size] = a[:size, :size]⁻¹ b[:size] by Gaussian elimination with partial pivoting
    (``a`` and ``b`` are overwritten): the Woodbury capacitance system."""
    if size == 1:
        x[0] = b[0] / a[0, 0]
        return
    for col in range(size):
        piv = col
        best = abs(a[col, col])
        for i in range(col + 1, size):
            if abs(a[i, col]) > best:
                best = abs(a[i, col])
                piv = i
        if piv != col:
            for jj in range(size):
                tmp = a[col, jj]
                a[col, jj] = a[piv, jj]
                a[piv, jj] = tmp
            tmp = b[col]
            b[col] = b[piv]
            b[piv] = tmp
        for i in range(col + 1, size):
            f = a[i, col] / a[col, col]
            for jj in range(col, size):
                a[i, jj] -= f * a[col, jj]
            b[i] -= f * b[col]
    for i in range(size - 1, -1, -1):
        s = b[i]
        for jj in range(i + 1, size):
            s -= a[i, jj] * x[jj]
        x[i] = s / a[i, i]


@_inline
def _woodbury1(l, k1, y, w, vbar, velocity_shift, c, cw, nq, dofs, N, N1, N2, speed, coupling, a0, a1, width, dense):
    """:func:`_woodbury` for one active contact ``l`` (Sherman-Morrison; scalars only);
    ``k1``: the row of ``dofs``, ``N``, ``N1``, ``N2`` that holds this step's shapes."""
    vl = speed[l]
    c0 = c[l]
    two_a1_v = 2.0 * a1 * vl
    y0 = 0.0
    y1 = 0.0
    y2 = 0.0
    w0 = 0.0
    w1 = 0.0
    w2 = 0.0
    for i in range(width):
        d = i if dense else dofs[k1, l, i]
        r0 = N[k1, l, i]
        r1 = a1 * r0 + vl * N1[k1, l, i]
        r2 = a0 * r0 + two_a1_v * N1[k1, l, i] + vl * vl * N2[k1, l, i]
        wd = w[d]
        yd = (y[d] + velocity_shift * vbar[d]) - c0 * wd
        y0 += r0 * yd
        y1 += r1 * yd
        y2 += r2 * yd
        w0 += r0 * wd
        w1 += r1 * wd
        w2 += r2 * wd
    t0 = coupling[l, l, 0]
    t1 = coupling[l, l, 1]
    t2 = coupling[l, l, 2]
    lam = (t0 * y0 + t1 * y1 + t2 * y2) / (1.0 + t0 * w0 + t1 * w1 + t2 * w2)
    cw[0] = c0 + lam
    nq[l, 0] = y0 - lam * w0
    nq[l, 1] = y1 - lam * w1
    nq[l, 2] = y2 - lam * w2


@_inline
def _woodbury(na, active, k1, y, sol, vbar, velocity_shift, c, cw, nq, ky, kw, cap, rhs_cap, lam,
              dofs, N, N1, N2, speed, coupling, a0, a1, width):
    """The Woodbury solve of the step on ``na`` active contacts (``active[:na]``).

    ``sol[0]`` = y = K̂_b⁻¹ rhs, ``sol[1 + b]`` = w_b = K̂_b⁻¹{p_b}.  With
    ŷ = y + velocity_shift v̄ − Σ_b c_b w_b and, per active contact l, its rows
    n0 = N, n1 = a1 N + v N', n2 = a0 N + 2 a1 v N' + v² N'' (u, u̇, ü per unit of the new
    bridge state), G's row j = Σ_l T[j, l]·(n0, n1, n2)_l; the capacitance system
    (I + Gᵀ W) λ = Gᵀ ŷ gives the new state q = ŷ − Σ_b λ_b w_b, the contact forces
    ``cw`` = c + λ and ``nq[l]`` = (n0, n1, n2)_l·q.
    """
    for al in range(na):
        l = active[al]
        vl = speed[l]
        ky[al, 0] = 0.0
        ky[al, 1] = 0.0
        ky[al, 2] = 0.0
        for b in range(na):
            kw[b, al, 0] = 0.0
            kw[b, al, 1] = 0.0
            kw[b, al, 2] = 0.0
        for i in range(width):
            d = dofs[k1, l, i]
            r0 = N[k1, l, i]
            r1 = a1 * r0 + vl * N1[k1, l, i]
            r2 = a0 * r0 + 2.0 * a1 * vl * N1[k1, l, i] + vl * vl * N2[k1, l, i]
            yd = y[d] + velocity_shift * vbar[d]
            for b in range(na):
                wd = sol[b + 1, d]
                yd -= c[active[b]] * wd
                kw[b, al, 0] += r0 * wd
                kw[b, al, 1] += r1 * wd
                kw[b, al, 2] += r2 * wd
            ky[al, 0] += r0 * yd
            ky[al, 1] += r1 * yd
            ky[al, 2] += r2 * yd
    for aj in range(na):
        j = active[aj]
        s = 0.0
        for al in range(na):
            l = active[al]
            s += coupling[j, l, 0] * ky[al, 0] + coupling[j, l, 1] * ky[al, 1] + coupling[j, l, 2] * ky[al, 2]
        rhs_cap[aj] = s
        for b in range(na):
            s = 1.0 if b == aj else 0.0
            for al in range(na):
                l = active[al]
                s += coupling[j, l, 0] * kw[b, al, 0] + coupling[j, l, 1] * kw[b, al, 1] \
                    + coupling[j, l, 2] * kw[b, al, 2]
            cap[aj, b] = s
    _solve_small(cap, rhs_cap, lam, na)
    for al in range(na):
        l = active[al]
        cw[al] = c[l] + lam[al]
        for t3 in range(3):
            s = ky[al, t3]
            for b in range(na):
                s -= lam[b] * kw[b, al, t3]
            nq[l, t3] = s


@_inline
def _advance(k_start, n_samples, substeps, state, u, vel, acc, mid_dofs, mid_n, out, record, t, filt, ku, shapes):
    """The body of :func:`_run` for half-bandwidth ``ku``: the steps of
    :func:`advance_steps` (no array is made or sliced per step: in compiled code each
    new array view costs atomic reference counts, and a call that passes ``t`` one per
    array in it).  The contact shapes of step k1 are row ``ks`` of ``dofs``, ``N``,
    ``N1``, ``N2``: row k1 of the tables (``shapes`` = TABLE_SHAPES, a constant), or row 0
    or 1 of two-row arrays that :func:`_sine_step` (SINE_SHAPES) or :func:`_hermite_step`
    (HERMITE_SHAPES) fills, the next step's before this step's solve."""
    mass, damping, vf, pinv = t.mass, t.damping, t.unit_factor, t.pivot_inverse
    moment_offset, contact_x, length = t.moment_offset, t.contact_x, t.bridge_length
    r = t.dofs.shape[1]
    width = t.dofs.shape[2]
    if shapes != TABLE_SHAPES:      # two rows: this step's shapes, and the next step's
        dofs, N, N1, N2 = (np.empty((2, r, width), np.int64), np.empty((2, r, width)), np.empty((2, r, width)),
                           np.empty((2, r, width)))
    else:
        dofs, N, N1, N2 = t.dofs, t.N, t.N1, t.N2
    element_length, nodes, free_index = t.element_length, t.nodes, t.free_index
    dense = shapes == MODAL_FE_SHAPES
    modes = t.modes
    ground = modes.shape[0] - 1 if dense else mass.shape[1]     # the modes' zero row, or the ground DOF
    if dense:       # the element's 4 Hermitian values, combined with the modes into dense rows
        fd, fN, fN1, fN2 = np.empty((2, r, 4), np.int64), np.empty((2, r, 4)), np.empty((2, r, 4)), np.empty((2, r, 4))
        for row2 in range(2):
            for j in range(r):
                for i in range(width):
                    dofs[row2, j, i] = i
    else:
        fd, fN, fN1, fN2 = dofs, N, N1, N2
    on_bridge, lift, lift_slope, lift_curvature = t.on_bridge, t.lift, t.lift_slope, t.lift_curvature
    a0, a1, a2, a3, a4, a5 = t.a0, t.a1, t.a2, t.a3, t.a4, t.a5
    speed, weight, direct, coupling, response = t.speed, t.static_load, t.direct, t.coupling, t.response
    mass_response, damping_response = t.mass_response, t.damping_response
    phi, force_damping = t.phi, t.force_damping
    has_damping, damping_scale = t.has_damping, t.damping_scale
    mass_shift, velocity_shift = t.mass_shift, t.velocity_shift
    n = mass.shape[1]
    m = mass_response.shape[0]
    # abar, vbar: bridge predictors (n + 1); xm = abar − mass_shift vbar; sol: row 0 the
    # right-hand side, then K̂_b⁻¹ of it, row 1 + a K̂_b⁻¹{p} of active contact a; az, vz,
    # zh: vehicle predictors and condensed state; uh: parts of (u, u̇, ü) from the old state
    # and the road; nq: parts from the new bridge state, (n0, n1, n2)·q (kept zero between
    # steps); c: contact forces for nq = 0; cw: c + λ of the active contacts (their
    # contact force); ky[l] = (n0, n1, n2)·ŷ and kw[b, l] = (n0, n1, n2)·w_b on active
    # contact l; cap, rhs_cap, lam: the capacitance system
    abar, vbar, xm, sol, az, vz, zh, uh, nq, c, cw, active, ky, kw, cap, rhs_cap, lam = _workspace(n, r, m)
    y = sol[0]
    w1 = sol[1]                      # K̂_b⁻¹{p} when one contact is on the deck
    z = state[0]
    zd = state[1]
    zdd = state[2]

    # abar = a0 u + a2 vel + a3 acc, vbar = a1 u + a4 vel + a5 acc, xm = abar − mass_shift vbar
    # of the first step; each step's Newmark update then makes those of the next
    for i in range(n + 1):
        _predict(u, vel, acc, abar, vbar, xm, i, a0, a1, a2, a3, a4, a5, mass_shift)
    filtering = filt.columns.shape[0] > 0
    fsos, fstate, fcolumns = filt.sos, filt.state, filt.columns
    scan_dofs, scan_contacts = t.scan_dofs, t.scan_contacts
    k1 = k_start
    ks = 1                           # the in-step shapes' row of step k1 (0 and 1 alternate)
    if n_samples * substeps > 0:     # the first step's shapes (each later step's come ahead)
        if shapes == SINE_SHAPES:
            _sine_step(k_start + 1, 0, contact_x, length, dofs, N, N1, N2)
        elif shapes == HERMITE_SHAPES or dense:
            _hermite_step(k_start + 1, 0, contact_x, length, element_length, nodes, free_index, ground,
                          fd, fN, fN1, fN2)
        if dense:
            for j in range(r):
                for i in range(width):
                    N[0, j, i] = ((fN[0, j, 0] * modes[fd[0, j, 0], i] + fN[0, j, 1] * modes[fd[0, j, 1], i])
                                  + fN[0, j, 2] * modes[fd[0, j, 2], i]) + fN[0, j, 3] * modes[fd[0, j, 3], i]
                    N1[0, j, i] = ((fN1[0, j, 0] * modes[fd[0, j, 0], i] + fN1[0, j, 1] * modes[fd[0, j, 1], i])
                                   + fN1[0, j, 2] * modes[fd[0, j, 2], i]) + fN1[0, j, 3] * modes[fd[0, j, 3], i]
                    N2[0, j, i] = ((fN2[0, j, 0] * modes[fd[0, j, 0], i] + fN2[0, j, 1] * modes[fd[0, j, 1], i])
                                   + fN2[0, j, 2] * modes[fd[0, j, 2], i]) + fN2[0, j, 3] * modes[fd[0, j, 3], i]
    for sample in range(n_samples):
        row = out[sample] if record else out[0]
        for sub in range(substeps):
            k1 += 1
            if shapes == TABLE_SHAPES:
                ks = k1
            else:
                ks = 1 - ks
            # rhs = [m_b](abar - mass_shift vbar) (+ damping_scale D vbar): the two dsbmv calls,
            # fused row by row (row j of the second only adds to row j of the first)
            if has_damping:
                for j in range(n):
                    y[j] = _sbmv_row(damping_scale, damping, vbar, _sbmv_row(1.0, mass, xm, 0.0, j, ku), j, ku)
            else:
                for j in range(n):
                    y[j] = _sbmv_row(1.0, mass, xm, 0.0, j, ku)
            y[n] = 0.0
            # contacts: u = n0·q + r̄, u̇ = n1·q − N·v̄ + v r̄', ü = n2·q − N·ā − 2v N'·v̄ + v² r̄''
            na = 0
            for j in range(r):
                vj = speed[j]
                n_vb = 0.0
                n_ab = 0.0
                n1_vb = 0.0
                if on_bridge[k1, j]:
                    for i in range(width):
                        d = i if dense else dofs[ks, j, i]
                        n_vb += N[ks, j, i] * vbar[d]
                        n_ab += N[ks, j, i] * abar[d]
                        n1_vb += N1[ks, j, i] * vbar[d]
                    active[na] = j
                    na += 1
                uh[j, 0] = lift[k1, j]
                uh[j, 1] = vj * lift_slope[k1, j] - n_vb
                uh[j, 2] = vj * vj * lift_curvature[k1, j] - n_ab - 2.0 * vj * n1_vb
            # vehicles: zh = A⁻¹(M_z ā_z + C_z v̄_z + E_k uh0 + E_c uh1), c = f at nq = 0
            for i in range(m):
                az[i] = a0 * z[i] + a2 * zd[i] + a3 * zdd[i]
                vz[i] = a1 * z[i] + a4 * zd[i] + a5 * zdd[i]
            for i in range(m):
                s = 0.0
                for l in range(m):
                    s += mass_response[i, l] * az[l] + damping_response[i, l] * vz[l]
                for j in range(r):
                    s += response[i, j, 0] * uh[j, 0] + response[i, j, 1] * uh[j, 1]
                zh[i] = s
            for j in range(r):
                s = weight[j] + direct[j, 0] * uh[j, 0] + direct[j, 1] * uh[j, 1] + direct[j, 2] * uh[j, 2]
                for i in range(m):
                    s += phi[j, i] * zh[i] - force_damping[j, i] * vz[i]
                c[j] = s
            # the next step's shapes, in the shadow of this step's solve (they do not
            # depend on the state).  The Hermitian ones are :func:`_hermite_step` written
            # out here: through an inlined helper that takes arrays they cost 2-6 times
            # as much (reference counts per call).  The same functions, the same bits.
            if shapes == SINE_SHAPES and k1 + 1 < contact_x.shape[0]:
                _sine_step(k1 + 1, 1 - ks, contact_x, length, dofs, N, N1, N2)
            elif (shapes == HERMITE_SHAPES or dense) and k1 + 1 < contact_x.shape[0]:
                nr = 1 - ks
                for j in range(r):
                    x = contact_x[k1 + 1, j]
                    e, le, xi = _hermite_element(x, element_length, nodes)
                    values = hermite_values(xi, le)
                    on = x >= 0.0 and x <= length
                    for i in range(4):
                        d = free_index[2 * e + i]
                        if d < 0 or not on:
                            fd[nr, j, i] = ground
                            fN[nr, j, i] = 0.0
                            fN1[nr, j, i] = 0.0
                            fN2[nr, j, i] = 0.0
                        else:
                            fd[nr, j, i] = d
                            fN[nr, j, i] = values[i][0]
                            fN1[nr, j, i] = values[i][1]
                            fN2[nr, j, i] = values[i][2]
                    if dense:
                        e0, e1, e2, e3 = fd[nr, j, 0], fd[nr, j, 1], fd[nr, j, 2], fd[nr, j, 3]
                        for i in range(width):
                            N[nr, j, i] = ((fN[nr, j, 0] * modes[e0, i] + fN[nr, j, 1] * modes[e1, i])
                                           + fN[nr, j, 2] * modes[e2, i]) + fN[nr, j, 3] * modes[e3, i]
                            N1[nr, j, i] = ((fN1[nr, j, 0] * modes[e0, i] + fN1[nr, j, 1] * modes[e1, i])
                                            + fN1[nr, j, 2] * modes[e2, i]) + fN1[nr, j, 3] * modes[e3, i]
                            N2[nr, j, i] = ((fN2[nr, j, 0] * modes[e0, i] + fN2[nr, j, 1] * modes[e1, i])
                                            + fN2[nr, j, 2] * modes[e2, i]) + fN2[nr, j, 3] * modes[e3, i]
            if na == 0:
                _unit_solve(vf, pinv, y, ku)
            elif na == 1:   # one contact on the deck (the paper's case): Sherman-Morrison
                j = active[0]
                for i in range(n + 1):
                    w1[i] = 0.0
                off = moment_offset[k1, j]
                for i in range(width):     # {p} = {N} + Δx{N'}
                    w1[i if dense else dofs[ks, j, i]] = N[ks, j, i] + off * N1[ks, j, i]
                _unit_solve2(vf, pinv, y, w1, ku)
                w1[n] = 0.0
                _woodbury1(j, ks, y, w1, vbar, velocity_shift, c, cw, nq, dofs, N, N1, N2, speed,
                           coupling, a0, a1, width, dense)
            else:
                # right-hand sides {p_j} of the active contacts, scattered onto their DOFs
                for a in range(na):
                    j = active[a]
                    w = sol[a + 1]
                    for i in range(n + 1):
                        w[i] = 0.0
                    off = moment_offset[k1, j]
                    for i in range(width):
                        w[dofs[ks, j, i]] = N[ks, j, i] + off * N1[ks, j, i]
                # na + 1 banded solves, two columns at a time
                col = 0
                while col + 1 <= na:
                    _unit_solve2(vf, pinv, sol[col], sol[col + 1], ku)
                    col += 2
                if col == na:
                    _unit_solve(vf, pinv, sol[col], ku)
                for a in range(na):
                    sol[a + 1, n] = 0.0
                _woodbury(na, active, ks, y, sol, vbar, velocity_shift, c, cw, nq, ky, kw, cap, rhs_cap, lam,
                          dofs, N, N1, N2, speed, coupling, a0, a1, width)
            # vehicles: z = zh + response·(nq0, nq1), and their Newmark update
            for i in range(m):
                zn = zh[i]
                for al in range(na):
                    l = active[al]
                    zn += response[i, l, 0] * nq[l, 0] + response[i, l, 1] * nq[l, 1]
                dq = zn - z[i]
                zdd_new = a0 * dq - a2 * zd[i] - a3 * zdd[i]
                zd[i] = a1 * dq - a4 * zd[i] - a5 * zdd[i]
                zdd[i] = zdd_new
                z[i] = zn
            for al in range(na):
                l = active[al]
                nq[l, 0] = 0.0
                nq[l, 1] = 0.0
                nq[l, 2] = 0.0
            # Newmark update of the bridge: q = y + velocity_shift v̄ − Σ_b (c_b + λ_b) w_b
            # (q[n] == 0: y[n] = w[n] = vbar[n] = 0)
            if na == 0:
                for i in range(n + 1):
                    _newmark(u, vel, acc, i, y[i] + velocity_shift * vbar[i], a0, a1, a2, a3, a4, a5)
                    _predict(u, vel, acc, abar, vbar, xm, i, a0, a1, a2, a3, a4, a5, mass_shift)
            elif na == 1:   # one contact on the deck (the paper's case): one vector, no inner loop
                f0 = cw[0]
                for i in range(n + 1):
                    _newmark(u, vel, acc, i, y[i] + velocity_shift * vbar[i] - f0 * w1[i], a0, a1, a2, a3, a4, a5)
                    _predict(u, vel, acc, abar, vbar, xm, i, a0, a1, a2, a3, a4, a5, mass_shift)
            else:
                for i in range(n + 1):
                    un = y[i] + velocity_shift * vbar[i]
                    for b in range(na):
                        un -= cw[b] * sol[b + 1, i]
                    _newmark(u, vel, acc, i, un, a0, a1, a2, a3, a4, a5)
                    _predict(u, vel, acc, abar, vbar, xm, i, a0, a1, a2, a3, a4, a5, mass_shift)
            # the sample row: after the sample's last step, or after every step when its
            # sensor columns go through the anti-alias filter at the integrator's rate
            # (the row of the last step is the one kept)
            if record and sub == substeps - 1:
                _sample_row(k1, ks, state, u, vel, acc, mid_dofs, mid_n, row, t, dofs, N, N1, N2, dense)
            elif filtering:     # between sensor instants only what the filter reads
                _sensor_inputs(k1, ks, state, u, vel, acc, row, scan_dofs, scan_contacts, dofs, N, N1, N2,
                               lift_curvature, speed, width, dense)
            if filtering:
                # :func:`sosfilt_row` written out, the same operations in the same order:
                # through an inlined helper its four arrays cost four atomic reference-
                # count increments and decrements per step, which also keep the core from
                # overlapping the filter with the next step (docs/performance.md,
                # eleventh round)
                for fc in range(fcolumns.shape[0]):
                    fx = row[fcolumns[fc]]
                    for fs in range(fsos.shape[0]):
                        fy = fsos[fs, 0] * fx + fstate[fs, 0, fc]
                        fstate[fs, 0, fc] = fsos[fs, 1] * fx - fsos[fs, 4] * fy + fstate[fs, 1, fc]
                        fstate[fs, 1, fc] = fsos[fs, 2] * fx - fsos[fs, 5] * fy
                        fx = fy
                    row[fcolumns[fc]] = fx


@_inline
def _predict(u, vel, acc, abar, vbar, xm, i, a0, a1, a2, a3, a4, a5, mass_shift):
    """The Newmark predictors ā_i, v̄_i of bridge DOF i and x_m,i = ā_i − mass_shift·v̄_i."""
    ab = a0 * u[i] + a2 * vel[i] + a3 * acc[i]
    vb = a1 * u[i] + a4 * vel[i] + a5 * acc[i]
    abar[i] = ab
    vbar[i] = vb
    xm[i] = ab - mass_shift * vb


@_inline
def _newmark(u, vel, acc, i, un, a0, a1, a2, a3, a4, a5):
    """Newmark update of bridge DOF i to the new displacement ``un``."""
    du = un - u[i]
    acc_new = a0 * du - a2 * vel[i] - a3 * acc[i]
    vel[i] = a1 * du - a4 * vel[i] - a5 * acc[i]
    acc[i] = acc_new
    u[i] = un


# ------------------------------------------------------------------ sensor filter
class SensorFilter(NamedTuple):
    """The anti-alias low-pass the kernel applies to sensor columns of the sample row after
    every internal step (``VbiStepper`` with ``sensor_sampling="filtered"``).

    ``sos`` float64 (S, 6) second-order sections (b0, b1, b2, 1, a1, a2), as
    ``scipy.signal.sosfilt`` takes them; ``state`` float64 (S, 2, C) their transposed
    direct-form II state per filtered column (updated in place: the ``zi`` of ``sosfilt``
    along axis 0 of a (steps, C) record); ``columns`` int64 (C,) the row entries filtered.
    No columns: no filter (``record_samples`` without one)."""

    sos: np.ndarray
    state: np.ndarray
    columns: np.ndarray


@_njit_contract
def sosfilt_row(sos, state, columns, row):
    """One input sample of every filtered column through the sections, in place: the
    recursion of ``scipy.signal.sosfilt`` (transposed direct form II), per section s
    y = b0 x + z0, z0 = b1 x − a1 y + z1, z1 = b2 x − a2 y.  Called from Python (the
    numpy paths of ``VbiStepper``, and the first sample of a run); the step kernel has
    the same loop written out (:func:`_advance`)."""
    for c in range(columns.shape[0]):
        x = row[columns[c]]
        for s in range(sos.shape[0]):
            y = sos[s, 0] * x + state[s, 0, c]
            state[s, 0, c] = sos[s, 1] * x - sos[s, 4] * y + state[s, 1, c]
            state[s, 1, c] = sos[s, 2] * x - sos[s, 5] * y
            x = y
        row[columns[c]] = x


# ------------------------------------------------------------------ glue
#: the most DOFs of a finite element mesh that the compiled step runs in the mesh's own
#: modal basis (dense n × n); larger meshes take the banded step.  Measured on the paper
#: crossing (docs/performance.md, ninth round): with its basis cached the modal step's
#: run took 0.83-0.90 of the banded one's from 80 to 400 DOFs; a mesh's first run, which
#: computes the basis (O(n³)), 0.93-0.95 at 80 DOFs, 1.0 at 160 and 1.1-1.4 above
MODAL_FE_MAX_DOFS = 160


def to_modal(t, u, vel, acc):
    """[q, q̇, q̈]: the bridge state (n + 1 entries, the last the ground's 0) in the modes of
    ``t`` (``t.modal_fe``), q = Φᵀ[m_b]u, each with the ground's 0 appended."""
    out = []
    for a in (u, vel, acc):
        q = np.zeros(a.shape[0])
        q[:-1] = t.to_modal @ a[:-1]
        out.append(q)
    return out


def from_modal(t, q, a):
    """a[:n] = Φ q (in place): the physical state of modal coordinates q."""
    a[:-1] = t.modes[:-1] @ q[:-1]


def _modal_midspan(t, mid_dofs, mid_n):
    """The midspan's (DOFs, weights) in the modes of ``t``: every mode, w_mid = Σ N Φ."""
    weights = np.ascontiguousarray(mid_n @ t.modes[mid_dofs]) if mid_dofs.size else np.zeros(t.modes.shape[1])
    return np.arange(t.modes.shape[1], dtype=np.int64), weights


def stepper_tables(stepper, modal_basis: bool = True) -> StepperTables:
    """The :class:`StepperTables` of a ``VbiStepper`` (arrays C-contiguous, scalars float),
    so that ``advance_steps(k, count, state, u, vel, acc, stepper_tables(st))``.

    A finite element bridge of at most :data:`MODAL_FE_MAX_DOFS` DOFs without an explicit
    damping matrix runs in the mesh's own modal basis (``Bridge.modal_basis``), unless
    ``modal_basis`` is False (the banded step on the nodal DOFs)."""
    s = stepper
    c = np.ascontiguousarray
    f64 = np.float64
    b = s.bridge
    sine = bool(s._shapes_in_step) and bool(getattr(b, "sine_modes", False))
    hermite = bool(getattr(b, "hermite_elements", False))
    if sine or hermite:     # placeholders: the step evaluates the shapes (StepperTables)
        r, width = s._contact_x.shape[1], b.contact_width
        dofs, N, N1, N2 = np.zeros((1, r, width), np.int64), *(np.zeros((1, r, width)) for _ in range(3))
    else:
        dofs, N, N1, N2 = s._dofs, s._N, s._N1, s._N2
    if hermite:
        element_length = float(b.element_length) if b.uniform else 0.0
        nodes, free_index = c(b.nodes, dtype=f64), c(b.free_index, dtype=np.int64)
    else:
        element_length, nodes, free_index = 0.0, np.zeros(0), np.zeros(0, np.int64)
    n = b.n_dof
    modal = modal_basis and hermite and n <= MODAL_FE_MAX_DOFS and not s._has_damping
    if not modal:
        mass, damping, keff_chol = c(b.mass_banded, dtype=f64), c(b.damping_banded, dtype=f64), c(s._keff_chol,
                                                                                                   dtype=f64)
        vf, pinv = unit_factor(s._keff_chol)
        modes, to_modal = np.zeros((1, 0)), np.zeros((0, 0))
    else:           # the mesh in its own modal basis (MODAL_FE_MAX_DOFS)
        from .linalg import symmetric_from_banded

        lam, phi = b.modal_basis()                        # M-orthonormal
        modes = np.zeros((n + 1, n))
        modes[:n] = phi
        to_modal = c(phi.T @ symmetric_from_banded(b.mass_banded))
        a_m, beta_k = float(b.damping_mass_factor), float(b.damping_stiffness_factor)
        kh = (s.a0 + s.a1 * a_m) + (1.0 + s.a1 * beta_k) * lam
        mass, damping, keff_chol = np.ones((1, n)), np.zeros((1, n)), np.sqrt(kh)[None, :].copy()
        vf, pinv = np.ones((1, n)), c(1.0 / kh)
        r = s._contact_x.shape[1]
        dofs, N, N1, N2 = np.zeros((1, r, n), np.int64), *(np.zeros((1, r, n)) for _ in range(3))
    return StepperTables(
        dofs=c(dofs, dtype=np.int64), N=c(N, dtype=f64), N1=c(N1, dtype=f64),
        N2=c(N2, dtype=f64), moment_offset=c(s.moment_offset, dtype=f64),
        on_bridge=c(s._on_bridge, dtype=np.bool_),
        lift=c(s.lift, dtype=f64), lift_slope=c(s.lift_slope, dtype=f64),
        lift_curvature=c(s.lift_curvature, dtype=f64), contact_x=c(s._contact_x, dtype=f64),
        sine_shapes=sine, hermite_shapes=hermite, element_length=element_length, nodes=nodes,
        free_index=free_index, bridge_length=float(b.length),
        a0=float(s.a0), a1=float(s.a1), a2=float(s.a2), a3=float(s.a3), a4=float(s.a4), a5=float(s.a5),
        speed=c(s._speed, dtype=f64), static_load=c(s._weight, dtype=f64), direct=c(s._direct, dtype=f64),
        mass_response=c(s._ainv @ s._mass_z, dtype=f64), damping_response=c(s._ainv @ s._damping_z, dtype=f64),
        response=c(s._response, dtype=f64), force_stiffness=c(s._force_stiffness, dtype=f64),
        force_damping=c(s._force_damping, dtype=f64), phi=c(s._phi, dtype=f64),
        coupling=c(s._coupling, dtype=f64), scan_dofs=int(s.scan.n_dofs), scan_contacts=int(s.scan.n_contacts),
        mass=mass, damping=damping, keff_chol=keff_chol, unit_factor=vf, pivot_inverse=pinv,
        modal_fe=modal, modes=c(modes), to_modal=to_modal, has_damping=bool(s._has_damping),
        mass_shift=float(s._mass_shift), damping_scale=float(s._damping_scale),
        velocity_shift=float(s._velocity_shift))


def sample_columns(scan_dofs: int, scan_contacts: int) -> int:
    """Length of a :func:`sample_row`: (z, ż, z̈) of each of the scanning vehicle's DOFs,
    (u, u̇, ü, f) of each of its contacts, and the midspan w, ẇ, ẅ."""
    return 3 * scan_dofs + 4 * scan_contacts + 3


# ------------------------------------------------------------ batch recording
@_njit
def sample_row(k, state, u, vel, acc, mid_dofs, mid_n, row, t):
    """The scanning vehicle's sensor quantities at internal step k into ``row``: see
    :func:`_sample_row`."""
    if t.sine_shapes:
        r, width = t.dofs.shape[1], t.dofs.shape[2]
        dofs, N, N1, N2 = (np.empty((1, r, width), np.int64), np.empty((1, r, width)), np.empty((1, r, width)),
                           np.empty((1, r, width)))
        _sine_step(k, 0, t.contact_x, t.bridge_length, dofs, N, N1, N2)
        _sample_row(k, 0, state, u, vel, acc, mid_dofs, mid_n, row, t, dofs, N, N1, N2, False)
    elif t.hermite_shapes:
        r = t.dofs.shape[1]
        dofs, N, N1, N2 = np.empty((1, r, 4), np.int64), np.empty((1, r, 4)), np.empty((1, r, 4)), np.empty((1, r, 4))
        _hermite_step(k, 0, t.contact_x, t.bridge_length, t.element_length, t.nodes, t.free_index, t.mass.shape[1],
                      dofs, N, N1, N2)
        _sample_row(k, 0, state, u, vel, acc, mid_dofs, mid_n, row, t, dofs, N, N1, N2, False)
    else:
        _sample_row(k, k, state, u, vel, acc, mid_dofs, mid_n, row, t, t.dofs, t.N, t.N1, t.N2, False)


@_inline
def _sensor_inputs(k, ks, state, u, vel, acc, row, ms, rs, dofs, N, N1, N2, lift_curvature, speed, width, dense):
    """The entries of :func:`_sample_row` the sensor filter reads, at internal step k (its
    contact shapes in row ``ks`` of ``dofs``, ``N``, ``N1``, ``N2``):
    ż and z̈ of the scanning vehicle's DOFs and each of its contacts' ü (the arrays passed
    in, not taken from the tables: no reference counting per step)."""
    for i in range(ms):
        row[ms + i] = state[1, i]
        row[2 * ms + i] = state[2, i]
    base = 3 * ms
    for j in range(rs):
        v = speed[j]
        acc_u = 0.0
        if dense:       # reassociated (MODAL_FE_SHAPES): one sum per array (see _sample_row)
            s_acc, s_vel, s_disp = 0.0, 0.0, 0.0
            for i in range(width):
                s_acc += N[ks, j, i] * acc[i]
                s_vel += N1[ks, j, i] * vel[i]
                s_disp += N2[ks, j, i] * u[i]
            acc_u = s_acc + 2 * v * s_vel + v * v * s_disp
        else:
            for i in range(width):
                d = dofs[ks, j, i]
                acc_u += N[ks, j, i] * acc[d] + 2 * v * N1[ks, j, i] * vel[d] + v * v * N2[ks, j, i] * u[d]
        acc_u += v * v * lift_curvature[k, j]
        row[base + 4 * j + 2] = acc_u


@_inline
def _sample_row(k, ks, state, u, vel, acc, mid_dofs, mid_n, row, t, dofs, N, N1, N2, dense):
    """The scanning vehicle's sensor quantities at internal step k (its contact shapes
    in row ``ks`` of ``dofs``, ``N``, ``N1``, ``N2``) into ``row``
    (:func:`sample_columns` entries): its DOFs' z, then ż, then z̈; per contact j the
    wheel-path displacement u_j = N·q + r̄, its velocity u̇_j = N·q̇ + v N'·q + v r̄' and
    acceleration ü_j = N·q̈ + 2v N'·q̇ + v² N''·q + v² r̄'' (the time derivatives of the
    path, dx̄_c/dt = v) and the contact force f_j = W_j + F_k z + F_c ż + Ψ_k u_j + Ψ_c u̇_j
    + Ψ_m ü_j; last the midspan w, ẇ, ẅ (``mid_dofs`` / ``mid_n``: its free DOFs and {N}).
    Instantaneous values (the caller forms period means from velocities)."""
    ms = t.scan_dofs
    rs = t.scan_contacts
    width = dofs.shape[2]
    for i in range(ms):
        row[i] = state[0, i]
        row[ms + i] = state[1, i]
        row[2 * ms + i] = state[2, i]
    base = 3 * ms
    for j in range(rs):
        v = t.speed[j]
        disp = 0.0
        vel_u = 0.0
        acc_u = 0.0
        if dense:
            # the modal basis's step is compiled with reassociation (njit_vector), which
            # would let LLVM factor v and v² out of a mixed sum, and numba's JIT and its
            # ahead-of-time pipeline do it differently: one plain sum per array, so that
            # both give the same bits (docs/design-notes.md, "Prebuilt kernels")
            n_u, n_vel, n_acc, n1_u, n1_vel, n2_u = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
            for i in range(width):
                n_u += N[ks, j, i] * u[i]
                n_vel += N[ks, j, i] * vel[i]
                n_acc += N[ks, j, i] * acc[i]
                n1_u += N1[ks, j, i] * u[i]
                n1_vel += N1[ks, j, i] * vel[i]
                n2_u += N2[ks, j, i] * u[i]
            disp = n_u
            vel_u = n_vel + v * n1_u
            acc_u = n_acc + 2 * v * n1_vel + v * v * n2_u
        else:
            for i in range(width):
                d = dofs[ks, j, i]
                disp += N[ks, j, i] * u[d]
                vel_u += N[ks, j, i] * vel[d] + v * N1[ks, j, i] * u[d]
                acc_u += N[ks, j, i] * acc[d] + 2 * v * N1[ks, j, i] * vel[d] + v * v * N2[ks, j, i] * u[d]
        disp += t.lift[k, j]
        vel_u += v * t.lift_slope[k, j]
        acc_u += v * v * t.lift_curvature[k, j]
        f = t.static_load[j] + t.direct[j, 0] * disp + t.direct[j, 1] * vel_u + t.direct[j, 2] * acc_u
        for i in range(ms):
            f += t.force_stiffness[j, i] * state[0, i] + t.force_damping[j, i] * state[1, i]
        row[base + 4 * j] = disp
        row[base + 4 * j + 1] = vel_u
        row[base + 4 * j + 2] = acc_u
        row[base + 4 * j + 3] = f
    base += 4 * rs
    md = 0.0
    mvel = 0.0
    ma = 0.0
    for j in range(mid_dofs.shape[0]):
        d = mid_dofs[j]
        md += mid_n[j] * u[d]
        mvel += mid_n[j] * vel[d]
        ma += mid_n[j] * acc[d]
    row[base] = md
    row[base + 1] = mvel
    row[base + 2] = ma


def record_samples(k_start, n_samples, substeps, state, u, vel, acc, mid_dofs, mid_n, out, t, filt=None,
                   modal_state=False):
    """``n_samples`` sensor periods of ``substeps`` steps each, recording after each one.

    Same arithmetic as ``VbiStepper.advance``: :func:`advance_steps` then
    :func:`sample_row` into row i of ``out`` (float64 (n_samples, :func:`sample_columns`)).
    ``t`` is the :class:`StepperTables`.  With a :class:`SensorFilter` ``filt`` the row is
    formed after every internal step and its ``filt.columns`` pass through the filter
    (state carried in ``filt.state``); row i holds the filtered values at the sample's
    last step.  Tables in the modal basis (``t.modal_fe``) take the physical state and
    give it back, through :func:`to_modal` and :func:`from_modal`; with ``modal_state``
    ``u``, ``vel`` and ``acc`` are the modal coordinates already (kept by the caller
    from one call to the next, so that a run in pieces is the run in one call, bit for
    bit).
    """
    _check(n_samples * substeps, k_start, state, u, vel, acc, t)
    if out.shape[0] < n_samples or out.shape[1] != sample_columns(t.scan_dofs, t.scan_contacts):
        raise ValueError("record_samples: out must be (n_samples, sample_columns) or longer")
    if filt is None:
        filt = _NO_FILTER
    elif filt.sos.shape[1] != 6 or filt.state.shape != (filt.sos.shape[0], 2, filt.columns.shape[0]) \
            or (filt.columns.size and (filt.columns.min() < 0 or filt.columns.max() >= out.shape[1])):
        raise ValueError("record_samples: sensor filter of inconsistent shapes")
    if t.modal_fe:
        q = (u, vel, acc) if modal_state else to_modal(t, u, vel, acc)
        _run(k_start, n_samples, substeps, state, *q, *_modal_midspan(t, mid_dofs, mid_n), out, True, t, filt)
        if not modal_state:
            for qi, a in zip(q, (u, vel, acc)):
                from_modal(t, qi, a)
        return
    _run(k_start, n_samples, substeps, state, u, vel, acc, mid_dofs, mid_n, out, True, t, filt)


#: the SensorFilter of point samples (nothing filtered)
_NO_FILTER = SensorFilter(np.zeros((1, 6)), np.zeros((1, 2, 0)), np.zeros(0, np.int64))

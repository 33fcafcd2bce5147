"""Numba-compiled contact tables of the bridge models: their shape functions at the contact
points of a whole pass (steps × contact DOFs values), written in one pass.

* :func:`hermite_contact_shapes` — the finite element bridge
  (:class:`vbi_ros.physics.beam.Bridge`): the cubic Hermitian functions of each position's
  element, the arithmetic of :func:`vbi_ros.physics.beam.hermite_shape_functions`;
* :func:`sine_contact_shapes` — the undamaged modal bridge
  (:class:`vbi_ros.physics.modal.ModalBridge`): sin(k_i x) and its derivatives, and
  :func:`sine_multiples`, sin(iθ_j) and cos(iθ_j), i = 1 … count, at every angle θ_j.  The
  phasor e^{iθ} is raised by rotation, (c + js)·(cos θ + j sin θ), and computed directly
  (``math.sin``, ``math.cos``) at every :data:`MODE_BLOCK`-th multiple: each rotation adds
  about 2 ulp of rounding, so the result stays within ~2·MODE_BLOCK ulp (≤ 1e-14) of the
  directly evaluated functions, at a few multiplications per value instead of two
  transcendental calls.

Positions off the deck (or DOFs that are constrained) get the ground index and zero
weight (:class:`~vbi_ros.physics.bridge.BridgeModel`).  Compiled with
``numba.njit(cache=True)`` through :func:`._fast._njit` (plain Python, slow but the same
arithmetic, when numba is missing).
"""
from __future__ import annotations

import math

from ._fast import _inline, _njit

__all__ = ["hermite_contact_shapes", "sine_multiples", "sine_contact_shapes", "MODE_BLOCK"]

#: multiples between two direct evaluations of the phasor (rotations in between)
MODE_BLOCK = 32


@_inline
def _multiples_row(th, j, sin_out, cos_out):
    """Row j of :func:`sine_multiples`: sin((i + 1)·θ), cos((i + 1)·θ), i < sin_out.shape[1],
    by rotation, the direct evaluation at every MODE_BLOCK-th multiple."""
    c1 = math.cos(th)
    s1 = math.sin(th)
    c = 1.0
    s = 0.0
    for i in range(sin_out.shape[1]):
        if i % MODE_BLOCK == MODE_BLOCK - 1:
            c = math.cos((i + 1) * th)
            s = math.sin((i + 1) * th)
        else:
            c, s = c * c1 - s * s1, s * c1 + c * s1
        sin_out[j, i] = s
        cos_out[j, i] = c


@_njit
def sine_multiples(theta, sin_out, cos_out):
    """sin_out[j, i] = sin((i + 1)·theta[j]), cos_out[j, i] = cos((i + 1)·theta[j]) for
    i < sin_out.shape[1] (module docstring for the arithmetic)."""
    for j in range(theta.shape[0]):
        _multiples_row(theta[j], j, sin_out, cos_out)


@_njit
def sine_contact_shapes(x, length, dofs, shape, slope, curvature):
    """The contact tables of the sine modes φ_i = sin(k_i x), k_i = iπ/L, at positions x (m):
    ``shape`` φ_i, ``slope`` k_i cos(k_i x), ``curvature`` −k_i² sin(k_i x) and ``dofs`` i − 1,
    each (len(x), modes); a position off the deck (x < 0 or x > ``length``) gets the ground
    index ``modes`` and zero weight (:class:`~vbi_ros.physics.bridge.BridgeModel`).  The
    sines and cosines as :func:`sine_multiples`."""
    count = shape.shape[1]
    step = math.pi / length
    for j in range(x.shape[0]):
        xj = x[j]
        if xj < 0.0 or xj > length:
            for i in range(count):
                dofs[j, i] = count
                shape[j, i] = 0.0
                slope[j, i] = 0.0
                curvature[j, i] = 0.0
            continue
        _multiples_row(xj * step, j, shape, slope)          # sin, cos of k_i x
        for i in range(count):
            k = (i + 1) * step
            dofs[j, i] = i
            curvature[j, i] = -(k * k) * shape[j, i]
            slope[j, i] = k * slope[j, i]


@_njit
def hermite_contact_shapes(element, xi, length, on, free_index, ground, dofs, shape, slope, curvature):
    """The finite element bridge's contact tables at positions in element ``element[j]``
    (int64) at local coordinate ``xi[j]`` in [0, 1], element length ``length[j]`` (m; one
    entry: every element's): ``dofs`` the free index of the element's 4 DOFs
    [w_1, θ_1, w_2, θ_2] (``free_index[2e … 2e+3]``), ``shape``, ``slope``, ``curvature``
    {N}, {N'}, {N''} (:func:`vbi_ros.physics.beam.hermite_shape_functions`, the same
    expressions); a constrained DOF (free index < 0) or a position not ``on`` the deck gets
    index ``ground`` and zero weight.  Each output (len(xi), 4)."""
    uniform = length.shape[0] == 1
    for j in range(xi.shape[0]):
        x = xi[j]
        l = length[0] if uniform else length[j]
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
        values = ((n0, s0, c0), (n1, s1, c1), (n2, s2, c2), (n3, s3, c3))
        for i in range(4):
            d = free_index[2 * element[j] + i]
            if d < 0 or not on[j]:
                dofs[j, i] = ground
                shape[j, i] = 0.0
                slope[j, i] = 0.0
                curvature[j, i] = 0.0
            else:
                dofs[j, i] = d
                shape[j, i] = values[i][0]
                slope[j, i] = values[i][1]
                curvature[j, i] = values[i][2]

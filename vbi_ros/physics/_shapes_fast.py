"""Numba-compiled contact tables of the finite element bridge: its shape functions at the
contact points of a whole pass (steps × 4 values), written in one pass.

* :func:`hermite_contact_shapes` — :class:`vbi_ros.physics.beam.Bridge`: the cubic
  Hermitian functions of each position's element, the arithmetic of
  :func:`vbi_ros.physics.beam.hermite_shape_functions`.

The undamaged modal bridge's sines (``sine_contact_shapes``, ``sine_multiples``) live in
:mod:`._fast`, next to the compiled step that evaluates them at the contact point itself.

Positions off the deck (or DOFs that are constrained) get the ground index and zero
weight (:class:`~vbi_ros.physics.bridge.BridgeModel`).  Compiled with
``numba.njit(cache=True)`` through :func:`._compile.njit` (plain Python, slow but the same
arithmetic, when numba is missing).
"""
from __future__ import annotations

from ._compile import njit as _njit

__all__ = ["hermite_contact_shapes"]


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

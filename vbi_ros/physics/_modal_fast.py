"""Numba-compiled mode-shape tables of :class:`vbi_ros.physics.modal.ModalBridge`.

:func:`sine_multiples` — sin(iθ_j) and cos(iθ_j), i = 1 … count, at every angle θ_j (the
modes' sines at the contact points of a whole pass: steps × modes values);
:func:`sine_contact_shapes` — the undamaged bridge's contact tables from them in one pass.  The phasor
e^{iθ} is raised by rotation, (c + js)·(cos θ + j sin θ), and computed directly
(``math.sin``, ``math.cos``) at every :data:`MODE_BLOCK`-th multiple: each rotation adds
about 2 ulp of rounding, so the result stays within ~2·MODE_BLOCK ulp (≤ 1e-14) of the
directly evaluated functions, at a few multiplications per value instead of two
transcendental calls.

Compiled with ``numba.njit(cache=True)`` through :func:`._fast._njit` (plain Python, slow
but the same arithmetic, when numba is missing).
"""
from __future__ import annotations

import math

from ._fast import _njit

__all__ = ["sine_multiples", "sine_contact_shapes", "MODE_BLOCK"]

#: multiples between two direct evaluations of the phasor (rotations in between)
MODE_BLOCK = 32


@_njit
def sine_multiples(theta, sin_out, cos_out):
    """sin_out[j, i] = sin((i + 1)·theta[j]), cos_out[j, i] = cos((i + 1)·theta[j]) for
    i < sin_out.shape[1] (module docstring for the arithmetic)."""
    count = sin_out.shape[1]
    for j in range(theta.shape[0]):
        th = theta[j]
        c1 = math.cos(th)
        s1 = math.sin(th)
        c = 1.0
        s = 0.0
        for i in range(count):
            if i % MODE_BLOCK == MODE_BLOCK - 1:
                c = math.cos((i + 1) * th)
                s = math.sin((i + 1) * th)
            else:
                c, s = c * c1 - s * s1, s * c1 + c * s1
            sin_out[j, i] = s
            cos_out[j, i] = c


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
        th = xj * step
        c1 = math.cos(th)
        s1 = math.sin(th)
        c = 1.0
        s = 0.0
        for i in range(count):
            if i % MODE_BLOCK == MODE_BLOCK - 1:
                c = math.cos((i + 1) * th)
                s = math.sin((i + 1) * th)
            else:
                c, s = c * c1 - s * s1, s * c1 + c * s1
            k = (i + 1) * step
            dofs[j, i] = i
            shape[j, i] = s
            slope[j, i] = k * c
            curvature[j, i] = -(k * k) * s

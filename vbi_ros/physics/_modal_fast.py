"""Numba-compiled mode-shape tables of :class:`vbi_ros.physics.modal.ModalBridge`.

:func:`sine_multiples` — sin(iθ_j) and cos(iθ_j), i = 1 … count, at every angle θ_j (the
modes' sines at the contact points of a whole pass: steps × modes values).  The phasor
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

__all__ = ["sine_multiples", "MODE_BLOCK"]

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

"""Numba-compiled loops of the road input: harmonic sums, Taylor tiles, wheel envelope.

Compiled parts of :class:`vbi_ros.physics.road.Iso8608Road`,
:class:`vbi_ros.physics.road.TaylorTiles` and
:func:`vbi_ros.physics.envelope.wheel_envelope`; the equations and their contracts are
documented there.  A position's result depends on its neighbours only through where an
iteration starts (to rounding).

* :func:`harmonic_derivatives` — the exact derivatives of a sum of cosines at the
  points of a uniform grid (the centres of the tiles of an ISO 8608 road);
* :func:`tile_values` — d^q/dx^q of the nearest tile's polynomial at each x (Horner);
  :func:`tile_derivatives` the orders 0..2 together;
* :func:`envelope_concave` — the contact point where F(ξ) = r(ξ) + sqrt(R² - (ξ - x_c)²)
  is provably concave (one maximum): safeguarded Newton on F'(ξ) = 0, no search;
* :func:`window_candidates` — otherwise, per wheel-centre position, the best two local
  maxima of F on the search lattice within the reach, and the brackets (neighbouring
  lattice points) that contain them;
* :func:`refine_newton` — Newton on F'(ξ) = 0 from each candidate lattice point, on the
  tile polynomial; a position whose iteration leaves its bracket, meets F'' >= 0 or does
  not converge is flagged for the (vectorised numpy) golden-section refinement.

Compiled with ``numba.njit(cache=True)`` through :func:`._compile.njit` (plain Python, slow
but the same arithmetic, when numba is missing); the concave envelope's Newton iteration
with floating-point contraction (:func:`._compile.njit_contract`: fused multiply-adds halve
the latency of its Horner chains).
"""
from __future__ import annotations

import math

import numpy as np

from ._compile import njit as _njit
from ._compile import njit_contract as _njit_contract

__all__ = ["harmonic_derivatives", "tile_values", "tile_derivatives", "envelope_concave", "window_candidates",
           "refine_newton", "NEWTON_STEP_TOL", "NEWTON_ITERATIONS", "CONCAVE_STREAMS"]

#: Newton stops once a step is below this fraction of the wheel radius; the next error is
#: then ~ step²/R ~ 1e-20 R (quadratic convergence), far below the rounding of ξ.
NEWTON_STEP_TOL = 1e-10
#: most Newton iterations from a lattice point (<= g/2 from the maximum, 3-4 suffice)
NEWTON_ITERATIONS = 12


#: grid points between two direct evaluations of e^{i(ω x + θ)} (rotations in between:
#: the rounding of the rotated phasor grows by ~2 ulp per step, so <= ~60 ulp)
HARMONIC_BLOCK = 32
#: the even- and odd-order sums are padded to a multiple of this many (vector loops)
_SUM_PADDING = 8


@_njit
def harmonic_derivatives(amplitude, omega, phase, x0, spacing, count, out):
    """out[j, k] = d^k/dx^k Σ_i a_i cos(ω_i x + θ_i) at x_j = x0 + j·spacing, exactly.

    d^k/dx^k a cos(ωx + θ) = a ω^k Re(i^k e^{i(ωx + θ)}): ±a ω^k cos(ω x + θ) for even k,
    ±a ω^k sin(ω x + θ) for odd k.  The phasor e^{i(ω x_j + θ)} is computed directly
    (cos, sin) at every HARMONIC_BLOCK-th point and by rotation with e^{iω·spacing} in
    between.  Each sum runs over the harmonics in order (i = 0, 1, ...); four harmonics
    are added per pass over the grid, their phasors rotated side by side.
    ``out`` has shape (count, K+1); K = out.shape[1] - 1.
    """
    order = out.shape[1] - 1
    n = omega.size
    n_even = order // 2 + 1
    n_odd = (order + 1) // 2
    width_even = -(-n_even // _SUM_PADDING) * _SUM_PADDING
    width_odd = max(1, -(-n_odd // _SUM_PADDING)) * _SUM_PADDING
    # ±a_i ω_i^k: the cosine's (even k, column k/2) and the sine's (odd k, (k-1)/2),
    # d^k/dx^k a cos φ = a ω^k (cos φ, -sin φ, -cos φ, sin φ)[k % 4]; harmonics padded
    # to groups of four with zero terms (v + 0·z = v), sums to vector width with zeros
    groups = -(-n // 4)
    w_even = np.zeros((4 * groups, width_even))
    w_odd = np.zeros((4 * groups, width_odd))
    rot = np.zeros((4 * groups, 2))
    rot[:, 0] = 1.0
    for i in range(n):
        w = amplitude[i]
        for k in range(order + 1):
            if k % 2 == 0:
                w_even[i, k // 2] = w if k % 4 == 0 else -w
            else:
                w_odd[i, k // 2] = -w if k % 4 == 1 else w
            w *= omega[i]
        rot[i, 0] = math.cos(omega[i] * spacing)
        rot[i, 1] = math.sin(omega[i] * spacing)
    z = np.zeros((4 * groups, 2))
    even = np.zeros((count, width_even))
    odd = np.zeros((count, width_odd))
    for g in range(groups):
        i = 4 * g
        c0, s0, c1, s1 = rot[i, 0], rot[i, 1], rot[i + 1, 0], rot[i + 1, 1]
        c2, s2, c3, s3 = rot[i + 2, 0], rot[i + 2, 1], rot[i + 3, 0], rot[i + 3, 1]
        for j0 in range(0, count, HARMONIC_BLOCK):
            for h in range(i, min(i + 4, n)):
                ph = omega[h] * (x0 + j0 * spacing) + phase[h]
                z[h, 0] = math.cos(ph)
                z[h, 1] = math.sin(ph)
            r0, q0, r1, q1 = z[i, 0], z[i, 1], z[i + 1, 0], z[i + 1, 1]
            r2, q2, r3, q3 = z[i + 2, 0], z[i + 2, 1], z[i + 3, 0], z[i + 3, 1]
            for j in range(j0, min(j0 + HARMONIC_BLOCK, count)):
                # the four terms added one after the other (the order of a plain loop)
                for k in range(width_even):
                    even[j, k] = ((((even[j, k] + w_even[i, k] * r0) + w_even[i + 1, k] * r1)
                                   + w_even[i + 2, k] * r2) + w_even[i + 3, k] * r3)
                for k in range(width_odd):
                    odd[j, k] = ((((odd[j, k] + w_odd[i, k] * q0) + w_odd[i + 1, k] * q1)
                                  + w_odd[i + 2, k] * q2) + w_odd[i + 3, k] * q3)
                r0, q0 = r0 * c0 - q0 * s0, r0 * s0 + q0 * c0
                r1, q1 = r1 * c1 - q1 * s1, r1 * s1 + q1 * c1
                r2, q2 = r2 * c2 - q2 * s2, r2 * s2 + q2 * c2
                r3, q3 = r3 * c3 - q3 * s3, r3 * s3 + q3 * c3
    for j in range(count):
        for k in range(n_even):
            out[j, 2 * k] = even[j, k]
        for k in range(n_odd):
            out[j, 2 * k + 1] = odd[j, k]


@_njit
def _nearest_tile(x, first, spacing, count):
    """Index (0..count-1) of the tile whose centre (first + m)·spacing is nearest x."""
    m = int(math.floor(x / spacing + 0.5)) - first
    if m < 0:
        return 0
    if m > count - 1:
        return count - 1
    return m


@_njit
def _poly(coef, m, delta, scale, deriv):
    """Σ_{k>=deriv} scale[k]·coef[m, k]·δ^(k-deriv) by Horner (scale[k] = k!/(k-deriv)!)."""
    acc = 0.0
    for k in range(coef.shape[1] - 1, deriv - 1, -1):
        acc = acc * delta + scale[k] * coef[m, k]
    return acc


@_njit
def tile_values(coef, first, spacing, x, deriv, scale, out):
    """out[i] = r^(deriv) at x[i] from the polynomial of the tile nearest x[i].

    ``coef[m, k]`` = r^(k)(c_m)/k! at c_m = (first + m)·spacing; ``scale[k]`` = k!/(k-deriv)!.
    Runs of consecutive points with the same tile (sorted x) share one Horner loop over
    the points (which the compiler vectorises); any order of x is correct.
    """
    count, width = coef.shape
    n = x.size
    delta = np.empty(n)
    i = 0
    while i < n:
        m = _nearest_tile(x[i], first, spacing, count)
        end = i + 1
        while end < n and _nearest_tile(x[end], first, spacing, count) == m:
            end += 1
        centre = (first + m) * spacing
        top = scale[width - 1] * coef[m, width - 1]
        for p in range(i, end):
            delta[p] = x[p] - centre
            out[p] = top
        for k in range(width - 2, deriv - 1, -1):
            ck = scale[k] * coef[m, k]
            for p in range(i, end):
                out[p] = out[p] * delta[p] + ck
        i = end


#: points whose Horner chains :func:`tile_derivatives` advances side by side
_TILE_LANES = 8


@_njit
def tile_derivatives(coef, first, spacing, x, out):
    """out[q, i] = r^(q)(x[i]), q = 0..Q (Q = out.shape[0] - 1 <= 2), from the polynomial
    of the tile nearest x[i]: the Horner chains of :func:`tile_values` for the Q + 1
    orders together (the same arithmetic), _TILE_LANES points side by side."""
    count, width = coef.shape
    top = width - 1
    orders = out.shape[0]
    n = x.size
    lanes = _TILE_LANES
    tile = np.empty(lanes, dtype=np.int64)
    delta = np.empty(lanes)
    p0 = np.empty(lanes)
    p1 = np.empty(lanes)
    p2 = np.empty(lanes)
    for i0 in range(0, n, lanes):
        w = min(lanes, n - i0)
        for s in range(w):
            m = _nearest_tile(x[i0 + s], first, spacing, count)
            tile[s] = m
            delta[s] = x[i0 + s] - (first + m) * spacing
            p0[s] = coef[m, top]
            p1[s] = top * coef[m, top]
            p2[s] = (top * (top - 1)) * coef[m, top]
        for k in range(top - 1, -1, -1):
            for s in range(w):
                ck = coef[tile[s], k]
                p0[s] = p0[s] * delta[s] + ck
                if k >= 1:
                    p1[s] = p1[s] * delta[s] + k * ck
                if k >= 2:
                    p2[s] = p2[s] * delta[s] + (k * (k - 1)) * ck
        for s in range(w):
            out[0, i0 + s] = p0[s]
            if orders > 1:
                out[1, i0 + s] = p1[s] if top >= 1 else 0.0
            if orders > 2:
                out[2, i0 + s] = p2[s] if top >= 2 else 0.0


@_njit
def _disk(radius2, d):
    """sqrt(R² - d²) with d clipped to the disk (0 outside), m."""
    return math.sqrt(max(radius2 - d * d, 0.0))


@_njit
def window_candidates(xi, height, xc, radius, reach, cand, left, right):
    """Best two local maxima of F on the lattice window of each position, and brackets.

    Lattice points ξ_k (sorted) with |ξ_k - x_c| <= reach[i] are searched; F_k = height[k]
    + sqrt(R² - (ξ_k - x_c)²).  A point is a local maximum if F_k >= both neighbours in
    the window (a window end compares with its one neighbour).  ``cand[0, i]`` is the
    highest local maximum, ``cand[1, i]`` the next one (or ``cand[0, i]`` if there is
    none); ties go to the first.  ``left``/``right`` are the neighbouring lattice points
    (x_c ∓ R beyond the lattice's ends), clipped to the disk [x_c - R, x_c + R].
    Any order of positions is correct; sorted positions make the window search O(1).
    """
    n = xi.size
    radius2 = radius * radius
    f = np.empty(n)
    lo = 0
    hi = 0
    for i in range(xc.size):
        c = xc[i]
        # window [lo, hi): xi[lo - 1] < c - reach <= xi[lo], xi[hi - 1] <= c + reach < xi[hi]
        # (pointers walked from the previous position: positions come sorted)
        a = c - reach[i]
        while lo > 0 and xi[lo - 1] >= a:
            lo -= 1
        while lo < n and xi[lo] < a:
            lo += 1
        b = c + reach[i]
        while hi > 0 and xi[hi - 1] > b:
            hi -= 1
        while hi < n and xi[hi] <= b:
            hi += 1
        for k in range(lo, hi):      # F on the window (a loop the compiler vectorises)
            d = xi[k] - c
            f[k] = height[k] + math.sqrt(max(radius2 - d * d, 0.0))
        best = -1
        second = -1
        f_best = -np.inf
        f_second = -np.inf
        for k in range(lo, hi):
            fk = f[k]
            if (k == lo or fk >= f[k - 1]) and (k == hi - 1 or fk >= f[k + 1]):
                if fk > f_best:
                    second, f_second = best, f_best
                    best, f_best = k, fk
                elif fk > f_second:
                    second, f_second = k, fk
        if best < 0:
            best = min(lo, n - 1)
        if second < 0:
            second = best
        cand[0, i] = best
        cand[1, i] = second
        for q in range(2):
            j = cand[q, i]
            a = xi[j - 1] if j - 1 >= 0 else c - radius
            b = xi[j + 1] if j + 1 < n else c + radius
            left[q, i] = max(a, c - radius)
            right[q, i] = min(b, c + radius)


@_njit
def refine_newton(coef, first, spacing, xi, height, cand, left, right, xc, radius,
                  contact, lift, ok):
    """Newton on F'(ξ) = r'(ξ) - d/sqrt(R² - d²) = 0, d = ξ - x_c, from each candidate.

    r is the polynomial of the tile nearest the candidate lattice point ξ_j.  Iterates
    stay inside the bracket [left, right] with F'' < 0; the iteration has converged when
    a step is below ``NEWTON_STEP_TOL``·R.  Then ``contact`` = ξ, ``lift`` = F(ξ) - R =
    p(ξ) - d²/(R + sqrt(R² - d²)) and ``ok`` is set if F(ξ) is not below the lattice
    value F(ξ_j) (to rounding).  Positions with ``ok`` False need another refinement.
    """
    count, width = coef.shape
    order = width - 1
    radius2 = radius * radius
    tol = NEWTON_STEP_TOL * radius
    eps4 = 4.0 * np.finfo(np.float64).eps
    for q in range(2):
        for i in range(xc.size):
            j = cand[q, i]
            if q == 1 and j == cand[0, i]:
                contact[1, i] = contact[0, i]
                lift[1, i] = lift[0, i]
                ok[1, i] = ok[0, i]
                continue
            c = xc[i]
            m = _nearest_tile(xi[j], first, spacing, count)
            centre = (first + m) * spacing
            offset = centre - c
            lo = left[q, i] - centre
            hi = right[q, i] - centre
            d0 = xi[j] - c
            f_grid = height[j] - d0 * d0 / (radius + _disk(radius2, d0))
            delta = xi[j] - centre
            converged = False
            for _ in range(NEWTON_ITERATIONS):
                p1 = 0.0
                p2 = 0.0
                for k in range(order, 0, -1):
                    p1 = p1 * delta + k * coef[m, k]
                    if k >= 2:
                        p2 = p2 * delta + k * (k - 1) * coef[m, k]
                d = offset + delta
                root2 = radius2 - d * d
                if not root2 > 0.0:
                    break
                root = math.sqrt(root2)
                f1 = p1 - d / root
                f2 = p2 - radius2 / (root2 * root)
                if not f2 < 0.0:
                    break
                step = -f1 / f2
                trial = delta + step
                if not (lo <= trial <= hi):
                    break
                delta = trial
                if abs(step) <= tol:
                    converged = True
                    break
            good = False
            f = f_grid
            if converged:
                p0 = 0.0
                for k in range(order, -1, -1):
                    p0 = p0 * delta + coef[m, k]
                d = offset + delta
                f = p0 - d * d / (radius + _disk(radius2, d))
                good = f >= f_grid - eps4 * abs(f)
            contact[q, i] = centre + delta
            lift[q, i] = f
            ok[q, i] = good


@_njit_contract
def _poly012(coef, m, delta):
    """p, p', p'' of tile m's polynomial at offset δ (three Horner chains in one loop;
    contracted to fused multiply-adds)."""
    top = coef.shape[1] - 1
    p0 = coef[m, top]
    p1 = top * coef[m, top]
    p2 = top * (top - 1) * coef[m, top]
    for k in range(top - 1, 1, -1):
        c = coef[m, k]
        p0 = p0 * delta + c
        p1 = p1 * delta + k * c
        p2 = p2 * delta + k * (k - 1) * c
    p0 = p0 * delta + coef[m, 1]
    p1 = p1 * delta + coef[m, 1]
    p0 = p0 * delta + coef[m, 0]
    return p0, p1, p2


#: runs of consecutive positions that :func:`envelope_concave` advances side by side
#: (each position's start waits on its predecessor's result; independent runs give the
#: CPU independent work)
CONCAVE_STREAMS = 8


@_njit_contract
def _concave_contact(coef, first, spacing, c, guess, radius, tol):
    """(ξ, F(ξ) - R, converged) for the wheel centre at c: safeguarded Newton on F'(ξ) = 0
    started at ξ = c + guess, |guess| < R (:func:`envelope_concave`)."""
    count = coef.shape[0]
    radius2 = radius * radius
    a = c - radius
    b = c + radius
    x = c + guess
    for _ in range(100):
        m = _nearest_tile(x, first, spacing, count)
        p0, p1, p2 = _poly012(coef, m, x - (first + m) * spacing)
        d = x - c
        root2 = radius2 - d * d
        root = math.sqrt(root2)
        f1 = p1 - d / root
        f2 = p2 - radius2 / (root2 * root)
        if f1 > 0.0:
            a = x
        elif f1 < 0.0:
            b = x
        trial = x - f1 / f2 if f2 < 0.0 else 0.5 * (a + b)
        step = trial - x
        if abs(step) <= tol and f2 < 0.0:
            return trial, _converged_lift(p0, p1, p2, step, trial - c, radius), True
        if not (a < trial < b):    # bisection: Newton would leave the bracket
            trial = 0.5 * (a + b)
        x = trial
    return x, 0.0, False


@_njit_contract
def _converged_lift(p0, p1, p2, step, d, radius):
    """F(ξ) - R at the converged ξ = x + s, d = ξ - x_c: r from the expansion at the last
    iterate x (p, p', p'' there), exact to ~p''' s³."""
    return (p0 + step * (p1 + 0.5 * step * p2)
            - d * d / (radius + math.sqrt(max(radius * radius - d * d, 0.0))))


@_njit_contract
def envelope_concave(coef, first, spacing, xc, radius, converge, contact, lift, ok):
    """The wheel's contact where F(ξ) = r(ξ) + sqrt(R² - (ξ - x_c)²) is strictly concave.

    With sup|r''| < 1/R, F'' = r'' - R²/(R² - d²)^{3/2} < 0 on the whole disk, so F has
    one maximum: the root of the decreasing F'(ξ) = r'(ξ) - d/sqrt(R² - d²), which goes
    from +inf at ξ = x_c - R to -inf at x_c + R.  Safeguarded Newton (bisection of the
    bracket when a step would leave it), started from the offsets of the previous
    positions extrapolated (quadratically; weights 3, −3, 1 where the positions are
    equally spaced, as along a path); r is the polynomial of the tile nearest each
    iterate.  The error after a Newton step s is at most C·s², C = sup|F'''|/(2 inf|F''|),
    so the iteration stops after a step |s| <= ``converge`` (m; the caller derives it from
    its bound of C) or |s| <= NEWTON_STEP_TOL·R.  F at the final point comes from the
    polynomial's Taylor expansion at the last iterate (exact to ~p''' s³).  ``ok`` is
    False where 100 iterations did not converge.

    The positions are cut into CONCAVE_STREAMS runs of consecutive positions, each
    extrapolating from its own previous positions; the runs advance side by side, their
    first Newton step (usually the only one: the extrapolated start is that close) one
    phase at a time over all runs, a position that needs more finishing alone
    (:func:`_concave_contact`).  A run's first positions start from a cruder guess: more
    iterations, the same root to rounding.
    """
    n = xc.size
    count = coef.shape[0]
    top = coef.shape[1] - 1
    tol = max(NEWTON_STEP_TOL * radius, converge)
    limit = 0.999 * radius
    radius2 = radius * radius
    lanes = CONCAVE_STREAMS if n >= 16 * CONCAVE_STREAMS else 1
    run = -(-n // lanes)
    # per run: the last three positions and contact offsets (newest first); the start
    # point, its tile and its offset from the tile's centre; that tile's coefficients
    # scaled for p (c0), p' (c1 = k·c) and p'' (c2 = k(k-1)·c), lane by lane; p, p', p''
    hx = np.zeros((3, lanes))
    hoff = np.zeros((3, lanes))
    start = np.zeros(lanes)
    delta = np.zeros(lanes)
    tile = np.full(lanes, -1, dtype=np.int64)
    c0 = np.zeros((top + 1, lanes))
    c1 = np.zeros((top + 1, lanes))
    c2 = np.zeros((top + 1, lanes))
    p0 = np.zeros(lanes)
    p1 = np.zeros(lanes)
    p2 = np.zeros(lanes)
    for t in range(run):
        for s in range(lanes):
            i = min(s * run + t, n - 1)      # the last run is shorter: it redoes its last
            ci = xc[i]
            x1, x2, x3 = hx[0, s], hx[1, s], hx[2, s]
            off1, off2, off3 = hoff[0, s], hoff[1, s], hoff[2, s]
            guess = 0.0
            if t >= 3 and x1 != x2 and x2 != x3 and x1 != x3:    # quadratic extrapolation
                h = x1 - x2
                if abs((ci - x1) - h) <= 1e-6 * abs(h) and abs((x2 - x3) - h) <= 1e-6 * abs(h):
                    guess = 3.0 * (off1 - off2) + off3      # equally spaced: no divisions
                else:
                    guess = (off1 * (ci - x2) * (ci - x3) / ((x1 - x2) * (x1 - x3))
                             + off2 * (ci - x1) * (ci - x3) / ((x2 - x1) * (x2 - x3))
                             + off3 * (ci - x1) * (ci - x2) / ((x3 - x1) * (x3 - x2)))
            elif t >= 1:
                guess = off1
            xs = ci + min(max(guess, -limit), limit)
            m = _nearest_tile(xs, first, spacing, count)
            if m != tile[s]:
                tile[s] = m
                for k in range(top + 1):
                    ck = coef[m, k]
                    c0[k, s] = ck
                    c1[k, s] = k * ck
                    c2[k, s] = k * (k - 1) * ck
            start[s] = xs
            delta[s] = xs - (first + m) * spacing
            p0[s] = c0[top, s]
            p1[s] = c1[top, s]
            p2[s] = c2[top, s]
        # _poly012's three Horner chains, every run's in turn
        for k in range(top - 1, 1, -1):
            for s in range(lanes):
                p0[s] = p0[s] * delta[s] + c0[k, s]
                p1[s] = p1[s] * delta[s] + c1[k, s]
                p2[s] = p2[s] * delta[s] + c2[k, s]
        for s in range(lanes):
            i = s * run + t
            if i >= n:
                continue
            ci = xc[i]
            xs = start[s]
            d = xs - ci
            root2 = radius2 - d * d
            root = math.sqrt(root2)
            # the chains' last steps, then _concave_contact's first iteration (|xs - ci| < R)
            q0 = (p0[s] * delta[s] + c0[1, s]) * delta[s] + c0[0, s]
            q1 = p1[s] * delta[s] + c1[1, s]
            q2 = p2[s]
            inv_root = 1.0 / root
            f1 = q1 - d * inv_root
            f2 = q2 - radius2 * (inv_root * inv_root) * inv_root
            trial = xs - f1 / f2
            step = trial - xs
            if f2 < 0.0 and abs(step) <= tol:
                xs = trial
                f = _converged_lift(q0, q1, q2, step, trial - ci, radius)
                converged = True
            else:
                xs, f, converged = _concave_contact(coef, first, spacing, ci, xs - ci, radius, tol)
            contact[i] = xs
            lift[i] = f
            ok[i] = converged
            hx[2, s], hoff[2, s] = hx[1, s], hoff[1, s]
            hx[1, s], hoff[1, s] = hx[0, s], hoff[0, s]
            hx[0, s], hoff[0, s] = ci, xs - ci

"""The path of a rigid wheel of radius R rolling on a road profile (docs/physics.md §5).

A rigid disk of radius R whose centre is at abscissa x_c rests on the profile r(x); its
centre height is

    h(x_c) = max_{|ξ - x_c| <= R}  F(ξ),   F(ξ) = r(ξ) + sqrt(R² - (ξ - x_c)²).

In the paper's symbols (Yang & Cao, Eqs. 22.4-22.5): the wheel lift is
r̄(x_c) = h(x_c) - R, the contact point x̄_c is the maximising ξ, and
Δx = x̄_c - x_c (positive when the contact is ahead of the centre).  Where the contact
moves smoothly r̄'(x_c) = r'(x̄_c); where it jumps between asperities r̄ has a slope kink.

Because r̄'' enters the vehicle force through m_u v² r̄'' and is obtained by second
differences at v·Δt ≈ 1-5 mm, r̄ must be free of grid noise (docs/physics.md §5): the
algorithm below gives r̄ to 1e-12 m or better (test/test_envelope.py holds it to that
against independent solutions).

Algorithm (over all centre positions at once, chunked so that memory stays bounded;
the loops over positions are compiled, :mod:`._road_fast`).  A smooth road (finite
:meth:`~vbi_ros.physics.road.RoadProfile.derivative_bound` for all orders, e.g. sine and
ISO 8608) is evaluated through :class:`~vbi_ros.physics.road.TaylorTiles`: local
polynomials of order K >= 16 around centres G apart (centimetres on an ISO road) built
from the road's exact derivatives there (for ISO 8608 the harmonic sum, evaluated at the
centres only), G chosen so that the remainder bound sup|r^(K+1)|·ρ^(K+1)/(K+1)! stays
below 1e-15 m (slope 1e-13 m/m) wherever a polynomial is used.

* *Concave roads*, sup|r''| <= 0.9/R (proven from the derivative bound; the paper's
  ISO class A road under R = 0.3 m): F'' = r'' - R²/(R² - d²)^{3/2} <= r'' - 1/R < 0 on the
  whole disk, so F has exactly one maximum, the root of the decreasing F'(ξ) =
  r'(ξ) - (ξ - x_c)/sqrt(R² - (ξ - x_c)²).  Safeguarded Newton (bisection when a step
  would leave the bracket [x_c - R, x_c + R]) started from the previous position's
  offset finds it in 2-3 steps; no search.  Contact error <= slope error/(1/R -
  sup|r''|) <= 1e-12 m, lift error ~1e-15 m.
* *Any other road*, a lattice search:

  1. Sample r on a uniform lattice ξ_j = j·g (default g = min(R/300, 0.5 mm)): from the
     tiles, or with ``road.height`` plus the road's
     :meth:`~vbi_ros.physics.road.RoadProfile.breakpoints` (file nodes, so that a corner
     is a grid point).
  2. For every x_c evaluate F on the lattice points of its window (|ξ - x_c| within the
     reach that the local slope allows, :func:`_reach`) and keep the two best local
     maxima (a contact about to jump has two nearly equal candidates).
  3. Refine each candidate inside its grid bracket [ξ_{j-1}, ξ_{j+1}] (clipped to the
     window): on the tiles, Newton on F' = 0 from the lattice point (3-4 steps); a
     candidate whose iteration leaves its bracket or meets F'' >= 0 is refined by a
     golden-section search on the polynomial instead, polished by guarded Newton steps.
     Without tiles (e.g. files with kinks): a golden-section search on F evaluated with
     ``road.height`` itself; exact at corners (F is unimodal between neighbouring grid
     points once the kinks are grid points).

  The better of the two refined candidates (and of the grid point itself) wins.

For R = 0 the result is the point contact r̄ = r(x_c), x̄_c = x_c, Δx = 0 exactly; on a
flat road (:func:`~vbi_ros.physics.road.is_flat`) r̄ = 0, x̄_c = x_c.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .road import RoadProfile, TaylorTiles, is_flat

__all__ = ["WheelPath", "wheel_envelope", "lift_derivatives"]

_INV_PHI = (math.sqrt(5.0) - 1.0) / 2.0   # 0.618...
#: bounds of the Taylor remainder: height (m) and slope (m/m)
_TAYLOR_TOLERANCES = (1e-15, 1e-13)
#: F is provably concave on the disk when sup|r''|·R is at most this (< 1; the margin
#: keeps the contact point's error <= slope error/(1/R - sup|r''|) <= 10 R·1e-13)
_CONCAVE_FRACTION = 0.9
#: error of the contact point left by the last Newton step on the concave path, m
_NEWTON_CONTACT_ERROR = 1e-14
_GRID_POINTS = 1 << 17                     # lattice points per chunk of positions


@dataclass(frozen=True)
class WheelPath:
    """The wheel's path over a road, per wheel-centre position (all arrays same shape).

    x_center:       x_c, wheel-centre positions, m (the input).
    wheel_lift:     r̄(x_c) = h(x_c) - R, lift of the wheel centre above its height on a
                    flat road, m (upward positive).
    contact_point:  x̄_c, the abscissa of the contact point (the maximising ξ), m.
    contact_offset: Δx = x̄_c - x_c, m; positive when the contact is ahead of the centre
                    (climbing), negative behind (descending).
    """

    x_center: np.ndarray
    wheel_lift: np.ndarray
    contact_point: np.ndarray
    contact_offset: np.ndarray


def _drop(d: np.ndarray, radius: float) -> np.ndarray:
    """sqrt(R² - d²) - R written without cancellation, m (<= 0, d clipped to |d| <= R)."""
    root = np.sqrt(np.maximum(radius * radius - d * d, 0.0))
    return -(d * d) / (radius + root)


def _reach(radius: float, slope_max, spacing: float):
    """Largest |ξ - x_c| at which the disk can touch a road with |r'| <= slope_max, m.

    For S < 1, F(ξ) <= r(x_c) + S|d| + sqrt(R² - d²) < r(x_c) + R = F(x_c) whenever
    |d| > 2RS/(1 + S²), so farther points can never be the maximum (a few grid steps of
    margin are added).  For S >= 1 (or unknown) the whole disk |d| <= R is searched.
    S only has to bound |r'| between x_c and ξ, i.e. on [x_c - R, x_c + R]; an array of
    S (one per position) gives an array of reaches.
    """
    s = np.asarray(slope_max, dtype=float)
    with np.errstate(invalid="ignore", over="ignore"):
        reach = np.minimum(radius, 2.0 * radius * s / (1.0 + s * s) + 3.0 * spacing)
    return np.where(s < 1.0, reach, radius)


def _local_slope_bound(xi: np.ndarray, slope: np.ndarray, xc: np.ndarray, radius: float,
                       between: float) -> np.ndarray:
    """max |r'| over the lattice points within R + g of each x_c, plus ``between``
    (the bound of how much |r'| can exceed that between lattice points), m/m.

    Block maxima over 64 lattice points, then a sliding maximum over the blocks that
    meet [x_c - R - g, x_c + R + g] (xi uniform, spacing g = xi[1] - xi[0])."""
    width = 64
    g = xi[1] - xi[0]
    n_blocks = -(-xi.size // width)
    padded = np.zeros(n_blocks * width)
    padded[:xi.size] = np.abs(slope)
    block_max = padded.reshape(n_blocks, width).max(axis=1)
    span = int(math.ceil((2 * radius + 2 * g) / (width * g))) + 1
    span = min(span, n_blocks)
    sliding = np.lib.stride_tricks.sliding_window_view(block_max, span).max(axis=1)
    first = np.floor((xc - radius - g - xi[0]) / (width * g)).astype(np.int64)
    first = np.clip(first, 0, sliding.size - 1)
    return sliding[first] + between


def _golden_max(func, a: np.ndarray, b: np.ndarray, x_best: np.ndarray,
                f_best: np.ndarray, tol: float):
    """Vectorised golden-section search for max func on [a, b]; keeps the best point seen.

    ``x_best``/``f_best`` seed the result (the grid point), so the answer is never worse
    than it.  Iterates until the widest bracket is below ``tol``.
    """
    a = a.copy()
    b = b.copy()
    width = float(np.max(b - a)) if a.size else 0.0
    n_iter = max(1, math.ceil(math.log(max(width, tol) / tol) / -math.log(_INV_PHI)))
    c = b - _INV_PHI * (b - a)
    d = a + _INV_PHI * (b - a)
    fc = func(c)
    fd = func(d)
    x_best = x_best.copy()
    f_best = f_best.copy()
    for x_new, f_new in ((c, fc), (d, fd)):
        better = f_new > f_best
        x_best[better] = x_new[better]
        f_best[better] = f_new[better]
    for _ in range(n_iter):
        keep_left = fc >= fd
        b = np.where(keep_left, d, b)
        a = np.where(keep_left, a, c)
        x_new = np.where(keep_left, b - _INV_PHI * (b - a), a + _INV_PHI * (b - a))
        f_new = func(x_new)
        c, d = np.where(keep_left, x_new, d), np.where(keep_left, c, x_new)
        fc, fd = np.where(keep_left, f_new, fd), np.where(keep_left, fc, f_new)
        better = f_new > f_best
        x_best = np.where(better, x_new, x_best)
        f_best = np.where(better, f_new, f_best)
    return x_best, f_best


def _refine_exact(road, xi, height, j, left, right, xc, radius):
    """Golden-section refinement on F(ξ) = road.height(ξ) + drop(ξ - x_c)."""
    def func(x):
        return road.height(x) + _drop(x - xc, radius)

    f_grid = height[j] + _drop(xi[j] - xc, radius)
    tol = 1e-13 * max(1.0, float(np.max(np.abs(xc))))
    x, f = _golden_max(func, left, right, xi[j], f_grid, tol)
    # Golden section resolves ξ only to ~sqrt(eps·|F|/|F''|) ≈ 1e-9 m where F is flat
    # (tangency).  Polish with Newton on F'(ξ) = 0 using road.slope/curvature; a step is
    # kept only if it is tiny and F does not drop (so it never crosses a kink).
    try:
        with np.errstate(divide="ignore", invalid="ignore"):
            for _ in range(2):
                d = x - xc
                root2 = radius * radius - d * d
                root = np.sqrt(np.maximum(root2, 0.0))
                f1 = road.slope(x) - d / root
                f2 = road.curvature(x) - radius * radius / (root2 * root)
                trial = x - f1 / f2
                ok = (np.isfinite(trial) & (f2 < 0) & (np.abs(trial - x) <= 1e-6 * radius)
                      & (np.abs(trial - xc) <= radius))
                if not ok.any():
                    break
                f_trial = func(np.where(ok, trial, x))
                ok &= f_trial >= f - 4 * np.finfo(float).eps * np.abs(f)
                x = np.where(ok, trial, x)
                f = np.where(ok, f_trial, f)
    except NotImplementedError:
        pass
    return x, f


def _refine_polynomial(coef, centre, seed, f_seed, left, right, xc, radius):
    """Refinement on the Taylor polynomial r(ξ) = Σ_k coef[k]·(ξ - centre)^k: golden
    section on [left, right] seeded with the point ``seed`` (value ``f_seed``), then
    guarded Newton on F' = 0.  Arrays over positions; ``coef`` has shape (K+1, n)."""
    order = coef.shape[0] - 1
    offset = centre - xc           # centre - x_c

    def poly(delta, deriv=0):
        out = np.zeros_like(delta)
        for k in range(order, deriv - 1, -1):
            factor = math.perm(k, deriv)
            out = out * delta + factor * coef[k]
        return out

    def func(delta):
        return poly(delta) + _drop(offset + delta, radius)

    delta, f_best = _golden_max(func, left - centre, right - centre, seed - centre, f_seed,
                                tol=1e-7 * radius)
    delta_golden = delta
    lo, hi = left - centre, right - centre
    with np.errstate(divide="ignore", invalid="ignore"):
        for _ in range(3):
            d = offset + delta
            root2 = radius * radius - d * d
            root = np.sqrt(np.maximum(root2, 0.0))
            f1 = poly(delta, 1) - d / root
            f2 = poly(delta, 2) - radius * radius / (root2 * root)
            step = -f1 / f2
            trial = delta + step
            ok = (np.isfinite(step) & (f2 < 0) & (np.abs(step) <= 1e-5 * radius)
                  & (trial >= lo) & (trial <= hi))
            delta = np.where(ok, trial, delta)
    f_new = func(delta)
    improved = f_new >= f_best - 1e-15   # the Newton point is at least as good (rounding)
    return (centre + np.where(improved, delta, delta_golden),
            np.where(improved, f_new, f_best))


def _refine_on_tiles(tiles: TaylorTiles, xi, height, cand, left, right, xc, radius):
    """Both candidates of every position refined on the tile polynomials: compiled Newton
    (:func:`._road_fast.refine_newton`), golden section where Newton gave up.  Returns
    (contact, lift), each of shape (2, positions)."""
    from ._road_fast import refine_newton

    contact = np.empty(cand.shape)
    lift = np.empty(cand.shape)
    ok = np.empty(cand.shape, dtype=bool)
    refine_newton(tiles.coefficients, tiles.first, tiles.spacing, xi, height, cand, left,
                  right, xc, radius, contact, lift, ok)
    q, i = np.nonzero(~ok)
    if q.size:
        j = cand[q, i]
        m = np.clip(np.floor(xi[j] / tiles.spacing + 0.5).astype(np.int64) - tiles.first,
                    0, tiles.coefficients.shape[0] - 1)
        centre = (tiles.first + m) * tiles.spacing
        f_grid = height[j] + _drop(xi[j] - xc[i], radius)
        contact[q, i], lift[q, i] = _refine_polynomial(
            tiles.coefficients[m].T, centre, xi[j], f_grid, left[q, i], right[q, i], xc[i], radius)
    return contact, lift


def _mode(road, radius: float) -> str:
    """'concave' if sup|r''| <= 0.9/R is proven (one maximum per position: no search),
    'taylor' if the road may be expanded in Taylor tiles, else 'exact'."""
    bound = getattr(road, "derivative_bound", None)
    if bound is None:
        return "exact"
    curvature = float(bound(2))
    if not math.isfinite(curvature):
        return "exact"
    return "concave" if curvature * radius <= _CONCAVE_FRACTION else "taylor"


def _envelope_concave(road, xc, radius):
    """(lift, contact) by safeguarded Newton where F is strictly concave, or None if the
    road gives no tiles or an iteration did not converge."""
    from ._road_fast import envelope_concave

    tiles = TaylorTiles.build(road, float(xc[0]) - radius, float(xc[-1]) + radius,
                              _TAYLOR_TOLERANCES)
    if tiles is None:
        return None
    # Newton's error after a step s is <= C s², C = sup|F'''|/(2 inf|F''|) with
    # |F''| >= 1/R - sup|r''| and |F'''| <= sup|r'''| + 3R²|d|/(R² - d²)^{5/2},
    # |d| <= R·S/sqrt(1 + S²) at the tangency with |r'| <= S (+ 1e-3 R: the last
    # iterate, a step of <= `converge` away)
    slope = road.derivative_bound(1)
    d_max = min(radius * slope / math.sqrt(1.0 + slope * slope) + 1e-3 * radius, 0.99 * radius)
    third = (road.derivative_bound(3)
             + 3 * radius ** 2 * d_max / (radius ** 2 - d_max ** 2) ** 2.5)
    c_newton = third / (2.0 * (1.0 / radius - road.derivative_bound(2)))
    converge = math.sqrt(_NEWTON_CONTACT_ERROR / (2.0 * c_newton))   # 2: safety
    contact = np.empty_like(xc)
    lift = np.empty_like(xc)
    ok = np.empty(xc.shape, dtype=bool)
    envelope_concave(tiles.coefficients, tiles.first, tiles.spacing, xc, radius, converge,
                     contact, lift, ok)
    if not ok.all():
        return None
    return lift, contact


def _envelope_search(road, xc, radius, g, mode):
    """(lift, contact) by the lattice search of the module docstring; returns them and
    the mode used ('taylor' falls back to 'exact' for a road without tiles)."""
    from ._road_fast import window_candidates

    j0 = math.floor((xc[0] - radius) / g) - 2
    j1 = math.ceil((xc[-1] + radius) / g) + 2
    xi = j0 * g + g * np.arange(j1 - j0 + 1)
    tiles = None
    if mode != "exact":
        tiles = TaylorTiles.build(road, float(xi[0]), float(xi[-1]), _TAYLOR_TOLERANCES, margin=g)
        mode = "taylor" if tiles is not None else "exact"
    if tiles is not None:
        height = tiles.evaluate(xi, 0)
        # |r'| on a lattice cell <= |Δr|/g (mean value) + sup|r''|·g, Δr within 2e_0
        slope = np.abs(np.diff(height)) / g
        between = 2 * tiles.error_bounds[0] / g + road.derivative_bound(2) * g
        slope_max = _local_slope_bound(xi[:-1], slope, xc, radius, between)
    else:
        xi = np.union1d(xi, road.breakpoints(xi[0], xi[-1]))
        height = np.asarray(road.height(xi), dtype=float)
        slope_max = road.slope_bound(xi[0], xi[-1])
    reach = np.ascontiguousarray(np.broadcast_to(_reach(radius, slope_max, g), xc.shape))
    cand = np.empty((2, xc.size), dtype=np.int64)
    left = np.empty((2, xc.size))
    right = np.empty((2, xc.size))
    window_candidates(xi, height, xc, radius, reach, cand, left, right)
    if tiles is not None:
        contact, lift = _refine_on_tiles(tiles, xi, height, cand, left, right, xc, radius)
    else:
        results = [_refine_exact(road, xi, height, cand[c], left[c], right[c], xc, radius)
                   for c in range(2)]
        contact = np.stack([x for x, _ in results])
        lift = np.stack([f for _, f in results])
    take_b = lift[1] > lift[0]
    return (np.where(take_b, lift[1], lift[0]), np.where(take_b, contact[1], contact[0])), mode


def wheel_envelope(road: RoadProfile, x_center: np.ndarray, radius: float, *,
                   grid_spacing: float | None = None) -> WheelPath:
    """Wheel lift r̄(x_c), contact point x̄_c and offset Δx of a rigid wheel on ``road``.

    Parameters
    ----------
    road:
        the profile r(x) (m).
    x_center:
        wheel-centre positions x_c, m, any shape, any order.
    radius:
        wheel radius R >= 0, m.  R = 0 is the point contact (exactly r̄ = r(x_c)).
    grid_spacing:
        search-lattice spacing g, m; default min(R/300, 0.5 mm).  Must be <= R/4.  The
        lattice only has to resolve the road's features (distinct local maxima of F
        more than ~2g apart); the precision comes from the refinement.

    Returns
    -------
    WheelPath with h(x_c) = max_{|ξ-x_c|<=R} [r(ξ) + sqrt(R² - (ξ-x_c)²)],
    r̄ = h - R, x̄_c = argmax, Δx = x̄_c - x_c (docs/physics.md §5).
    """
    xc_all = np.asarray(x_center, dtype=float)
    radius = float(radius)
    if not math.isfinite(radius) or radius < 0:
        raise ValueError(f"wheel radius must be finite and >= 0 m, got {radius!r}")
    if not np.all(np.isfinite(xc_all)):
        raise ValueError("wheel-centre positions x_center must be finite")
    if radius == 0.0:
        lift = np.asarray(road.height(xc_all), dtype=float)
        return WheelPath(xc_all.copy(), lift, xc_all.copy(), np.zeros_like(xc_all))

    g = min(radius / 300.0, 5e-4) if grid_spacing is None else float(grid_spacing)
    if not (math.isfinite(g) and 0 < g <= radius / 4):
        raise ValueError(f"grid_spacing must be in (0, R/4] = (0, {radius / 4:g}] m, got {g!r}")
    if is_flat(road):      # r ≡ 0: F = sqrt(R² - d²) peaks at d = 0
        return WheelPath(xc_all.copy(), np.zeros_like(xc_all), xc_all.copy(), np.zeros_like(xc_all))
    flat = np.ascontiguousarray(xc_all.ravel())
    # a path comes in order: then no permutation (sort is None)
    sort = None if np.all(flat[1:] >= flat[:-1]) else np.argsort(flat, kind="stable")
    xs = flat if sort is None else flat[sort]
    lift_s = np.empty_like(xs)
    contact_s = np.empty_like(xs)
    mode = _mode(road, radius)
    # chunks of positions: lattice of at most ~_GRID_POINTS points, and a new chunk at
    # every gap wider than the disk (no lattice is built between distant positions)
    span = max(g, (_GRID_POINTS - 8) * g - 2 * radius)
    gaps = np.flatnonzero(np.diff(xs) > 2 * radius + 8 * g) + 1
    start = 0
    while start < xs.size:
        stop = int(np.searchsorted(xs, xs[start] + span, side="right"))
        next_gap = int(np.searchsorted(gaps, start, side="right"))
        if next_gap < gaps.size:
            stop = min(stop, int(gaps[next_gap]))
        chunk = xs[start:stop]
        result = None
        if mode == "concave":
            result = _envelope_concave(road, chunk, radius)
            if result is None:
                mode = "taylor"
        if result is None:
            result, mode = _envelope_search(road, chunk, radius, g, mode)
        lift_s[start:stop], contact_s[start:stop] = result
        start = stop

    if sort is None:
        lift, contact = lift_s, contact_s
    else:
        lift = np.empty_like(xs)
        contact = np.empty_like(xs)
        lift[sort] = lift_s
        contact[sort] = contact_s
    lift = lift.reshape(xc_all.shape)
    contact = contact.reshape(xc_all.shape)
    return WheelPath(xc_all.copy(), lift, contact, contact - xc_all)


def lift_derivatives(wheel_lift: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """r̄' (m/m) and r̄'' (1/m) of a lift sampled at uniform spacing (m), 1-D, >= 4 samples.

    Interior: central differences r̄'_i = (r̄_{i+1} - r̄_{i-1})/(2h),
    r̄''_i = (r̄_{i+1} - 2 r̄_i + r̄_{i-1})/h².  Ends: second-order one-sided,
    r̄'_0 = (-3 r̄_0 + 4 r̄_1 - r̄_2)/(2h), r̄''_0 = (2 r̄_0 - 5 r̄_1 + 4 r̄_2 - r̄_3)/h²
    (mirrored at the last sample).  Errors O(h²); noise ε in r̄ becomes ~4ε/h² in r̄''.
    """
    y = np.asarray(wheel_lift, dtype=float)
    h = float(spacing)
    if y.ndim != 1 or y.size < 4:
        raise ValueError("wheel_lift must be 1-D with at least 4 samples")
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f"spacing must be > 0, got {spacing!r}")
    # in place, no temporaries (the path has tens of thousands of samples)
    first = np.empty_like(y)
    np.subtract(y[2:], y[:-2], out=first[1:-1])
    first[1:-1] /= 2.0 * h
    first[0] = -1.5 / h * y[0] + 2.0 / h * y[1] + -0.5 / h * y[2]
    first[-1] = 0.5 / h * y[-3] + -2.0 / h * y[-2] + 1.5 / h * y[-1]
    second = np.empty_like(y)
    inner = second[1:-1]
    np.multiply(y[1:-1], 2.0, out=inner)
    np.subtract(y[2:], inner, out=inner)
    inner += y[:-2]
    inner /= h * h
    second[0] = (2.0 * y[0] - 5.0 * y[1] + 4.0 * y[2] - y[3]) / (h * h)
    second[-1] = (2.0 * y[-1] - 5.0 * y[-2] + 4.0 * y[-3] - y[-4]) / (h * h)
    return first, second

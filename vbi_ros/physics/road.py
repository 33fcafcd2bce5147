"""Road roughness profiles r(x) (pure numpy/scipy, no ROS imports).

Conventions (docs/conventions.md): SI units, r(x) in metres, **upward positive**, x in metres
along the direction of travel; x = 0 is the bridge's left support and the road also exists
before 0 and after the bridge.  Every profile gives the height r(x), the slope r'(x) (m/m)
and the curvature r''(x) (1/m, the plain second derivative).

The rigid-wheel envelope (:mod:`vbi_ros.physics.envelope`) needs the profile's maximum
to sub-micrometre precision.  Besides ``height``/``slope``/``curvature`` a profile may
therefore offer

* :meth:`RoadProfile.derivatives_on_grid` with :meth:`RoadProfile.derivative_bound`: the
  exact derivatives r, r', ..., r^(K) on a uniform lattice and a bound sup|r^(k)|, so
  the envelope can refine its grid maximum on a Taylor polynomial with a rigorous
  remainder bound instead of re-evaluating the (expensive) harmonic sum;
* :meth:`RoadProfile.breakpoints`: the abscissae of slope discontinuities (the nodes of
  a piecewise-linear file), which the envelope adds to its search grid.

Profiles: :class:`SmoothRoad`, :class:`SineRoad`, :class:`Iso8608Road` (ISO 8608 by
harmonic superposition, docs/physics.md §6), :class:`FileRoad` (CSV).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "ISO8608_GD_N0",
    "ISO8608_N0",
    "RoadProfile",
    "SmoothRoad",
    "SineRoad",
    "Iso8608Road",
    "FileRoad",
    "TaylorTiles",
    "iso8608_psd",
    "is_flat",
    "profile_derivatives",
]

#: ISO 8608 reference spatial frequency n0, cycles/m.
ISO8608_N0 = 0.1

#: ISO 8608 displacement PSD at n0, G_d(n0) in m^3, per road class.  These are the
#: *geometric means* of each class (each class spans x/÷ 2 around them; other codes use
#: the arithmetic midpoint, x1.25, or the upper limit, x2).  docs/physics.md §6.
ISO8608_GD_N0: dict[str, float] = {
    "A": 16e-6,
    "B": 64e-6,
    "C": 256e-6,
    "D": 1024e-6,
    "E": 4096e-6,
    "F": 16384e-6,
    "G": 65536e-6,
    "H": 262144e-6,
}

# Elements of one temporary (points x harmonics) matrix in the chunked harmonic sums.
_CHUNK_ELEMENTS = 1 << 20


def _as_float_array(x: Any) -> np.ndarray:
    return np.asarray(x, dtype=float)


def _check_iso_class(iso_class: str) -> str:
    key = str(iso_class).strip().upper()
    if key not in ISO8608_GD_N0:
        raise ValueError(
            f"unknown ISO 8608 road class {iso_class!r}; allowed: {sorted(ISO8608_GD_N0)}")
    return key


def iso8608_psd(n: Any, iso_class: str) -> np.ndarray:
    """One-sided ISO 8608 displacement PSD G_d(n) in m^3 (i.e. m^2 per cycle/m).

    G_d(n) = G_d(n0) · (n / n0)^(-2),  n0 = 0.1 cycles/m  (docs/physics.md §6),

    with G_d(n0) the class's geometric mean (:data:`ISO8608_GD_N0`).  ``n`` is the spatial
    frequency in cycles/m (n > 0; n <= 0 gives inf).
    """
    g0 = ISO8608_GD_N0[_check_iso_class(iso_class)]
    n = _as_float_array(n)
    with np.errstate(divide="ignore"):
        return np.where(n > 0, g0 * (ISO8608_N0 / np.where(n > 0, n, 1.0)) ** 2, np.inf)


class RoadProfile:
    """Base class of a road profile r(x): height (m, upward positive) over x (m).

    Subclasses implement :meth:`height`, :meth:`slope` (r', m/m) and :meth:`curvature`
    (r'', 1/m).  All accept array-like x of any shape and return float arrays of the same
    shape.  The optional hooks (:meth:`derivative_bound`, :meth:`derivatives_on_grid`,
    :meth:`breakpoints`) let :func:`vbi_ros.physics.envelope.wheel_envelope` choose a fast
    exact refinement; the defaults are always safe.
    """

    name: str = "road"

    def height(self, x: Any) -> np.ndarray:
        """r(x), m."""
        raise NotImplementedError

    def slope(self, x: Any) -> np.ndarray:
        """r'(x), m/m."""
        raise NotImplementedError

    def curvature(self, x: Any) -> np.ndarray:
        """r''(x), 1/m."""
        raise NotImplementedError

    # -- hooks used by the wheel envelope -------------------------------------------------
    def derivative_bound(self, order: int) -> float:
        """An upper bound of sup_x |r^(order)(x)| (units m^(1-order)), or inf if unknown.

        A finite bound for every order declares r infinitely differentiable; the envelope
        then refines on local Taylor polynomials built from :meth:`derivatives_on_grid`.
        """
        return math.inf

    def derivatives_on_grid(self, x0: float, spacing: float, count: int,
                            order: int) -> np.ndarray:
        """Exact r^(k)(x0 + j·spacing) for k = 0..order, j = 0..count-1; shape (order+1, count).

        The default evaluates :meth:`height`, :meth:`slope` and :meth:`curvature` (order <= 2).
        """
        if order > 2:
            raise NotImplementedError(f"{type(self).__name__} gives derivatives up to order 2")
        x = x0 + spacing * np.arange(count)
        funcs = (self.height, self.slope, self.curvature)
        return np.stack([funcs[k](x) for k in range(order + 1)])

    def breakpoints(self, lo: float, hi: float) -> np.ndarray:
        """Sorted x in [lo, hi] where r' is discontinuous (kinks), m.  Default: none."""
        return np.empty(0)

    def slope_bound(self, lo: float, hi: float) -> float:
        """An upper bound of |r'(x)| on [lo, hi] (m/m), or inf if unknown (default).

        The envelope uses it to narrow its search window: a contact at distance |d| from
        the centre needs r(ξ) - r(x_c) >= R - sqrt(R² - d²), impossible for
        |d| > 2RS/(1 + S²) when |r'| <= S.
        """
        return math.inf

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


#: Taylor order K of the tiles (cost balance of the synthesis at the centres, ∝ 1/spacing,
#: and of the Horner evaluations, ∝ K: docs/performance.md)
TILE_ORDER = 16
#: highest order tried when the road is too rough for TILE_ORDER
_MAX_TILE_ORDER = 24


@dataclass(frozen=True)
class TaylorTiles:
    """A smooth road on an interval as local Taylor polynomials with a proven error bound.

    Centres c_m = (first + m)·spacing, m = 0..M-1, cover the interval; at each centre the
    exact derivatives r^(k)(c_m), k = 0..K, come from :meth:`RoadProfile.derivatives_on_grid`
    (for :class:`Iso8608Road` the harmonic sum itself).  For |x - c_m| <= ``reach``

        p_m(x) = Σ_{k=0..K} r^(k)(c_m) (x - c_m)^k / k!

    and its derivatives differ from r^(q)(x) by at most (Lagrange remainder)

        ``error_bounds[q]`` = sup|r^(K+1)| · reach^(K+1-q) / (K+1-q)!  (+ rounding),

    sup|r^(K+1)| from :meth:`RoadProfile.derivative_bound`.  :meth:`evaluate` uses the
    tile nearest each x (|x - c_m| <= spacing/2 <= reach inside the interval).

    ``coefficients[m, k]`` = r^(k)(c_m)/k!, shape (M, K+1).
    """

    first: int
    spacing: float
    reach: float
    coefficients: np.ndarray
    error_bounds: tuple[float, ...]

    @property
    def order(self) -> int:
        return self.coefficients.shape[1] - 1

    @classmethod
    def build(cls, road: Any, lo: float, hi: float, tolerances: tuple[float, ...], *,
              margin: float = 0.0, max_count: int | None = None) -> "TaylorTiles | None":
        """Tiles covering [lo, hi] with error_bounds[q] <= tolerances[q] (q = 0..len-1).

        ``margin`` (m): the bounds hold up to ``margin`` beyond half the spacing from a
        centre (reach = spacing/2 + margin), for callers that evaluate a tile's polynomial
        a little away from the points nearest its centre.  The order is
        :data:`TILE_ORDER`, raised up to 24 for a rough road so that the spacing stays >=
        8·margin.  Returns None when the road gives no finite derivative bounds (or no
        derivatives of that order), i.e. is not known to be smooth, or when more than
        ``max_count`` tiles would be needed (the caller's direct evaluation is cheaper).
        """
        bound_of = getattr(road, "derivative_bound", None)
        synth = getattr(road, "derivatives_on_grid", None)
        if bound_of is None or synth is None or not hi >= lo:
            return None
        width = max(hi - lo, 1e-3)
        for order in range(TILE_ORDER, _MAX_TILE_ORDER + 1):
            bounds = [float(bound_of(k)) for k in range(order + 2)]
            if not all(math.isfinite(b) for b in bounds):
                return None
            reach = _tile_reach(bounds, order, tolerances, width + margin)
            spacing = 2.0 * (reach - margin)
            if spacing > 0.0 and spacing >= 8.0 * margin:
                break
        if not spacing > 0.0:
            return None
        first = math.floor(lo / spacing)
        count = math.ceil(hi / spacing) - first + 1
        if max_count is not None and count > max_count:
            return None
        try:
            derivs = synth(first * spacing, spacing, count, order)
        except NotImplementedError:
            return None
        factorial = np.array([math.factorial(k) for k in range(order + 1)], dtype=float)
        coefficients = np.ascontiguousarray((np.asarray(derivs, dtype=float) / factorial[:, None]).T)
        errors = tuple(bounds[order + 1] * reach ** (order + 1 - q) / math.factorial(order + 1 - q)
                       for q in range(len(tolerances)))
        return cls(first, spacing, reach, coefficients, errors)

    def evaluate(self, x: Any, deriv: int = 0) -> np.ndarray:
        """r^(deriv)(x) (deriv <= K) from the nearest tile, same shape as x."""
        from ._road_fast import tile_values

        x = _as_float_array(x)
        flat = np.ascontiguousarray(x.ravel())
        out = np.empty_like(flat)
        scale = np.array([math.perm(k, deriv) for k in range(self.order + 1)], dtype=float)
        tile_values(self.coefficients, self.first, self.spacing, flat, deriv, scale, out)
        return out.reshape(x.shape)

    def derivatives(self, x: Any, order: int) -> np.ndarray:
        """r, r', ..., r^(order) (order <= 2) at x from the nearest tile, shape
        (order + 1,) + x.shape: :meth:`evaluate` for each order, in one pass."""
        from ._road_fast import tile_derivatives

        x = _as_float_array(x)
        if not 0 <= order <= 2:
            raise ValueError(f"TaylorTiles.derivatives gives orders 0..2, got {order!r}")
        out = np.empty((order + 1, x.size))
        tile_derivatives(self.coefficients, self.first, self.spacing, np.ascontiguousarray(x.ravel()), out)
        return out.reshape((order + 1,) + x.shape)


def _tile_reach(bounds: list[float], order: int, tolerances: tuple[float, ...],
                cap: float) -> float:
    """Largest ρ <= cap with bounds[K+1] ρ^(K+1-q)/(K+1-q)! <= tolerances[q] for every q,
    and Σ_k bounds[k] ρ^k/k! <= 8 bounds[0]: the terms of the polynomial then stay within
    a factor 8 of the sum of the amplitudes, so its rounding stays that of the sum (m)."""
    top = bounds[order + 1]
    reach = cap
    if top > 0.0:
        for q, tol in enumerate(tolerances):
            power = order + 1 - q
            # (1 - 1e-9): the bound recomputed from the root stays <= tol despite rounding
            reach = min(reach, (1 - 1e-9) * (tol * math.factorial(power) / top) ** (1.0 / power))

    def terms(rho: float) -> float:
        return sum(b * rho ** k / math.factorial(k) for k, b in enumerate(bounds[:order + 1]))

    while reach > 0.0 and terms(reach) > 8.0 * bounds[0]:
        reach *= 0.8
    return reach


def is_flat(road: Any) -> bool:
    """True if the road declares sup|r| = 0 (:meth:`RoadProfile.derivative_bound`), i.e.
    r ≡ 0: every derivative is zero and a wheel's lift too (e.g. :class:`SmoothRoad`)."""
    bound = getattr(road, "derivative_bound", None)
    return bound is not None and float(bound(0)) == 0.0


#: error bounds of :func:`profile_derivatives` for r (m), r' (m/m), r'' (1/m)
PROFILE_TOLERANCES = (1e-15, 1e-13, 1e-11)


def profile_derivatives(road: Any, x: Any, order: int = 2) -> np.ndarray:
    """r, r', ..., r^(order) (order <= 2) at x, shape (order + 1,) + x.shape.

    A smooth road (finite :meth:`RoadProfile.derivative_bound`) is evaluated from
    :class:`TaylorTiles` within :data:`PROFILE_TOLERANCES` (1e-15 m, 1e-13 m/m, 1e-11 1/m)
    of its exact values, at a small fraction of the cost of the harmonic sums at every
    point (when the points are dense: more than ~4 per tile, e.g. a wheel path); any
    other road, and sparse points, through ``height``/``slope``/``curvature``; a flat
    road (:func:`is_flat`) gives zeros.
    """
    x = _as_float_array(x)
    if is_flat(road):
        return np.zeros((order + 1,) + x.shape)
    tiles = None
    if x.size > 64 and np.all(np.isfinite(x)):
        # a tile costs ~K+1 = 17 values of the sum, a point order+1: tiles only pay off
        # for points denser than ~4 per tile
        tiles = TaylorTiles.build(road, float(x.min()), float(x.max()),
                                  PROFILE_TOLERANCES[:order + 1], max_count=x.size // 4)
    if tiles is not None:
        return tiles.derivatives(x, order)
    funcs = (road.height, road.slope, road.curvature)
    return np.stack([np.asarray(funcs[q](x), dtype=float) for q in range(order + 1)])


class SmoothRoad(RoadProfile):
    """A perfectly smooth road: r(x) = 0 (m), r' = 0, r'' = 0."""

    name = "smooth"

    def height(self, x: Any) -> np.ndarray:
        return np.zeros_like(_as_float_array(x))

    slope = height
    curvature = height

    def derivative_bound(self, order: int) -> float:
        return 0.0

    def derivatives_on_grid(self, x0: float, spacing: float, count: int,
                            order: int) -> np.ndarray:
        return np.zeros((order + 1, count))


class SineRoad(RoadProfile):
    """A harmonic road r(x) = A·sin(2πx/λ).

    Parameters
    ----------
    amplitude:
        A, m (any sign).
    wavelength:
        λ > 0, m.

    r' = A·k·cos(kx), r'' = -A·k²·sin(kx) with k = 2π/λ (rad/m); in general
    r^(m)(x) = A·k^m·sin(kx + mπ/2).  The smallest radius of curvature is 1/(|A|k²).
    """

    name = "sine"

    def __init__(self, amplitude: float, wavelength: float):
        amplitude = float(amplitude)
        wavelength = float(wavelength)
        if not math.isfinite(amplitude):
            raise ValueError(f"sine road amplitude must be finite, got {amplitude!r}")
        if not (math.isfinite(wavelength) and wavelength > 0):
            raise ValueError(f"sine road wavelength must be > 0 m, got {wavelength!r}")
        self.amplitude = amplitude
        self.wavelength = wavelength
        self.wavenumber = 2.0 * math.pi / wavelength  # k, rad/m

    def _derivative(self, x: np.ndarray, order: int) -> np.ndarray:
        phase = self.wavenumber * x
        a = self.amplitude * self.wavenumber ** order
        # sin(phase + m·π/2) written without adding π/2 to the phase (exact quadrants)
        return a * (np.sin(phase), np.cos(phase), -np.sin(phase), -np.cos(phase))[order % 4]

    def height(self, x: Any) -> np.ndarray:
        return self._derivative(_as_float_array(x), 0)

    def slope(self, x: Any) -> np.ndarray:
        return self._derivative(_as_float_array(x), 1)

    def curvature(self, x: Any) -> np.ndarray:
        return self._derivative(_as_float_array(x), 2)

    def derivative_bound(self, order: int) -> float:
        return abs(self.amplitude) * self.wavenumber ** order

    def derivatives_on_grid(self, x0: float, spacing: float, count: int,
                            order: int) -> np.ndarray:
        x = x0 + spacing * np.arange(count)
        return np.stack([self._derivative(x, k) for k in range(order + 1)])

    def __repr__(self) -> str:
        return f"SineRoad(amplitude={self.amplitude!r}, wavelength={self.wavelength!r})"


class Iso8608Road(RoadProfile):
    """ISO 8608 random road by harmonic superposition (docs/physics.md §6).

    r(x) = Σ_{i=1..N} a_i · cos(2π n_i x + θ_i)                                   (m)

    * the band [n_min, n_max] (cycles/m) is cut into N equal bins of width
      Δn = (n_max - n_min)/N;
    * n_i lies at a uniformly random position inside bin i (``jitter=True``, default:
      the profile is then not periodic with period 1/Δn) or at the bin midpoint
      (``jitter=False``);
    * a_i = sqrt(2 ∫_bin G_d(n) dn) = sqrt(2 G_d(n0) n0² (1/n_lo - 1/n_hi)), the exact
      power of the bin, which equals the textbook sqrt(2 G_d(n_i) Δn) to first order in Δn
      and makes the profile's variance exactly ∫_{n_min}^{n_max} G_d(n) dn;
    * θ_i uniform on [0, 2π).

    Random numbers come from ``numpy.random.default_rng(seed)``: first the N phases θ_i,
    then (if jittered) the N in-bin positions.  The same arguments give the same profile
    bit for bit.  ``height``/``slope``/``curvature`` are the exact analytic sums
    (r' = -Σ a_i ω_i sin(...), r'' = -Σ a_i ω_i² cos(...), ω_i = 2π n_i), evaluated in
    chunks of about 10^6 (point, harmonic) pairs so memory stays bounded.

    Parameters
    ----------
    iso_class: 'A' .. 'H'; G_d(n0) from :data:`ISO8608_GD_N0` (geometric class means).
    seed: integer seed.
    min_wavenumber, max_wavenumber: n_min < n_max, cycles/m (ISO reporting band
        0.011-2.83 cycles/m).
    harmonics: N >= 1.
    """

    name = "iso8608"

    def __init__(self, iso_class: str, seed: int, min_wavenumber: float,
                 max_wavenumber: float, harmonics: int, *, jitter: bool = True):
        self.iso_class = _check_iso_class(iso_class)
        n_min = float(min_wavenumber)
        n_max = float(max_wavenumber)
        if not (math.isfinite(n_min) and math.isfinite(n_max) and 0 < n_min < n_max):
            raise ValueError("ISO 8608 road needs 0 < min_wavenumber < max_wavenumber "
                             f"(cycles/m), got {min_wavenumber!r}, {max_wavenumber!r}")
        if isinstance(harmonics, bool) or int(harmonics) != harmonics or harmonics < 1:
            raise ValueError(f"ISO 8608 road needs an integer harmonics >= 1, got {harmonics!r}")
        if isinstance(seed, bool) or int(seed) != seed:
            raise ValueError(f"ISO 8608 road needs an integer seed, got {seed!r}")
        self.seed = int(seed)
        self.min_wavenumber = n_min
        self.max_wavenumber = n_max
        self.harmonics = int(harmonics)
        self.jitter = bool(jitter)

        rng = np.random.default_rng(self.seed)
        n_h = self.harmonics
        edges = np.linspace(n_min, n_max, n_h + 1)
        self.phases = rng.uniform(0.0, 2.0 * math.pi, n_h)              # θ_i, rad
        position = rng.uniform(0.0, 1.0, n_h) if self.jitter else np.full(n_h, 0.5)
        self.wavenumbers = edges[:-1] + position * np.diff(edges)         # n_i, cycles/m
        g0 = ISO8608_GD_N0[self.iso_class]
        bin_power = g0 * ISO8608_N0 ** 2 * (1.0 / edges[:-1] - 1.0 / edges[1:])  # m^2
        self.amplitudes = np.sqrt(2.0 * bin_power)                         # a_i, m
        self._omega = 2.0 * math.pi * self.wavenumbers                     # ω_i, rad/m
        self._bounds = np.empty(0)                                         # derivative_bound

    @property
    def variance(self) -> float:
        """σ² = Σ a_i²/2 = ∫ G_d(n) dn over the band, m²."""
        return float(0.5 * np.sum(self.amplitudes ** 2))

    def _harmonic_sum(self, x: Any, order: int) -> np.ndarray:
        """r^(order)(x) = Σ a_i ω_i^order cos(ω_i x + θ_i + order·π/2), chunked over x."""
        x = _as_float_array(x)
        flat = x.ravel()
        out = np.empty(flat.shape)
        weights = self.amplitudes * self._omega ** order
        trig = np.cos if order % 2 == 0 else np.sin
        sign = (1.0, -1.0, -1.0, 1.0)[order % 4]
        step = max(1, _CHUNK_ELEMENTS // self.harmonics)
        for start in range(0, flat.size, step):
            phase = np.multiply.outer(flat[start:start + step], self._omega)
            phase += self.phases
            out[start:start + step] = trig(phase, out=phase) @ weights
        return sign * out.reshape(x.shape)

    def height(self, x: Any) -> np.ndarray:
        return self._harmonic_sum(x, 0)

    def slope(self, x: Any) -> np.ndarray:
        return self._harmonic_sum(x, 1)

    def curvature(self, x: Any) -> np.ndarray:
        return self._harmonic_sum(x, 2)

    def derivative_bound(self, order: int) -> float:
        """Σ a_i ω_i^order (>= |r^(order)| everywhere), m^(1-order).  Computed for the
        orders 0..order (at least those of the Taylor tiles) at once, and remembered."""
        order = int(order)
        if order >= self._bounds.size:
            powers = np.empty((max(order, _MAX_TILE_ORDER + 1) + 1, self.harmonics))
            powers[0] = 1.0
            for k in range(1, powers.shape[0]):      # ω_i^k by products: pow is ~10x slower
                np.multiply(powers[k - 1], self._omega, out=powers[k])
            self._bounds = powers @ self.amplitudes
        return float(self._bounds[order])

    def derivatives_on_grid(self, x0: float, spacing: float, count: int,
                            order: int) -> np.ndarray:
        """Exact r^(k) on the lattice x0 + j·spacing, k = 0..order: the harmonic sum
        r^(k)(x) = Σ a_i ω_i^k cos(ω_i x + θ_i + kπ/2), compiled
        (:func:`._road_fast.harmonic_derivatives`: phasors rotated along the lattice,
        re-evaluated every 32 points), O(count·N·(order+1)) multiply-adds.
        """
        from ._road_fast import harmonic_derivatives

        out = np.empty((int(count), int(order) + 1))
        harmonic_derivatives(self.amplitudes, self._omega, self.phases, float(x0), float(spacing),
                             int(count), out)
        return out.T.copy()

    def __repr__(self) -> str:
        return (f"Iso8608Road(iso_class={self.iso_class!r}, seed={self.seed}, "
                f"min_wavenumber={self.min_wavenumber!r}, max_wavenumber={self.max_wavenumber!r}, "
                f"harmonics={self.harmonics}, jitter={self.jitter})")


class FileRoad(RoadProfile):
    """A measured profile read from a CSV file with columns x, r (both in metres).

    File format: comma separated, two columns; an optional header line (the first
    non-empty, non-``#`` line, if it is not numeric); ``#`` comment lines and blank lines
    are ignored.  Requirements: at least 4 points, finite values, x strictly increasing;
    otherwise :class:`ValueError` naming the file and the line.

    Interpolation (``kind``):

    * ``'linear'`` (default): r is the piecewise-linear interpolant of the points
      (``numpy.interp``); r' is the slope of the segment containing x (at a node, the
      segment to its right), r'' = 0 (the kinks' Dirac masses are not represented).  The
      nodes are reported by :meth:`breakpoints`, so the wheel envelope is exact on such a
      file: a step written as a steep ramp stays a ramp with two sharp corners.
    * ``'cubic'``: ``scipy.interpolate.CubicSpline`` (not-a-knot), C² inside the range.

    Outside ``x_range`` = (x_first, x_last) the end value is held: r = r(end), r' = r'' = 0.
    """

    name = "file"
    #: the interpolations between the file's points
    KINDS = ("linear", "cubic")

    def __init__(self, path: str | Path, *, kind: str = "linear"):
        if kind not in self.KINDS:
            raise ValueError(f"FileRoad kind must be 'linear' or 'cubic', got {kind!r}")
        self.path = Path(path)
        self.kind = kind
        self.x, self.r = _read_profile_csv(self.path)
        self.x_range: tuple[float, float] = (float(self.x[0]), float(self.x[-1]))
        self._segment_slope = np.diff(self.r) / np.diff(self.x)
        self._spline = None
        if kind == "cubic":
            # imported here: scipy.interpolate costs 0.2-0.4 s to import (scipy.optimize),
            # paid by every start-up otherwise
            from scipy.interpolate import CubicSpline

            self._spline = CubicSpline(self.x, self.r)

    def _clip(self, x: np.ndarray) -> np.ndarray:
        return np.clip(x, self.x[0], self.x[-1])

    def _inside(self, x: np.ndarray) -> np.ndarray:
        return (x >= self.x[0]) & (x <= self.x[-1])

    def height(self, x: Any) -> np.ndarray:
        x = _as_float_array(x)
        if self._spline is None:
            return np.interp(x, self.x, self.r)
        return self._spline(self._clip(x))

    def slope(self, x: Any) -> np.ndarray:
        x = _as_float_array(x)
        if self._spline is None:
            seg = np.clip(np.searchsorted(self.x, x, side="right") - 1, 0, self.x.size - 2)
            values = self._segment_slope[seg]
        else:
            values = self._spline(self._clip(x), 1)
        return np.where(self._inside(x), values, 0.0)

    def curvature(self, x: Any) -> np.ndarray:
        x = _as_float_array(x)
        if self._spline is None:
            return np.zeros_like(x)
        return np.where(self._inside(x), self._spline(self._clip(x), 2), 0.0)

    def breakpoints(self, lo: float, hi: float) -> np.ndarray:
        nodes = self.x if self._spline is None else self.x[[0, -1]]
        return nodes[(nodes >= lo) & (nodes <= hi)]

    def slope_bound(self, lo: float, hi: float) -> float:
        if self._spline is not None:
            return math.inf
        first = max(0, int(np.searchsorted(self.x, lo, side="right")) - 1)
        last = int(np.searchsorted(self.x, hi, side="left"))
        slopes = self._segment_slope[first:last]
        return float(np.max(np.abs(slopes))) if slopes.size else 0.0

    def __repr__(self) -> str:
        return f"FileRoad(path={str(self.path)!r}, kind={self.kind!r})"


def _read_profile_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Read and validate an (x, r) CSV profile; errors name the file and the line."""
    try:
        text = path.read_text()
    except OSError as exc:
        raise ValueError(f"road file '{path}': cannot read: {exc}") from exc
    lines = [(number, line) for number, line in enumerate(text.splitlines(), start=1)
             if line.strip() and not line.lstrip().startswith("#")]
    if lines:
        try:
            [float(field) for field in lines[0][1].split(",")]
        except ValueError:
            lines = lines[1:]  # a header line
    if len(lines) < 4:
        raise ValueError(f"road file '{path}': needs at least 4 data rows (x, r), "
                         f"found {len(lines)}")
    try:
        data = np.loadtxt([line for _, line in lines], delimiter=",", ndmin=2)
    except ValueError:
        for number, line in lines:  # locate the offending line for the message
            fields = line.split(",")
            try:
                [float(field) for field in fields]
            except ValueError:
                raise ValueError(f"road file '{path}', line {number}: not numeric: "
                                 f"{line.strip()!r}") from None
            if len(fields) != len(lines[0][1].split(",")):
                raise ValueError(f"road file '{path}', line {number}: expected "
                                 f"{len(lines[0][1].split(','))} columns, got {len(fields)}") from None
        raise
    if data.shape[1] != 2:
        raise ValueError(f"road file '{path}', line {lines[0][0]}: expected 2 columns "
                         f"(x, r in m), got {data.shape[1]}")
    bad = np.flatnonzero(~np.isfinite(data).all(axis=1))
    if bad.size:
        number, line = lines[bad[0]]
        raise ValueError(f"road file '{path}', line {number}: non-finite value: "
                         f"{line.strip()!r}")
    x, r = data[:, 0].copy(), data[:, 1].copy()
    bad = np.flatnonzero(np.diff(x) <= 0)
    if bad.size:
        number, line = lines[bad[0] + 1]
        raise ValueError(f"road file '{path}', line {number}: x must be strictly "
                         f"increasing ({x[bad[0] + 1]!r} after {x[bad[0]]!r})")
    return x, r

"""Bridge modes in a crossing's spectrum: what the vehicle's passage does to them and how
to undo it (pure numpy/scipy, no ROS).

Signal model (docs/identification.md, "What a crossing does to a mode").  A vehicle at
speed v on a simply supported span L sees mode n through the mode shape at its own
position, sin(nπ·vt/L), t from the entry:

    contact displacement of mode n  =  q_n(t) · sin(nπ v t / L)

so the free vibration q_n ~ cos(2π f_n t) becomes the **pair** f_n ± n·v/(2L) (an
amplitude modulation whose envelope is real, hence a magnitude pattern *symmetric about
f_n*), and the vehicle's own mass, which the deck carries at a position that changes with
time, modulates the frequency at n·v/L (**sidebands** at f_n ± k·n·v/L, also symmetric to
first order).  Every scale of that pattern is a multiple of the crossing rate v/L (Hz),
which the identifier knows from the speed (odometry or ``vehicle_speed``) and the span
(``bridge_end - bridge_start``); for a record that is exactly one crossing it is also
1/T, the record's own frequency resolution.  With a window w the pattern of mode n, in
record bins (1/T), is the magnitude of the Fourier transform of w(t)·sin(nπt/T): its
maxima sit at ±δ_n (:func:`pair_offsets`; δ_1 = 0, one central peak; δ_2 = 1.09,
δ_3 = 1.53; δ_n → n/2 for n ≥ 4 with a Hann window).

What this module does with it:

* :func:`relative_floor_db`: the local noise floor, a running median of the log
  spectrum over a *relative* width (± ``FLOOR_RELATIVE_HALFWIDTH`` of the frequency, at
  least ± ``FLOOR_MIN_BINS`` record bins): wider than the broadest identifiable mode
  (half-power width 2ζf with ζ ≤ 5 %, plus its pair and the window's main lobe), so a
  mode does not lift its own floor, and narrow enough to follow the suspension's
  roll-off.
* :func:`detection_threshold_db`: the height above that floor a peak needs so that a
  random floor (power exponentially distributed about its median, as a periodogram of a
  broadband random input such as a road) produces on average fewer than
  ``false_alarms`` peaks that high over the band's independent bins.
* :func:`find_pair_partner`: the other half of a pair, a local maximum at the spacing
  2δ_n/T of some mode number n with a level within ``pair_level_db``; the mode is
  reported at the midpoint (exact for a symmetric pattern, whatever the window, damping
  or interference between the halves).
* :func:`merge_halfwidth`: weaker peaks within the pattern of a stronger mode are that
  mode's halves and sidebands, not modes: the pattern spans ±n·v/L... and a simply
  supported span's mode at f has n ≤ √(f / f_low) (f_n = n² f_1 and f_1 ≥ f_low, the
  band's lower edge), so the merge half width is √(f / f_low)·v/L plus the window's main
  lobe.
* :func:`vehicle_mass_shift`: the first-order frequency shift of a mode by the vehicle
  it carries (optional operator knowledge: unsprung and sprung mass, suspension, bridge
  mass per length), and :func:`correct_vehicle_mass` to undo it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import numpy as np

# scipy.signal and scipy.ndimage are imported in the functions that use them: .config
# imports this module for the parameter schemas, which need neither (identifier --help)

__all__ = [
    "FLOOR_MIN_BINS",
    "FLOOR_RELATIVE_HALFWIDTH",
    "QUASI_STATIC_BINS",
    "apparent_mass",
    "correct_vehicle_mass",
    "crossing_rate",
    "detection_threshold_db",
    "find_modes",
    "find_pair_partner",
    "harmonic_family",
    "mode_confidence",
    "merge_halfwidth",
    "pair_offsets",
    "relative_floor_db",
    "running_median_db",
    "vehicle_mass_shift",
]

#: ± this fraction of the frequency is the running-median floor's half width: three times
#: the half-power half width ζf of the most damped identifiable mode (ζ = 5 %), so a mode
#: and its pair fill less than a third of the window and cannot lift their own floor
FLOOR_RELATIVE_HALFWIDTH = 0.15
#: ... and at least ± this many record bins (1/T): a mode's pattern (pair, main lobes
#: ±2 bins) is a few bins wide, so it stays a minority of the window at low frequency
FLOOR_MIN_BINS = 10.0
#: the quasi-static passage of the vehicle (the deck's static deflection line under it, a
#: smooth bump lasting the crossing) and the driving frequency v/L fill the first bins of
#: the spectrum: with a Hann window, the crossing-long bump's main lobe reaches 3 bins
#: (2 for the window, 1 for the bump); bridge modes are searched above 3·v/L
QUASI_STATIC_BINS = 3.0

#: the two halves of a pair: the partner's spacing may differ from 2δ_n·v/L by this many
#: record bins (damping and the changing amplitude move the halves of a real envelope
#: symmetrically, so the midpoint stays right while the spacing changes)
PAIR_TOLERANCE_BINS = 0.75
#: ... the partner may be this much weaker (the halves of a symmetric pattern are equally
#: strong; the allowance covers interference and the spectrum's slope across the pair)
PAIR_LEVEL_DB = 6.0
#: ... and the spectrum must be mirror-symmetric about the midpoint to this RMS (dB) over
#: the pair and its main lobes (two unrelated peaks on a random floor are not)
PAIR_SYMMETRY_DB = 6.0
#: weaker candidates within :func:`merge_halfwidth` of a mode are absorbed: this many
#: multiples of its sideband spacing n·v/L (the pair's halves at ±1/2, sidebands beyond).
#: 6 is the largest that never reaches the next mode of a simply supported span whose f_1 is
#: above the band's edge 3·v/L: w(n² f_1) = 6 n v/L + 2 v/L < (2n + 1)·3 v/L ≤ f_{n+1} − f_n
#: for every n (K n + 2 < 6n + 3 ⇔ K < 6 + 1/n); the tuning half agrees (generalization.md)
MERGE_ORDERS = 6.0
#: a candidate more than this far (dB) below the strongest local maximum within the floor's
#: window (f ± FLOOR_RELATIVE_HALFWIDTH·f) is not reported (inf: no such rule)
LOCAL_RANGE_DB = 80.0

_TINY = 1e-300
#: pair offsets are tabulated up to this mode number (beyond it δ_n = n/2 to 1e-3 bins)
_PAIR_TABLE_MODES = 64


def crossing_rate(speed: float, span: float) -> float:
    """v / L in Hz (crossings per second), NaN when the speed or the span is unknown
    (not finite or not positive)."""
    if not (math.isfinite(speed) and math.isfinite(span) and speed > 0 and span > 0):
        return math.nan
    return speed / span


@lru_cache(maxsize=8)
def _pair_table(window: str) -> np.ndarray:
    n_samples, pad = 2048, 32
    t = (np.arange(n_samples) + 0.5) / n_samples
    from scipy import signal

    w = signal.get_window(window, n_samples, fftbins=False)
    nfft = pad * n_samples
    offsets = np.arange(nfft // 2 + 1) / pad               # record bins ≥ 0: what rfft gives
    table = np.zeros(_PAIR_TABLE_MODES + 1)
    for n in range(1, _PAIR_TABLE_MODES + 1):
        top = int(np.searchsorted(offsets, n / 2.0 + 3.0, side="right"))
        mag = np.abs(np.fft.rfft(w * np.sin(n * np.pi * t), nfft)[:top])
        table[n] = float(offsets[np.argmax(mag)])
    return table


def pair_offsets(window: str = "hann", modes: int = _PAIR_TABLE_MODES) -> np.ndarray:
    """δ_n for n = 0..modes, in record bins: where the magnitude of the Fourier transform
    of w(t)·sin(nπt/T) (window w over the record T) has its maximum on δ ≥ 0, i.e. where
    the two halves of mode n's pair appear, at f_n ± δ_n/T, in the spectrum of a record
    that is exactly one crossing.  δ_0 = 0 (unused); δ_n = n/2 beyond the table."""
    table = _pair_table(window)
    if modes <= _PAIR_TABLE_MODES:
        return table[:modes + 1].copy()
    return np.concatenate([table, np.arange(_PAIR_TABLE_MODES + 1, modes + 1) / 2.0])


def relative_floor_db(freqs: np.ndarray, db: np.ndarray, resolution: float,
                      relative_halfwidth: float = FLOOR_RELATIVE_HALFWIDTH,
                      min_bins: float = FLOOR_MIN_BINS) -> np.ndarray:
    """Running median of the log spectrum ``db`` over f·(1 ± relative_halfwidth), and at
    least f ± min_bins·resolution (Hz), evaluated at every frequency of ``freqs``
    (uniformly spaced, ascending).

    The relative part is a median filter of fixed width on a log-frequency grid; where the
    absolute minimum is wider (low frequencies) a linear-frequency median of that width
    is used.  Both run on block means of at most ~64 points per width, so they stay cheap
    for long zero-padded records."""
    freqs = np.asarray(freqs, dtype=float)
    db = np.asarray(db, dtype=float)
    if freqs.size < 3:
        return db.copy()
    df = freqs[1] - freqs[0]
    min_hw = min_bins * resolution
    out = running_median_db(db, df, 2.0 * min_hw)
    pos = freqs > 0
    if np.count_nonzero(pos) >= 3 and relative_halfwidth > 0:
        lf = np.log(freqs[pos])
        span = 2.0 * math.log1p(relative_halfwidth)
        step = span / 64.0
        grid = np.arange(lf[0], lf[-1] + step, step)
        g = np.interp(grid, lf, db[pos])
        k = 65
        from scipy import ndimage

        med = ndimage.median_filter(g, size=k, mode="nearest")
        rel = np.interp(lf, grid, med)
        use = relative_halfwidth * freqs[pos] > min_hw
        out_pos = out[pos]
        out_pos[use] = rel[use]
        out[pos] = out_pos
    return out


def running_median_db(db: np.ndarray, df: float, width_hz: float) -> np.ndarray:
    """Running median of the log spectrum ``db`` (uniform bins of ``df`` Hz) over
    ``width_hz``, computed on block means (at most ~64 blocks per width) so it stays cheap
    for long, zero-padded records."""
    n = db.size
    if n == 0:
        return db.copy()
    width = max(3, int(round(width_hz / df)))
    step = max(1, width // 64)
    m = -(-n // step)
    padded = np.concatenate([db, np.full(m * step - n, db[-1])])
    coarse = padded.reshape(m, step).mean(axis=1)
    k = max(3, width // step)
    k += 1 - k % 2
    from scipy import ndimage

    base = ndimage.median_filter(coarse, size=k, mode="nearest")
    if step == 1:
        return base[:n]
    centres = (np.arange(m) + 0.5) * step - 0.5
    return np.interp(np.arange(n), centres, base)


def detection_threshold_db(independent_bins: float, false_alarms: float) -> float:
    """Height h (dB above the local median) with ``independent_bins``·2^(−10^(h/10)) =
    ``false_alarms``.

    In a periodogram of a broadband random signal the power of a bin divided by its median
    is exponentially distributed: P(power > x·median) = 2^(−x).  Over N independent bins
    (N = T·bandwidth for a record of T s), a floor of that kind exceeds h on average
    N·2^(−x) times, x = 10^(h/10).  Examples: N = 2400 (6 s × 400 Hz), one false alarm
    per crossing: 10.5 dB; 0.1: 11.6 dB."""
    n = max(float(independent_bins), 2.0)
    a = min(max(float(false_alarms), 1e-12), n / 2.0)
    return 10.0 * math.log10(math.log2(n / a))


def false_alarm_count(height_db: float, independent_bins: float) -> float:
    """Inverse of :func:`detection_threshold_db`: expected number of floor peaks at least
    ``height_db`` above the median among ``independent_bins`` independent bins."""
    x = 10.0 ** (min(height_db, 40.0) / 10.0)
    return max(float(independent_bins), 1.0) * 2.0 ** (-x)


def merge_halfwidth(freq: float, rate: float, f_low: float, resolution: float,
                    orders: float | None = None) -> float:
    """Half width (Hz) of the pattern a mode at ``freq`` can have: ``orders``
    (:data:`MERGE_ORDERS`) multiples of n·v/L, the spacing of its pair f ± n·v/(2L) and of
    its sidebands f ± k·n·v/L, for the largest mode number a simply supported span allows at
    that frequency, n_max = √(freq / f_low) (f_n = n² f_1, f_1 ≥ f_low), plus the window's
    main lobe (2 record bins)::

        w(f) = orders · √(f / f_low) · v/L + 2 · resolution

    ``rate`` = v/L (Hz); ``f_low`` = the band's lower edge (Hz, > 0)."""
    orders = MERGE_ORDERS if orders is None else orders
    n_max = math.sqrt(max(freq, f_low) / f_low)
    return orders * n_max * rate + 2.0 * resolution


#: the mirror test compares the two sides down to this far below the weaker half (dB):
#: the pattern's shape, not the deep nulls and the floor beside it
MIRROR_DEPTH_DB = 20.0


def mirror_asymmetry_db(freqs: np.ndarray, db: np.ndarray, centre: float, halfwidth: float,
                        level_db: float = math.inf) -> float:
    """RMS difference (dB) between the log spectrum on the two sides of ``centre`` over
    offsets 0..``halfwidth`` Hz, both clipped at ``level_db`` − :data:`MIRROR_DEPTH_DB`
    (``level_db``: the weaker half's level): ~0 for the symmetric pattern of one mode,
    several dB for two unrelated peaks (each side's random floor differs)."""
    df = freqs[1] - freqs[0]
    u = np.arange(0.0, halfwidth + 0.5 * df, df)
    if u.size < 2:
        return 0.0
    lo = np.interp(centre - u, freqs, db)
    hi = np.interp(centre + u, freqs, db)
    if math.isfinite(level_db):
        lo = np.maximum(lo, level_db - MIRROR_DEPTH_DB)
        hi = np.maximum(hi, level_db - MIRROR_DEPTH_DB)
    return float(np.sqrt(np.mean((hi - lo) ** 2)))


def find_pair_partner(freq: float, level_db: float, candidates_f: np.ndarray, candidates_db: np.ndarray,
                      rate: float, resolution: float, f_low: float, *, window: str = "hann",
                      tolerance_bins: float | None = None, pair_level_db: float | None = None,
                      exclude: Sequence[int] = (), spectrum=None, symmetry_db: float | None = None,
                      main_lobe_bins: float = 2.0) -> tuple[int, int] | None:
    """The other half of the pair whose one half is the peak (``freq``, ``level_db``).

    Looks among the local maxima (``candidates_f`` Hz, ``candidates_db``) for one at
    freq ± 2·δ_n·v/L (:func:`pair_offsets`, δ in crossing-rate units; = record bins when
    the record is the crossing) within ± ``tolerance_bins``·resolution, for n = 2 ..
    √(freq/f_low) + 1, no more than ``pair_level_db`` weaker (the halves of a symmetric
    pattern are equally strong; the allowance covers interference and the spectrum's
    slope).  Index ``exclude`` entries are not candidates.  Returns ``(index, n)`` of the
    best match (smallest level difference plus offset error) or None."""
    if not (math.isfinite(rate) and rate > 0) or candidates_f.size == 0:
        return None
    tolerance_bins = PAIR_TOLERANCE_BINS if tolerance_bins is None else tolerance_bins
    pair_level_db = PAIR_LEVEL_DB if pair_level_db is None else pair_level_db
    symmetry_db = PAIR_SYMMETRY_DB if symmetry_db is None else symmetry_db
    n_max = int(min(_PAIR_TABLE_MODES, math.floor(math.sqrt(max(freq, f_low) / f_low)) + 1))
    if n_max < 2:
        return None
    offsets = pair_offsets(window, n_max)
    tol = tolerance_bins * resolution
    # every (n, side) target at once; the local maxima near any of them, by one search
    spacing = 2.0 * offsets[2:n_max + 1] * rate
    targets = np.concatenate([freq - spacing, freq + spacing])
    mode_of = np.concatenate([np.arange(2, n_max + 1)] * 2)
    near_any = np.flatnonzero(np.abs(candidates_f[None, :] - targets[:, None]).min(axis=0) <= tol)
    skip = set(int(i) for i in exclude)
    best = None
    for q in near_any:
        if int(q) in skip:
            continue
        drop = level_db - candidates_db[q]
        if drop > pair_level_db:
            continue
        off = np.abs(candidates_f[q] - targets)
        t = int(np.argmin(off))
        score = abs(drop) / pair_level_db + off[t] / tol
        if spectrum is not None and math.isfinite(symmetry_db):
            centre = 0.5 * (freq + candidates_f[q])
            asym = mirror_asymmetry_db(spectrum[0], spectrum[1], centre,
                                       0.5 * abs(freq - candidates_f[q]) + main_lobe_bins * resolution,
                                       min(level_db, float(candidates_db[q])))
            if asym > symmetry_db:
                continue
            score += asym / symmetry_db
        if best is None or score < best[0]:
            best = (score, int(q), int(mode_of[t]))
    return None if best is None else (best[1], best[2])


def apparent_mass(freq: float | np.ndarray, unsprung_mass: float, sprung_mass: float = 0.0,
                  body_frequency: float = 0.0, suspension_damping_ratio: float = 0.0) -> np.ndarray:
    """Complex apparent mass (kg) the vehicle adds at the contact point at frequency f.

    The axle (unsprung mass m_u) follows the deck; the body (m_v on a suspension of
    natural frequency f_v = √(k_v/m_v)/2π and damping ratio ζ) pushes back through it::

        M(f) = m_u + m_v · (1 + 2iζr) / (1 − r² + 2iζr),   r = f / f_v

    For f ≫ f_v the body term tends to −m_v (f_v/f)²(1 + ...): the body is isolated and
    acts as a spring k_v.  ``body_frequency`` 0 (unknown) drops the body term."""
    f = np.asarray(freq, dtype=float)
    m = np.full(f.shape, complex(unsprung_mass))
    if sprung_mass > 0 and body_frequency > 0:
        r = f / body_frequency
        z = suspension_damping_ratio
        m = m + sprung_mass * (1.0 + 2j * z * r) / (1.0 - r * r + 2j * z * r)
    return m


def vehicle_mass_shift(freq: float | np.ndarray, bridge_mass_per_length: float, span: float,
                       unsprung_mass: float, sprung_mass: float = 0.0, body_frequency: float = 0.0,
                       suspension_damping_ratio: float = 0.0) -> np.ndarray:
    """First-order relative frequency shift of a mode of a simply supported span carrying
    the vehicle, averaged over the crossing::

        Δf/f = −Re M(f) / (2 m̄ L)

    Derivation (docs/identification.md): mode n has modal mass m̄L/2 and shape
    φ = sin(nπx/L); a mass M at x adds M φ(x)² to it, so to first order
    Δω/ω = −M φ(x)²/(m̄ L); the mean of φ² over the crossing (x uniform on [0, L]) is 1/2.
    For the axle alone this is the −m_u/(2 m̄ L) of the issue; the body term (see
    :func:`apparent_mass`) matters near the vehicle frequency.  Returns 0 when m̄ or L
    is not positive (unknown)."""
    f = np.asarray(freq, dtype=float)
    if not (bridge_mass_per_length > 0 and span > 0):
        return np.zeros(f.shape)
    m = apparent_mass(f, unsprung_mass, sprung_mass, body_frequency, suspension_damping_ratio)
    return -m.real / (2.0 * bridge_mass_per_length * span)


def correct_vehicle_mass(observed: float, bridge_mass_per_length: float, span: float, unsprung_mass: float,
                         sprung_mass: float = 0.0, body_frequency: float = 0.0,
                         suspension_damping_ratio: float = 0.0) -> float:
    """The bridge's own frequency f from the observed (loaded) one f_obs = f·(1 + Δf/f(f)),
    solved by fixed-point iteration (Δf/f varies slowly with f away from the vehicle
    frequency; three iterations reach 1e-9 relative)."""
    f = float(observed)
    for _ in range(8):
        shift = float(vehicle_mass_shift(f, bridge_mass_per_length, span, unsprung_mass, sprung_mass,
                                         body_frequency, suspension_damping_ratio))
        nxt = observed / (1.0 + shift)
        if abs(nxt - f) <= 1e-12 * abs(f):
            return nxt
        f = nxt
    return f


# --------------------------------------------------------------------------------------
# Modes of one spectrum
# --------------------------------------------------------------------------------------
@dataclass
class ModePeak:
    """One mode found in a crossing's spectrum (before or after the confidence filter).

    ``frequency`` is what is reported: the pair's midpoint (or the peak itself), corrected
    for the vehicle's mass when the masses are known.  ``peak_frequency`` is the stronger
    half, ``partner_frequency`` the other (NaN: no pair found), ``pair_mode`` the mode
    number n whose pair spacing 2δ_n·v/L matched (0: none).  ``level_db`` is the peak's
    amplitude (dB re 1 input unit), ``height_db`` its height above the local floor,
    ``false_alarms`` the expected number of floor peaks as high over the band
    (:func:`false_alarm_count`), ``merged`` how many local maxima the mode absorbed
    (itself included), ``stability`` the share of sub-windows of the crossing that show
    it (NaN: not evaluated), ``confidence`` in [0, 1] (:func:`mode_confidence`)."""

    frequency: float
    peak_frequency: float
    partner_frequency: float
    pair_mode: int
    level_db: float
    height_db: float
    false_alarms: float
    merged: int = 1
    stability: float = math.nan
    confidence: float = math.nan
    index: int = -1
    width: float = math.nan
    partner_height_db: float = math.nan
    threshold_db: float = math.nan
    magnitude: float = math.nan
    harmonic: bool = False


def find_modes(freqs: np.ndarray, db: np.ndarray, floor_db: np.ndarray, *, resolution: float, rate: float,
               f_low: float, f_high: float, refine, threshold_db: float, independent_bins: float,
               merge_rate: float = math.nan,
               leakage=None, exclusion_bands: Sequence[tuple[float, float]] = (), window: str = "hann",
               pair_level_db: float | None = None, tolerance_bins: float | None = None,
               merge_orders: float | None = None, prominence_db: float = 0.0,
               symmetry_db: float | None = None) -> list[ModePeak]:
    """The modes of one spectrum, strongest first (see the module docstring).

    ``freqs``/``db``/``floor_db``: uniformly spaced frequencies (Hz), log magnitude and
    local floor (dB).  ``resolution`` 1/T (Hz); ``rate`` v/L (Hz, finite); [f_low,
    f_high] the band searched.  ``refine(k)`` gives the sub-bin frequency of the local
    maximum at index k.  A local maximum is a candidate when it stands ``threshold_db``
    above the floor, passes ``leakage(indices)`` (a boolean mask: above the window leakage
    of stronger peaks; None = all pass) and lies outside ``exclusion_bands``.  Candidates
    are taken strongest first; each looks for its pair partner among *all* local maxima
    (:func:`find_pair_partner`, so a half just under the threshold still centres the pair)
    and absorbs the weaker candidates within ``merge_orders`` × :func:`merge_halfwidth` of
    its centre."""
    from scipy import signal

    merge_orders = MERGE_ORDERS if merge_orders is None else merge_orders
    idx, _ = signal.find_peaks(db)
    if idx.size == 0:
        return []
    band = (freqs[idx] >= f_low) & (freqs[idx] <= f_high)
    idx = idx[band]
    if idx.size == 0:
        return []
    height = db[idx] - floor_db[idx]
    cand = height >= threshold_db
    if prominence_db > 0 and idx.size > 2:
        # prominence among the local maxima: a peak on the decaying skirt of a stronger
        # one (window sidelobes, the sidebands of a mode) has none
        levels = db[idx]
        edge = levels.min() - 1.0
        seq = np.concatenate([[edge], levels, [edge]])
        is_max = (seq[1:-1] > seq[:-2]) & (seq[1:-1] >= seq[2:])
        prom = np.zeros(idx.size)
        where = np.flatnonzero(is_max)
        if where.size:
            prom[where] = signal.peak_prominences(seq, where + 1)[0]
        cand &= prom >= prominence_db
    for lo, hi in exclusion_bands:
        cand &= ~((freqs[idx] >= lo) & (freqs[idx] <= hi))
    if leakage is not None and np.any(cand):
        ok = np.ones(idx.size, dtype=bool)
        ok[cand] = leakage(idx[cand], idx)
        cand &= ok
    all_f = freqs[idx].astype(float)
    all_db = db[idx].astype(float)
    if math.isfinite(LOCAL_RANGE_DB) and np.any(cand):
        order = np.argsort(all_f)
        for j in np.flatnonzero(cand):
            lo, hi = np.searchsorted(all_f, [all_f[j] * (1 - FLOOR_RELATIVE_HALFWIDTH),
                                             all_f[j] * (1 + FLOOR_RELATIVE_HALFWIDTH)])
            if all_db[order][lo:hi].max() - all_db[j] > LOCAL_RANGE_DB:
                cand[j] = False
    used: set[int] = set()
    out: list[ModePeak] = []
    for j in sorted(np.flatnonzero(cand), key=lambda q: -all_db[q]):
        if j in used:
            continue
        used.add(int(j))
        f_peak = refine(int(idx[j]))
        found = find_pair_partner(f_peak, all_db[j], all_f, all_db, rate, resolution, f_low, window=window,
                                  tolerance_bins=tolerance_bins, pair_level_db=pair_level_db, exclude=used,
                                  spectrum=(freqs, db), symmetry_db=symmetry_db)
        if found is not None:
            q, n = found
            used.add(q)
            f_partner = refine(int(idx[q]))
            centre = 0.5 * (f_peak + f_partner)
            h_partner = float(height[q])
        else:
            n, f_partner, centre, h_partner = 0, math.nan, f_peak, math.nan
        m_rate = merge_rate if math.isfinite(merge_rate) else rate
        half = merge_halfwidth(centre, m_rate if math.isfinite(m_rate) else resolution, f_low, resolution,
                               merge_orders)
        merged = 1 + (found is not None)
        for o in np.flatnonzero(cand):
            if int(o) not in used and abs(all_f[o] - centre) <= half and all_db[o] <= all_db[j]:
                used.add(int(o))
                merged += 1
        out.append(ModePeak(centre, f_peak, f_partner, n, float(all_db[j]), float(height[j]),
                            false_alarm_count(float(height[j]), independent_bins), merged, index=int(idx[j]),
                            width=half_power_width(freqs, db, int(idx[j])), partner_height_db=h_partner))
    return out


def half_power_width(freqs: np.ndarray, db: np.ndarray, k: int, drop_db: float = 3.0) -> float:
    """Full width (Hz) of the peak at index k where the log spectrum stays within
    ``drop_db`` of the maximum (linear interpolation at both crossings)."""
    top = db[k] - drop_db
    lo = k
    while lo > 0 and db[lo - 1] > top:
        lo -= 1
    hi = k
    while hi < db.size - 1 and db[hi + 1] > top:
        hi += 1
    df = freqs[1] - freqs[0]

    def cross(a, b):   # a inside (> top), b outside
        if b < 0 or b >= db.size:
            return float(a)
        return a + (b - a) * (db[a] - top) / max(db[a] - db[b], 1e-12)
    return float((cross(hi, hi + 1) - cross(lo, lo - 1)) * df)


#: confidence is 1/2 at this evidence (dB): see :func:`mode_confidence`
CONFIDENCE_MIDPOINT_DB = 12.8
#: ... and rises from 1/11 to 10/11 over ±1 of this (dB)
CONFIDENCE_SCALE_DB = 15.4


def mode_confidence(height_db: float, partner_height_db: float, threshold_db: float) -> float:
    """Confidence in [0, 1] that a peak is a bridge mode, from its evidence

        E = h + max(h_partner − h_threshold, 0)   (dB; h_partner = NaN without a pair)

    the height above the local floor plus what the pair's other half adds above the
    detection threshold, mapped by a logistic 1/(1 + 10^(−(E − E_mid)/s)) whose E_mid and
    s were fitted on the tuning half of bench/generalization.py (share of the tuning
    population's peaks with that evidence that were bridge modes)."""
    e = height_db
    if math.isfinite(partner_height_db):
        e += max(partner_height_db - threshold_db, 0.0)
    return 1.0 / (1.0 + 10.0 ** (-(e - CONFIDENCE_MIDPOINT_DB) / CONFIDENCE_SCALE_DB))


#: a harmonic family is at least this many peaks at multiples k·f0 of one fundamental,
#: filling at least :data:`HARMONIC_FILL` of the multiples up to the highest: a periodic
#: excitation (a wheel's rotation, regularly spaced joints, an fe mesh's element passing),
#: never a simply supported span's modes f_n = n² f_1 (their common fundamentals are
#: differences (b² − a²)·f_1, whose multiples they fill sparsely: 3 f_1 has modes 3, 6, 9
#: at k = 3, 12, 27)
HARMONIC_MEMBERS = 3
#: see :data:`HARMONIC_MEMBERS`
HARMONIC_FILL = 0.5
#: ... each member within this many record bins of k·f0
HARMONIC_TOLERANCE_BINS = 0.25


def harmonic_family(freqs: Sequence[float], resolution: float, f_low: float) -> np.ndarray:
    """True for the peaks of ``freqs`` (Hz) that belong to a harmonic family (see
    :data:`HARMONIC_MEMBERS`): fundamentals f0 ≥ max(f_low, 4·resolution) from the
    differences of pairs of peaks, members within :data:`HARMONIC_TOLERANCE_BINS` record
    bins of k·f0."""
    f = np.asarray(freqs, dtype=float)
    out = np.zeros(f.size, dtype=bool)
    if f.size < HARMONIC_MEMBERS:
        return out
    tol = HARMONIC_TOLERANCE_BINS * resolution
    f0_min = max(f_low, 4.0 * resolution)
    diffs = np.abs(f[:, None] - f[None, :])[np.triu_indices(f.size, 1)]
    f0 = np.unique(np.round(diffs[diffs >= f0_min] / tol)) * tol
    if f0.size == 0:
        return out
    k = np.round(f[None, :] / f0[:, None])                      # [fundamental, peak]
    near = (k >= 1) & (np.abs(f[None, :] - k * f0[:, None]) <= tol)
    ks = np.sort(np.where(near, k, 0.0), axis=1)
    distinct = np.count_nonzero((np.diff(ks, axis=1, prepend=0.0) > 0) & (ks > 0), axis=1)
    family = (distinct >= HARMONIC_MEMBERS) & (distinct >= HARMONIC_FILL * ks[:, -1])
    if np.any(family):
        out = np.any(near[family], axis=0)
    return out

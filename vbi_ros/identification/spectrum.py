"""Spectrum and modes of one record (pure numpy/scipy): what the identifier computes.

* **Spectrum.**  Detrend (removes gravity and drift), difference ``whitening`` times
  (each difference tilts the spectrum by +6 dB/octave; two undo the suspension's
  −12 dB/octave roll-off, so the window's leakage from the strong low-frequency content
  does not bury the weak high modes), window (:func:`scipy.signal.get_window`), zero pad
  by ``zero_padding`` (next fast FFT length).  The magnitude is the input's amplitude
  spectrum (the differencing undone: a sinusoid of amplitude A reads A), restricted to the
  band of the record's :class:`~.config.CrossingContext` ([3·v/L, 0.4·fs] by default).
* **Floor.**  A running median of the log spectrum over ±15 % of the frequency (at least
  ±10 record bins, :func:`.modes.relative_floor_db`), or over ``baseline_width`` Hz.
* **Candidates.**  Local maxima standing ``threshold_db`` above the floor (0 = the height
  a random floor reaches about once per crossing, :func:`.modes.detection_threshold_db`),
  ``prominence_db`` above the envelope of their neighbouring local maxima (not on the
  skirt of a stronger peak: window sidelobes, a mode's sidebands), ``leakage_margin_db``
  above the window's sidelobe envelope around every stronger peak, no more than
  ``dynamic_range_db`` below the band maximum, outside ``exclusion_bands`` and the
  vehicle's bands (:meth:`~.config.CrossingContext.exclusions`).
* **Pairs and merging.**  :func:`.modes.find_modes`: strongest first, each candidate finds
  the other half of its pair f_n ± n·v/(2L) and is reported at the midpoint; the weaker
  candidates within the pattern a mode at that frequency can have are absorbed.
* **Confidence.**  :func:`.modes.mode_confidence`; :func:`analyse_record` returns the
  modes with ``confidence >= min_confidence``, :func:`analyse_crossing` all of them, each
  with its stability over three half-length segments of the record.
* **Vehicle mass.**  With ``bridge_mass_per_length`` and the vehicle's masses the
  first-order shift is removed (:func:`.modes.correct_vehicle_mass`).
* **Sub-bin refinement.**  ``parabolic``: a parabola through the three log-magnitude
  bins around the maximum (Gaussian interpolation); ``jacobsen``: Jacobsen's three-bin
  complex estimator, on the spectrum phase-centred on the record (so it holds for
  windowed, zero-padded bins); ``none``.

:class:`Spectrum` and :class:`~.modes.ModePeak` (alias :data:`Peak`) are the results.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from scipy import fft as sp_fft
from scipy import signal

from . import modes
from .config import CrossingContext, IdentifierConfig, crossing_context
from .modes import ModePeak

__all__ = ["Peak", "STABILITY_SEGMENTS", "Spectrum", "analyse_crossing", "analyse_record", "compute_spectrum",
           "find_spectral_peaks"]

_TINY = 1e-300


@dataclass
class Spectrum:
    """One-sided amplitude spectrum restricted to the band [f_min, f_max].

    ``magnitude`` is the amplitude of the input (a sinusoid of amplitude A reads A);
    ``tilt_db`` is what the whitening differences added (20·log10|2 sin(πf/fs)|^k), so
    the analysed log spectrum is ``magnitude_db + tilt_db``; ``baseline_db`` is the local
    floor on the magnitude's scale.  ``magnitude_db`` and ``analysed_db`` are computed on
    first use and kept (the arrays are not changed after construction)."""

    frequencies: np.ndarray  # Hz
    magnitude: np.ndarray    # amplitude, same unit as the input (m/s^2)
    baseline_db: np.ndarray  # local noise floor, dB re 1 unit
    resolution: float        # 1 / record length, Hz (the unpadded bin)
    duration: float          # record length, s
    complex_spectrum: np.ndarray = field(repr=False, default=None)  # phase-centred on the record
    tilt_db: np.ndarray = field(repr=False, default=None)
    sample_rate: float = math.nan

    @functools.cached_property
    def magnitude_db(self) -> np.ndarray:
        return 20.0 * np.log10(np.maximum(self.magnitude, _TINY))

    @functools.cached_property
    def analysed_db(self) -> np.ndarray:
        """The log spectrum the peaks are found in (whitened)."""
        return self.magnitude_db if self.tilt_db is None else self.magnitude_db + self.tilt_db


#: A reported peak is a :class:`~vbi_ros.identification.modes.ModePeak`.
Peak = ModePeak


def compute_spectrum(samples: np.ndarray, sample_rate: float, config: IdentifierConfig,
                     context: CrossingContext | None = None) -> Spectrum:
    """Detrended, whitened, windowed, zero-padded amplitude spectrum of ``samples`` in
    the band of ``context`` (default: :func:`crossing_context` of this record)."""
    x = np.asarray(samples, dtype=float)
    n = x.size
    if n < 4:
        raise ValueError(f"need at least 4 samples for a spectrum, got {n}")
    if context is None:
        context = crossing_context(config, n / sample_rate, sample_rate)
    if config.detrend != "none":
        x = signal.detrend(x, type=config.detrend)
    k = min(config.whitening, n - 4)
    if k > 0:
        x = np.diff(x, k)
    m = x.size
    w = signal.get_window(config.window, m, fftbins=False)
    nfft = sp_fft.next_fast_len(max(m, min(m * config.zero_padding, config.max_fft_length)), real=True)
    spec = sp_fft.rfft(x * w, nfft)
    freqs = np.arange(spec.size) * (sample_rate / nfft)
    gain = float(np.sum(w))
    mag = np.abs(spec) * (2.0 / gain)
    db_all = 20.0 * np.log10(np.maximum(mag, _TINY))
    if config.baseline_width > 0:
        base_all = modes.running_median_db(db_all, sample_rate / nfft, config.baseline_width)
    else:
        base_all = modes.relative_floor_db(freqs, db_all, sample_rate / n)
    tilt_all = (20.0 * k) * np.log10(np.maximum(2.0 * np.abs(np.sin(np.pi * freqs / sample_rate)), _TINY))
    top = context.f_analysed if math.isfinite(context.f_analysed) else context.f_high
    sel = (freqs >= context.f_low) & (freqs <= top)
    sel_idx = np.flatnonzero(sel)
    tilt = tilt_all[sel]
    mag_band = mag[sel] / 10.0 ** (tilt / 20.0)
    # remove the linear phase of the record centre, so the complex spectrum is that of a
    # window centred at t = 0 (what Jacobsen's estimator assumes)
    centred = spec[sel] * np.exp(1j * np.pi * sel_idx * (m - 1) / nfft) if sel_idx.size else spec[sel]
    return Spectrum(freqs[sel], mag_band, base_all[sel] - tilt, sample_rate / n, n / sample_rate, centred, tilt,
                    float(sample_rate))


_ENVELOPES: dict[str, tuple[np.ndarray, np.ndarray]] = {}


def _window_envelope(window: str) -> tuple[np.ndarray, np.ndarray]:
    """Monotone upper envelope of the window's normalised spectral response, in dB, as a
    function of the offset in record bins (1 bin = 1/record length): ``(offsets, env_db)``."""
    key = window
    if key not in _ENVELOPES:
        n, pad = 1024, 32
        w = signal.get_window(window, n, fftbins=False)
        resp = np.abs(sp_fft.rfft(w, n * pad))
        resp /= resp[0]
        env = np.maximum.accumulate(resp[::-1])[::-1]   # non-increasing with offset
        offsets = np.arange(resp.size) / pad
        _ENVELOPES[key] = (offsets, 20.0 * np.log10(np.maximum(env, _TINY)))
    return _ENVELOPES[key]


def _above_leakage(freqs: np.ndarray, db: np.ndarray, src_f: np.ndarray, src_db: np.ndarray,
                   resolution: float, config: IdentifierConfig) -> np.ndarray:
    """True where a candidate peak stands ``leakage_margin_db`` above the leakage of every
    stronger source peak (its level plus the window's sidelobe envelope at that offset)."""
    offsets, env_db = _window_envelope(config.window)
    out = np.empty(freqs.size, dtype=bool)
    for lo in range(0, freqs.size, 256):              # chunks bound the temporary size
        f, d = freqs[lo:lo + 256], db[lo:lo + 256]
        dist = np.abs(f[:, None] - src_f[None, :]) / resolution       # [candidate, source]
        leak = src_db[None, :] + np.interp(dist, offsets, env_db, right=env_db[-1])
        leak = np.where(src_db[None, :] > d[:, None], leak, -np.inf).max(axis=1)
        out[lo:lo + 256] = d >= leak + config.leakage_margin_db
    return out


def _refine(spectrum: Spectrum, k: int, method: str) -> float:
    """Sub-bin frequency of the peak at band index ``k``."""
    f = spectrum.frequencies
    if method == "none" or k <= 0 or k >= f.size - 1:
        return float(f[k])
    df = f[1] - f[0]
    if method == "parabolic":
        db = spectrum.analysed_db
        a, b, c = db[k - 1], db[k], db[k + 1]
        denom = a - 2.0 * b + c
        delta = 0.5 * (a - c) / denom if denom < 0 else 0.0
    else:  # jacobsen, on the spectrum with the window centre moved to t = 0 (linear phase
        # removed), so that it also holds for zero-padded (correlated) bins
        xm, x0, xp = spectrum.complex_spectrum[k - 1:k + 2]
        denom = 2.0 * (2.0 * x0 - xm - xp)
        delta = float(np.real((xp - xm) / denom)) if denom != 0 else 0.0
    delta = float(np.clip(delta, -0.5, 0.5))
    return float(f[k] + delta * df)


def find_spectral_peaks(spectrum: Spectrum, config: IdentifierConfig,
                        context: CrossingContext | None = None, *, pairs: bool = True) -> list[ModePeak]:
    """Every mode of ``spectrum`` (see the module docstring), with its confidence,
    ascending frequency; the confident ones are those with ``confidence >=
    config.min_confidence``.  ``pairs`` False skips the pair search (a window shorter
    than the crossing does not show the crossing's pattern)."""
    f = spectrum.frequencies
    if f.size < 3:
        return []
    if context is None:
        context = crossing_context(config, spectrum.duration, spectrum.sample_rate)
    db = spectrum.analysed_db
    floor = spectrum.baseline_db + (0.0 if spectrum.tilt_db is None else spectrum.tilt_db)
    res = spectrum.resolution
    independent = spectrum.duration * max(f[-1] - f[0], res)
    threshold = config.threshold_db if config.threshold_db > 0 else modes.detection_threshold_db(independent, 1.0)
    # the sensor's dynamic range applies to what it measures: the unwhitened amplitude
    level = spectrum.magnitude_db
    top = float(level.max())

    def leakage(cand_idx: np.ndarray, all_idx: np.ndarray) -> np.ndarray:
        ok = (level[cand_idx] >= top - config.dynamic_range_db if config.dynamic_range_db > 0
              else np.ones(cand_idx.size, dtype=bool))
        if config.leakage_margin_db > 0 and all_idx.size > 1:
            ok &= _above_leakage(f[cand_idx], db[cand_idx], f[all_idx], db[all_idx], res, config)
        return ok

    found = modes.find_modes(
        f, db, floor, resolution=res, rate=context.rate if pairs else math.nan, merge_rate=context.rate,
        f_low=max(context.f_low, f[0]), f_high=f[-1],
        refine=lambda k: _refine(spectrum, k, config.refinement), threshold_db=threshold,
        independent_bins=independent, leakage=leakage, exclusion_bands=context.exclusions(config),
        window=config.window, prominence_db=config.prominence_db)
    # modes centred above the band were analysed only to absorb their in-band pattern
    found = [p for p in found if p.frequency <= context.f_high]
    family = modes.harmonic_family([p.frequency for p in found], res, context.f_low)
    for p, harmonic in zip(found, family):
        p.threshold_db = threshold
        p.harmonic = bool(harmonic)
        # a member of a harmonic family is a periodic excitation, not a mode: confidence 0
        p.confidence = 0.0 if harmonic else modes.mode_confidence(p.height_db, p.partner_height_db, threshold)
        p.magnitude = float(spectrum.magnitude[p.index])
        if config.mass_correction:
            fv = config.vehicle_frequencies[0] if config.vehicle_frequencies else 0.0
            p.frequency = modes.correct_vehicle_mass(p.frequency, config.bridge_mass_per_length, context.span,
                                                     config.unsprung_mass, config.sprung_mass, fv,
                                                     config.suspension_damping_ratio)
    if len(found) > config.max_peaks:
        found = sorted(found, key=lambda p: p.confidence, reverse=True)[:config.max_peaks]
    return sorted(found, key=lambda p: p.frequency)


def analyse_crossing(samples: np.ndarray, sample_rate: float, config: IdentifierConfig | None = None,
                     speed: float = math.nan) -> tuple[Spectrum, list[ModePeak], CrossingContext]:
    """Offline: spectrum, every mode (with confidence and stability) and the context of
    one crossing record, as :meth:`SlidingIdentifier.end_crossing` computes them."""
    config = config or IdentifierConfig()
    x = np.asarray(samples, dtype=float)
    context = crossing_context(config, x.size / sample_rate, sample_rate, speed)
    spec = compute_spectrum(x, sample_rate, config, context)
    found = find_spectral_peaks(spec, config, context)
    _stability(x, sample_rate, config, context, found)
    return spec, found, context


def analyse_record(samples: np.ndarray, sample_rate: float, config: IdentifierConfig | None = None,
                   speed: float = math.nan) -> tuple[Spectrum, list[ModePeak]]:
    """Offline: spectrum and *confident* modes of a whole record (what end_crossing
    publishes)."""
    config = config or IdentifierConfig()
    spec, found, _ = analyse_crossing(samples, sample_rate, config, speed)
    return spec, [p for p in found if p.confidence >= config.min_confidence]


#: stability is measured on this many half-length segments of the crossing (50 % overlap)
STABILITY_SEGMENTS = 3


def _stability(x: np.ndarray, sample_rate: float, config: IdentifierConfig, context: CrossingContext,
               found: list[ModePeak]) -> None:
    """Set each mode's ``stability``: the share of :data:`STABILITY_SEGMENTS` half-length
    segments of the record in whose spectrum the mode stands above that segment's
    detection threshold (its strongest bin within the mode's pair half width plus one
    segment bin of the mode)."""
    if not found or x.size < 64:
        return
    m = x.size // 2
    starts = np.linspace(0, x.size - m, STABILITY_SEGMENTS).astype(int)
    hits = np.zeros(len(found))
    for a in starts:
        seg = compute_spectrum(x[a:a + m], sample_rate, config, context)
        if seg.frequencies.size < 3:
            continue
        db = seg.magnitude_db - seg.baseline_db
        independent = seg.duration * max(seg.frequencies[-1] - seg.frequencies[0], seg.resolution)
        thr = modes.detection_threshold_db(independent, 1.0)
        for i, p in enumerate(found):
            half = 0.5 * p.pair_mode * context.rate + seg.resolution
            sel = np.abs(seg.frequencies - p.frequency) <= half
            if sel.any() and db[sel].max() >= thr:
                hits[i] += 1
    for p, h in zip(found, hits):
        p.stability = float(h / STABILITY_SEGMENTS)

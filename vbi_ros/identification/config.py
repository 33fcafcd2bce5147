"""The identifier's configuration: its parameter schemas, :class:`IdentifierConfig` and
the :class:`CrossingContext` of one record.

:data:`IDENTIFIER_SCHEMA` describes every field of :class:`IdentifierConfig` (name, type,
default, unit, allowed range, description); the dataclass takes its defaults from it and
validates with it, so a configuration built in Python, read from a parameter file or set
on the ROS node is checked by the same rules.  Besides the analysis settings it holds what
an operator knows: the bridge's position on the road (its span), the speed when no
odometry gives it, the vehicle's frequencies and, optionally, the masses of the mass
correction.  :data:`ANALYSIS_SCHEMA` adds the nominal ``sample_rate`` (the input of
:func:`config_from_parameters`).  Entries with ``read_only=False`` only change how a
spectrum is analysed (not buffer sizes), so a running identifier may take new values; the
others are fixed at start.  No ROS notions here: the identifier node adds its transport
parameters (:mod:`vbi_ros.nodes.identifier_schema`).

Derived defaults (0 = automatic): the band [3·v/L, 0.4·fs], the floor width, the
detection threshold, the vehicle exclusion half width; :func:`crossing_context` computes
them for a record from the speed, the span and the sample rate.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Mapping, Sequence

import numpy as np

from ..params import FloatArrayParameter, Parameter, ParameterError, ParameterSchema
from . import modes
from .signals import SIGNAL_PARAMETERS, check_signal

__all__ = ["ANALYSIS_SCHEMA", "BAND_TOP_FRACTION", "IDENTIFIER_SCHEMA", "VEHICLE_EXCLUSION_DAMPING",
           "CrossingContext", "IdentifierConfig", "config_from_parameters", "crossing_context"]

#: the usable band of a sampled accelerometer ends at this fraction of the sample rate
#: (80 % of Nyquist: the passband edge of typical anti-alias filters)
BAND_TOP_FRACTION = 0.4
#: default half width of the exclusion band around a known vehicle frequency f_v, as a
#: fraction of f_v: the half-power half width ζ·f_v of the most damped road-vehicle
#: suspension (ζ ≤ 0.3); the window's main lobe (2 record bins) is added
VEHICLE_EXCLUSION_DAMPING = 0.3


WINDOW_CHOICES_HINT = ("a window name accepted by scipy.signal.get_window "
                       "(hann, hamming, blackman, blackmanharris, flattop, boxcar, ...)")


def _check_window(values: Mapping[str, Any]) -> None:
    from scipy import signal  # here: a schema import (--help) needs no scipy.signal (~1 s)

    name = values["window"]
    try:
        signal.get_window(name, 16)
    except Exception as exc:  # scipy raises ValueError / TypeError / others
        raise ParameterError("window", name, WINDOW_CHOICES_HINT,
                             f"scipy.signal.get_window refused it ({exc})") from None


def _check_band(values: Mapping[str, Any]) -> None:
    if values["f_max"] > 0 and not values["f_min"] < values["f_max"]:
        raise ParameterError("f_max", values["f_max"], f"> f_min = {values['f_min']:g} Hz (or 0 = automatic)",
                             "empty frequency band")


def _check_hop(values: Mapping[str, Any]) -> None:
    if values["hop"] > values["window_length"]:
        raise ParameterError("hop", values["hop"], f"<= window_length = {values['window_length']:g} s",
                             "hop longer than the window leaves samples unanalysed")
    if values["max_record_length"] < values["window_length"]:
        raise ParameterError("max_record_length", values["max_record_length"],
                             f">= window_length = {values['window_length']:g} s",
                             "the crossing record must hold at least one window")


def _check_bridge(values: Mapping[str, Any]) -> None:
    if not values["bridge_start"] < values["bridge_end"]:
        raise ParameterError("bridge_end", values["bridge_end"],
                             f"> bridge_start = {values['bridge_start']:g} m", "empty bridge interval")


#: The fields of :class:`IdentifierConfig`: spectrum, modes, streaming, and what the
#: operator knows about the bridge and the vehicle.  ``read_only=False`` marks what a
#: running identifier may change (it only changes how a spectrum is analysed).
_SPECTRAL_PARAMETERS = [
    Parameter("window_length", float, 3.0, "s",
              "length of the sliding analysis window", 0.0, 600.0, exclusive_minimum=True),
    Parameter("hop", float, 0.5, "s",
              "time between two sliding-window results", 0.0, 600.0, exclusive_minimum=True),
    Parameter("window", str, "hann", "1",
              "window function, any name scipy.signal.get_window accepts", read_only=False),
    Parameter("zero_padding", int, 8, "1",
              "zero padding factor: FFT length >= factor x record length", 1, 64, read_only=False),
    Parameter("max_fft_length", int, 262144, "1",
              "zero padding stops at this FFT length (long records need none; bounds "
              "time and memory)", 16, 1 << 24, read_only=False),
    Parameter("detrend", str, "linear", "1",
              "detrending before the FFT (scipy.signal.detrend); removes gravity and drift",
              choices=("none", "constant", "linear"), read_only=False),
    Parameter("whitening", int, 2, "1",
              "differences taken before the window (each tilts the spectrum +6 dB/octave; two "
              "undo the suspension's -12 dB/octave, so window leakage does not bury the high modes)",
              0, 4, read_only=False),
    Parameter("f_min", float, 0.0, "Hz",
              "lower limit of the searched band; 0 = 3 v/L, above the quasi-static passage of "
              "the vehicle (v/L from the speed and the span, else 1/record length)", 0.0, None,
              read_only=False),
    Parameter("f_max", float, 0.0, "Hz",
              "upper limit of the searched band; 0 = 0.4 x sample_rate (alias-free band of the "
              "accelerometer); clipped to the Nyquist frequency", 0.0, None, read_only=False),
    Parameter("baseline_width", float, 0.0, "Hz",
              "width of the running median of the log spectrum used as local floor; 0 = +-15 % "
              "of the frequency, at least +-10 record bins", 0.0, None, read_only=False),
    Parameter("threshold_db", float, 0.0, "dB",
              "minimum height of a candidate above the local floor; 0 = the height a random "
              "floor reaches about once per crossing (from the record length and the band)",
              0.0, None, read_only=False),
    Parameter("prominence_db", float, 10.0, "dB",
              "minimum rise of a candidate above the envelope of its neighbouring local maxima "
              "(not on the skirt of a stronger peak: window sidelobes, a mode's sidebands)",
              0.0, None, read_only=False),
    Parameter("leakage_margin_db", float, 15.0, "dB",
              "minimum height of a peak above the window leakage (sidelobe envelope) of "
              "the stronger peaks around it; rejects sidelobes", 0.0, None, read_only=False),
    Parameter("dynamic_range_db", float, 0.0, "dB",
              "ignore peaks whose amplitude is more than this below the strongest of the band: "
              "the sensor's dynamic range (e.g. 120 dB for a good structural accelerometer); "
              "0 = none (simulated, noise-free records)", 0.0, None, read_only=False),
    Parameter("max_peaks", int, 20, "1",
              "maximum number of reported modes (the most confident)", 1, 1000, read_only=False),
    Parameter("min_confidence", float, 0.55, "1",
              "identification/crossing_frequencies keeps the modes with at least this "
              "confidence (0..1; see docs/identification.md)", 0.0, 1.0, read_only=False),
    Parameter("refinement", str, "parabolic", "1",
              "sub-bin peak refinement", choices=("none", "parabolic", "jacobsen"), read_only=False),
    FloatArrayParameter("exclusion_bands", list, (), "Hz",
                        "frequency bands [lo1, hi1, lo2, hi2, ...] in which peaks are ignored",
                        0.0, None, pairs=True, read_only=False),
    FloatArrayParameter("vehicle_frequencies", list, (), "Hz",
                        "known vehicle frequencies; peaks within +- vehicle_exclusion_halfwidth are "
                        "ignored; the first is the body frequency of the mass correction",
                        0.0, None, read_only=False),
    Parameter("vehicle_exclusion_halfwidth", float, 0.0, "Hz",
              "half width of the exclusion band around each vehicle frequency f_v; "
              "0 = 0.3 f_v + 2 v/L (half-power band of a suspension damped up to 30 %, plus the "
              "window's main lobe)", 0.0, None, read_only=False),
    Parameter("bridge_start", float, 0.0, "m", "bridge entry position along the road (operator knowledge)",
              read_only=False),
    Parameter("bridge_end", float, 30.0, "m",
              "bridge exit position along the road (operator knowledge); span L = bridge_end - bridge_start",
              read_only=False),
    Parameter("vehicle_speed", float, 0.0, "m/s",
              "crossing speed when no odometry gives it (0 = unknown: v/L = 1/record length, "
              "exact when the record is one crossing)", 0.0, 200.0, read_only=False),
    Parameter("unsprung_mass", float, 0.0, "kg",
              "vehicle unsprung (axle) mass for the mass correction (operator knowledge; 0 = none)",
              0.0, None, read_only=False),
    Parameter("sprung_mass", float, 0.0, "kg",
              "vehicle sprung (body) mass for the mass correction, with the first vehicle "
              "frequency as its suspension frequency (0 = none)", 0.0, None, read_only=False),
    Parameter("suspension_damping_ratio", float, 0.0, "1",
              "suspension damping ratio of the body for the mass correction", 0.0, 10.0, read_only=False),
    Parameter("bridge_mass_per_length", float, 0.0, "kg/m",
              "bridge mass per length m̄; > 0 turns on the first-order vehicle mass correction "
              "f = f_obs / (1 - Re M(f) / (2 m̄ L))", 0.0, None, read_only=False),
    Parameter("max_record_length", float, 120.0, "s",
              "cap on the crossing record (memory bound); the most recent samples are kept",
              0.0, 3600.0, exclusive_minimum=True),
    Parameter("gap_fill_max", float, 0.05, "s",
              "stamp gaps up to this long are filled by linear interpolation; longer gaps "
              "end the crossing", 0.0, 60.0),
    Parameter("restart_jump", float, 1.0, "s",
              "a stamp jumping backwards by more than this starts a new crossing "
              "(smaller backward steps are out-of-order samples, skipped)",
              0.0, None, exclusive_minimum=True),
    Parameter("track_crossing", bool, True, "1",
              "at every hop also analyse the whole crossing record so far (false: report "
              "the window's peaks; saves CPU on long records)", read_only=False),
]

IDENTIFIER_SCHEMA = ParameterSchema(
    node_name="identifier",
    parameters=_SPECTRAL_PARAMETERS,
    checks=[_check_window, _check_band, _check_hop, _check_bridge],
)


def _check_nyquist(values: Mapping[str, Any]) -> None:
    if values["f_min"] >= 0.5 * values["sample_rate"]:
        raise ParameterError("f_min", values["f_min"],
                             f"< sample_rate / 2 = {0.5 * values['sample_rate']:g} Hz",
                             "band above the Nyquist frequency")


#: Everything a stream analysis takes: :data:`IDENTIFIER_SCHEMA` plus the sample rate (the
#: input of :func:`config_from_parameters`).
ANALYSIS_SCHEMA = ParameterSchema(node_name="identifier", parameters=[
    *IDENTIFIER_SCHEMA.parameters,
    Parameter("sample_rate", float, 1000.0, "Hz",
              "nominal sensor sample rate (stamps are checked against it)", 0.0, 1e6, exclusive_minimum=True),
    *SIGNAL_PARAMETERS,
], checks=[*IDENTIFIER_SCHEMA.checks, _check_nyquist, check_signal])


def config_from_parameters(values: Mapping[str, Any]) -> tuple["IdentifierConfig", float]:
    """``(IdentifierConfig, sample_rate)`` from resolved parameters holding (at least)
    :data:`ANALYSIS_SCHEMA`'s names."""
    config = IdentifierConfig(**{p.name: values[p.name] for p in IDENTIFIER_SCHEMA})
    return config, float(values["sample_rate"])


#: schema defaults, the single source of IdentifierConfig's field defaults
_DEFAULT = {p.name: p.default for p in IDENTIFIER_SCHEMA}


@dataclass(frozen=True)
class IdentifierConfig:
    """Identifier settings, validated by :data:`IDENTIFIER_SCHEMA`, which documents each
    field (unit, range) and gives its default.

    Build with ``IdentifierConfig(**kw)`` (validated) or :meth:`from_mapping`.
    """

    window_length: float = _DEFAULT["window_length"]
    hop: float = _DEFAULT["hop"]
    window: str = _DEFAULT["window"]
    zero_padding: int = _DEFAULT["zero_padding"]
    max_fft_length: int = _DEFAULT["max_fft_length"]
    detrend: str = _DEFAULT["detrend"]
    whitening: int = _DEFAULT["whitening"]
    f_min: float = _DEFAULT["f_min"]
    f_max: float = _DEFAULT["f_max"]
    baseline_width: float = _DEFAULT["baseline_width"]
    threshold_db: float = _DEFAULT["threshold_db"]
    prominence_db: float = _DEFAULT["prominence_db"]
    leakage_margin_db: float = _DEFAULT["leakage_margin_db"]
    dynamic_range_db: float = _DEFAULT["dynamic_range_db"]
    max_peaks: int = _DEFAULT["max_peaks"]
    min_confidence: float = _DEFAULT["min_confidence"]
    refinement: str = _DEFAULT["refinement"]
    exclusion_bands: tuple = _DEFAULT["exclusion_bands"]
    vehicle_frequencies: tuple = _DEFAULT["vehicle_frequencies"]
    vehicle_exclusion_halfwidth: float = _DEFAULT["vehicle_exclusion_halfwidth"]
    bridge_start: float = _DEFAULT["bridge_start"]
    bridge_end: float = _DEFAULT["bridge_end"]
    vehicle_speed: float = _DEFAULT["vehicle_speed"]
    unsprung_mass: float = _DEFAULT["unsprung_mass"]
    sprung_mass: float = _DEFAULT["sprung_mass"]
    suspension_damping_ratio: float = _DEFAULT["suspension_damping_ratio"]
    bridge_mass_per_length: float = _DEFAULT["bridge_mass_per_length"]
    max_record_length: float = _DEFAULT["max_record_length"]
    gap_fill_max: float = _DEFAULT["gap_fill_max"]
    restart_jump: float = _DEFAULT["restart_jump"]
    track_crossing: bool = _DEFAULT["track_crossing"]

    def __post_init__(self) -> None:
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        bands = values["exclusion_bands"]
        # accept [[lo, hi], ...] as well as the flat ROS form [lo, hi, ...]
        if len(bands) and all(isinstance(b, (list, tuple, np.ndarray)) for b in bands):
            values["exclusion_bands"] = [float(x) for b in bands for x in b]
        resolved = IDENTIFIER_SCHEMA.resolve(values, lenient=True)
        for name, value in resolved.items():
            object.__setattr__(self, name, value)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], *, lenient: bool = False) -> "IdentifierConfig":
        """From a flat ``{name: value}`` mapping (e.g. ROS parameters); unknown names refused."""
        resolved = IDENTIFIER_SCHEMA.resolve(values, lenient=lenient)
        return cls(**resolved)

    @property
    def span(self) -> float:
        """L = bridge_end − bridge_start (m)."""
        return self.bridge_end - self.bridge_start

    @property
    def bands(self) -> list[tuple[float, float]]:
        """The user's exclusion bands as (lo, hi) pairs (the vehicle's are added per
        crossing, :meth:`CrossingContext.exclusions`)."""
        b = self.exclusion_bands
        return [(b[i], b[i + 1]) for i in range(0, len(b), 2)]

    @property
    def mass_correction(self) -> bool:
        """Whether the first-order vehicle mass correction is on."""
        return self.bridge_mass_per_length > 0 and (self.unsprung_mass > 0 or self.sprung_mass > 0)

    def with_exclusions(self, centres: Sequence[float], half_width: float) -> "IdentifierConfig":
        """A copy with ``[c - half_width, c + half_width]`` added to the exclusion bands."""
        extra = []
        for c in centres:
            extra += [max(0.0, c - half_width), c + half_width]
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        values["exclusion_bands"] = tuple(self.exclusion_bands) + tuple(extra)
        return IdentifierConfig(**values)


@dataclass(frozen=True)
class CrossingContext:
    """What the analysis of one record knows beyond its samples.

    ``rate`` = v/L (Hz): the crossing rate that scales every pattern of a mode;
    ``speed`` (m/s) and ``speed_source`` (``"odometry"``, ``"parameter"`` or ``"record"``:
    unknown speed, v/L taken as 1/duration, exact when the record is the crossing);
    ``span`` L (m); ``f_low``/``f_high`` the band modes are reported in (Hz);
    ``f_analysed`` (Hz) ≥ ``f_high``: the spectrum is analysed up to here, so that a mode
    just above the band still absorbs the part of its pattern that falls inside (the
    Nyquist frequency, or f_high plus the merge width there); ``resolution`` 1/duration."""

    rate: float
    speed: float
    speed_source: str
    span: float
    f_low: float
    f_high: float
    resolution: float
    duration: float
    f_analysed: float = math.nan

    def exclusions(self, config: IdentifierConfig) -> list[tuple[float, float]]:
        """The user's bands plus [f_v − w, f_v + w] for each known vehicle frequency."""
        out = list(config.bands)
        for fv in config.vehicle_frequencies:
            w = config.vehicle_exclusion_halfwidth
            if w <= 0:
                w = VEHICLE_EXCLUSION_DAMPING * fv + 2.0 * self.rate
            out.append((max(0.0, fv - w), fv + w))
        return out


def crossing_context(config: IdentifierConfig, duration: float, sample_rate: float,
                     speed: float = math.nan) -> CrossingContext:
    """The :class:`CrossingContext` of a record of ``duration`` s: ``speed`` (m/s, e.g.
    the odometry's mean twist.linear.x over the crossing) when finite and positive, else
    ``config.vehicle_speed`` when positive, else unknown."""
    span = config.span
    if math.isfinite(speed) and speed > 0:
        source = "odometry"
    elif config.vehicle_speed > 0:
        speed, source = config.vehicle_speed, "parameter"
    else:
        speed, source = math.nan, "record"
    rate = modes.crossing_rate(speed, span)
    if not math.isfinite(rate):
        rate, source = 1.0 / duration, "record"
    f_low = config.f_min if config.f_min > 0 else modes.QUASI_STATIC_BINS * rate
    f_high = config.f_max if config.f_max > 0 else BAND_TOP_FRACTION * sample_rate
    f_high = min(f_high, 0.5 * sample_rate)
    margin = modes.merge_halfwidth(f_high, rate, f_low, 1.0 / duration)
    f_analysed = min(0.5 * sample_rate, f_high + margin)
    return CrossingContext(rate, speed, source, span, f_low, f_high, 1.0 / duration, duration, f_analysed)

"""Bridge-frequency identification from a vehicle's vertical acceleration (pure
numpy/scipy, no ROS).

The vehicle body's vertical acceleration, recorded while the vehicle crosses a bridge,
contains (docs/physics.md §7) the heavily damped vehicle frequency, the quasi-static
passage and the driving frequency v/L, each bridge mode ``n`` as a pair ``f_n ± n·v/(2L)``
with sidebands at multiples of ``n·v/L``, and the road.  This package finds the bridge's
modes from that signal and what an operator knows (the span, the speed, the vehicle):
a sliding FFT over the crossing, whitened, compared with a running-median floor; peaks
refined below the bin, the halves of each pair found and centred, sidebands merged, each
mode given a confidence (details in :mod:`.spectrum` and :mod:`.modes`; derivations and
the study that chose the thresholds in docs/identification.md).

Modules
    :mod:`.config`: :class:`IdentifierConfig` and its parameter schemas
    (:data:`IDENTIFIER_SCHEMA`, :data:`ANALYSIS_SCHEMA`, :func:`config_from_parameters`),
    the :class:`CrossingContext` of a record (:func:`crossing_context`).
    :mod:`.modes`: the physics of a mode seen from a crossing vehicle: pair offsets, floor,
    detection threshold, pair partner, merge width, confidence, vehicle mass correction.
    :mod:`.spectrum`: spectrum and modes of one record (:func:`compute_spectrum`,
    :func:`find_spectral_peaks`, :func:`analyse_crossing`, :func:`analyse_record`).
    :mod:`.streaming`: :class:`SlidingIdentifier`, which feeds a stream through them
    hop by hop and crossing by crossing.
    :mod:`.signals`: the signal analysed (``signal``: body, contact, residual) and its
    construction from the vehicle's IMUs (:class:`SignalBuilder`, :func:`derived_signal`)
    with what the operator knows of the vehicle (:class:`VehicleKnowledge`).

Every public name is importable from this package (its submodule is imported then).
"""
from __future__ import annotations

import importlib

#: public name -> the submodule that defines it; imported on first use (PEP 562), so
#: that the parameter schemas (``.config``, what ``identifier --help`` and ``vbi-scan``'s
#: checks need) come without scipy.signal, whose import is ~1 s of a process's start
_HOMES = {
    "config": ("ANALYSIS_SCHEMA", "IDENTIFIER_SCHEMA", "CrossingContext", "IdentifierConfig",
               "config_from_parameters", "crossing_context"),
    "modes": ("ModePeak",),
    "signals": ("ODOMETRY_REACH", "OdometryGate", "SIGNALS", "SignalBuilder", "VehicleKnowledge", "derived_signal",
                "position_offset"),
    "spectrum": ("Peak", "Spectrum", "analyse_crossing", "analyse_record", "compute_spectrum",
                 "find_spectral_peaks"),
    "streaming": ("CrossingEstimate", "HopResult", "SlidingIdentifier", "StreamStats"),
}
_HOME = {name: module for module, names in _HOMES.items() for name in names}


def __getattr__(name: str):
    module = _HOME.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_HOME))


__all__ = list(_HOME)

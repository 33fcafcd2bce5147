"""The accelerometer's anti-alias stage: what a sampled sensor reports of a signal that
holds content above its Nyquist frequency.

A stepper with ``substeps`` n > 1 integrates at n·fs (fs = 1/Δt, the sensor rate) and the
integrator's output holds content up to n·fs/2: the bridge's higher modes, which the
Newmark step maps below its own Nyquist frequency.  Sampled point-wise at fs, everything
between fs/2 and n·fs/2 folds into [0, fs/2] (a mode at f appears at |f − k·fs|): lines
that are neither bridge nor vehicle frequencies.  A real accelerometer chain removes them
before the sampler.  ``VbiStepper(sensor_sampling="filtered")`` does the same: every
internal step's accelerometer values (at n·fs) go through the low-pass of
:func:`anti_alias_sos`, and each sensor sample reports the filter's output at its instant
(the compiled kernel filters inside its step loop, :class:`~vbi_ros.physics._fast.SensorFilter`).

The low-pass is an elliptic (Cauer) filter at the integrator's rate: passband to
``PASSBAND_EDGE``·fs (0.4 fs, where the identifier's default band ends) with at most
``PASSBAND_RIPPLE_DB`` of ripple, stopband from ``STOPBAND_EDGE``·fs (0.6 fs: content there
folds to 0.4 fs, the band's edge) attenuated by ``STOPBAND_ATTENUATION_DB`` (120 dB, the
spurious-free range of a 24-bit acquisition).  It is causal, like the sensor's: at low
frequencies the output lags the acceleration by the filter's group delay (about 2.8 ms
at fs = 1 kHz, :func:`group_delay`); frequencies are unchanged, amplitudes in the band
within the ripple.  A two-axle body's gyro (``pitch_rate``) goes through the same filter
(:func:`sensor_fields`).  Channels that are not IMU readings (positions, velocities,
forces, the bridge's midspan truth) are reported at the sample instant, unfiltered.

With one sub-step there is nothing above fs/2 to remove (the integrator's own rate is
the sensor's), and no filter is applied.
"""
from __future__ import annotations

import functools
import json
import sys
from pathlib import Path

import numpy as np

__all__ = ["anti_alias_sos", "anti_alias_steady_state", "design", "group_delay", "accelerometer_fields",
           "sensor_fields", "PASSBAND_EDGE", "STOPBAND_EDGE", "PASSBAND_RIPPLE_DB", "STOPBAND_ATTENUATION_DB",
           "DESIGN_TABLE", "DESIGN_TABLE_MAX"]

#: passband edge, in units of the sensor rate fs
PASSBAND_EDGE = 0.4
#: stopband edge, in units of fs: content above folds to below fs − 0.6 fs = 0.4 fs
STOPBAND_EDGE = 0.6
#: largest passband ripple, dB
PASSBAND_RIPPLE_DB = 0.01
#: least stopband attenuation, dB
STOPBAND_ATTENUATION_DB = 120.0
#: the designs for 2 … DESIGN_TABLE_MAX sub-steps, kept in the package (``design`` of each,
#: written by ``python -m vbi_ros.physics.sensor``; test_sensor.py checks the file against
#: scipy and these constants): importing scipy.signal costs ~0.5 s of a process's start
DESIGN_TABLE = "anti_alias_designs.json"
DESIGN_TABLE_MAX = 64


def anti_alias_sos(sample_rate: float, substeps: int) -> np.ndarray:
    """Second-order sections of the anti-alias low-pass for a sensor at ``sample_rate``
    (Hz) fed at ``substeps``·``sample_rate`` (module docstring).  ``substeps`` >= 2.
    The design depends on ``substeps`` only (edges in units of the sensor rate); a new
    array each call."""
    return _design(substeps)[0].copy()


def anti_alias_steady_state(sample_rate: float, substeps: int) -> np.ndarray:
    """The sections' state (sections, 2) after a unit input held forever
    (``scipy.signal.sosfilt_zi`` of :func:`anti_alias_sos`); a new array each call."""
    return _design(substeps)[1].copy()


def design(substeps: int) -> tuple[np.ndarray, np.ndarray]:
    """(sos, steady state) of the anti-alias low-pass for ``substeps`` >= 2, designed now
    (``scipy.signal.iirdesign``, elliptic; rates in units of the sensor rate)."""
    from scipy import signal

    sos = signal.iirdesign(PASSBAND_EDGE, STOPBAND_EDGE, PASSBAND_RIPPLE_DB, STOPBAND_ATTENUATION_DB,
                           ftype="ellip", output="sos", fs=float(substeps))
    return sos, signal.sosfilt_zi(sos)


@functools.lru_cache(maxsize=64)
def _design(substeps: int) -> tuple[np.ndarray, np.ndarray]:
    substeps = int(substeps)
    if substeps < 2:
        raise ValueError("the anti-alias filter needs at least 2 sub-steps per sample")
    kept = _table().get(str(substeps))
    if kept is not None:
        return np.array(kept["sos"], dtype=float), np.array(kept["zi"], dtype=float)
    return design(substeps)


@functools.lru_cache(maxsize=1)
def _table() -> dict:
    """The kept designs by sub-step count (empty if the file is missing)."""
    try:
        text = Path(__file__).with_name(DESIGN_TABLE).read_text(encoding="utf-8")
    except OSError:
        return {}
    return json.loads(text)["designs"]


def write_design_table(path) -> None:
    """Write the design table (:data:`DESIGN_TABLE`) to ``path``: the specification and,
    per sub-step count, the sections and steady state (floats as their shortest repr)."""
    spec = dict(passband_edge=PASSBAND_EDGE, stopband_edge=STOPBAND_EDGE, passband_ripple_db=PASSBAND_RIPPLE_DB,
                stopband_attenuation_db=STOPBAND_ATTENUATION_DB)
    lines = []
    for n in range(2, DESIGN_TABLE_MAX + 1):
        sos, zi = design(n)
        lines.append(f'"{n}": ' + json.dumps({"sos": sos.tolist(), "zi": zi.tolist()}))
    with open(path, "w", encoding="utf-8") as f:       # one line per design
        f.write('{"specification": ' + json.dumps(spec) + ',\n"designs": {\n' + ",\n".join(lines) + "}}\n")


def group_delay(sample_rate: float, substeps: int, frequency: float) -> float:
    """Group delay (s) of :func:`anti_alias_sos` at ``frequency`` (Hz), summed over its
    sections (each section's own response, numerically safe at high sub-step counts)."""
    from scipy import signal

    sos = anti_alias_sos(sample_rate, substeps)
    rate = substeps * float(sample_rate)
    total = 0.0
    for sec in sos:
        _, gd = signal.group_delay((sec[:3], sec[3:]), w=[frequency], fs=rate)
        total += float(gd[0])
    return total / rate


def sensor_fields(names) -> tuple[str, ...]:
    """The channels a sensor chain filters: the accelerometers (:func:`accelerometer_fields`)
    and the two-axle body's gyro (``pitch_rate``), so that every IMU channel carries the
    same filter (the contact signal combines them)."""
    return accelerometer_fields(names) + tuple(n for n in names if n == "pitch_rate")


def accelerometer_fields(names) -> tuple[str, ...]:
    """The sensor channels among sample field ``names``: the vehicle's accelerations
    (``*_acc`` except the bridge's ``bridge_*`` truth)."""
    return tuple(n for n in names if n.endswith("_acc") and not n.startswith("bridge_"))


if __name__ == "__main__":  # pragma: no cover - regenerates the kept designs
    from pathlib import Path

    target = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).with_name(DESIGN_TABLE)
    write_design_table(target)
    print(f"wrote {target}")

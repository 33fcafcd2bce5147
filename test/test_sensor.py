"""The accelerometer's anti-alias stage (``imu.sampling: filtered``, physics/sensor.py).

References: the filter's specification (flat to 0.4 fs, 120 dB down from 0.6 fs) checked
on pure tones; the modal ODE reference of a crossing (DOP853, no Newmark) sampled at the
integrator's rate and passed through the specified filter; the bridge's analytic
frequencies (mapped by Newmark's known period error) for what the identifier may find.
"""
import math

import numpy as np
import pytest
from scipy import signal

from references import PAPER_BRIDGE, modal_reference
from vbi_ros.params import ParameterError, load_parameter_file
from vbi_ros.physics.sensor import (
    PASSBAND_EDGE,
    STOPBAND_ATTENUATION_DB,
    STOPBAND_EDGE,
    anti_alias_sos,
    group_delay,
)
from vbi_ros.scenario import BRIDGE_SIM_SCHEMA, stepper_from_params

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]
PAPER = ROOT / "config" / "paper.yaml"


@pytest.mark.parametrize("substeps", [2, 4, 16])
def test_filter_meets_its_specification_on_tones(substeps):
    """A tone in the band passes within 0.02 dB; a tone between 0.6 fs and the
    integrator's Nyquist frequency, which a sampler folds into the band, comes out 120 dB
    down (steady state, measured by least squares on the filtered record)."""
    fs = 1000.0
    rate = substeps * fs
    sos = anti_alias_sos(fs, substeps)
    t = np.arange(int(2.0 * rate)) / rate
    tail = t > 1.0                                     # after the transient

    def gain_db(f):
        y = signal.sosfilt(sos, np.sin(2 * np.pi * f * t))[tail]
        basis = np.column_stack([np.sin(2 * np.pi * f * t[tail]), np.cos(2 * np.pi * f * t[tail])])
        coef = np.linalg.lstsq(basis, y, rcond=None)[0]
        return 20 * math.log10(max(math.hypot(*coef), 1e-300))

    for f in (5.0, 0.25 * fs, 0.9 * PASSBAND_EDGE * fs, PASSBAND_EDGE * fs):
        assert abs(gain_db(f)) < 0.02, f
    for f in np.linspace(STOPBAND_EDGE * fs, 0.499 * rate, 5):
        assert gain_db(f) < -STOPBAND_ATTENUATION_DB + 0.5, f
    assert 1e-3 < group_delay(fs, substeps, 10.0) < 5e-3


def test_kept_designs_are_scipys():
    """The designs kept in the package (physics/anti_alias_designs.json) are scipy's
    design of today's specification for every sub-step count they hold, and a filtered
    run reads them without importing scipy.signal (0.5 s of a process's start)."""
    import json
    import subprocess
    import sys

    from vbi_ros.physics import sensor

    kept = json.loads((ROOT / "vbi_ros" / "physics" / sensor.DESIGN_TABLE).read_text())
    assert kept["specification"] == dict(passband_edge=PASSBAND_EDGE, stopband_edge=STOPBAND_EDGE,
                                         passband_ripple_db=sensor.PASSBAND_RIPPLE_DB,
                                         stopband_attenuation_db=STOPBAND_ATTENUATION_DB)
    assert sorted(map(int, kept["designs"])) == list(range(2, sensor.DESIGN_TABLE_MAX + 1))
    for n, entry in kept["designs"].items():
        sos, zi = sensor.design(int(n))
        np.testing.assert_allclose(entry["sos"], sos, rtol=1e-9, atol=1e-15, err_msg=n)
        np.testing.assert_allclose(entry["zi"], zi, rtol=1e-9, atol=1e-15, err_msg=n)
    np.testing.assert_array_equal(anti_alias_sos(1000.0, 4), kept["designs"]["4"]["sos"])
    np.testing.assert_allclose(anti_alias_sos(1000.0, 80), sensor.design(80)[0])   # beyond the table
    code = ("import sys; from pathlib import Path; from vbi_ros.params import load_parameter_file; "
            "from vbi_ros.scenario import BRIDGE_SIM_SCHEMA, stepper_from_params; "
            "p = load_parameter_file(Path('config/paper.yaml'), BRIDGE_SIM_SCHEMA, ['simulation.duration=0.01']); "
            "assert p['imu.sampling'] == 'filtered' and p['solver.substeps'] > 1; stepper_from_params(p).run(); "
            "print('scipy.signal' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.strip() == "False", out.stderr[-2000:]


def _params(*more):
    return load_parameter_file(PAPER, BRIDGE_SIM_SCHEMA, ["road.profile=smooth", "bridge.damping_ratio=0.0",
                                                          *more])


def test_filtered_crossing_matches_the_filtered_modal_reference():
    """The paper's crossing (smooth road, 4 sub-steps, the modal bridge of 12 modes): the
    body acceleration reported through the filter equals the modal ODE reference's body
    acceleration, evaluated at the integrator's 4 kHz, put through the specified filter
    (steady state at the first value) and taken every 4th, within 2 % of its peak (the 4
    sub-steps' Newmark error: point samples against the unfiltered reference are 1.54 % off
    at their worst sample, 0.95 % with 8 sub-steps; the filter adds nothing measurable);
    displacements are the point values."""
    p = _params("imu.sampling=filtered", "bridge.model=modal", "bridge.modes=12", "vehicle.model=two_mass",
                "vehicle.wheel_radius=0.0")
    r = stepper_from_params(p).run()
    n, dt = p["solver.substeps"], p["solver.time_step"]
    t_fine = np.arange((r["t"].size - 1) * n + 1) * dt / n
    vehicle = dict(sprung_mass=p["vehicle.sprung_mass"], unsprung_mass=p["vehicle.unsprung_mass"],
                   suspension_stiffness=p["vehicle.suspension_stiffness"],
                   damping_ratio=p["vehicle.damping_ratio"], speed=p["vehicle.speed"])
    beam = dict(PAPER_BRIDGE)
    ref = modal_reference(t_fine, beam, vehicle, modes=12)
    sos = anti_alias_sos(1.0 / dt, n)
    zi = signal.sosfilt_zi(sos) * ref["body_acc"][0]
    expected = signal.sosfilt(sos, ref["body_acc"], zi=zi)[0][::n]
    err = np.abs(r["body_acc"] - expected).max() / np.abs(expected).max()
    assert err < 0.02, f"{err:.2%}"
    assert np.abs(r["body_disp"] - ref["body_disp"][::n]).max() < 0.01 * np.abs(ref["body_disp"]).max()


def test_streaming_and_whole_run_report_the_same_samples():
    """advance() sample by sample (the node) and run() (vbi-simulate) give the same values;
    with one sub-step ``filtered`` is the point output itself."""
    p = _params("imu.sampling=filtered", "vehicle.speed=15.0")
    st = stepper_from_params(p)
    whole = st.run()
    st.reset()
    rows = []
    while (s := st.advance()) is not None:
        rows.append((s.t, s.body_acc, s.axle_acc, s.body_disp))
    rows = np.array(rows)
    assert rows.shape[0] == whole["t"].size == st.n_samples
    for i, name in enumerate(("t", "body_acc", "axle_acc", "body_disp")):
        np.testing.assert_allclose(rows[:, i], whole[name], rtol=0, atol=1e-12 * max(1.0, np.abs(whole[name]).max()))
    # advance() integrates blocks ahead: mixed with run(max_samples) nothing is lost or repeated
    st.reset()
    mixed = [st.advance().body_acc for _ in range(3)]
    mixed += list(st.run(max_samples=5)["body_acc"])
    mixed += [st.advance().body_acc for _ in range(70)]
    assert not st.finished
    mixed += list(st.run()["body_acc"])
    assert st.finished and st.advance() is None
    np.testing.assert_array_equal(mixed, whole["body_acc"])
    one = stepper_from_params(_params("imu.sampling=filtered", "solver.substeps=1", "vehicle.speed=15.0")).run()
    point = stepper_from_params(_params("imu.sampling=point", "solver.substeps=1", "vehicle.speed=15.0")).run()
    np.testing.assert_array_equal(one["body_acc"], point["body_acc"])


@pytest.mark.parametrize("config, duration, method", [("paper.yaml", 1.5, "fast"), ("two_axle.yaml", 1.0, "fast"),
                                                      ("paper.yaml", 0.15, "banded"), ("two_axle.yaml", 0.1, "dense")])
def test_filtered_samples_are_the_fine_record_through_scipy(config, duration, method):
    """The filter runs inside the step loop (compiled kernel, or after each numpy step);
    the reference is the same crossing point-sampled at the integrator's rate (one
    sub-step of Δt/n) put through ``scipy.signal.sosfilt`` from steady state at the first
    value and taken every n-th sample: every output field within round-off, the gyro and
    every accelerometer of a two-axle vehicle included."""
    from vbi_ros.physics.sensor import sensor_fields

    p = load_parameter_file(ROOT / "config" / config, BRIDGE_SIM_SCHEMA, [f"simulation.duration={duration}",
                                                                          "imu.sampling=filtered"])
    n, dt = p["solver.substeps"], p["solver.time_step"]
    assert n > 1
    got = stepper_from_params(p, method=method).run()
    fine = stepper_from_params({**p, "imu.sampling": "point", "solver.substeps": 1, "solver.time_step": dt / n},
                               method=method).run()
    sos = anti_alias_sos(1.0 / dt, n)
    fields = sensor_fields(fine)
    assert {"body_acc", "axle_acc", "contact_acc"} <= set(fields)
    for name, series in fine.items():
        expected = series[::n]
        if name in fields:
            expected = signal.sosfilt(sos, series, zi=signal.sosfilt_zi(sos) * series[0])[0][::n]
            if np.any(series != 0.0):            # (a single axle's pitch channels are zero)
                assert np.abs(expected - series[::n]).max() > 1e-6 * np.abs(expected).max(), name   # it filters
        scale = max(1.0, float(np.abs(expected).max())) if expected.dtype != bool else 1.0
        np.testing.assert_allclose(got[name], expected, rtol=0, atol=1e-12 * scale, err_msg=name)


@pytest.mark.parametrize("model", ["fe", "modal"])
def test_no_folded_modes_reach_the_identifier(model):
    """A 20 m span (f_1 = 5.86 Hz) at 8 m/s, smooth road, undamped, 16 sub-steps: with
    point sampling the modes above 500 Hz fold into the band and the identifier reports
    them as confident peaks (this check can fail); through the filter every confident
    peak is within 1 % of a bridge mode (the analytic n² f_1)."""
    from vbi_ros.identification import SlidingIdentifier, config_from_parameters
    from vbi_ros.nodes.identifier_schema import IDENTIFIER_NODE_SCHEMA

    span, speed, f1 = 20.0, 8.0, 5.857
    ei = (f1 * 2 * span**2 / math.pi) ** 2 * 1000.0
    base = ["road.profile=smooth", "bridge.damping_ratio=0.0", f"bridge.length={span}",
            f"bridge.elastic_modulus={ei / 0.175!r}", f"vehicle.speed={speed}", f"bridge.model={model}",
            "bridge.elements=0", "solver.substeps=16"]
    ident_values = load_parameter_file(PAPER, IDENTIFIER_NODE_SCHEMA)
    ident_values.update(bridge_end=ident_values["bridge_start"] + span, vehicle_speed=speed)
    modes = f1 * np.arange(1, 12) ** 2

    def strays(sampling):
        p = load_parameter_file(PAPER, BRIDGE_SIM_SCHEMA, [*base, f"imu.sampling={sampling}"])
        r = stepper_from_params(p).run()
        on = (r["x_center"] >= ident_values["bridge_start"]) & (r["x_center"] <= ident_values["bridge_end"])
        config, rate = config_from_parameters(IDENTIFIER_NODE_SCHEMA.resolve(ident_values))
        ident = SlidingIdentifier(config, rate)
        ident.observe_speed(speed)
        ident.push_block(r["t"][on], r["body_acc"][on] + p["gravity"])
        found = [pk.frequency for pk in ident.end_crossing().confident_peaks]
        return found, [f for f in found if np.min(np.abs(modes / f - 1)) > 0.01]

    found, bad = strays("point")
    assert len(bad) >= 2, found
    found, bad = strays("filtered")
    assert bad == [] and len(found) >= 5, found


def test_unknown_sampling_is_refused():
    with pytest.raises(ParameterError) as err:
        _params("imu.sampling=brickwall")
    assert err.value.name == "imu.sampling" and "filtered" in str(err.value)

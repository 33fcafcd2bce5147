"""Coupled vehicle-bridge integration against an independent solution.

Reference: the bridge in modal coordinates (analytic modes sin(nπx/L), 12 modes) plus the
vehicle, integrated by scipy's DOP853 at rtol 1e-9.  Same physics (Eqs. 22.1-22.5 with
point contact), different discretisation in space (modes vs. finite elements) and time
(adaptive Runge-Kutta vs. Newmark), so agreement checks the FE assembly, the coupling
terms (2v m_u N N'^T, v² m_u N N''^T, the road input) and the banded solver together.
"""
import numpy as np
import pytest

from references import PAPER_BRIDGE, SineProfile, modal_reference
from vbi_ros.physics.beam import Bridge
from vbi_ros.physics.road import SmoothRoad as Flat
from vbi_ros.physics.vbi import VbiStepper
from vbi_ros.physics.vehicle import Vehicle

#: (model, ζ, road): None is the smooth road (the simulator's SmoothRoad, the reference's own)
CASES = [
    ("sprung_mass", 0.0, None),
    ("sprung_mass", 0.2, SineProfile(0.001, 2.0)),
    ("two_mass", 0.0, None),
    ("two_mass", 0.2, SineProfile(0.001, 2.0)),
]


_REFERENCES: dict = {}      # (model, ζ, road) -> (t, reference): one DOP853 solve (12-20 s) for both bridges


def _reference(t, model, zeta, road) -> dict:
    """:func:`modal_reference` of a case at ``t``, solved once for the FE and the modal bridge."""
    key = (model, zeta, id(road))
    if key not in _REFERENCES or not np.array_equal(_REFERENCES[key][0], t):
        # the single sprung mass has no axle: its unsprung_mass is ignored
        axle = 0.0 if model == "sprung_mass" else 150.0
        _REFERENCES[key] = t, modal_reference(t, PAPER_BRIDGE, dict(sprung_mass=1500.0, unsprung_mass=axle,
                                                                   suspension_stiffness=170e3, damping_ratio=zeta,
                                                                   speed=5.0), road)
    return _REFERENCES[key][1]


@pytest.mark.parametrize("bridge_model", ["fe", "modal"])
@pytest.mark.parametrize("model,zeta,road", CASES, ids=lambda c: "SmoothRoad" if c is None else
                         str(c) if isinstance(c, (str, float)) else type(c).__name__)
def test_coupled_matches_modal_solve_ivp(model, zeta, road, bridge_model):
    """Midspan deflection, body displacement and body acceleration over the crossing agree
    with the modal reference within 1 % of each signal's peak (4 sub-steps): the paper's
    40-element FE bridge, and the modal bridge with the reference's 12 modes (Newmark and
    the stepper's coupling against DOP853 on the same modes)."""
    from vbi_ros.physics.modal import ModalBridge

    beam = {k: v for k, v in PAPER_BRIDGE.items() if k != "elements"}
    bridge = Bridge(**PAPER_BRIDGE) if bridge_model == "fe" else ModalBridge(**beam, modes=12)
    veh = Vehicle(model, 1500.0, 150.0, 170e3, zeta, 0.0, 5.0, 0.0)
    st = VbiStepper(bridge, veh, Flat() if road is None else road, time_step=1e-3, substeps=4)
    r = st.run()
    t = r["t"][::10]
    reference = _reference(t, model, zeta, road)
    for name in ("bridge_mid_disp", "body_disp", "body_acc"):
        ref = reference[name]
        got = r[name][::10]
        err = np.abs(got - ref).max() / np.abs(ref).max()
        assert err < 0.01, f"{name}: max error {err:.2%} of peak"


@pytest.mark.parametrize("interpolation,substeps", [("linear", 1), ("cubic", 4)])
def test_point_contact_on_a_measured_file_road_feels_the_profile_curvature(tmp_path, interpolation, substeps):
    """Closed form: on a (practically) rigid bridge the point-contact axle follows the road,
    q_u(t) = r(vt), so its acceleration is v² r''(vt) = -A k² v² sin(kvt).  A 1 mm, 2 m
    sine written to a CSV every 5 mm must give that within 1 %.  Linear interpolation
    makes the file a polyline (r'' = 0 between points, Dirac masses at them): with the
    path sampled at the file's spacing (5 m/s × 1 ms = 5 mm) the differenced r'' carries
    each kink's impulse; the cubic spline is smooth at any path spacing."""
    from vbi_ros.physics.road import FileRoad

    amplitude, wavelength, speed = 0.001, 2.0, 5.0
    k = 2 * np.pi / wavelength
    x = np.arange(-200, 6401) * 0.005
    csv = tmp_path / "sine.csv"
    csv.write_text("".join(f"{a!r},{b!r}\n" for a, b in zip(x.tolist(), (amplitude * np.sin(k * x)).tolist())))
    rigid = Bridge(**{**PAPER_BRIDGE, "elastic_modulus": PAPER_BRIDGE["elastic_modulus"] * 1e6})
    veh = Vehicle("two_mass", 1500.0, 150.0, 170e3, 0.2, 0.0, speed, 0.0)
    r = VbiStepper(rigid, veh, FileRoad(csv, kind=interpolation), time_step=1e-3, substeps=substeps).run()
    assert np.abs(r["bridge_mid_disp"]).max() < 1e-8                 # rigid indeed
    expected = -amplitude * k * k * speed**2 * np.sin(k * speed * r["t"])
    err = np.abs(r["axle_acc"] - expected).max() / np.abs(expected).max()
    assert err < 0.01, f"axle acceleration off by {err:.2%} of v² r'' peak"
    np.testing.assert_allclose(r["axle_disp"] - r["axle_disp"][0],
                               amplitude * np.sin(k * speed * r["t"]), atol=1e-3 * amplitude)


@pytest.mark.parametrize("road_hz", [40.0, 950.0])
def test_averaging_accelerometer_matches_the_closed_form_mean(road_hz):
    """Closed form on a (practically) rigid bridge: the point-contact axle follows a sine
    road of temporal frequency f = v/λ, q̈_u = -a sin(2πft) with a = A k² v².  A point
    sample reads exactly that (above Nyquist, f = 950 Hz at 1 kHz, it aliases to 50 Hz at
    full amplitude); the period mean (``sensor_sampling="average"``) reads
    -a sinc(fΔt) sin(2πf(t - Δt/2)): 0.997 a at 40 Hz, 0.052 a at 950 Hz (-25.6 dB)."""
    from vbi_ros.physics.road import SineRoad

    speed, dt = 5.0, 1e-3
    wavelength = speed / road_hz
    k = 2 * np.pi / wavelength
    amplitude = 1e-6
    a = amplitude * k * k * speed**2
    rigid = Bridge(**{**PAPER_BRIDGE, "elastic_modulus": PAPER_BRIDGE["elastic_modulus"] * 1e6})
    veh = Vehicle("two_mass", 1500.0, 150.0, 170e3, 0.2, 0.0, speed, 0.0)
    road = SineRoad(amplitude, wavelength)
    kw = dict(time_step=dt, substeps=4, duration=0.5)
    point = VbiStepper(rigid, veh, road, sensor_sampling="point", **kw).run()
    mean = VbiStepper(rigid, veh, road, sensor_sampling="average", **kw).run()
    t = point["t"]
    w = 2 * np.pi * road_hz
    np.testing.assert_allclose(point["axle_acc"], -a * np.sin(w * t), atol=1e-3 * a)
    expected = -a * np.sinc(road_hz * dt) * np.sin(w * (t - dt / 2))
    np.testing.assert_allclose(mean["axle_acc"][1:], expected[1:], atol=1e-3 * a)
    assert mean["axle_acc"][0] == point["axle_acc"][0]          # t = 0: a point value
    # the body (a 1.7 Hz suspension) is the same either way to its own period mean
    np.testing.assert_allclose(mean["body_vel"], point["body_vel"], atol=1e-12)


@pytest.mark.parametrize("bridge_model", ["fe", "modal"])
def test_banded_solver_equals_dense_paper_matrices(bridge_model):
    """The banded Sherman-Morrison step solves exactly the paper's matrix form
    (Eqs. 22.6-22.10 assembled densely), for the wheel model with Δx terms on a rough road;
    FE (Rayleigh damping) and modal bridges (per-mode damping, damaged mode shapes)."""
    from vbi_ros.physics.bridge import DamageZone
    from vbi_ros.physics.modal import ModalBridge
    from vbi_ros.physics.road import Iso8608Road

    if bridge_model == "fe":
        bridge = Bridge(**{**PAPER_BRIDGE, "elements": 10, "damping_ratio": 0.02})
    else:
        beam = {k: v for k, v in PAPER_BRIDGE.items() if k != "elements"}
        bridge = ModalBridge(**beam, modes=8, damping_ratio=0.02, damage=(DamageZone(4.0, 9.0, 0.4),))
    road = Iso8608Road("C", 3, 0.01, 10.0, 200)
    veh = Vehicle("wheel_two_mass", 1500.0, 150.0, 170e3, 0.2, 0.3, 10.0, -1.0)
    kw = dict(time_step=1e-3, substeps=2, duration=1.0)
    fast = VbiStepper(bridge, veh, road, **kw).run()
    dense = VbiStepper(bridge, veh, road, method="dense", **kw).run()
    for name in ("body_acc", "axle_acc", "bridge_mid_disp", "contact_force"):
        scale = np.abs(dense[name]).max()
        np.testing.assert_allclose(fast[name], dense[name], atol=1e-9 * scale, err_msg=name)

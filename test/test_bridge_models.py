"""The two bridge models (``bridge.model: fe | modal``), damage, damping per mode, the mesh.

References (none shares code with the simulator's assembly):

* the exact piecewise solution of the stepped simply supported beam
  (``references.stepped_beam_frequencies``) for damaged frequencies;
* closed forms: the sine modes of the uniform beam, exp(−ζωt) free decay;
* the identifier's own peak picker on the body acceleration: no peak at multiples of the
  element-passing frequency v/l_e (the Hermitian beam's curvature jumps at every node);
* the two models against each other: finite elements and modes are independent
  discretisations of the same beam, so their agreement on bridges and speeds that none
  of the code was tuned on checks both.

The held-out bridges below are not the paper's and were not used to choose any default.
"""
import math
from pathlib import Path

import numpy as np
import pytest

from conftest import PAPER_BRIDGE
from references import stepped_beam_frequencies
from vbi_ros.params import ParameterError, load_parameter_file
from vbi_ros.physics.beam import ACCURATE_ELEMENTS, Bridge, analytical_frequencies, passing_frequency
from vbi_ros.physics.bridge import DamageZone
from vbi_ros.physics.modal import ModalBridge
from vbi_ros.physics.road import SmoothRoad
from vbi_ros.physics.vbi import VbiStepper
from vbi_ros.physics.vehicle import Vehicle
from vbi_ros.scenario import BRIDGE_SIM_SCHEMA, bridge_from_params, bridge_warnings, resolved_elements

ROOT = Path(__file__).resolve().parents[1]
BEAM = {k: v for k, v in PAPER_BRIDGE.items() if k != "elements"}

#: held-out bridges: span, E, I, m̄ (none is the paper's)
HELD_OUT = {
    "short-stiff": dict(length=20.0, elastic_modulus=34.0e9, second_moment_of_area=0.12, mass_per_length=2000.0),
    "long-heavy": dict(length=45.0, elastic_modulus=32.0e9, second_moment_of_area=1.6, mass_per_length=6000.0),
    "slender": dict(length=25.0, elastic_modulus=30.0e9, second_moment_of_area=0.3, mass_per_length=1800.0),
}


def overrides(bridge: dict, **more) -> list[str]:
    """``--set`` style overrides of config/paper.yaml for a bridge and more parameters."""
    out = [f"bridge.{k}={float(v)!r}" for k, v in bridge.items()]
    for k, v in more.items():
        name = k.replace("__", ".")
        out.append(f"{name}={v!r}" if not isinstance(v, str) else f"{name}={v}")
    return out


def params(bridge: dict, **more) -> dict:
    return load_parameter_file(ROOT / "config/paper.yaml", BRIDGE_SIM_SCHEMA, overrides(bridge, **more))


# ------------------------------------------------------------------ the modal bridge
def test_undamaged_modal_bridge_is_the_sine_series():
    b = ModalBridge(**BEAM, modes=8)
    np.testing.assert_allclose(b.frequencies(8), analytical_frequencies(30.0, 27.5e9, 0.175, 1000.0, 8), rtol=1e-13)
    x = np.linspace(-1.0, 31.0, 321)
    dofs, N, N1, N2 = b.contact_shapes(x)
    k = np.arange(1, 9) * np.pi / 30.0
    on = (x >= 0) & (x <= 30.0)
    np.testing.assert_allclose(N[on], np.sin(np.outer(x[on], k)), atol=4e-15)       # phasor rotations: a few ulp
    np.testing.assert_allclose(N2[on], -np.sin(np.outer(x[on], k)) * k**2, atol=4e-15 * k[-1] ** 2)
    assert np.all(N[~on] == 0.0) and np.all(dofs[~on] == 8) and np.all(dofs[on] == np.arange(8))
    np.testing.assert_allclose(b.mass_banded, 15000.0)            # m̄L/2
    assert b.damping_ratios(5).tolist() == [0.0] * 5


def test_mode_shapes_of_many_modes_are_the_sines():
    """The shapes of the most modes a bridge may keep (the tables are built by rotating
    phasors, physics/_fast.py) against numpy's sin and cos of the same arguments,
    within the arguments' own rounding (|k x| up to 200π: ~1e-13)."""
    from vbi_ros.physics.modal import MAX_MODES

    b = ModalBridge(**BEAM, modes=MAX_MODES)
    x = np.linspace(0.0, 30.0, 997)
    _, N, N1, N2 = b.contact_shapes(x)
    k = np.arange(1, MAX_MODES + 1) * np.pi / 30.0
    kx = np.outer(x, k)
    np.testing.assert_allclose(N, np.sin(kx), rtol=0, atol=2e-13)
    np.testing.assert_allclose(N1 / k, np.cos(kx), rtol=0, atol=2e-13)
    np.testing.assert_allclose(N2 / k**2, -np.sin(kx), rtol=0, atol=2e-13)


def test_damaged_modes_are_normalised_orthogonal_and_bend_at_the_zone_edges():
    """Shapes of a damaged modal bridge checked by brute force on a fine grid: ∫φ² = L/2,
    φ'(0) > 0, orthogonal in mass and stiffness with K_nn = (m̄L/2) ω_n², derivatives
    that are the derivatives of φ, and at a zone edge φ, φ' continuous while the moment
    EI φ'' is (so φ'' jumps by the EI ratio)."""
    zones = (DamageZone(7.0, 11.5, 0.6),)
    b = ModalBridge(**BEAM, modes=6, damage=zones)
    x = np.linspace(0.0, 30.0, 300001)
    dx = x[1] - x[0]
    _, N, N1, N2 = b.contact_shapes(x)
    ei = np.where((x >= 7.0) & (x <= 11.5), 0.4, 1.0) * 27.5e9 * 0.175
    trap = lambda f: dx * (f.sum(axis=0) - 0.5 * (f[0] + f[-1]))     # noqa: E731
    mass = 1000.0 * trap(N[:, :, None] * N[:, None, :])
    stiff = trap(ei[:, None, None] * N2[:, :, None] * N2[:, None, :])
    np.testing.assert_allclose(mass, 15000.0 * np.eye(6), atol=1e-6 * 15000.0)
    omega = 2 * np.pi * b.frequencies(6)
    np.testing.assert_allclose(stiff, np.diag(15000.0 * omega**2), atol=1e-4 * 15000.0 * omega[-1] ** 2)
    assert np.all(N1[0] > 0.0)
    away = (np.abs(x - 7.0) > 1e-3) & (np.abs(x - 11.5) > 1e-3)     # central differences
    np.testing.assert_allclose(np.gradient(N, dx, axis=0)[away][1:-1], N1[away][1:-1],
                               atol=1e-6 * np.abs(N1).max())
    np.testing.assert_allclose(np.gradient(N1, dx, axis=0)[away][1:-1], N2[away][1:-1],
                               atol=1e-5 * np.abs(N2).max())
    _, L_, L1, L2 = b.contact_shapes(np.array([7.0 - 1e-9, 11.5 + 1e-9]))
    _, R_, R1, R2 = b.contact_shapes(np.array([7.0 + 1e-9, 11.5 - 1e-9]))
    np.testing.assert_allclose(L_, R_, atol=1e-7)
    np.testing.assert_allclose(L1, R1, atol=1e-7)
    np.testing.assert_allclose(L2 * 1.0, R2 * 0.4, rtol=1e-6, atol=1e-9)


# ------------------------------------------------------------------ damaged frequencies
DAMAGE_CASES = [
    ("paper", BEAM, [(13.5, 16.5, 0.3)]),                           # the example
    ("short-stiff", HELD_OUT["short-stiff"], [(3.3, 4.1, 0.8)]),     # near a support, severe
    ("long-heavy", HELD_OUT["long-heavy"], [(10.0, 12.5, 0.4), (30.2, 37.9, 0.15)]),
    ("slender", HELD_OUT["slender"], [(0.0, 1.7, 0.9), (24.6, 25.0, 0.5)]),   # at both supports
    ("paper-mid-element", BEAM, [(7.1, 7.4, 0.9)]),                 # shorter than an element
]


@pytest.mark.parametrize("name,beam,zones", DAMAGE_CASES, ids=[c[0] for c in DAMAGE_CASES])
def test_damaged_frequencies_match_the_exact_stepped_beam(name, beam, zones):
    """f_1..f_5 of the damaged bridge within 2e-4 (40-element FE, the mesh conforming to
    the zones) and 1e-5 (modal, Ritz on moment-sine functions) of the exact solution; the
    issue's bound is 0.5 %.  Undamaged frequencies differ from the damaged ones by far more."""
    ref = stepped_beam_frequencies(beam, zones, 5)
    damage = tuple(DamageZone(*z) for z in zones)
    fe = Bridge(**beam, elements=40, damage=damage).frequencies(5)
    modal = ModalBridge(**beam, modes=10, damage=damage).frequencies(5)
    np.testing.assert_allclose(fe, ref, rtol=2e-4)
    np.testing.assert_allclose(modal, ref, rtol=1e-5)
    undamaged = analytical_frequencies(beam["length"], beam["elastic_modulus"], beam["second_moment_of_area"],
                                       beam["mass_per_length"], 5)
    assert np.max(np.abs(ref / undamaged - 1)) > 3e-3


@pytest.mark.parametrize("model", ["fe", "modal"])
def test_simulate_reports_the_damaged_bridge(model):
    """vbi-simulate's bridge_frequencies (and so bridge/modal_frequencies, the same call)
    are the damaged beam's, with the default mesh / mode count."""
    from vbi_ros.cli.simulate import simulate

    beam = HELD_OUT["long-heavy"]
    zones = [(10.0, 12.5, 0.4), (30.2, 37.9, 0.15)]
    p = params(beam, bridge__model=model, simulation__duration=0.05, vehicle__start_position=-1.0,
               **{"bridge.damage.start": [z[0] for z in zones], "bridge.damage.end": [z[1] for z in zones],
                  "bridge.damage.stiffness_loss": [z[2] for z in zones]})
    out = simulate(p)
    np.testing.assert_allclose(out["bridge_frequencies"], stepped_beam_frequencies(beam, zones, 5), rtol=1e-4)


# ------------------------------------------------------------------ damping
def _free_decay_ratio(bridge, mode_shape, omega, substeps=8, duration=1.5):
    """Damping ratio measured from the free decay of the midspan after the bridge is
    released from ``mode_shape`` (vehicle far away): log decrement between peaks."""
    veh = Vehicle("sprung_mass", 1500.0, 0.0, 170e3, 0.0, 0.0, 5.0, -1000.0)
    st = VbiStepper(bridge, veh, SmoothRoad(), time_step=1e-3, substeps=substeps, duration=duration)
    n = bridge.n_dof
    st.u[:n] = mode_shape
    st.acc[:n] = -omega**2 * mode_shape          # released at rest from the mode shape
    st.vel[:n] = 0.0
    r = st.run()
    y = r["bridge_mid_disp"]
    peaks = np.flatnonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:]) & (y[1:-1] > 0)) + 1
    t = r["t"][peaks]
    slope = np.polyfit(t, np.log(y[peaks]), 1)[0]       # ln A = −ζω t + c
    return -slope / omega


@pytest.mark.parametrize("damping_modes", [(1, 2), (1, 3), (2, 5)])
def test_rayleigh_damping_passes_through_the_chosen_modes(damping_modes):
    """FE: ζ = 3 % on the two modes of bridge.damping_modes, a_M/(2ω) + a_K ω/2 on the
    others; the free decay of modes 1 and 3 (non-zero at midspan) shows those ratios
    within 2 % (the ratio itself, not 2 points) at 8 sub-steps."""
    import scipy.linalg

    b = Bridge(**BEAM, elements=20, damping_ratio=0.03, damping_modes=damping_modes)
    zeta = b.damping_ratios(5)
    for m in damping_modes:
        assert zeta[m - 1] == pytest.approx(0.03, rel=1e-12)
    w2, phi = scipy.linalg.eigh(b.stiffness.toarray(), b.mass.toarray(), subset_by_index=[0, 4])
    for mode in (1, 3):
        measured = _free_decay_ratio(b, phi[:, mode - 1] * 1e-3 / np.abs(phi[:, mode - 1]).max(),
                                     math.sqrt(w2[mode - 1]))
        assert measured == pytest.approx(zeta[mode - 1], rel=0.02), (mode, measured, zeta[mode - 1])


def test_modal_damping_is_the_same_on_every_mode():
    """modal: the free decay of modes 1 and 5 both show ζ = 2 %."""
    b = ModalBridge(**BEAM, modes=6, damping_ratio=0.02)
    assert b.damping_ratios(5).tolist() == [0.02] * 5
    for mode in (1, 5):
        shape = np.zeros(6)
        shape[mode - 1] = 1e-3
        measured = _free_decay_ratio(b, shape, b.omega[mode - 1], duration=1.5 if mode == 1 else 0.4)
        assert measured == pytest.approx(0.02, rel=0.02), (mode, measured)


# ------------------------------------------------------------------ the element-passing comb
COMB_CASES = [("short-stiff", 12.0), ("long-heavy", 18.0), ("slender", 7.0)]


def _identified(params_: dict, band: float = 0.4):
    """Bridge frequencies (every mode up to 1.1 × the band's top: a mode the integrator
    shows up to ~3 % low is a mode, not a comb line), mesh comb frequency and the
    identifier's peaks in the body acceleration (identifier defaults, band up to
    ``band``·fs)."""
    from vbi_ros.cli.simulate import simulate
    from vbi_ros.identification import IdentifierConfig, analyse_record

    out = simulate(params_)
    rate = 1.0 / params_["solver.time_step"]
    _, peaks = analyse_record(out["body_acc"], rate, IdentifierConfig(f_max=band * rate))
    bridge = bridge_from_params(params_)
    modes = bridge.frequencies(40)
    return modes[modes <= 1.1 * band * rate], [pk.frequency for pk in peaks]


def _comb_peaks(peaks, modes, line, top):
    """Peaks within 1 % of k·line (k ≥ 1, k·line < top) and not within 3 % of a mode."""
    out = []
    for f in peaks:
        k = round(f / line)
        if k >= 1 and k * line < top and abs(f - k * line) <= 0.01 * f and \
                not any(abs(f - m) <= 0.03 * m for m in modes):
            out.append(f)
    return out


@pytest.mark.parametrize("name,speed", COMB_CASES, ids=[f"{n}-{v:g}ms" for n, v in COMB_CASES])
def test_no_element_passing_peaks_with_the_default_mesh_or_the_modal_bridge(name, speed):
    """Smooth road, 2 % bridge damping, the paper's vehicle: the identifier finds peaks at
    multiples of v/l_e with the paper's 40 elements (point samples, band up to just below
    Nyquist: this check can fail), and, through the default anti-alias filter (its
    protected band to 0.4 fs), none with the modal bridge and none below the default
    mesh's own v/l_e, which is at or above Nyquist where ACCURATE_ELEMENTS allow it
    (short-stiff at 12 m/s) and otherwise at that mesh's v/l_e with a start-up warning
    saying so (the others: 400 and 280 Hz)."""
    beam = HELD_OUT[name]
    base = dict(vehicle__speed=speed, road__profile="smooth", bridge__damping_ratio=0.02)
    top = 0.4 / 0.001
    line40 = passing_frequency(beam["length"], 40, speed)
    modes, peaks = _identified(params(beam, bridge__elements=40, imu__sampling="point", **base), band=0.49)
    assert len(_comb_peaks(peaks, modes, line40, 0.49 / 0.001)) >= 2, peaks
    modes, peaks = _identified(params(beam, bridge__model="modal", **base))
    assert _comb_peaks(peaks, modes, line40, top) == [], peaks
    p = params(beam, bridge__model="fe", bridge__elements=0, **base)
    n = resolved_elements(p)
    own = passing_frequency(beam["length"], n, speed)
    modes, peaks = _identified(p)
    assert _comb_peaks(peaks, modes, line40, min(top, own)) == [], peaks
    if beam["length"] * 500.0 / speed <= ACCURATE_ELEMENTS:
        assert own >= 500.0 and _comb_peaks(peaks, modes, own, top) == [] and bridge_warnings(p) == []
    else:
        assert n == ACCURATE_ELEMENTS and own >= 150.0
        (warning,) = bridge_warnings(p)
        assert f"v/l_e = {own:.4g} Hz inside the band" in warning


# ------------------------------------------------------------------ fe and modal agree
@pytest.mark.parametrize("road", ["smooth", "iso", "damaged"])
@pytest.mark.parametrize("name,speed", COMB_CASES, ids=[f"{n}-{v:g}ms" for n, v in COMB_CASES])
def test_fe_and_modal_bridges_agree(name, speed, road):
    """The default fe (automatic mesh) and modal (automatic modes) bridges under the
    paper's wheel model: midspan deflection and body acceleration within 1 % of the peak
    (the suite's tolerance against the modal solve_ivp reference), frequencies within 1e-4;
    on a smooth road, an ISO 8608 class B road (envelope and contact moment active) and
    with a damage zone."""
    from vbi_ros.cli.simulate import simulate

    beam = HELD_OUT[name]
    more = dict(vehicle__speed=speed, road__profile="smooth")
    if road == "iso":
        more.update(road__profile="iso8608", road__iso_class="B", road__seed=7)
    elif road == "damaged":
        more.update({"bridge.damage.start": [0.21 * beam["length"]], "bridge.damage.end": [0.34 * beam["length"]],
                     "bridge.damage.stiffness_loss": [0.45]})
    out = {m: simulate(params(beam, bridge__model=m, **more)) for m in ("fe", "modal")}
    for signal in ("bridge_mid_disp", "body_acc"):
        ref = out["modal"][signal]
        err = np.abs(out["fe"][signal] - ref).max() / np.abs(ref).max()
        assert err < 0.01, f"{signal}: fe and modal differ by {err:.2%} of the peak"
    np.testing.assert_allclose(out["fe"]["bridge_frequencies"], out["modal"]["bridge_frequencies"], rtol=1e-4)


# ------------------------------------------------------------------ the automatic mesh
@pytest.mark.parametrize("name,speed", COMB_CASES + [("paper", 5.0), ("paper", 20.0)])
def test_automatic_mesh_puts_the_comb_above_the_band(name, speed):
    """elements: 0 gives v/l_e ≥ the band (Nyquist by default, or bridge.band_of_interest)
    with no warning, with no more elements than that needs, unless that takes more than
    ACCURATE_ELEMENTS: then ACCURATE_ELEMENTS and a warning.  An explicit mesh below the
    band warns, naming v/l_e and the band."""
    beam = BEAM if name == "paper" else HELD_OUT[name]
    for band in (0.0, 150.0):
        p = params(beam, vehicle__speed=speed, bridge__elements=0, bridge__band_of_interest=band)
        edge = band or 500.0
        n = resolved_elements(p)
        if beam["length"] * edge / speed > ACCURATE_ELEMENTS:
            assert n == ACCURATE_ELEMENTS
            (warning,) = bridge_warnings(p)
            assert "capped at 1000 elements" in warning and f"{edge:.4g} Hz" in warning
            continue
        assert passing_frequency(beam["length"], n, speed) >= edge
        assert passing_frequency(beam["length"], n - 1, speed) < edge or n == 40   # not more than needed
        assert bridge_warnings(p) == []
        coarse = params(beam, vehicle__speed=speed, bridge__elements=max(2, n // 2), bridge__band_of_interest=band)
        (warning,) = bridge_warnings(coarse)
        assert f"{passing_frequency(beam['length'], max(2, n // 2), speed):.4g} Hz" in warning
        assert f"{edge:.4g} Hz" in warning and "bridge.model: modal" in warning
    assert bridge_warnings(dict(params(beam, vehicle__speed=speed), **{"bridge.model": "modal"})) == []


def test_meshes_finer_than_accurate_warn():
    (accuracy, _) = bridge_warnings(params(BEAM, bridge__elements=2500))
    assert "finer than 1000 elements" in accuracy and "bridge.model: modal" in accuracy


def test_paper_configuration_keeps_the_papers_mesh_and_warns():
    p = load_parameter_file(ROOT / "config/paper.yaml", BRIDGE_SIM_SCHEMA)
    assert p["bridge.elements"] == 40 and p["bridge.model"] == "fe"
    (warning,) = bridge_warnings(p)
    assert "6.667 Hz" in warning


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("more,name,words", [
    (dict(start=[31.0], end=[32.0], stiffness_loss=[0.3]), "bridge.damage.start", ["beyond the span"]),
    (dict(start=[10.0], end=[31.0], stiffness_loss=[0.3]), "bridge.damage.end", ["beyond the span"]),
    (dict(start=[12.0], end=[10.0], stiffness_loss=[0.3]), "bridge.damage.end", ["[12, 10]"]),
    (dict(start=[5.0, 9.0], end=[10.0, 12.0], stiffness_loss=[0.3, 0.2]), "bridge.damage.start", ["overlaps"]),
    (dict(start=[5.0], end=[10.0], stiffness_loss=[0.95]), "bridge.damage.stiffness_loss", ["[0, 0.9]"]),
    (dict(start=[5.0], end=[10.0], stiffness_loss=[-0.1]), "bridge.damage.stiffness_loss", ["[0, 0.9]"]),
    (dict(start=[5.0, 12.0], end=[10.0], stiffness_loss=[0.3, 0.3]), "bridge.damage.end", ["equal lengths"]),
    (dict(start=[5.0], end=[10.0], stiffness_loss=[]), "bridge.damage.stiffness_loss", ["equal lengths"]),
])
def test_bad_damage_zones_are_refused(more, name, words):
    with pytest.raises(ParameterError) as err:
        params(BEAM, **{f"bridge.damage.{k}": v for k, v in more.items()})
    assert err.value.name == name
    for w in words:
        assert w in str(err.value), str(err.value)


@pytest.mark.parametrize("more,name", [
    ({"bridge.damping_modes": [1, 1]}, "bridge.damping_modes"),
    ({"bridge.damping_modes": [0, 2]}, "bridge.damping_modes"),
    ({"bridge.damping_modes": [1, 2, 3]}, "bridge.damping_modes"),
    ({"bridge.damping_modes": [1.0, 2.0]}, "bridge.damping_modes"),
    ({"bridge.damping_modes": [1, 9], "bridge.elements": 4, "bridge.damping_ratio": 0.02}, "bridge.damping_modes"),
    ({"bridge.modes": -1}, "bridge.modes"),
    ({"bridge.modes": 201}, "bridge.modes"),
    ({"bridge.elements": 1}, "bridge.elements"),
    ({"bridge.model": "spline"}, "bridge.model"),
    ({"bridge.band_of_interest": -5.0}, "bridge.band_of_interest"),
])
def test_bad_bridge_model_parameters_are_refused(more, name):
    with pytest.raises(ParameterError) as err:
        params(BEAM, **more)
    assert err.value.name == name and name in str(err.value)


def test_damage_parameters_declare_as_ros_arrays(env, tmp_path):
    """Through rclpy: the empty damage arrays declare as double_array, damping_modes as
    integer_array; damping_modes read-only, the damage zones changeable at run time (applied
    at the next pass); given in a parameter file (including an explicit []) they are read;
    damping_modes: [] is refused."""
    rclpy = pytest.importorskip("rclpy")
    from rcl_interfaces.msg import ParameterType

    from vbi_ros.nodes.ros_parameters import declare_schema

    def declared(body):
        f = tmp_path / "p.yaml"
        f.write_text("/**/bridge_sim:\n  ros__parameters:\n" + "".join(f"    {line}\n" for line in body))
        ctx = rclpy.Context()
        rclpy.init(args=["--ros-args", "--params-file", str(f)], context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
        node = rclpy.create_node("bridge_sim", context=ctx)
        try:
            values = declare_schema(node, BRIDGE_SIM_SCHEMA)
            described = node.describe_parameters(
                ["bridge.damage.start", "bridge.damage.stiffness_loss", "bridge.damping_modes"])
            assert [d.read_only for d in described] == [False, False, True]
            types = {d.name: d.type for d in described}
            got = {n: node.get_parameter(n).type_ for n in ("bridge.damage.start", "bridge.damping_modes")}
            return values, types, got
        finally:
            node.destroy_node()
            ctx.try_shutdown()

    values, types, got = declared(["bridge:", "  length: 30.0"])
    assert values["bridge.damage.start"] == () and values["bridge.damping_modes"] == (1, 2)
    assert types == {"bridge.damage.start": ParameterType.PARAMETER_DOUBLE_ARRAY,
                     "bridge.damage.stiffness_loss": ParameterType.PARAMETER_DOUBLE_ARRAY,
                     "bridge.damping_modes": ParameterType.PARAMETER_INTEGER_ARRAY}
    assert got["bridge.damage.start"] == rclpy.Parameter.Type.DOUBLE_ARRAY
    values, _, _ = declared(["bridge:", "  damage: {start: [13.5], end: [16.5], stiffness_loss: [0.3]}",
                             "  damping_modes: [1, 3]"])
    assert values["bridge.damage.start"] == (13.5,) and values["bridge.damping_modes"] == (1, 3)
    values, _, _ = declared(["bridge:", "  damage: {start: [], end: [], stiffness_loss: []}"])
    assert values["bridge.damage.end"] == ()
    with pytest.raises(ParameterError) as err:
        declared(["bridge:", "  damping_modes: []"])
    assert err.value.name == "bridge.damping_modes"

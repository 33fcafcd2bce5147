"""The identifier's signals (vbi_ros.identification.signals) against an independent
construction: a two-axle vehicle on tyres driven along prescribed wheel paths (a road
profile plus a vibrating deck, both known in closed form), integrated by solve_ivp from
its free-body equations written here (pitch nose-up, as in references.py), sampled at
1 kHz as its IMUs would report it (body specific force, pitch rate about +y, axle specific
forces).  The contact signal must return the prescribed wheel path's acceleration (the
vehicle's own frequencies gone), the residual must cancel the road and leave the deck's
term delayed by a/v minus itself.  Plus the streaming/one-block identity, the rigid wheel
and the start-up rules."""
import math

import numpy as np
import pytest
from scipy import signal as sps
from scipy.integrate import solve_ivp

from vbi_ros.identification import ANALYSIS_SCHEMA, SignalBuilder, VehicleKnowledge, derived_signal
from vbi_ros.identification.signals import ODOMETRY_REACH, OdometryGate, StampJoin
from vbi_ros.nodes.identifier_schema import IDENTIFIER_NODE_SCHEMA
from vbi_ros.params import ParameterError

G = 9.81
FS = 1000.0
#: config/two_axle.yaml's vehicle: body M, I, a, d_f; per axle m_u, k, ζ (of the body share), k_t, ζ_t
M, INERTIA, SPACING, FRONT = 1500.0, 2200.0, 2.5, 1.25
AXLES = [dict(mu=100.0, k=85e3, zeta=0.2, kt=5e5, zt=0.03), dict(mu=100.0, k=85e3, zeta=0.2, kt=5e5, zt=0.03)]
SPEED, DURATION, SPAN = 5.0, 6.0, 30.0
KNOWLEDGE = VehicleKnowledge(M, SPACING, FRONT, INERTIA, (100.0, 100.0), (5e5, 5e5), (0.03, 0.03))

rng = np.random.default_rng(7)
#: road r(x) = Σ A_i cos(2π n_i x + θ_i): 40 lines over 0.05-2 cycles/m (0.25-10 Hz at 5 m/s)
N_ROAD = np.linspace(0.05, 2.0, 40)
A_ROAD = 2e-3 * (N_ROAD / 0.1) ** -1.0
TH_ROAD = rng.uniform(0, 2 * np.pi, N_ROAD.size)
#: deck term b sin(2π f_b t) sin(π x / L) under each wheel
F_DECK, B_DECK = 15.3, 2e-4


def wheel_path(x, t, deck: float):
    """u, u̇, ü (m, m/s, m/s²) of a wheel at x(t) = x_0 + v t: road plus deck term."""
    ph = 2 * np.pi * np.multiply.outer(x, N_ROAD) + TH_ROAD
    k = 2 * np.pi * N_ROAD
    u = np.cos(ph) @ A_ROAD
    ud = -SPEED * (np.sin(ph) @ (A_ROAD * k))
    udd = -SPEED**2 * (np.cos(ph) @ (A_ROAD * k * k))
    w, kap = 2 * np.pi * F_DECK, np.pi / SPAN
    s, c, sx, cx = np.sin(w * t), np.cos(w * t), np.sin(kap * x), np.cos(kap * x)
    u = u + deck * s * sx
    ud = ud + deck * (w * c * sx + kap * SPEED * s * cx)
    udd = udd + deck * (-w * w * s * sx + 2 * w * kap * SPEED * c * cx - (kap * SPEED) ** 2 * s * sx)
    return u, ud, udd


def crossing(deck: float):
    """IMU samples of the two-axle vehicle on the prescribed paths, and the paths' ü.
    Free-body equations, pitch φ nose up (body point over axle j at z + x_j φ, x_f = d_f,
    x_r = −d_r): F_j = k_j (q_j − z − x_j φ) + c_j (q̇_j − ż − x_j φ̇), M z̈ = Σ F_j,
    I φ̈ = Σ x_j F_j, m_j q̈_j = k_t,j (u_j − q_j) + c_t,j (u̇_j − q̇_j) − F_j."""
    xs = np.array([FRONT, FRONT - SPACING])
    shares = np.array([(SPACING - FRONT) / SPACING, FRONT / SPACING])
    k = np.array([a["k"] for a in AXLES])
    c = np.array([2 * a["zeta"] * math.sqrt(a["k"] * M * s) for a, s in zip(AXLES, shares)])
    mu = np.array([a["mu"] for a in AXLES])
    kt = np.array([a["kt"] for a in AXLES])
    ct = np.array([2 * a["zt"] * math.sqrt(a["kt"] * a["mu"]) for a in AXLES])
    x0 = np.array([0.0, -SPACING])

    def accelerations(t, y):
        z, phi, q, zd, phid, qd = y[0], y[1], y[2:4], y[4], y[5], y[6:8]
        u, ud, _ = zip(*(wheel_path(x0[j] + SPEED * t, t, deck) for j in range(2)))
        u, ud = np.array(u), np.array(ud)
        f = k * (q - z - xs * phi) + c * (qd - zd - xs * phid)
        qdd = (kt * (u - q) + ct * (ud - qd) - f) / mu
        return f.sum() / M, (xs * f).sum() / INERTIA, qdd

    def rhs(t, y):
        zdd, phidd, qdd = accelerations(t, y)
        return np.concatenate([y[4:], [zdd, phidd], qdd])

    t = np.arange(0.0, DURATION, 1.0 / FS)
    y0 = np.zeros(8)
    y0[2:4] = [wheel_path(x0[j], 0.0, deck)[0] for j in range(2)]
    y0[6:8] = [wheel_path(x0[j], 0.0, deck)[1] for j in range(2)]
    sol = solve_ivp(rhs, (0.0, t[-1]), y0, t_eval=t, method="DOP853", rtol=1e-10, atol=1e-12)
    acc = [accelerations(ti, yi) for ti, yi in zip(t, sol.y.T)]
    body = np.array([a[0] for a in acc]) + G
    pitch_rate = -sol.y[5]                       # REP 103: about +y, nose down
    axles = np.array([a[2] for a in acc]).T + G
    paths = np.array([wheel_path(x0[j] + SPEED * t, t, deck)[2] for j in range(2)])
    return t, body, pitch_rate, axles, paths


@pytest.fixture(scope="module")
def rough():
    return crossing(deck=0.0)


@pytest.fixture(scope="module")
def rough_deck():
    return crossing(deck=B_DECK)


def test_contact_is_the_wheel_path_without_the_vehicle(rough_deck):
    """contact = the front path's ü to 1 % of its peak (after the start's two samples),
    while the body carries the suspension's resonance: its transfer from the path peaks
    at the body frequency (≈ 1.6 Hz), the contact's is 1 within 2 % over the road band."""
    t, body, rate, axles, paths = rough_deck
    tc, contact = derived_signal("contact", KNOWLEDGE, FS, t, body, rate, axles)
    ref = paths[0][np.searchsorted(t, tc)]
    err = np.abs(contact - G - ref)[5:].max() / np.abs(ref).max()
    assert err < 0.01, err
    f, pxx = sps.welch(ref, FS, nperseg=2048)
    _, p_body = sps.csd(ref, body[np.searchsorted(t, tc)], FS, nperseg=2048)
    _, p_contact = sps.csd(ref, contact, FS, nperseg=2048)
    band = (f > 0.5) & (f < 10.0)
    h_contact = np.abs(p_contact / pxx)[band]
    assert np.all(np.abs(h_contact - 1.0) < 0.02), h_contact
    h_body = np.abs(p_body / pxx)[band]
    peak = f[band][np.argmax(h_body)]
    assert 1.2 < peak < 2.2 and h_body.max() > 2.0 * h_body[f[band] > 5.0].max(), (peak, h_body.max())


def test_residual_cancels_the_road(rough, rough_deck):
    """Road only: the residual is 1e-3 of the contact path (cancelled; what is left is the
    delay's interpolation and the recovery's discretisation).  With a vibrating deck: it
    is the deck term's ü_f(t − a/v) − ü_r(t), to 2 % of that's peak."""
    t, body, rate, axles, paths = rough
    tc, contact = derived_signal("contact", KNOWLEDGE, FS, t, body, rate, axles)
    tr, res = derived_signal("residual", KNOWLEDGE, FS, t, body, rate, axles, speed=SPEED)
    assert tr.size > 5000
    assert np.sqrt(np.mean(res[5:] ** 2)) < 1e-3 * np.sqrt(np.mean((contact - G) ** 2))
    t, body, rate, axles, paths = rough_deck
    tr, res = derived_signal("residual", KNOWLEDGE, FS, t, body, rate, axles, speed=SPEED)
    tau = SPACING / SPEED
    x_rear = -SPACING + SPEED * tr
    front = wheel_path(x_rear, tr - tau, B_DECK)[2] - wheel_path(x_rear, tr - tau, 0.0)[2]
    rear = wheel_path(x_rear, tr, B_DECK)[2] - wheel_path(x_rear, tr, 0.0)[2]
    ref = front - rear
    err = np.abs(res - ref)[5:].max() / np.abs(ref).max()
    assert err < 0.02, err


def test_blocks_and_one_record_agree(rough_deck):
    """The node's sample-by-sample feeding and one record give the same series."""
    t, body, rate, axles, _ = rough_deck
    n = 3000
    for name in ("contact", "residual"):
        one = derived_signal(name, KNOWLEDGE, FS, t[:n], body[:n], rate[:n], axles[:, :n], speed=SPEED)
        builder = SignalBuilder(name, KNOWLEDGE, FS, SPEED)
        edges = np.unique(np.concatenate([[0], np.cumsum(np.tile([1, 7, 3, 250], n))[:n // 2], [n]]))
        edges = edges[edges <= n]
        parts = [builder.push(t[i:j], body[i:j], rate[i:j], axles[:, i:j]) for i, j in zip(edges[:-1], edges[1:])]
        got_t = np.concatenate([p[0] for p in parts])
        got = np.concatenate([p[1] for p in parts])
        np.testing.assert_allclose(got_t, one[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(got, one[1], rtol=0, atol=1e-9 * np.abs(one[1]).max())


def test_rigid_wheel_contact_is_the_axle_imu():
    """A rigid wheel (tyre_stiffness 0) rides its path: contact = the axle IMU, 2 samples late."""
    t = np.arange(100) / FS
    axle = np.sin(2 * np.pi * 7.0 * t) + G
    knowledge = VehicleKnowledge(1500.0, 0.0, 0.0, 0.0, (150.0,), (0.0,), (0.0,))
    tc, contact = derived_signal("contact", knowledge, FS, t, np.full(t.size, G), None, [axle])
    np.testing.assert_array_equal(tc, t[2:-2])
    np.testing.assert_array_equal(contact, axle[2:-2])


def test_odometry_gate_holds_samples_until_the_first_fix():
    """Samples before the first fix wait for it and are placed by it, extrapolated back in
    time with its speed; a fix carries at most ODOMETRY_REACH s; at most that much is held
    (older samples leave unplaced, NaN), and never more than max_held samples."""
    gate = OdometryGate(max_held=10_000)
    t = 100.0 + np.arange(400) / FS
    assert all(gate.push(ti, 1.0) == [] for ti in t)
    assert gate.held == 400 and math.isnan(gate.position(t[0]))
    released = gate.set_fix(100.4, 2.0, 5.0)           # x = 5 m/s (t - 100 s)
    assert [ti for ti, _ in released] == list(t) and gate.held == 0
    assert [gate.position(ti) for ti, _ in released] == pytest.approx(5.0 * (t - 100.0), abs=1e-9)
    assert gate.push(100.5, 2.0) == [(100.5, 2.0)]
    assert gate.position(100.4 + ODOMETRY_REACH + 0.1) == 2.0    # stale: not carried
    assert math.isnan(gate.position(math.nan))

    late = OdometryGate(max_held=10_000)
    out = [s for ti in 100.0 + np.arange(1500) / FS for s in late.push(ti, ti)]
    assert len(out) + late.held == 1500 and out[0][0] == 100.0
    assert late.held == pytest.approx(ODOMETRY_REACH * FS, abs=2)
    small = OdometryGate(max_held=50)
    assert sum(len(small.push(100.0, 0.0)) for _ in range(80)) == 30 and small.held == 50


def test_stamp_join_pairs_topics_and_counts_the_lost():
    join = StampJoin(3)
    assert join.add(0, 1, "b1") == [] and join.add(1, 1, "f1") == []
    assert join.add(0, 2, "b2") == [] and join.add(1, 2, "f2") == []
    assert join.add(2, 2, "r2") == [(2, ["b2", "f2", "r2"])]     # stamp 1 lost its rear sample
    assert join.unmatched == 1
    assert join.add(2, 3, "r3") == [] and join.add(1, 3, "f3") == []
    assert join.add(0, 3, "b3") == [(3, ["b3", "f3", "r3"])]


@pytest.mark.parametrize("values, name, words", [
    ({"signal": "residual"}, "axle_spacing", ["> 0 m for signal residual", "single-axle"]),
    ({"signal": "residual", "axle_spacing": 2.5, "front_axle_distance": 2.5}, "front_axle_distance",
     ["(0, axle_spacing = 2.5) m"]),
    ({"signal": "contact", "tyre_stiffness": 5e5, "unsprung_mass": 100.0}, "sprung_mass",
     ["> 0 kg for signal contact"]),
    ({"signal": "contact", "tyre_stiffness": 5e5, "sprung_mass": 1500.0}, "unsprung_mass", ["tyre_stiffness > 0"]),
    ({"signal": "residual", "axle_spacing": 2.5, "front_axle_distance": 1.0, "rear_tyre_stiffness": 5e5,
      "sprung_mass": 1500.0, "rear_unsprung_mass": 100.0}, "pitch_inertia", ["two axles"]),
    ({"signal": "axle"}, "signal", ["body", "contact", "residual"]),
])
def test_bad_signal_parameters_are_refused(values, name, words):
    with pytest.raises(ParameterError) as err:
        ANALYSIS_SCHEMA.resolve(values)
    assert err.value.name == name
    for w in words:
        assert w in str(err.value), str(err.value)


def test_the_node_needs_a_speed_for_the_residual():
    values = {"signal": "residual", "axle_spacing": 2.5, "front_axle_distance": 1.25, "use_odometry": False}
    with pytest.raises(ParameterError) as err:
        IDENTIFIER_NODE_SCHEMA.resolve(values)
    assert err.value.name == "vehicle_speed" and "use_odometry false" in str(err.value)
    IDENTIFIER_NODE_SCHEMA.resolve(dict(values, vehicle_speed=5.0))
    IDENTIFIER_NODE_SCHEMA.resolve(dict(values, use_odometry=True))
    with pytest.raises(ValueError, match="two axles"):
        SignalBuilder("residual", VehicleKnowledge(), FS)


def test_a_lost_sample_starts_the_history_again(rough_deck):
    """A stamp gap (a sample lost between the topics) does not shift the series: after it the
    builder starts again, as on a new record of the samples that follow."""
    t, body, rate, axles, _ = rough_deck
    keep = np.ones(t.size, bool)
    keep[2000] = False
    got = derived_signal("residual", KNOWLEDGE, FS, t[keep], body[keep], rate[keep], axles[:, keep], speed=SPEED)
    after = derived_signal("residual", KNOWLEDGE, FS, t[2001:], body[2001:], rate[2001:], axles[:, 2001:],
                           speed=SPEED)
    before = derived_signal("residual", KNOWLEDGE, FS, t[:2000], body[:2000], rate[:2000], axles[:, :2000],
                            speed=SPEED)
    np.testing.assert_array_equal(got[0], np.concatenate([before[0], after[0]]))
    np.testing.assert_allclose(got[1], np.concatenate([before[1], after[1]]), rtol=0, atol=1e-12)

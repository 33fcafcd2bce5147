"""Configuration: the shipped files load, bad values are refused clearly, the CLI writes
what the issue specifies.  (8. Bad configuration gets clear errors.)"""
import json
import math
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vbi_ros.params import ParameterError, load_parameter_file
from vbi_ros.physics.road import FileRoad, Iso8608Road, SineRoad, SmoothRoad
from vbi_ros.scenario import BRIDGE_SIM_SCHEMA, road_from_params

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / "config").glob("*.yaml"))


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "vbi_ros.cli.simulate", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=300)


#: a valid two_axle vehicle section (a 7.5 t truck's geometry), one YAML flow line
TWO_AXLE = ("vehicle: {model: two_axle, pitch_inertia: 12000.0, axle_spacing: 3.6, front_axle_distance: 1.98, "
            "start_position: 0.0, tyre_stiffness: 1.6e6, rear: {tyre_stiffness: 3.2e6}}")


def write(tmp_path, body, name="c.yaml"):
    p = tmp_path / name
    p.write_text("bridge_sim:\n  ros__parameters:\n" + "".join("    " + l + "\n" for l in body.splitlines()))
    return p


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_shipped_configs_load(path):
    """Every shipped file's bridge_sim section, and each other node section it has
    (identifier, monitor), validates against that node's schema (a parameter a later
    change removed or renamed is caught here, not at a user's start-up)."""
    from vbi_ros.monitoring import MONITOR_SCHEMA
    from vbi_ros.nodes.identifier_schema import IDENTIFIER_NODE_SCHEMA
    from vbi_ros.params import safe_load

    p = load_parameter_file(path, BRIDGE_SIM_SCHEMA)
    assert p["vehicle.model"] in ("sprung_mass", "two_mass", "wheel_two_mass", "quarter_car", "two_axle")
    sections = {key.rsplit("/", 1)[-1] for key in safe_load(path.read_text())}
    assert "identifier" in sections
    for node, schema in (("identifier", IDENTIFIER_NODE_SCHEMA), ("monitor", MONITOR_SCHEMA)):
        if node in sections:
            load_parameter_file(path, schema)


def test_paper_configs_are_the_papers_cases():
    ident = load_parameter_file(ROOT / "config/paper.yaml", BRIDGE_SIM_SCHEMA)
    verif = load_parameter_file(ROOT / "config/paper_verification.yaml", BRIDGE_SIM_SCHEMA)
    for p in (ident, verif):
        assert (p["bridge.length"], p["bridge.elastic_modulus"], p["bridge.second_moment_of_area"],
                p["bridge.mass_per_length"], p["bridge.elements"]) == (30.0, 27.5e9, 0.175, 1000.0, 40)
        assert (p["vehicle.sprung_mass"], p["vehicle.unsprung_mass"], p["vehicle.suspension_stiffness"],
                p["vehicle.wheel_radius"], p["vehicle.speed"]) == (1500.0, 150.0, 170e3, 0.3, 5.0)
        assert p["vehicle.model"] == "wheel_two_mass"
    assert ident["vehicle.damping_ratio"] == 0.2 and ident["road.profile"] == "iso8608"
    assert verif["vehicle.damping_ratio"] == 0.0 and verif["road.profile"] == "smooth"
    assert verif["bridge.damping_ratio"] == 0.0 and verif["solver.time_step"] == 0.001


@pytest.mark.parametrize("line,name,words", [
    ("vehicle: {sprung_mass: -1500.0}", "vehicle.sprung_mass", ["-1500.0", "(0, inf) kg"]),
    ("vehicle: {wheel_radius: -0.1}", "vehicle.wheel_radius", ["-0.1", "[0, 5] m"]),
    ("vehicle: {speed: 5}", "vehicle.speed", ["5", "5.0"]),
    ("vehicle: {model: truck}", "vehicle.model", ["truck", "wheel_two_mass"]),
    ("bridge: {elements: 40.0}", "bridge.elements", ["40.0", "integer"]),
    ("bridge: {lenght: 30.0}", "bridge.lenght", ["unknown", "bridge.length"]),
    ("solver: {time_step: 0.01}", "solver.time_step", ["0.01", "mode 5", "95.7"]),
    ("road: {profile: iso8608, min_wavenumber: 3.0, max_wavenumber: 2.0}", "road.max_wavenumber", ["2.0"]),
    ("road: {profile: file, file: /nonexistent.csv}", "road.file", ["/nonexistent.csv", "not found"]),
    ("road: {iso_class: Z}", "road.iso_class", ["'Z'", "'A'"]),
    ("vehicle: {contact_moment: 1}", "vehicle.contact_moment", ["true or false"]),
    ("{road: {profile: iso8608, max_wavenumber: 100.0}, vehicle: {speed: 20.0}}", "solver.substeps",
     ["integer >= 4", "shortest wavelength 10 mm"]),
    ("{road: {profile: sine, sine_wavelength: 0.005}}", "solver.substeps", ["integer >= 2"]),
    ("bridge: {mass_per_length: 1.0e-320}", "bridge.elastic_modulus", ["1e-320 kg/m", "finite, positive"]),
    # tyres, two axles, traffic (docs/physics.md §3, docs/conventions.md)
    ("vehicle: {model: quarter_car}", "vehicle.tyre_stiffness", ["0.0", "> 0 N/m for quarter_car"]),
    ("vehicle: {model: quarter_car, tyre_stiffness: -1.0}", "vehicle.tyre_stiffness", ["-1.0", "[0, inf)"]),
    ("vehicle: {model: quarter_car, tyre_stiffness: 1.0e6, unsprung_mass: 0.0}", "vehicle.unsprung_mass",
     ["0.0", "tyred axle"]),
    (TWO_AXLE.replace("axle_spacing: 3.6", "axle_spacing: 0.0"), "vehicle.axle_spacing", ["0.0", "(0, 100] m"]),
    (TWO_AXLE.replace("front_axle_distance: 1.98", "front_axle_distance: 3.6"), "vehicle.front_axle_distance",
     ["3.6", "(0, vehicle.axle_spacing = 3.6) m", "between the axles"]),
    (TWO_AXLE.replace("front_axle_distance: 1.98", "front_axle_distance: 0.0"), "vehicle.front_axle_distance",
     ["0.0", "(0, vehicle.axle_spacing"]),
    (TWO_AXLE.replace("pitch_inertia: 12000.0", "pitch_inertia: 0.0"), "vehicle.pitch_inertia", ["0.0", "> 0"]),
    (TWO_AXLE.replace("rear: {tyre_stiffness: 3.2e6}", "rear: {tyre_stiffness: 3.2e6, unsprung_mass: 0.0}"),
     "vehicle.rear.unsprung_mass", ["0.0", "tyred axle"]),
    (TWO_AXLE.replace("start_position: 0.0", "start_position: 33.7"), "vehicle.start_position",
     ["33.7", "+ vehicle.axle_spacing = 3.6 m", "rear wheel"]),
    ("traffic: {count: 2, headway: [2.0, 3.0, 4.0], mass: [1.0e4], speed: [5.0]}", "traffic.headway",
     ["1 entry (for all) or 2", "3 entries"]),
    ("traffic: {count: 1, headway: [2.0], mass: [1.0e4], speed: []}", "traffic.speed", ["0 entries"]),
    ("traffic: {count: 1, headway: [0.0], mass: [1.0e4], speed: [5.0]}", "traffic.headway",
     ["the scanning vehicle and traffic vehicle 1 overlap at t = 0 s"]),
    # a faster truck 1 s behind catches the scanning vehicle (5 m/s) on the bridge: 10 m/s closes 5 m in 1 s
    ("traffic: {count: 1, headway: [1.0], mass: [1.0e4], speed: [10.0]}", "traffic.headway",
     ["overlap at t = 2 s near x = 10 m", "speeds 5 and 10 m/s"]),
    # two traffic vehicles: the second 0.5 s after the first at the same speed, 2.5 m behind the 4.5 m span
    ("{vehicle: {model: two_axle, pitch_inertia: 1.0e4, axle_spacing: 4.5, front_axle_distance: 2.0}, "
     "traffic: {count: 2, model: same, headway: [3.0, 0.5], mass: [1.0e4], speed: [5.0]}}", "traffic.headway",
     ["traffic vehicle 1 and traffic vehicle 2 overlap", "axle spans 4.5 and 4.5 m"]),
    # the road is sampled along every wheel's path: a 30 m/s truck needs 2 sub-steps where the 5 m/s scanner needs 1
    ("{road: {profile: iso8608, max_wavenumber: 30.0}, "
     "traffic: {count: 1, headway: [10.0], mass: [1.0e4], speed: [30.0]}}", "solver.substeps",
     ["integer >= 2", "the fastest traffic.speed"]),
])
def test_bad_values_are_refused_with_name_value_and_range(tmp_path, line, name, words):
    path = write(tmp_path, line)
    with pytest.raises(ParameterError) as err:
        load_parameter_file(path, BRIDGE_SIM_SCHEMA)
    assert err.value.name == name
    msg = str(err.value)
    assert name in msg
    for w in words:
        assert w in msg, msg


def profile_csv(tmp_path, x, name="profile.csv"):
    """A measured-profile CSV (x, r in m): a 1 mm sine of 2 m wavelength sampled at x."""
    path = tmp_path / name
    x = np.asarray(x, dtype=float)
    path.write_text("x,r\n" + "".join(f"{a!r},{1e-3 * math.sin(math.pi * a)!r}\n" for a in x.tolist()))
    return path


# the paper's bridge is 30 m; the paper's wheel radius 0.3 m, speed 5 m/s, Δt 1 ms (5 mm)
@pytest.mark.parametrize("x,extra,name,words", [
    # stops short of the right support
    (np.arange(0.0, 20.0, 0.01), "", "road.file", ["[0, 30] m", "[0, 19.99] m"]),
    # starts inside the span (e.g. another origin)
    (np.arange(1.0, 31.0, 0.01), "", "road.file", ["[0, 30] m", "[1, "]),
    # survey points 0.5 m apart under a 0.3 m wheel
    (np.arange(0.0, 30.5, 0.5), "", "road.file", ["vehicle.wheel_radius = 0.3 m", "0.5 m apart"]),
    # one 0.4 m hole in an otherwise fine file
    ([x for x in np.arange(3001) / 100.0 if not 12.0 < x < 12.4], "", "road.file",
     ["0.4 m apart at x = 12 m"]),
    # a 2 mm file driven at 5 mm per step: the file's detail would be aliased
    (np.arange(0.0, 30.001, 0.002), "", "solver.substeps", ["integer >= 3", "median point spacing"]),
])
def test_file_road_rules(tmp_path, x, extra, name, words):
    csv = profile_csv(tmp_path, x)
    path = write(tmp_path, f"{{road: {{profile: file, file: '{csv}'}}{extra}}}")
    with pytest.raises(ParameterError) as err:
        load_parameter_file(path, BRIDGE_SIM_SCHEMA)
    assert err.value.name == name, str(err.value)
    for w in words:
        assert w in str(err.value), str(err.value)


def test_file_road_rules_accept_what_they_should(tmp_path):
    # 1 cm points: fine for the wheel and for 5 mm path steps
    fine = profile_csv(tmp_path, np.arange(-1.0, 31.0, 0.01), "fine.csv")
    p = load_parameter_file(write(tmp_path, f"road: {{profile: file, file: '{fine}'}}"), BRIDGE_SIM_SCHEMA)
    assert p["road.file"] == str(fine)
    # coarse points: refused for the wheel (above), accepted for point contact
    coarse = profile_csv(tmp_path, np.arange(0.0, 30.5, 0.5), "coarse.csv")
    for model in ("two_mass", "sprung_mass"):
        cfg = write(tmp_path, f"{{road: {{profile: file, file: '{coarse}'}}, vehicle: {{model: {model}}}}}",
                    f"{model}.yaml")
        assert load_parameter_file(cfg, BRIDGE_SIM_SCHEMA)["vehicle.model"] == model
    # the 2 mm file passes with the 3 sub-steps the error asks for
    dense = profile_csv(tmp_path, np.arange(0.0, 30.001, 0.002), "dense.csv")
    cfg = write(tmp_path, f"{{road: {{profile: file, file: '{dense}'}}, solver: {{substeps: 3}}}}", "d.yaml")
    assert load_parameter_file(cfg, BRIDGE_SIM_SCHEMA)["solver.substeps"] == 3
    # bad content is reported against road.file with the file's line
    bad = tmp_path / "bad.csv"
    bad.write_text("0,0\n1,0\nten,0\n30,0\n40,0\n")
    with pytest.raises(ParameterError) as err:
        load_parameter_file(write(tmp_path, f"road: {{profile: file, file: '{bad}'}}", "b.yaml"),
                            BRIDGE_SIM_SCHEMA)
    assert err.value.name == "road.file" and "line 3" in str(err.value)


def test_cli_bad_config_exits_nonzero_with_clear_message(tmp_path):
    path = write(tmp_path, "vehicle: {sprung_mass: -1500.0}")
    res = cli(path, "--out", tmp_path / "r.npz")
    assert res.returncode == 2
    assert "vehicle.sprung_mass" in res.stderr and "-1500.0" in res.stderr and "(0, inf)" in res.stderr
    assert "Traceback" not in res.stderr
    assert not (tmp_path / "r.npz").exists()
    res = cli(path, "--out", tmp_path / "r.npz", "--set", "vehicle.sprung_mass=1500.0", "--set", "gravty=1.0")
    assert res.returncode == 2 and "gravty" in res.stderr and "gravity" in res.stderr
    res = cli(tmp_path / "missing.yaml", "--out", tmp_path / "r.npz")
    assert res.returncode == 2 and "missing.yaml" in res.stderr and "Traceback" not in res.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text("bridge_sim:\n  ros__parameters:\n    bridge: [1, 2\n")
    res = cli(bad, "--out", tmp_path / "r.npz")
    assert res.returncode == 2 and "YAML" in res.stderr and "Traceback" not in res.stderr
    # an OUT that cannot be written is refused before the run, with its reason, leaving nothing
    folder = tmp_path / "a_file"
    folder.write_text("")
    res = cli(ROOT / "config/paper_verification.yaml", "--out", folder / "r.npz")
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    assert f"cannot write {folder / 'r.npz'}: {folder} is a file" in res.stderr, res.stderr
    assert "warning" not in res.stderr, res.stderr
    assert "bridge frequencies" not in res.stdout and folder.read_text() == ""



@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_cli_interrupted_mid_run_writes_nothing(tmp_path, sig):
    """Ctrl-C or SIGTERM during the run (the slow banded path, ~10 s): exit status 130,
    one line, no traceback, neither OUT nor its temporary file left."""
    from ros_helpers import signal_when

    out = tmp_path / "r.npz"
    partial = tmp_path / "r.npz.partial.npz"      # made just before the run
    code, err = signal_when([sys.executable, "-m", "vbi_ros.cli.simulate", str(ROOT / "config/paper.yaml"),
                             "--out", str(out), "--quiet", "--set", "solver.method=banded"],
                            partial.exists, sig, delay=0.5)
    assert code == 130, err
    assert "Traceback" not in err and err.strip().splitlines()[-1] == f"vbi-simulate: interrupted; {out} not written"
    assert sorted(p.name for p in tmp_path.iterdir()) == []



def test_stops_quietly_reports_and_restores_the_sigterm_handler(capsys):
    """The tools' ``main`` decorator: SIGTERM raises KeyboardInterrupt only while ``main``
    runs (the previous handler comes back: tests call the tools in-process), and an
    interruption that reaches ``main`` is one line and INTERRUPTED, not a traceback."""
    import threading

    from vbi_ros.cli import INTERRUPTED, stops_quietly

    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signal handlers can only be set from the main thread")
    before = signal.getsignal(signal.SIGTERM)
    during = []

    @stops_quietly("some-tool")
    def main():
        during.append(signal.getsignal(signal.SIGTERM))
        raise KeyboardInterrupt

    assert main() == INTERRUPTED
    assert capsys.readouterr().err == "some-tool: interrupted\n"
    assert during[0] not in (before, signal.SIG_DFL, signal.SIG_IGN)
    assert signal.getsignal(signal.SIGTERM) is before


def test_yaml_is_parsed_safely(tmp_path):
    path = tmp_path / "evil.yaml"
    path.write_text("bridge_sim:\n  ros__parameters:\n    road: {file: !!python/object/apply:os.system ['touch x']}\n")
    with pytest.raises(ParameterError):
        load_parameter_file(path, BRIDGE_SIM_SCHEMA)


def test_cli_writes_the_specified_arrays(tmp_path):
    out = tmp_path / "r.npz"
    res = cli(ROOT / "config/paper_verification.yaml", "--out", out, "--set", "vehicle.speed=10",
              "--set", "bridge.elements=20")
    assert res.returncode == 0, res.stderr
    assert "bridge frequencies" in res.stdout and "wall" in res.stdout
    r = np.load(out)
    # a fresh process: the wall time line reports the compiled kernels' one-time start-up
    # as part of it (numba's; a prebuilt module's load is too short to be reported)
    timing = re.search(r"over ([0-9.]+) s simulated in ([0-9.]+) s wall \(([0-9.]+)× real time(; ([0-9.]+) s of it "
                       r"the process's one-time compiler start-up, ([0-9]+)× without)?\)", res.stdout)
    assert timing, res.stdout
    sim, wall, rtf = map(float, timing.groups()[:3])
    assert sim == pytest.approx(r["t"][-1], abs=1e-3)
    # wall is printed to 1 ms: a run of ~0.1 s (prebuilt kernels) carries up to 0.5 % from that
    assert rtf == pytest.approx(sim / wall, rel=0.01 + 0.0005 / wall, abs=0.06)
    if timing.group(4) is not None:
        startup, without = float(timing.group(5)), float(timing.group(6))
        assert 0.0 < startup < wall
        # both printed to 1 ms: their difference (13 ms in a fresh clone's CI, where the
        # prebuilt module's load passed the 10 ms reporting limit) carries up to 1 ms
        assert without == pytest.approx(sim / (wall - startup), rel=0.02 + 0.001 / (wall - startup), abs=0.6)
    n = int(np.floor(30.0 / 10.0 / 1e-3 + 1e-9)) + 1
    for name in ("t", "x_center", "x_contact", "wheel_lift", "body_disp", "body_acc", "axle_disp",
                 "axle_acc", "contact_force", "bridge_mid_disp", "bridge_mid_acc"):
        assert r[name].shape == (n,), name
        assert np.all(np.isfinite(r[name])), name
    assert r["t"][0] == 0.0
    np.testing.assert_allclose(np.diff(r["t"]), 1e-3, rtol=1e-9)
    np.testing.assert_allclose(r["x_center"], 10.0 * r["t"], atol=1e-9)
    assert r["bridge_frequencies"].shape == (5,)
    assert json.loads(str(r["parameters"]))["vehicle.speed"] == 10.0
    # existing output is not overwritten silently; the refusal is all a refused run prints
    # (config/paper.yaml's 40 elements would warn of the element-passing comb)
    res = cli(ROOT / "config/paper.yaml", "--out", out)
    assert res.returncode == 2 and "exists" in res.stderr
    assert "warning" not in res.stderr, res.stderr


def test_cli_runs_the_two_axle_case_with_traffic(tmp_path):
    """config/two_axle.yaml with two traffic trucks behind: the body centre's and each axle's
    arrays over the whole pass (until the rear wheel leaves: (L + a)/v), the rear axle a
    behind the front one, the vehicle's own frequencies printed."""
    out = tmp_path / "r.npz"
    res = cli(ROOT / "config/two_axle.yaml", "--out", out, "--set", "traffic.count=2", "--set", "road.profile=smooth")
    assert res.returncode == 0, res.stderr
    assert "vehicle frequencies on a rigid road" in res.stdout and "2 traffic vehicles" in res.stdout
    r = np.load(out)
    n = int(np.floor((30.0 + 2.5) / 5.0 / 1e-3 + 1e-9)) + 1
    for name in ("t", "x_center", "body_acc", "pitch", "pitch_rate", "front_axle_acc", "rear_axle_acc",
                 "front_contact_force", "rear_contact_force", "front_contact_acc", "rear_contact_acc"):
        assert r[name].shape == (n,) and np.all(np.isfinite(r[name])), name
    np.testing.assert_allclose(r["front_x_center"] - r["rear_x_center"], 2.5, atol=1e-9)
    np.testing.assert_allclose(r["x_center"], r["front_x_center"] - 1.25, atol=1e-9)
    assert r["vehicle_frequencies"].shape == (4,) and int(r["traffic_count"]) == 2


# ------------------------------------------------------------- road factory (scenario)
def test_road_from_params_builds_each_kind(tmp_path):
    assert isinstance(road_from_params({"road.profile": "smooth"}), SmoothRoad)
    sine = road_from_params({"road.profile": "sine", "road.sine_amplitude": 0.002,
                             "road.sine_wavelength": 0.5})
    assert isinstance(sine, SineRoad) and sine.amplitude == 0.002 and sine.wavelength == 0.5
    params = {"road.profile": "iso8608", "road.iso_class": "D", "road.seed": 42,
              "road.min_wavenumber": 0.011, "road.max_wavenumber": 2.83, "road.harmonics": 50,
              "road.sine_amplitude": 1.0}          # keys of other kinds are ignored
    iso = road_from_params(params)
    ref = Iso8608Road("D", 42, 0.011, 2.83, 50)
    x = np.linspace(0, 30, 101)
    np.testing.assert_array_equal(iso.height(x), ref.height(x))
    path = tmp_path / "f.csv"
    path.write_text("x,r\n0,0\n1,0.001\n2,0\n3,0\n")
    road = road_from_params({"road.profile": "file", "road.file": str(path)})
    assert isinstance(road, FileRoad) and road.x_range == (0.0, 3.0)


def test_road_from_params_errors(tmp_path):
    with pytest.raises(ValueError, match="road.profile"):
        road_from_params({"road.profile": "cobblestone"})
    with pytest.raises(ValueError, match="road.profile"):
        road_from_params({})
    with pytest.raises(ValueError, match="road.sine_wavelength"):
        road_from_params({"road.profile": "sine", "road.sine_amplitude": 0.01})
    with pytest.raises(ValueError, match="missing.csv"):
        road_from_params({"road.profile": "file", "road.file": str(tmp_path / "missing.csv")})
    # the errors name the parameter (scenario owns the parameter names, not physics)
    with pytest.raises(ParameterError) as err:
        road_from_params({"road.profile": "sine", "road.sine_amplitude": 0.01})
    assert err.value.name == "road.sine_wavelength"
    with pytest.raises(ParameterError) as err:
        road_from_params({"road.profile": "cobblestone"})
    assert err.value.name == "road.profile"

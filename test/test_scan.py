"""End-to-end scans through DDS across processes (simulator and identifier as separate
processes started by the vbi-scan runner), against the bridge's true frequencies.

Issue criteria, paper's vehicle (wheel_two_mass, ζ = 0.2) at 5 m/s:
* smooth road: the crossing's estimate contains f_1..f_5 each within 1 % (its other
  peaks are not judged here: with 4 sub-steps per point-sampled 1 ms sample the bridge's
  modes above the 500 Hz Nyquist frequency alias into the band, and the 40-element mesh
  adds its comb, both of which the identifier's band, to 0.4 fs, shows; strays are
  measured on artifact-free records by bench/generalization.py and test_identification's
  modal-reference crossings: docs/identifier.md, "Limits");
* ISO 8608 class A (band 0.01-2.83 cycles/m): it contains f_3..f_5 within 1 %;
* at real-time factor 10 the identifier processes every sample (no drops, no gaps).
"""
import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from ros_helpers import UDP_ONLY, processes_with, ros_env, start_process, wait_exit, wait_for_output
from vbi_ros.physics.beam import analytical_frequencies

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[1]
TRUE_F = analytical_frequencies(30.0, 27.5e9, 0.175, 1000.0, 5)


def scan_config(tmp_path, sim_overrides, ident_overrides=None, config="paper.yaml") -> Path:
    """config/``config`` with bridge_sim's ``sim_overrides`` ("section.name": value) and
    the identifier's ``ident_overrides``, written to tmp_path/scan.yaml."""
    doc = yaml.safe_load((ROOT / "config" / config).read_text())
    for key, value in sim_overrides.items():
        section, name = key.split(".", 1) if "." in key else (None, key)
        target = doc["/**/bridge_sim"]["ros__parameters"]
        target = target.setdefault(section, {}) if section else target
        target[name] = value
    doc["/**/identifier"]["ros__parameters"].update(ident_overrides or {})
    cfg = tmp_path / "scan.yaml"
    cfg.write_text(yaml.safe_dump(doc))
    return cfg


def scan(tmp_path, sim_overrides, ident_overrides=None, timeout=120, extra=(), config="paper.yaml"):
    cfg = scan_config(tmp_path, sim_overrides, ident_overrides, config)
    out = tmp_path / "scan.json"
    res = subprocess.run([sys.executable, "-m", "vbi_ros.cli.scan", str(cfg), "--json", str(out),
                          "--timeout", str(timeout), *extra], env=ros_env(), capture_output=True, text=True,
                         timeout=timeout + 60)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "Traceback" not in res.stderr
    return json.loads(out.read_text()), res.stdout


def within(found, f, tol=0.01):
    return any(abs(g - f) <= tol * f for g in found)


def test_smooth_road_finds_first_five_modes(tmp_path):
    result, table = scan(tmp_path, {"road.profile": "smooth", "simulation.real_time_factor": 3.0})
    found = result["identified"]
    assert len(result["true_frequencies"]) == 5
    for f in TRUE_F:
        assert within(found, f), f"{f:.3f} Hz not within 1 % in {found}\n{table}"
    assert all(c == 0 for c in result["exit_codes"].values()), result["exit_codes"]


def test_iso_class_a_finds_modes_3_to_5(tmp_path):
    result, table = scan(tmp_path, {"road.profile": "iso8608", "road.iso_class": "A",
                                    "road.min_wavenumber": 0.01, "road.max_wavenumber": 2.83,
                                    "simulation.real_time_factor": 3.0})
    for f in TRUE_F[2:]:
        assert within(result["identified"], f), f"{f:.3f} Hz not within 1 %\n{table}"


@pytest.mark.realtime
def test_identifier_keeps_up_at_real_time_factor_10(tmp_path):
    """6001 samples in 0.6 s of wall time: the identifier's diagnostics account for every
    one (received on the bridge + gated off it) with no gap, duplicate or reordering."""
    result, _ = scan(tmp_path, {"road.profile": "smooth", "simulation.real_time_factor": 10.0})
    d = result["identifier_diagnostics"]
    assert int(d["samples_received"]) + int(d["off_bridge"]) == 6001, d
    assert int(d["gaps"]) == 0 and int(d["out_of_order"]) == 0 and int(d["duplicates"]) == 0, d
    assert within(result["identified"], TRUE_F[2])


def test_two_axle_residual_scan(tmp_path):
    """config/two_axle.yaml (two-axle vehicle on tyres, identifier on the residual of its
    front and rear contact responses, from the body and both axle IMUs): on a smooth road
    f_1..f_5 each within 1 %, every stamp of the three IMU topics joined."""
    result, table = scan(tmp_path, {"road.profile": "smooth", "simulation.real_time_factor": 3.0},
                         config="two_axle.yaml")
    d = result["identifier_diagnostics"]
    assert int(d["unmatched_stamps"]) == 0 and int(d["gaps"]) == 0, d
    for f in TRUE_F:
        assert within(result["identified"], f), f"{f:.3f} Hz not within 1 %\n{table}"


def test_residual_of_a_single_axle_vehicle_is_refused():
    """signal residual with axle_spacing 0: the identifier refuses to start, naming it."""
    res = subprocess.run([sys.executable, "-m", "vbi_ros.nodes.identifier", "--ros-args", "-p", "signal:=residual"],
                         env=ros_env(), capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "'axle_spacing' = 0.0" in res.stderr and "signal residual" in res.stderr, res.stderr


def test_scan_with_monitor_stores_every_pass(tmp_path):
    """vbi-scan --monitor with several passes: the monitor node stores every crossing the
    identifier published into its database (the live half of the monitoring issue)."""
    db = tmp_path / "monitoring.db"
    result, out = scan(tmp_path, {"road.profile": "smooth", "simulation.real_time_factor": 3.0,
                                  "vehicle.speed": 10.0}, extra=("--passes", "4", "--monitor", str(db)))
    assert result["monitor_crossings"] >= 4, out
    assert result["exit_codes"].get("monitor") == 0, result["exit_codes"]
    assert "monitor:" in out
    import sqlite3
    rows = sqlite3.connect(db).execute("SELECT COUNT(*), SUM(accepted) FROM crossings").fetchone()
    assert rows[0] == result["monitor_crossings"] and rows[1] == rows[0]


def test_live_damage_switch_with_monitor(tmp_path):
    """The live campaign: vbi-scan with 10 passes, --monitor and --damage-at-pass 5 (the
    file's 30 % loss over [13.5, 16.5] m, mode 1 -4 %), 10 m/s on the smooth road at 4x
    real time.  While it runs the database grows pass by pass; crossings 1-5 see the
    healthy bridge (the zones are set during pass 5 by a parameter client and bridge_sim
    applies them from pass 6), crossing 6 is the first damaged one, and the status of the
    mode at f_1 goes from OK to WARN/ERROR with the shift the physics gives."""
    import sqlite3
    import time

    from references import stepped_beam_frequencies

    doc = yaml.safe_load((ROOT / "config/paper.yaml").read_text())
    sim = doc["/**/bridge_sim"]["ros__parameters"]
    sim["road"]["profile"] = "smooth"
    sim["vehicle"]["speed"] = 10.0
    sim["simulation"]["real_time_factor"] = 4.0
    sim["bridge"]["damage"] = {"start": [13.5], "end": [16.5], "stiffness_loss": [0.3]}
    doc["/**/monitor"] = {"ros__parameters": {"baseline_crossings": 5, "false_alarm_rate": 0.01}}
    cfg = tmp_path / "live.yaml"
    cfg.write_text(yaml.safe_dump(doc))
    db = tmp_path / "monitoring.db"
    out = tmp_path / "scan.json"
    proc = subprocess.Popen([sys.executable, "-m", "vbi_ros.cli.scan", str(cfg), "--passes", "10",
                             "--damage-at-pass", "5", "--monitor", str(db), "--json", str(out), "--timeout", "120"],
                            env=ros_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    seen = []                       # crossings in the database while the scan runs
    deadline = time.monotonic() + 180
    while proc.poll() is None and time.monotonic() < deadline:
        if db.exists():
            try:
                seen.append(sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=1.0)
                            .execute("SELECT COUNT(*) FROM crossings").fetchone()[0])
            except sqlite3.Error:
                pass                # not initialised yet
        time.sleep(0.2)
    log = proc.communicate(timeout=30)[0]
    assert proc.returncode == 0, log[-4000:]
    assert "Traceback" not in log
    growing = sorted(set(seen))
    assert len(growing) >= 5 and growing[-1] >= 9, (growing, log[-3000:])      # seen growing
    assert "damage switched on during pass 5 (from pass 6 on)" in log
    # the change reaches bridge_sim during pass 5 and applies at the next pass start; on a
    # loaded machine the 0.75 s pass 5 may end before the parameter service answers, and
    # pass 7 is then the first damaged one (bridge_sim logs which)
    rebuilt = re.findall(r"pass (\d+): bridge rebuilt, EI -30 % on \[13.5, 16.5\] m", log)
    assert len(rebuilt) == 1 and rebuilt[0] in ("6", "7"), log[-3000:]
    first = int(rebuilt[0])                                          # first damaged pass
    assert "monitor: 10 crossings" in log

    result = json.loads(out.read_text())
    beam = {"length": 30.0, "elastic_modulus": 27.5e9, "second_moment_of_area": 0.175, "mass_per_length": 1000.0}
    healthy, damaged = stepped_beam_frequencies(beam, (), 5), stepped_beam_frequencies(beam, [(13.5, 16.5, 0.3)], 5)
    assert result["healthy_frequencies"] == pytest.approx(healthy, rel=1e-4)
    assert result["true_frequencies"] == pytest.approx(damaged, rel=1e-4)

    con = sqlite3.connect(db)
    assert con.execute("SELECT COUNT(*), SUM(accepted) FROM crossings").fetchone() == (10, 10)
    mode1 = con.execute("SELECT mode FROM baselines WHERE ABS(frequency / ? - 1) < 0.05", (healthy[0],)).fetchone()[0]
    peak = dict(con.execute("SELECT crossing, AVG(frequency) FROM peaks WHERE mode = ? GROUP BY crossing", (mode1,)))
    drop = damaged[0] / healthy[0] - 1.0                                   # -4.0 %
    assert all(abs(peak[c] / peak[1] - 1) < 1e-3 for c in range(1, first)), peak   # healthy passes
    assert all(peak[c] / peak[1] - 1 == pytest.approx(drop, abs=0.005) for c in range(first, 11)), peak
    levels = dict(con.execute("SELECT crossing, level FROM mode_status WHERE mode = ?", (mode1,)))
    assert 5 in levels and all(lv == 0 for c, lv in levels.items() if c < first), levels   # OK while healthy
    assert levels[10] == 2 and all(levels[c] >= 1 for c in range(first + 1, 11)), levels   # WARN, then ERROR
    shift = con.execute("SELECT shift FROM mode_status WHERE mode = ? AND crossing = 10", (mode1,)).fetchone()[0]
    assert shift == pytest.approx(drop, abs=0.005)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_scan_without_end_stopped_by_a_signal(tmp_path, sig):
    """``--passes 0`` (crossings until stopped), recorded, and SIGINT or SIGTERM to vbi-scan
    alone once the second crossing has ended: the nodes are stopped in order (none left
    running), the crossings identified so far are printed, the bag is complete, exit status
    130, no traceback."""
    from vbi_ros import bag as bagmod

    marker = f"VBI_SCAN_TEST={tmp_path.name}"
    # UDP only: after a failure the nodes left running are SIGKILLed (ros_helpers.UDP_ONLY)
    env = dict(ros_env(extra=UDP_ONLY), VBI_SCAN_TEST=tmp_path.name)
    bag = tmp_path / "bag"
    cfg = scan_config(tmp_path, {"simulation.real_time_factor": 3.0})
    proc = start_process([sys.executable, "-m", "vbi_ros.cli.scan", str(cfg), "--passes", "0", "--record", str(bag)],
                         env, tmp_path / "logs")
    try:
        assert wait_for_output(proc, "crossing 2 ended", 120.0), proc.output()[1][-3000:]
        proc.popen.send_signal(sig)
        code = wait_exit(proc, 60.0)
    finally:
        if proc.alive():
            proc.popen.kill()
        left = processes_with(marker)
        for pid in left:        # with --passes 0 they would run until the suite ends
            os.kill(pid, signal.SIGKILL)
    out, err = proc.output()
    assert left == [], "nodes left running"
    assert code == 130, err[-3000:]
    assert "Traceback" not in out + err, err[-3000:]
    assert "vbi-scan: interrupted; stopping the nodes" in out and "scan interrupted in" in out, out
    assert re.search(r"^ +3 +34\.4593 +34\.\d+", out, re.M), out       # mode 3 identified
    assert bagmod.BagReader(bag).message_count > 1000

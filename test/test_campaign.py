"""vbi-campaign (a small campaign end to end) and vbi-plot --database."""
from __future__ import annotations

import csv
import json
import re
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from vbi_ros.campaign import campaign_specs
from vbi_ros.cli import campaign as campaign_cli
from vbi_ros.cli import plot as plot_cli
from vbi_ros.monitoring import MONITOR_SCHEMA, Monitor, MonitoringStore
from vbi_ros.params import load_parameter_file, safe_load
from vbi_ros.scenario import BRIDGE_SIM_SCHEMA

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "config" / "paper.yaml"
MONITOR_SECTION = """
/**/monitor:
  ros__parameters:
    baseline_crossings: 5
    false_alarm_rate: 0.01
"""


@pytest.fixture(scope="module")
def config(tmp_path_factory):
    """The paper's case (5 m/s, ISO A road) with a short monitoring baseline.  (At 10 m/s the
    ISO A road's content reaches 28 Hz and the identifier, rightly, rarely reports mode 3.)"""
    path = tmp_path_factory.mktemp("cfg") / "campaign.yaml"
    path.write_text(PAPER.read_text() + MONITOR_SECTION)
    return path


@pytest.fixture(scope="module")
def campaign(config, tmp_path_factory):
    out = tmp_path_factory.mktemp("campaign")
    code = campaign_cli.main([str(config), "--passes", "8", "--out", str(out), "--workers", "0", "--seed", "3"])
    assert code == 0
    return out


def test_campaign_outputs(campaign):
    rows = list(csv.DictReader(open(campaign / "passes.csv")))
    assert [int(r["index"]) for r in rows] == list(range(1, 9))
    speeds = [float(r["speed"]) for r in rows]
    assert all(4.5 <= v <= 5.5 for v in speeds) and len(set(speeds)) == 8
    seeds = {r["road_seed"] for r in rows}
    assert len(seeds) == 8                      # a new ISO 8608 road per pass
    assert all(r["damaged"] == "False" for r in rows)
    summary = json.loads((campaign / "summary.json").read_text())
    assert summary["counts"]["accepted"] == 8 and summary["counts"]["rejected"] == 0
    assert summary["modes"] and summary["first_alarm"] is None
    assert (campaign / "trend.png").stat().st_size > 10_000
    # the database is the node's: the library reopens it and continues
    with MonitoringStore(campaign / "monitoring.db") as store:
        mon = Monitor(store, MONITOR_SCHEMA.resolve({"baseline_crossings": 5, "false_alarm_rate": 0.01}))
        assert mon.accepted == 8 and len(mon.statuses()) == len(summary["modes"])
        peaks = store.query("SELECT COUNT(*) FROM peaks")[0][0]
        assert peaks == sum(len(r["frequencies"].split()) for r in rows)


def test_campaign_is_reproducible_and_matches_the_identifier(config, campaign, tmp_path):
    """Pass 5 again on its own: the same identified frequencies (each pass is a pure
    function of its spec), and those are analyse_record's on the same signal."""
    from vbi_ros.campaign import run_pass
    from vbi_ros.nodes.identifier_schema import IDENTIFIER_NODE_SCHEMA

    base = load_parameter_file(config, BRIDGE_SIM_SCHEMA)
    ident = load_parameter_file(config, IDENTIFIER_NODE_SCHEMA)
    spec = campaign_specs(base, 8, seed=3)[4]
    r = run_pass(base, ident, spec, 1e-5)
    row = list(csv.DictReader(open(campaign / "passes.csv")))[4]
    assert " ".join(f"{f:.4f}" for f in r.frequencies) == row["frequencies"]


def test_campaign_refuses_to_replace_or_overwrite_foreign(config, campaign, tmp_path):
    assert campaign_cli.main([str(config), "--passes", "2", "--out", str(campaign), "--workers", "0"]) == 2
    foreign = tmp_path / "monitoring.db"
    foreign.write_text("not a database\n")
    code = campaign_cli.main([str(config), "--passes", "2", "--out", str(tmp_path), "--workers", "0",
                              "--overwrite"])
    assert code == 2 and foreign.read_text() == "not a database\n"


def test_campaign_bad_arguments(config, tmp_path, capsys):
    assert campaign_cli.main([str(config), "--passes", "0", "--out", str(tmp_path)]) == 2
    assert "--passes" in capsys.readouterr().err
    code = campaign_cli.main([str(config), "--passes", "3", "--out", str(tmp_path), "--set", "vehicle.speed=-1"])
    assert code == 2 and "vehicle.speed" in capsys.readouterr().err
    # --damage-at switches the configured zones on: a configuration without one is refused
    code = campaign_cli.main([str(config), "--passes", "3", "--damage-at", "1", "--out", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err
    assert "--damage-at" in err and "bridge.damage.start is empty" in err and "Traceback" not in err
    assert not (tmp_path / "monitoring.db").exists()
    zone = ["--set", "bridge.damage.start=[13.5]", "--set", "bridge.damage.end=[16.5]",
            "--set", "bridge.damage.stiffness_loss=[0.3]"]
    code = campaign_cli.main([str(config), "--passes", "3", "--damage-at", "3", "--out", str(tmp_path), *zone])
    assert code == 2 and "integer in [0, 2]" in capsys.readouterr().err


def test_campaign_on_dask(config, tmp_path):
    """Two passes on a one-worker LocalCluster, as a console script (progress bar off
    without a terminal)."""
    pytest.importorskip("dask.distributed")
    exe = Path(sys.executable).parent / "vbi-campaign"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "vbi_ros.cli.campaign"]
    proc = subprocess.run(cmd + [str(config), "--passes", "2", "--out", str(tmp_path), "--workers", "1"],
                          capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "2 passes" in proc.stdout and "Traceback" not in proc.stderr
    db = sqlite3.connect(tmp_path / "monitoring.db")
    assert db.execute("SELECT COUNT(*) FROM crossings").fetchone()[0] == 2



@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_campaign_interrupted_keeps_the_finished_passes(config, tmp_path, sig):
    """Ctrl-C or SIGTERM after the first pass is stored: exit status 130, one line naming
    the passes kept, no traceback, and a valid database holding exactly those passes."""
    from ros_helpers import signal_when

    db = tmp_path / "monitoring.db"

    def stored() -> int:
        try:
            with sqlite3.connect(f"file:{db}?mode=ro", uri=True) as con:
                return con.execute("SELECT COUNT(*) FROM crossings").fetchone()[0]
        except sqlite3.Error:       # not created yet
            return 0

    code, err = signal_when([sys.executable, "-m", "vbi_ros.cli.campaign", str(config), "--passes", "50",
                             "--out", str(tmp_path), "--workers", "0"], lambda: stored() >= 1, sig)
    assert code == 130, err
    assert "Traceback" not in err, err
    kept = int(re.search(r"vbi-campaign: interrupted after (\d+) passes; .*monitoring.db holds them", err).group(1))
    with MonitoringStore(db, read_only=True) as store:
        assert 1 <= kept < 50 and store.counts()["crossings"] == kept
    assert not (tmp_path / "summary.json").exists() and not (tmp_path / "passes.csv").exists()


def test_vbi_plot_database(campaign, tmp_path, capsys):
    out = tmp_path / "trend.png"
    assert plot_cli.main(["--database", str(campaign / "monitoring.db"), "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000
    assert plot_cli.main(["--database", str(campaign / "monitoring.db"), "--out", str(out)]) == 1
    assert "exists" in capsys.readouterr().err
    bad = tmp_path / "bad.db"
    bad.write_bytes(b"\x00" * 4096)
    assert plot_cli.main(["--database", str(bad), "--out", str(tmp_path / "x.png")]) == 1
    err = capsys.readouterr().err
    assert str(bad) in err and "Traceback" not in err


DAMAGE_MONITOR = {"baseline_crossings": 8, "false_alarm_rate": 1e-3}


def damaged_config(tmp_path, zones):
    """config/paper.yaml on the smooth road with damage ``zones`` = [(start, end, loss)] in
    its bridge_sim section and a monitor of :data:`DAMAGE_MONITOR`."""
    doc = safe_load(PAPER.read_text())
    sim = doc["/**/bridge_sim"]["ros__parameters"]
    sim["road"]["profile"] = "smooth"
    sim["bridge"]["damage"] = {"start": [z[0] for z in zones], "end": [z[1] for z in zones],
                               "stiffness_loss": [z[2] for z in zones]}
    doc["/**/monitor"] = {"ros__parameters": dict(DAMAGE_MONITOR)}
    cfg = tmp_path / "damaged.yaml"
    cfg.write_text(yaml.safe_dump(doc))
    return cfg


def test_campaign_detects_damage(tmp_path):
    """A 30 % stiffness loss over [13.5, 16.5] m (mode 1 −4.0 % by the stepped-beam
    solution) switched on after pass 12 of 20 (5 m/s ± 10 %, smooth road): passes 1-12
    simulate the healthy bridge and 13-20 the configured zone; no alarm before the damage,
    an alarm on the mode nearest f_1 within 6 passes after it, with the physics' shift.

    The monitor: 8 baseline crossings, 1e-3 false alarms per crossing and mode (no false
    alarm in 6 × 40 healthy passes of this case; at 10 m/s the pair halves f_n ± n·v/(2L)
    of modes 2-3 move with the speed and such short baselines false-alarm)."""
    from references import stepped_beam_frequencies

    cfg = damaged_config(tmp_path, [(13.5, 16.5, 0.3)])
    out = tmp_path / "c"
    assert campaign_cli.main([str(cfg), "--passes", "20", "--damage-at", "12", "--out", str(out),
                              "--workers", "0"]) == 0
    rows = list(csv.DictReader(open(out / "passes.csv")))
    assert [r["damaged"] for r in rows] == ["False"] * 12 + ["True"] * 8
    beam = {"length": 30.0, "elastic_modulus": 27.5e9, "second_moment_of_area": 0.175, "mass_per_length": 1000.0}
    healthy = stepped_beam_frequencies(beam, (), 5)
    damaged = stepped_beam_frequencies(beam, [(13.5, 16.5, 0.3)], 5)
    for r in rows:          # the simulated bridge of each pass: healthy, then the configured zone
        truth = [float(f) for f in r["bridge_frequencies"].split()]
        assert truth == pytest.approx(damaged if r["damaged"] == "True" else healthy, rel=1e-4)
    summary = json.loads((out / "summary.json").read_text())
    first = summary["first_alarm"]
    assert first is not None and 12 < first["pass"] <= 18, first
    alarmed = [m for m in summary["modes"] if m["level"] == "ERROR"]
    drop = damaged[0] / healthy[0] - 1.0                      # −4.0 %
    assert any(abs(m["baseline_hz"] / healthy[0] - 1) < 0.05 and m["shift"] == pytest.approx(drop, abs=0.005)
               for m in alarmed), alarmed

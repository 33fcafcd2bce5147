"""Progress and limits on long work.

vbi-simulate shows a progress bar on a terminal only (tqdm on stderr), fed by
VbiStepper.run(progress=...) whose chunked integration gives the same samples.

A pass too big for the memory is refused up front (vbi_ros.scenario.check_memory):
exit 2 and one line naming the parameter, the size needed and the allowed range, in
vbi-simulate and in the bridge_sim node; the estimate bounds what a pass really allocates
(tracemalloc) and its advice is right (the suggested value fits, one step beyond does not).
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
import tracemalloc
from pathlib import Path

import pytest

from vbi_ros.cli import simulate as simulate_cli
from vbi_ros.params import ParameterError, load_parameter_file
from vbi_ros.scenario import (
    BRIDGE_SIM_SCHEMA,
    MEMORY_FIXED,
    check_memory,
    memory_estimate,
    memory_per_sample,
    memory_per_step,
)

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "config" / "paper.yaml"
GiB = 2**30


def params(*overrides):
    return load_parameter_file(PAPER, BRIDGE_SIM_SCHEMA, list(overrides))


def test_vbi_simulate_refuses_a_time_step_that_needs_terabytes(tmp_path, capsys):
    out = tmp_path / "r.npz"
    code = simulate_cli.main([str(PAPER), "--out", str(out), "--set", "solver.time_step=1e-9"])
    err = capsys.readouterr().err
    assert code == 2 and not out.exists()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("vbi-simulate: configuration error: parameter 'solver.time_step' = 1e-09 is invalid")
    # 6001 × 10^6 samples × 4 sub-steps × 400 B: about 8.7 TiB
    assert re.search(r"needs about [0-9.]+ TiB of memory", lines[0]), lines[0]
    assert "allowed: double >= " in lines[0] and "solver.substeps = 4" in lines[0]


def test_the_advice_is_right():
    available = 1 * GiB
    p = params("solver.time_step=1e-6")
    with pytest.raises(ParameterError) as exc:
        check_memory(p, available)
    assert exc.value.name == "solver.time_step"
    dt_min = float(re.search(r">= ([0-9.e+-]+) s", exc.value.allowed).group(1))
    check_memory(params(f"solver.time_step={dt_min * 1.01!r}"), available)       # the advice fits
    with pytest.raises(ParameterError):
        check_memory(params(f"solver.time_step={dt_min * 0.95!r}"), available)

    # too many sub-steps: the largest count that fits is named, one more does not fit
    p = params("solver.time_step=1e-4", "solver.substeps=1000")
    with pytest.raises(ParameterError) as exc:
        check_memory(p, available)
    assert exc.value.name == "solver.substeps"
    most = int(re.search(r"\[1, (\d+)\]", exc.value.allowed).group(1))
    check_memory(params("solver.time_step=1e-4", f"solver.substeps={most}"), available)
    with pytest.raises(ParameterError):
        check_memory(params("solver.time_step=1e-4", f"solver.substeps={most + 1}"), available)


@pytest.mark.parametrize("overrides", [
    ("vehicle.model=two_mass", "road.profile=smooth", "solver.substeps=4"),
    ("vehicle.model=wheel_two_mass", "road.profile=iso8608", "solver.substeps=1"),
    ("bridge.model=modal", "road.profile=smooth", "solver.substeps=2"),
    ("bridge.model=modal", "road.profile=iso8608", "solver.substeps=4"),
    ("vehicle.model=two_axle", "vehicle.axle_spacing=2.5", "vehicle.front_axle_distance=1.25",
     "vehicle.pitch_inertia=2200.0", "bridge.model=modal", "road.profile=smooth", "solver.substeps=2"),
])
def test_estimate_bounds_what_a_pass_allocates(overrides):
    """tracemalloc peak of whole passes (numpy allocations are traced) below the estimate,
    and the estimate's growth per sample within 35 % of the measured growth."""
    simulate_cli.simulate(params(*overrides, "simulation.duration=0.01"))     # kernels compiled
    peaks, estimates = [], []
    for duration in (20.0, 40.0):     # beyond the growth of the road's work blocks
        p = params(*overrides, f"simulation.duration={duration}")
        tracemalloc.start()
        try:
            simulate_cli.simulate(p)
            peaks.append(tracemalloc.get_traced_memory()[1])
        finally:
            tracemalloc.stop()
        estimates.append(memory_estimate(p))
        assert peaks[-1] < estimates[-1], (duration, peaks[-1], estimates[-1])
    samples = 20000
    measured = (peaks[1] - peaks[0]) / samples
    estimated = (estimates[1] - estimates[0]) / samples
    sub = p["solver.substeps"]
    assert estimated == pytest.approx(sub * memory_per_step(p) + memory_per_sample(p))
    assert measured == pytest.approx(estimated, rel=0.35), (measured, estimated)
    assert estimates[0] - MEMORY_FIXED < 3 * peaks[0]


@pytest.mark.ros
def test_bridge_sim_refuses_at_start_up(env, tmp_path):
    from ros_helpers import reap, start_node_module

    proc = start_node_module("vbi_ros.nodes.bridge_sim", None, env, tmp_path,
                             ros_args=["--params-file", str(PAPER), "-p", "solver.time_step:=1e-9"])
    try:
        code = proc.popen.wait(timeout=120)
    finally:
        reap([proc])
    out, err = proc.output()
    assert code == 2, out + err
    assert "Traceback" not in err and "MemoryError" not in err
    assert "parameter 'solver.time_step' = 1e-09 is invalid: the pass needs about" in err, err


def test_chunked_run_gives_the_same_samples(monkeypatch):
    """run(progress) integrates in chunks of PROGRESS_CHUNK samples between reports: the
    samples are bit for bit those of one chunk, and the reports add up to the pass."""
    from vbi_ros.physics import vbi
    from vbi_ros.scenario import stepper_from_params

    p = params("simulation.duration=1.0", "solver.substeps=2")
    whole = stepper_from_params(p).run()
    monkeypatch.setattr(vbi, "PROGRESS_CHUNK", 97)
    reports = []
    stepper = stepper_from_params(p)
    chunked = stepper.run(progress=reports.append)
    assert sum(reports) == stepper.n_samples == whole["t"].size and len(reports) > 10
    for name in whole:
        assert (chunked[name] == whole[name]).all(), name


def _simulate_cmd(out):
    return [sys.executable, "-m", "vbi_ros.cli.simulate", str(PAPER), "--out", str(out),
            "--set", "simulation.duration=2.0"]


def test_progress_bar_on_a_terminal_only(tmp_path):
    import fcntl
    import pty
    import struct
    import termios

    env = dict(os.environ, PYTHONPATH=str(REPO))
    # stderr a pipe: no bar
    proc = subprocess.run(_simulate_cmd(tmp_path / "a.npz"), env=env, capture_output=True, text=True,
                          timeout=300)
    # (paper.yaml's 40-element mesh gets its element-passing warning; no bar, no carriage return)
    assert proc.returncode == 0 and "sample" not in proc.stderr and "\r" not in proc.stderr, proc.stderr
    # stderr a terminal: tqdm's bar, counting samples up to the pass's 2001
    leader, follower = pty.openpty()
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))   # 24 x 100 terminal
    try:
        proc = subprocess.run(_simulate_cmd(tmp_path / "b.npz"), env=env, stdout=subprocess.PIPE,
                              stderr=follower, timeout=300)
        os.close(follower)
        follower = None
        text = b""
        while True:
            try:
                chunk = os.read(leader, 65536)
            except OSError:
                break
            if not chunk:
                break
            text += chunk
    finally:
        os.close(leader)
        if follower is not None:
            os.close(follower)
    assert proc.returncode == 0
    bar = text.decode(errors="replace")
    assert "vbi-simulate:" in bar and "2.00k/2.00k" in bar and "sample" in bar, bar

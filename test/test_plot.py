"""``vbi-plot`` (vbi_ros.cli.plot) on small synthetic bags, run as a subprocess.

The bag is written here with vbi_ros.bag.BagWriter and rclpy.serialization: 2 s of body and
axle Imu at 1 kHz (a few sinusoids + g), bridge/modal_frequencies,
identification/crossing_frequencies and 100 Hz odometry.  Damaged copies (truncated,
bit-flipped, empty), a missing file, a bag without Imu and an existing output must each
give exit status 1 and one line naming the file, never a traceback."""
from __future__ import annotations

import json
import struct
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("matplotlib")

from ros_helpers import default_sigint  # noqa: E402
from vbi_ros import bag as bagmod  # noqa: E402
from vbi_ros.cli.plot import DPI, FIGSIZE_ROAD, FIGSIZE_SMOOTH  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
G = 9.81
RATE = 1000.0
DURATION = 2.0
SPEED = 5.0
MODAL = [3.8288, 15.3152, 34.4593, 61.2612, 95.7216]
IDENTIFIED = [34.36, 61.03, 95.25]
ROAD_SIZE = (round(FIGSIZE_ROAD[0] * DPI), round(FIGSIZE_ROAD[1] * DPI))
SMOOTH_SIZE = (round(FIGSIZE_SMOOTH[0] * DPI), round(FIGSIZE_SMOOTH[1] * DPI))


def _stamp(t: float):
    from builtin_interfaces.msg import Time
    sec = int(np.floor(t))
    return Time(sec=sec, nanosec=int(round((t - sec) * 1e9)))


def _array(values, label):
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension
    m = Float64MultiArray()
    m.layout.dim = [MultiArrayDimension(label=label, size=len(values), stride=len(values))]
    m.data = [float(v) for v in values]
    return m


def write_bag(path: Path, *, imu: bool = True, custom_data=None, compression="zstd",
              duration: float = DURATION) -> Path:
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu

    t = np.arange(int(duration * RATE)) / RATE
    body = 0.3 * np.sin(2 * np.pi * 1.7 * t) + 1e-3 * np.sin(2 * np.pi * 34.4 * t) \
        + 3e-4 * np.sin(2 * np.pi * 61.0 * t)
    axle = 1.5 * np.sin(2 * np.pi * 9.0 * t) + 0.05 * np.sin(2 * np.pi * 95.0 * t)
    with bagmod.BagWriter(path, compression=compression, custom_data=custom_data) as w:
        ns = lambda s: int(round(s * 1e9)) + 1_000_000_000  # noqa: E731 - log time, ns
        modal = w.add_topic("/bridge/modal_frequencies", "std_msgs/msg/Float64MultiArray")
        w.write(modal, ns(0.0), serialize_message(_array(MODAL, "frequency_hz")))
        if imu:
            cb = w.add_topic("/vehicle/body/imu", "sensor_msgs/msg/Imu")
            ca = w.add_topic("/vehicle/axle/imu", "sensor_msgs/msg/Imu")
        co = w.add_topic("/vehicle/odom", "nav_msgs/msg/Odometry")
        for k, tk in enumerate(t):
            if imu:
                for cid, value, frame in ((cb, body[k], "vehicle_body"), (ca, axle[k], "vehicle_axle")):
                    m = Imu()
                    m.header.stamp, m.header.frame_id = _stamp(tk), frame
                    m.orientation_covariance[0] = -1.0
                    m.linear_acceleration.z = float(value + G)
                    w.write(cid, ns(tk), serialize_message(m), sequence=k)
            if k % 10 == 0:
                o = Odometry()
                o.header.stamp, o.header.frame_id = _stamp(tk), "bridge"
                o.pose.pose.position.x = SPEED * tk
                o.twist.twist.linear.x = SPEED
                w.write(co, ns(tk), serialize_message(o))
        cc = w.add_topic("/identification/crossing_frequencies", "std_msgs/msg/Float64MultiArray")
        w.write(cc, ns(duration), serialize_message(_array(IDENTIFIED, "frequency_hz")))
    return path


def run_plot(*args, timeout=60):
    return subprocess.run([sys.executable, "-m", "vbi_ros.cli.plot", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, cwd=REPO)


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    return struct.unpack(">II", data[16:24])


@pytest.fixture(scope="module")
def good_bag(tmp_path_factory):
    return write_bag(tmp_path_factory.mktemp("plot") / "crossing")


def test_plot_rough_road_from_default_config(good_bag, tmp_path):
    out = tmp_path / "fig.png"
    r = run_plot(good_bag, "--out", out)
    assert r.returncode == 0, r.stderr
    assert out.stat().st_size > 50_000
    assert png_size(out) == ROAD_SIZE          # with the wheel-path panel (paper.yaml: ISO road)
    assert not list(tmp_path.glob(".*partial"))



#: vbi-plot with a SIGTERM (or SIGINT) sent to itself at one moment of its work: while the
#: bag is read, or in the middle of writing the figure (after some bytes are on disk)
INTERRUPT_AT = """
import os, signal, sys
import matplotlib.figure
import vbi_ros.plot.recording as recording
from vbi_ros.cli.plot import main
sig, when = getattr(signal, sys.argv[1]), sys.argv[2]
if when == "reading":
    real = recording.read_recording
    def read_recording(path):
        os.kill(os.getpid(), sig)
        return real(path)
    recording.read_recording = read_recording
else:
    def savefig(self, fname, **kwargs):
        with open(fname, "wb") as fh:
            fh.write(b"half a figure")
        os.kill(os.getpid(), sig)
    matplotlib.figure.Figure.savefig = savefig
sys.exit(main(sys.argv[3:]))
"""


@pytest.mark.parametrize("sig,when", [("SIGTERM", "reading"), ("SIGTERM", "saving"), ("SIGINT", "saving")])
def test_plot_interrupted_writes_nothing(good_bag, tmp_path, sig, when):
    """Ctrl-C or SIGTERM while reading or while writing the figure: exit status 130, one
    line, no traceback, neither the figure nor its temporary file left."""
    out = tmp_path / "fig.png"
    r = subprocess.run([sys.executable, "-c", INTERRUPT_AT, sig, when, str(good_bag), "--out", str(out)],
                       capture_output=True, text=True, timeout=60, cwd=REPO,
                       preexec_fn=default_sigint)
    assert r.returncode == 130, r.stderr
    assert "Traceback" not in r.stderr and r.stderr.strip() == "vbi-plot: interrupted", r.stderr
    assert list(tmp_path.iterdir()) == []


def test_plot_smooth_road_single_mcap_overwrite(good_bag, tmp_path):
    cfg = tmp_path / "smooth.yaml"
    cfg.write_text("bridge_sim:\n  ros__parameters:\n    road:\n      profile: smooth\n")
    out = tmp_path / "smooth.png"
    out.write_bytes(b"old")
    r = run_plot(good_bag / "crossing_0.mcap", "--out", out, "--config", cfg, "--overwrite")
    assert r.returncode == 0, r.stderr
    assert png_size(out) == SMOOTH_SIZE        # no road panel on a smooth road


def test_plot_parameters_from_bag_custom_data(tmp_path):
    params = {"road.profile": "sine", "road.sine_amplitude": 0.002, "road.sine_wavelength": 0.5,
              "vehicle.speed": SPEED}
    bag = write_bag(tmp_path / "sine", custom_data={"bridge_sim_parameters": json.dumps(params)},
                    compression="none", duration=0.5)
    out = tmp_path / "sine.png"
    r = run_plot(bag, "--out", out)
    assert r.returncode == 0, r.stderr
    assert png_size(out) == ROAD_SIZE


def _flip(src: Path, dst: Path) -> None:
    data = bytearray(src.read_bytes())
    data[len(data) // 2] ^= 0x10
    dst.write_bytes(bytes(data))


def test_bad_inputs_exit_1_naming_the_file(good_bag, tmp_path):
    src = good_bag / "crossing_0.mcap"
    cases = {}
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(src.read_bytes()[: src.stat().st_size * 2 // 3])
    cases["truncated"] = (truncated, truncated.name, "truncated")
    flipped = tmp_path / "bitflip.mcap"
    _flip(src, flipped)
    cases["bitflip"] = (flipped, flipped.name, "corrupt")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    cases["empty"] = (empty, empty.name, "empty")
    missing = tmp_path / "missing.mcap"
    cases["missing"] = (missing, missing.name, "no such file")
    noimu = write_bag(tmp_path / "noimu", imu=False, duration=0.2)
    cases["no-imu"] = (noimu, noimu.name, "no Imu data")
    existing = tmp_path / "exists.png"
    existing.write_bytes(b"keep me")
    cases["existing-output"] = (good_bag, existing.name, "--overwrite")
    unwritable = tmp_path / "no_such_dir" / "fig.png"
    cases["unwritable-output"] = (good_bag, str(unwritable), "does not exist")

    def one(item):
        name, (bag, _, _) = item
        out = {"existing-output": existing, "unwritable-output": unwritable}.get(name, tmp_path / f"{name}.png")
        return name, out, run_plot(bag, "--out", out)

    with ThreadPoolExecutor(max_workers=4) as pool:
        results = list(pool.map(one, cases.items()))
    for name, out, r in results:
        _, needle, reason = cases[name]
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 1, (name, r.returncode, r.stderr)
        assert "Traceback" not in r.stderr + r.stdout, (name, r.stderr)
        assert len(lines) == 1 and lines[0].startswith("vbi-plot: error: "), (name, r.stderr)
        assert needle in lines[0] and reason in lines[0], (name, lines[0])
        if name != "existing-output":
            assert not out.exists(), name
    assert existing.read_bytes() == b"keep me"


def test_usage_errors_exit_2(good_bag, tmp_path):
    for args in ([good_bag], [good_bag, "--out", tmp_path / "fig.xyz"]):
        r = run_plot(*args)
        assert r.returncode == 2 and "--out" in r.stderr and "Traceback" not in r.stderr, r.stderr

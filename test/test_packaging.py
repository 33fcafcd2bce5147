"""Packaging: a plain ``pip install .`` into a fresh virtual environment that already has
the ROS 2 wheels (requirements.txt's ``ros-jazzy-*`` lines) gives working executables.

The venv has no system site-packages and nothing from this repository's .venv: pip
resolves setup.py's ``install_requires`` from the package index, as a user's would (about
a minute, most of it downloading).  Then every console script answers ``--help`` (exit 0,
a usage text, no ROS started), ``vbi-simulate`` runs a short simulation (numpy, scipy,
numba), ``vbi-bag info`` reads the shipped bag (mcap, zstandard), ``foxglove_bridge``
without the ``[foxglove]`` extra says how to install it, and ``pip check`` finds every
requirement satisfied.  package.xml names the licence of LICENSE and every ROS package
the code imports.
"""
from __future__ import annotations

import ast
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from colcon_ws import repo_files

REPO = Path(__file__).resolve().parents[1]
PIP_TIMEOUT = 600


def _entry_points() -> list[str]:
    """Console script names declared in setup.py."""
    tree = ast.parse((REPO / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict) and any(isinstance(k, ast.Constant) and k.value == "console_scripts"
                                              for k in node.keys):
            scripts = node.values[[k.value for k in node.keys].index("console_scripts")]
            return [ast.literal_eval(e).split("=")[0].strip() for e in scripts.elts]
    raise AssertionError("no console_scripts in setup.py")


def _ros_requirements() -> list[str]:
    return [line.strip() for line in (REPO / "requirements.txt").read_text().splitlines()
            if line.strip().startswith("ros-jazzy-")]


@pytest.fixture(scope="module")
def fresh_venv(tmp_path_factory):
    """A clone-like copy of the repository and a fresh venv with the ROS wheels, then
    ``pip install .`` run in that copy."""
    root = tmp_path_factory.mktemp("fresh")
    src = root / "src"
    for rel in repo_files():
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / rel, src / rel)
    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=120)
    pip = [str(venv / "bin" / "python"), "-m", "pip", "--disable-pip-version-check", "-q"]
    # one resolution for both steps (the ROS wheels, then `pip install .`): what is not a
    # dependency of the ROS wheels must come from setup.py's install_requires; --no-compile:
    # byte-compiling every installed module (numpy, scipy, numba, rclpy ...) took 30 of the
    # fixture's 70 s, the few processes below compile what they import for 5 s
    proc = subprocess.run(pip + ["install", "--no-compile", *_ros_requirements(), "."], cwd=src, capture_output=True,
                          text=True, timeout=PIP_TIMEOUT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return venv, src


@pytest.mark.slow
def test_pip_install_gives_every_executable(fresh_venv, tmp_path):
    venv, src = fresh_venv
    bin_dir = venv / "bin"
    check = subprocess.run([str(bin_dir / "python"), "-m", "pip", "check"], capture_output=True, text=True,
                           timeout=120)
    assert check.returncode == 0, check.stdout + check.stderr
    env = {"PATH": f"{bin_dir}:/usr/bin:/bin", "HOME": str(tmp_path)}   # nothing else of ours
    helps = {name: subprocess.Popen([str(bin_dir / name), "--help"], cwd=tmp_path, env=env, text=True,
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE)
             for name in _entry_points()}
    for name, proc in helps.items():
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, f"{name} --help exited {proc.returncode}:\n{err[-2000:]}"
        assert out.startswith("usage:"), f"{name}: {out[:300]}"
        assert "Traceback" not in err, err
    assert not list(tmp_path.iterdir()), "a --help left files behind"      # e.g. a recorder's bag

    # the numpy/LAPACK path: the compiled one's cold compile (~30 s) is the colcon install's
    # test (test/colcon_ws.py warms its cache, the node tests run it)
    out = tmp_path / "run.npz"
    sim = subprocess.run([str(bin_dir / "vbi-simulate"), str(src / "config/paper_verification.yaml"), "--out",
                          str(out), "--set", "simulation.duration=0.05", "--set", "solver.method=banded"],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert sim.returncode == 0 and out.is_file(), sim.stderr[-2000:]
    kept = subprocess.run([str(bin_dir / "python"), "-c", "from vbi_ros.physics.sensor import _table; "
                           "print(len(_table()))"], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=120)
    assert kept.returncode == 0 and int(kept.stdout) > 0, kept.stderr[-2000:]     # package data installed
    info = subprocess.run([str(bin_dir / "vbi-bag"), "info", str(src / "bags/paper_crossing")], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=120)
    assert info.returncode == 0 and "/vehicle/body/imu" in info.stdout, info.stderr[-2000:]
    # without the [foxglove] extra: one line saying how to get it, no traceback
    fox = subprocess.run([str(bin_dir / "foxglove_bridge")], cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=120)
    assert fox.returncode == 1 and "pip install 'vbi_ros[foxglove]'" in fox.stderr, fox.stderr
    assert "Traceback" not in fox.stderr


def test_package_xml_matches_license_and_imports():
    root = ET.parse(REPO / "package.xml").getroot()
    lic = root.find("license")
    assert lic.text == "Apache-2.0" and lic.get("file") == "LICENSE"
    text = (REPO / "LICENSE").read_text()
    assert "Apache License" in text and "Version 2.0, January 2004" in text and "END OF TERMS AND CONDITIONS" in text
    exec_deps = {e.text for e in root.findall("exec_depend")}
    # every ROS package imported by the package and the launch file is declared
    imported = set()
    for path in list((REPO / "vbi_ros").rglob("*.py")) + list((REPO / "launch").glob("*.py")):
        imported |= set(re.findall(r"^\s*(?:from|import) ([a-z_0-9]+)", path.read_text(), re.M))
    ros_packages = {m for m in imported if m.endswith(("_msgs", "_interfaces")) or m in
                    ("rclpy", "launch", "launch_ros")}
    assert ros_packages <= exec_deps, ros_packages - exec_deps
    # and those only named ("pkg/msg/Type", imported where installed: tf2_msgs)
    from vbi_ros.frames import TF_MESSAGE_TYPE
    assert TF_MESSAGE_TYPE.split("/")[0] in exec_deps
    for key in ("python3-numpy", "python3-scipy", "python3-yaml", "python3-matplotlib", "python3-numba",
                "python3-tqdm"):
        assert key in exec_deps

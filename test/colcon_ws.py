"""A colcon workspace built from this repository, for tests of the install layout.

:func:`build_workspace` copies the repository's git-tracked files plus untracked,
non-ignored ones (``git ls-files --cached --others --exclude-standard``: what a clone
with the work in progress would hold, without .venv, build/ or caches) into
``<tmp>/ws/src/vbi_ros`` and runs the virtual environment's ``colcon build`` there.
The session fixture ``colcon_ws`` (test/conftest.py) calls it once per test run.

:func:`sourced` wraps a command so that it runs in a shell that sourced the
workspace's ``install/setup.sh`` (``exec``: signals reach the command itself), and
:func:`installed_env` is a :func:`ros_helpers.ros_env` environment without the
repository on ``PYTHONPATH``, so the install tree is the only vbi_ros there is.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Mapping, Sequence

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "vbi_ros"
COLCON = Path(sys.executable).parent / "colcon"
BUILD_TIMEOUT = 300.0


def repo_files(repo: Path = REPO) -> list[str]:
    """Tracked plus untracked non-ignored files (paths relative to ``repo``)."""
    out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                         cwd=repo, check=True, capture_output=True).stdout
    return [p for p in out.decode().split("\0") if p and (repo / p).is_file()]   # skip deleted


def installed_env(env: Mapping[str, str]) -> dict[str, str]:
    """``env`` without the repository on PYTHONPATH (and without any other colcon overlay)."""
    env = dict(env)
    parts = [p for p in env.get("PYTHONPATH", "").split(os.pathsep)
             if p and Path(p).resolve() != REPO]
    if parts:
        env["PYTHONPATH"] = os.pathsep.join(parts)
    else:
        env.pop("PYTHONPATH", None)
    for key in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "COLCON_CURRENT_PREFIX"):
        env.pop(key, None)
    return env


def build_workspace(root: Path, env: Mapping[str, str] | None = None) -> Path:
    """Copy the repository into ``root/ws/src/vbi_ros``, ``colcon build``; the workspace."""
    assert COLCON.is_file(), f"colcon not found next to {sys.executable} (pip install -r requirements.txt)"
    ws = Path(root) / "ws"
    src = ws / "src" / PACKAGE
    for rel in repo_files():
        dest = src / rel
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / rel, dest)
    env = installed_env(os.environ if env is None else env)
    proc = subprocess.run([str(COLCON), "build"],
                          cwd=ws, env=env, capture_output=True, text=True, timeout=BUILD_TIMEOUT)
    assert proc.returncode == 0, f"colcon build failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
    byte_compile(ws)
    seed_numba_cache(ws)
    warm_numba_cache(ws, env)
    return ws


#: compiles (into the installed package's numba cache) the kernels bridge_sim starts with:
#: the FE and modal bridges, streamed (advance) and whole-pass (the anti-aliased IMU's
#: blocks), one- and two-axle vehicles.  A cold compile takes 20-40 s of CPU, more than the
#: node tests' start-up timeouts allow on a loaded machine; users pay it once per install.
WARM_UP = """
import sys
from vbi_ros.params import load_parameter_file
from vbi_ros.scenario import BRIDGE_SIM_SCHEMA, stepper_from_params
share = sys.argv[1]
cases = [("paper.yaml", s, m) for s in ("point", "filtered") for m in ("fe", "modal")]
cases += [("two_axle.yaml", "filtered", "fe")]
for name, sampling, model in cases:
    p = load_parameter_file(f"{share}/config/{name}", BRIDGE_SIM_SCHEMA,
                            ["simulation.duration=0.05", f"imu.sampling={sampling}", f"bridge.model={model}"])
    st = stepper_from_params(p)
    st.advance(); st.advance(); st.reset(); st.run()
"""


def byte_compile(ws: Path) -> None:
    """Byte-compile the installed package, as ``colcon build`` does unless
    PYTHONDONTWRITEBYTECODE is set (then setuptools skips it, and every node the tests
    start would compile every module again)."""
    proc = subprocess.run([sys.executable, "-m", "compileall", "-q", str(ws / "install" / PACKAGE)],
                          capture_output=True, text=True, timeout=BUILD_TIMEOUT)
    assert proc.returncode == 0, f"compileall failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}"


def seed_numba_cache(ws: Path) -> None:
    """Copy the kernels this checkout has compiled already (``__pycache__/*.nbi, *.nbc``
    next to the sources) to the installed package: numba keys a cached kernel on the
    SHA-256 of its source file's text and on the signature, not on the path, so the
    install loads the ones whose source it has unchanged and compiles only the others in
    :func:`warm_numba_cache` (a cold compile of every kernel bridge_sim starts with is
    30-50 s of the suite)."""
    installed = [p.parent for p in (ws / "install").rglob(f"{PACKAGE}/__init__.py")]
    if len(installed) != 1:
        return                              # no single installed package: compile instead
    root = installed[0]
    for cached in (REPO / PACKAGE).rglob("__pycache__/*.nb[ic]"):
        dest = root / cached.relative_to(REPO / PACKAGE)
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(cached, dest)


def warm_numba_cache(ws: Path, env: Mapping[str, str]) -> None:
    """Run :data:`WARM_UP` with the installed package (its numba cache then holds the kernels)."""
    proc = subprocess.run(sourced(ws, [sys.executable, "-c", WARM_UP, share(ws)]), cwd=ws, env=env,
                          capture_output=True, text=True, timeout=BUILD_TIMEOUT)
    assert proc.returncode == 0, f"numba warm-up failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}"


def sourced(ws: Path, args: Sequence[str]) -> list[str]:
    """``args`` run by a shell that first sources ``ws/install/setup.sh``."""
    return ["sh", "-c", '. "$0/install/setup.sh" && exec "$@"', str(ws), *map(str, args)]


def executable(ws: Path, name: str) -> Path:
    return ws / "install" / PACKAGE / "lib" / PACKAGE / name


def share(ws: Path, *parts: str) -> Path:
    return ws / "install" / PACKAGE / "share" / PACKAGE / Path(*parts)

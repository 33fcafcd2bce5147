"""The libraries import without ROS: physics, identification, bag, monitoring, params,
scenario and campaign.

Each check runs in a fresh interpreter (a subprocess): it imports the target and, for a
package, every submodule found by ``pkgutil.walk_packages`` (so modules added later are
covered), one at a time, and lists the ROS runtime modules each import added to
``sys.modules``.  A ROS runtime module is ``rclpy`` or any ``rcl*``, ``rmw*`` or
``rosidl*`` module, or any module installed by a ROS distribution (``ros-*`` on PyPI:
message packages, ``ament_index_python`` ...).  Modules loaded before the first import
(``ros_wheels_bootstrapper`` is loaded by a ``.pth`` file at start-up) do not count.

The same machinery checks that test/references.py imports nothing from vbi_ros, so the
references stay independent of the code they check.
"""
from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: packages whose every submodule must import without ROS
ROS_FREE_PACKAGES = ("vbi_ros.physics", "vbi_ros.identification", "vbi_ros.bag", "vbi_ros.monitoring")
#: single modules that must import without ROS (``vbi_ros`` itself: its ``__init__``)
ROS_FREE_MODULES = ("vbi_ros", "vbi_ros.params", "vbi_ros.scenario", "vbi_ros.campaign", "vbi_ros.frames")

_PROBE = textwrap.dedent(r"""
    import importlib, json, pkgutil, re, sys
    from importlib.metadata import packages_distributions

    target, forbidden_kind, walk = sys.argv[1], sys.argv[2], sys.argv[3] == "walk"
    before = set(sys.modules)
    ros_dists = {top for top, dists in packages_distributions().items()
                 if any(re.match(r"ros[-_]", d.lower()) for d in dists)}
    ros_name = re.compile(r"(rclpy|rcl|rmw|rosidl)(_|$)")

    def offending():
        new = {m.split(".")[0] for m in set(sys.modules) - before}
        if forbidden_kind == "ros":
            return sorted(m for m in new if ros_name.match(m) or m in ros_dists)
        return sorted(m for m in new if m == forbidden_kind)

    report = {"imported": [], "offenders": {}}

    def probe(name):
        seen = set(offending())
        importlib.import_module(name)
        report["imported"].append(name)
        added = sorted(set(offending()) - seen)
        if added:
            report["offenders"][name] = added
        return sys.modules[name]

    module = probe(target)
    if walk:
        for info in pkgutil.walk_packages(module.__path__, target + "."):
            probe(info.name)
    print(json.dumps(report))
""")


def _probe(target: str, forbidden: str, *, walk: bool = False, extra_path: Path | None = None) -> dict:
    """Import ``target`` (and with ``walk`` all its submodules) in a fresh interpreter and
    return the probe's report: ``imported`` (module names in import order) and
    ``offenders`` ({module: forbidden top-level modules its import added})."""
    code = _PROBE if extra_path is None else f"import sys; sys.path.insert(0, {str(extra_path)!r})\n" + _PROBE
    done = subprocess.run([sys.executable, "-c", code, target, forbidden, "walk" if walk else "one"], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, f"importing {target} failed:\n{done.stderr}"
    return json.loads(done.stdout.strip().splitlines()[-1])


def _modules_on_disk(package: str) -> set[str]:
    """Dotted names of the package's .py files (what the walk must reach)."""
    base = ROOT.joinpath(*package.split("."))
    names = set()
    for path in base.rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        names.add(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


@pytest.mark.parametrize("package", ROS_FREE_PACKAGES)
def test_package_and_all_its_modules_import_without_ros(package):
    report = _probe(package, "ros", walk=True)
    assert report["offenders"] == {}, (
        f"ROS runtime modules imported (module -> what it pulled in): {report['offenders']}")
    assert set(report["imported"]) == _modules_on_disk(package)       # the walk reached every file


@pytest.mark.parametrize("module", ROS_FREE_MODULES)
def test_module_imports_without_ros(module):
    report = _probe(module, "ros")
    assert report["offenders"] == {}, (
        f"ROS runtime modules imported (module -> what it pulled in): {report['offenders']}")


def test_probe_detects_rclpy():
    """The probe is not blind: the ROS adapters do import rclpy."""
    pytest.importorskip("rclpy")
    report = _probe("vbi_ros.nodes", "ros", walk=True)
    assert any("rclpy" in added for added in report["offenders"].values()), report


def test_references_do_not_import_vbi_ros():
    report = _probe("references", "vbi_ros", extra_path=ROOT / "test")
    assert report["offenders"] == {}, f"test/references.py imports the simulator: {report['offenders']}"


def test_the_identifier_schema_comes_without_scipy():
    """``identifier --help`` and vbi-scan's parameter checks import the identifier's schema
    only: no scipy (scipy.signal is ~1 s of a process's start).  The node's own import of
    the streaming identifier does bring it, at start-up rather than at its first hop."""
    assert _probe("vbi_ros.nodes.identifier_schema", "scipy")["offenders"] == {}
    assert _probe("vbi_ros.identification.streaming", "scipy")["offenders"] == {
        "vbi_ros.identification.streaming": ["scipy"]}

"""The prebuilt kernels (vbi_ros.physics._prebuilt) against the numba path.

``make test`` builds the prebuilt module first (``python -m vbi_ros.kernels``); a test
that needs it builds it when it is missing (about 20 s with numba's cache warm), so none
of these is skipped.  Each run is a fresh process: what a process imports is the point.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vbi_ros.physics import _compile, _fast, _prebuilt

ROOT = Path(__file__).resolve().parents[1]

#: a short pass of each bridge class and road kind, its sensor arrays saved, and the
#: modules the process imported
RUN = """
import json, sys
import numpy as np
from vbi_ros.params import load_parameter_file
from vbi_ros.scenario import BRIDGE_SIM_SCHEMA, stepper_from_params
cases = {"fe": [], "modal": ["bridge.model=modal", "bridge.modes=10"],
         "damaged": ["bridge.model=modal", "bridge.damage.start=[10.0]", "bridge.damage.end=[12.0]",
                     "bridge.damage.stiffness_loss=[0.3]"],
         "rough": ["road.iso_class=H", "imu.sampling=point"]}
out = {}
for name, sets in cases.items():
    p = load_parameter_file(sys.argv[1], BRIDGE_SIM_SCHEMA, ["simulation.duration=0.5"] + sets)
    st = stepper_from_params(p)
    first = st.advance()          # streamed, as bridge_sim does
    rest = st.run()
    for k, v in rest.items():
        out[f"{name}.{k}"] = v
    out[f"{name}.first_body_acc"] = np.array([first.body_acc])
np.savez(sys.argv[2], **out)
from vbi_ros.physics import _prebuilt
print(json.dumps({"modules": sorted({m.split(".")[0] for m in sys.modules}), "prebuilt": _prebuilt.loaded()}))
"""


@pytest.fixture(scope="module")
def prebuilt_module():
    """The prebuilt module for this checkout (built here if `make kernels` has not)."""
    if not _prebuilt.module_path().exists():
        proc = subprocess.run([sys.executable, "-m", "vbi_ros.kernels"], capture_output=True, text=True,
                              timeout=900, cwd=ROOT)
        assert proc.returncode == 0, proc.stderr[-3000:]
    assert _prebuilt.module_path().exists()
    return _prebuilt.module_path()


def run_cases(tmp_path: Path, name: str, prebuilt: bool):
    env = dict(os.environ, **{_prebuilt.ENVIRONMENT_SWITCH: "1" if prebuilt else "0"})
    out = tmp_path / f"{name}.npz"
    proc = subprocess.run([sys.executable, "-c", RUN, str(ROOT / "config/paper.yaml"), str(out)],
                          capture_output=True, text=True, env=env, timeout=600, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return np.load(out), json.loads(proc.stdout.strip().splitlines()[-1])


def test_a_run_with_the_prebuilt_module_imports_no_numba_and_matches_the_numba_path(prebuilt_module, tmp_path):
    built, info = run_cases(tmp_path, "prebuilt", prebuilt=True)
    assert info["prebuilt"] is True
    assert "numba" not in info["modules"] and "llvmlite" not in info["modules"]
    jitted, info_jit = run_cases(tmp_path, "numba", prebuilt=False)
    assert info_jit["prebuilt"] is False and "numba" in info_jit["modules"]
    assert sorted(built.files) == sorted(jitted.files)
    for key in built.files:     # the same compiled code, the same options: the same bits
        np.testing.assert_array_equal(built[key], jitted[key], err_msg=key)


def test_the_listing_names_every_export_and_only_known_types(prebuilt_module):
    listing = json.loads(prebuilt_module.with_name(prebuilt_module.name.split(".")[0] + ".json").read_text())
    assert listing["stamp"] == _prebuilt.stamp()
    exported = {(e["module"], e["function"]) for e in listing["exports"]}
    # the step of each bridge class, the road, envelope and shape kernels a run calls
    for entry in [("_fast", "_run_band3"), ("_fast", "_run_diagonal"), ("_fast", "_run_sine"),
                  ("_fast", "sample_row"), ("_fast", "sosfilt_row"), ("_road_fast", "harmonic_derivatives"),
                  ("_road_fast", "envelope_concave"), ("_fast", "hermite_contact_shapes")]:
        assert entry in exported, entry
    assert exported <= set(_prebuilt.ENTRY_POINTS)


def test_arguments_of_other_types_are_not_given_to_the_prebuilt_functions(prebuilt_module):
    """The extension's wrappers read memory as the types they were built for: anything
    else must go to numba."""
    sos = np.zeros((2, 6))
    state = np.zeros((2, 2, 1))
    columns = np.zeros(1, np.int64)
    row = np.zeros(4)
    py_func = _fast.sosfilt_row.py_func if hasattr(_fast.sosfilt_row, "py_func") else None
    assert py_func is not None
    assert _prebuilt.function_for(py_func, (sos, state, columns, row)) is not None
    for wrong in [(sos.astype(np.float32), state, columns, row),            # dtype
                  (sos, state, columns.astype(np.int32), row),                # integer width
                  (sos, state[:, :, :1].transpose(1, 0, 2), columns, row),    # not contiguous
                  (sos, state, columns, np.zeros((4, 1))),                    # dimensions
                  (sos, state, columns),                                      # count
                  (sos.tolist(), state, columns, row)]:                       # not an array
        assert _prebuilt.function_for(py_func, wrong) is None
    readonly = row.copy()
    readonly.flags.writeable = False
    assert _prebuilt.function_for(py_func, (sos, state, columns, readonly)) is None


def test_matching_of_scalars_and_tuples():
    def m(value, spec):
        return _prebuilt._matches(value, _prebuilt._compiled(spec))

    assert m(3, {"kind": "int"}) and m(np.int64(3), {"kind": "int"}) and not m(True, {"kind": "int"})
    assert m(0.5, {"kind": "float"}) and not m(1, {"kind": "float"})
    assert m(False, {"kind": "bool"}) and not m(0, {"kind": "bool"})
    spec = {"kind": "tuple", "items": [{"kind": "int"}, {"kind": "float"}]}
    assert m((1, 2.0), spec) and not m((1, 2), spec) and not m((1,), spec) and not m([1, 2.0], spec)
    array = {"kind": "array", "dtype": "float64", "ndim": 1, "layout": "C", "mutable": True}
    assert m(np.zeros(3), array) and not m(np.zeros(3, np.float32), array) and not m(np.zeros((3, 1)), array)


def test_the_stamp_follows_the_kernel_sources(tmp_path, monkeypatch):
    for name in _prebuilt.SOURCES:
        dest = tmp_path / "physics" / name
        dest.parent.mkdir(parents=True, exist_ok=True)
        dest.write_bytes((Path(_prebuilt.__file__).parent / name).read_bytes())
    monkeypatch.setattr(_prebuilt, "_HERE", tmp_path / "physics")
    same = _prebuilt.stamp()
    assert same == _prebuilt.stamp()
    kernel = tmp_path / "physics" / "_fast.py"
    kernel.write_text(kernel.read_text() + "\n# changed\n")
    assert _prebuilt.stamp() != same
    assert not _prebuilt.module_path().exists()     # no module for changed sources: numba


def test_the_switch_turns_the_prebuilt_module_off(prebuilt_module):
    code = ("from vbi_ros.physics import _prebuilt, _fast; import sys; "
            "print(_prebuilt.loaded(), 'numba' in sys.modules)")
    for value, expected in (("0", "False False"), ("1", "True False")):
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                              env=dict(os.environ, **{_prebuilt.ENVIRONMENT_SWITCH: value}), timeout=120)
        assert proc.returncode == 0, proc.stderr
        assert proc.stdout.split() == expected.split()


def test_importing_the_kernels_brings_up_no_compiler():
    code = ("import sys; import vbi_ros.physics._fast, vbi_ros.physics._road_fast; "
            "from vbi_ros.physics import _compile; print('numba' in sys.modules, _compile.compiler_started())")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["False", "False"]
    assert _compile.compiler_available()


def test_a_paper_run_imports_neither_numba_nor_scipy(prebuilt_module):
    """The paper case on the FE and the modal bridge needs neither (physics/linalg.py for
    the factorisations and frequencies): their 0.6-1 s and 0.2-0.3 s are the start-up saved."""
    root = ROOT
    code = """
import sys
from vbi_ros.cli.simulate import simulate
from vbi_ros.params import load_parameter_file
from vbi_ros.scenario import BRIDGE_SIM_SCHEMA
for sets in ([], ["bridge.model=modal", "bridge.modes=10"]):
    simulate(load_parameter_file(sys.argv[1], BRIDGE_SIM_SCHEMA, ["simulation.duration=0.2"] + sets))
print(sorted({m.split(".")[0] for m in sys.modules} & {"numba", "scipy", "llvmlite"}))
"""
    proc = subprocess.run([sys.executable, "-c", code, str(root / "config/paper.yaml")], capture_output=True,
                          text=True, cwd=root, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.strip().splitlines()[-1] == "[]"


@pytest.mark.parametrize("listing", ["not json", '{"stamp": "x"}', '{"exports": [{"module": "_fast"}]}'])
def test_a_damaged_build_is_ignored(tmp_path, monkeypatch, listing):
    """A truncated or foreign listing, or a module that is not an extension, gives no
    prebuilt functions (numba is used) rather than an error."""
    so = tmp_path / "_prebuilt_kernels_0123456789abcdef.cpython-311-x86_64-linux-gnu.so"
    so.write_bytes(b"\x7fELF not really")
    (tmp_path / "_prebuilt_kernels_0123456789abcdef.json").write_text(listing)
    monkeypatch.setattr(_prebuilt, "module_path", lambda directory=None: so)
    assert _prebuilt._load() == {}


def test_a_call_with_keywords_goes_to_numba_and_gives_the_same_values(prebuilt_module):
    """The prebuilt wrappers take positional arguments only: a kernel called with keywords
    brings numba up and answers the same."""
    code = """
import json, sys
import numpy as np
from vbi_ros.physics import _road_fast
amp, om, ph = np.array([1e-3, 2e-3]), np.array([1.0, 3.0]), np.array([0.1, 0.2])
a = np.empty((5, 3)); b = np.empty((5, 3))
_road_fast.harmonic_derivatives(amp, om, ph, 0.0, 0.1, 5, a)
before = "numba" in sys.modules
_road_fast.harmonic_derivatives(amp, om, ph, 0.0, 0.1, 5, out=b)
print(json.dumps({"before": before, "after": "numba" in sys.modules, "same": bool(np.array_equal(a, b))}))
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == {"before": False, "after": True, "same": True}

"""The compiled kernels built ahead of time into an extension module (numba.pycc).

A fresh process that runs the compiled step with numba spends 0.6-1 s bringing numba
up (its import, its CPU target, loading each kernel from the cache; ``scipy.linalg``
with it) before a paper crossing that then takes 0.02 s.  ``python -m vbi_ros.kernels``
therefore also builds the entry points of the kernels (:data:`ENTRY_POINTS`), for the
argument types its cases call them with, into one extension module next to the kernel
sources (in ``prebuilt/``, a folder that is not a package): ``_prebuilt_kernels_<stamp>``
plus a ``.json`` that lists each exported
function and its argument types.  The stamp hashes the kernel sources, the Python
version and this CPU's model and flags (the code is built for this CPU: ``-mcpu=host``),
so a changed kernel or another machine finds no module and uses numba.

:func:`function_for` (what :class:`._compile.Kernel` does on a kernel's call while numba
is not up, with the list of :func:`functions_of` looked up once) returns the prebuilt
function when the arguments have exactly the types one was built for: the same dtypes,
dimensions and contiguity, writable arrays, Python ints/floats/bools as numba would type
them, tuples field by field.  The extension's wrappers do not check types themselves, so
anything else goes to numba.  The prebuilt functions call the same numba-compiled code
with the same options (floating-point contraction where the kernel has it), so their
results are those of the numba path
(test/test_prebuilt.py compares them).

``VBI_ROS_PREBUILT=0`` in the environment switches the prebuilt kernels off.
"""
from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import json
import os
import platform
import sys
from pathlib import Path
from typing import Any, Callable

import numpy as np

__all__ = ["ENTRY_POINTS", "ENVIRONMENT_SWITCH", "functions_of", "choose", "function_for", "loaded", "stamp",
           "module_path", "build"]

#: the kernels called from Python (module, function): what the extension exports
ENTRY_POINTS = (
    ("_fast", "_run_band3"), ("_fast", "_run_modal_fe"), ("_fast", "_run_diagonal"), ("_fast", "_run_sine"),
    ("_fast", "_run_band"),
    ("_fast", "sample_row"), ("_fast", "sosfilt_row"), ("_fast", "sine_multiples"), ("_fast", "sine_contact_shapes"),
    ("_road_fast", "harmonic_derivatives"), ("_road_fast", "tile_values"), ("_road_fast", "tile_derivatives"),
    ("_road_fast", "envelope_concave"), ("_road_fast", "window_candidates"), ("_road_fast", "refine_newton"),
    ("_fast", "hermite_contact_shapes"),
)
#: the sources the stamp hashes (the kernels, how they are compiled, and the cases of
#: vbi_ros.kernels that decide the exported argument types), relative to this directory
SOURCES = ("_fast.py", "_road_fast.py", "_compile.py", "_prebuilt.py", "../kernels.py")
#: set to 0 to use numba even where a prebuilt module exists
ENVIRONMENT_SWITCH = "VBI_ROS_PREBUILT"
_PREFIX = "_prebuilt_kernels_"
_HERE = Path(__file__).resolve().parent
#: where the build goes: a folder that is not a package (the module is loaded by path,
#: never found by an import of the package's modules)
BUILD_DIR = "prebuilt"

#: (module name, function name) -> [(prebuilt function, argument specs)], once loaded
_table: dict[tuple[str, str], list[tuple[Callable, tuple]]] | None = None
#: tuples (by id) whose items matched a spec, kept alive so that the id stays theirs
_checked_tuples: dict[int, tuple[Any, tuple]] = {}


def _cpu_identity() -> str:
    """This CPU's model name and flags (Linux), else the platform's description."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            lines = [line for line in f if line.startswith(("model name", "flags"))]
        return "".join(sorted(set(lines)))
    except OSError:  # pragma: no cover - not Linux
        return platform.processor() + platform.machine()


def stamp() -> str:
    """The hash that names the extension built from these sources, for this Python and CPU."""
    h = hashlib.sha256()
    for name in SOURCES:
        h.update((_HERE / name).read_bytes())
    h.update(sys.version.encode())
    h.update(_cpu_identity().encode())
    return h.hexdigest()[:16]


def module_path(directory: Path | None = None) -> Path:
    """Where the extension for the current :func:`stamp` is (or would be built)."""
    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    return (directory or _HERE / BUILD_DIR) / f"{_PREFIX}{stamp()}{suffix}"


def _load() -> dict:
    """The table of prebuilt functions ({} when there is none for this stamp)."""
    if os.environ.get(ENVIRONMENT_SWITCH, "1") == "0":
        return {}
    try:
        path = module_path()
        listing = json.loads(path.with_name(path.name.split(".")[0] + ".json").read_text(encoding="utf-8"))
        if not path.exists():
            return {}
        spec = importlib.util.spec_from_file_location(path.name.split(".")[0], path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        table: dict = {}
        for entry in listing["exports"]:
            key = (f"{__package__}.{entry['module']}", entry["function"])
            table.setdefault(key, []).append((getattr(module, entry["name"]),
                                              tuple(_compiled(a) for a in entry["args"])))
    except (OSError, ImportError, ValueError, KeyError, AttributeError, TypeError):
        return {}         # no module for these sources, or not one this code can read: numba
    return table


def _compiled(spec: dict) -> tuple:
    """A spec of the listing in the form :func:`_matches` reads fast: (kind, ...), the
    dtype as a numpy dtype (comparing ``dtype.name`` costs ~5 µs a call)."""
    kind = spec["kind"]
    if kind == "array":
        return ("array", np.dtype(spec["dtype"]), spec["ndim"], spec["layout"], spec["mutable"])
    if kind == "tuple":
        return ("tuple", tuple(_compiled(i) for i in spec["items"]))
    return (kind,)


def _loaded_table() -> dict:
    """The table of this process, loaded on first use (:func:`_load`)."""
    global _table
    if _table is None:
        _table = _load()
    return _table


def loaded() -> bool:
    """True if a prebuilt module for these sources is in use in this process."""
    return bool(_loaded_table())


def functions_of(py_func: Callable) -> list[tuple[Callable, tuple]]:
    """The prebuilt functions of kernel ``py_func`` with their argument specs ([] if none)."""
    return list(_loaded_table().get((py_func.__module__, py_func.__name__), ()))


def choose(functions: list[tuple[Callable, tuple]], args: tuple) -> Callable | None:
    """The first of ``functions`` (:func:`functions_of`) built for exactly the types of
    ``args``, or None."""
    for function, specs in functions:
        if len(specs) == len(args) and all(map(_matches, args, specs)):
            return function
    return None


def function_for(py_func: Callable, args: tuple) -> Callable | None:
    """The prebuilt function for ``py_func`` built for exactly the types of ``args``, or None."""
    return choose(functions_of(py_func), args)


def _matches(value: Any, spec: tuple) -> bool:
    """True if ``value`` has the numba type that ``spec`` (:func:`_compiled` of
    :func:`_spec_of`) describes.  A matched tuple is remembered by identity (the stepper
    passes the same tables at every call)."""
    kind = spec[0]
    if kind == "array":
        if not isinstance(value, np.ndarray) or value.dtype != spec[1] or value.ndim != spec[2]:
            return False
        flags = value.flags
        return (flags.aligned and (flags.writeable or not spec[4]) and (spec[3] != "C" or flags.c_contiguous)
                and (spec[3] != "F" or flags.f_contiguous))
    if kind == "int":
        return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
    if kind == "float":
        return isinstance(value, (float, np.floating))
    if kind == "bool":
        return isinstance(value, (bool, np.bool_))
    if kind == "tuple":
        items = spec[1]
        if not isinstance(value, tuple) or len(value) != len(items):
            return False
        seen = _checked_tuples.get(id(value))
        if seen is not None and seen[0] is value and seen[1] is spec:
            return True
        if all(_matches(v, s) for v, s in zip(value, items)):
            if len(_checked_tuples) > 64:
                _checked_tuples.clear()
            _checked_tuples[id(value)] = (value, spec)
            return True
        return False
    return False


# ------------------------------------------------------------------ building
def _spec_of(ty) -> dict | None:
    """The argument spec of numba type ``ty`` (None: a type the matcher does not know)."""
    from numba.core import types

    if isinstance(ty, types.Array):
        return {"kind": "array", "dtype": np.dtype(str(ty.dtype)).name,
                "ndim": ty.ndim, "layout": ty.layout, "mutable": bool(ty.mutable)}
    if isinstance(ty, types.Boolean):
        return {"kind": "bool"}
    if isinstance(ty, types.Integer) and ty.bitwidth == 64 and ty.signed:
        return {"kind": "int"}
    if isinstance(ty, types.Float) and ty.bitwidth == 64:
        return {"kind": "float"}
    if isinstance(ty, types.BaseTuple):
        items = [_spec_of(t) for t in ty.types]
        return None if any(i is None for i in items) else {"kind": "tuple", "items": items}
    return None


def _wrapper(target: Callable, count: int) -> Callable:
    """A Python function of ``count`` positional arguments that calls ``target`` (the
    dispatcher, compiled with its own options) and returns its result."""
    names = ", ".join(f"a{i}" for i in range(count))
    scope: dict[str, Any] = {"target": target}
    exec(f"def entry({names}):\n    return target({names})\n", scope)     # noqa: S102 - generated wrapper
    return scope["entry"]


def build(run_cases: Callable[[], None], directory: Path | None = None) -> Path:
    """Build the extension for the current sources into ``directory`` (default: the build
    folder next to them); returns its path.  ``run_cases()`` must call every entry point
    with the argument types to export (numba compiles or loads each signature;
    ``python -m vbi_ros.kernels`` passes its cases).  Older builds in the directory are
    removed."""
    import tempfile

    from numba.core import typing
    from numba.pycc import CC

    from . import _compile

    directory = Path(directory or _HERE / BUILD_DIR)
    directory.mkdir(parents=True, exist_ok=True)
    _compile.use_compiler()
    run_cases()
    target = module_path(directory)
    stem = target.name.split(".")[0]
    cc = CC(stem)
    cc.target_cpu = "host"
    exports = []
    for module_name, function_name in ENTRY_POINTS:
        dispatcher = getattr(sys.modules[f"{__package__}.{module_name}"], function_name)
        for i, args in enumerate(dispatcher.signatures):
            specs = [_spec_of(t) for t in args]
            if any(s is None for s in specs):
                continue
            result = dispatcher.overloads[args].signature.return_type
            name = f"{module_name.strip('_')}__{function_name.strip('_')}__{i}"
            cc.export(name, typing.signature(result, *args))(_wrapper(dispatcher, len(args)))
            exports.append({"module": module_name, "function": function_name, "name": name, "args": specs})
    if not exports:
        raise RuntimeError("no entry point was called: nothing to build")
    with tempfile.TemporaryDirectory(dir=directory) as tmp:
        cc.output_dir = tmp
        cc.compile()
        built = next(Path(tmp).glob(stem + ".*"))
        listing = Path(tmp) / (stem + ".json")
        listing.write_text(json.dumps({"stamp": stamp(), "exports": exports}, indent=1), encoding="utf-8")
        for old in directory.glob(_PREFIX + "*"):
            if not old.name.startswith(stem):
                old.unlink(missing_ok=True)
        os.replace(listing, directory / listing.name)
        os.replace(built, target)
    return target


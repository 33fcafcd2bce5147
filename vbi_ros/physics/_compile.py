"""How the compiled kernels of :mod:`._fast` and :mod:`._road_fast`
are compiled: numba, brought up only when a kernel is first called, or a prebuilt module.

The kernel modules decorate their functions with :func:`njit`, :func:`njit_contract` and
:func:`inline`.  Those record the function and return a :class:`Kernel` that stands for
it; importing a kernel module imports neither numba nor scipy (numba's import and CPU
target take 0.6-1 s of a process's start here, and its BLAS check imports
``scipy.linalg``).  The first call of a kernel then either

* runs the *prebuilt* version (:mod:`._prebuilt`: the kernels compiled ahead of time into
  an extension module by ``python -m vbi_ros.kernels``) when one exists for these
  sources, this CPU and exactly these argument types; or
* brings numba up (:func:`use_compiler`): every recorded function becomes a numba
  dispatcher (``cache=True``: loaded from numba's on-disk cache, or compiled), bound in
  its module in place of the :class:`Kernel`, so compiled callers find dispatchers in
  their globals.

Without numba the functions stay plain Python (slow, the same arithmetic).
"""
from __future__ import annotations

import functools
import importlib.util
import sys
import threading
from typing import Any, Callable

__all__ = ["Kernel", "njit", "njit_contract", "njit_vector", "inline", "use_compiler", "compiler_available",
           "compiler_started"]

#: numba is installed (found, not imported)
_AVAILABLE = importlib.util.find_spec("numba") is not None
#: every recorded function with its numba options, in definition order
_KERNELS: list["Kernel"] = []
#: numba, once :func:`use_compiler` brought it up
_numba: Any = None
_lock = threading.Lock()


class Kernel:
    """A kernel function before numba is brought up: calls the prebuilt version for the
    argument types it was built for, else brings numba up (:func:`use_compiler`) and
    calls the dispatcher.  ``py_func`` is the Python function."""

    def __init__(self, fn: Callable, options: dict[str, Any]):
        functools.update_wrapper(self, fn)
        self.py_func = fn
        self.options = options
        self.dispatcher: Any = None
        self._prebuilt: list | None = None      # [(function, argument specs)], looked up once

    def __call__(self, *args, **kwargs):
        if self.dispatcher is None and not kwargs:      # prebuilt functions take positions only
            from . import _prebuilt

            if self._prebuilt is None:
                self._prebuilt = _prebuilt.functions_of(self.py_func)
            function = _prebuilt.choose(self._prebuilt, args)
            if function is not None:
                return function(*args)
        if self.dispatcher is None:
            use_compiler()
        return self.dispatcher(*args, **kwargs)

    def __repr__(self) -> str:
        return f"<kernel {self.py_func.__module__}.{self.py_func.__qualname__}>"


def _record(fn: Callable, options: dict[str, Any]):
    if not _AVAILABLE:
        return fn  # pragma: no cover - numba missing: plain Python
    if _numba is not None:      # numba is up: a module imported after that
        return _numba.njit(**options)(fn)
    kernel = Kernel(fn, options)
    _KERNELS.append(kernel)
    return kernel


def njit(fn: Callable):
    """``numba.njit(cache=True)`` (when numba is installed, else the plain function)."""
    return _record(fn, {"cache": True})


def njit_contract(fn: Callable):
    """:func:`njit` with floating-point contraction: a*b + c may become one fused
    multiply-add (one rounding instead of two; no reassociation)."""
    return _record(fn, {"cache": True, "fastmath": {"contract"}})


def njit_vector(fn: Callable):
    """:func:`njit_contract` that may also reassociate sums, so that sums over many terms
    vectorise (the rounding of a sum then depends on the compiled code)."""
    return _record(fn, {"cache": True, "fastmath": {"contract", "reassoc"}})


def inline(fn: Callable):
    """``numba.njit(inline="always")``: inlined into its caller at the numba IR level, so
    that a literal half-bandwidth passed by the caller becomes a compile-time constant
    and the band loops unroll (a run-time bandwidth made the FE step 2x slower)."""
    return _record(fn, {"inline": "always"})


def compiler_available() -> bool:
    """True if numba is installed (the compiled kernels can be used)."""
    return _AVAILABLE


def compiler_started() -> bool:
    """True once numba has been brought up in this process."""
    return _numba is not None


def use_compiler():
    """Import numba and make every recorded function a numba dispatcher, bound in its
    module under its name (idempotent); returns numba.  Raises ImportError without it."""
    global _numba
    with _lock:
        if _numba is None:
            import numba

            for kernel in _KERNELS:
                kernel.dispatcher = numba.njit(**kernel.options)(kernel.py_func)
                setattr(sys.modules[kernel.py_func.__module__], kernel.py_func.__name__, kernel.dispatcher)
            _numba = numba
    return _numba


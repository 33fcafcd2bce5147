"""Compile the simulator's numba kernels ahead of the first run, several at once.

    python -m vbi_ros.kernels [--jobs N]

The compiled integrator (``vbi_ros.physics._fast``) has one kernel per bridge class, and
numba compiles each the first time a run needs it, then keeps it in its on-disk cache
(``__pycache__`` next to the source, or ``NUMBA_CACHE_DIR``).  A first compile takes
20-40 s per kernel on a 2-core machine (numba's inlining of the step, then LLVM); a run
that loads it from the cache starts in about 1 s.  This module runs one short pass of
each class in :data:`KERNEL_CASES`, each in its own process, so that the compiles share
the machine's cores and a later run (a test suite, a fielded install's first crossing)
finds every kernel in the cache.  With a warm cache it takes a few seconds.

Then it builds the *prebuilt module* (:mod:`vbi_ros.physics._prebuilt`, ``numba.pycc``;
``--no-prebuilt`` skips it): the same compiled code as an extension module that a run
loads in a few ms without importing numba at all, for the argument types the cases
called the kernels with (14-17 s here once numba's cache is warm; a run with other types, or
after a kernel source changed, uses numba as before).  A fresh ``vbi-simulate`` of the
paper case then takes 0.4 s instead of 1.2-1.5 s (docs/performance.md).

The cases compile: the finite element step in the mesh's modal basis with the anti-alias
filter and the ISO 8608 road kernels (harmonic sums, the concave envelope, and on a rough
road the envelope search: Taylor tiles, lattice candidates, Newton refinement), the
banded finite element step of a mesh too fine for the modal basis, the modal step on sine
modes, and the modal step on tabled (damaged) modes.  :func:`compiled_kernels` names the
compiled functions a process holds, so each case can report what it compiled.

Each case runs as ``python -m vbi_ros.kernels --case NAME`` in a session of its own, so a
Ctrl-C at the terminal reaches only this process, which then kills the cases (numba
writes a cache entry to a temporary file and renames it: a compile cut short leaves
nothing half-written) and exits with status 130; SIGTERM does the same.  Both only set a
flag that the parent looks at between its steps.  A SIGKILLed
parent leaves its cases to finish their compiles and exit on their own.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from typing import Any, Callable

__all__ = ["KERNEL_CASES", "compile_kernels", "compiled_kernels", "main"]

#: a short pass (s of simulated time) is enough: the kernels are compiled for the
#: argument types, which do not depend on the length of the run
CASE_DURATION = 0.05

#: per kernel class, the passes that compile it (overrides of the bridge_sim defaults, the
#: paper's vehicle); a class's kernel is compiled by its first pass, so a case's further
#: passes only add the road kernels they need (no kernel is compiled by two cases)
KERNEL_CASES: dict[str, tuple[dict[str, Any], ...]] = {
    "finite elements (ISO 8608 roads A and H: concave envelope, envelope search)": (
        # the paper's mesh (in its modal basis) and sensors (anti-alias filter)
        {"road.profile": "iso8608", "road.iso_class": "A", "solver.substeps": 4, "bridge.elements": 40},
        {"road.profile": "iso8608", "road.iso_class": "H", "imu.sampling": "point", "bridge.elements": 40},
    ),
    # more DOFs than the modal basis takes (_fast.MODAL_FE_MAX_DOFS): the banded step
    "finite elements, a fine mesh (banded step)": ({"road.profile": "smooth", "bridge.elements": 220},),
    "modal, sine modes": ({"bridge.model": "modal", "road.profile": "smooth"},),
    "modal, damaged (tabled modes)": ({"bridge.model": "modal", "road.profile": "smooth",
                                       "bridge.damage.start": [10.0], "bridge.damage.end": [12.0],
                                       "bridge.damage.stiffness_loss": [0.3]},),
}


def compiled_kernels() -> list[str]:
    """``module.function`` of every numba kernel of vbi_ros.physics compiled (or loaded
    from the cache) in this process so far."""
    names = []
    for module in ("vbi_ros.physics._fast", "vbi_ros.physics._road_fast"):
        mod = sys.modules.get(module)
        if mod is None:
            continue
        for name, value in vars(mod).items():
            if getattr(value, "signatures", None):
                names.append(f"{module.rsplit('.', 1)[1]}.{name}")
    return sorted(names)


def _run_case(passes: tuple[dict[str, Any], ...]) -> tuple[float, list[str]]:
    """The short passes of a case in this process: (wall s, compiled kernels)."""
    from .physics._compile import use_compiler
    from .scenario import BRIDGE_SIM_SCHEMA, stepper_from_params

    use_compiler()      # numba's cache is what a case fills, even where a prebuilt module exists
    start = time.perf_counter()
    for overrides in passes:
        params = BRIDGE_SIM_SCHEMA.resolve(dict(overrides, **{"simulation.duration": CASE_DURATION}))
        stepper_from_params(params).run()
    return time.perf_counter() - start, compiled_kernels()


#: how often the parent looks at its running cases, s
POLL_PERIOD = 0.05


def run_all_cases() -> None:
    """Every pass of every case of :data:`KERNEL_CASES` in this process (what the prebuilt
    build needs: each entry point called with the argument types to export)."""
    for passes in KERNEL_CASES.values():
        _run_case(passes)


def compile_kernels(jobs: int | None = None,
                    report: Callable[[str, float, list[str]], None] | None = None,
                    stopped: Callable[[], bool] = lambda: False) -> dict[str, list[str]]:
    """Run every case of :data:`KERNEL_CASES` in its own process, ``jobs`` at a time
    (default: all at once: the compiles are CPU-bound, the OS shares the cores);
    ``report(case, seconds, kernels)`` as each finishes.  Returns the compiled kernels
    per case.  A case that fails raises RuntimeError with the end of its stderr.  Once
    ``stopped()`` is true (looked at every :data:`POLL_PERIOD`), or on any exception, the
    cases still running are killed; a stop then raises KeyboardInterrupt."""
    workers = {name: ["--case", name] for name in KERNEL_CASES}
    done = _run_workers(workers, len(KERNEL_CASES) if jobs is None else max(1, int(jobs)), report, stopped)
    return {name: done[name] for name in KERNEL_CASES}


#: the name under which :func:`build_prebuilt` reports
PREBUILT = "prebuilt module (numba.pycc: no numba start-up in a run)"


def build_prebuilt(report: Callable[[str, float, list[str]], None] | None = None,
                   stopped: Callable[[], bool] = lambda: False) -> list[str]:
    """Build the prebuilt kernels (:mod:`vbi_ros.physics._prebuilt`) in a process of its
    own, after :func:`compile_kernels` (it calls the cached kernels to learn their
    argument types); returns [the module's path].  Stops as :func:`compile_kernels`."""
    return _run_workers({PREBUILT: ["--prebuilt"]}, 1, report, stopped)[PREBUILT]


def _run_workers(workers: dict[str, list[str]], jobs: int,
                 report: Callable[[str, float, list[str]], None] | None,
                 stopped: Callable[[], bool]) -> dict[str, list[str]]:
    """``python -m vbi_ros.kernels ARGS`` for each worker, ``jobs`` at a time, each in a
    session of its own; its last stdout line is JSON {"seconds", "kernels"}."""
    pending = list(workers)
    running: dict[str, tuple[subprocess.Popen, Any, Any]] = {}
    done: dict[str, list[str]] = {}
    # the cases import the same vbi_ros as this process (a source tree or an egg-link is put
    # first on their path; an installed package is found where it is, site-packages is
    # not put ahead of the standard library)
    env = dict(os.environ)
    package_root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    if os.path.basename(package_root) not in ("site-packages", "dist-packages"):
        env["PYTHONPATH"] = os.pathsep.join(p for p in (package_root, os.environ.get("PYTHONPATH")) if p)
    try:
        while pending or running:
            if stopped():
                raise KeyboardInterrupt
            while pending and len(running) < jobs:
                name = pending.pop(0)
                out, err = tempfile.TemporaryFile("w+"), tempfile.TemporaryFile("w+")
                proc = subprocess.Popen([sys.executable, "-m", "vbi_ros.kernels", *workers[name]],
                                        stdout=out, stderr=err, text=True, env=env, start_new_session=True)
                running[name] = (proc, out, err)
            finished = [name for name, (proc, _, _) in running.items() if proc.poll() is not None]
            if not finished:
                time.sleep(POLL_PERIOD)
            for name in finished:
                proc, out, err = running.pop(name)
                out.seek(0)
                err.seek(0)
                text, errors = out.read(), err.read()
                out.close()
                err.close()
                if stopped() or proc.returncode in (-signal.SIGINT, -signal.SIGTERM):
                    # a case that started as the signal came can be in this process group still
                    raise KeyboardInterrupt
                if proc.returncode != 0:
                    raise RuntimeError(f"kernel case {name!r} failed (exit {proc.returncode}):\n{errors[-4000:]}")
                result = json.loads(text.strip().splitlines()[-1])
                done[name] = result["kernels"]
                if report is not None:
                    report(name, result["seconds"], result["kernels"])
    finally:
        for proc, out, err in running.values():
            proc.kill()
            proc.wait()
            out.close()
            err.close()
    return done


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vbi_ros.kernels", description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=None,
                    help=f"processes at a time (default: one per case, {len(KERNEL_CASES)})")
    ap.add_argument("--case", choices=list(KERNEL_CASES), help=argparse.SUPPRESS)   # a worker's job
    ap.add_argument("--prebuilt", action="store_true", help=argparse.SUPPRESS)       # the build's job
    ap.add_argument("--no-prebuilt", action="store_true",
                    help="numba's cache only: do not build the prebuilt module (14-17 s here)")
    args = ap.parse_args(argv)
    if args.case is not None:
        seconds, kernels = _run_case(KERNEL_CASES[args.case])
        print(json.dumps({"seconds": seconds, "kernels": kernels}), flush=True)
        return 0
    if args.prebuilt:
        from .physics import _prebuilt

        begin = time.perf_counter()
        path = _prebuilt.build(run_all_cases)
        print(json.dumps({"seconds": time.perf_counter() - begin, "kernels": [str(path)]}), flush=True)
        return 0
    if args.jobs is not None and args.jobs < 1:
        ap.error(f"--jobs must be >= 1, got {args.jobs}")
    start = time.perf_counter()
    # SIGINT and SIGTERM only set a flag, as for the nodes, which the loop looks at between
    # its steps (a KeyboardInterrupt raised inside Popen could leave a started case untracked)
    from .cli import INTERRUPTED
    from .nodes.launcher import install, stopped

    install()

    def report(name: str, seconds: float, kernels: list[str]) -> None:
        print(f"  {name}: {seconds:5.1f} s", flush=True)

    print(f"vbi_ros kernels: compiling {len(KERNEL_CASES)} classes "
          f"(cache: {os.environ.get('NUMBA_CACHE_DIR') or '__pycache__ next to the source'})", flush=True)
    try:
        compile_kernels(args.jobs, report, stopped=stopped)
        if not args.no_prebuilt:
            from .physics import _prebuilt

            if _prebuilt.module_path().exists():
                print(f"  {PREBUILT}: up to date", flush=True)
            else:
                try:
                    build_prebuilt(report, stopped=stopped)
                except RuntimeError as exc:     # e.g. no C compiler: runs use numba, as before
                    reason = str(exc).strip().splitlines()[-1] if str(exc).strip() else "unknown"
                    print(f"vbi_ros kernels: warning: the prebuilt module was not built ({reason}); "
                          "runs use numba's cache", file=sys.stderr, flush=True)
    except KeyboardInterrupt:
        print("vbi_ros kernels: interrupted (what finished is cached; a run compiles the rest)",
              file=sys.stderr, flush=True)
        return INTERRUPTED
    print(f"vbi_ros kernels: ready in {time.perf_counter() - start:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

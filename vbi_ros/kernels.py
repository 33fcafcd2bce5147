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

The cases compile: the finite element step with the anti-alias filter and the ISO 8608
road kernels (harmonic sums, the concave envelope, and on a rough road the envelope
search: Taylor tiles, lattice candidates, Newton refinement), the modal step on sine
modes, and the modal step on tabled (damaged) modes.  :func:`compiled_kernels` names the compiled
functions a process holds, so each case can report what it compiled.
"""
from __future__ import annotations

import argparse
import multiprocessing
import os
import signal
import sys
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
        {"road.profile": "iso8608", "road.iso_class": "A"},
        {"road.profile": "iso8608", "road.iso_class": "H", "imu.sampling": "point"},
    ),
    "modal, sine modes": ({"bridge.model": "modal", "road.profile": "smooth"},),
    "modal, damaged (tabled modes)": ({"bridge.model": "modal", "road.profile": "smooth",
                                       "bridge.damage.start": [10.0], "bridge.damage.end": [12.0],
                                       "bridge.damage.stiffness_loss": [0.3]},),
}


def compiled_kernels() -> list[str]:
    """``module.function`` of every numba kernel of vbi_ros.physics compiled (or loaded
    from the cache) in this process so far."""
    names = []
    for module in ("vbi_ros.physics._fast", "vbi_ros.physics._road_fast", "vbi_ros.physics._shapes_fast"):
        mod = sys.modules.get(module)
        if mod is None:
            continue
        for name, value in vars(mod).items():
            if getattr(value, "signatures", None):
                names.append(f"{module.rsplit('.', 1)[1]}.{name}")
    return sorted(names)


def _worker_start() -> None:
    """Workers ignore SIGINT (Ctrl-C reaches the whole process group): the parent
    terminates them, even inside a compile (numba writes a cache entry to a temporary
    file and renames it, so a compile cut short leaves nothing half-written)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_case(passes: tuple[dict[str, Any], ...]) -> tuple[float, list[str]]:
    """The short passes of a case in this (worker) process: (wall s, compiled kernels)."""
    from .scenario import BRIDGE_SIM_SCHEMA, stepper_from_params

    start = time.perf_counter()
    for overrides in passes:
        params = BRIDGE_SIM_SCHEMA.resolve(dict(overrides, **{"simulation.duration": CASE_DURATION}))
        stepper_from_params(params).run()
    return time.perf_counter() - start, compiled_kernels()


def compile_kernels(jobs: int | None = None,
                    report: Callable[[str, float, list[str]], None] | None = None) -> dict[str, list[str]]:
    """Run every case of :data:`KERNEL_CASES` in its own process, ``jobs`` at a time
    (default: all at once: the compiles are CPU-bound, the OS shares the cores);
    ``report(case, seconds, kernels)`` as each finishes.  Returns the compiled kernels
    per case.  A case that fails raises its exception here."""
    jobs = len(KERNEL_CASES) if jobs is None else max(1, int(jobs))
    done: dict[str, list[str]] = {}
    # spawn: the workers start clean (no numba state, no threads inherited from a caller)
    pool = multiprocessing.get_context("spawn").Pool(jobs, initializer=_worker_start)
    try:
        results = {name: pool.apply_async(_run_case, (passes,)) for name, passes in KERNEL_CASES.items()}
        for name, result in results.items():
            seconds, kernels = result.get()
            done[name] = kernels
            if report is not None:
                report(name, seconds, kernels)
        pool.close()
    except BaseException:
        pool.terminate()     # SIGTERM to every worker, mid-compile or not
        raise
    finally:
        pool.join()
    return done


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vbi_ros.kernels", description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=None,
                    help=f"processes at a time (default: one per case, {len(KERNEL_CASES)})")
    args = ap.parse_args(argv)
    if args.jobs is not None and args.jobs < 1:
        ap.error(f"--jobs must be >= 1, got {args.jobs}")
    start = time.perf_counter()
    signal.signal(signal.SIGTERM, signal.default_int_handler)   # SIGTERM ends it as Ctrl-C does

    def report(name: str, seconds: float, kernels: list[str]) -> None:
        print(f"  {name}: {seconds:5.1f} s", flush=True)

    print(f"vbi_ros kernels: compiling {len(KERNEL_CASES)} classes "
          f"(cache: {os.environ.get('NUMBA_CACHE_DIR') or '__pycache__ next to the source'})", flush=True)
    try:
        compile_kernels(args.jobs, report)
    except KeyboardInterrupt:
        print("vbi_ros kernels: interrupted (what finished is cached; a run compiles the rest)",
              file=sys.stderr, flush=True)
        return 130
    print(f"vbi_ros kernels: ready in {time.perf_counter() - start:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

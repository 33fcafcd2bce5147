#!/usr/bin/env python3
"""Speed benchmark of the coupled integrator (a benchmark, not a test: prints tables).

1. Whole offline run of the paper case (config/paper.yaml: wheel_two_mass, ISO 8608 road
   of 1000 harmonics, 40 elements, 4 sub-steps, 6 s simulated), everything that
   ``vbi-simulate`` computes: road synthesis, wheel envelope, tables, integration; the
   same crossing on the modal bridge (10 modes, and ``modes: 0``, every mode the time
   step resolves).  Real-time factor (simulated s / wall s) with the numba kernel and,
   for the paper case, with ``method: banded``, measured alternately in this process;
   then where the time of a kernel run goes (exclusive wall time per part, from timers
   wrapped around the functions doing each part), the marginal cost per simulated
   second, and the one-time costs of a fresh process (imports, numba start-up); then
   ``vbi-simulate`` itself as separate processes (default, ``method: banded``, modal).
2. Integration alone: wall time and real-time factor of the crossing at 1 and 4
   sub-steps for the compiled kernel ("fast"), the numpy/LAPACK banded path and a naive
   dense solve of the paper's matrix form, all in this run; road/envelope preparation
   timed separately.
3. Time per internal step for 40, 160, 640 and 2560 elements (smooth road), same three
   implementations (dense only where it finishes in reasonable time).

Usage: python bench/speed.py [--quick] [--ros]
"""
from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vbi_ros import scenario  # noqa: E402
from vbi_ros.params import load_parameter_file  # noqa: E402
from vbi_ros.physics import envelope, road  # noqa: E402
from vbi_ros.physics.vbi import VbiStepper  # noqa: E402
from vbi_ros.scenario import BRIDGE_SIM_SCHEMA, stepper_from_params  # noqa: E402

#: the parts of a whole run and the functions whose (exclusive) time is each part's
PARTS = [
    ("road synthesis", [(road.Iso8608Road, "__init__"), (road.Iso8608Road, "derivatives_on_grid"),
                        (road.Iso8608Road, "_harmonic_sum")]),
    ("wheel envelope", [(envelope, "wheel_envelope")]),
    ("lift derivatives", [(envelope, "lift_derivatives")]),
    ("bridge model", [(scenario, "bridge_from_params")]),
    ("contact tables", [(VbiStepper, "_contact_tables")]),
    ("integration", [(VbiStepper, "run")]),
]
OTHER = "other set-up (stepper factorisations, glue)"


class PartTimer:
    """Exclusive wall time per part: wraps the functions of :data:`PARTS` while active.

    Time spent in a nested part (the road synthesis the envelope calls) counts for the
    inner part only.  The wrappers cost ~1 µs per call; the wrapped functions are called
    a few times per run.
    """

    def __init__(self):
        self.seconds = {name: 0.0 for name, _ in PARTS}
        self._stack: list[list] = []
        self._saved = []

    def _wrap(self, name, func):
        def timed(*args, **kwargs):
            frame = [name, time.perf_counter(), 0.0]      # part, start, time in nested parts
            self._stack.append(frame)
            try:
                return func(*args, **kwargs)
            finally:
                self._stack.pop()
                spent = time.perf_counter() - frame[1]
                self.seconds[name] += spent - frame[2]
                if self._stack:
                    self._stack[-1][2] += spent
        return timed

    def __enter__(self):
        for name, targets in PARTS:
            for owner, attr in targets:
                func = owner.__dict__[attr]
                self._saved.append((owner, attr, func))
                setattr(owner, attr, self._wrap(name, func))
        return self

    def __exit__(self, *exc):
        for owner, attr, func in reversed(self._saved):
            setattr(owner, attr, func)
        self._saved.clear()


def whole_run(params, method):
    """(wall s, CPU s of this process, stepper) of everything vbi-simulate computes for
    ``params``: stepper construction (road, envelope, tables) and the run."""
    t0, c0 = time.perf_counter(), time.process_time()
    stepper = stepper_from_params(params, method=method)
    stepper.run()
    return time.perf_counter() - t0, time.process_time() - c0, stepper


_FRESH_PROCESS = """
import json, sys, time
t0 = time.perf_counter()
from vbi_ros.cli.simulate import simulate
from vbi_ros.params import load_parameter_file
from vbi_ros.scenario import BRIDGE_SIM_SCHEMA
t1 = time.perf_counter()
p = load_parameter_file(sys.argv[1], BRIDGE_SIM_SCHEMA)
t2 = time.perf_counter()
simulate(p)
t3 = time.perf_counter()
simulate(p)
t4 = time.perf_counter()
print(json.dumps({"imports": t1 - t0, "parameters": t2 - t1, "first": t3 - t2, "second": t4 - t3}))
"""


#: the whole-run cases: the paper case, and the same crossing on the modal bridge
def whole_run_cases(base) -> dict:
    p = dict(base, **{"solver.substeps": 4})
    return {"fe 40 el.": p,
            "fe, point": dict(p, **{"imu.sampling": "point"}),
            "modal 10": dict(p, **{"bridge.model": "modal", "bridge.modes": 10}),
            "modal auto": dict(p, **{"bridge.model": "modal", "bridge.modes": 0})}


def whole_run_tables(base, quick: bool) -> None:
    cases = whole_run_cases(base)
    p = cases["fe 40 el."]
    runs = {(name, "fast"): [] for name in cases}
    runs[("fe 40 el.", "banded")] = []
    steppers = {}
    from vbi_ros.physics import _prebuilt

    # warm-up, not timed: a fresh process (no numba import before the first run when the
    # prebuilt module is used) runs its first ~0.5 s measurably slower on this VM
    begin = time.perf_counter()
    while time.perf_counter() - begin < 1.0:
        for params in cases.values():
            whole_run(params, "fast")
    print(f"kernels: {'prebuilt module' if _prebuilt.loaded() else 'numba'} (python -m vbi_ros.kernels builds "
          "the prebuilt module; VBI_ROS_PREBUILT=0 uses numba)")
    for _ in range(2 if quick else 3):   # alternate, so all see the same machine load
        for _ in range(3):
            for name, params in cases.items():
                runs[(name, "fast")].append(whole_run(params, "fast"))
        runs[("fe 40 el.", "banded")].append(whole_run(p, "banded"))
    for (name, _), rows in runs.items():
        steppers[name] = rows[-1][2]
    st = steppers["fe 40 el."]
    sim = st.n_steps * st.dt
    print(f"Whole offline run, paper case (ISO 8608 class {base['road.iso_class']}, "
          f"{base['road.harmonics']} harmonics, 4 sub-steps, {sim:g} s simulated, {st.n_steps} steps): road "
          "synthesis + envelope + tables + integration")
    print(f"{'bridge':>10} {'DOFs':>5} {'method':>7} {'runs':>5} {'wall ms':>9} {'min':>8} {'CPU ms':>8} "
          f"{'real-time factor':>17} {'(on CPU time)':>14}")
    med = {}
    for (name, method), rows in runs.items():
        wall = statistics.median(r[0] for r in rows)
        cpu = statistics.median(r[1] for r in rows)
        med[(name, method)] = wall
        print(f"{name:>10} {steppers[name].bridge.n_dof:>5} {method:>7} {len(rows):>5} {1e3 * wall:9.1f} "
              f"{1e3 * min(r[0] for r in rows):8.1f} {1e3 * cpu:8.1f} {sim / wall:17.1f} {sim / cpu:14.1f}")
    print(f"fe fast / banded speed ratio (wall, medians): "
          f"{med[('fe 40 el.', 'banded')] / med[('fe 40 el.', 'fast')]:.1f}   (CPU includes BLAS threads)")

    for name in ("fe 40 el.", "modal 10"):
        print()
        print(f"Where the time of the whole run goes ({name}, numba kernel; exclusive wall time per part, "
              "median of runs)")
        samples = []
        for _ in range(5 if quick else 9):
            with PartTimer() as timer:
                total, _, stepper = whole_run(cases[name], "fast")
            parts = dict(timer.seconds)
            parts[OTHER] = total - sum(parts.values())
            parts["whole run"] = total
            samples.append(parts)
        names = [part for part, _ in PARTS] + [OTHER]
        pm = {part: statistics.median(s[part] for s in samples) for part in names + ["whole run"]}
        whole = pm["whole run"]
        print(f"{'part':>44} {'ms':>8} {'share':>7}")
        for part in names:
            print(f"{part:>44} {1e3 * pm[part]:8.2f} {100 * pm[part] / whole:6.1f}%")
        outside = whole - pm["integration"]
        print(f"{'all but the integration':>44} {1e3 * outside:8.2f} {100 * outside / whole:6.1f}%")
        print(f"{'whole run':>44} {1e3 * whole:8.2f}   (real-time factor {sim / whole:.0f}; integration "
              f"{1e6 * pm['integration'] / stepper.n_steps:.2f} µs/step)")
    marginal_cost(cases, quick)

    print()
    print("A fresh process (python -c: import vbi_ros.cli.simulate, then simulate() twice)")
    res = subprocess.run([sys.executable, "-c", _FRESH_PROCESS, str(ROOT / "config/paper.yaml")],
                         capture_output=True, text=True, cwd=ROOT, check=True, env=child_env())
    t = json.loads(res.stdout.strip().splitlines()[-1])
    print(f"{'imports (numpy, yaml; no scipy, no numba)':>44} {1e3 * t['imports']:8.1f} ms")
    print(f"{'first simulate() (kernels start-up)':>44} {1e3 * t['first']:8.1f} ms "
          f"(real-time factor {sim / t['first']:.0f})")
    print(f"{'second simulate() in that process':>44} {1e3 * t['second']:8.1f} ms "
          f"(real-time factor {sim / t['second']:.0f})")
    print(f"{'one-time cost of the first run':>44} {1e3 * (t['first'] - t['second']):8.1f} ms")


#: vbi-simulate as a user runs it: one process per run, the paper case with the default
#: kernel (the prebuilt module where ``python -m vbi_ros.kernels`` built one), the same with
#: numba only (``VBI_ROS_PREBUILT=0``), with ``solver.method=banded`` (the numpy/LAPACK
#: reference path) and on the modal bridge: (arguments, environment)
_NUMBA_ONLY = {"VBI_ROS_PREBUILT": "0"}
_MODAL = ["--set", "bridge.model=modal", "--set", "bridge.modes=10"]
COMMAND_CASES = {"fe, default": ([], {}), "fe, numba only": ([], _NUMBA_ONLY),
                 "fe, banded": (["--set", "solver.method=banded"], {}),
                 "modal 10": (_MODAL, {}), "modal, numba": (_MODAL, _NUMBA_ONLY)}
_REPORTED = re.compile(r"over ([0-9.]+) s simulated in ([0-9.]+) s wall \(([0-9.]+)× real time"
                       r"(?:; ([0-9.]+) s of it)?")


def child_env(extra=None) -> dict:
    """The environment of a timed child process: this one's, without
    ``PYTHONDONTWRITEBYTECODE`` (with it, every process compiles vbi_ros's modules again,
    0.39 s per ``vbi-simulate`` process instead of 0.25 s in one run: not what an
    installed package costs), plus ``extra``."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env.update(extra or {})
    return env


def command_runs(quick: bool) -> None:
    """``vbi-simulate config/paper.yaml`` as separate processes, the cases alternated: the
    process's wall time (interpreter, imports, numba start-up, run, .npz) and the run's
    own line (its wall time, the numba start-up part of it, real-time factor)."""
    import tempfile

    from vbi_ros.physics import _prebuilt

    print()
    print("vbi-simulate as a command (a fresh process per run, cases alternated; medians; prebuilt module: "
          + ("yes" if _prebuilt.module_path().exists() else "none, run python -m vbi_ros.kernels") + ")")
    rows = {name: [] for name in COMMAND_CASES}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(3 if quick else 5):
            for name, (extra, env) in COMMAND_CASES.items():
                t0 = time.perf_counter()
                res = subprocess.run([sys.executable, "-m", "vbi_ros.cli.simulate", str(ROOT / "config/paper.yaml"),
                                      "--out", f"{tmp}/run.npz", "--overwrite", *extra],
                                     capture_output=True, text=True, cwd=ROOT, check=True,
                                     env=child_env(env))
                process = time.perf_counter() - t0
                sim, wall, _, startup = _REPORTED.search(res.stdout).groups()
                rows[name].append((process, float(wall), float(startup or 0.0), float(sim)))
    print(f"{'case':>15} {'process s':>10} {'run s':>8} {'start-up s':>11} {'RTF run':>8} "
          f"{'RTF w/o start-up':>17} {'RTF process':>12}")
    med = {}
    for name, runs in rows.items():
        process, wall, startup, sim = (statistics.median(r[i] for r in runs) for i in range(4))
        med[name] = (process, wall, wall - startup)
        print(f"{name:>15} {process:10.3f} {wall:8.3f} {startup:11.3f} {sim / wall:8.1f} "
              f"{sim / (wall - startup):17.1f} {sim / process:12.1f}")
    banded = med["fe, banded"]
    for name in ("fe, default", "fe, numba only"):
        fast = med[name]
        print(f"banded / {name.split(', ')[1]} time ratio: process {banded[0] / fast[0]:.1f}, "
              f"run {banded[1] / fast[1]:.1f}, run without start-up {banded[2] / fast[2]:.1f}")


def marginal_cost(cases, quick: bool) -> None:
    """Cost per simulated second on the bridge: whole runs of 3 s and 6 s alternated
    (both with the wheel on the deck throughout); the difference is what each further
    simulated second costs, the rest what a run costs whatever its length."""
    print()
    print("Marginal cost per simulated second (whole runs of 3 s and 6 s alternated, fast; medians)")
    print(f"{'bridge':>10} {'3 s ms':>8} {'6 s ms':>8} {'ms per simulated s':>19} {'marginal RTF':>13} "
          f"{'fixed ms':>9}")
    for name, params in cases.items():
        t = {3.0: [], 6.0: []}
        for _ in range(5 if quick else 9):
            for dur in t:
                t[dur].append(whole_run(dict(params, **{"simulation.duration": dur}), "fast")[0])
        m3, m6 = (statistics.median(t[d]) for d in (3.0, 6.0))
        per_s = (m6 - m3) / 3.0
        print(f"{name:>10} {1e3 * m3:8.2f} {1e3 * m6:8.2f} {1e3 * per_s:19.2f} {1.0 / per_s:13.0f} "
              f"{1e3 * (m6 - 6.0 * per_s):9.2f}")


def timed_run(params, method, steps_limit=None):
    t0 = time.perf_counter()
    st = stepper_from_params(params, method=method)
    prep = time.perf_counter() - t0
    if steps_limit is None:
        t1 = time.perf_counter()
        st.run()
        wall = time.perf_counter() - t1
        steps = st.n_steps
    else:
        t1 = time.perf_counter()
        count = 0
        while count < steps_limit and st.advance() is not None:
            count += st.substeps
        wall = time.perf_counter() - t1
        steps = count
    return prep, wall, steps, st


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions, no 2560-element dense")
    ap.add_argument("--ros", action="store_true",
                    help="also time the full ROS pipeline and rclpy's floor (about 2 min)")
    args = ap.parse_args()
    base = load_parameter_file(ROOT / "config/paper.yaml", BRIDGE_SIM_SCHEMA)

    # warm the numba cache so compile time is not counted
    for params in whole_run_cases(base).values():
        stepper_from_params(dict(params, **{"simulation.duration": 0.01}), method="fast").run()

    whole_run_tables(base, args.quick)
    command_runs(args.quick)
    print()
    print("Integration alone: paper crossing (config/paper.yaml: wheel_two_mass, ISO 8608 class "
          f"{base['road.iso_class']}, 40 elements, 6 s simulated)")
    print(f"{'method':>8} {'substeps':>8} {'road+envelope s':>16} {'integration s':>14} "
          f"{'RTF integration':>16} {'RTF total':>10} {'µs/step':>8}")
    for sub in (1, 4):
        p = dict(base, **{"solver.substeps": sub})
        for method in ("fast", "banded", "dense"):
            limit = 2000 if method == "dense" else None
            prep, wall, steps, st = timed_run(p, method, limit)
            per_step = wall / steps
            crossing = per_step * st.n_steps
            sim = st.n_steps * st.dt
            note = " (extrapolated)" if limit else ""
            print(f"{method:>8} {sub:>8} {prep:16.3f} {crossing:14.3f} {sim / crossing:16.1f} "
                  f"{sim / (crossing + prep):10.1f} {1e6 * per_step:8.2f}{note}")

    print()
    print("Time per internal step vs. elements (smooth road, two_mass, 1 sub-step)")
    print(f"{'elements':>8} {'fast µs':>9} {'banded µs':>10} {'dense µs':>10} {'fast/40':>8} {'banded/40':>10}")
    ref = {}
    for ne in (40, 160, 640, 2560):
        p = dict(base, **{"bridge.elements": ne, "road.profile": "smooth", "vehicle.model": "two_mass",
                          "solver.substeps": 1})
        row = {}
        dense_steps = {40: 300, 160: 20, 640: 3, 2560: 0 if args.quick else 2}[ne]
        for method, limit in (("fast", None), ("banded", 3000), ("dense", dense_steps)):
            if limit == 0:
                row[method] = float("nan")
                continue
            _, wall, steps, _ = timed_run(p, method, limit)
            row[method] = 1e6 * wall / steps
        if ne == 40:
            ref = row
        print(f"{ne:>8} {row['fast']:9.2f} {row['banded']:10.2f} {row['dense']:10.1f} "
              f"{row['fast'] / ref['fast']:8.2f} {row['banded'] / ref['banded']:10.2f}")
    print("\nLinear growth means ×4 per row once per-call overhead is amortised; dense grows ×16-64.")
    if args.ros:
        ros_pipeline()
    return 0


def ros_pipeline() -> None:
    """Full ROS pipeline (bridge_sim, identifier, recorder as separate processes) and
    rclpy's own floor: one round of bench/ros_speed.py (its ``--repeats`` and
    ``--baseline`` give ranges and before/after)."""
    import ros_speed  # bench/ is this script's directory, first on sys.path

    ros_speed.main(["--repeats", "1"])


if __name__ == "__main__":
    sys.exit(main())

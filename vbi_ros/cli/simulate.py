"""``vbi-simulate``: offline vehicle-bridge simulation from a ROS 2 parameter file.

    vbi-simulate CONFIG.yaml --out RESULT.npz [--set key=value ...] [--overwrite]

Reads the ``bridge_sim: ros__parameters:`` section of CONFIG.yaml (the same file the
``bridge_sim`` node takes with ``--params-file``; sections of other nodes are
ignored), runs one pass and writes RESULT.npz with one row per sensor sample from
t = 0 (SI units, upward positive, accelerations kinematic; docs/conventions.md):
``t, x_center, x_contact, wheel_lift, body_disp, body_acc, axle_disp, axle_acc,
body_vel, axle_vel, contact_force, bridge_mid_disp, bridge_mid_acc`` (``body_acc``,
``axle_acc``: what the accelerometers report, see ``imu.sampling``), and for
``quarter_car`` ``contact_disp, contact_acc`` (the tyre's far end, the wheel path); for
``two_axle`` (:data:`TWO_AXLE_OUTPUT_FIELDS`) ``t, x_center`` (the body centre),
``body_disp, body_vel, body_acc`` (at the body centre), ``pitch`` (rad, about +y:
positive nose down), ``pitch_rate`` (rad/s), ``pitch_acc`` (rad/s²), for each axle
``front_`` and ``rear_`` + ``x_center, x_contact, wheel_lift, axle_disp, axle_vel,
axle_acc, contact_force, contact_disp, contact_acc``, and ``bridge_mid_disp,
bridge_mid_acc``;
``bridge_frequencies`` (Hz, the bridge model's first modes, of the damaged bridge if
``bridge.damage`` is set) and ``bridge_damping_ratios`` (of those modes), plus
``parameters`` (the resolved parameters as JSON, with an automatic ``bridge.elements``
or ``bridge.modes`` replaced by the number used).

Exit status: 0 on success, 2 for a bad configuration (the message names the parameter,
its value and the allowed range) or an OUT that cannot be written (refused before the
run), 130 after Ctrl-C or SIGTERM, 1 for other failures.  RESULT.npz appears only
complete: it is written beside OUT and renamed onto it, and nothing is left otherwise.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from ..params import ParameterError, load_parameter_file
from ..physics.vbi import AXLE_FIELDS
from ..scenario import (
    BRIDGE_SIM_SCHEMA,
    REPORTED_MODES,
    bridge_summary,
    bridge_warnings,
    check_memory,
    stepper_from_params,
)
from . import INTERRUPTED, stops_quietly

OUTPUT_FIELDS = ("t", "x_center", "x_contact", "wheel_lift", "body_disp", "body_acc", "axle_disp",
                 "axle_acc", "body_vel", "axle_vel", "contact_force", "bridge_mid_disp", "bridge_mid_acc")
#: quarter_car adds its wheel path (the tyre's far end)
QUARTER_CAR_OUTPUT_FIELDS = OUTPUT_FIELDS + ("contact_disp", "contact_acc")
#: two_axle: the body centre, its pitch, each axle (front_*, rear_*) and the midspan
TWO_AXLE_OUTPUT_FIELDS = (("t", "x_center", "body_disp", "body_vel", "body_acc", "pitch", "pitch_rate", "pitch_acc")
                          + tuple(f"{axle}_{f}" for axle in ("front", "rear") for f in AXLE_FIELDS)
                          + ("bridge_mid_disp", "bridge_mid_acc"))


def output_fields(model: str) -> tuple[str, ...]:
    """The per-sample arrays vbi-simulate writes for a ``vehicle.model``."""
    return {"quarter_car": QUARTER_CAR_OUTPUT_FIELDS, "two_axle": TWO_AXLE_OUTPUT_FIELDS}.get(model, OUTPUT_FIELDS)


def simulate(params: dict, progress: bool = False) -> dict[str, np.ndarray]:
    """Run one pass described by validated ``params``; the arrays written to the .npz.
    ``progress``: a progress bar on stderr when it is a terminal (tqdm; quiet otherwise,
    and tqdm, ~25 ms of imports, is then not loaded)."""
    stepper = stepper_from_params(params)
    if progress and sys.stderr.isatty():
        from tqdm import tqdm

        with tqdm(total=stepper.n_samples, unit="sample", unit_scale=True, desc="vbi-simulate",
                  leave=False, file=sys.stderr) as bar:
            result = stepper.run(progress=bar.update)
            bar.refresh()   # draw the final count even when the run beat tqdm's refresh interval
    else:
        result = stepper.run()
    out = {name: result[name] for name in output_fields(params["vehicle.model"])}
    out["bridge_frequencies"] = stepper.bridge.frequencies(REPORTED_MODES)
    out["bridge_damping_ratios"] = stepper.bridge.damping_ratios(REPORTED_MODES)
    out["bridge_summary"] = np.array(bridge_summary(stepper.bridge, params))
    out["vehicle_frequencies"] = stepper.scan.frequencies()
    out["traffic_count"] = np.array(len(stepper.traffic))
    used = dict(params)              # an automatic mesh or mode count (0): the one used
    if stepper.bridge.model == "fe":
        used["bridge.elements"] = int(stepper.bridge.elements)
    else:
        used["bridge.modes"] = int(stepper.bridge.modes)
    out["parameters"] = np.array(json.dumps(used))
    return out


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="vbi-simulate", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("config", help="ROS 2 parameter YAML file with a 'bridge_sim' section")
    ap.add_argument("--out", required=True, help="output .npz file")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="override one parameter, e.g. --set vehicle.speed=10.0 (repeatable)")
    ap.add_argument("--overwrite", action="store_true", help="replace OUT if it exists")
    ap.add_argument("--quiet", action="store_true", help="print nothing on success (and no progress bar; "
                    "the bar is only shown on a terminal)")
    return ap


@stops_quietly("vbi-simulate")
def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    out = Path(args.out)
    if out.suffix != ".npz":
        out = out.with_suffix(out.suffix + ".npz") if out.suffix else out.with_suffix(".npz")
    try:
        params = load_parameter_file(args.config, BRIDGE_SIM_SCHEMA, args.overrides)
        check_memory(params)     # before the warnings, as every refusal below
    except ParameterError as exc:
        print(f"vbi-simulate: configuration error: {exc}", file=sys.stderr)
        return 2
    if out.exists() and not args.overwrite:
        print(f"vbi-simulate: {out} exists; pass --overwrite to replace it", file=sys.stderr)
        return 2
    # written next to OUT and renamed onto it: an interrupted or failed run leaves no OUT;
    # made before the run, so that an OUT that cannot be written is refused at once
    tmp = out.with_name(out.name + ".partial.npz")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp.open("wb").close()
    except OSError as exc:
        why = f"{out.parent} is a file" if out.parent.is_file() else exc.strerror or exc
        print(f"vbi-simulate: cannot write {out}: {why}", file=sys.stderr)
        return 2
    try:
        for warning in bridge_warnings(params):      # after every refusal: a refused run prints only its error
            print(f"vbi-simulate: warning: {warning}", file=sys.stderr)
        start = time.perf_counter()
        startup = compiler_startup()
        result = simulate(params, progress=not args.quiet)
        wall = time.perf_counter() - start
        np.savez(tmp, **result)
        tmp.replace(out)
    except ParameterError as exc:
        print(f"vbi-simulate: configuration error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:          # e.g. the disk filled up while writing
        print(f"vbi-simulate: cannot write {out}: {exc.strerror or exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:       # Ctrl-C or SIGTERM
        print(f"vbi-simulate: interrupted; {out} not written", file=sys.stderr)
        return INTERRUPTED
    finally:
        tmp.unlink(missing_ok=True)
    if not args.quiet:
        print(summary(params, result, wall, out, startup))
    return 0


def compiler_startup() -> float:
    """Seconds spent bringing up the compiled kernels, once per process (~0 afterwards):
    loading the prebuilt module, or ``import numba`` and its CPU target without one.  Part
    of a run's wall time, reported apart because a longer run does not pay it again
    (docs/performance.md)."""
    start = time.perf_counter()
    from ..physics._fast import start_compiler

    start_compiler()
    return time.perf_counter() - start


def summary(params: dict, r: dict[str, np.ndarray], wall: float, out: Path, startup: float = 0.0) -> str:
    """Short text summary: model frequencies, peak responses, wall time (``startup``: the
    part of ``wall`` that was the process's one-time compiler start-up)."""
    from ..physics.beam import analytical_frequencies

    fa = analytical_frequencies(params["bridge.length"], params["bridge.elastic_modulus"],
                                params["bridge.second_moment_of_area"], params["bridge.mass_per_length"],
                                REPORTED_MODES)
    sim_time = float(r["t"][-1])
    lines = [
        f"vbi-simulate: {params['vehicle.model']} at {params['vehicle.speed']:g} m/s, road "
        f"{params['road.profile']}"
        + (f" class {params['road.iso_class']}" if params["road.profile"] == "iso8608" else "")
        + f", Δt = {params['solver.time_step']:g} s × 1/{params['solver.substeps']}",
        str(r["bridge_summary"]),
        "bridge frequencies (Hz):  mode      model   undamaged analytical   damping ratio",
    ]
    for i, (f, g, z) in enumerate(zip(r["bridge_frequencies"], fa, r["bridge_damping_ratios"]), start=1):
        lines.append(f"                           {i:>2}  {f:9.4f}  {g:20.4f}  {100 * z:12.3g} %")
    axles = ("front_", "rear_") if "front_axle_acc" in r else ("",)
    rows = [("vehicle frequencies on a rigid road", ", ".join(f"{f:.4g}" for f in r["vehicle_frequencies"])
             + " Hz" + (f"; {int(r['traffic_count'])} traffic vehicles" if int(r["traffic_count"]) else "")),
            ("peak |bridge midspan deflection|", f"{1e3 * np.abs(r['bridge_mid_disp']).max():.4f} mm"),
            ("peak |bridge midspan accel.|", f"{np.abs(r['bridge_mid_acc']).max():.4f} m/s²"),
            ("peak |body acceleration|", f"{np.abs(r['body_acc']).max():.4f} m/s²")]
    if "pitch" in r:
        rows.append(("peak |pitch|, |pitch rate|", f"{np.abs(r['pitch']).max():.4g} rad, "
                     f"{np.abs(r['pitch_rate']).max():.4g} rad/s"))
    for axle in axles:
        name = f"{axle.rstrip('_')} axle" if axle else "axle"
        force = r[f"{axle}contact_force"]
        rows += [(f"peak |{name} acceleration|", f"{np.abs(r[f'{axle}axle_acc']).max():.4f} m/s²"),
                 (("" if not axle else f"{name} ") + "contact force range",
                  f"{force.min() / 1e3:.3f} .. {force.max() / 1e3:.3f} kN")]
    width = max(len(label) for label, _ in rows) + 1
    lines += [f"{label:<{width}}= {value}" for label, value in rows]
    lines += [
        f"{r['t'].size} samples over {sim_time:.3f} s simulated in {wall:.3f} s wall "
        f"({sim_time / wall if wall > 0 else float('inf'):.1f}× real time"
        + (f"; {startup:.3f} s of it the process's one-time compiler start-up, {sim_time / (wall - startup):.0f}× "
           "without" if startup > 0.01 and wall > startup else "") + ")",
        f"wrote {out}",
    ]
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""``vbi-scan``: run a full drive-by scan as separate ROS 2 processes and print the result.

    vbi-scan CONFIG.yaml [--record BAG_DIR] [--monitor DATABASE] [--foxglove] [--passes N]
             [--damage-at-pass K] [--timeout S] [--namespace NS] [--json FILE] [--ros-args ...]

Starts ``monitor`` (with ``--monitor``: every crossing into that SQLite database, its
section ``monitor:`` of the parameter file), ``identifier``, ``recorder`` (with
``--record``), ``foxglove_bridge`` (with ``--foxglove``) and ``bridge_sim`` from one
parameter file, all but the simulator with ``use_sim_time`` (the simulator publishes
``/clock``), waits for the crossing's estimate and stops them
(:func:`vbi_ros.nodes.pipeline.run_scan`), then prints, for each true bridge frequency
(``bridge/modal_frequencies``), the nearest identified frequency and the relative error
(a mode is "not found" beyond 5 %; errors above 1 % are flagged), and the identified
peaks within 1 % of none of the listed modes (the bridge's higher modes among them).
Arguments after ``--ros-args`` go to every node.
With ``--monitor`` every crossing the monitor stores is printed as it comes (crossings in
the database, each mode's level and shift).  ``--damage-at-pass K`` (with several passes):
the simulator starts on the healthy bridge and, during pass K, gets CONFIG's damage zones
(``bridge.damage.*``) as a run-time parameter change, which it applies from pass K+1: the
live counterpart of ``vbi-campaign --damage-at``.
Ctrl-C or SIGTERM (e.g. to end ``--passes 0``, crossings until stopped) stops the nodes
in order, prints what was identified so far and exits with status 130.
Exit status: 0 when the scan completed, 1 otherwise (2 for a refused configuration, 130
when interrupted).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..nodes import launcher
from ..nodes.pipeline import ScanResult, run_scan
from ..params import ParameterError, load_parameter_file
from ..scenario import BRIDGE_SIM_SCHEMA, DAMAGE_PARAMETERS, check_damage_request, damage_description
from . import INTERRUPTED


def match_table(true_f, found) -> list[tuple[int, float, float | None, float | None]]:
    """For each true frequency f the nearest identified one g and (g - f) / f."""
    rows = []
    for i, f in enumerate(true_f, start=1):
        if found:
            g = min(found, key=lambda x: abs(x - f))
            rows.append((i, f, g, (g - f) / f))
        else:
            rows.append((i, f, None, None))
    return rows


def format_table(result: ScanResult) -> str:
    lines = ["mode   true f (Hz)   identified (Hz)   rel. error"]
    for i, f, g, e in match_table(result.true_frequencies, result.identified):
        if g is None or abs(e) > 0.05:
            lines.append(f"{i:>4} {f:13.4f}   {'not found':>15}   {'-':>10}")
        else:
            flag = "" if abs(e) <= 0.01 else "  (> 1 %)"
            lines.append(f"{i:>4} {f:13.4f}   {g:15.4f}   {100 * e:+9.3f} %{flag}")
    extra = [g for g in result.identified
             if all(abs(g - f) > 0.01 * f for f in result.true_frequencies)]
    lines.append("all identified peaks (Hz): " + ", ".join(f"{g:.3f}" for g in result.identified))
    lines.append(f"peaks within 1 % of none of these modes (higher bridge modes included): {len(extra)}"
                 + (" (" + ", ".join(f"{g:.3f}" for g in extra) + ")" if extra else ""))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args: list[str] = []
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        argv, ros_args = argv[:i], argv[i + 1:]
    ap = argparse.ArgumentParser(prog="vbi-scan", description=__doc__.split("\n\n")[0])
    ap.add_argument("config", help="parameter file with bridge_sim: and identifier: sections")
    ap.add_argument("--record", metavar="BAG_DIR", help="also record the scan to this bag directory")
    ap.add_argument("--foxglove", action="store_true",
                    help="also start foxglove_bridge (live view on ws://127.0.0.1:8765; needs foxglove-sdk)")
    ap.add_argument("--timeout", type=float, default=600.0, help="wall-clock limit, s (default 600)")
    ap.add_argument("--namespace", default="/", help="ROS namespace of the scan's nodes, e.g. /truck1")
    ap.add_argument("--json", metavar="FILE", help="also write the result as JSON")
    ap.add_argument("--monitor", metavar="DATABASE", help="also run the monitor node into this SQLite database")
    ap.add_argument("--passes", type=int, default=None, help="simulation.passes (default: CONFIG's)")
    ap.add_argument("--damage-at-pass", type=int, default=None, metavar="K",
                    help="start on the healthy bridge and switch CONFIG's bridge.damage.* zones on during pass K "
                         "(applied from pass K+1)")
    args = ap.parse_args(argv)
    # from here on SIGINT and SIGTERM only set the launcher's flag: run_scan stops the nodes
    # in order, the result so far is reported, and the exit status is 130
    launcher.install()
    if not Path(args.config).is_file():
        print(f"vbi-scan: no such parameter file: {args.config}", file=sys.stderr)
        return 2
    zones = None
    if args.damage_at_pass is not None:
        try:
            params = load_parameter_file(args.config, BRIDGE_SIM_SCHEMA)
            passes = params["simulation.passes"] if args.passes is None else args.passes
            check_damage_request(params, args.damage_at_pass, passes, option="--damage-at-pass", first=1)
        except ParameterError as exc:
            print(f"vbi-scan: configuration error: {exc}", file=sys.stderr)
            return 2
        zones = {name: list(params[name]) for name in DAMAGE_PARAMETERS}
        print(f"vbi-scan: passes 1-{args.damage_at_pass} on the healthy bridge, then {damage_description(params)}")
    start = time.monotonic()
    result = run_scan(args.config, record=args.record, foxglove=args.foxglove, timeout=args.timeout,
                      ros_args=ros_args, namespace=args.namespace, monitor=args.monitor, passes=args.passes,
                      damage_at_pass=args.damage_at_pass, damage_zones=zones,
                      stopped=launcher.stopped)
    wall = time.monotonic() - start
    if args.json:
        import dataclasses
        import json

        Path(args.json).write_text(json.dumps(dict(dataclasses.asdict(result), wall_time=wall), indent=2))
    codes = result.exit_codes
    if 2 in (codes.get("bridge_sim"), codes.get("identifier"), codes.get("monitor")):
        print("vbi-scan: a node refused its parameters (see its message above)", file=sys.stderr)
        return 2
    if result.interrupted and not result.identified:
        print(f"vbi-scan: interrupted after {wall:.1f} s, before a crossing was identified", file=sys.stderr)
        return INTERRUPTED
    if not result.true_frequencies or not result.identified:
        print(f"vbi-scan: scan incomplete (exit codes {codes})", file=sys.stderr)
        return 1
    print(format_table(result))
    damage_ok = True
    if args.damage_at_pass is not None:
        damage_ok = result.damage_result == "ok"
        if result.damage_set_in_pass is None:
            print(f"vbi-scan: the damage zones were never sent: the scan ended before pass {args.damage_at_pass}",
                  file=sys.stderr)
        elif not damage_ok:
            print(f"vbi-scan: bridge_sim refused the damage zones: {result.damage_result}", file=sys.stderr)
        else:
            pairs = ", ".join(f"{a:.3f} -> {b:.3f}" for a, b in zip(result.healthy_frequencies,
                                                                    result.true_frequencies))
            print(f"damage switched on during pass {result.damage_set_in_pass} (from pass "
                  f"{result.damage_set_in_pass + 1} on); bridge frequencies (Hz): {pairs}")
    if args.monitor:
        print(f"monitor: {result.monitor_crossings} crossings in {args.monitor}")
        for line in result.monitor_statuses:
            print("  " + line)
    print(f"scan {'interrupted' if result.interrupted else 'finished'} in {wall:.1f} s wall"
          + (f"; bag: {args.record}" if args.record else ""))
    if result.interrupted:
        return INTERRUPTED
    return 0 if damage_ok and all(c == 0 for c in codes.values()) else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

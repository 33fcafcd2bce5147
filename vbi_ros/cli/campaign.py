"""``vbi-campaign``: an offline monitoring campaign, many passes into a monitoring database.

    vbi-campaign CONFIG.yaml --passes N [--damage-at K] --out DIR
                 [--speed-spread 0.1] [--noise-density D] [--seed S]
                 [--workers 2 | --scheduler tcp://host:8786] [--set key=value ...] [--overwrite]

CONFIG is a ROS 2 parameter file: its ``bridge_sim`` section is the bridge and vehicle,
its ``identifier`` section the identification (as the nodes read them), an optional
``monitor`` section the monitoring parameters (:data:`vbi_ros.monitoring.MONITOR_SCHEMA`).
Passes 1..K run on the healthy bridge, K+1..N with the configured damage zones
(``bridge.damage.*``); without ``--damage-at`` every pass is healthy.  Pass-to-pass
variation: :mod:`vbi_ros.campaign` (speed ±``--speed-spread``, a new road seed per pass
on an ISO 8608 road, accelerometer noise of density ``--noise-density`` m/s²/√Hz, default
the configuration's ``imu.noise_density`` or, when that is 0, 1e-5).

Writes into DIR: ``monitoring.db`` (the database the ``monitor`` node writes), ``trend.png``
(frequency shift against the pass, baselines, alarms), ``passes.csv`` (one row per pass:
speed, road seed, damaged, identified and true frequencies) and ``summary.json`` (the
final status of every mode, the first alarm).  Passes run on a dask cluster: a
LocalCluster of ``--workers`` processes (default 2), an existing scheduler
(``--scheduler``), or in this process with ``--workers 0``; a progress bar shows on a
terminal.

Exit status: 0 when the campaign ran; 2 for a bad configuration or usage (the message
names the parameter, its value and the allowed range), an existing DIR/monitoring.db
without ``--overwrite`` or a file there that is not a monitoring database; 130 after
Ctrl-C or SIGTERM (the database keeps every pass finished by then, and the other outputs
are not written); 1 otherwise.
"""
from __future__ import annotations

import argparse
import csv
import json
import logging
import sys
import time
from pathlib import Path
from typing import Any

from ..campaign import DEFAULT_NOISE_DENSITY, campaign_specs, ingest, result_row, run_pass
from ..monitoring import LEVEL_NAMES, MONITOR_SCHEMA, Monitor, MonitoringStore, StoreError
from ..nodes.identifier_schema import IDENTIFIER_NODE_SCHEMA
from ..params import ParameterError, load_parameter_file, node_section, safe_load
from ..scenario import BRIDGE_SIM_SCHEMA, check_damage_request
from . import INTERRUPTED, stops_quietly

PROG = "vbi-campaign"
DATABASE = "monitoring.db"


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("config", help="ROS 2 parameter file (bridge_sim, identifier and optional monitor sections)")
    ap.add_argument("--passes", type=int, required=True, help="number of passes N")
    ap.add_argument("--damage-at", type=int, default=None, metavar="K",
                    help="passes 1..K healthy, K+1..N with the configured damage (default: all healthy)")
    ap.add_argument("--out", required=True, metavar="DIR", help="output directory")
    ap.add_argument("--speed-spread", type=float, default=0.1,
                    help="relative speed variation, uniform ±spread around vehicle.speed (default 0.1)")
    ap.add_argument("--noise-density", type=float, default=None,
                    help="accelerometer noise density, m/s^2/sqrt(Hz) (default: imu.noise_density of "
                         f"CONFIG, or {DEFAULT_NOISE_DENSITY:g} when that is 0; 0 = none)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the pass-to-pass variation (default 0)")
    ap.add_argument("--workers", type=int, default=2,
                    help="dask LocalCluster worker processes (default 2; 0 = run in this process)")
    ap.add_argument("--scheduler", default=None, help="address of an existing dask scheduler")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="override a bridge_sim parameter, e.g. --set bridge.elements=80 (repeatable)")
    ap.add_argument("--source", default="/", help="source namespace recorded for the passes (default '/')")
    ap.add_argument("--overwrite", action="store_true", help="replace a previous campaign in DIR")
    return ap


def monitor_parameters(config: str, database: Path) -> dict[str, Any]:
    """The ``monitor`` section of CONFIG (defaults without one), database = ``database``."""
    document = safe_load(Path(config).read_text(encoding="utf-8"))
    try:
        values = node_section(document, "monitor", config)
    except ParameterError:
        values = {}
    values["database"] = str(database)
    return MONITOR_SCHEMA.resolve(values)


def _progress(total: int):
    from tqdm import tqdm

    # tqdm on a terminal; quiet when stderr is not one (logs, CI)
    return tqdm(total=total, unit="pass", disable=None, file=sys.stderr, dynamic_ncols=True)


def _results(specs, base, ident, noise, workers: int, scheduler: str | None):
    """Pass results in pass order, computed in this process or on dask."""
    if workers == 0 and scheduler is None:
        for spec in specs:
            yield run_pass(base, ident, spec, noise)
        return
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise SystemExit(f"{PROG}: dask.distributed is not installed; run with --workers 0") from None
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        # CRITICAL: at close, a worker's heartbeat can race the scheduler's shutdown and
        # log its OSError with a traceback at ERROR (seen on a loaded machine); a pass that
        # fails reaches this process as the exception of its future, not as a log line
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.CRITICAL)
        client = Client(cluster)
    try:
        futures = client.map(run_pass, [base] * len(specs), [ident] * len(specs), specs,
                             [noise] * len(specs), pure=False)
        ready: dict[int, Any] = {}
        index = {f.key: s.index for f, s in zip(futures, specs)}
        nxt = specs[0].index if specs else 0
        for fut in as_completed(futures):
            ready[index[fut.key]] = fut.result()
            fut.release()
            while nxt in ready:
                yield ready.pop(nxt)
                nxt += 1
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


@stops_quietly(PROG)
def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    out = Path(args.out)
    try:
        if args.passes < 1:
            raise ParameterError("--passes", args.passes, "integer >= 1", "out of range")
        if not 0.0 <= args.speed_spread < 1.0:
            raise ParameterError("--speed-spread", args.speed_spread, "[0, 1)", "out of range")
        if args.workers < 0:
            raise ParameterError("--workers", args.workers, "integer >= 0", "out of range")
        base = load_parameter_file(args.config, BRIDGE_SIM_SCHEMA, args.overrides)
        ident = load_parameter_file(args.config, IDENTIFIER_NODE_SCHEMA)
        check_damage_request(base, args.damage_at, args.passes)
        noise = args.noise_density
        if noise is None:
            noise = base["imu.noise_density"] or DEFAULT_NOISE_DENSITY
        if not 0.0 <= noise <= 10.0:
            raise ParameterError("--noise-density", noise, "[0, 10] m/s^2/sqrt(Hz)", "out of range")
        out.mkdir(parents=True, exist_ok=True)
        db_path = out / DATABASE
        mon_params = monitor_parameters(args.config, db_path)
    except ParameterError as exc:
        print(f"{PROG}: configuration error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"{PROG}: error: {out}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    try:
        if db_path.exists():
            MonitoringStore(db_path, read_only=True).close()    # refuses a foreign file, touches nothing
            if not args.overwrite:
                print(f"{PROG}: {db_path} exists; pass --overwrite to replace the campaign", file=sys.stderr)
                return 2
            for suffix in ("", "-wal", "-shm"):
                Path(str(db_path) + suffix).unlink(missing_ok=True)
        store = MonitoringStore(db_path)
    except StoreError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    if args.damage_at is not None and args.damage_at < mon_params["baseline_crossings"]:
        print(f"{PROG}: warning: damage after pass {args.damage_at}, inside the baseline of the first "
              f"{mon_params['baseline_crossings']} crossings (monitor parameter baseline_crossings): the baseline "
              f"will include damaged passes", file=sys.stderr)
    specs = campaign_specs(base, args.passes, damage_at=args.damage_at, speed_spread=args.speed_spread,
                           seed=args.seed)
    start = time.monotonic()
    rows: list[dict] = []
    first_alarm: dict | None = None
    bar = _progress(len(specs))

    def on_result(r, cr) -> None:
        nonlocal first_alarm
        rows.append(result_row(r))
        if cr.alarms and first_alarm is None:
            first_alarm = {"pass": r.index, "modes": cr.alarms,
                           "passes_after_damage": None if args.damage_at is None else r.index - args.damage_at}
        bar.update(1)
        bar.set_postfix_str(f"{len(cr.statuses)} modes, "
                            f"{sum(s.level == 2 for s in cr.statuses)} in alarm", refresh=False)

    try:
        with store:
            monitor = Monitor(store, mon_params)
            ingest(monitor, _results(specs, base, ident, noise, args.workers, args.scheduler),
                   source=args.source, on_result=on_result)
            statuses = monitor.statuses()
            counts = store.counts()
    except KeyboardInterrupt:       # Ctrl-C or SIGTERM
        bar.close()
        with MonitoringStore(db_path, read_only=True) as kept:   # what was committed, not what was seen
            count = kept.counts()["crossings"]
        print(f"{PROG}: interrupted after {count} passes; {db_path} holds them", file=sys.stderr)
        return INTERRUPTED
    bar.close()
    wall = time.monotonic() - start
    with open(out / "passes.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    summary = {
        "config": str(args.config), "passes": args.passes, "damage_at": args.damage_at,
        "speed_spread": args.speed_spread, "noise_density": noise, "seed": args.seed,
        "wall_time_s": round(wall, 2), "database": str(db_path), "counts": counts, "first_alarm": first_alarm,
        "modes": [{"mode": s.mode, "level": LEVEL_NAMES[s.level], "estimate_hz": s.estimate,
                   "estimate_sigma_hz": s.estimate_sigma, "baseline_hz": s.baseline, "shift": s.shift,
                   "shift_sigma": s.shift_sigma, "alarm_crossing": s.alarm_crossing,
                   "change_crossing": s.change_crossing, "message": s.message} for s in statuses],
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    from ..plot.figure import save_figure
    from ..plot.trend import draw_trend, read_trend

    data = read_trend(db_path)
    if data["modes"]:
        title = f"{Path(args.config).name}: {args.passes} passes" + (
            f", damage after pass {args.damage_at}" if args.damage_at is not None else "")
        save_figure(draw_trend(data, damage_at=args.damage_at, title=title), out / "trend.png", "png")
    print(f"{PROG}: {args.passes} passes in {wall:.1f} s, noise {noise:g} m/s^2/sqrt(Hz); "
          f"{counts['modes']} modes tracked; database {db_path}")
    for s in statuses:
        print(f"  mode {s.mode}: {LEVEL_NAMES[s.level]:5s} {s.message}")
    if first_alarm:
        print(f"  first alarm at pass {first_alarm['pass']} (modes {first_alarm['modes']})")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

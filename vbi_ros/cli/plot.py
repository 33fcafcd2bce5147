"""``vbi-plot``: one figure of a recorded drive-by crossing (a rosbag2 MCAP bag).

    vbi-plot BAG --out FIGURE.png [--config CONFIG.yaml] [--overwrite]
    vbi-plot --database monitoring.db --out TREND.png [--overwrite]   (vbi_ros.plot.trend)

BAG is a bag directory (``metadata.yaml`` + ``*.mcap``) or a single ``.mcap`` file, read
and validated with :class:`vbi_ros.bag.BagReader`, decoded with
``rclpy.serialization.deserialize_message`` (:mod:`vbi_ros.plot.recording`).  The figure
(matplotlib, Agg; :mod:`vbi_ros.plot.figure`) shows

(a) the body and axle vertical accelerations ``linear_acceleration.z - g`` (m/s²) of
    ``vehicle/body/imu`` and ``vehicle/axle/imu`` against the simulated time of their
    header stamps (s);
(b) the amplitude spectrum (log scale) of the body acceleration over the crossing,
    computed as the identifier does (:func:`vbi_ros.plot.analysis.crossing_spectrum`, the
    ``identifier`` parameters of CONFIG; the crossing = samples whose wheel-centre
    position, from ``vehicle/odom``, lies in [bridge_start, bridge_end]; the last pass
    if the bag holds several), with the identified frequencies (the last
    ``identification/crossing_frequencies``) and the true ones
    (``bridge/modal_frequencies``, ground truth) marked;
(c) for a rough road only: the wheel path over the road profile (Yang & Cao, Fig. 22.4),
    rebuilt from the ``bridge_sim`` parameters of CONFIG
    (:func:`vbi_ros.scenario.road_from_params`,
    :func:`vbi_ros.physics.envelope.wheel_envelope`) over the odometry's x range: an
    overview and a ~1 m zoom where the wheel path rises most above the profile (r̄ − r).

The profile is not in the bag.  CONFIG (:mod:`vbi_ros.plot.parameters`) defaults to the
parameters stored in the bag's metadata ``custom_data`` (key ``bridge_sim_parameters`` and
optionally ``identifier_parameters``: JSON or YAML, either a flat
``{"vehicle.speed": 5.0, ...}`` mapping or a ROS 2 parameter file text), else
``config/paper.yaml``.

Exit status: 0 on success; 1 for a missing, truncated, corrupt or empty bag, a bag
without Imu data, a bad CONFIG, an unwritable output or an existing output without
``--overwrite`` (one line ``vbi-plot: error: <file>: <reason>`` on stderr); 2 for usage
errors; 130 after Ctrl-C or SIGTERM (no figure written).
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ..plot.errors import PlotError
from ..plot.figure import DPI, FIGSIZE_ROAD, FIGSIZE_SMOOTH, FORMATS
from . import stops_quietly

__all__ = ["main", "PlotError", "DPI", "FIGSIZE_ROAD", "FIGSIZE_SMOOTH", "FORMATS"]

PROG = "vbi-plot"


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bag", metavar="BAG", help="bag directory or .mcap file")
    ap.add_argument("--out", required=True, metavar="FIGURE.png",
                    help="output figure; format from the extension (png, pdf, svg, ...)")
    ap.add_argument("--config", metavar="CONFIG.yaml",
                    help="ROS 2 parameter file (bridge_sim and identifier sections); default: the "
                         "bag's stored parameters, else config/paper.yaml")
    ap.add_argument("--overwrite", action="store_true", help="replace FIGURE if it exists")
    return ap


def _check_output(out: Path, overwrite: bool) -> str:
    """The figure format; raises PlotError if OUT cannot be written."""
    if os.path.lexists(out):
        if out.is_dir():
            raise PlotError(out, "output is a directory")
        if not overwrite:
            raise PlotError(out, "output exists; pass --overwrite to replace it")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise PlotError(out, f"cannot write the figure: directory {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PlotError(out, f"cannot write the figure: directory {parent} is not writable")
    if os.path.lexists(out) and not os.access(out, os.W_OK):
        raise PlotError(out, "cannot write the figure: the existing file is not writable")
    return out.suffix.lower().lstrip(".")


def _fail(text: str) -> int:
    """One line on stderr (multi-line reasons, e.g. YAML errors, are joined), exit 1."""
    print(f"{PROG}: error: " + " ".join(text.split()), file=sys.stderr)
    return 1


@stops_quietly(PROG)
def main(argv: list[str] | None = None) -> int:
    """``vbi-plot``: decode, analyse, draw, save; returns the exit status (module doc)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if any(a == "--database" or a.startswith("--database=") for a in argv):
        return main_database(argv)
    args = _parser().parse_args(argv)
    out = Path(args.out)
    fmt = out.suffix.lower().lstrip(".")
    if not fmt:
        _parser().error(f"--out {args.out}: no extension to choose the figure format from (e.g. .png)")
    if fmt not in FORMATS:
        _parser().error(f"--out {args.out}: unsupported figure format '.{fmt}' (supported: "
                        f"{', '.join(FORMATS)})")
    from ..bag import BagError
    from ..plot.analysis import crossing_spectrum, road_panel
    from ..plot.figure import draw, save_figure
    from ..plot.parameters import load_parameters
    from ..plot.recording import read_recording
    try:
        _check_output(out, args.overwrite)
        rec = read_recording(Path(args.bag))
        params = load_parameters(args.config, rec.custom_data)
        spec = crossing_spectrum(rec, params.identifier)
        try:
            road = road_panel(rec, params.bridge)
        except ValueError as exc:   # e.g. a bad road file
            raise PlotError(params.origin, f"cannot rebuild the road: {exc}") from None
        fig = draw(rec, params, spec, road, Path(args.bag).name or str(args.bag))
        save_figure(fig, out, fmt)
    except (BagError, PlotError) as exc:
        return _fail(str(exc))
    except OSError as exc:
        return _fail(f"{exc.filename or out}: {exc.strerror or exc}")
    except Exception as exc:  # noqa: BLE001 - never a traceback
        return _fail(f"{args.bag}: unexpected failure: {type(exc).__name__}: {exc}")
    print(f"{PROG}: wrote {out}")
    return 0


def main_database(argv: list[str]) -> int:
    """``vbi-plot --database DB --out FIGURE``: the trend figure of a monitoring database
    (:mod:`vbi_ros.plot.trend`); exit 1 with one line for a missing, foreign or corrupt
    database, one without modes yet, or an output that cannot be written."""
    ap = argparse.ArgumentParser(prog=PROG, description="trend figure of a monitoring database")
    ap.add_argument("--database", required=True, metavar="DB", help="monitoring database (SQLite)")
    ap.add_argument("--out", required=True, metavar="FIGURE.png", help="output figure (png, pdf, svg, ...)")
    ap.add_argument("--overwrite", action="store_true", help="replace FIGURE if it exists")
    args = ap.parse_args(argv)
    out = Path(args.out)
    fmt = out.suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        ap.error(f"--out {args.out}: no or unsupported figure extension (supported: {', '.join(FORMATS)})")
    from ..plot.figure import save_figure
    from ..plot.trend import draw_trend, read_trend
    try:
        _check_output(out, args.overwrite)
        data = read_trend(args.database)
        if not data["modes"]:
            raise PlotError(args.database, f"no modes yet ({data['counts']['accepted']} crossings)")
        save_figure(draw_trend(data), out, fmt)
    except PlotError as exc:
        return _fail(str(exc))
    except OSError as exc:
        return _fail(f"{exc.filename or out}: {exc.strerror or exc}")
    print(f"{PROG}: wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""``vbi-bag``: inspect and repair rosbag2 MCAP bags (vbi_ros.bag; no ROS needed).

    vbi-bag info BAG                      topics, types, counts, first/last log time
    vbi-bag recover BROKEN.mcap OUT_DIR   rescue every complete chunk/message of a damaged
                                          file (e.g. a SIGKILLed recorder) into a new bag
    vbi-bag check BAG                     validate completely (exit 1 with the reason)

Errors print ``vbi-bag: error: <file>: <reason>`` and exit 1 (usage errors 2); Ctrl-C or
SIGTERM exits 130 (an interrupted recovery leaves no OUT_DIR).
"""
from __future__ import annotations

import argparse
import sys

from vbi_ros import bag as bagmod

from . import INTERRUPTED, stops_quietly


@stops_quietly("vbi-bag")
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="vbi-bag", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("info", help="print topics, types, counts and first/last stamps")
    p.add_argument("bag")
    p = sub.add_parser("check", help="validate a bag")
    p.add_argument("bag")
    p = sub.add_parser("recover", help="rewrite the readable part of a damaged MCAP file as a valid bag")
    p.add_argument("broken")
    p.add_argument("out_dir")
    p.add_argument("--compression", choices=bagmod.COMPRESSIONS, default="zstd")
    a = ap.parse_args(argv)
    try:
        if a.command == "info":
            print(bagmod.bag_info(a.bag))
        elif a.command == "check":
            bag = bagmod.BagReader(a.bag)
            print(f"{a.bag}: ok, {bag.message_count} messages on {len(bag.topics)} topics")
        else:
            writer, damage = bagmod.recover_bag(a.broken, a.out_dir, compression=a.compression)
            print(f"recovered {writer.message_count} messages on {len(writer.topics)} topics "
                  f"into {writer.path}" + (f" (input damage: {damage})" if damage else " (input was intact)"))
    except bagmod.BagError as exc:
        print(f"vbi-bag: error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        print(f"vbi-bag: error: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:       # Ctrl-C or SIGTERM
        print("vbi-bag: interrupted" + (f"; {a.out_dir} not written" if a.command == "recover" else ""),
              file=sys.stderr)
        return INTERRUPTED
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""Command-line tools of vbi_ros (thin: argument parsing and output over the libraries)."""
from __future__ import annotations

import functools
import signal
import sys
import threading

from ..threads import one_blas_thread

one_blas_thread()       # before any tool imports numpy (vbi_ros.threads)

#: exit status of a tool stopped by Ctrl-C or SIGTERM (128 + SIGINT, as a shell reports it)
INTERRUPTED = 130


def _interrupt(_signum, _frame) -> None:
    raise KeyboardInterrupt


def stops_quietly(prog: str):
    """Decorator of a batch tool's ``main``: while it runs, SIGTERM raises the
    KeyboardInterrupt that Ctrl-C raises, so that the tool's own ``except
    KeyboardInterrupt`` removes its partial output either way; one that reaches ``main``
    itself (e.g. during the start-up) prints ``PROG: interrupted`` instead of a traceback.
    Either way the exit status is :data:`INTERRUPTED`.  The previous SIGTERM handler is
    restored when ``main`` returns (tests call it in-process)."""
    def decorate(main):
        @functools.wraps(main)
        def run(*args, **kwargs):
            in_main_thread = threading.current_thread() is threading.main_thread()
            previous = signal.signal(signal.SIGTERM, _interrupt) if in_main_thread else None
            try:
                return main(*args, **kwargs)
            except KeyboardInterrupt:
                print(f"{prog}: interrupted", file=sys.stderr)
                return INTERRUPTED
            finally:
                if in_main_thread:
                    signal.signal(signal.SIGTERM, previous)
        return run
    return decorate

"""Command-line tools of vbi_ros (thin: argument parsing and output over the libraries)."""
from __future__ import annotations

import signal

#: exit status of a tool stopped by Ctrl-C or SIGTERM (128 + SIGINT, as a shell reports it)
INTERRUPTED = 130


def _interrupt(_signum, _frame) -> None:
    raise KeyboardInterrupt


def interrupt_on_sigterm() -> None:
    """Make SIGTERM raise KeyboardInterrupt in the main thread, as Ctrl-C does, so that a
    tool stopped either way removes its partial output and exits with :data:`INTERRUPTED`
    through the same ``except KeyboardInterrupt`` (without it SIGTERM ends the process at
    once, leaving a temporary file behind)."""
    signal.signal(signal.SIGTERM, _interrupt)

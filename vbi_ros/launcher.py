"""Process entry points of the four nodes, with SIGINT/SIGTERM caught from the first moment.

A node process must not lose a Ctrl-C or a SIGTERM that arrives while it is still
importing rclpy, numpy and scipy (about a second): Python's default SIGINT handler raises
KeyboardInterrupt wherever the main thread is, and an import that catches BaseException
swallows it.  Measured here: a SIGINT 0.35 s after start was lost that way, and the
identifier then ran until killed.  So the console scripts (``bridge_sim``, ``identifier``,
``recorder``, ``player``) start here, and ``python -m vbi_ros.<node>`` calls
:func:`install` before its own imports: a signal only sets ``STOP["signal"]``, which each
node's ``main()`` polls (:func:`vbi_ros.node_main.running`), so it shuts down in order
however early the signal came.  Nothing heavy is imported by this module.
"""
from __future__ import annotations

import importlib
import signal

#: ``{"signal": None}`` until SIGINT or SIGTERM arrives, then that signal's number
STOP: dict = {"signal": None}


def _on_signal(signum, _frame) -> None:
    STOP["signal"] = signum


def install() -> dict:
    """Make SIGINT and SIGTERM set :data:`STOP` (idempotent); returns it."""
    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    return STOP


def _run(module: str) -> int:
    install()
    return importlib.import_module(module).main()


def bridge_sim() -> int:
    return _run("vbi_ros.bridge_sim_node")


def identifier() -> int:
    return _run("vbi_ros.identifier_node")


def recorder() -> int:
    return _run("vbi_ros.recorder_node")


def player() -> int:
    return _run("vbi_ros.player_node")

"""The processes of a drive-by scan, described once (no ROS imports).

``vbi-scan`` (:func:`vbi_ros.nodes.pipeline.run_scan`) and ``launch/scan.launch.py`` both start the list
:func:`scan_processes` returns, in its order, each node with the scan's parameter file
and the per-process parameters of its entry:

0. ``monitor`` (when monitoring), storing every crossing estimate in its database;
1. ``identifier``, listening to the body IMU;
2. ``recorder`` (when recording), writing the bag, also listening to the body IMU;
3. ``foxglove_bridge`` (when asked for), the live view, also listening to it;
4. ``bridge_sim``, told to hold its first sample until every listener started before it
   subscribes (``simulation.wait_for_subscribers`` = the number of them), so the
   identifier, the bag and the view all get the crossing from t = 0.

Every node but the simulator runs with ``use_sim_time: true`` (:data:`SIM_TIME`): the
simulator publishes ``/clock`` and stamps everything with it, so the identifier's
diagnostics, the recorder's log times and the live view's share that time base
(docs/conventions.md, "Time bases").

After the simulator exits, the scan ends once the identifier has published every
pass's estimate: ``vbi-scan`` watches for them (at most :data:`RESULT_WAIT`); a launch
file cannot watch a topic, so it waits :func:`result_delay` before shutting down.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, Mapping

__all__ = ["PACKAGE", "RESULT_WAIT", "SIM_TIME", "ScanProcess", "launch_bool", "result_delay", "scan_processes"]

PACKAGE = "vbi_ros"
#: longest wait (s) after the simulator exits for the crossing's estimate (vbi-scan)
RESULT_WAIT = 10.0
#: the parameter every node of the scan but the clock's source (bridge_sim) gets
SIM_TIME = ("use_sim_time", True)


@dataclass(frozen=True)
class ScanProcess:
    """One node of the scan: its executable (``lib/vbi_ros/<executable>``, also the node
    name), the parameters it gets on top of the parameter file (in order), and whether it
    subscribes to ``vehicle/body/imu`` (what the simulator waits for)."""

    executable: str
    parameters: tuple[tuple[str, Any], ...] = ()
    listens_to_body_imu: bool = False

    @property
    def node_name(self) -> str:
        return self.executable

    def parameter_overrides(self) -> dict[str, Any]:
        return dict(self.parameters)

    def ros_arguments(self, config: str) -> list[str]:
        """``--ros-args --params-file CONFIG -p name:=value ...`` for a process command line."""
        args = ["--ros-args", "--params-file", config]
        for name, value in self.parameters:
            args += ["-p", f"{name}:={yaml_scalar(value)}"]
        return args


def yaml_scalar(value: Any) -> str:
    """``value`` as the YAML scalar ``-p name:=value`` parses back to the same value and type
    (rcl reads the text after ``:=`` as YAML): floats keep their decimal point, strings
    are quoted when YAML would read them as something else."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(yaml_scalar(v) for v in value) + "]"
    text = str(value)
    import yaml

    from ..params import safe_load

    try:
        plain = safe_load(text) == text and "\n" not in text
    except yaml.YAMLError:
        plain = False
    return text if plain else json.dumps(text)   # a JSON string is a YAML double-quoted scalar


def scan_processes(record: str | None = None, *, foxglove: bool = False, passes: int | None = None,
                   real_time_factor: float | None = None, monitor: str | None = None,
                   namespace: str = "/", healthy_start: bool = False) -> list[ScanProcess]:
    """The scan's processes in start order (see the module docstring).  ``record``: bag
    directory, or None for no recorder; ``foxglove``: also the live view
    (``foxglove_bridge`` on its default port); ``passes``, ``real_time_factor``: simulator
    overrides (None = the parameter file's); ``monitor``: monitoring database, or None for
    no monitor (it watches the scan's ``namespace``); ``healthy_start``: the simulator
    starts without the file's damage zones (``bridge.damage.*`` emptied; ``vbi-scan
    --damage-at-pass`` switches them on at run time)."""
    listeners = [ScanProcess("identifier", (SIM_TIME,), listens_to_body_imu=True)]
    if monitor:
        source = "/" if namespace in ("", "/") else namespace
        listeners.insert(0, ScanProcess("monitor", (SIM_TIME, ("database", str(monitor)), ("sources", (source,)))))
    if record:
        listeners.append(ScanProcess("recorder", (SIM_TIME, ("output", str(record))), listens_to_body_imu=True))
    if foxglove:
        listeners.append(ScanProcess("foxglove_bridge", (SIM_TIME,), listens_to_body_imu=True))
    sim: list[tuple[str, Any]] = [
        ("simulation.wait_for_subscribers", sum(p.listens_to_body_imu for p in listeners))]
    if passes is not None:
        sim.append(("simulation.passes", int(passes)))
    if real_time_factor is not None:
        sim.append(("simulation.real_time_factor", float(real_time_factor)))
    if healthy_start:
        from ..scenario import DAMAGE_PARAMETERS

        sim += [(name, ()) for name in DAMAGE_PARAMETERS]
    return listeners + [ScanProcess("bridge_sim", tuple(sim))]


def result_delay(config: str | None = None, identifier_values: Mapping[str, Any] | None = None) -> float:
    """Seconds after the simulator exits by which the identifier has ended the crossing and
    published its estimate and one more /diagnostics: ``input_timeout`` (the wall-clock
    silence that ends a crossing without odometry) + ``diagnostics_period`` + 1 s of
    margin, from the parameter file's ``identifier`` section (schema defaults if it has
    none or it is invalid: the identifier then refuses it itself)."""
    from ..params import ParameterError, load_parameter_file
    from .identifier_schema import IDENTIFIER_NODE_SCHEMA

    values = identifier_values
    if values is None:
        values = IDENTIFIER_NODE_SCHEMA.defaults()
        if config:
            try:
                values = load_parameter_file(config, IDENTIFIER_NODE_SCHEMA)
            except ParameterError:
                pass
    return float(values["input_timeout"]) + float(values["diagnostics_period"]) + 1.0


def launch_bool(text: str, name: str = "record") -> bool:
    """A launch argument's text as a bool, as ``launch``'s conditions read it."""
    t = str(text).strip().lower()
    if t in ("true", "1"):
        return True
    if t in ("false", "0"):
        return False
    raise ValueError(f"launch argument '{name}' = {text!r} is invalid; allowed: true, false, 1 or 0")

"""One parameter schema for every entry point (no ROS imports).

Each :class:`Parameter` carries its name (dotted, as in a ROS 2 parameter YAML file),
type, default, unit, allowed range and a description.  The same objects drive

* the YAML loader (:func:`load_parameter_file`), used by the offline CLI,
* the CLI's ``--set key=value`` overrides (:func:`parse_override`),
* the ROS nodes' ``ParameterDescriptor`` (built in the node modules from these fields),

so that a file accepted offline is accepted by ``--params-file`` and vice versa.

Type rules follow ROS 2: a ``double`` parameter written as ``5`` in YAML is a type
error (write ``5.0``), booleans are not integers.  Command-line overrides are more
lenient (``--set vehicle.speed=10`` means 10.0).
"""
from __future__ import annotations

import difflib
import math
import numbers
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import yaml

__all__ = [
    "FloatArrayParameter",
    "IntegerArrayParameter",
    "Parameter",
    "ParameterError",
    "ParameterSchema",
    "StringArrayParameter",
    "load_parameter_file",
    "parse_override",
]


class ParameterError(ValueError):
    """A parameter value was refused.  The message names parameter, value and range."""

    def __init__(self, name: str, value: Any, allowed: str, reason: str = "", *, text: str = ""):
        self.name = name
        self.value = value
        self.allowed = allowed
        self.reason = reason
        if not text:
            text = f"parameter '{name}' = {value!r} is invalid"
            if reason:
                text += f": {reason}"
            if allowed:
                text += f"; allowed: {allowed}"
        super().__init__(text)


class _RosYamlLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
    """``yaml.SafeLoader`` (no code execution) that reads floats as ROS 2 does; libyaml's
    parser where PyYAML has it (the same documents, ~10× faster than the pure-Python one).

    PyYAML follows YAML 1.1, where ``27.5e9`` (no exponent sign) is a string; ROS 2's
    parameter parser and YAML 1.2 read it as a double.
    """


_RosYamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                  |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                  |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                  |[-+]?\.(?:inf|Inf|INF)
                  |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))


def safe_load(text: str) -> Any:
    """Parse YAML text safely, with ROS 2's reading of floats."""
    return yaml.load(text, Loader=_RosYamlLoader)


_TYPE_NAMES = {float: "double", int: "integer", str: "string", bool: "bool"}


@dataclass(frozen=True)
class Parameter:
    """One named, typed, documented parameter.

    ``minimum``/``maximum`` bound numeric values; ``exclusive_minimum`` turns the lower
    bound into a strict one (``(0, inf)`` for masses).  ``choices`` restricts strings.
    ``read_only`` parameters cannot change while a node runs.
    """

    name: str
    type: type
    default: Any
    unit: str
    description: str
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    choices: tuple[str, ...] | None = None
    read_only: bool = True

    @property
    def type_name(self) -> str:
        return _TYPE_NAMES[self.type]

    def allowed(self) -> str:
        """Human-readable allowed range, e.g. ``(0, inf) kg`` or ``one of ['a', 'b']``."""
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.type in (int, float) and (self.minimum is not None or self.maximum is not None):
            lo = "-inf" if self.minimum is None else _fmt(self.minimum)
            hi = "inf" if self.maximum is None else _fmt(self.maximum)
            left = "(" if (self.exclusive_minimum or self.minimum is None) else "["
            right = ")" if self.maximum is None else "]"
            unit = f" {self.unit}" if self.unit and self.unit != "1" else ""
            return f"{self.type_name} in {left}{lo}, {hi}{right}{unit}"
        return f"any {self.type_name}"

    def check(self, value: Any, *, lenient: bool = False) -> Any:
        """Return ``value`` converted to this parameter's type, or raise ParameterError.

        ``lenient`` accepts an integer for a double (command-line overrides).
        """
        v = value
        if self.type is float:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ParameterError(self.name, value, self.allowed(), "expected a double")
            if isinstance(v, int) and not lenient:
                raise ParameterError(
                    self.name, value, self.allowed(),
                    f"expected a double; write {v}.0, not {v} (ROS 2 parameter type rule)")
            v = float(v)
            if not math.isfinite(v):
                raise ParameterError(self.name, value, self.allowed(), "must be finite")
        elif self.type is int:
            if isinstance(v, bool) or not isinstance(v, int):
                raise ParameterError(self.name, value, self.allowed(), "expected an integer")
        elif self.type is bool:
            if not isinstance(v, bool):
                raise ParameterError(self.name, value, self.allowed(), "expected true or false")
        elif self.type is str:
            if not isinstance(v, str):
                raise ParameterError(self.name, value, self.allowed(), "expected a string")
        if self.choices is not None and v not in self.choices:
            raise ParameterError(self.name, value, self.allowed())
        if self.type in (int, float):
            if self.minimum is not None:
                if v < self.minimum or (self.exclusive_minimum and v == self.minimum):
                    raise ParameterError(self.name, value, self.allowed(), "out of range")
            if self.maximum is not None and v > self.maximum:
                raise ParameterError(self.name, value, self.allowed(), "out of range")
        return v


def _element_interval(p: Parameter) -> str:
    """``[lo, hi] unit`` of an array parameter's elements (open ends as ``(``/``)``)."""
    lo = "-inf" if p.minimum is None else f"{p.minimum:g}"
    hi = "inf" if p.maximum is None else f"{p.maximum:g}"
    unit = f" {p.unit}" if p.unit and p.unit != "1" else ""
    left = "(" if (p.exclusive_minimum or p.minimum is None) else "["
    right = ")" if p.maximum is None else "]"
    return f"{left}{lo}, {hi}{right}{unit}"


def _array_elements(p: Parameter, value: Any, what: str, kind: type) -> list:
    """The elements of an array parameter's ``value``, each an instance of ``kind`` (not bool)."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        raise ParameterError(p.name, value, p.allowed(), f"expected a list of {what}")
    items = list(value)
    if any(isinstance(item, bool) or not isinstance(item, kind) for item in items):
        raise ParameterError(p.name, value, p.allowed(), f"expected a list of {what}")
    return items


def _check_element_range(p: Parameter, value: Any, x: float) -> None:
    """Refuse one element of an array parameter outside [minimum, maximum]."""
    if p.minimum is not None and (x < p.minimum or (p.exclusive_minimum and x == p.minimum)):
        raise ParameterError(p.name, value, p.allowed(), "element out of range")
    if p.maximum is not None and x > p.maximum:
        raise ParameterError(p.name, value, p.allowed(), "element out of range")


@dataclass(frozen=True)
class FloatArrayParameter(Parameter):
    """A ``double[]`` parameter (ROS 2 ``double_array``).

    ``minimum``/``maximum`` bound every element; ``pairs`` requires an even length
    (a flat list of ``[lo, hi]`` bands, each with ``lo < hi``).
    """

    pairs: bool = False

    @property
    def type_name(self) -> str:
        return "double_array"

    def allowed(self) -> str:
        what = "flat list of [lo, hi] pairs" if self.pairs else "list of doubles"
        return f"{what}, each in {_element_interval(self)}"

    def check(self, value: Any, *, lenient: bool = False) -> tuple[float, ...]:
        out = [float(x) for x in _array_elements(self, value, "doubles", numbers.Real)]
        for x in out:
            if not math.isfinite(x):
                raise ParameterError(self.name, value, self.allowed(), "elements must be finite")
            _check_element_range(self, value, x)
        if self.pairs:
            if len(out) % 2:
                raise ParameterError(self.name, value, self.allowed(), "odd number of elements")
            for lo, hi in zip(out[0::2], out[1::2]):
                if not lo < hi:
                    raise ParameterError(self.name, value, self.allowed(), f"band [{lo:g}, {hi:g}] has lo >= hi")
        return tuple(out)


@dataclass(frozen=True)
class IntegerArrayParameter(Parameter):
    """An ``integer[]`` parameter (ROS 2 ``integer_array``).

    ``minimum``/``maximum`` bound every element; ``length`` (if not None) is the required
    number of elements; ``distinct`` refuses repeated elements.
    """

    length: int | None = None
    distinct: bool = False

    @property
    def type_name(self) -> str:
        return "integer_array"

    def allowed(self) -> str:
        what = "list of integers" if self.length is None else f"list of {self.length} integers"
        if self.distinct:
            what = what.replace("integers", "distinct integers")
        return f"{what}, each in {_element_interval(self)}"

    def check(self, value: Any, *, lenient: bool = False) -> tuple[int, ...]:
        out = [int(x) for x in _array_elements(self, value, "integers", numbers.Integral)]
        for x in out:
            _check_element_range(self, value, x)
        if self.length is not None and len(out) != self.length:
            raise ParameterError(self.name, value, self.allowed(), f"{len(out)} elements")
        if self.distinct and len(set(out)) != len(out):
            raise ParameterError(self.name, value, self.allowed(), "repeated element")
        return tuple(out)


@dataclass(frozen=True)
class StringArrayParameter(Parameter):
    """A ``string[]`` parameter (ROS 2 ``string_array``).  The default must not be empty
    (rclpy cannot infer the type of an empty list)."""

    @property
    def type_name(self) -> str:
        return "string_array"

    def allowed(self) -> str:
        return "list of strings"

    def check(self, value: Any, *, lenient: bool = False) -> tuple[str, ...]:
        if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
            raise ParameterError(self.name, value, self.allowed(), "expected a list of strings")
        out = tuple(value)
        if not all(isinstance(v, str) for v in out):
            raise ParameterError(self.name, value, self.allowed(), "expected a list of strings")
        return out


def _fmt(x: float) -> str:
    return f"{x:g}"


@dataclass
class ParameterSchema:
    """An ordered set of parameters plus cross-field checks.

    ``checks`` are callables ``f(values) -> None`` raising ParameterError for
    consistency rules that involve several parameters (e.g. time step vs. modes).
    """

    node_name: str
    parameters: Sequence[Parameter]
    checks: list[Callable[[Mapping[str, Any]], None]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.by_name = {p.name: p for p in self.parameters}
        if len(self.by_name) != len(self.parameters):
            raise ValueError("duplicate parameter names in schema")

    def __iter__(self):
        return iter(self.parameters)

    def __getitem__(self, name: str) -> Parameter:
        return self.by_name[name]

    def defaults(self) -> dict[str, Any]:
        return {p.name: p.default for p in self.parameters}

    def unknown(self, name: str, value: Any = None) -> ParameterError:
        close = difflib.get_close_matches(name, self.by_name, n=3)
        hint = f"did you mean {' or '.join(repr(c) for c in close)}?" if close else \
            "see the parameter list in the README"
        return ParameterError(name, value, f"a parameter of node '{self.node_name}'", "unknown parameter",
                              text=f"unknown parameter '{name}' (value {value!r}) for node "
                                   f"'{self.node_name}'; {hint}")

    def resolve(self, values: Mapping[str, Any], *, lenient: bool = False) -> dict[str, Any]:
        """Defaults overlaid with ``values``; every value type/range checked, then
        the cross-field checks.  Returns a new flat dict ``{dotted.name: value}``."""
        out = self.defaults()
        for name, value in values.items():
            if name not in self.by_name:
                raise self.unknown(name, value)
            out[name] = self.by_name[name].check(value, lenient=lenient)
        for check in self.checks:
            check(out)
        return out


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{'bridge': {'length': 30.0}}`` -> ``{'bridge.length': 30.0}``."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


def node_section(document: Any, node_name: str, path: str = "<yaml>") -> dict[str, Any]:
    """The flat ``ros__parameters`` of ``node_name`` in a ROS 2 param file.

    Keys read, later ones winning: ``/**``, ``/**/<node>`` (the node in any namespace,
    what the shipped files use), ``<node>`` and ``/<node>`` (root namespace only, for
    ROS).  Sections for other nodes are ignored, as ``--params-file`` does.
    """
    if not isinstance(document, Mapping):
        raise ParameterError("<file>", path, "a YAML mapping of node names",
                             "parameter file is not a mapping")
    found = False
    merged: dict[str, Any] = {}
    for key in ("/**", "/**/" + node_name, node_name, "/" + node_name):
        section = document.get(key)
        if section is None:
            continue
        if not isinstance(section, Mapping) or "ros__parameters" not in section:
            raise ParameterError(key, path, f"'{key}: ros__parameters: {{...}}'",
                                 "node section without ros__parameters")
        params = section["ros__parameters"]
        if not isinstance(params, Mapping):
            raise ParameterError(f"{key}.ros__parameters", params, "a mapping",
                                 "ros__parameters must be a mapping")
        merged.update(flatten(params))
        found = True
    if not found:
        raise ParameterError("<file>", path, f"a section '{node_name}: ros__parameters:'",
                             f"no parameters for node '{node_name}' in the file")
    return merged


def load_parameter_file(path: str | Path, schema: ParameterSchema,
                        overrides: Iterable[str] = ()) -> dict[str, Any]:
    """Read a ROS 2 parameter YAML file (safely: ``yaml.safe_load``), apply
    ``key=value`` overrides and validate everything against ``schema``."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ParameterError("<file>", str(path), "a readable YAML file", exc.strerror or str(exc)) from None
    try:
        document = safe_load(text)
    except yaml.YAMLError as exc:
        raise ParameterError("<file>", str(path), "valid YAML", f"YAML syntax error: {exc}") from None
    values = node_section(document, schema.node_name, str(path))
    for name, value in (parse_override(o) for o in overrides):
        if name not in schema.by_name:
            raise schema.unknown(name, value)
        # command-line values may write 10 for 10.0
        values[name] = schema.by_name[name].check(value, lenient=True)
    return schema.resolve(values)


def parse_override(text: str) -> tuple[str, Any]:
    """``'vehicle.speed=10.0'`` -> ``('vehicle.speed', 10.0)`` (value parsed as YAML)."""
    if "=" not in text:
        raise ParameterError(text, text, "key=value", "override without '='")
    name, raw = text.split("=", 1)
    name = name.strip()
    try:
        value = safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError:
        value = raw
    return name, value


def parameter_help(schema: ParameterSchema, width: int = 100) -> str:
    """The schema as text for ``--help``: one entry per parameter with its type, default,
    unit, allowed range, whether it can change at run time, and its description."""
    import textwrap

    lines = []
    for p in schema:
        default = list(p.default) if isinstance(p.default, tuple) else p.default
        unit = f" {p.unit}" if p.unit and p.unit != "1" else ""
        flags = "" if p.read_only else ", settable at run time"
        lines.append(f"  {p.name} ({p.type_name}, default {default!r}{unit}{flags})")
        text = f"{p.description}; allowed: {p.allowed()}"
        lines += textwrap.wrap(text, width=width, initial_indent="      ", subsequent_indent="      ")
    return "\n".join(lines)

"""Declarative node parameters: one table per node, one validation path, one policy.

A node lists its parameters once, as ``Param`` rows of a ``ParameterSpec`` (name, type,
default, description, range, read-only, validator), and calls ``spec.declare(node,
on_change)`` in its ``__init__``. Then:

* one validation path, ``spec.check(name, value)``: the type (an integer is taken for a
  float, integers for a float list), the closed ``range`` and the ``validator``; it serves
  the start-up values (``-p``, ``--params-file``, the defaults) and every run-time set;
* start-up: a bad value raises ``ParameterError`` naming the parameter, the value and what
  is wrong; ``node_main.run`` logs it in one line and the node exits with status 1;
* run time: the set-parameters callback refuses a bad value with that reason
  (``SetParametersResult.reason``); rclpy refuses a read-only one (``read_only``); what
  passes goes to the node's ``on_change(changes)`` (cross-parameter rules, applying), which
  returns '' to accept or the reason to refuse;
* a ``-p name:=value`` on the command line naming no parameter of the node (rclpy's own,
  e.g. ``use_sim_time``, count as the node's) is logged as a warning. A params file is not
  checked that way: its ``/**`` section addresses several nodes at once.

Types: ``bool``, ``int``, ``float``, ``str``, ``list[float]``, ``list[int]``, ``list[str]``.
Descriptors are dynamically typed and carry the range as text (``additional_constraints``),
so that every value reaches ``check`` (and its reason names the parameter) instead of
rclpy's own type and range checks.
"""

from __future__ import annotations

import array
import math
import sys
from dataclasses import dataclass
from typing import Any, Callable

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter

#: Parameter types of the spec and their names in messages.
TYPES = {bool: "a bool", int: "an integer", float: "a float", str: "a string",
         list[float]: "a list of floats", list[int]: "a list of integers", list[str]: "a list of strings"}
#: Overrides rclpy handles itself (never reported as unknown).
STANDARD_PREFIXES = ("qos_overrides.",)


class ParameterError(ValueError):
    """A parameter value refused by its spec; the message names the parameter, the value and the rule."""


@dataclass(frozen=True)
class Param:
    """One parameter: ``name``, ``type`` (see ``TYPES``), ``default`` of that type, ``description``
    (with the unit), ``range`` (lo, hi) closed for int / float (``open_low``: lo itself excluded,
    (lo, hi]), ``read_only`` (set at start-up only) and ``validator(value, name)`` raising
    ValueError with a message naming ``name``. The declared constraint (``constraint``: the range
    and a validator's ``rule``) is what ``check`` enforces, no more, no less."""

    name: str
    type: Any
    default: Any
    description: str
    range: tuple[float, float] | None = None
    read_only: bool = False
    validator: Callable[[Any, str], Any] | None = None
    open_low: bool = False

    def range_text(self) -> str:
        """``[lo, hi]`` or ``(lo, hi]`` (``open_low``); '' without a range."""
        if self.range is None:
            return ""
        return f"{'(' if self.open_low else '['}{self.range[0]:g}, {self.range[1]:g}]"

    def constraint(self) -> str:
        """The rule a value must meet, as text: ``in <range>`` and the validator's ``rule`` (e.g.
        ``> 0``) if it has one; '' when only the type (or a rule the description states) applies."""
        parts = [f"in {self.range_text()}"] if self.range is not None else []
        rule = getattr(self.validator, "rule", "")
        return ", ".join(parts + ([rule] if rule else []))

    def descriptor(self) -> ParameterDescriptor:
        """What ``ros2 param describe`` shows; the constraint as text: rclpy's own range check would be
        a second validation path (with its own wording) ahead of ``check``."""
        return ParameterDescriptor(description=self.description, read_only=self.read_only, dynamic_typing=True,
                                   additional_constraints=self.constraint())


def coerce(kind, value, name: str):
    """``value`` as a value of ``kind`` (an int taken for a float), or ParameterError."""
    if kind is float and type(value) is int:
        return float(value)
    if type(value) is kind:
        return value
    item = getattr(kind, "__args__", (None,))[0]
    if item is not None and isinstance(value, (list, tuple, array.array)):
        if item is float and all(type(v) in (int, float) for v in value):
            return [float(v) for v in value]
        if all(type(v) is item for v in value):
            return list(value)
    raise ParameterError(f"{name}: expected {TYPES[kind]}, got {value!r}")


def positive(value, name: str) -> None:
    """Validator: a finite number > 0."""
    if not (math.isfinite(value) and value > 0):
        raise ParameterError(f"{name}: must be > 0, got {value!r}")


positive.rule = "> 0"


def non_negative(value, name: str) -> None:
    """Validator: a finite number >= 0."""
    if not (math.isfinite(value) and value >= 0):
        raise ParameterError(f"{name}: must be >= 0, got {value!r}")


non_negative.rule = ">= 0"


def at_least(lo) -> Callable[[Any, str], None]:
    """Validator: a number >= ``lo`` (no upper bound)."""
    def check(value, name: str) -> None:
        if not value >= lo:
            raise ParameterError(f"{name}: must be >= {lo}, got {value!r}")
    check.rule = f">= {lo}"
    return check


def one_of(choices) -> Callable[[Any, str], None]:
    """Validator: one of ``choices``."""
    allowed = list(choices)

    def check(value, name: str) -> None:
        if value not in allowed:
            raise ParameterError(f"{name}: must be one of {allowed}, got {value!r}")
    return check


def command_line_parameters(argv, node_name: str) -> list[str]:
    """Names given with ``-p name:=value`` / ``--param`` in the ``--ros-args`` of ``argv``
    (a ``node:name:=value`` counts when ``node`` is ``node_name``)."""
    names, ros, k = [], False, 0
    while k < len(argv):
        arg = argv[k]
        if arg == "--ros-args":
            ros = True
        elif arg == "--":
            ros = False
        elif ros and arg in ("-p", "--param") and k + 1 < len(argv):
            k += 1
            target, _, _ = argv[k].partition(":=")
            node, _, name = target.rpartition(":")
            if not node or node == node_name:
                names.append(name)
        k += 1
    return names


class ParameterSpec:
    """The parameters of one node, by name (see the module docstring)."""

    def __init__(self, *params: Param):
        self.params = {p.name: p for p in params}
        for p in params:
            self.check(p.name, p.default)

    def __iter__(self):
        return iter(self.params.values())

    def __getitem__(self, name: str) -> Param:
        return self.params[name]

    def check(self, name: str, value):
        """``value`` for parameter ``name`` after its type, range and validator (converted to the
        parameter's type), or ParameterError naming the parameter, the value and the rule."""
        p = self.params[name]
        value = coerce(p.type, value, name)
        if p.range is not None and not ((p.range[0] < value if p.open_low else p.range[0] <= value)
                                        and value <= p.range[1]):
            raise ParameterError(f"{name}: must be in {p.range_text()}, got {value!r}")
        if p.validator is not None:
            try:
                p.validator(value, name)
            except ParameterError:
                raise
            except (TypeError, ValueError) as err:
                raise ParameterError(str(err)) from err
        return value

    def declare(self, node, on_change: Callable[[dict], str] | None = None, argv=None) -> dict:
        """Declare every parameter on ``node`` and return their values by name.

        Start-up values (overrides, else defaults) go through ``check``: ParameterError on a bad
        one. A ``-p`` in ``argv`` (default ``sys.argv``) that the node does not declare is
        warned about. Then run-time sets are checked the same way and, all good,
        ``on_change({name: value})`` (every parameter of the request, rclpy's too) returns
        '' to accept or the reason to refuse.
        """
        overrides = getattr(node, "_parameter_overrides", {})  # rclpy: -p and --params-file values
        values = {}
        for p in self:
            given = overrides[p.name].value if p.name in overrides else p.default
            values[p.name] = self.check(p.name, given)
            node.declare_parameter(p.name, values[p.name], p.descriptor(), ignore_override=True)
        for name in command_line_parameters(sys.argv if argv is None else argv, node.get_name()):
            if not node.has_parameter(name) and not name.startswith(STANDARD_PREFIXES):
                node.get_logger().warning(
                    f"unknown parameter '{name}' given with -p: {node.get_name()} has no such parameter "
                    f"(ignored); its parameters: {', '.join(self.params)}")
        node.add_pre_set_parameters_callback(self._typed)
        node.add_on_set_parameters_callback(lambda parameters: self._on_set(parameters, on_change))
        return values

    def _typed(self, parameters: list[Parameter]) -> list[Parameter]:
        """Pre-set callback: an integer set on a float parameter is stored as a float."""
        out = []
        for param in parameters:
            p = self.params.get(param.name)
            if p is not None and p.type in (float, list[float]):
                try:
                    param = Parameter(param.name, value=coerce(p.type, param.value, param.name))
                except ParameterError:
                    pass  # refused with its reason by _on_set
            out.append(param)
        return out

    def _on_set(self, parameters: list[Parameter], on_change) -> SetParametersResult:
        changes = {}
        try:
            for param in parameters:
                changes[param.name] = (self.check(param.name, param.value) if param.name in self.params
                                       else param.value)
        except ParameterError as err:
            return SetParametersResult(successful=False, reason=str(err))
        reason = on_change(changes) if on_change is not None else ""
        return SetParametersResult(successful=not reason, reason=reason)

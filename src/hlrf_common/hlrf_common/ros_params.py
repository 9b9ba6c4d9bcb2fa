"""A :class:`~hlrf_common.params.ParamTable` on an rclpy node: every parameter declared with a
descriptor (description, constraints, read-only), the values validated at start (a bad value
raises ConfigError, which :func:`hlrf_common.node_main.main` turns into exit code 2), and every
later change validated as a whole in the on-set callback (refused with the reason) and applied in
the post-set callback, never in the validator (rclpy may still refuse a change after the on-set
callback accepted it).

    self.p = NodeParams(self, TABLE, on_change=self._params_changed)
    self.p.move_timeout          # the current, validated value
"""

from __future__ import annotations

import math
from typing import Callable

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)

from .params import ConfigError, Param, ParamTable

_TYPES = {
    (bool, False): ParameterType.PARAMETER_BOOL,
    (int, False): ParameterType.PARAMETER_INTEGER,
    (float, False): ParameterType.PARAMETER_DOUBLE,
    (str, False): ParameterType.PARAMETER_STRING,
    (bool, True): ParameterType.PARAMETER_BOOL_ARRAY,
    (int, True): ParameterType.PARAMETER_INTEGER_ARRAY,
    (float, True): ParameterType.PARAMETER_DOUBLE_ARRAY,
    (str, True): ParameterType.PARAMETER_STRING_ARRAY,
}


INT64_MAX = 2**63 - 1


def descriptor(p: Param, final: bool = True) -> ParameterDescriptor:
    """The ROS descriptor of ``p``: description, constraints in words, read-only, and a
    ``floating_point_range`` / ``integer_range`` for a bounded scalar number (closed: an open
    bound is the table's to refuse, with its own reason). ``final=False``: the first
    declaration, before the table has validated the value (no range, not read-only, so that a
    bad value reaches the table's one-line error, not rclpy's exception)."""
    d = ParameterDescriptor(
        description=p.description,
        read_only=p.read_only and final,
        additional_constraints=p.range_text(),
    )
    if p.kind is float:
        # Doubles also take integers (speed:=2, [0, 0.1, 0]); the table checks the type.
        d.dynamic_typing = True
    else:
        d.type = _TYPES[(p.kind, p.is_list)]
    bounded = p.lo is not None or p.hi is not None
    if final and bounded and not p.is_list and not p.allow_nonfinite:
        if p.kind is float:
            lo = -math.inf if p.lo is None else float(p.lo)
            hi = math.inf if p.hi is None else float(p.hi)
            d.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
        elif p.kind is int:
            lo = -INT64_MAX - 1 if p.lo is None else math.ceil(p.lo)
            hi = INT64_MAX if p.hi is None else math.floor(p.hi)
            d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=0)]
    return d


class NodeParams:
    """The validated values of a node's parameter table; attribute or item access."""

    def __init__(self, node, table: ParamTable, on_change: Callable[[set], None] | None = None):
        self._node = node
        self._table = table
        self._on_change = on_change
        for p in table:
            node.declare_parameter(p.name, p.default, descriptor(p, final=False))
        raw = {p.name: node.get_parameter(p.name).value for p in table}
        self._values = table.validate(raw)  # ConfigError: the node refuses to start
        # Declared again with the whole descriptor (ranges, read-only) and the validated value.
        for p in table:
            node.undeclare_parameter(p.name)
            node.declare_parameter(
                p.name, self._values[p.name], descriptor(p), ignore_override=True
            )
        self._pending: dict | None = None
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._apply)

    def __getattr__(self, name):
        """A value as the node uses it (a frame id with the node's frame_prefix)."""
        try:
            values = self.__dict__["_values"]
            return self.__dict__["_table"].resolved(values, name)
        except KeyError:
            raise AttributeError(name) from None

    def __getitem__(self, name):
        return self._values[name]

    @property
    def values(self) -> dict:
        return dict(self._values)

    def _validate(self, params) -> SetParametersResult:
        changes = {p.name: p.value for p in params if p.name in self._table}
        try:
            new, changed = self._table.update(self._values, changes)
        except ConfigError as e:
            return SetParametersResult(successful=False, reason=str(e))
        self._pending = (new, changed)
        return SetParametersResult(successful=True)

    def _apply(self, params) -> None:
        if self._pending is None:
            return
        new, changed = self._pending
        self._pending = None
        self._values = new
        if changed:
            self._node.get_logger().info(
                "parameters changed: " + ", ".join(f"{k} = {new[k]!r}" for k in sorted(changed))
            )
            if self._on_change is not None:
                self._on_change(changed)

"""Parameter tables: every parameter of a node declared once, with its type, unit, range and
description, and checked the same way at start-up and on every change. Pure Python (no rclpy):
:mod:`hlrf_common.ros_params` puts a table on a node.

    TABLE = ParamTable([
        Param("move_timeout", 15.0, "s to wait for one /move_wrist goal", lo=0.0, lo_open=True),
        Param("method", "pca", "estimator", choices=("pca", "msac")),
        Param("mounting_rpy", [0.0, 0.0, 0.0], "{W}->{S} roll, pitch, yaw (rad)", length=3),
    ], checks=[lambda v: "lower must be below upper" if v["lower"] >= v["upper"] else None])
    values = TABLE.validate({"move_timeout": 3})   # -> {"move_timeout": 3.0, "method": "pca", ...}

The type of a parameter is the type of its default: bool, int, float, str, or a list of one of
these (a list default must not be empty). A float parameter also takes an int (``speed:=2``), a
float list takes ints; everything else must match. Numbers must be finite unless
``allow_nonfinite``. Errors are :class:`ConfigError` naming the parameter and the value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Sequence


class ConfigError(ValueError):
    """A parameter value that cannot be used; the message names the parameter and why."""


_SCALARS = (bool, int, float, str)


def _kind(default) -> tuple[type, bool]:
    """(element type, is_list) of a default value."""
    if isinstance(default, (list, tuple)):
        if not default:
            raise TypeError("a list parameter needs a non-empty default (it fixes the type)")
        t = type(default[0])
        if t not in _SCALARS or any(type(x) is not t for x in default):
            raise TypeError(f"list default {default!r} must hold one scalar type")
        return t, True
    if type(default) not in _SCALARS:
        raise TypeError(f"unsupported parameter default {default!r}")
    return type(default), False


@dataclass(frozen=True)
class Param:
    """One parameter. ``lo``/``hi`` bound numbers (and each element of a number list), closed
    unless ``lo_open``/``hi_open``; ``choices`` restricts the values (any type); ``length``
    fixes a list's length (``min_length`` bounds it); ``nonempty`` refuses an empty string;
    ``read_only`` parameters cannot change after start; ``frame`` marks a tf frame id (the
    node's ``frame_prefix``, added to the table with the first such parameter, goes before it
    wherever the node uses it: :meth:`ParamTable.resolved`); ``tighten`` ("down" or "up") makes a
    safety limit that a run-time change may only tighten (a lower maximum, a higher minimum):
    any process on the domain can set parameters, so widening one needs a restart with a new
    parameter file; ``check(value) -> reason or None`` adds a rule."""

    name: str
    default: Any
    description: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple | None = None
    length: int | None = None
    min_length: int | None = None
    nonempty: bool = False
    read_only: bool = False
    tighten: str | None = None
    frame: bool = False
    allow_nonfinite: bool = False
    check: Callable[[Any], str | None] | None = None
    kind: type = field(init=False, repr=False, compare=False)
    is_list: bool = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        t, is_list = _kind(self.default)
        object.__setattr__(self, "kind", t)
        object.__setattr__(self, "is_list", is_list)
        if is_list:
            object.__setattr__(self, "default", list(self.default))
        if self.tighten not in (None, "down", "up") or (
            self.tighten and (is_list or t not in (int, float))
        ):
            raise TypeError(f"{self.name}: tighten is 'down' or 'up', for a number")
        problem = self.problem(self.default)
        if problem:
            raise TypeError(f"default of {self.name} is invalid: {problem}")

    # -- text ---------------------------------------------------------------------------------

    def range_text(self) -> str:
        """The constraints in words, e.g. ``(0, 600]`` or ``one of pca, msac``."""
        parts = []
        if self.lo is not None or self.hi is not None:
            lo = "-inf" if self.lo is None else f"{self.lo:g}"
            hi = "inf" if self.hi is None else f"{self.hi:g}"
            left = "(" if self.lo_open or self.lo is None else "["
            right = ")" if self.hi_open or self.hi is None else "]"
            parts.append(f"{left}{lo}, {hi}{right}")
        if self.choices:
            parts.append("one of " + ", ".join(map(str, self.choices)))
        if self.length is not None:
            parts.append(f"{self.length} values")
        elif self.min_length is not None:
            parts.append(f"at least {self.min_length} values")
        if self.nonempty:
            parts.append("not empty")
        if self.read_only:
            parts.append("read-only after start")
        if self.tighten:
            parts.append(f"only {'lowered' if self.tighten == 'down' else 'raised'} after start")
        return "; ".join(parts)

    # -- checking -----------------------------------------------------------------------------

    def coerce(self, value):
        """The value as this parameter's type (ints become floats for float parameters), or
        raises ConfigError."""
        if self.is_list:
            if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
                raise ConfigError(
                    f"{self.name} must be a list of {self.kind.__name__}, got {value!r}"
                )
            items = list(value)
            if hasattr(value, "tolist"):  # numpy / array.array from rclpy
                items = list(value.tolist())
            out = [self._coerce_scalar(x, f"{self.name}[{i}]") for i, x in enumerate(items)]
            return out
        return self._coerce_scalar(value, self.name)

    def _coerce_scalar(self, v, label):
        t = self.kind
        if t is float:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ConfigError(f"{label} must be a number, got {v!r}")
            return float(v)
        if t is int:
            if isinstance(v, bool) or not isinstance(v, int):
                raise ConfigError(f"{label} must be an integer, got {v!r}")
            return int(v)
        if t is bool:
            if not isinstance(v, bool):
                raise ConfigError(f"{label} must be true or false, got {v!r}")
            return v
        if not isinstance(v, str):
            raise ConfigError(f"{label} must be a string, got {v!r}")
        return v

    def problem(self, value) -> str | None:
        """Why a value of the right type is not allowed, or None."""
        items = value if self.is_list else [value]
        if self.is_list:
            if self.length is not None and len(items) != self.length:
                return f"{self.name} needs {self.length} values, got {len(items)}: {value!r}"
            if self.min_length is not None and len(items) < self.min_length:
                return f"{self.name} needs at least {self.min_length} values, got {len(items)}"
        for v in items:
            if self.kind in (int, float):
                if not self.allow_nonfinite and not math.isfinite(v):
                    return f"{self.name} = {value!r} is not finite"
                bad_lo = self.lo is not None and (v <= self.lo if self.lo_open else v < self.lo)
                bad_hi = self.hi is not None and (v >= self.hi if self.hi_open else v > self.hi)
                if bad_lo or bad_hi:
                    return f"{self.name} = {value!r} is outside {self.range_text()}"
            if self.choices is not None and self.kind is not str and v not in self.choices:
                allowed = ", ".join(map(str, self.choices))
                return f"{self.name} must be one of {allowed}, not {v!r}"
            if self.kind is str:
                if self.choices is not None and v not in self.choices:
                    allowed = ", ".join(map(str, self.choices))
                    return f"{self.name} must be one of {allowed}, not {v!r}"
                if self.nonempty and not v.strip():
                    return f"{self.name} must not be empty"
        if self.check is not None:
            return self.check(value)
        return None


FRAME_PREFIX = Param(
    "frame_prefix",
    "",
    "put before every frame id this node uses (e.g. 'cell2/' for the cell under the namespace "
    "cell2: /tf is global, so each cell's frames need names of their own); bringup --namespace "
    "sets it",
    read_only=True,
)


class ParamTable:
    """The parameters of one node, in declaration order, and the rules that span several
    (``checks``: callables taking the full value dict, returning a reason or None)."""

    def __init__(
        self,
        params: Sequence[Param],
        checks: Sequence[Callable[[Mapping[str, Any]], str | None]] = (),
    ):
        params = list(params)
        if any(p.frame for p in params) and not any(p.name == "frame_prefix" for p in params):
            params.append(FRAME_PREFIX)
        self.params = {p.name: p for p in params}
        if len(self.params) != len(params):
            raise TypeError("duplicate parameter names")
        self.checks = tuple(checks)

    def __iter__(self):
        return iter(self.params.values())

    def __contains__(self, name) -> bool:
        return name in self.params

    def __getitem__(self, name) -> Param:
        return self.params[name]

    def defaults(self) -> dict:
        return {p.name: (list(p.default) if p.is_list else p.default) for p in self}

    def validate(self, values: Mapping[str, Any]) -> dict:
        """All values (defaults for the missing ones) coerced and checked; raises ConfigError
        with the first problem found, naming the parameter."""
        unknown = sorted(set(values) - set(self.params))
        if unknown:
            raise ConfigError(f"unknown parameter(s) {unknown}")
        out = self.defaults()
        for name, v in values.items():
            out[name] = self.params[name].coerce(v)
        for p in self:
            problem = p.problem(out[p.name])
            if problem:
                raise ConfigError(problem)
        for check in self.checks:
            problem = check(out)
            if problem:
                raise ConfigError(problem)
        return out

    def update(self, current: Mapping[str, Any], changes: Mapping[str, Any]) -> tuple[dict, set]:
        """The validated values after ``changes`` and the names whose value really changed;
        raises ConfigError (read-only parameters refuse any change of value)."""
        for name, v in changes.items():
            p = self.params.get(name)
            if p is not None and p.read_only:
                if p.coerce(v) != current[name]:
                    raise ConfigError(f"{name} is read-only: restart the node to change it")
            if p is not None and p.tighten:
                new, now = p.coerce(v), current[name]
                if (new > now) if p.tighten == "down" else (new < now):
                    way = "lowered" if p.tighten == "down" else "raised"
                    raise ConfigError(
                        f"{name} is a safety limit that may only be {way} at run time "
                        f"({now!r} -> {new!r} refused): restart the node with the new value "
                        "in its parameter file"
                    )
        new = self.validate({**current, **changes})
        return new, {k for k in new if new[k] != current.get(k)}

    def resolved(self, values: Mapping[str, Any], name: str):
        """``values[name]`` as the node uses it: a frame id (``frame=True``) with the node's
        ``frame_prefix`` before it (e.g. ``cell2/laser`` for a cell under the namespace cell2:
        /tf is global, so each cell's frames need names of their own)."""
        v = values[name]
        p = self.params.get(name)
        if p is not None and p.frame:
            return f"{values.get('frame_prefix', '')}{v}"
        return v

    def describe(self) -> list[tuple[str, str, str, str]]:
        """(name, default, constraints, description) rows, for documentation tables."""
        return [(p.name, repr(p.default), p.range_text(), p.description) for p in self]


def namespace_problem(ns: str) -> str | None:
    """Why ``ns`` is not a ROS namespace a cell can live under (None: it is). Segments of
    letters, digits and underscores, each starting with a letter ("cell2", "yard/cell2")."""
    import re

    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*)*", ns.strip("/")):
        return (
            f"namespace {ns!r}: use segments of letters, digits and _ that start with a "
            "letter, e.g. cell2 or yard/cell2"
        )
    return None

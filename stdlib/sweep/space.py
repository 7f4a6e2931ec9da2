"""The parameter space of a sweep: swept parameters and their values, over fixed base values.

``name=values`` with values a comma-separated list of numbers and ``start:stop:count`` ranges
(``np.linspace``: both ends included), e.g. ``r=0.3,0.45``, ``m=1100:1700:7``, ``i[2]=6.0:7.5:5``
(an element of the array parameter ``i``, 1-based as in the model). The sweep runs the Cartesian
product in :func:`itertools.product` order: the first parameter varies slowest, the last fastest.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from difflib import get_close_matches
from typing import Mapping

import numpy as np


class SweepError(ValueError):
    """A bad sweep specification (parameter names, values, ranges, backend)."""


_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
#: the most parameter sets of a sweep, checked before any is built (a set's row of metrics and
#: parameters is some 100 bytes; ten million of them, a gigabyte)
MAX_SETS = 10_000_000


def _number(text: str, where: str) -> float:
    s = text.strip()
    if not re.fullmatch(_NUMBER, s):
        raise SweepError(f"{where}: {s!r} is not a number")
    value = float(s)
    if not math.isfinite(value):
        raise SweepError(f"{where}: {s!r} is not a finite number")
    return value


def parse_values(spec: str, name: str = "") -> tuple[float, ...]:
    """``"0.3,0.45"`` → (0.3, 0.45); ``"1100:1700:7"`` → 7 values from 1100 to 1700 inclusive;
    items of both kinds may be mixed, separated by commas."""
    where = f"--param {name}={spec}" if name else f"values {spec!r}"
    if not isinstance(spec, str) or not spec.strip():
        raise SweepError(f"{where}: no values (expected a list a,b,c or a range start:stop:count)")
    values: list[float] = []
    for item in spec.split(","):
        item = item.strip()
        if not item:
            raise SweepError(f"{where}: empty item in the list")
        if ":" in item:
            values.extend(_range(item, where))
        else:
            values.append(_number(item, where))
    return tuple(values)


def _range(item: str, where: str) -> list[float]:
    """``start:stop:count`` → ``count`` values from start to stop, both included (np.linspace)."""
    parts = item.split(":")
    if len(parts) != 3:
        raise SweepError(f"{where}: a range is start:stop:count, got {item!r}")
    start, stop = _number(parts[0], where), _number(parts[1], where)
    c = parts[2].strip()
    if not re.fullmatch(r"\+?\d+", c):
        raise SweepError(f"{where}: the count of {item!r} must be a whole number, got {c!r}")
    count = int(c)
    if count > MAX_SETS:
        raise SweepError(f"{where}: {count} values, more than the {MAX_SETS:,} parameter sets a sweep may have")
    if count < 1:
        raise SweepError(f"{where}: the count of {item!r} must be at least 1")
    if count == 1 and start != stop:
        raise SweepError(f"{where}: a range from {parts[0].strip()} to {parts[1].strip()} needs a "
                         "count of at least 2 (both ends are included)")
    return [float(v) for v in np.linspace(start, stop, count)]


@dataclass(frozen=True)
class ParamAxis:
    """One swept parameter: its name (``"i[2]"`` for an array element) and its values."""

    name: str
    values: tuple[float, ...]
    spec: str = ""

    def __len__(self) -> int:
        return len(self.values)


def normalise_name(name: str) -> str:
    name = name.strip()
    m = re.fullmatch(r"([A-Za-z_][\w.]*)\s*\[\s*(\d+)\s*\]", name)
    return f"{m.group(1)}[{int(m.group(2))}]" if m else name


def parse_param(text: str) -> ParamAxis:
    """``"name=values"`` (see :func:`parse_values`) → :class:`ParamAxis`."""
    name, eq, spec = str(text).partition("=")
    if not eq or not name.strip():
        raise SweepError(f"--param {text}: expected name=values, e.g. r=0.3,0.45 or i[2]=6.0:7.5:5")
    name = normalise_name(name)
    return ParamAxis(name, parse_values(spec, name), spec.strip())


def check_name(name: str, parameters: Mapping, model: str, what: str = "--param",
               bindings: Mapping[str, str] | None = None) -> None:
    if name in parameters:
        return
    if bindings and name in bindings:
        binding = bindings[name]
        instead = f"use {binding}" if binding in parameters else "use the parameters of its binding"
        raise SweepError(f"{what} {name}: {name} is bound in {model} ({name} = {binding}): {instead}")
    elements = sorted((k for k in parameters if k.startswith(name + "[")),
                      key=lambda k: int(re.sub(r"\D", "", k[len(name):]) or 0))
    if elements:
        raise SweepError(f"{what} {name}: {name} is an array parameter of {model}; sweep its elements "
                         f"{elements[0]} .. {elements[-1]} (e.g. {elements[0]}=...)")
    m = re.fullmatch(r"(.+)\[(\d+)\]", name)
    if m and any(k.startswith(m.group(1) + "[") for k in parameters):
        n = sum(1 for k in parameters if k.startswith(m.group(1) + "["))
        raise SweepError(f"{what} {name}: {m.group(1)} has elements {m.group(1)}[1] .. {m.group(1)}[{n}]")
    hint = get_close_matches(name, list(parameters), n=1)
    more = f" (did you mean {hint[0]!r}?)" if hint else ""
    raise SweepError(f"{what} {name}: {model} has no parameter {name!r}{more}")


@dataclass(frozen=True)
class ParamSpace:
    """The Cartesian product of the axes' values (itertools.product order), over ``base`` values."""

    axes: tuple[ParamAxis, ...]
    base: Mapping[str, float] = field(default_factory=dict)

    @classmethod
    def parse(cls, params, base: Mapping[str, float] | None = None) -> "ParamSpace":
        """From ``"name=values"`` strings, :class:`ParamAxis` objects, or a mapping name → values
        (a spec string, a number or a sequence of numbers)."""
        if isinstance(params, ParamSpace):
            return cls(params.axes, {**params.base, **dict(base or {})})
        items = params.items() if isinstance(params, Mapping) else params
        axes = [_axis(item) for item in items]
        seen = set()
        for ax in axes:
            if ax.name in seen:
                raise SweepError(f"--param {ax.name}: given twice (give all its values in one --param)")
            seen.add(ax.name)
        size = math.prod(len(ax) for ax in axes)
        if size > MAX_SETS:
            raise SweepError(f"the parameter space {' x '.join(f'{ax.name} ({len(ax)})' for ax in axes)} has "
                             f"{size:.3g} sets, more than the {MAX_SETS:,} a sweep may have")
        base = {normalise_name(k): float(v) for k, v in dict(base or {}).items()}
        both = seen & set(base)
        if both:
            name = sorted(both)[0]
            raise SweepError(f"--set {name}: {name} is also swept (--param); give it once")
        return cls(tuple(axes), base)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(ax.name for ax in self.axes)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(ax) for ax in self.axes)

    def __len__(self) -> int:
        return int(np.prod(self.shape, dtype=np.int64)) if self.axes else 1

    def validate(self, module) -> None:
        """Every swept and fixed name must be a parameter of ``module`` (with a did-you-mean)."""
        model = getattr(module, "MODEL", "the model")
        bindings = getattr(module, "PARAMETER_BINDINGS", {})
        for ax in self.axes:
            check_name(ax.name, module.PARAMETERS, model, bindings=bindings)
        for name in self.base:
            check_name(name, module.PARAMETERS, model, "--set", bindings)

    def columns(self, rows=None) -> dict[str, np.ndarray]:
        """Parameter columns (name → values) for the row indices ``rows`` (default: all rows)."""
        rows = np.arange(len(self)) if rows is None else np.asarray(rows, dtype=np.int64)
        if not self.axes:
            return {}
        idx = np.unravel_index(rows, self.shape)
        return {ax.name: np.asarray(ax.values, dtype=float)[k] for ax, k in zip(self.axes, idx)}

    def describe(self) -> str:
        return " x ".join(f"{ax.name} ({len(ax)})" for ax in self.axes) or "(no swept parameter)"


def _axis(item) -> ParamAxis:
    """One axis from a ``"name=values"`` string, a :class:`ParamAxis`, or a pair (name, values):
    a spec string, a number or a sequence of numbers."""
    if isinstance(item, ParamAxis):
        return item
    if isinstance(item, str):
        return parse_param(item)
    name, values = item
    name = normalise_name(str(name))
    if isinstance(values, str):
        return ParamAxis(name, parse_values(values, name), values)
    vals = tuple(float(v) for v in np.atleast_1d(np.asarray(values, dtype=float)))
    if not vals:
        raise SweepError(f"parameter {name}: no values")
    if not all(math.isfinite(v) for v in vals):
        raise SweepError(f"parameter {name}: values must be finite")
    return ParamAxis(name, vals)

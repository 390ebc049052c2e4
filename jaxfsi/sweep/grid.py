"""The members of a sweep: varied parameters, their grid, and each member's parameters.

A sweep varies physical parameters (floats) of one scene; the members share everything
else, structure included (counts, options, the scheme and its step ratio ``m``) and one time
axis (the same steps, so the same ``/series/t``). Where the time steps are automatic, they
become common to all members: the smallest macro step of the members and their largest
step ratio, stable for each of them (the same choice as
:func:`jaxfsi.diff.scenes.stable_steps` makes for an identification's bounds).
"""

from __future__ import annotations

import dataclasses
import enum
import itertools
import math
import types
import typing
from collections.abc import Mapping, Sequence

import numpy as np

from ..scenes.params import override

#: parameters that set the time axis: they cannot vary within one sweep
TIME_AXIS = ("t_end", "dt_f", "dt_s", "dt", "m")


@dataclasses.dataclass(frozen=True)
class Range:
    """``n`` values of the dotted parameter ``name`` from ``lo`` to ``hi`` (both included),
    evenly spaced, or geometrically with ``log=True`` (needs ``0 < lo``)."""

    name: str
    lo: float
    hi: float
    n: int
    log: bool = False

    def __post_init__(self):
        if not isinstance(self.n, int) or isinstance(self.n, bool) or self.n < 1:
            raise ValueError(f"the number of values of {self.name} must be an integer >= 1 (got {self.n!r})")
        for what, v in (("lower", self.lo), ("upper", self.hi)):
            if not math.isfinite(v):
                raise ValueError(f"the {what} end of {self.name} must be finite (got {v!r})")
        if self.n > 1 and not self.lo < self.hi:
            raise ValueError(f"the range of {self.name} must have lo < hi (got {self.lo!r}:{self.hi!r})")
        if self.log and self.lo <= 0:
            raise ValueError(f"a log range of {self.name} needs lo > 0 (got {self.lo!r})")

    def values(self) -> np.ndarray:
        if self.n == 1:
            return np.array([float(self.lo)])
        if self.log:
            return np.geomspace(self.lo, self.hi, self.n)
        return np.linspace(self.lo, self.hi, self.n)


@dataclasses.dataclass(frozen=True)
class Values:
    """The listed values of the dotted parameter ``name`` (finite floats, at least one)."""

    name: str
    items: tuple[float, ...]

    def __post_init__(self):
        items = tuple(float(v) for v in self.items)
        if not items:
            raise ValueError(f"give at least one value of {self.name}")
        if not all(math.isfinite(v) for v in items):
            raise ValueError(f"the values of {self.name} must be finite (got {items})")
        object.__setattr__(self, "items", items)

    def values(self) -> np.ndarray:
        return np.asarray(self.items, np.float64)


Axis = Range | Values


def axes_of(vary: Sequence[Axis] | Mapping[str, Sequence[float]]) -> tuple[Axis, ...]:
    """The sweep's axes: a sequence of :class:`Range` / :class:`Values`, or ``{name: values}``."""
    axes = tuple(Values(k, tuple(v)) for k, v in vary.items()) if isinstance(vary, Mapping) else tuple(vary)
    if not axes:
        raise ValueError("a sweep needs at least one varied parameter")
    names = [a.name for a in axes]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"parameter {dup[0]!r} is varied more than once")
    return axes


def grid(axes: Sequence[Axis]) -> dict[str, np.ndarray]:
    """The members' values ``{name: (B,)}``: every combination of the axes' values (the last
    axis fastest), ``B`` the product of their lengths."""
    combos = list(itertools.product(*(a.values() for a in axes)))
    return {a.name: np.array([c[i] for c in combos], np.float64) for i, a in enumerate(axes)}


def _field_type(params, name: str):
    """The declared type of the dotted parameter ``name`` (``Optional`` unwrapped); a
    ``ValueError`` for an unknown name."""
    obj, parts = params, name.split(".")
    for k, part in enumerate(parts):
        fields = {f.name: f for f in dataclasses.fields(obj)} if dataclasses.is_dataclass(obj) else {}
        if part not in fields:
            raise ValueError(f"unknown parameter {name!r}; `jaxfsi show SCENE` lists them")
        if k < len(parts) - 1:
            obj = getattr(obj, part)
    tp = typing.get_type_hints(type(obj))[parts[-1]]
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        tp = next(a for a in typing.get_args(tp) if a is not type(None))
    return tp


def check_variable(params, name: str) -> None:
    """``ValueError`` unless ``name`` may vary in a sweep: a float parameter that does not
    set the time axis. Counts, options (enums, flags) and ``m`` are structure."""
    tp = _field_type(params, name)
    if name.split(".")[-1] in TIME_AXIS:
        raise ValueError(f"{name} cannot vary in one sweep: the members share one time axis (run one sweep per value)")
    if tp is not float:
        kind = "a count" if tp is int else ("an option" if isinstance(tp, type) and issubclass(tp, enum.Enum) else "")
        what = f"structure ({kind})" if kind else "structure"
        raise ValueError(f"{name} is {what} and cannot vary in one sweep (run one sweep per value)")


def member_params(params, values: Mapping[str, np.ndarray]) -> list:
    """One parameter object per member: ``params`` with the varied ``values`` set (exact
    floats: ``repr`` round-trips)."""
    b = len(next(iter(values.values())))
    out = []
    for i in range(b):
        p = params
        for name, v in values.items():
            p = override(p, name, repr(float(v[i])))
        out.append(p)
    return out


def common_time_steps(members: list, schemes: list) -> list:
    """``members`` with one set of time steps where theirs are automatic (``dt_f`` and
    ``dt_s`` unset): the smallest macro step, the largest step ratio ``m``, the finer side's
    step their quotient (stable for every member: each bound is at most that member's own).
    Members that already share their steps, or whose parameters have no ``dt_f``/``dt_s``/``m``
    fields, are returned as given."""
    p0 = members[0]
    if not all(hasattr(p0, k) for k in ("dt_f", "dt_s", "m")) or p0.dt_f is not None or p0.dt_s is not None:
        return members
    steps = [(float(s.dt_f), float(s.dt_s), int(s.m)) for s in schemes]
    if len(set(steps)) == 1:
        return members
    macro = min(max(f, s) for f, s, _ in steps)
    m = max(k for _, _, k in steps)
    fluid_coarse = steps[0][0] >= steps[0][1]
    dt_f, dt_s = (macro, macro / m) if fluid_coarse else (macro / m, macro)
    return [dataclasses.replace(p, dt_f=dt_f, dt_s=dt_s, m=m) for p in members]

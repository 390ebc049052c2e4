"""Typed scene parameters: frozen dataclasses whose fields carry a unit and a description,
overridable from the command line with dotted names (``--set fluid.c0=1400``).

Choice fields are :class:`enum.Enum` types; "auto" fields are ``Optional`` and ``None``
means "derived" (e.g. a time step from the stability limits).
"""

from __future__ import annotations

import dataclasses
import enum
import types
import typing
from typing import Any

from ..partition import Decomposition


def param(default, unit: str = "-", doc: str = "", choices: tuple | None = None, **kw):
    """A dataclass field with a unit and a one-line description; ``choices`` restricts an
    enum field to some of its members (a scene that supports only some schemes)."""
    meta = {"unit": unit, "doc": doc} | ({"choices": tuple(choices)} if choices is not None else {})
    return dataclasses.field(default=default, metadata=meta, **kw)


#: default of every scene's ``checkpoint_every`` (chunks)
CHECKPOINT_EVERY = 1


def checkpoint_param():
    """The ``checkpoint_every`` field of a scene's parameters (one declaration for all)."""
    return param(
        CHECKPOINT_EVERY,
        "chunks",
        "save the full state into run.h5 every this many chunks and at the end, for "
        "`jaxfsi run SCENE --resume DIR` (0: never)",
    )


def devices_param():
    """The ``devices`` field of a 2-D scene's parameters (:mod:`jaxfsi.partition`)."""
    return param(
        1,
        "-",
        "devices the particle axis is split over (0: all visible accelerators for runs of >= 500k particles, else one)",
    )


def decomposition_param():
    """The ``decomposition`` field of a fluid-only 2-D scene (:class:`jaxfsi.partition.Decomposition`)."""
    return param(
        Decomposition.SLABS,
        "-",
        "how a run of several devices is split: slabs (halo exchange) or partitioner (XLA's)",
    )


def group(factory):
    """A nested parameter group."""
    return dataclasses.field(default_factory=factory, metadata={"group": True})


class Precision(enum.Enum):
    FLOAT64 = "float64"
    FLOAT32 = "float32"


class SchemeKind(enum.Enum):
    """The coupling schemes (:mod:`jaxfsi.coupling.schemes`); a scene's ``scheme`` field
    names the ones it supports (``param(..., choices=...)``)."""

    SAME_STEP = "same-step"
    MGC = "mgc"
    GC = "gc"
    GC_INTERPOLATED = "gc-interpolated"
    FLUID_SUBCYCLE = "fluid-subcycle"
    FLUID_GC = "fluid-gc"


def require_x64(precision: Precision) -> None:
    """float64 only with ``jax_enable_x64`` (``ValueError`` naming both): the one precision
    check of every scene."""
    import jax

    if precision is Precision.FLOAT64 and not jax.config.jax_enable_x64:
        raise ValueError(
            "precision=float64 needs jax_enable_x64 (the CLI sets it; in Python call "
            "jax.config.update('jax_enable_x64', True) first)"
        )


def dtype_of(precision: Precision):
    """The array dtype of a run (after :func:`require_x64`)."""
    import jax.numpy as jnp

    require_x64(precision)
    return jnp.float64 if precision is Precision.FLOAT64 else jnp.float32


def widest_float():
    """The widest float dtype JAX gives now: float64 with ``jax_enable_x64``, else float32.
    The scenes' host-side constants (stability limits, static references) are computed in
    it and cached per precision, so a value computed in a float32 process is not reused once
    float64 is switched on (and no float64 request is truncated with a warning)."""
    import jax
    import jax.numpy as jnp

    return jnp.float64 if jax.config.jax_enable_x64 else jnp.float32


def require_choice(name: str, value: enum.Enum, params) -> None:
    """``value`` of the field ``name`` of ``params`` is one of its ``choices`` (if it has)."""
    choices = {f.name: f for f in dataclasses.fields(params)}[name].metadata.get("choices")
    if choices is not None and value not in choices:
        allowed = ", ".join(c.value for c in choices)
        raise ValueError(f"{name} must be one of {allowed} (got {value.value!r})")


def check_run_options(p) -> None:
    """The run-level checks of a 2-D scene: ``snapshots >= 0`` and float64 only with
    ``jax_enable_x64`` (``ValueError`` naming the parameter)."""
    if p.snapshots < 0:
        raise ValueError(f"snapshots must be >= 0 (got {p.snapshots})")
    require_x64(p.precision)


def _hints(cls) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _convert(text: str, tp, name: str, choices: tuple | None = None):
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        if type(None) in args and text.strip().lower() in ("auto", "none"):
            return None
        return _convert(text, inner[0], name, choices)
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        members = choices if choices is not None else tuple(tp)
        for member in members:
            if member.value == text:
                return member
        allowed = ", ".join(m.value for m in members)
        raise ValueError(f"{name} must be one of {allowed} (got {text!r})")
    if tp is bool:
        low = text.strip().lower()
        if low in ("1", "true", "yes", "on"):
            return True
        if low in ("0", "false", "no", "off"):
            return False
        raise ValueError(f"{name} must be true or false (got {text!r})")
    if tp is int:
        try:
            value = float(text)
        except ValueError:
            raise ValueError(f"{name} must be an integer (got {text!r})") from None
        if not value.is_integer():
            raise ValueError(f"{name} must be an integer (got {text!r})")
        return int(value)
    if tp is float:
        try:
            return float(text)
        except ValueError:
            raise ValueError(f"{name} must be a number (got {text!r})") from None
    raise TypeError(f"cannot parse parameter {name} of type {tp}")


def override(params, name: str, text: str):
    """Return a copy of ``params`` with the dotted parameter ``name`` set from ``text``."""
    head, _, rest = name.partition(".")
    fields = {f.name: f for f in dataclasses.fields(params)}
    if head not in fields:
        raise ValueError(f"unknown parameter {name!r}; `jaxfsi show SCENE` lists them")
    f = fields[head]
    if f.metadata.get("group"):
        if not rest:
            raise ValueError(f"{name!r} is a group; set one of its fields, e.g. {name}.{_first(getattr(params, head))}")
        return dataclasses.replace(params, **{head: override(getattr(params, head), rest, text)})
    if rest:
        raise ValueError(f"unknown parameter {name!r}")
    value = _convert(text, _hints(type(params))[head], name, f.metadata.get("choices"))
    return dataclasses.replace(params, **{head: value})


def _first(obj) -> str:
    return dataclasses.fields(obj)[0].name


def apply_overrides(params, assignments: list[str]):
    """Apply ``name=value`` strings in order."""
    for a in assignments:
        if "=" not in a:
            raise ValueError(f"--set expects name=value (got {a!r})")
        name, text = a.split("=", 1)
        params = override(params, name.strip(), text.strip())
    return params


def describe(params, prefix: str = "") -> list[tuple[str, str, str, str]]:
    """Rows ``(name, value, unit, description)`` of every leaf parameter."""
    rows = []
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        if f.metadata.get("group"):
            rows += describe(value, prefix + f.name + ".")
            continue
        if isinstance(value, enum.Enum):
            members = f.metadata.get("choices") or tuple(_hints(type(params))[f.name])
            choices = "|".join(m.value for m in members)
            shown, doc = value.value, f"{f.metadata.get('doc', '')} ({choices})"
        else:
            shown = "auto" if value is None else repr(value)
            doc = f.metadata.get("doc", "")
        rows.append((prefix + f.name, shown, f.metadata.get("unit", "-"), doc))
    return rows


def flatten(params, prefix: str = "") -> dict[str, Any]:
    """Flat ``{dotted name: plain value}`` (enums by value, ``None`` as "auto") for files."""
    out = {}
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        if f.metadata.get("group"):
            out.update(flatten(value, prefix + f.name + "."))
        elif isinstance(value, enum.Enum):
            out[prefix + f.name] = value.value
        else:
            out[prefix + f.name] = "auto" if value is None else value
    return out


def unflatten(cls, flat: dict[str, Any]):
    """Rebuild a parameter object of type ``cls`` from :func:`flatten`'s output."""
    params = cls()
    for name, value in flat.items():
        params = override(params, name, str(value))
    return params


def require_positive(name: str, value, allow_zero: bool = False):
    """``ValueError`` naming the parameter unless ``value > 0`` (or ``>= 0``)."""
    ok = value >= 0 if allow_zero else value > 0
    if not (ok and value == value and abs(value) != float("inf")):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {bound} (got {value!r})")

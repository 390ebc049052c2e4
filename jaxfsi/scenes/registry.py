"""The scenes the CLI knows, each a bundle of plain functions."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from . import shock_1d


@dataclasses.dataclass(frozen=True)
class Scene:
    name: str
    summary: str
    params: type  # the parameter dataclass
    build: Callable  # params -> (model, scheme, fluid0, solid0)
    steps: Callable  # (params, scheme) -> number of macro steps
    monitors: Callable  # records -> {name: series}
    snapshot: Callable  # (model, state) -> {subdomain: {field: array}}
    reference_series: Callable | None = None  # (params, t) -> {name: series}
    errors: Callable | None = None  # (params, series, reference) -> {name: value}
    precision: Callable = lambda p: p.precision.value


def _steps_1d(p, scheme) -> int:
    n = p.t_end / float(scheme.dt_macro)
    return max(1, int(round(n)) if abs(n - round(n)) < 1e-6 * n else int(n) + 1)


SCENES: dict[str, Scene] = {
    shock_1d.NAME: Scene(
        name=shock_1d.NAME,
        summary="1-D shock across a water column and an elastic bar (seed §4.1)",
        params=shock_1d.Shock1DParams,
        build=shock_1d.build,
        steps=_steps_1d,
        monitors=shock_1d.monitors,
        snapshot=shock_1d.snapshot,
        reference_series=shock_1d.reference_series,
        errors=shock_1d.errors,
    ),
}


def get(name: str) -> Scene:
    if name not in SCENES:
        raise ValueError(f"unknown scene {name!r}; known: {', '.join(SCENES)}")
    return SCENES[name]

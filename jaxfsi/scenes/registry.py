"""The scenes the CLI knows, each a bundle of plain functions."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from . import dam_break, dam_break_elastic_wall, hydrostatic_plate, shock_1d, still_tank
from .params import check_run_options


@dataclasses.dataclass(frozen=True)
class Scene:
    """A scene. ``kind`` says what :func:`jaxfsi.runner.run_scene` runs: ``"coupled"`` (fluid +
    solid, 1-D and 2-D, :class:`jaxfsi.runner_coupled.CoupledRun`) or ``"fluid"`` (a 2-D fluid
    in its rigid tank, :class:`jaxfsi.runner_fluid.FluidRun`); the signatures below are those
    of each kind."""

    name: str
    summary: str
    params: type  # the parameter dataclass
    build: Callable  # coupled: params -> (model, scheme, fluid0, solid0); fluid: -> (FlowModel, SearchConfig, fluid0)
    steps: Callable  # (params, scheme | FlowModel) -> number of (macro) steps
    monitors: Callable | None = None  # coupled: records -> {name: series}
    snapshot: Callable | None = None  # coupled: (model, state) -> {subdomain: {field: array}}
    reference_series: Callable | None = None  # (params, t) -> {name: series}
    errors: Callable | None = None  # coupled: (params, series, reference); fluid: (params, series, reference, t)
    precision: Callable = lambda p: p.precision.value
    kind: str = "coupled"
    monitor: Callable | None = None  # fluid: params -> traced monitor(model, fluid) -> {name: scalar}
    check: Callable | None = None  # (params, model, final fluid | coupled state) -> {name: value}, in the summary
    # coupled: (params, out_dir: Path, t: np.ndarray, series: dict, reference: dict | None) -> None, scene-specific
    # figures, called by jaxfsi.runner.run_scene after the standard ones when plots=True
    figures: Callable | None = None
    dimension: int = 1  # of the fluid (1 or 2)


def _steps_1d(p, scheme) -> int:
    n = p.t_end / float(scheme.dt_macro)
    return max(1, int(round(n)) if abs(n - round(n)) < 1e-6 * n else int(n) + 1)


def _checked_fluid_build(build: Callable) -> Callable:
    """``build`` after the run-level checks of a 2-D fluid scene (snapshots, float64 needs x64)."""

    def checked(p):
        check_run_options(p)
        return build(p)

    return checked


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
    hydrostatic_plate.NAME: Scene(
        name=hydrostatic_plate.NAME,
        summary="2-D water column on a clamped elastic plate, hydrostatic start (seed §4.2)",
        params=hydrostatic_plate.HydrostaticPlateParams,
        build=hydrostatic_plate.build,
        steps=_steps_1d,
        monitors=hydrostatic_plate.monitors,
        snapshot=hydrostatic_plate.snapshot,
        reference_series=hydrostatic_plate.reference_series,
        errors=hydrostatic_plate.errors,
        check=hydrostatic_plate.check,
        dimension=2,
    ),
    dam_break_elastic_wall.NAME: Scene(
        name=dam_break_elastic_wall.NAME,
        summary="2-D dam break on an elastic obstacle (SVK, GC; seed §4.3)",
        params=dam_break_elastic_wall.DamBreakElasticWallParams,
        build=dam_break_elastic_wall.build,
        steps=dam_break_elastic_wall.steps,
        monitors=dam_break_elastic_wall.monitors,
        snapshot=dam_break_elastic_wall.snapshot,
        reference_series=dam_break_elastic_wall.reference_series,
        errors=dam_break_elastic_wall.errors,
        check=dam_break_elastic_wall.check,
        figures=dam_break_elastic_wall.figures,
        dimension=2,
    ),
    still_tank.NAME: Scene(
        name=still_tank.NAME,
        summary="2-D water at rest in a closed rigid tank (hydrostatic pressure, no drift)",
        params=still_tank.StillTankParams,
        build=_checked_fluid_build(still_tank.build),
        steps=still_tank.steps,
        kind="fluid",
        monitor=still_tank.monitor_fn,
        check=still_tank.check,
        dimension=2,
    ),
    dam_break.NAME: Scene(
        name=dam_break.NAME,
        summary="2-D water column collapsing on a dry bed, against Martin & Moyce (1952)",
        params=dam_break.DamBreakParams,
        build=_checked_fluid_build(dam_break.build),
        steps=dam_break.steps,
        reference_series=dam_break.reference_series,
        errors=dam_break.errors,
        kind="fluid",
        monitor=dam_break.monitor_fn,
        dimension=2,
    ),
}


def get(name: str) -> Scene:
    if name not in SCENES:
        raise ValueError(f"unknown scene {name!r}; known: {', '.join(SCENES)}")
    return SCENES[name]

"""Which parameters of a scene are differentiable, and how a scene is rebuilt from them.

A scene takes part in differentiation through an ``assemble(params)`` function that builds
its arrays (model and initial states) with the fields named in ``traceable`` allowed to be
JAX tracers. Everything else is *structure*, decided on the host from the starting
parameters and held fixed: resolution, options, the scheme's step ratio ``m``, its time
steps ``dt_f, dt_s`` and the number of steps. So ``d/dE`` of a run is the derivative at a
fixed time step: the stability limits that chose the step are not differentiated.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from ..scenes import hydrostatic_plate, registry, shock_1d


@dataclasses.dataclass(frozen=True)
class DiffScene:
    """A scene's differentiable entry points (host-side description).

    ``assemble(params) -> (model, fluid0, solid0)`` accepts tracers in the ``traceable``
    fields; ``scheme(params)`` builds the coupling scheme (time steps as constants);
    ``time_steps(params) -> (dt_f, dt_s, m)`` validates step sizes against the stability
    limits; ``fix_steps(params, dt_f, dt_s, m)`` returns params with those steps explicit.
    """

    scene: registry.Scene
    traceable: tuple[str, ...]
    assemble: Callable
    scheme: Callable
    validate: Callable
    time_steps: Callable
    fix_steps: Callable

    @property
    def name(self) -> str:
        return self.scene.name


def _shock_1d_fix_steps(p: shock_1d.Shock1DParams, dt_f: float, dt_s: float, m: int) -> shock_1d.Shock1DParams:
    return dataclasses.replace(p, dt_f=dt_f, dt_s=dt_s, m=m)


def _shock_1d_auto_steps(p: shock_1d.Shock1DParams) -> shock_1d.Shock1DParams:
    return dataclasses.replace(p, dt_f=None, dt_s=None)


def _plate_fix_steps(
    p: hydrostatic_plate.HydrostaticPlateParams, dt_f: float, dt_s: float, m: int
) -> hydrostatic_plate.HydrostaticPlateParams:
    return dataclasses.replace(p, dt_f=dt_f, dt_s=dt_s, m=m)


def _plate_auto_steps(p: hydrostatic_plate.HydrostaticPlateParams) -> hydrostatic_plate.HydrostaticPlateParams:
    return dataclasses.replace(p, dt_f=None, dt_s=None)


#: Scenes that can be differentiated. A 2-D scene joins by giving its builder an
#: ``assemble(params)`` that accepts tracers in its physical fields, and an entry here.
DIFF_SCENES: dict[str, DiffScene] = {
    shock_1d.NAME: DiffScene(
        scene=registry.get(shock_1d.NAME),
        traceable=shock_1d.TRACEABLE,
        assemble=shock_1d.assemble,
        scheme=shock_1d.scheme,
        validate=shock_1d.validate,
        time_steps=shock_1d.time_steps,
        fix_steps=_shock_1d_fix_steps,
    ),
    hydrostatic_plate.NAME: DiffScene(
        scene=registry.get(hydrostatic_plate.NAME),
        traceable=hydrostatic_plate.TRACEABLE,
        assemble=hydrostatic_plate.assemble,
        scheme=hydrostatic_plate.scheme,
        validate=hydrostatic_plate.validate,
        time_steps=hydrostatic_plate.time_steps,
        fix_steps=_plate_fix_steps,
    ),
}

#: How each scene's step sizes are reset to "derived from the stability limits".
_AUTO_STEPS: dict[str, Callable] = {shock_1d.NAME: _shock_1d_auto_steps, hydrostatic_plate.NAME: _plate_auto_steps}


def get(name: str) -> DiffScene:
    """The differentiable description of scene ``name``."""
    if name not in DIFF_SCENES:
        known = ", ".join(DIFF_SCENES) or "none"
        raise ValueError(f"scene {name!r} cannot be differentiated (differentiable scenes: {known})")
    return DIFF_SCENES[name]


def check_names(scene: DiffScene, names: Sequence[str]) -> tuple[str, ...]:
    """``names`` as a tuple after checking each is a traceable parameter, once."""
    names = tuple(names)
    if not names:
        raise ValueError(f"give at least one parameter; differentiable: {', '.join(scene.traceable)}")
    for n in names:
        if n not in scene.traceable:
            raise ValueError(
                f"parameter {n!r} of scene {scene.name} is not differentiable "
                f"(allowed: {', '.join(scene.traceable)}); the others are structure (sizes, options, steps)"
            )
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"parameter {dup[0]!r} is given more than once")
    return names


def get_value(params, name: str) -> Any:
    """The value of the dotted parameter ``name``."""
    obj = params
    for part in name.split("."):
        obj = getattr(obj, part)
    return obj


def set_values(params, values: Mapping[str, Any]):
    """A copy of ``params`` with dotted parameters set to ``values`` (floats or tracers).

    No conversion and no validation: this is how tracers enter a scene's ``assemble``.
    """
    for name, value in values.items():
        params = _set(params, name.split("."), value)
    return params


def _set(obj, parts: list[str], value):
    head = parts[0]
    if len(parts) == 1:
        return dataclasses.replace(obj, **{head: value})
    return dataclasses.replace(obj, **{head: _set(getattr(obj, head), parts[1:], value)})


def stable_steps(scene: DiffScene, params, box: Mapping[str, tuple[float, float]]):
    """``params`` with explicit time steps that are stable at every corner of ``box``
    (``{name: (lower, upper)}``): the automatic steps of the most restrictive corner, or the
    given ones after checking them at every corner (``ValueError`` naming the step if not).

    Time steps are structure, fixed for a whole identification; they must therefore suit
    every parameter value the fit may visit, not only the first guess.
    """
    corners = [dict(zip(box, c, strict=True)) for c in itertools.product(*box.values())] or [{}]
    if get_value(params, "dt_f") is None and get_value(params, "dt_s") is None:
        auto = _AUTO_STEPS[scene.name](params)
        steps = [scene.time_steps(set_values(auto, c)) for c in corners]
        # the smallest macro step; on a tie (a ratio scheme limited by the fluid: one dt_f for
        # every corner) the smallest solid step, i.e. the largest ratio m
        dt_f, dt_s, m = min(steps, key=lambda s: (max(s[0], s[1]), min(s[0], s[1])))
        params = scene.fix_steps(params, dt_f, dt_s, m)
    for c in corners:
        where = ", ".join(f"{k} = {v:.6g}" for k, v in c.items())
        try:
            scene.time_steps(set_values(params, c))
        except ValueError as err:
            raise ValueError(f"{err} (at the corner {where} of the parameter bounds)") from None
    return params

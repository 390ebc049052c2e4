"""Validation, stability limits and time steps of scene ``hydrostatic-plate``, and its
coupling scheme."""

from __future__ import annotations

from ...coupling import GC, MGC, SameStep
from ..params import SchemeKind, check_run_options, require_choice, require_positive
from ..params import dtype_of as precision_dtype
from ..steps import solid_finer_steps
from ..tank_2d import FLUID_CFL_LIMIT, validate_fluid_params
from .params import HydrostaticPlateParams
from .plate import solid_limit


def validate(p: HydrostaticPlateParams) -> None:
    """Raise ``ValueError`` naming the parameter for any non-physical or unstable input."""
    f, s = p.fluid, p.plate
    validate_fluid_params(f, skin_may_be_zero=False)
    require_positive("fluid.depth", f.depth)
    for name in ("span", "thickness", "rho", "E", "cfl"):
        require_positive(f"plate.{name}", getattr(s, name))
    require_positive("tank_height", p.tank_height)
    require_positive("t_end", p.t_end)
    if s.cfl > 1.0:
        raise ValueError(f"plate.cfl must be in (0, 1] (got {s.cfl})")
    if not -1.0 < s.nu < 0.5:
        raise ValueError(f"plate.nu must be in (-1, 0.5) (got {s.nu})")
    for name in ("nx", "ny", "facets_per_edge"):
        if getattr(s, name) < 1:
            raise ValueError(f"plate.{name} must be an integer >= 1 (got {getattr(s, name)})")
    if s.span < 4 * f.dx or f.depth < 4 * f.dx:
        raise ValueError(f"fluid.dx must be <= span/4 and depth/4 (got dx={f.dx}, span={s.span}, depth={f.depth})")
    if p.tank_height < f.depth + f.dx:
        raise ValueError(f"tank_height must be >= fluid.depth + fluid.dx = {f.depth + f.dx} m (got {p.tank_height})")
    if not 0.0 <= p.mean_from < 1.0:
        raise ValueError(f"mean_from must be in [0, 1) (got {p.mean_from})")
    require_choice("scheme", p.scheme, p)
    check_run_options(p)
    time_steps(p)


def dtype_of(p: HydrostaticPlateParams):
    """The array dtype of ``p``'s precision (:func:`jaxfsi.scenes.params.dtype_of`)."""
    return precision_dtype(p.precision)


def smoothing_length(p: HydrostaticPlateParams) -> float:
    return p.fluid.h_factor * p.fluid.dx


def fluid_limit(p: HydrostaticPlateParams) -> float:
    """Fluid stability limit (s) at t = 0: ``FLUID_CFL_LIMIT h / c0`` (the water is at rest)."""
    return FLUID_CFL_LIMIT * smoothing_length(p) / p.fluid.c0


def time_steps(p: HydrostaticPlateParams) -> tuple[float, float, int]:
    """``(dt_f, dt_s, m)`` from the scheme, the given steps and both stability limits.

    Same-step: ``dt_f = dt_s`` (default the smaller of ``fluid.cfl h/c0`` and ``plate.cfl x
    2/omega_max``). MGC, GC: ``dt_f = m dt_s``; whatever of ``dt_f``, ``dt_s``, ``m`` is not
    set is derived from the others and the limits (``m`` alone: ``dt_f = min(fluid limit,
    m x solid limit)``). A ratio that is not an integer is a ``ValueError``, never a rounding;
    ``dt_s`` is checked against :func:`jaxfsi.solid.critical_time_step`.
    """
    return solid_finer_steps(
        p.scheme is SchemeKind.SAME_STEP,
        p.scheme.value,
        p.dt_f,
        p.dt_s,
        p.m,
        fluid_limit(p),
        solid_limit(p),
        p.fluid.cfl,
        p.plate.cfl,
    )


def scheme(p: HydrostaticPlateParams):
    dt_f, _, m = time_steps(p)
    if p.scheme is SchemeKind.SAME_STEP:
        return SameStep(dt=dt_f)
    if p.scheme is SchemeKind.MGC:
        return MGC(dt=dt_f, m_ratio=m)
    return GC(dt=dt_f, m_ratio=m)

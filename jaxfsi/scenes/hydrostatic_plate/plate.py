"""The plate of scene ``hydrostatic-plate``: its Q9 mesh, its solid model (clamped ends,
self-weight) and its stability limit."""

from __future__ import annotations

import functools

import jax.numpy as jnp

from ... import solid as so
from ..params import widest_float
from .params import HydrostaticPlateParams, PlateParams


def plate_mesh(s: PlateParams) -> so.Mesh2D:
    """The plate's Q9 mesh, ``[0, span] x [-thickness, 0]``."""
    return so.rectangle(origin=(0.0, -s.thickness), size=(s.span, s.thickness), divisions=(s.nx, s.ny))


def solid_model(p: HydrostaticPlateParams, dtype=None) -> tuple[so.Mesh2D, so.SolidModel]:
    """The plate: mesh and :class:`~jaxfsi.solid.SolidModel` (clamped ends, self-weight);
    ``dtype`` None: the widest float (:func:`~jaxfsi.scenes.params.widest_float`)."""
    dtype = widest_float() if dtype is None else dtype
    s = p.plate
    mesh = plate_mesh(s)
    mat = so.SmallStrain(E=jnp.asarray(s.E, dtype), nu=jnp.asarray(s.nu, dtype), rho=jnp.asarray(s.rho, dtype))
    c = so.continuum(mesh, mat, dtype)
    model = so.SolidModel(
        mesh=c, free=mesh.free("left", "right", dtype=dtype), f_body=c.gravity(jnp.asarray([0.0, -p.fluid.g], dtype))
    )
    return mesh, model


@functools.lru_cache(maxsize=16)
def _solid_limit(span, thickness, rho, E, nu, nx, ny, dtype) -> float:
    s = PlateParams(span=span, thickness=thickness, rho=rho, E=E, nu=nu, nx=nx, ny=ny)
    _, model = solid_model(HydrostaticPlateParams(plate=s), dtype)
    return float(so.critical_time_step(model))


def solid_limit(p: HydrostaticPlateParams) -> float:
    """The plate's stability limit ``2/omega_max`` (s), Lanczos on the assembled operator
    (in the widest float)."""
    s = p.plate
    return _solid_limit(s.span, s.thickness, s.rho, s.E, s.nu, s.nx, s.ny, widest_float())

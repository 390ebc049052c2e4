"""Base class of the coupling schemes: each is a small type with its step sizes as fields
(``dt_f``, differentiable leaves) and its step ratio ``m`` static, or traced in the forward
programs of the host loop (:meth:`AbstractScheme.traced_ratio`)."""

from __future__ import annotations

import abc
import dataclasses

import equinox as eqx
import jax.numpy as jnp
from jax import Array

from ...fluid import rates as fr
from ...profiling import part
from ...solid.state import SolidState
from ..system import (
    CoupledModel,
    CoupledState,
    StepRecord,
    energies,
    initial_multiplier,
    potentials,
    probe_displacements,
    stage_cache,
    wall_impulse,
    walls_work,
)


class AbstractScheme(eqx.Module):
    """A coupling scheme: ``prepare`` (once per run), ``init`` and ``step`` (one macro step)."""

    name: eqx.AbstractClassVar[str]

    @property
    @abc.abstractmethod
    def dt_f(self) -> Array | float:
        """Fluid time step, s."""

    @property
    @abc.abstractmethod
    def dt_s(self) -> Array | float:
        """Solid time step, s."""

    @property
    @abc.abstractmethod
    def m(self) -> int:
        """Step ratio (1 for same-step schemes)."""

    def traced_ratio(self) -> AbstractScheme:
        """The scheme as the host loop's forward programs take it: a step ratio ``m`` as a
        traced integer leaf rather than a static field, so that one compiled program serves
        every ``m`` (its micro-step loops are then while loops: forward mode only). Schemes
        without a ratio are returned as they are."""
        return self

    @property
    def dt_macro(self):
        """Duration of one step of :meth:`step`, s."""
        return jnp.maximum(self.dt_f, self.dt_s)

    def prepare(self, model: CoupledModel):
        """Operators computed once per run (e.g. the solid's condensed interface operator)."""
        return None

    def init(self, model: CoupledModel, fluid, solid: SolidState, t0=0.0) -> CoupledState:
        """Coupled state at ``t0``: ``a^0`` from ``Lambda^0`` (the fluid relation, wall at rest)."""
        cache = stage_cache(model, fluid, solid.u)
        lam0 = initial_multiplier(model, cache, solid)
        f = model.interface.Lp(lam0, solid.u.shape[0])
        solid = SolidState(u=solid.u, v=solid.v, a=model.solid.accel(solid.u, f))
        dtype = solid.u.dtype
        return CoupledState(fluid=fluid, solid=solid, t=jnp.asarray(t0, dtype), n=jnp.asarray(0), cache=cache, lam=lam0)

    def initial_record(self, model: CoupledModel, st: CoupledState) -> StepRecord:
        """The record of the state itself (no step taken): works and impulses zero."""
        nothing = no_fluid_side(model.n_interface, st.fluid.x.shape[1], st.solid.u.dtype)
        zero, zd = nothing["work_fluid"], nothing["wall_impulse"]
        return self.record_from(
            model, st, nothing, lam=st.lam, p_end=st.lam, work_solid=zero, impulse_solid=zd, rebase=zero
        )

    def solid_energy(self, model: CoupledModel, solid: SolidState):
        """Kinetic, strain and algorithmic energy of the solid in this scheme's accounting
        (docs/theory.md): explicit Newmark's ``E_alg`` unless a scheme says otherwise."""
        return energies(model, None, solid, self.dt_s)[2:]

    def record(
        self,
        model: CoupledModel,
        old: CoupledState,
        new: CoupledState,
        stage,
        p_h,
        v_fb_h,
        dt_f,
        *,
        lam,
        p_end,
        work_solid,
        impulse_solid,
        rebase=None,
    ) -> StepRecord:
        """The step's record from what the fluid's corrector stage used (``stage`` cache,
        facet pressures ``p_h`` and velocities ``v_fb_h`` over ``dt_f``) and the solid's side."""
        return self.record_from(
            model,
            new,
            fluid_side(model, stage.facets, p_h, v_fb_h, dt_f),
            lam=lam,
            p_end=p_end,
            work_solid=work_solid,
            impulse_solid=impulse_solid,
            rebase=rebase,
        )

    @part("records")
    def record_from(
        self,
        model: CoupledModel,
        new: CoupledState,
        fluid: dict,
        *,
        lam,
        p_end,
        work_solid,
        impulse_solid,
        rebase=None,
    ) -> StepRecord:
        """The step's record from the fluid's side (:func:`fluid_side`, summed over micro-steps
        where the fluid sub-cycles) and the solid's side as given."""
        itf = model.interface
        fk, fi = energies(model, new.fluid, None, self.dt_s)[:2]
        sk, ss, sa = self.solid_energy(model, new.solid)
        fp, sp = potentials(model, new.fluid, new.solid)
        return StepRecord(
            t=new.t,
            p_interface=p_end,
            v_interface=itf.B(new.solid.v),
            u_interface=itf.B(new.solid.u),
            lam=lam,
            fluid_kinetic=fk,
            fluid_internal=fi,
            fluid_potential=fp,
            solid_kinetic=sk,
            solid_strain=ss,
            solid_algorithmic=sa,
            solid_potential=sp,
            solid_rebase=jnp.zeros_like(sa) if rebase is None else rebase,
            work_fluid=fluid["work_fluid"],
            work_solid=work_solid,
            work_walls=fluid["work_walls"],
            fluid_momentum=model.section * fr.momentum(new.fluid),
            wall_impulse=fluid["wall_impulse"],
            interface_impulse_fluid=fluid["interface_impulse_fluid"],
            interface_impulse_solid=impulse_solid,
            u_probe=probe_displacements(model, new.solid),
        )

    @abc.abstractmethod
    def step(self, model: CoupledModel, aux, state: CoupledState) -> tuple[CoupledState, StepRecord]:
        """Advance one (macro) step."""


def fluid_side(model: CoupledModel, facets, p_h: Array, v_fb_h: Array, dt_f) -> dict:
    """What a fluid corrector stage over ``dt_f`` gives and receives at its facets: the
    interface pressures ``p`` (K,), the interface work, the work on its own moving facets, the
    impulse on all facets and on the interface facets."""
    iface, _, _ = model.slices()
    return {
        "p": p_h[iface],
        "work_fluid": dt_f * jnp.sum(model.interface.S * p_h[iface] * v_fb_h[iface]),
        "work_walls": walls_work(model, facets, p_h, v_fb_h, dt_f),
        "wall_impulse": wall_impulse(model, facets, p_h, dt_f),
        "interface_impulse_fluid": wall_impulse(model, facets, p_h, dt_f, iface),
    }


def no_fluid_side(K: int, d: int, dtype) -> dict:
    """Zeros in the layout of :func:`fluid_side` (``K`` interface facets, ``d`` dimensions):
    the start of a sum over micro-steps."""
    zero, zd = jnp.zeros((), dtype), jnp.zeros(d, dtype)
    return {
        "p": jnp.zeros(K, dtype),
        "work_fluid": zero,
        "work_walls": zero,
        "wall_impulse": zd,
        "interface_impulse_fluid": zd,
    }


def summed(total: dict, m) -> dict:
    """:func:`fluid_side` outputs summed over ``m`` micro-steps (``total``), ``p`` averaged."""
    return {k: (v / m if k == "p" else v) for k, v in total.items()}


class _RatioScheme(AbstractScheme):
    """A scheme with a macro step ``dt`` (s) and an integer step ratio ``m``.

    ``m_ratio`` is static: the micro-step loops (``lax.fori_loop`` over ``m``) are then scans,
    reverse-mode differentiable, and each ``m`` is a program of its own. :meth:`traced_ratio`
    moves it to ``m_traced``, an int32 leaf (``m_ratio`` None): the loops become while loops,
    forward mode only, and one program serves every ``m``. :attr:`m` is whichever is set."""

    dt: Array | float
    m_ratio: int | None = eqx.field(static=True, default=1)
    m_traced: Array | None = None

    def __check_init__(self):
        if self.m_traced is not None:
            if self.m_ratio is not None:
                raise ValueError("a scheme's step ratio is either static (m_ratio) or traced (m_traced), not both")
        elif not isinstance(self.m_ratio, int) or self.m_ratio < 1:
            raise ValueError(f"m must be an integer >= 1 (got {self.m_ratio!r})")

    @property
    def m(self) -> int | Array:
        return self.m_ratio if self.m_traced is None else self.m_traced

    def traced_ratio(self) -> _RatioScheme:
        if self.m_traced is not None:
            return self
        return dataclasses.replace(self, m_ratio=None, m_traced=jnp.asarray(self.m_ratio, dtype=jnp.int32))


class SolidFinerScheme(_RatioScheme):
    """Solid finer: fluid step ``dt``, ``m`` solid micro-steps of ``dt/m`` per macro step."""

    @property
    def dt_f(self):
        return self.dt

    @property
    def dt_s(self):
        return self.dt / self.m


class FluidFinerScheme(_RatioScheme):
    """Fluid finer: solid step ``dt``, ``m`` fluid micro-steps of ``dt/m`` per macro step."""

    @property
    def dt_f(self):
        return self.dt / self.m

    @property
    def dt_s(self):
        return self.dt

"""Parameters of scene ``hydrostatic-plate``: the 2-D fluid (:class:`~jaxfsi.scenes.tank_2d.Fluid2DParams`
with this scene's defaults and the water depth), the plate, the run."""

from __future__ import annotations

import dataclasses

from ..params import Precision, SchemeKind, checkpoint_param, group, param
from ..tank_2d import Fluid2DParams

#: the coupling schemes of this scene (solid finer or same-step)
SCHEMES = (SchemeKind.SAME_STEP, SchemeKind.MGC, SchemeKind.GC)


@dataclasses.dataclass(frozen=True)
class FluidParams(Fluid2DParams):
    """The 2-D fluid of :class:`~jaxfsi.scenes.tank_2d.Fluid2DParams` with this scene's
    lattice spacing and sound speed, lists that are fixed for the run (their skin), and the
    water depth."""

    dx: float = param(0.05, "m", "lattice spacing (particle size)")
    c0: float = param(
        50.0,
        "m/s",
        "numerical sound speed (default 11.3 sqrt(g H)): sets the oscillation, not the static mean",
    )
    skin: float = param(0.3, "-", "skin of the fixed neighbour lists / h (must exceed twice the motion)")
    depth: float = param(2.0, "m", "water depth H")
    # slopes and wall_state: the tanks' defaults (wall-rows, hydrostatic; docs/theory.md
    # §1.11). With the seed's (raw, particle) near-wall water creeps (2.7 cm/s at dx = 0.1
    # after 1 s) and outruns the default skin before 1 s; with these the fixed lists hold to
    # 1 s and the 1 s time mean is within 0.23 % (dx = 0.1) / 0.07 % (dx = 0.05) of the FE
    # solution under the column's weight (docs/theory.md §1.13)
    # no cap on the wall weight: the tank's lid, 1.67 h above the surface row at dx = 0.1,
    # takes that row's free-surface deficit (ratios up to 392); with the cap of 2 the 1 s
    # time mean moves to -2.1 % of the FE value and the energy rises by 2.4e-5 at dx = 0.1
    # (at dx = 0.05 the cap changes nothing; docs/theory.md §1.12)
    wall_weight_cap: float = param(
        0.0, "-", "largest w_ik / W_ik of the lattice wall weight (docs/theory.md §1.12; 0: no cap, the seed's)"
    )


@dataclasses.dataclass(frozen=True)
class PlateParams:
    span: float = param(1.0, "m", "plate span = tank width")
    thickness: float = param(0.05, "m", "plate thickness")
    rho: float = param(2700.0, "kg/m^3", "plate density")
    E: float = param(67.5e9, "Pa", "Young's modulus")
    nu: float = param(0.34, "-", "Poisson's ratio (plane strain)")
    nx: int = param(40, "-", "Q9 elements along the span")
    ny: int = param(2, "-", "Q9 elements through the thickness")
    facets_per_edge: int = param(2, "-", "interface facets (Gauss points) per wet Q9 edge")
    cfl: float = param(0.9, "-", "automatic dt_s as this fraction of 2/omega_max (Lanczos)")


@dataclasses.dataclass(frozen=True)
class HydrostaticPlateParams:
    fluid: FluidParams = group(FluidParams)
    plate: PlateParams = group(PlateParams)
    tank_height: float = param(2.2, "m", "height of the tank's rigid lid (above the water)")
    t_end: float = param(
        0.05,
        "s",
        "end time (the plate's ringing decays in ~20 ms; a time mean needs several of the column's "
        "acoustic periods 4H/c0 = 0.16 s: use 1 s)",
    )
    mean_from: float = param(0.5, "-", "the time mean is taken over t >= mean_from x t_end")
    dt_f: float | None = param(None, "s", "fluid time step (auto: from the stability limits)")
    dt_s: float | None = param(None, "s", "solid time step (auto: from the stability limits)")
    scheme: SchemeKind = param(SchemeKind.MGC, "-", "coupling scheme", choices=SCHEMES)
    m: int | None = param(
        None,
        "-",
        "step ratio dt_f/dt_s (mgc, gc); auto: the smallest the two limits allow "
        "(the seed's setting is m = 20, optionally with dt_f = 5e-7)",
    )
    precision: Precision = param(Precision.FLOAT64, "-", "floating-point precision")
    snapshots: int = param(5, "-", "number of field snapshots written over the run")
    checkpoint_every: int = checkpoint_param()

"""Parameters of scene ``hydrostatic-plate``: the 2-D fluid (:class:`~jaxfsi.scenes.tank_2d.Fluid2DParams`
with this scene's defaults and the water depth), the plate, the run."""

from __future__ import annotations

import dataclasses

from ..params import Precision, SchemeKind, checkpoint_param, group, param
from ..tank_2d import Fluid2DParams, SlopeKind, WallStateKind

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
    # the seed's wall state and raw slopes: the deflection's validated time mean and ringing
    # were measured with them (the hydrostatic wall state moves the 20 ms mean by -1.3e-3)
    slopes: SlopeKind = param(SlopeKind.RAW, "-", "gradients behind the MUSCL slopes")
    wall_state: WallStateKind = param(WallStateKind.PARTICLE, "-", "left state of the wall Riemann problem")
    # no cap on the wall weight either: the tank's lid, 1.67 h above the surface row, takes
    # that row's free-surface deficit under the seed's weight (ratios up to 392), and the
    # validated figures were measured so; with the cap of 2 the 40 ms time mean of the
    # deflection moves from +1.1e-4 to -3.6e-4 of the FE value (docs/theory.md §1.12)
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
    t_end: float = param(0.05, "s", "end time (the plate's transient decays in ~20 ms)")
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

"""jaxfsi: differentiable SPH-ALE / finite-element fluid-structure interaction in JAX.

The package is organised by dependency order:

- :mod:`jaxfsi.fluid`     SPH-ALE fluid (Vila's Riemann-solver formulation), RK2 mid-point;
- :mod:`jaxfsi.solid`     explicit finite elements, explicit Newmark (beta = 0, gamma = 1/2);
- :mod:`jaxfsi.coupling`  interface operators, the Lagrange-multiplier solve and the
  coupling schemes (same-step, MGC, ...);
- :mod:`jaxfsi.scenes`    functions that build a model and its initial state;
- :mod:`jaxfsi.reference` exact and published solutions, independent of the solvers;
- :mod:`jaxfsi.io`        HDF5 output, plots, progress (host side only);
- :mod:`jaxfsi.sweep`     many runs of one structure as one batched, device-sharded program
  (with :mod:`jaxfsi.diff`, the runners and the command line: the top).

Precision follows the inputs: arrays built in float64 (with ``jax_enable_x64``) give a
float64 run, float32 inputs a float32 run. The library never changes ``jax.config``.
"""

__version__ = "0.1.0"


def __getattr__(name: str):
    """``jaxfsi.sweep`` (the module, callable as :func:`jaxfsi.sweep.run.sweep`), imported on
    first use so that ``import jaxfsi`` stays free of JAX."""
    if name == "sweep":
        import importlib

        return importlib.import_module(".sweep", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

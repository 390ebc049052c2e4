"""Tests run in float64 with strict dtype promotion off (the library follows input dtypes)."""

import dataclasses
import os
import tempfile

# one BLAS thread: the small dense solves of the tests are 10-90x slower with OpenBLAS's
# default thread pool on a shared 2-core machine (must be set before numpy loads BLAS)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
# one XLA compilation cache for the session, shared with the subprocesses (CLI, notebooks):
# the tests compile the same step programs many times over (fresh closures, same shapes)
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", tempfile.mkdtemp(prefix="jaxfsi-tests-xla-"))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "0")

import jax
import pytest

jax.config.update("jax_enable_x64", True)


@pytest.fixture
def small_params():
    """A cheap shock-1d configuration: 200 particles, 20 elements, to 2 ms."""
    from jaxfsi.scenes import shock_1d as sc

    p = sc.Shock1DParams()
    return dataclasses.replace(
        p,
        fluid=dataclasses.replace(p.fluid, particles=200),
        solid=dataclasses.replace(p.solid, elements=20),
        snapshots=4,
    )


def run_records(params, steps=None):
    """Build and run a shock-1d configuration; returns (records, model, scheme)."""
    from jaxfsi.scenes import shock_1d as sc
    from jaxfsi.scenes.registry import get
    from jaxfsi.simulate import simulate

    model, scheme, f0, s0 = sc.build(params)
    n = steps or get(sc.NAME).steps(params, scheme)
    out = simulate(model, scheme, f0, s0, n, progress=False)
    return out.records, model, scheme

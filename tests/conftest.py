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


#: the test files, longest first (their summed ``--durations`` on 2 cores: test_multistep
#: 373 s ... test_cells 37 s). ``-n 2 --dist loadfile`` hands whole files to the two workers
#: in collection order, so longest first leaves neither worker with a long file at the end
#: (longest-processing-time scheduling; measured: 962 / 964 s of tests per worker, wall time
#: 997 -> 981 s against xdist's default order by number of tests). Files not listed follow,
#: in their own order.
LONGEST_FIRST = (
    "test_multistep.py",
    "test_gradients_1d.py",
    "test_fluid_2d_runs.py",
    "test_dam_break_elastic_wall.py",
    "test_notebooks.py",
    "test_hydrostatic_plate.py",
    "test_shock_1d.py",
    "test_coupled_2d_io.py",
    "test_solid_2d.py",
    "test_scenes_2d_io.py",
    "test_io_run.py",
    "test_gradients_2d.py",
    "test_identify.py",
    "test_cells.py",
)


def pytest_configure(config):
    # keep the collection order below (xdist's loadfile otherwise sorts files by test count)
    if hasattr(config.option, "loadscopereorder"):
        config.option.loadscopereorder = False


def pytest_collection_modifyitems(config, items):
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: in-file order kept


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

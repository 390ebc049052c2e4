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


#: the scheduling units of ``-n 2 --dist loadgroup``: a test file is one group (its module
#: fixtures and the programs its tests compile stay in one worker), except the files in
#: :data:`SPLIT`, one group per parameter (the benchmarks' smoke runs, each in its own
#: process, and the notebooks: nothing to share, and together each is a long file), and the
#: groups :data:`JOINED` puts together. Their measured seconds on 2 cores
#: (``JAXFSI_TEST_PROFILE``, summed per group) order the groups longest first, so that neither
#: worker is left with a long group at the end (longest-processing-time scheduling). Measured
#: in one run of the whole suite (2026-12-25, a quiet night: 376 tests, 1,224 s of tests,
#: 10 min 24 s); the groups under 8 s are not listed and count :data:`UNLISTED_S` (a new
#: one: measure it).
GROUP_SECONDS = {
    "test_gradients_2d.py": 143,  # with notebook 04 (JOINED)
    "test_compile_once.py": 138,  # with the dam-break resolution smoke run (JOINED)
    "test_multistep.py": 101,
    "test_gradients_1d.py": 98,
    "test_fluid_2d_runs.py": 86,
    "test_hydrostatic_plate.py": 66,  # with the speed_vs_error_2d smoke run (JOINED)
    "test_padding.py": 57,
    "test_dam_break_elastic_wall.py": 53,
    "test_solid_2d.py": 41,
    "test_benchmarks_smoke.py[fluid_2d.py]": 31,
    "test_partition.py": 130,  # with the partition benchmark's smoke run and test_slabs.py (JOINED)
    "test_wall_cavity.py": 32,
    "test_still_water.py": 25,
    "test_benchmarks_smoke.py[gradients.py]": 24,
    "test_identify_starts.py": 23,
    "test_cells.py": 21,
    "test_shock_1d.py": 21,
    "test_io_run.py": 20,
    "test_sweep.py": 19,
    "test_notebooks.py[02_multistep.ipynb]": 17,
    "test_resume.py": 16,
    "test_notebooks.py[03_identify_1d.ipynb]": 13,
    "test_benchmarks_smoke.py[compile_times.py]": 12,
    "test_benchmarks_smoke.py[compiler_options.py]": 11,  # measured alone (10.7 s)
    "test_benchmarks_smoke.py[computed_once.py]": 15,  # measured alone with compiler_options (30.6 s)
    "test_benchmarks_smoke.py[coupled_profile.py]": 12,
    "test_identify.py": 12,
    "test_notebooks.py[06_sweep.ipynb]": 12,
    "test_benchmarks_smoke.py[speed_vs_error_1d.py]": 11,  # with the micro_steps smoke run (JOINED)
    "test_benchmarks_smoke.py[dam_break_elastic_wall.py]": 10,
    "test_scenes_2d_io.py": 8,
    "test_benchmarks_smoke.py[sweep_throughput.py]": 8,
}
UNLISTED_S = 5
#: files whose parametrized tests are scheduled one group per parameter set
SPLIT = ("test_benchmarks_smoke.py", "test_notebooks.py")
#: groups scheduled as one, because they compile the same programs in different processes:
#: one after the other in one worker, the second finds them in the session's cache (run at
#: the same time on the two workers, both would compile them)
JOINED = {
    "test_benchmarks_smoke.py[partition_2d.py]": "test_partition.py",
    "test_slabs.py": "test_partition.py",
    "test_benchmarks_smoke.py[speed_vs_error_2d.py]": "test_hydrostatic_plate.py",
    "test_benchmarks_smoke.py[dam_break_resolution.py]": "test_compile_once.py",
    "test_notebooks.py[04_identify_plate.ipynb]": "test_gradients_2d.py",
    "test_notebooks.py[02_multistep.ipynb]": "test_multistep.py",
    "test_benchmarks_smoke.py[micro_steps.py]": "test_benchmarks_smoke.py[speed_vs_error_1d.py]",
}


def _group(item) -> str:
    name = item.path.name
    if name in SPLIT and hasattr(item, "callspec"):
        name = f"{name}[{item.callspec.id}]"
    return JOINED.get(name, name)


def pytest_configure(config):
    # keep the collection order below (xdist otherwise sorts the groups by test count)
    if hasattr(config.option, "loadscopereorder"):
        config.option.loadscopereorder = False


@pytest.hookimpl(tryfirst=True)  # before xdist reads the groups
def pytest_collection_modifyitems(config, items):
    for item in items:
        item.add_marker(pytest.mark.xdist_group(_group(item)))
    # stable sort: the order inside a group is the file's
    items.sort(key=lambda item: -GROUP_SECONDS.get(_group(item), UNLISTED_S))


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


def run_on_forced_devices(code: str, devices: int = 4, timeout: float = 600) -> dict:
    """Run ``code`` in a child process that sees ``devices`` forced host devices and return the
    JSON of its ``RESULT {...}`` line (the child sets XLA_FLAGS before importing jax too)."""
    import json
    import subprocess
    import sys

    env = {**os.environ, "XLA_FLAGS": f"--xla_force_host_platform_device_count={devices}"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=timeout)
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("RESULT ")]
    assert out.returncode == 0 and line, out.stderr[-3000:]
    return json.loads(line[0][7:])


def run_records(params, steps=None):
    """Build and run a shock-1d configuration; returns (records, model, scheme)."""
    from jaxfsi.scenes import shock_1d as sc
    from jaxfsi.scenes.registry import get
    from jaxfsi.simulate import simulate

    model, scheme, f0, s0 = sc.build(params)
    n = steps or get(sc.NAME).steps(params, scheme)
    out = simulate(model, scheme, f0, s0, n, progress=False)
    return out.records, model, scheme


# --- optional per-test compile profile: JAXFSI_TEST_PROFILE=FILE appends one JSON line per
# test (its seconds, and the seconds and names of what it traced, lowered and compiled)
_PROFILE = os.environ.get("JAXFSI_TEST_PROFILE")
if _PROFILE:
    import json
    import time

    _events: dict = {"trace": 0.0, "lower": 0.0, "compile": 0.0, "names": [], "cache": []}
    _KEYS = {
        "/jax/core/compile/jaxpr_trace_duration": "trace",
        "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower",
        "/jax/core/compile/backend_compile_duration": "compile",
    }

    def _listen(event, duration, **kwargs):
        key = _KEYS.get(event)
        if key:
            _events[key] += duration
            if key == "compile":
                _events["names"].append((str(kwargs.get("fun_name", "?")), round(duration, 2)))

    jax.monitoring.register_event_duration_secs_listener(_listen)

    import logging

    class _CacheLog(logging.Handler):
        """The persistent cache's hits and misses, with each program's cache key: the same
        key missed in two tests is a program compiled twice."""

        def emit(self, record):
            msg = record.getMessage()
            miss = msg.startswith("PERSISTENT COMPILATION CACHE MISS")
            kind = "miss" if miss else "hit" if "cache hit" in msg else None
            if kind:
                _events["cache"].append((kind, str(record.args[0]), str(record.args[1])[-16:]))

    _compiler_log = logging.getLogger("jax._src.compiler")
    _compiler_log.setLevel(logging.DEBUG)
    _compiler_log.addHandler(_CacheLog(logging.DEBUG))

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_protocol(item, nextitem):
        _events.update(trace=0.0, lower=0.0, compile=0.0, names=[], cache=[])
        t0 = time.perf_counter()
        yield
        row = dict(test=item.nodeid, seconds=time.perf_counter() - t0, **_events)
        with open(_PROFILE, "a") as f:
            f.write(json.dumps(row) + "\n")

"""Shared helpers of the benchmark scripts (timing and JSON output)."""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

import jax

RESULTS = Path(__file__).resolve().parent / "results"


def environment() -> dict:
    return {
        "jax": jax.__version__,
        "backend": jax.default_backend(),
        "devices": [str(d) for d in jax.devices()],
        "python": platform.python_version(),
        "machine": platform.machine(),
        "processor": platform.processor(),
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
    }


def write(name: str, payload: dict) -> Path:
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps({"environment": environment(), **payload}, indent=2))
    print(f"wrote {path}")
    return path


def timed_run(params, repeats: int):
    """Build a shock-1d configuration, compile its whole run as one scan, run it ``repeats``
    times. Returns ``(scheme, steps, compile_s, run_times_s, records)``; the records hold the
    last run's StepRecord as NumPy arrays."""
    import numpy as np

    from jaxfsi.scenes import shock_1d as sc
    from jaxfsi.scenes.registry import get
    from jaxfsi.simulate import _compiled_chunk, records_to_numpy

    model, scheme, f0, s0 = sc.build(params)
    steps = get(sc.NAME).steps(params, scheme)
    aux = jax.jit(scheme.prepare)(model)
    st = jax.jit(scheme.init)(model, f0, s0)
    t0 = time.perf_counter()
    run = _compiled_chunk(model, scheme, aux, st, steps)
    compile_s = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        _, rec = run(model, scheme, aux, st)
        jax.block_until_ready(rec)
        times.append(time.perf_counter() - t0)
    recs = records_to_numpy(rec)
    assert np.all(np.isfinite(recs["u_interface"])), "the run produced non-finite values"
    return scheme, steps, compile_s, times, recs

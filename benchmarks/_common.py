"""Shared helpers of the benchmark scripts: the ``--smoke`` / ``--results`` options, timing
through the public host loop and JSON output.

Every script takes ``--smoke`` (tiny sizes, a few seconds: the test suite runs it, so a
benchmark that breaks fails the tests) and ``--results DIR`` (where its JSON and figures go;
by default ``benchmarks/results``, with ``--smoke`` a new temporary folder, never
``benchmarks/results``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import jax

RESULTS = Path(__file__).resolve().parent / "results"


def add_options(ap: argparse.ArgumentParser) -> None:
    """Add ``--smoke`` and ``--results`` to a script's parser."""
    ap.add_argument("--smoke", action="store_true", help="tiny sizes, a few seconds; results to a temporary folder")
    ap.add_argument(
        "--results",
        type=Path,
        default=None,
        help="folder for the JSON and figures (default benchmarks/results; with --smoke a new temporary folder)",
    )


def results_dir(args: argparse.Namespace) -> Path:
    """The folder a run writes to (created): ``--results``, else a temporary folder under
    ``--smoke``, else ``benchmarks/results``."""
    if args.results is not None:
        folder = Path(args.results)
    elif getattr(args, "smoke", False):
        folder = Path(tempfile.mkdtemp(prefix="jaxfsi-bench-smoke-"))
    else:
        folder = RESULTS
    folder.mkdir(parents=True, exist_ok=True)
    if getattr(args, "smoke", False) and folder.resolve() == RESULTS.resolve():
        raise SystemExit("--smoke never writes over benchmarks/results; give another --results folder")
    return folder


def environment() -> dict:
    return {
        "jax": jax.__version__,
        "backend": jax.default_backend(),
        "devices": [str(d) for d in jax.devices()],
        "python": platform.python_version(),
        "machine": platform.machine(),
        "processor": platform.processor(),
        "cpus": os.cpu_count(),
        # the machine's load when the run ended (1, 5, 15 min): timings on a busy machine are slower
        "load_average": list(os.getloadavg()),
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
    }


def write(name: str, payload: dict, folder: Path | None = None) -> Path:
    """Write ``{"environment": ..., **payload}`` to ``folder/name.json`` (default
    ``benchmarks/results``)."""
    folder = RESULTS if folder is None else Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.json"
    path.write_text(json.dumps({"environment": environment(), **payload}, indent=2))
    print(f"wrote {path}")
    return path


def timed_run(params, repeats: int):
    """Build a shock-1d configuration and run it whole (one chunk) ``repeats`` times through
    :func:`jaxfsi.simulate.simulate`. Returns ``(scheme, steps, compile_s, run_times_s,
    records)``: the first run's compile time, each run's wall time after compilation, the last
    run's records (NumPy arrays)."""
    return timed_runs([params], repeats)[0]


def timed_runs(params_list, repeats: int) -> list:
    """:func:`timed_run` for several shock-1d configurations, their repeats interleaved: round
    ``r`` runs every configuration once, so that a drift of the machine's speed during the
    benchmark (seen here: the same program 35 % slower ten minutes later) falls on every
    configuration alike instead of on whichever ran then. One tuple per configuration."""
    import numpy as np

    from jaxfsi.scenes import shock_1d as sc
    from jaxfsi.scenes.registry import get
    from jaxfsi.simulate import simulate

    built = []
    for params in params_list:
        model, scheme, f0, s0 = sc.build(params)
        built.append((model, scheme, f0, s0, get(sc.NAME).steps(params, scheme)))
    compile_s, times, last = [None] * len(built), [[] for _ in built], [None] * len(built)
    for r in range(max(1, repeats)):
        for k, (model, scheme, f0, s0, steps) in enumerate(built):
            out = simulate(model, scheme, f0, s0, steps, progress=False)
            compile_s[k] = out.compile_time_s if r == 0 else compile_s[k]
            times[k].append(out.wall_time_s)
            last[k] = out  # only the last run's records are kept
    result = []
    for (_, scheme, _, _, steps), c, t, out in zip(built, compile_s, times, last):
        recs = out.records
        assert np.all(np.isfinite(recs["u_interface"])), "the run produced non-finite values"
        result.append((scheme, steps, c, t, recs))
    return result

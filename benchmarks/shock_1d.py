"""Speed of shock-1d at the paper's resolution (1000 particles, 100 elements, 2 ms), float32
and float64, same-step and MGC (m = 1): compile time, median wall time per step of 3 runs
after compilation, particle-steps per second, and the error against the exact solution.

    python benchmarks/shock_1d.py [--repeats 3]

Writes benchmarks/results/shock_1d.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from _common import write  # noqa: E402
from jaxfsi.scenes import shock_1d as sc  # noqa: E402
from jaxfsi.scenes.registry import get  # noqa: E402
from jaxfsi.simulate import _compiled_chunk  # noqa: E402


def bench(p: sc.Shock1DParams, repeats: int) -> dict:
    scene = get(sc.NAME)
    model, scheme, f0, s0 = sc.build(p)
    steps = scene.steps(p, scheme)
    aux = jax.jit(scheme.prepare)(model)
    st = jax.jit(scheme.init)(model, f0, s0)
    t0 = time.perf_counter()
    run = _compiled_chunk(model, scheme, aux, st, steps)
    compile_s = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out, rec = run(model, scheme, aux, st)
        jax.block_until_ready(rec)
        times.append(time.perf_counter() - t0)
    r = {k: np.asarray(getattr(rec, k)) for k in ("t", "p_interface", "v_interface", "u_interface")}
    series = sc.monitors(r)
    errs = sc.errors(p, series, sc.reference_series(p, r["t"]))
    med = statistics.median(times)
    return {
        "scheme": scheme.name, "m": scheme.m, "precision": p.precision.value, "particles": p.fluid.particles,
        "elements": p.solid.elements, "steps": steps, "dt_f": float(scheme.dt_f), "compile_time_s": compile_s,
        "run_times_s": times, "median_run_s": med, "time_per_step_us": med / steps * 1e6,
        "particle_steps_per_s": p.fluid.particles * steps / med, "errors": errs,
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    rows = []
    for prec in (sc.Precision.FLOAT64, sc.Precision.FLOAT32):
        for scheme, m in ((sc.SchemeKind.SAME_STEP, None), (sc.SchemeKind.MGC, 1)):
            p = dataclasses.replace(sc.Shock1DParams(snapshots=0), precision=prec, scheme=scheme, m=m)
            row = bench(p, args.repeats)
            rows.append(row)
            print(f"{row['precision']} {row['scheme']:9s} compile {row['compile_time_s']:.2f} s, "
                  f"{row['time_per_step_us']:.0f} us/step, {row['particle_steps_per_s']:.3g} particle-steps/s, "
                  f"u err {100 * row['errors']['displacement_l2']:.3f} %, p err {100 * row['errors']['pressure_l1']:.3f} %")
    write("shock_1d", {"runs": rows})


if __name__ == "__main__":
    main()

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

import jax

jax.config.update("jax_enable_x64", True)


from _common import timed_run, write  # noqa: E402

from jaxfsi.scenes import shock_1d as sc  # noqa: E402


def bench(p: sc.Shock1DParams, repeats: int) -> dict:
    scheme, steps, compile_s, times, r = timed_run(p, repeats)
    series = sc.monitors(r)
    errs = sc.errors(p, series, sc.reference_series(p, r["t"]))
    med = statistics.median(times)
    return {
        "scheme": scheme.name,
        "m": scheme.m,
        "precision": p.precision.value,
        "particles": p.fluid.particles,
        "elements": p.solid.elements,
        "steps": steps,
        "dt_f": float(scheme.dt_f),
        "compile_time_s": compile_s,
        "run_times_s": times,
        "median_run_s": med,
        "time_per_step_us": med / steps * 1e6,
        "particle_steps_per_s": p.fluid.particles * steps / med,
        "errors": errs,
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
            print(
                f"{row['precision']} {row['scheme']:9s} compile {row['compile_time_s']:.2f} s, "
                f"{row['time_per_step_us']:.0f} us/step, {row['particle_steps_per_s']:.3g} particle-steps/s, "
                f"u err {100 * row['errors']['displacement_l2']:.3f} %, "
                f"p err {100 * row['errors']['pressure_l1']:.3f} %"
            )
    write("shock_1d", {"runs": rows})


if __name__ == "__main__":
    main()

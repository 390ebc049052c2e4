"""Speed of shock-1d at the paper's resolution (1000 particles, 100 elements, 2 ms), float32
and float64, same-step and MGC (m = 1): compile time, median wall time per step of 3 runs
after compilation, particle-steps per second, and the error against the exact solution.

    python benchmarks/shock_1d.py [--repeats 3] [--smoke] [--results DIR]

Writes benchmarks/results/shock_1d.json (``--smoke``: 200 particles, 20 elements, 0.2 ms,
one run each but float32 MGC, to a temporary folder; the size of the tests' runs, so that in
the test session the compiled programs come from the compilation cache).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics

import jax

jax.config.update("jax_enable_x64", True)


from _common import add_options, results_dir, timed_run, write  # noqa: E402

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


def smoke_params() -> sc.Shock1DParams:
    """The ``--smoke`` size: 200 particles, 20 elements, 0.2 ms."""
    p = sc.Shock1DParams(snapshots=0, t_end=2e-4)
    return dataclasses.replace(
        p, fluid=dataclasses.replace(p.fluid, particles=200), solid=dataclasses.replace(p.solid, elements=20)
    )


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    add_options(ap)
    args = ap.parse_args(argv)
    folder = results_dir(args)
    base = smoke_params() if args.smoke else sc.Shock1DParams(snapshots=0)
    repeats = 1 if args.smoke else args.repeats
    rows = []
    for prec in (sc.Precision.FLOAT64, sc.Precision.FLOAT32):
        for scheme, m in ((sc.SchemeKind.SAME_STEP, None), (sc.SchemeKind.MGC, 1)):
            if args.smoke and prec is sc.Precision.FLOAT32 and scheme is sc.SchemeKind.MGC:
                continue
            p = dataclasses.replace(base, precision=prec, scheme=scheme, m=m)
            row = bench(p, repeats)
            rows.append(row)
            print(
                f"{row['precision']} {row['scheme']:9s} compile {row['compile_time_s']:.2f} s, "
                f"{row['time_per_step_us']:.0f} us/step, {row['particle_steps_per_s']:.3g} particle-steps/s, "
                f"u err {100 * row['errors']['displacement_l2']:.3f} %, "
                f"p err {100 * row['errors']['pressure_l1']:.3f} %"
            )
    write("shock_1d", {"smoke": args.smoke, "runs": rows}, folder)


if __name__ == "__main__":
    main()

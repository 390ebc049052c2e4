"""The facet relation's shared intermediates computed once (``jaxfsi.fluid.vec.computed_once``)
against recomputed in each consumer, per program, in one process (docs/compilation.md).

Each case's program is lowered twice: as the library has it (``run_time_one``, the divisor XLA
cannot fold) and with a constant divisor of 1 (folded away: every consumer recomputes, the code
before the change). The two are compiled ``--repeats`` times, alternating; stepping is the
median of ``--calls`` alternating calls; the outputs are compared bitwise; the fusion
instructions of each compiled program are counted. Cases as in ``compiler_options.py``: each
default scene's chunk and the plate's differentiated run.

    python benchmarks/computed_once.py [--repeats 6] [--calls 9]
    python benchmarks/computed_once.py --smoke [--results DIR]   # shock-1d, tiny, one round

Writes benchmarks/results/computed_once.json.
"""

from __future__ import annotations

import argparse

import jax

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_enable_compilation_cache", False)

import jax.numpy as jnp  # noqa: E402
from _common import add_options, results_dir, write  # noqa: E402
from compiler_options import SCENES, SMOKE, chunk_program, compare_programs, plate_jvp_program  # noqa: E402

from jaxfsi.fluid import rates  # noqa: E402

VARIANTS = ("computed_once", "recomputed")


def lowered_both(build) -> dict:
    """``build()`` -> (lowered, args), once with the library's run-time one and once with a
    constant one (the traces cleared between, so the second is traced anew)."""
    run_time_one = rates.run_time_one
    out = {}
    try:
        for variant in VARIANTS:
            rates.run_time_one = run_time_one if variant == "computed_once" else (lambda x: jnp.ones((), x.dtype))
            jax.clear_caches()
            lowered, args = build()
            out[variant] = (lowered, args, {})
    finally:
        rates.run_time_one = run_time_one
        jax.clear_caches()
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=6, help="compiles per variant and case")
    ap.add_argument("--calls", type=int, default=9, help="timed calls per variant and case")
    ap.add_argument("--no-jvp", action="store_true", help="leave out the plate's differentiated run")
    add_options(ap)
    args = ap.parse_args(argv)
    scenes = SMOKE if args.smoke else SCENES
    if args.smoke:
        args.repeats, args.calls, args.no_jvp = 1, 2, True
    builds = {name: (lambda name=name, o=overrides: chunk_program(name, o)) for name, overrides in scenes.items()}
    if not args.no_jvp:
        builds["hydrostatic-plate jvp"] = plate_jvp_program
    cases = {}
    for case, build in builds.items():
        cases[case] = rows = compare_programs(lowered_both(build), args.repeats, args.calls)
        for v, row in rows.items():
            print(
                f"{case:24s} {v:14s} fusion instructions {row['fusion_instructions']:6d}  compile "
                f"{row['compile_median_s']:6.2f} s ({row['compile_ratio']:.2f}x)  call "
                f"{1e3 * row['call_median_s']:8.2f} ms ({row['call_ratio']:.2f}x)  bitwise {row['bitwise']}",
                flush=True,
            )
    write(
        "computed_once",
        {"smoke": args.smoke, "repeats": args.repeats, "calls": args.calls, "cases": cases},
        results_dir(args),
    )


if __name__ == "__main__":
    main()

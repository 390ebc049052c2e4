"""XLA compiler options against compile time, stepping time and results, per program, in one
process (docs/compilation.md).

Each case's program is lowered once and compiled ``--repeats`` times per option, the
options alternating (the order reversed every round), so that the machine's drift (up to
40 % within minutes on a shared 2-core machine, compile and stepping together) falls on
every option alike; the persistent compilation cache is off. Stepping: the median of
``--calls`` alternating calls of the compiled programs. Results: every output leaf compared
with the default options' (``bitwise`` True where all are equal).

Cases: the chunk program of each default scene (captured from ``run_scene``, the host
loop's program) and the hydrostatic plate's differentiated run (``jax.jvp`` of the mean
mid-span deflection of a ``ParametricRun``: dx = 0.1 m, Q9 10 x 1, MGC m = 50, 40 steps).

    python benchmarks/compiler_options.py [--repeats 3] [--calls 12]
    python benchmarks/compiler_options.py --smoke [--results DIR]   # shock-1d, tiny, one round

Writes benchmarks/results/compiler_options.json.
"""

from __future__ import annotations

import argparse
import statistics
import time

import jax

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_enable_compilation_cache", False)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from _common import add_options, results_dir, write  # noqa: E402

from jaxfsi import simulate as sim  # noqa: E402
from jaxfsi.profiling import fusion_instructions  # noqa: E402
from jaxfsi.runner import run_scene  # noqa: E402
from jaxfsi.scenes.params import unflatten  # noqa: E402
from jaxfsi.scenes.registry import get  # noqa: E402

#: the compared options (the default first: the reference of the results)
OPTIONS = {
    "default": {},
    "disable_expensive_passes": {"xla_llvm_disable_expensive_passes": True},
    "optimization_level_1": {"xla_backend_optimization_level": 1},
}
#: per scene: overrides that keep the default structure and stop early
SCENES = {
    "shock-1d": {"t_end": 2e-4},
    "dam-break": {"t_end": 0.01},
    "dam-break-elastic-wall": {"t_end": 0.005},
    "hydrostatic-plate": {"t_end": 0.002},
}
SMOKE = {"shock-1d": {"t_end": 1e-4, "fluid.particles": 100, "solid.elements": 10}}


def chunk_program(name: str, overrides: dict):
    """The ``Lowered`` chunk program of ``run_scene(name)`` and its positional arguments."""
    captured = {}
    originals = {nm: getattr(sim, nm) for nm in ("_coupled_chunk", "_flow_chunk")}

    def spy(fn):
        def call(*args, **kw):
            captured.setdefault("program", (fn.lower(*args, **kw), args))
            return fn(*args, **kw)

        return call

    try:
        for nm, fn in originals.items():
            setattr(sim, nm, spy(fn))
        run_scene(name, unflatten(get(name).params, overrides), None, progress=False, plots=False)
    finally:
        for nm, fn in originals.items():
            setattr(sim, nm, fn)
    return captured["program"]


def plate_jvp_program():
    """The plate's differentiated run (module doc) lowered, and its argument."""
    from jaxfsi.diff import NoCheckpoint, ParametricRun
    from jaxfsi.scenes import hydrostatic_plate as hp

    p = hp.HydrostaticPlateParams(fluid=hp.FluidParams(dx=0.1), plate=hp.PlateParams(nx=10, ny=1), snapshots=0, m=50)
    run = ParametricRun(hp.NAME, p, ("plate.E",), steps=40, checkpoint=NoCheckpoint())
    v = run.initial_values()

    def J(v):
        return jnp.mean(run.series(v)["midspan_deflection"])

    f = jax.jit(lambda v: jax.jvp(J, (v,), ({"plate.E": jnp.ones_like(v["plate.E"])},)))
    return f.lower(v), (v,)


def compare(lowered, args, options: dict, repeats: int, calls: int) -> dict:
    """Compile ``lowered`` with every option (module doc); per option the compile times (s),
    the median step call (s) and whether the outputs equal the default options' bitwise."""
    return compare_programs({o: (lowered, args, opts) for o, opts in options.items()}, repeats, calls)


def compare_programs(variants: dict, repeats: int, calls: int) -> dict:
    """Per variant ``name -> (lowered, args, options)``: ``repeats`` compiles, the variants
    alternating (the order reversed every round), then ``calls`` alternating calls. Per
    variant: the compile times (s), the median call (s), their ratios to the first variant's,
    whether the outputs equal the first variant's bitwise, and the compiled program's fusion
    instructions (:func:`jaxfsi.profiling.fusion_instructions`)."""
    compile_s = {v: [] for v in variants}
    programs = {}
    for r in range(repeats):
        order = list(variants) if r % 2 == 0 else list(variants)[::-1]
        for v in order:
            lowered, _, options = variants[v]
            # an option that changes nothing in the code, different per round: a new compile,
            # not the in-memory executable of the round before
            opts = {**options, "xla_dump_max_hlo_modules": -2 - r}
            t = time.perf_counter()
            programs[v] = lowered.compile(opts)
            compile_s[v].append(time.perf_counter() - t)
    outputs = {v: [np.asarray(a) for a in jax.tree.leaves(c(*variants[v][1]))] for v, c in programs.items()}
    call_s = {v: [] for v in variants}
    for _ in range(calls):
        for v, c in programs.items():
            t = time.perf_counter()
            jax.block_until_ready(c(*variants[v][1]))
            call_s[v].append(time.perf_counter() - t)
    first = next(iter(variants))
    rows = {}
    for v in variants:
        same = all(np.array_equal(a, b, equal_nan=True) for a, b in zip(outputs[first], outputs[v], strict=True))
        rows[v] = {
            "compile_s": compile_s[v],
            "compile_median_s": statistics.median(compile_s[v]),
            "call_median_s": statistics.median(call_s[v]),
            "bitwise": same,
            "fusion_instructions": fusion_instructions(programs[v].as_text()),
        }
    base = rows[first]
    for row in rows.values():
        row["compile_ratio"] = row["compile_median_s"] / base["compile_median_s"]
        row["call_ratio"] = row["call_median_s"] / base["call_median_s"]
    return rows


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3, help="compiles per option and case")
    ap.add_argument("--calls", type=int, default=12, help="timed calls per option and case")
    ap.add_argument("--no-jvp", action="store_true", help="leave out the plate's differentiated run")
    add_options(ap)
    args = ap.parse_args(argv)
    scenes = SMOKE if args.smoke else SCENES
    options = OPTIONS
    if args.smoke:  # one compile of two options: the comparison runs, nothing is measured
        args.repeats, args.calls, args.no_jvp = 1, 2, True
        options = dict(list(OPTIONS.items())[:2])
    cases = {}
    for name, overrides in scenes.items():
        cases[name] = compare(*chunk_program(name, overrides), options, args.repeats, args.calls)
    if not args.no_jvp:
        cases["hydrostatic-plate jvp"] = compare(*plate_jvp_program(), options, args.repeats, args.calls)
    for case, rows in cases.items():
        for o, row in rows.items():
            print(
                f"{case:24s} {o:26s} compile {row['compile_median_s']:6.2f} s ({row['compile_ratio']:.2f}x)  "
                f"call {1e3 * row['call_median_s']:8.2f} ms ({row['call_ratio']:.2f}x)  bitwise {row['bitwise']}",
                flush=True,
            )
    payload = {"smoke": args.smoke, "repeats": args.repeats, "calls": args.calls, "options": options, "cases": cases}
    write("compiler_options", payload, results_dir(args))


if __name__ == "__main__":
    main()

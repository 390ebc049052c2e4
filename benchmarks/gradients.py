"""Cost of gradients through a coupled run: forward, forward + backward (reverse mode,
checkpointed chunks) and forward mode, with compile time apart and peak memory.

    python benchmarks/gradients.py [--case 1d] [--steps 100000] [--repeats 3]
    python benchmarks/gradients.py --case 2d-plate        # 100 macro steps, merged into the JSON
    python benchmarks/gradients.py --smoke [--results DIR]   # 20 steps, one run, no memory table, one process

Each measurement runs in its own subprocess so that its peak resident memory (``ru_maxrss``)
is its own; the compiled program's XLA temporary buffers are reported too, and, compiled
but not run, the reverse-mode buffers of a plain scan against checkpointed chunks at a few
run lengths (the O(steps) against O(sqrt(steps)) growth). Times: median of ``--repeats``
runs after compilation. Writes benchmarks/results/gradients.json: the 1-D case at the top
level, the 2-D case under the key ``"2d-plate"``; running one case keeps the other's entries.

Cases are functions in CASES returning ``(ParametricRun, objective)``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import subprocess
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

from _common import add_options, results_dir, write  # noqa: E402

NAMES = ("solid.E", "fluid.c0", "load.p0")
NAMES_2D = ("plate.E", "plate.rho", "fluid.c0")
#: the 2-D case's size: fluid lattice spacing (m), plate mesh, MGC step ratio
DX_2D, PLATE_MESH_2D, M_2D = 0.1, (10, 1), 50
#: default number of steps of each case
DEFAULT_STEPS = {"1d": 100_000, "2d-plate": 100}
#: default run lengths of the compile-only memory table (the 2-D reverse-mode compile is minutes)
DEFAULT_SCALING = {"1d": "1000,10000,100000", "2d-plate": ""}


def case_1d(steps: int):
    """shock-1d at 100 particles / 10 elements, same-step (dt = 5 us, fluid-limited), MUSCL
    fluxes; the objective is the time mean of the interface displacement (m)."""
    import jax.numpy as jnp

    from jaxfsi.diff import ParametricRun
    from jaxfsi.scenes import shock_1d as sc

    p = sc.Shock1DParams(snapshots=0)
    p = dataclasses.replace(
        p, fluid=dataclasses.replace(p.fluid, particles=100), solid=dataclasses.replace(p.solid, elements=10)
    )
    dt = float(sc.scheme(p).dt_macro)
    p = dataclasses.replace(p, t_end=steps * dt)
    run = ParametricRun("shock-1d", p, NAMES, steps=steps)

    def objective(run):
        def J(v):
            return jnp.mean(run.series(v)["interface_displacement"])

        return J

    return run, objective


def case_2d_plate(steps: int):
    """hydrostatic-plate at dx = 0.1 m (200 particles) on a Q9 10 x 1 plate, MGC with m = 50
    (dt_s = 0.9 x the solid limit, dt_f = 50 dt_s = 0.146 ms), MUSCL fluxes; the objective is
    the time mean of the mid-span deflection (m)."""
    import jax.numpy as jnp

    from jaxfsi.diff import ParametricRun
    from jaxfsi.scenes import hydrostatic_plate as hp

    nx, ny = PLATE_MESH_2D
    p = hp.HydrostaticPlateParams(fluid=hp.FluidParams(dx=DX_2D), plate=hp.PlateParams(nx=nx, ny=ny), m=M_2D)
    dt = float(hp.scheme(p).dt_macro)
    p = dataclasses.replace(p, t_end=steps * dt, snapshots=0)
    run = ParametricRun(hp.NAME, p, NAMES_2D, steps=steps)

    def objective(run):
        def J(v):
            return jnp.mean(run.series(v)["midspan_deflection"])

        return J

    return run, objective


CASES = {"1d": case_1d, "2d-plate": case_2d_plate}


def _measure(case: str, steps: int, mode: str, repeats: int, chunk: int | None, per_step: bool = True) -> dict:
    """One measurement in this process: compile, then ``repeats`` timed runs."""
    import resource

    from jaxfsi.diff import Chunked, NoCheckpoint

    run, objective = CASES[case](steps)
    ck = NoCheckpoint() if chunk == 0 else Chunked(chunk=chunk, per_step=per_step)
    run = dataclasses.replace(run, checkpoint=ck)
    J = objective(run)
    v = run.initial_values()
    if mode == "forward":
        fn = J
    elif mode == "reverse":
        fn = jax.value_and_grad(J)
    elif mode == "forward-mode":
        fn = jax.jacfwd(J)  # all parameters at once: one tangent per parameter
    else:
        raise ValueError(mode)
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    t0 = time.perf_counter()
    compiled = jax.jit(fn).lower(v).compile()
    compile_s = time.perf_counter() - t0
    mem = compiled.memory_analysis()
    out = {"mode": mode, "steps": steps, "chunk": ck.chunk_for(steps) if chunk != 0 else None, "compile_s": compile_s}
    out["per_step_checkpoint"] = bool(chunk != 0 and per_step)
    out["xla_temp_MB"] = mem.temp_size_in_bytes / 2**20 if mem is not None else None
    if repeats == 0:  # compile only
        return out
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        value = jax.block_until_ready(compiled(v))
        times.append(time.perf_counter() - t0)
    out.update(
        run_times_s=times,
        median_s=statistics.median(times),
        rss_before_compile_MB=rss0,
        peak_rss_MB=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        value=jax.tree.map(float, value),
    )
    return out


def _subprocess(
    case: str, steps: int, mode: str, repeats: int, chunk: int | None, per_step: bool = True, inline: bool = False
) -> dict:
    """One measurement in its own process (its peak memory is its own); ``inline``: in this
    process instead (the smoke mode: no process start-up, the forward trace shared)."""
    if inline:
        return _measure(case, steps, mode, repeats, chunk, per_step)
    cmd = [sys.executable, __file__, "--worker", mode, "--case", case, "--steps", str(steps), "--repeats", str(repeats)]
    if chunk is not None:
        cmd += ["--chunk", str(chunk)]
    if not per_step:
        cmd += ["--no-per-step"]
    res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise RuntimeError(f"{mode} failed:\n{res.stderr[-3000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--case", default="1d", choices=sorted(CASES))
    ap.add_argument("--steps", type=int, default=None, help="default: 100000 (1d), 100 (2d-plate)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--chunk", type=int, default=None, help="chunk length (default ceil(sqrt(steps)); 0: no chunks)")
    ap.add_argument(
        "--scaling", default=None, help="run lengths of the compile-only memory table (1d: 1000,10000,100000)"
    )
    ap.add_argument("--no-per-step", action="store_true", help="chunks without a checkpoint on each step")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    add_options(ap)
    args = ap.parse_args(argv)
    if args.smoke:  # a short run of every mode, no compile-only memory table
        args.steps = 20 if args.steps is None else args.steps
        args.repeats, args.scaling = 1, ""
    args.steps = DEFAULT_STEPS[args.case] if args.steps is None else args.steps
    args.scaling = DEFAULT_SCALING[args.case] if args.scaling is None else args.scaling
    if args.worker:
        print(json.dumps(_measure(args.case, args.steps, args.worker, args.repeats, args.chunk, not args.no_per_step)))
        return
    fwd = _subprocess(args.case, args.steps, "forward", args.repeats, args.chunk, inline=args.smoke)
    print(
        f"forward        : compile {fwd['compile_s']:.1f} s, median {fwd['median_s']:.2f} s, "
        f"peak RSS {fwd['peak_rss_MB']:.0f} MB, XLA temp {fwd['xla_temp_MB']:.1f} MB"
    )
    rev = _subprocess(args.case, args.steps, "reverse", args.repeats, args.chunk, inline=args.smoke)
    print(
        f"fwd + backward : compile {rev['compile_s']:.1f} s, median {rev['median_s']:.2f} s "
        f"({rev['median_s'] / fwd['median_s']:.2f}x forward), peak RSS {rev['peak_rss_MB']:.0f} MB, "
        f"XLA temp {rev['xla_temp_MB']:.1f} MB, chunk {rev['chunk']}"
    )
    fm = _subprocess(args.case, args.steps, "forward-mode", args.repeats, args.chunk, inline=args.smoke)
    names = NAMES if args.case == "1d" else NAMES_2D
    print(
        f"forward mode   : compile {fm['compile_s']:.1f} s, median {fm['median_s']:.2f} s "
        f"({fm['median_s'] / fwd['median_s']:.2f}x forward, {len(names)} tangents), peak RSS "
        f"{fm['peak_rss_MB']:.0f} MB"
    )
    scaling = []
    for n in (int(s) for s in args.scaling.split(",") if s):
        for chunk in (0, None):
            row = _subprocess(args.case, n, "reverse", 0, chunk)
            scaling.append(row)
            print(
                f"reverse, {n:7d} steps, {'plain scan' if chunk == 0 else 'chunked'}: XLA temp "
                f"{row['xla_temp_MB']:.1f} MB"
            )
    payload = {
        "smoke": args.smoke,
        "case": args.case,
        "description": CASES[args.case].__doc__,
        "parameters": list(names),
        "forward": fwd,
        "reverse": rev,
        "forward_mode": fm,
        "ratio_reverse_to_forward": rev["median_s"] / fwd["median_s"],
        "ratio_forward_mode_to_forward": fm["median_s"] / fwd["median_s"],
        "memory_scaling_compile_only": scaling,
    }
    if args.case != "1d":  # reverse mode against forward mode: the same derivatives
        g_rev, g_fm = rev["value"][1], fm["value"]
        payload["reverse_vs_forward_mode_rel"] = {n: abs(g_rev[n] - g_fm[n]) / abs(g_fm[n]) for n in names}
    _merge(args.case, payload, results_dir(args))


def _merge(case: str, payload: dict, folder) -> None:
    """Write ``payload`` into ``folder/gradients.json``: the 1-D case at the top level, another
    case under its name (with its own environment), keeping what the other cases wrote."""
    from _common import environment

    path = folder / "gradients.json"
    old = json.loads(path.read_text()) if path.exists() else {}
    others = {k: v for k, v in old.items() if k in CASES and k != "1d"}
    if case == "1d":
        write("gradients", {**payload, **others}, folder)
    else:
        top = {k: v for k, v in old.items() if k not in CASES and k != "environment"}
        write(
            "gradients",
            {
                "environment": old.get("environment", environment()),
                **top,
                **others,
                case: {"environment": environment(), **payload},
            },
            folder,
        )


if __name__ == "__main__":
    main()

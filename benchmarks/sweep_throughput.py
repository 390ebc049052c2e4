"""Sweep throughput: members run per second against the batch size (``jaxfsi.sweep``: the
members vmapped in one compiled program, the batch over every visible device), against
serial runs of the same members one after the other.

    python benchmarks/sweep_throughput.py [--batches 1,2,4,8,16] [--repeats 3]
    python benchmarks/sweep_throughput.py --smoke [--results DIR]   # tiny run, one batch size

shock-1d (same-step) with the bar's E varied over [3e10, 1.2e11] Pa (log-spaced), the
members sharing one time step. For each batch size: the first sweep's compile time (s,
compiling only), then the median over ``--repeats`` sweeps of the stepping time (compile
excluded: every later sweep of that size compiles nothing), and ``runs_per_s`` = batch /
median. ``serial``: one member at a time through :func:`jaxfsi.simulate.simulate` (one
compile, the same program for every member). Writes benchmarks/results/sweep_throughput.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import jax

jax.config.update("jax_enable_x64", True)

from _common import add_options, results_dir, write  # noqa: E402

E_RANGE = (3e10, 1.2e11)


def config(particles: int, elements: int, t_end: float):
    from jaxfsi.scenes import shock_1d as sc

    p = sc.Shock1DParams(snapshots=0, t_end=t_end)
    return dataclasses.replace(
        p,
        fluid=dataclasses.replace(p.fluid, particles=particles),
        solid=dataclasses.replace(p.solid, elements=elements),
    )


def serial(params, values, repeats: int) -> dict:
    """Each member's own run, one after the other (the first member's compile apart)."""
    import numpy as np

    from jaxfsi.scenes import shock_1d as sc
    from jaxfsi.scenes.params import override
    from jaxfsi.scenes.registry import get
    from jaxfsi.simulate import simulate

    members = [override(params, "solid.E", repr(float(e))) for e in values]
    compile_s, walls = None, []
    for _ in range(repeats):
        total = 0.0
        for p in members:
            model, scheme, f0, s0 = sc.build(p)
            out = simulate(model, scheme, f0, s0, get(sc.NAME).steps(p, scheme), progress=False)
            assert np.all(np.isfinite(out.records["u_interface"]))
            compile_s = out.compile_time_s if compile_s is None else compile_s
            total += out.wall_time_s
        walls.append(total)
    med = statistics.median(walls)
    return {
        "members": len(members),
        "compile_s": compile_s,
        "wall_s": walls,
        "median_s": med,
        "runs_per_s": len(members) / med,
    }


def batched(params, b: int, repeats: int) -> dict:
    import numpy as np

    import jaxfsi
    from jaxfsi.sweep import Range

    axes = [Range("solid.E", *E_RANGE, b, log=True)]
    t0 = time.perf_counter()
    first = jaxfsi.sweep("shock-1d", params, axes)
    first_total = time.perf_counter() - t0
    walls, compiles = [], []
    for _ in range(repeats):
        res = jaxfsi.sweep("shock-1d", params, axes)
        assert np.all(np.isfinite(res.series["interface_displacement"]))
        walls.append(res.wall_time_s)
        compiles.append(res.compile_time_s)
    med = statistics.median(walls)
    return {
        "batch": b,
        "padded_batch": first.padded_batch,
        "devices": len(first.devices),
        "steps": first.steps,
        "compile_s": first.compile_time_s,
        "first_sweep_total_s": first_total,
        "later_compile_s": max(compiles),
        "wall_s": walls,
        "median_s": med,
        "runs_per_s": b / med,
        "member_steps_per_s": b * first.steps / med,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--batches", default="1,2,4,8,16", help="batch sizes, comma-separated")
    ap.add_argument("--repeats", type=int, default=3, help="timed sweeps per batch size (after the first)")
    add_options(ap)
    args = ap.parse_args()
    if args.smoke:
        particles, elements, t_end, batches, repeats = 100, 10, 2e-4, [2], 1
    else:
        particles, elements, t_end = 200, 20, 1e-3
        batches, repeats = [int(b) for b in args.batches.split(",")], args.repeats
    if repeats < 1 or not batches or min(batches) < 1:
        raise SystemExit("--repeats and every batch size must be >= 1")
    params = config(particles, elements, t_end)
    sizes = {}
    for b in batches:
        sizes[str(b)] = r = batched(params, b, repeats)
        print(f"batch {b:3d}: compile {r['compile_s']:.2f} s, {r['runs_per_s']:.3f} runs/s ({r['median_s']:.3f} s)")
    import numpy as np

    base = serial(params, np.geomspace(*E_RANGE, max(batches)), repeats)
    print(f"serial {base['members']} members: {base['runs_per_s']:.3f} runs/s (compile {base['compile_s']:.2f} s)")
    for r in sizes.values():
        r["speedup_vs_serial"] = r["runs_per_s"] / base["runs_per_s"]
    payload = {
        "smoke": bool(args.smoke),
        "scene": "shock-1d",
        "config": {"particles": particles, "elements": elements, "t_end_s": t_end, "scheme": "same-step"},
        "varied": {"solid.E": list(E_RANGE), "spacing": "log"},
        "repeats": repeats,
        "devices": [str(d) for d in jax.devices()],
        "sizes": sizes,
        "serial": base,
    }
    write("sweep_throughput", payload, results_dir(args))


if __name__ == "__main__":
    main()

"""The seed's own shock-1d run (§4.1): dt_s = 1e-6 s, dt_f = 1e-9 s (fluid finer, m = 1000)
against both sides at 1e-9 s, 1000 particles, 100 elements, to 2 ms, float64.

    python benchmarks/seed_m1000.py [--t-end 2e-3] [--smoke] [--results DIR]

Two million fluid steps per run (about 20 minutes each on a 2-core CPU). Writes
benchmarks/results/seed_m1000.json: errors of both against the exact solution, their
difference, wall times, and the energy audit. ``--smoke``: 200 particles, 20 elements,
dt_f = 2.5e-7 s (m = 4), to 0.1 ms, to a temporary folder.
"""

from __future__ import annotations

import argparse
import dataclasses

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
from _common import add_options, results_dir, write  # noqa: E402

from jaxfsi.scenes import shock_1d as sc  # noqa: E402
from jaxfsi.scenes.registry import get  # noqa: E402
from jaxfsi.simulate import simulate  # noqa: E402


def run(p, progress=True):
    model, scheme, f0, s0 = sc.build(p)
    steps = get(sc.NAME).steps(p, scheme)
    chunk = 1000 if scheme.m == 1 else 50
    out = simulate(model, scheme, f0, s0, steps, chunk=chunk, label=scheme.name, progress=progress)
    return out, scheme


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--t-end", type=float, default=2e-3)
    add_options(ap)
    args = ap.parse_args(argv)
    folder = results_dir(args)
    base = sc.Shock1DParams(snapshots=0, t_end=args.t_end)
    dt_f = 1e-9
    if args.smoke:
        args.t_end, dt_f = 1e-4, 2.5e-7
        base = dataclasses.replace(
            base,
            t_end=args.t_end,
            fluid=dataclasses.replace(base.fluid, particles=200),
            solid=dataclasses.replace(base.solid, elements=20),
        )
    m = round(1e-6 / dt_f)
    sub = dataclasses.replace(base, scheme=sc.SchemeKind.FLUID_SUBCYCLE, dt_s=1e-6, dt_f=dt_f)
    same = dataclasses.replace(base, scheme=sc.SchemeKind.SAME_STEP, dt_s=dt_f, dt_f=dt_f)
    res = {}
    for label, p in ((f"fluid-subcycle m={m}", sub), (f"same-step {dt_f:g}".replace("e-0", "e-"), same)):
        out, scheme = run(p, progress=not args.smoke)
        r = out.records
        t = r["t"]
        ref = sc.reference_series(p, t)
        errs = sc.errors(p, sc.monitors(r), ref)
        e = r["fluid_kinetic"] + r["fluid_internal"] + r["solid_kinetic"] + r["solid_strain"] + r["solid_algorithmic"]
        # the displacement on a common 1 us grid for the comparison
        grid = np.linspace(0.0, p.t_end, int(round(p.t_end / 1e-6)) + 1)
        res[label] = {
            "m": scheme.m,
            "dt_f": float(scheme.dt_f),
            "dt_s": float(scheme.dt_s),
            "steps": out.steps,
            "fluid_steps": out.steps * (scheme.m if scheme.name == "fluid-subcycle" else 1),
            "wall_time_s": out.wall_time_s,
            "compile_time_s": out.compile_time_s,
            "errors": errs,
            "energy_max_relative_increase": float((e.max() - e[0]) / e[0]),
            "interface_cumulative_J": float(np.sum(r["work_solid"] - r["work_fluid"])),
            "_u_grid": np.interp(grid, t, r["u_interface"][:, 0]),
        }
        print(label, {k: v for k, v in res[label].items() if not k.startswith("_")})
    a, b = (res[k].pop("_u_grid") for k in list(res))
    diff = float(np.linalg.norm(a - b) / np.linalg.norm(b))
    print("displacement histories differ by", diff)
    payload = {"smoke": args.smoke, "runs": res, "displacement_difference_l2": diff, "t_end": args.t_end}
    write("seed_m1000", payload, folder)


if __name__ == "__main__":
    main()

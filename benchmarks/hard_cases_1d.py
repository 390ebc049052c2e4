"""Numerical stability of every coupling scheme on hard shock-1d cases (float64):

1. 200 fluid wave transits (133 ms), each scheme at the largest m its side's limit allows:
   solid-finer (100 particles, 100 elements: same-step, MGC and GC at m = 5) and
   fluid-finer (100 particles, 5 elements: fluid sub-cycling held/extrapolated/impedance, fluid-GC, m = 7);
2. impedance contrasts E = 1e8 Pa (soft bar, Z_s/Z_f = 0.35) to 2e11 Pa (Z_s/Z_f = 15.5),
   every scheme with m from both limits, 400 particles, 40 elements, 2 ms;
3. each side at 0.9 of its stability limit (fluid.cfl = solid.cfl = 0.9), same set.

    python benchmarks/hard_cases_1d.py [--transits 200] [--smoke] [--results DIR]

Writes benchmarks/results/hard_cases_1d.json and hard_cases_1d.png (energy and interface
energy of the long runs, per scheme). ``--smoke``: 0.2 ms runs, same-step and fluid-GC (m = 7)
in the long section, same-step alone at E = 1e8 Pa and at 0.9 of the limits, 200 particles,
20 elements, to a temporary folder.
"""

from __future__ import annotations

import argparse
import dataclasses

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
from _common import add_options, results_dir, write  # noqa: E402

from jaxfsi.runner import energy_series  # noqa: E402
from jaxfsi.scenes import shock_1d as sc  # noqa: E402
from jaxfsi.scenes.registry import get  # noqa: E402
from jaxfsi.simulate import SimulationError, simulate  # noqa: E402

SCHEMES = [
    ("same-step", dict(scheme=sc.SchemeKind.SAME_STEP)),
    ("mgc", dict(scheme=sc.SchemeKind.MGC)),
    ("gc", dict(scheme=sc.SchemeKind.GC)),
    ("fluid-subcycle held", dict(scheme=sc.SchemeKind.FLUID_SUBCYCLE)),
    (
        "fluid-subcycle extrapolated",
        dict(scheme=sc.SchemeKind.FLUID_SUBCYCLE, subcycle_wall=sc.WallPredictionKind.EXTRAPOLATED),
    ),
    (
        "fluid-subcycle impedance",
        dict(scheme=sc.SchemeKind.FLUID_SUBCYCLE, subcycle_wall=sc.WallPredictionKind.IMPEDANCE),
    ),
    ("fluid-gc", dict(scheme=sc.SchemeKind.FLUID_GC)),
]


def params(particles, elements, E=67.5e9, cfl=None, **kw):
    p = sc.Shock1DParams(snapshots=0)
    f = dataclasses.replace(p.fluid, particles=particles, **({"cfl": cfl} if cfl else {}))
    s = dataclasses.replace(p.solid, elements=elements, E=E, **({"cfl": cfl} if cfl else {}))
    return dataclasses.replace(p, fluid=f, solid=s, **kw)


def run(p, keep_series=False):
    try:
        model, scheme, f0, s0 = sc.build(p)
    except ValueError as err:
        return {"skipped": str(err)}
    steps = get(sc.NAME).steps(p, scheme)
    try:
        out = simulate(model, scheme, f0, s0, steps, chunk=min(steps, 2000), progress=False)
    except SimulationError as err:
        return {"m": scheme.m, "failed": str(err), "step": err.step}
    r = out.records
    e = energy_series(r)
    e0 = e["total"][0]
    n = len(e["t"])
    half = slice(n // 2, None)
    slope = np.polyfit(e["t"][half], e["total"][half] / e0, 1)[0]
    res = {
        "m": scheme.m,
        "dt_f": float(scheme.dt_f),
        "dt_s": float(scheme.dt_s),
        "macro_steps": steps,
        "wall_time_s": out.wall_time_s,
        "energy_max_relative_rise": float((e["total"].max() - e0) / e0),
        "energy_final_relative_change": float((e["total"][-1] - e0) / e0),
        "energy_trend_second_half_per_s": float(slope),
        "interface_cumulative_J": float(e["interface_cumulative"][-1]),
        "interface_max_step_J": float(np.max(e["interface"])),
        "max_abs_interface_velocity": float(np.max(np.abs(r["v_interface"]))),
    }
    if p.t_end <= 2.5e-3:
        res["errors"] = sc.errors(p, sc.monitors(r), sc.reference_series(p, r["t"]))
    if keep_series:
        idx = np.unique(np.linspace(0, n - 1, 3000).astype(int))
        res["_series"] = {
            "t": e["t"][idx],
            "total": e["total"][idx] / e0 - 1.0,
            "interface_cumulative": e["interface_cumulative"][idx] / e0,
        }
    return res


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--transits", type=int, default=200)
    add_options(ap)
    args = ap.parse_args(argv)
    folder = results_dir(args)
    t_long = 2e-4 if args.smoke else args.transits * 1.0 / 1500.0
    schemes = [s for s in SCHEMES if s[0] in ("same-step", "fluid-gc")] if args.smoke else SCHEMES
    short = SCHEMES[:1] if args.smoke else SCHEMES  # the impedance and 0.9 sections
    size = (200, 20) if args.smoke else (400, 40)
    extra = {"t_end": 2e-4} if args.smoke else {}
    out = {"long": {}, "impedance": {}, "at_0.9_of_limits": {}}
    for label, kw in schemes:
        fluid_finer = label.startswith("fluid")  # fluid-subcycle and fluid-gc
        p = (
            params(*size, t_end=t_long, **kw)
            if args.smoke
            else params(100, 5 if fluid_finer else 100, t_end=t_long, **kw)
        )
        if fluid_finer:
            p = dataclasses.replace(p, m=7)
        elif label != "same-step":
            p = dataclasses.replace(p, m=5, dt_s=1.8e-6)
        out["long"][label] = run(p, keep_series=True)
        print("long", label, {k: v for k, v in out["long"][label].items() if not k.startswith("_")})
    for E in (1e8,) if args.smoke else (1e8, 67.5e9, 2e11):
        for label, kw in short:
            out["impedance"][f"E={E:g} {label}"] = run(params(*size, E=E, **kw, **extra))
            print("E", E, label, out["impedance"][f"E={E:g} {label}"])
    for label, kw in short:
        out["at_0.9_of_limits"][label] = run(params(*size, cfl=0.9, **kw, **extra))
        print("0.9", label, out["at_0.9_of_limits"][label])
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a0, a1) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for label, res in out["long"].items():
        s = res.pop("_series", None)
        if s is None:
            continue
        a0.plot(s["t"] * 1e3, s["total"], label=f"{label} (m = {res['m']})")
        a1.plot(s["t"] * 1e3, s["interface_cumulative"], label=label)
    a0.set_ylabel("total energy / E0 - 1")
    a1.set_ylabel("cumulative interface energy / E0")
    for a in (a0, a1):  # linear within +-1e-4 (the stable schemes), logarithmic beyond (the runaways)
        a.set_yscale("symlog", linthresh=1e-4)
    a1.set_xlabel("t (ms)")
    for a in (a0, a1):
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    a0.set_title(f"shock-1d, {t_long * 1500.0:g} fluid transits, largest m of each scheme")
    fig.tight_layout()
    fig.savefig(folder / "hard_cases_1d.png", dpi=120)
    plt.close(fig)
    write("hard_cases_1d", {"smoke": args.smoke, **out}, folder)


if __name__ == "__main__":
    main()

"""Speed against error of the solid-finer coupling schemes on hydrostatic-plate (float64).

One model for every run (fluid dx = 0.1 m by default: 200 particles; plate Q9 40 x 2,
2/omega_max = 1.56e-6 s), every run with the same solid step dt_s = 0.9 x 2/omega_max:
same-step (dt_f = dt_s) against MGC and GC with dt_f = m dt_s, m in {5, 10, 20, 50}, and MGC
with m from the fluid's limit (the scene's default, m ~ 1000 at dx = 0.1).

Wall time: one run after compilation (compile time apart; ``--repeats`` for a median).
Errors: the time mean of the mid-span deflection over the second half of the run against the
static FE solution of the same mesh (``mean_error_fe``) and against same-step
(``mean_vs_same_step``), and the series' relative L2 difference from same-step; the
cumulative interface energy of each scheme.

    python benchmarks/speed_vs_error_2d.py [--dx 0.1] [--t-end 0.02] [--repeats 1] [--smoke] [--results DIR]

Writes benchmarks/results/speed_vs_error_2d.json and speed_vs_error_2d.png (``--smoke``:
0.2 ms, same-step and MGC m = 20 with the seed's near-wall options: the runs of the energy
tests of tests/test_hydrostatic_plate.py, whose compiled programs the test session then shares;
to a temporary folder).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
from _common import add_options, results_dir, write  # noqa: E402

from jaxfsi.runner import energy_series  # noqa: E402
from jaxfsi.scenes import hydrostatic_plate as hp  # noqa: E402
from jaxfsi.scenes.tank_2d import SlopeKind, WallStateKind  # noqa: E402
from jaxfsi.simulate import simulate  # noqa: E402


def timed(model, f0, s0, p, repeats):
    hp.validate(p)
    scheme = hp.scheme(p)
    steps = int(round(p.t_end / float(scheme.dt_macro)))
    times, out = [], None
    for _ in range(repeats):
        out = simulate(model, scheme, f0, s0, steps, progress=False)
        times.append(out.wall_time_s)
    r = out.records
    t, w = r["t"], hp.monitors(r)["midspan_deflection"]
    errs = hp.errors(p, hp.monitors(r), hp.reference_series(p, t))
    e = energy_series(r)
    e0 = e["total"][0]
    return {
        "scheme": scheme.name,
        "m": scheme.m,
        "dt_f": float(scheme.dt_f),
        "dt_s": float(scheme.dt_s),
        "macro_steps": steps,
        "compile_time_s": out.compile_time_s,
        "run_times_s": times,
        "wall_time_s": statistics.median(times),
        "midspan_mean_m": errs["midspan_mean_m"],
        "mean_error_fe": errs["mean_error_fe"],
        "mean_error_timoshenko": errs["mean_error_timoshenko"],
        "oscillation_rms_m": errs["oscillation_rms_m"],
        "interface_energy_J": float(e["interface_cumulative"][-1]),
        "energy_max_rise_J": float((e["total"] - e0 - np.cumsum(r["solid_rebase"])).max()),
        "energy_released_J": float(e0 - e["total"][-1]),
        "_t": t,
        "_w": w,
    }


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--dx", type=float, default=0.1)
    ap.add_argument("--t-end", type=float, default=0.02)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--ms", type=int, nargs="+", default=[5, 10, 20, 50])
    ap.add_argument("--no-gc", action="store_true")
    add_options(ap)
    args = ap.parse_args(argv)
    if args.smoke:
        args.t_end, args.repeats, args.ms, args.no_gc = 2e-4, 1, [20], True
    folder = results_dir(args)
    fluid = hp.FluidParams(dx=args.dx)
    if args.smoke:  # the near-wall options of the plate's energy tests (their `pair`)
        fluid = dataclasses.replace(fluid, wall_state=WallStateKind.PARTICLE, slopes=SlopeKind.RAW)
    base = hp.HydrostaticPlateParams(fluid=fluid, t_end=args.t_end, snapshots=0)
    t0 = time.perf_counter()
    model, f0, s0 = hp.assemble(base)
    print(f"assembled in {time.perf_counter() - t0:.1f} s: {f0.x.shape[0]} particles")
    dt_s = base.plate.cfl * hp.solid_limit(base)
    rows = [timed(model, f0, s0, dataclasses.replace(base, scheme=hp.SchemeKind.SAME_STEP, dt_s=dt_s), args.repeats)]
    print("same-step", rows[-1]["wall_time_s"], flush=True)
    kinds = [hp.SchemeKind.MGC] + ([] if args.no_gc else [hp.SchemeKind.GC])
    for kind in kinds:
        for m in args.ms:
            rows.append(timed(model, f0, s0, dataclasses.replace(base, scheme=kind, dt_s=dt_s, m=m), args.repeats))
            print(kind.value, m, rows[-1]["wall_time_s"], flush=True)
    if not args.smoke:  # m ~ 1000 at dx = 0.1: a macro step longer than the smoke run
        rows.append(timed(model, f0, s0, dataclasses.replace(base, scheme=hp.SchemeKind.MGC), args.repeats))
        print("mgc auto", rows[-1]["m"], rows[-1]["wall_time_s"], flush=True)
    ref = rows[0]
    for r in rows:
        w = np.interp(r["_t"], ref["_t"], ref["_w"])
        r["difference_vs_same_step_l2"] = float(np.linalg.norm(r["_w"] - w) / np.linalg.norm(w))
        r["mean_vs_same_step"] = (r["midspan_mean_m"] - ref["midspan_mean_m"]) / ref["midspan_mean_m"]
        r["speedup_vs_same_step"] = ref["wall_time_s"] / r["wall_time_s"]
    for r in rows:
        print(
            f"  {r['scheme']:10s} m={r['m']:5d} {r['wall_time_s']:8.2f} s  speed-up {r['speedup_vs_same_step']:7.1f}"
            f"  mean {r['midspan_mean_m']:.4e} m ({100 * r['mean_error_fe']:+.2f} % vs FE,"
            f" {100 * r['mean_vs_same_step']:+.3f} % vs same-step)  L2 vs same-step"
            f" {100 * r['difference_vs_same_step_l2']:.3f} %  iface {r['interface_energy_J']:.3g} J"
            f"  rise {r['energy_max_rise_J']:.3g} J"
        )
    for r in rows:
        r.pop("_t"), r.pop("_w")
    fe, _ = hp.static_deflection(base)
    eb, timo = hp.plate_theory(base)
    write(
        "speed_vs_error_2d",
        {
            "smoke": args.smoke,
            "scene": hp.NAME,
            "fluid_dx_m": args.dx,
            "particles": int(f0.x.shape[0]),
            "t_end_s": args.t_end,
            "mean_window": f"t >= {base.mean_from} t_end",
            "references_m": {"static_fe": fe, "plate_theory": eb, "timoshenko": timo},
            "cases": rows,
        },
        folder,
    )
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a0, a1) = plt.subplots(1, 2, figsize=(12, 4.8))
    for label in dict.fromkeys(r["scheme"] for r in rows):
        pts = sorted((r["m"], r["wall_time_s"], r["difference_vs_same_step_l2"]) for r in rows if r["scheme"] == label)
        m, t, d = zip(*pts)
        a0.loglog(m, t, "o-", label=label)
        a1.loglog(np.maximum(np.array(d), 1e-8) * 100, t, "o-", label=label)
        for mi, ti, di in pts:
            a1.annotate(f"m={mi}", (max(di, 1e-8) * 100, ti), fontsize=7)
    a0.set_xlabel("m = dt_f / dt_s")
    a0.set_ylabel("wall time (s)")
    a1.set_xlabel("mid-span deflection vs same-step, relative L2 (%)")
    a1.set_ylabel("wall time (s)")
    for ax in (a0, a1):
        ax.grid(alpha=0.3, which="both")
        ax.legend()
    fig.suptitle(f"hydrostatic-plate, dx = {args.dx} m, {args.t_end * 1e3:g} ms, dt_s = {dt_s:.3g} s")
    fig.tight_layout()
    fig.savefig(folder / "speed_vs_error_2d.png", dpi=120)
    plt.close(fig)
    print(f"wrote {folder / 'speed_vs_error_2d.png'}")


if __name__ == "__main__":
    main()

"""Speed against error for every coupling scheme on shock-1d (float64).

Solid-finer case: 200 particles, a 1000-element bar (limit 2e-7 s, 25x below the fluid's),
every run with dt_s = 9e-8 s; same-step (dt_f = dt_s) against MGC and GC with
dt_f = m dt_s, m in {2, 5, 10, 20, 50}.
Fluid-finer case: 1000 particles, a 10-element bar (limit 2e-5 s, 20x above the fluid's),
every run with dt_f = 5e-7 s; same-step against fluid sub-cycling (held, extrapolated and
impedance wall) and fluid-GC with dt_s = m dt_f, m in {2, 5, 10, 20}.

Wall time: median of ``--repeats`` runs after compilation (compile time reported apart), the
repeats of all cases of a group interleaved (round r runs every case once), so that a drift of
the machine's speed falls on all of them alike. Error: the interface displacement against the
exact solution (relative L2).

    python benchmarks/speed_vs_error_1d.py [--repeats 5] [--smoke] [--results DIR]
    python benchmarks/speed_vs_error_1d.py --replot   # the figure again, from the JSON

Writes benchmarks/results/speed_vs_error_1d.json and speed_vs_error_1d.png (``--smoke``:
200 particles, 20 elements, 0.2 ms, the steps from the limits, same-step, MGC at m = 2 and
fluid sub-cycling at m = 4 only, one run each, to a temporary folder).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
from _common import add_options, results_dir, timed_runs, write  # noqa: E402

from jaxfsi.scenes import shock_1d as sc  # noqa: E402


def timed_all(ps, repeats):
    """The rows (:func:`row`) of every configuration in ``ps``, their repeats interleaved."""
    return [row(p, *out) for p, out in zip(ps, timed_runs(ps, repeats))]


def row(p, scheme, steps, compile_s, times, r):
    errs = sc.errors(p, sc.monitors(r), sc.reference_series(p, r["t"]))
    iface = float(np.sum(r["work_solid"] - r["work_fluid"]))
    return {
        "scheme": scheme.name + ("" if getattr(scheme, "wall", None) is None else f" ({type(scheme.wall).__name__})"),
        "m": scheme.m,
        "dt_f": float(scheme.dt_f),
        "dt_s": float(scheme.dt_s),
        "macro_steps": steps,
        "compile_time_s": compile_s,
        "run_times_s": times,
        "wall_time_s": statistics.median(times),
        "displacement_l2": errs["displacement_l2"],
        "pressure_l1": errs["pressure_l1"],
        "interface_energy_J": iface,
        "_t": r["t"],
        "_u": r["u_interface"][:, 0],
    }


def case(particles, elements, t_end=None, **kw):
    p = sc.Shock1DParams(snapshots=0, **({} if t_end is None else {"t_end": t_end}))
    return dataclasses.replace(
        p,
        fluid=dataclasses.replace(p.fluid, particles=particles),
        solid=dataclasses.replace(p.solid, elements=elements),
        **kw,
    )


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--replot", action="store_true", help="redraw the figure from the JSON in the results folder")
    add_options(ap)
    args = ap.parse_args(argv)
    folder = results_dir(args)
    if args.replot:
        import json

        doc = json.loads((folder / "speed_vs_error_1d.json").read_text())
        plot(doc["cases"], len(doc["cases"]["solid_finer"][0]["run_times_s"]), folder / "speed_vs_error_1d.png")
        return
    repeats = 1 if args.smoke else args.repeats
    if args.smoke:
        solid_finer, fluid_finer, t_end, dt_s, dt_f = (200, 20), (200, 20), 2e-4, None, None
        kinds, ms_s, walls, ms_f, ms_gc = (sc.SchemeKind.MGC,), (2,), (sc.WallPredictionKind.HELD,), (4,), ()
    else:
        solid_finer, fluid_finer, t_end, dt_s, dt_f = (200, 1000), (1000, 10), None, 9e-8, 5e-7
        kinds, ms_s = (sc.SchemeKind.MGC, sc.SchemeKind.GC), (2, 5, 10, 20, 50)
        walls, ms_f, ms_gc = tuple(sc.WallPredictionKind), (2, 5, 10, 20), (2, 5, 10, 20)
    solid_ps = [case(*solid_finer, t_end, dt_f=dt_s, dt_s=dt_s)]
    solid_ps += [case(*solid_finer, t_end, scheme=kind, dt_s=dt_s, m=m) for kind in kinds for m in ms_s]
    fluid_ps = [case(*fluid_finer, t_end, dt_f=dt_f, dt_s=dt_f)]
    fluid_ps += [
        case(*fluid_finer, t_end, scheme=sc.SchemeKind.FLUID_SUBCYCLE, dt_f=dt_f, m=m, subcycle_wall=wall)
        for wall in walls
        for m in ms_f
    ]
    fluid_ps += [case(*fluid_finer, t_end, scheme=sc.SchemeKind.FLUID_GC, dt_f=dt_f, m=m) for m in ms_gc]
    # each case's repeats interleaved with the others' (same-step first in each round)
    rows = {"solid_finer": timed_all(solid_ps, repeats), "fluid_finer": timed_all(fluid_ps, repeats)}
    for name, rs in rows.items():
        base = rs[0]
        for r in rs:
            u = np.interp(base["_t"], r["_t"], r["_u"])
            r["difference_vs_same_step_l2"] = float(np.linalg.norm(u - base["_u"]) / np.linalg.norm(base["_u"]))
            r["speedup_vs_same_step"] = base["wall_time_s"] / r["wall_time_s"]
            r["speedup_over_m"] = r["speedup_vs_same_step"] / r["m"]
            r["error_ratio_vs_same_step"] = r["displacement_l2"] / base["displacement_l2"]
        print(name)
        for r in rs:
            print(
                f"  {r['scheme']:32s} m={r['m']:3d} {r['wall_time_s']:8.3f} s  "
                f"speed-up {r['speedup_vs_same_step']:6.2f}"
                f" ({r['speedup_over_m']:.2f} m)  u err {100 * r['displacement_l2']:.3f} %  vs same-step"
                f" {100 * r['difference_vs_same_step_l2']:.3f} %  iface {r['interface_energy_J']:.3g} J"
            )
    for rs in rows.values():
        for r in rs:
            r.pop("_t"), r.pop("_u")
    write("speed_vs_error_1d", {"smoke": args.smoke, "cases": rows}, folder)
    plot(rows, repeats, folder / "speed_vs_error_1d.png")


def plot(rows: dict, repeats: int, path) -> None:
    """Speed-up against m (with the ideal ``m`` and the ``0.8 m`` lines) for each case, and
    wall time against the displacement error for every scheme."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(12, 9.5))
    for col, (name, rs) in enumerate(rows.items()):
        labels = list(dict.fromkeys(r["scheme"] for r in rs))
        color = {label: f"C{k}" for k, label in enumerate(labels)}  # one colour per scheme in both panels
        ax = axes[0, col]
        ms = sorted({r["m"] for r in rs})
        ax.loglog(ms, ms, "k-", lw=1, label="ideal: m")
        ax.loglog(ms, [0.8 * m for m in ms], "k:", lw=1, label="0.8 m")
        for label in dict.fromkeys(r["scheme"] for r in rs[1:]):
            pts = sorted((r["m"], r["speedup_vs_same_step"]) for r in rs if r["scheme"] == label)
            ax.loglog(*zip(*pts), "o-", color=color[label], label=label)
        ax.set_xlabel("step ratio m")
        ax.set_ylabel("speed-up over same-step (wall time)")
        ax.set_title(name.replace("_", " "))
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
        ax = axes[1, col]
        for label in labels:
            pts = sorted((r["displacement_l2"], r["wall_time_s"], r["m"]) for r in rs if r["scheme"] == label)
            e, t, m = zip(*pts)
            ax.loglog(np.array(e) * 100, t, "o-", color=color[label], label=label)
            for ei, ti, mi in pts:
                ax.annotate(f"m={mi}", (ei * 100, ti), fontsize=7, xytext=(3, 3), textcoords="offset points")
        ax.set_xlabel("interface displacement error vs exact (%)")
        ax.set_ylabel(f"wall time (s, median of {repeats})")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()

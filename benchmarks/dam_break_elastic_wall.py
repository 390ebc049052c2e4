"""Dam break on an elastic wall (physics.md §6.3): GC with m from both limits, GC with the
seed's ratio m = 10, and same-step, against the two published curves and against each other.

For each scheme: wall time after compilation (compile apart), steps, list builds and
reallocations; the top-left corner's peak and its time, the share of samples inside the
published band (the two curves widened by 20 % of the larger peak, t <= 0.4 s), the energy
audit (largest rise of the closed total, the cumulative interface energy). GC m = 10 against
same-step at the peak is the issue's 5 % check.

    python benchmarks/dam_break_elastic_wall.py [--dx 0.004] [--t-end 0.4] [--precision float32]
    python benchmarks/dam_break_elastic_wall.py --smoke [--results DIR]   # dx = 5 mm, 10 ms, float64, GC

Writes benchmarks/results/dam_break_elastic_wall.json and dam_break_elastic_wall.png
(``--smoke``: to a temporary folder).
"""

from __future__ import annotations

import argparse
import dataclasses

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
from _common import add_options, results_dir, write  # noqa: E402

from jaxfsi.reference import elastic_wall  # noqa: E402
from jaxfsi.runner import energy_series  # noqa: E402
from jaxfsi.scenes import dam_break_elastic_wall as dbw  # noqa: E402
from jaxfsi.scenes.params import Precision  # noqa: E402
from jaxfsi.simulate import simulate  # noqa: E402

#: the runs: label -> (scheme, m)
RUNS = {
    "gc (m from limits)": (dbw.SchemeKind.GC, None),
    "gc m=10 (seed)": (dbw.SchemeKind.GC, 10),
    "same-step": (dbw.SchemeKind.SAME_STEP, None),
}


def one(base: dbw.DamBreakElasticWallParams, kind, m, progress: bool = True) -> tuple[dict, dict]:
    p = dataclasses.replace(base, scheme=kind, m=m)
    model, scheme, f0, s0 = dbw.build(p)
    steps = dbw.steps(p, scheme)
    label = f"{kind.value} m={scheme.m}"
    out = simulate(model, scheme, f0, s0, steps, chunk=max(1, steps // 10), label=label, progress=progress)
    r = out.records
    series = dbw.monitors(r)
    errs = dbw.errors(p, series, dbw.reference_series(p, r["t"]))
    e = energy_series(r)
    e0 = float(e["total_closed"][0])
    row = {
        "scheme": kind.value,
        "m": scheme.m,
        "dt_f_s": float(scheme.dt_f),
        "dt_s_s": float(scheme.dt_s),
        "steps": steps,
        "wall_time_s": out.wall_time_s,
        "compile_time_s": out.compile_time_s,
        "time_per_step_s": out.wall_time_s / steps,
        "list_builds": out.builds,
        "reallocations": out.reallocations,
        "errors": errs,
        "energy_initial_J": e0,
        "energy_max_relative_rise": float((np.max(e["total_closed"]) - e0) / abs(e0)),
        "energy_final_relative_change": float((e["total_closed"][-1] - e0) / abs(e0)),
        "interface_cumulative_J": float(e["interface_cumulative"][-1]),
        "checks": dbw.check(p, model, out.state),
    }
    curves = {
        "t": r["t"],
        "ux": series["top_left_ux"],
        "interface": e["interface_cumulative"],
        "total": e["total_closed"],
    }
    return row, curves


def plot(rows, curves, widen: float, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b, c) = plt.subplots(3, 1, figsize=(6.4, 8.6), sharex=True)
    tr, med, ryz = elastic_wall.data()
    te, lo, hi = elastic_wall.envelope(widen)
    a.fill_between(te, lo, hi, color="0.88", label=f"published band $\\pm$ {widen:g} x peak")
    a.plot(tr, med, "k--", lw=1.1, label="Meduri et al. 2017")
    a.plot(tr, ryz, "k:", lw=1.3, label="Ryzhakov et al. 2010")
    for label, cv in curves.items():
        a.plot(cv["t"], cv["ux"], lw=1.4, label=f"{label}: {rows[label]['wall_time_s']:.0f} s")
        b.plot(cv["t"], cv["interface"], lw=1.2, label=label)
        c.plot(cv["t"], cv["total"] - cv["total"][0], lw=1.2, label=label)
    a.set_ylabel("top-left $u_x$ (m)")
    a.set_xlim(0.0, max(float(cv["t"][-1]) for cv in curves.values()))
    a.legend(fontsize=7, loc="upper left")
    b.set_ylabel("interface energy $W_s - W_f$\ncumulative (J/m)")
    b.legend(fontsize=7)
    c.set_ylabel("total energy change (J/m)")
    c.set_xlabel("t (s)")
    c.legend(fontsize=7)
    for ax in (a, b, c):
        ax.grid(alpha=0.3)
    fig.suptitle("dam break on an elastic wall: schemes against the published curves")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dx", type=float, default=0.004)
    ap.add_argument("--t-end", type=float, default=0.4)
    ap.add_argument("--precision", choices=[p.value for p in Precision], default="float32")
    ap.add_argument("--runs", default=",".join(RUNS), help="comma-separated labels of RUNS")
    add_options(ap)
    args = ap.parse_args(argv)
    if args.smoke:
        # the coarse run of tests/test_dam_break_elastic_wall.py (its compiled program is shared)
        args.dx, args.t_end, args.runs, args.precision = 0.005, 0.01, "gc (m from limits)", "float64"
    folder = results_dir(args)
    base = dbw.DamBreakElasticWallParams(t_end=args.t_end, precision=Precision(args.precision), snapshots=0)
    base = dataclasses.replace(base, fluid=dataclasses.replace(base.fluid, dx=args.dx))
    rows, curves = {}, {}
    for label in args.runs.split(","):
        rows[label], curves[label] = one(base, *RUNS[label], progress=not args.smoke)
        r = rows[label]
        print(
            f"{label:20s} m={r['m']:3d} steps={r['steps']:5d} wall={r['wall_time_s']:7.1f} s "
            f"compile={r['compile_time_s']:5.1f} s peak={r['errors'].get('peak_m', float('nan')):.4f} m "
            f"at {r['errors'].get('peak_time_s', float('nan')):.3f} s "
            f"inside={r['errors'].get('fraction_inside_envelope', float('nan')):.2f} "
            f"dE_max={r['energy_max_relative_rise']:.2e} W_itf={r['interface_cumulative_J']:.3e} J"
        )
    parameters = {"dx": args.dx, "t_end": args.t_end, "precision": args.precision}
    payload = {"smoke": args.smoke, "parameters": parameters, "runs": rows}
    gc10, ss = rows.get("gc m=10 (seed)"), rows.get("same-step")
    if gc10 and ss and ss["errors"]:
        payload["gc10_vs_same_step_peak"] = gc10["errors"]["peak_m"] / ss["errors"]["peak_m"] - 1.0
        payload["gc10_speedup_vs_same_step"] = ss["wall_time_s"] / gc10["wall_time_s"]
        print(f"GC m=10 vs same-step at the peak: {payload['gc10_vs_same_step_peak']:+.2%}")
    write("dam_break_elastic_wall", payload, folder)
    plot(rows, curves, base.envelope_widening, folder / "dam_break_elastic_wall.png")


if __name__ == "__main__":
    main()

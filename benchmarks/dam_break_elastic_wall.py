"""Dam break on an elastic wall (physics.md §6.3): GC with m from both limits, GC with the
seed's ratio m = 10, and same-step, against the two published curves and against each other.

For each scheme: wall time after compilation (compile apart), steps, list builds and
reallocations; the top-left corner's peak and its time, the share of samples inside the
published band (the two curves widened by 20 % of the larger peak, t <= 0.4 s), the energy
audit (largest rise of the closed total, the cumulative interface energy). GC m = 10 against
same-step at the peak is the issue's 5 % check.

    python benchmarks/dam_break_elastic_wall.py [--dx 0.004] [--t-end 0.4] [--precision float32]
    python benchmarks/dam_break_elastic_wall.py --resolutions 0.006,0.005,0.004,0.003 [--t-end 0.6]
    python benchmarks/dam_break_elastic_wall.py --smoke [--results DIR]   # dx = 5 mm, 10 ms, float64, GC

Writes benchmarks/results/dam_break_elastic_wall.json and dam_break_elastic_wall.png
(``--smoke``: to a temporary folder). ``--resolutions``: the default scheme at each spacing
(to the published curves' end, 0.6 s, unless ``--t-end`` says otherwise; ``h / dx`` lowered
where the obstacle is not thicker than the support, :func:`h_factor_at`), with the leak check
(particles inside the deformed obstacle) at every chunk end; a run that stops is kept with
its error and its last good time. Writes dam_break_elastic_wall_resolutions.json and .png
(the smoke run does this too, for one 10 ms run at 5 mm).
"""

from __future__ import annotations

import argparse
import dataclasses

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
from _common import add_options, results_dir, write  # noqa: E402

from jaxfsi.errors import SimulationError  # noqa: E402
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


def h_factor_at(base: dbw.DamBreakElasticWallParams, dx: float) -> float:
    """``h / dx`` at spacing ``dx``: the scene's, or where the obstacle is not thicker than
    the support ``2h - dx`` (6 mm: 12 mm against 12 mm), the largest tenth below that bound."""
    h = base.fluid.h_factor
    while base.obstacle.width <= 2.0 * h * dx - dx:  # the scene's own test (dam_break_elastic_wall.validate)
        h = round(h - 0.1, 1)
    return h


def resolution(base: dbw.DamBreakElasticWallParams, dx: float, progress: bool = True) -> tuple[dict, dict]:
    """The default scheme at spacing ``dx`` (m): the peak, its time, the share inside the
    band, the energy audit and the leak check at every chunk end; a run that stops (a
    particle out of the box, a blow-up) gives its error and the last good time."""
    p = dataclasses.replace(base, fluid=dataclasses.replace(base.fluid, dx=dx, h_factor=h_factor_at(base, dx)))
    model, scheme, f0, s0 = dbw.build(p)
    steps = dbw.steps(p, scheme)
    parts: list[dict] = []
    leaks: list[tuple[float, int]] = []

    def on_chunk(recs, state):
        parts.append(recs)
        leaks.append((float(state.t), dbw.check(p, model, state)["particles_inside_obstacle"]))

    row = {"dx_m": dx, "h_factor": p.fluid.h_factor, "particles": int(f0.x.shape[0])}
    row.update(scheme=scheme.name, m=scheme.m, steps=steps)
    row.update(dt_f_s=float(scheme.dt_f), dt_s_s=float(scheme.dt_s), completed=True, error=None)
    label = f"dx = {1e3 * dx:g} mm"
    try:
        out = simulate(
            model, scheme, f0, s0, steps, chunk=max(1, steps // 20), label=label, on_chunk=on_chunk, progress=progress
        )
        row.update(wall_time_s=out.wall_time_s, compile_time_s=out.compile_time_s, list_builds=out.builds)
    except SimulationError as e:
        row.update(completed=False, error=str(e))
    r = {k: np.concatenate([c[k] for c in parts]) for k in parts[0]}
    series = dbw.monitors(r)
    e = energy_series(r)
    e0 = float(e["total_closed"][0])
    row.update(
        t_reached_s=float(r["t"][-1]),
        errors=dbw.errors(p, series, dbw.reference_series(p, r["t"])),
        energy_max_relative_rise=float((np.max(e["total_closed"]) - e0) / abs(e0)),
        interface_cumulative_J=float(e["interface_cumulative"][-1]),
        leak_checks=len(leaks),
        particles_inside_obstacle_max=max(n for _, n in leaks),
    )
    if row.get("wall_time_s"):
        row["time_per_step_s"] = row["wall_time_s"] / steps
    return row, {"t": r["t"], "ux": series["top_left_ux"]}


def resolutions(args, base) -> None:
    """``--resolutions``: one run per spacing, a table and the curves against the band
    (written after each run, so that the finished ones survive an interrupted sweep)."""
    folder = results_dir(args)
    rows, curves = {}, {}
    for dx in args.resolutions:
        key = f"{1e3 * dx:g} mm"
        try:
            rows[key], curves[key] = resolution(base, dx, progress=not args.smoke)
        except ValueError as e:  # a spacing the scene refuses (e.g. the obstacle thinner than the support)
            rows[key] = {"dx_m": dx, "completed": False, "refused": str(e)}
            print(f"dx {key:7s} refused: {e}", flush=True)
            continue
        r, err = rows[key], rows[key]["errors"]
        print(
            f"dx {key:7s} N={r['particles']:5d} steps={r['steps']:5d} to t={r['t_reached_s']:.3f} s "
            f"peak={err.get('peak_m', float('nan')):.4f} m at {err.get('peak_time_s', float('nan')):.3f} s "
            f"inside band={err.get('fraction_inside_envelope', float('nan')):.2f} "
            f"dE_max={r['energy_max_relative_rise']:.1e} leaks={r['particles_inside_obstacle_max']}"
            + ("" if r["completed"] else f"  STOPPED: {r['error']}"),
            flush=True,
        )
        peaks = [r["errors"]["peak_m"] for r in rows.values() if r["completed"] and r.get("errors")]
        _, med, ryz = elastic_wall.data()
        payload = {
            "smoke": args.smoke,
            "parameters": {
                "t_end": args.t_end,
                "precision": args.precision,
                "scheme": "default (GC, m from the limits)",
                "resolutions_m": args.resolutions,
            },
            "runs": rows,
            "reference_peaks_m": {"meduri": float(np.max(med)), "ryzhakov": float(np.max(ryz))},
            "peak_spread_m": float(max(peaks) - min(peaks)) if peaks else None,
        }
        write("dam_break_elastic_wall_resolutions", payload, folder)
        plot_resolutions(rows, curves, base.envelope_widening, folder / "dam_break_elastic_wall_resolutions.png")


def published(ax, widen: float) -> None:
    """The two published curves and the band between them widened by ``widen`` x the peak."""
    tr, med, ryz = elastic_wall.data()
    te, lo, hi = elastic_wall.envelope(widen)
    ax.fill_between(te, lo, hi, color="0.88", label=f"published band $\\pm$ {widen:g} x peak")
    ax.plot(tr, med, "k--", lw=1.1, label="Meduri et al. 2017")
    ax.plot(tr, ryz, "k:", lw=1.3, label="Ryzhakov et al. 2010")


def plot_resolutions(rows, curves, widen: float, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    published(ax, widen)
    for key, cv in curves.items():
        r = rows[key]
        note = "" if r["completed"] else f" (stopped at {r['t_reached_s']:.3f} s)"
        ax.plot(cv["t"], cv["ux"], lw=1.3, label=f"dx = {key}, {r['particles']} particles{note}")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("top-left $u_x$ (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title("dam break on an elastic wall: resolutions (GC, m from the limits)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot(rows, curves, widen: float, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b, c) = plt.subplots(3, 1, figsize=(6.4, 8.6), sharex=True)
    published(a, widen)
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
    ap.add_argument("--t-end", type=float, default=None, help="s (default 0.4; with --resolutions 0.6)")
    ap.add_argument("--precision", choices=[p.value for p in Precision], default="float32")
    ap.add_argument("--runs", default=",".join(RUNS), help="comma-separated labels of RUNS")
    ap.add_argument(
        "--resolutions",
        type=lambda v: [float(x) for x in v.split(",")],
        default=None,
        help="comma-separated spacings (m): the default scheme at each, to --t-end (default 0.6 s here)",
    )
    add_options(ap)
    args = ap.parse_args(argv)
    if args.smoke:
        # the coarse run of tests/test_dam_break_elastic_wall.py (its compiled program is shared)
        args.dx, args.t_end, args.runs, args.precision = 0.005, 0.01, "gc (m from limits)", "float64"
    elif args.t_end is None:
        args.t_end = 0.4 if args.resolutions is None else 0.6  # with --resolutions: the published curves' end
    base = dbw.DamBreakElasticWallParams(t_end=args.t_end, precision=Precision(args.precision), snapshots=0)
    if args.resolutions is not None and not args.smoke:
        return resolutions(args, base)
    folder = results_dir(args)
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
    if args.smoke:  # the resolution path too, on the same size (nothing new to compile)
        args.resolutions, args.results = [args.dx], folder
        resolutions(args, base)


if __name__ == "__main__":
    main()

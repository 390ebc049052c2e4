"""What one micro-step costs: the time of a macro step against the step ratio m, fitted by a
line ``T(m) = a + b m`` per scheme.

``a`` (us) is what a macro step costs whatever m is (the fluid's stages, the interface solve
of MGC, the records, the host loop's share), ``b`` (us) what each micro-step adds. With the
same-step run's step time ``T_1`` (dt = dt_s, solid finer; dt = dt_f, fluid finer), the
speed-up over same-step at equal physical time is ``m T_1 / T(m)``, so it stays above
``0.8 m`` (the goal of the multi-stepping issue) up to ``m* = (1.25 T_1 - a) / b``, and tends
to ``T_1 / b`` as m grows: a scheme whose micro-step is cheap has a large ``m*``. With the
fluid finer, ``b`` is a fluid step, so sub-cycling saves at most the solid's share of a
same-step step (``T_1 / b`` close to 1). Where ``b`` is small against the noise of ``a`` (a
micro-step of a few us against a fluid step of milliseconds), r² says so.

Each scheme's chunk is compiled once: the step ratio is a traced value of the host loop's
programs (docs/compilation.md), so every m runs the same program and the line compares like
with like. Every point is the median of ``--repeats`` runs of ``--steps`` macro steps through
the public host loop (``simulate``; its ``wall_time_s``, stepping only), the runs of all
points interleaved round by round so that a drift of the machine's speed falls on all alike.

Cases (float64):

- ``solid-finer``: shock-1d, 200 particles, a 1000-element bar, dt_s = 9e-8 s (the bar's
  limit is 2e-7 s), MGC and GC with dt_f = m dt_s (the case of speed_vs_error_1d.py);
- ``fluid-finer``: shock-1d, 1000 particles, a 10-element bar, dt_f = 5e-7 s, fluid
  sub-cycling (held wall) and fluid-GC with dt_s = m dt_f (``b`` is then a fluid step);
- ``plate``: hydrostatic-plate at dx = 0.1 m (200 particles), the default Q9 40 x 2 plate
  (405 nodes), dt_s = 0.9 x the solid limit, MGC and GC with dt_f = m dt_s (the case of
  speed_vs_error_2d.py).

    python benchmarks/micro_steps.py [--cases solid-finer plate] [--repeats 7]
    python benchmarks/micro_steps.py --smoke [--results DIR]   # 20 elements; same-step, MGC at m = 1, 2

Writes benchmarks/results/micro_steps.json and micro_steps.png; ``--cases`` re-measures the
cases named and keeps the others' entries (each case carries its own date).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
from _common import add_options, results_dir, write  # noqa: E402

#: the step ratios of each case (the fluid-finer runs go to 20: dt_s = 20 dt_f is at the
#: 10-element bar's limit)
RATIOS = {"solid-finer": (1, 2, 5, 10, 20, 50), "fluid-finer": (1, 2, 5, 10, 20), "plate": (1, 2, 5, 10, 20, 50)}
#: macro steps per timed run of each case (about 0.1-0.5 s of stepping per run)
STEPS = {"solid-finer": 2000, "fluid-finer": 100, "plate": 200}


def _shock(particles: int, elements: int, **kw):
    from jaxfsi.scenes import shock_1d as sc

    p = sc.Shock1DParams(snapshots=0)
    p = dataclasses.replace(
        p,
        fluid=dataclasses.replace(p.fluid, particles=particles),
        solid=dataclasses.replace(p.solid, elements=elements),
        **kw,
    )
    return sc.build(p)


def case_builds(name: str, smoke: bool):
    """``(same_step, {scheme name: build(m)})``: functions returning ``(model, scheme, f0, s0)``
    (``smoke``: the solid-finer case at 20 elements, same-step and MGC only; the smoke run
    measures that case alone)."""
    from jaxfsi.scenes import hydrostatic_plate as hp
    from jaxfsi.scenes import shock_1d as sc

    if name == "solid-finer":
        size, dt_s = ((200, 20), 2e-6) if smoke else ((200, 1000), 9e-8)
        same = lambda: _shock(*size, dt_f=dt_s, dt_s=dt_s)  # noqa: E731
        # the smoke run: same-step and MGC at the sizes of speed_vs_error_1d.py's smoke run, whose
        # programs they are (the test suite runs the two in one worker, tests/conftest.py)
        kinds = (sc.SchemeKind.MGC,) if smoke else (sc.SchemeKind.MGC, sc.SchemeKind.GC)
        return same, {k.value: (lambda m, k=k: _shock(*size, scheme=k, dt_s=dt_s, m=m)) for k in kinds}
    if name == "fluid-finer":
        size, dt_f = (1000, 10), 5e-7
        same = lambda: _shock(*size, dt_f=dt_f, dt_s=dt_f)  # noqa: E731
        held = sc.WallPredictionKind.HELD
        return same, {
            "fluid-subcycle (held)": lambda m: _shock(
                *size, scheme=sc.SchemeKind.FLUID_SUBCYCLE, dt_f=dt_f, m=m, subcycle_wall=held
            ),
            "fluid-gc": lambda m: _shock(*size, scheme=sc.SchemeKind.FLUID_GC, dt_f=dt_f, m=m),
        }
    if name == "plate":
        base = hp.HydrostaticPlateParams(fluid=hp.FluidParams(dx=0.1), snapshots=0)  # the default Q9 40 x 2 plate
        dt_s = base.plate.cfl * hp.solid_limit(base)
        same = lambda: hp.build(dataclasses.replace(base, scheme=hp.SchemeKind.SAME_STEP, dt_s=dt_s))  # noqa: E731
        kinds = (hp.SchemeKind.MGC, hp.SchemeKind.GC)
        return same, {
            k.value: (lambda m, k=k: hp.build(dataclasses.replace(base, scheme=k, dt_s=dt_s, m=m))) for k in kinds
        }
    raise ValueError(f"case must be one of {sorted(RATIOS)}, got {name!r}")


def fit_line(ms, ts) -> tuple[float, float, float]:
    """Least-squares ``t = a + b m``: ``(a, b, r2)``."""
    ms, ts = np.asarray(ms, float), np.asarray(ts, float)
    b, a = np.polyfit(ms, ts, 1)
    resid = ts - (a + b * ms)
    ss = float(np.sum((ts - ts.mean()) ** 2))
    return float(a), float(b), (1.0 - float(np.sum(resid**2)) / ss) if ss > 0 else 1.0


def measure(name: str, ratios, steps: int, repeats: int, smoke: bool) -> dict:
    """Per-macro-step times (s) of same-step and of every scheme at every ratio of ``ratios``."""
    from jaxfsi.simulate import simulate

    same, builds = case_builds(name, smoke)
    runs = [("same-step", 1, same())] + [(s, m, build(m)) for s, build in builds.items() for m in ratios]
    times = [[] for _ in runs]
    compile_s = [0.0 for _ in runs]
    for r in range(max(1, repeats)):
        for k, (_, _, (model, scheme, f0, s0)) in enumerate(runs):
            out = simulate(model, scheme, f0, s0, steps, progress=False)
            if not np.all(np.isfinite(out.records["u_interface"])):
                raise RuntimeError(f"{name}: {runs[k][0]} at m = {runs[k][1]} produced non-finite values")
            times[k].append(out.wall_time_s / steps)
            if r == 0:
                compile_s[k] = out.compile_time_s
    t_same = statistics.median(times[0])
    result = {
        "steps_per_run": steps,
        "same_step": {"time_per_step_us": 1e6 * t_same, "compile_time_s": compile_s[0]},
        "schemes": {},
    }
    for scheme in builds:
        rows = [(m, statistics.median(t), c) for (s, m, _), t, c in zip(runs, times, compile_s) if s == scheme]
        ms = [m for m, _, _ in rows]
        ts = [t for _, t, _ in rows]
        a, b, r2 = fit_line(ms, ts)
        # None: no micro-step cost measured (b within the noise of a)
        m_star, limit = ((1.25 * t_same - a) / b, t_same / b) if b > 0 else (None, None)
        result["schemes"][scheme] = {
            "m": ms,
            "time_per_macro_step_us": [1e6 * t for t in ts],
            "compile_time_s": [c for _, _, c in rows],  # the first ratio compiles; the others reuse it
            "speedup_vs_same_step": [m * t_same / t for m, t in zip(ms, ts)],
            "speedup_over_m": [t_same / t for t in ts],
            "fit_a_us": 1e6 * a,
            "fit_b_us_per_micro_step": 1e6 * b,
            "fit_r2": r2,
            "a_over_same_step": a / t_same,
            "b_over_same_step": b / t_same,
            "m_star_at_0.8m": m_star,
            "speedup_limit_T1_over_b": limit,
        }
    return result


def report(name: str, res: dict) -> None:
    print(f"{name}: same-step {res['same_step']['time_per_step_us']:.1f} us/step")
    for scheme, r in res["schemes"].items():
        pts = "  ".join(
            f"m={m}: {t:.1f} us ({s:.2f} m)"
            for m, t, s in zip(r["m"], r["time_per_macro_step_us"], r["speedup_over_m"])
        )
        print(f"  {scheme:22s} {pts}")
        print(
            f"  {'':22s} fit a = {r['fit_a_us']:.1f} us ({r['a_over_same_step']:.2f} x same-step), "
            f"b = {r['fit_b_us_per_micro_step']:.2f} us per micro-step ({100 * r['b_over_same_step']:.2f} % of a "
            f"same-step step), r2 {r['fit_r2']:.4f}; 0.8 m holds up to m* = {r['m_star_at_0.8m'] or float('nan'):.1f}, "
            f"speed-up at most T1/b = {r['speedup_limit_T1_over_b'] or float('nan'):.1f}"
        )


def plot(results: dict, path) -> None:
    """Per case: time per macro step against m with each scheme's fitted line, and the
    ``1.25 T_1`` budget under which the speed-up is at least 0.8 m."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(results), figsize=(5.5 * len(results), 4.2), squeeze=False)
    for ax, (name, res) in zip(axes[0], results.items()):
        t1 = res["same_step"]["time_per_step_us"]
        mmax = 1
        for k, (scheme, r) in enumerate(res["schemes"].items()):
            ms = np.asarray(r["m"], float)
            mmax = max(mmax, ms.max())
            ax.plot(ms, r["time_per_macro_step_us"], "o", color=f"C{k}", label=scheme)
            line = np.linspace(0, ms.max(), 50)
            ax.plot(
                line,
                r["fit_a_us"] + r["fit_b_us_per_micro_step"] * line,
                "-",
                color=f"C{k}",
                lw=1,
                label=f"  a = {r['fit_a_us']:.0f} us, b = {r['fit_b_us_per_micro_step']:.2f} us",
            )
        ax.axhline(t1, color="k", lw=0.8, ls="--", label=f"same-step step T1 = {t1:.0f} us")
        ax.axhline(1.25 * t1, color="k", lw=0.8, ls=":", label="1.25 T1: speed-up 0.8 m")
        ax.set_xlim(0, mmax * 1.05)
        ax.set_ylim(bottom=0)
        ax.set_xlabel("step ratio m")
        ax.set_ylabel("time per macro step (us)")
        ax.set_title(name)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", nargs="+", default=list(RATIOS), choices=list(RATIOS))
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--steps", type=int, default=None, help="macro steps per timed run (default: per case)")
    add_options(ap)
    args = ap.parse_args(argv)
    folder = results_dir(args)
    cases = ["solid-finer"] if args.smoke else args.cases
    results = {}
    for name in cases:
        ratios = (1, 2) if args.smoke else RATIOS[name]
        steps = 20 if args.smoke else (args.steps or STEPS[name])
        results[name] = measure(name, ratios, steps, 1 if args.smoke else args.repeats, args.smoke)
        results[name]["date"] = time.strftime("%Y-%m-%d %H:%M")
        report(name, results[name])
    previous = folder / "micro_steps.json"
    if not args.smoke and previous.exists():  # keep the cases not re-measured
        results = {**json.loads(previous.read_text()).get("cases", {}), **results}
    write("micro_steps", {"smoke": args.smoke, "repeats": args.repeats, "cases": results}, folder)
    plot(results, folder / "micro_steps.png")


if __name__ == "__main__":
    main()

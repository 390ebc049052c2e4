"""Dam-break front against Martin & Moyce (1952) at several resolutions (float32).

    python benchmarks/dam_break_resolution.py [--dx 0.01 0.005 0.0025] [--t-end 0.26] [--smoke] [--results DIR]

Writes ``benchmarks/results/dam_break_resolution.json`` and ``.png`` (Z = z/a against
T = t sqrt(2g/a), with the published points; ``--smoke``: dx = 0.02 m to 0.12 s, to a
temporary folder).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys

import numpy as np


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dx", type=float, nargs="+", default=[0.01, 0.005, 0.0025])
    ap.add_argument("--t-end", type=float, default=0.26, help="s (T = 3 at 0.259 s)")
    sys.path.insert(0, os.path.dirname(__file__))
    from _common import add_options, results_dir, write

    add_options(ap)
    args = ap.parse_args(argv)
    if args.smoke:
        args.dx, args.t_end = [0.02], 0.12
    folder = results_dir(args)

    import jax

    # as the CLI runs (64-bit indices and scalars, float32 arrays): the smoke run's program is
    # then that of the dam break in tests/test_compile_once.py, which the test session shares
    jax.config.update("jax_enable_x64", True)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from jaxfsi.reference import martin_moyce
    from jaxfsi.scenes import dam_break as db
    from jaxfsi.simulate import simulate_flow

    runs = []
    fig, ax = plt.subplots(figsize=(6, 4))
    for dx in args.dx:
        p = db.DamBreakParams(t_end=args.t_end)
        p = dataclasses.replace(p, fluid=dataclasses.replace(p.fluid, dx=dx))
        model, cfg, f0 = db.build(p)
        steps = db.steps(p, model)
        out = simulate_flow(model, cfg, f0, steps, chunk=500, monitor=db.monitor_fn(p), progress=False)
        r = out.records
        err = db.errors(p, r, None, r["t"])
        T = r["t"] * np.sqrt(2 * p.fluid.g / p.column_width)
        Z = r["front_position"] / p.column_width
        e = r["kinetic"] + r["internal"] + r["potential"]
        run = {
            "dx": dx,
            "particles": int(f0.x.shape[0]),
            "steps": steps,
            "dt": float(model.dt),
            **err,
            "Z_at_T": {f"{t:g}": float(np.interp(t, T, Z)) for t in (1.0, 1.5, 2.0, 2.5, 3.0)},
            "energy_loss_fraction": float((e[0] - e[-1]) / abs(e[0] - np.min(r["potential"]))),
            "wall_time_s": out.wall_time_s,
            "compile_time_s": out.compile_time_s,
            "list_builds_per_step": out.builds / steps,
            "reallocations": out.reallocations,
        }
        runs.append(run)
        print(
            f"dx = {dx:g} ({run['particles']} particles): front error max {err['front_error_max_T_le_3']:.3%}, "
            f"mean {err['front_error_mean_T_le_3']:.3%}; Z(T=3) = {run['Z_at_T']['3']:.3f}; "
            f"{run['wall_time_s']:.0f} s",
            flush=True,
        )
        ax.plot(T, Z, label=f"dx = {dx:g} m ({run['particles']} particles)")
    tt, zz = martin_moyce.data()
    ax.plot(tt, zz, "ko", label="Martin & Moyce 1952")
    ax.set_xlim(0, max(3.2, float(T[-1])))
    ax.set_ylim(1, 4.5)
    ax.set_xlabel("T = t sqrt(2g/a)")
    ax.set_ylabel("Z = z/a")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    payload = {"smoke": args.smoke, "scene": "dam-break", "precision": "float32", "runs": runs}
    path = write("dam_break_resolution", payload, folder)
    fig.savefig(path.with_suffix(".png"), dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()

"""Convergence of shock-1d against the exact solution (float64), at a fixed ratio of 10
particles per bar element and fixed h/dx, same-step scheme at the default CFL factors.

Two load levels: the paper's p0 = 20 MPa, where the linear-acoustic reference itself is only
accurate to ~0.25 % (finite interface motion and amplitude, v/c ~ 1e-3), and p0 = 0.2 MPa,
the linear regime, where the order of the scheme shows.

    python benchmarks/convergence_1d.py [--quick] [--smoke] [--results DIR]

Writes benchmarks/results/convergence_1d.json and convergence_1d.png (error against
resolution with the fitted orders; ``--smoke``: 100 and 200 particles to 0.2 ms, to a
temporary folder).
"""

from __future__ import annotations

import argparse
import dataclasses

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
from _common import add_options, results_dir, write  # noqa: E402

from jaxfsi.runner import run_scene  # noqa: E402
from jaxfsi.scenes import shock_1d as sc  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="three coarse levels only")
    ap.add_argument("--reconstruction", default="muscl", choices=["muscl", "first"])
    add_options(ap)
    args = ap.parse_args(argv)
    folder = results_dir(args)
    levels = [100, 200] if args.smoke else [100, 200, 400] if args.quick else [100, 200, 400, 1000, 2000]
    base = sc.Shock1DParams(snapshots=0, **({"t_end": 2e-4} if args.smoke else {}))
    studies = {}
    for p0 in (20e6, 0.2e6):
        rows = []
        for n in levels:
            p = dataclasses.replace(
                base,
                fluid=dataclasses.replace(
                    base.fluid, particles=n, reconstruction=sc.ReconstructionKind(args.reconstruction)
                ),
                solid=dataclasses.replace(base.solid, elements=n // 10),
                load=dataclasses.replace(base.load, p0=p0),
            )
            s = run_scene(sc.NAME, p, out=None, progress=False)
            rows.append(
                {
                    "particles": n,
                    "elements": n // 10,
                    "dt": s["dt_f"],
                    "steps": s["steps"],
                    "wall_time_s": s["wall_time_s"],
                    **s["errors"],
                    "energy_max_relative_increase": s["energy"]["max_relative_increase"],
                }
            )
            print(p0, rows[-1])
        dx = np.array([1.0 / r["particles"] for r in rows])
        orders = {}
        for key in ("displacement_l2", "pressure_l1", "pressure_l1_perturbation", "velocity_l1"):
            e = np.array([r[key] for r in rows])
            orders[key] = float(np.polyfit(np.log(dx), np.log(e), 1)[0])
        print("p0", p0, "fitted orders", orders)
        studies[f"p0={p0:g}"] = {"p0": p0, "levels": rows, "fitted_orders": orders}
    name = f"convergence_1d_{args.reconstruction}" if args.reconstruction != "muscl" else "convergence_1d"
    write(name, {"smoke": args.smoke, "reconstruction": args.reconstruction, "studies": studies}, folder)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True)
    for ax, (label, st) in zip(axes, studies.items()):
        dx = np.array([1.0 / r["particles"] for r in st["levels"]])
        for key in ("displacement_l2", "pressure_l1", "pressure_l1_perturbation"):
            e = np.array([r[key] for r in st["levels"]])
            ax.loglog(dx, e, "o-", label=f"{key} (order {st['fitted_orders'][key]:.2f})")
        ax.set_xlabel("dx (m)")
        ax.set_title(f"shock-1d, {label} Pa ({args.reconstruction})")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    axes[0].set_ylabel("relative error")
    fig.tight_layout()
    fig.savefig(folder / f"{name}.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()

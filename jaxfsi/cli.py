"""Command line: ``jaxfsi run SCENE [--set name=value ...] [--out DIR]``, ``jaxfsi show SCENE``,
``jaxfsi list``.

Bad parameters print one line on stderr and exit with status 2 (no traceback); a run that
stops on NaN or blow-up prints one line and exits with status 3, its files kept.
"""

from __future__ import annotations

import argparse
import json
import sys


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="jaxfsi", description="SPH-ALE / FE fluid-structure interaction in JAX")
    sub = ap.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a scene")
    run.add_argument("scene")
    run.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a parameter (repeatable), e.g. --set solid.E=2e11",
    )
    run.add_argument("--out", default=None, help="output directory (default: runs/SCENE)")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--no-plots", action="store_true", help="skip the figures")
    show = sub.add_parser("show", help="list a scene's parameters with units and defaults")
    show.add_argument("scene")
    sub.add_parser("list", help="list the scenes")
    return ap


def _fail(message: str, status: int) -> int:
    print(f"jaxfsi: error: {message}", file=sys.stderr)
    return status


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    # the CLI is an application: it may switch on float64 (the library never does)
    import jax

    jax.config.update("jax_enable_x64", True)
    from .scenes.params import apply_overrides, describe
    from .scenes.registry import SCENES, get

    try:
        if args.command == "list":
            for s in SCENES.values():
                print(f"{s.name:24s} {s.summary}")
            return 0
        scene = get(args.scene)
        params = apply_overrides(scene.params(), args.sets if args.command == "run" else [])
        if args.command == "show":
            rows = describe(params)
            w = max(len(r[0]) for r in rows)
            print(f"{'name':{w}s}  {'default':>12s}  {'unit':8s}  description")
            for name, value, unit, doc in rows:
                print(f"{name:{w}s}  {value:>12s}  {unit:8s}  {doc}")
            return 0
        if scene.kind == "fluid":  # 2-D fluid scenes (still-tank, dam-break)
            from .runner_fluid import run_fluid_scene as run_scene

            figures = "series.png, energy.png, frame.png, run.gif"
        else:
            from .runner import run_scene

            figures = "interface.png, energy.png"
        from .simulate import SimulationError

        out = args.out or f"runs/{scene.name}"
        try:
            summary = run_scene(scene.name, params, out, progress=not args.no_progress, plots=not args.no_plots)
        except SimulationError as err:
            return _fail(f"{err} (partial results in {out}/run.h5)", 3)
    except ValueError as err:
        return _fail(str(err), 2)
    keys = ("scene", "scheme", "m", "dt_f", "dt_s", "dt", "particles", "steps", "precision", "dtype")
    brief = {k: summary[k] for k in (*keys, "wall_time_s", "compile_time_s") if k in summary}
    print(json.dumps({**brief, "errors": summary["errors"], "energy": summary["energy"]}, indent=2))
    print(f"wrote {out}/run.h5, {out}/summary.json" + ("" if args.no_plots else f", {figures}"))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Command line: ``jaxfsi run SCENE [--set name=value ...] [--out DIR]``, ``jaxfsi run SCENE
--resume DIR [--set t_end=T]``, ``jaxfsi show SCENE``,
``jaxfsi list``, ``jaxfsi identify SCENE --data FILE.h5 --fit NAME[=GUESS] ... [--starts K]``,
``jaxfsi sweep SCENE --vary NAME=LO:HI:N ... --out DIR`` (:mod:`jaxfsi.cli_sweep`).

Bad parameters print one line on stderr and exit with status 2 (no traceback); a run that
stops on NaN or blow-up prints one line and exits with status 3, its files kept.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings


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
    run.add_argument(
        "--resume",
        default=None,
        metavar="DIR",
        help="continue the run in DIR from the last checkpoint of DIR/run.h5, with its parameters, "
        "to its t_end or to the one given by --set t_end=T (nothing else may be set)",
    )
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--no-plots", action="store_true", help="skip the figures")
    run.add_argument(
        "--no-cache",
        action="store_true",
        help="no persistent compilation cache (default: $JAXFSI_CACHE_DIR, else ~/.cache/jaxfsi/xla; "
        "JAXFSI_CACHE_DIR=off also turns it off)",
    )
    show = sub.add_parser("show", help="list a scene's parameters with units and defaults")
    show.add_argument("scene")
    sub.add_parser("list", help="list the scenes")
    _identify_parser(sub)
    from . import cli_sweep

    cli_sweep.add_parser(sub)
    return ap


def _identify_parser(sub) -> None:
    idf = sub.add_parser(
        "identify",
        help="fit parameters to the /series/ of a run file",
        description="Fit physical parameters of SCENE to a monitored series of a run file (its /series/ "
        "group); the other parameters come from the file's attributes, then --set. Writes identify.json, "
        "fit.png and misfit.png.",
    )
    idf.add_argument("scene")
    idf.add_argument("--data", required=True, metavar="FILE.h5", help="run file written by `jaxfsi run`")
    idf.add_argument(
        "--fit",
        action="append",
        default=[],
        required=True,
        metavar="NAME[=GUESS]",
        help="parameter to fit (repeatable), e.g. --fit solid.E=3e10; default guess: the file's value",
    )
    idf.add_argument(
        "--bounds", action="append", default=[], metavar="NAME=LO:HI", help="bounds (default: guess/10 .. guess*10)"
    )
    idf.add_argument("--linear", action="append", default=[], metavar="NAME", help="fit NAME itself, not its log")
    idf.add_argument("--series", default="interface_displacement", help="monitored series to fit")
    idf.add_argument("--noise", default="auto", help="noise standard deviation of the series (auto: estimated)")
    idf.add_argument("--method", default="gauss-newton", choices=["gauss-newton", "lbfgs", "adam"])
    idf.add_argument(
        "--starts", type=int, default=1, help="starting points fitted as one batch (Gauss-Newton; default 1)"
    )
    idf.add_argument("--loss", default="least-squares", choices=["least-squares", "huber"])
    idf.add_argument("--max-iterations", type=int, default=None)
    idf.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE")
    idf.add_argument("--out", default=None, help="output directory (default: runs/SCENE-identify)")
    idf.add_argument("--no-plots", action="store_true", help="skip the figures")


def _number(text: str, what: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"{what} must be a number (got {text!r})") from None


def _identify(args, scene) -> int:
    from .diff import LBFGS, Adam, FitParameter, GaussNewton, Huber, LeastSquares, identify
    from .diff.data import read_observation, read_params
    from .scenes.params import apply_overrides

    guesses: dict[str, float | None] = {}
    for item in args.fit:
        name, _, guess = item.partition("=")
        guesses[name.strip()] = _number(guess, f"--fit {name} guess") if guess else None
    bounds: dict[str, tuple[float, float]] = {}
    for item in args.bounds:
        name, eq, rng = item.partition("=")
        lo, colon, hi = rng.partition(":")
        if not eq or not colon:
            raise ValueError(f"--bounds expects NAME=LO:HI (got {item!r})")
        if name.strip() not in guesses:
            raise ValueError(f"--bounds {name.strip()}: not a fitted parameter (give --fit {name.strip()})")
        bounds[name.strip()] = (_number(lo, f"lower bound of {name}"), _number(hi, f"upper bound of {name}"))
    fit = [
        FitParameter(
            n,
            initial=g,
            lower=bounds.get(n, (None, None))[0],
            upper=bounds.get(n, (None, None))[1],
            log=n not in args.linear,
        )
        for n, g in guesses.items()
    ]
    noise = None if args.noise.strip().lower() == "auto" else _number(args.noise, "--noise")
    obs = read_observation(args.data, args.series, noise, scene=scene.name)
    params = apply_overrides(read_params(args.data, scene.params), args.sets)
    kw = {} if args.max_iterations is None else {"max_iterations": args.max_iterations}
    method = {"gauss-newton": GaussNewton, "lbfgs": LBFGS, "adam": Adam}[args.method](**kw)
    loss = Huber() if args.loss == "huber" else LeastSquares()
    result = identify(scene.name, params, fit, obs, method=method, loss=loss, starts=args.starts)
    out = args.out or f"runs/{scene.name}-identify"
    paths = result.save(out, plots=not args.no_plots)
    brief = result.to_json()
    brief.pop("history")
    print(json.dumps(brief, indent=2))
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def _fail(message: str, status: int) -> int:
    print(f"jaxfsi: error: {message}", file=sys.stderr)
    return status


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    # warnings (e.g. a compilation cache that cannot be written) as one line each
    warnings.formatwarning = lambda message, category, *a, **k: f"jaxfsi: warning: {message}\n"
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
        if args.command == "sweep":
            from . import cli_sweep

            return cli_sweep.main(args)
        scene = get(args.scene)
        if args.command == "identify":
            return _identify(args, scene)
        resume = args.resume if args.command == "run" else None
        if resume is not None and args.out is not None and args.out != resume:
            raise ValueError(f"--resume {resume} writes into {resume}; leave out --out (got --out {args.out})")
        params = apply_overrides(scene.params(), args.sets if args.command == "run" and resume is None else [])
        if args.command == "show":
            rows = describe(params)
            w = max(len(r[0]) for r in rows)
            print(f"{'name':{w}s}  {'default':>12s}  {'unit':8s}  description")
            for name, value, unit, doc in rows:
                print(f"{name:{w}s}  {value:>12s}  {unit:8s}  {doc}")
            return 0
        from .runner import resume_scene, run_scene

        if scene.kind == "fluid":  # 2-D fluid scenes (still-tank, dam-break)
            figures = "series.png, energy.png, frame.png, run.gif"
        else:
            figures = "interface.png, energy.png"
            if scene.dimension == 2:
                figures += ", frame.png, run.gif, run.xdmf"
            if scene.figures is not None:
                figures += " and the scene's own figures"
        from .simulate import SimulationError

        out = resume or args.out or f"runs/{scene.name}"
        kw = {"progress": not args.no_progress, "plots": not args.no_plots, "cache": not args.no_cache}
        try:
            if resume is not None:
                summary = resume_scene(scene.name, out, args.sets, **kw)
            else:
                summary = run_scene(scene.name, params, out, **kw)
        except SimulationError as err:
            return _fail(f"{err} (partial results in {out}/run.h5)", 3)
    except ValueError as err:
        return _fail(str(err), 2)
    keys = ("scene", "scheme", "m", "dt_f", "dt_s", "dt", "particles", "steps", "precision", "dtype")
    brief = {k: summary[k] for k in (*keys, "wall_time_s", "compile_time_s", "compile_cache") if k in summary}
    print(json.dumps({**brief, "errors": summary["errors"], "energy": summary["energy"]}, indent=2))
    print(f"wrote {out}/run.h5, {out}/summary.json" + ("" if args.no_plots else f", {figures}"))
    return 0


if __name__ == "__main__":
    sys.exit(main())

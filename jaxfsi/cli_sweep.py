"""Command line of sweeps: ``jaxfsi sweep SCENE --vary NAME=LO:HI:N [--log] [--vary ...]
[--values NAME=a,b,c] [--set NAME=VALUE ...] --out DIR``.

``--vary`` gives ``N`` values from ``LO`` to ``HI`` (both included), evenly spaced, or
geometrically when ``--log`` follows it (it applies to the ``--vary`` just before it);
``--values`` lists them. Several axes make a grid (every combination). The members run as
one compiled program, the batch split over every visible device (``--devices N``: the first
``N``), at most ``--max-batch`` members at a time. Writes ``DIR/sweep.h5``,
``DIR/summary.json`` and ``DIR/sweep.png`` (:mod:`jaxfsi.sweep.output`).

A bad or structural parameter (counts, options, ``m``, the scheme) prints one line and
exits with status 2; a member that stops on NaN or blow-up, one line and status 3.
"""

from __future__ import annotations

import argparse
import json
import sys


class _Vary(argparse.Action):
    def __call__(self, parser, namespace, values, option_string=None):
        axes = list(getattr(namespace, self.dest, None) or [])
        axes.append(["range", values, False])
        setattr(namespace, self.dest, axes)


class _Values(argparse.Action):
    def __call__(self, parser, namespace, values, option_string=None):
        axes = list(getattr(namespace, self.dest, None) or [])
        axes.append(["values", values, False])
        setattr(namespace, self.dest, axes)


class _Log(argparse.Action):
    def __init__(self, option_strings, dest, **kw):
        super().__init__(option_strings, dest, nargs=0, **kw)

    def __call__(self, parser, namespace, values, option_string=None):
        axes = getattr(namespace, self.dest, None) or []
        if not axes or axes[-1][0] != "range":
            parser.error("--log applies to the --vary just before it (give --vary NAME=LO:HI:N first)")
        axes[-1][2] = True


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to ``subparsers`` (of :mod:`jaxfsi.cli`)."""
    sw = subparsers.add_parser(
        "sweep",
        help="run many members of a scene, varying physical parameters, as one compiled program",
        description=__doc__.split("\n\n")[1],
    )
    sw.add_argument("scene")
    sw.add_argument(
        "--vary", dest="axes", action=_Vary, metavar="NAME=LO:HI:N", help="N values from LO to HI (repeatable)"
    )
    sw.add_argument("--log", dest="axes", action=_Log, help="geometric spacing for the --vary just before")
    sw.add_argument("--values", dest="axes", action=_Values, metavar="NAME=a,b,c", help="listed values (repeatable)")
    sw.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE", help="a fixed parameter")
    sw.add_argument("--out", default=None, help="output directory (default: runs/SCENE-sweep)")
    sw.add_argument("--max-batch", type=int, default=None, help="at most this many members at a time")
    sw.add_argument("--devices", type=int, default=None, help="split the batch over the first N devices (default all)")
    sw.add_argument("--no-progress", action="store_true", help="no progress bar")
    sw.add_argument("--no-plots", action="store_true", help="skip sweep.png")
    sw.set_defaults(axes=None)
    return sw


def _number(text: str, what: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"{what} must be a number (got {text!r})") from None


def parse_axes(items) -> list:
    """``[kind, text, log]`` entries of the parser as :class:`~jaxfsi.sweep.grid.Range` /
    :class:`~jaxfsi.sweep.grid.Values` (``ValueError`` naming the option for bad text)."""
    from .sweep.grid import Range, Values

    if not items:
        raise ValueError("give at least one --vary NAME=LO:HI:N or --values NAME=a,b,c")
    axes = []
    for kind, text, log in items:
        name, eq, rest = text.partition("=")
        name = name.strip()
        if kind == "range":
            parts = rest.split(":")
            if not eq or not name or len(parts) != 3:
                raise ValueError(f"--vary expects NAME=LO:HI:N (got {text!r})")
            n = _number(parts[2], f"--vary {name} N")
            if not n.is_integer():
                raise ValueError(f"--vary {name} N must be an integer >= 1 (got {parts[2]!r})")
            lo, hi = _number(parts[0], f"--vary {name} LO"), _number(parts[1], f"--vary {name} HI")
            axes.append(Range(name, lo, hi, int(n), log=log))
        else:
            if not eq or not name or not rest.strip():
                raise ValueError(f"--values expects NAME=a,b,c (got {text!r})")
            axes.append(Values(name, tuple(_number(v, f"--values {name}") for v in rest.split(","))))
    return axes


def main(args: argparse.Namespace) -> int:
    """Run the sweep of ``args`` (parsed by :func:`add_parser`'s subcommand); the exit status."""
    # the CLI is an application: it may switch on float64 (the library never does)
    import jax

    jax.config.update("jax_enable_x64", True)
    from .errors import SimulationError
    from .scenes.params import apply_overrides
    from .scenes.registry import get
    from .sweep import sweep
    from .sweep.output import summary

    out = args.out or f"runs/{args.scene}-sweep"
    try:
        scene = get(args.scene)
        params = apply_overrides(scene.params(), args.sets)
        axes = parse_axes(args.axes)
        kw = {"max_batch": args.max_batch, "devices": args.devices}
        result = sweep(scene.name, params, axes, out=out, progress=not args.no_progress, plots=not args.no_plots, **kw)
    except SimulationError as err:
        print(f"jaxfsi: error: {err}", file=sys.stderr)
        return 3
    except ValueError as err:
        print(f"jaxfsi: error: {err}", file=sys.stderr)
        return 2
    s = summary(result)
    keys = ("scene", "scheme", "m", "dt_f", "dt_s", "steps", "batch", "device_count", "pieces")
    brief = {k: s[k] for k in (*keys, "compile_time_s", "wall_time_s", "runs_per_s")}
    print(json.dumps(brief, indent=2))
    files = f"{out}/sweep.h5, {out}/summary.json" + ("" if args.no_plots else f", {out}/sweep.png")
    print(f"wrote {files}")
    return 0

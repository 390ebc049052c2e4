"""One 2-D run split over several devices (jaxfsi.partition: the particle axis over a device
mesh, XLA's automatic partitioning) against the same run on one device: the largest
difference of the final state, and the stepping time per step of both.

    python benchmarks/partition_2d.py [--devices 4] [--dx 0.01 0.005 0.0025] [--t-end 0.02]
    python benchmarks/partition_2d.py --smoke [--results DIR]   # the dam break at dx = 2 cm

The smoke run's case is that of tests/test_partition.py (the same compiled programs, which
the test session's compilation cache then holds once; conftest.py schedules the two together).

Each case runs in a child process that sees ``--devices`` devices: the visible accelerators,
or on the CPU that many forced host devices (``--xla_force_host_platform_device_count``,
which share the machine's cores: they show what the partitioner's gathers cost, never a
speed-up). In the child the case runs through :func:`jaxfsi.simulate.simulate_flow` (the
dam break, float32) or :func:`jaxfsi.simulate.simulate` (the elastic wall, its default
scheme), first with ``devices=1`` and then with ``devices=D``, each twice: the second run's
stepping time (compile excluded; the same compiled programs) is the one reported.
Writes benchmarks/results/partition_2d.json.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

from _common import add_options, results_dir, write


def child(scene: str, dx: float, t_end: float, devices: int) -> dict:
    """Run ``scene`` at ``dx`` (m) to ``t_end`` (s) on 1 and on ``devices`` devices."""
    import dataclasses

    import jax
    import numpy as np

    from jaxfsi.scenes import dam_break as db
    from jaxfsi.scenes import dam_break_elastic_wall as dbw
    from jaxfsi.scenes.registry import get
    from jaxfsi.simulate import simulate, simulate_flow

    def run(d):
        if scene == "dam-break":
            p = db.DamBreakParams(t_end=t_end, snapshots=0)
            p = dataclasses.replace(p, fluid=dataclasses.replace(p.fluid, dx=dx))
            model, cfg, f0 = db.build(p)
            steps, monitor = db.steps(p, model), get(scene).monitor(p)  # what `jaxfsi run` steps
            outs = [simulate_flow(model, cfg, f0, steps, monitor=monitor, progress=False, devices=d) for _ in range(2)]
            fluid = outs[-1].state.fluid
            extra = {}
        else:
            p = dbw.DamBreakElasticWallParams(t_end=t_end, snapshots=0)
            p = dataclasses.replace(p, fluid=dataclasses.replace(p.fluid, dx=dx))
            model, scheme, f0, s0 = dbw.build(p)
            steps = dbw.steps(p, scheme)
            outs = [simulate(model, scheme, f0, s0, steps, progress=False, devices=d) for _ in range(2)]
            fluid = outs[-1].state.fluid
            extra = {"u": np.asarray(outs[-1].state.solid.u)}
        state = {"x": np.asarray(fluid.x), "v": np.asarray(fluid.v), "mass": np.asarray(fluid.mass), **extra}
        return state, steps, int(f0.x.shape[0]), outs[0].compile_time_s, outs[-1].wall_time_s, fluid.x.sharding

    one, steps, n, c1, w1, _ = run(1)
    many, _, _, cd, wd, sharding = run(devices)
    diff = {k: float(np.max(np.abs(many[k] - one[k])) / max(float(np.max(np.abs(one[k]))), 1e-30)) for k in one}
    return {
        "scene": scene,
        "dx": dx,
        "particles": n,
        "steps": steps,
        "devices": devices,
        "dtype": str(one["x"].dtype),
        "max_relative_difference": diff,
        "compile_s": {"1": c1, str(devices): cd},
        "ms_per_step": {"1": 1e3 * w1 / steps, str(devices): 1e3 * wd / steps},
        "slowdown": wd / w1,
        "final_sharding": str(sharding),
        "backend": jax.default_backend(),
    }


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--devices", type=int, default=4)
    ap.add_argument("--dx", type=float, nargs="+", default=[0.01, 0.005, 0.0025], help="dam-break spacings, m")
    ap.add_argument("--t-end", type=float, default=0.02, help="physical time of each run, s")
    ap.add_argument("--wall-dx", type=float, default=0.005, help="the elastic wall's spacing, m (0: not run)")
    ap.add_argument("--child", type=str, default=None, help=argparse.SUPPRESS)
    add_options(ap)
    args = ap.parse_args(argv)
    if args.child:
        scene, dx = args.child.split(",")
        print("RESULT " + json.dumps(child(scene, float(dx), args.t_end, args.devices)))
        return
    if args.smoke:
        args.dx, args.t_end, args.wall_dx = [0.02], 0.005, 0.0
    env = os.environ.copy()
    env["XLA_FLAGS"] = f"{env.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count={args.devices}".strip()
    cases = [("dam-break", dx) for dx in args.dx] + ([("dam-break-elastic-wall", args.wall_dx)] if args.wall_dx else [])
    rows = []
    for scene, dx in cases:
        cmd = [sys.executable, __file__, "--child", f"{scene},{dx!r}", "--devices", str(args.devices)]
        cmd += ["--t-end", str(args.t_end)]
        out = subprocess.run(cmd, capture_output=True, text=True, env=env)
        line = [ln for ln in out.stdout.splitlines() if ln.startswith("RESULT ")]
        if out.returncode or not line:
            raise RuntimeError(f"{scene} at dx {dx} failed:\n{out.stderr[-3000:]}")
        r = json.loads(line[0][7:])
        worst = max(r["max_relative_difference"].values())
        print(
            f"{scene:>24s} N = {r['particles']:>7d}: {r['devices']} devices {r['ms_per_step'][str(args.devices)]:.2f} "
            f"ms/step against {r['ms_per_step']['1']:.2f} on one ({r['slowdown']:.2f}x), largest relative "
            f"difference {worst:.2e}",
            flush=True,
        )
        rows.append(r)
    write("partition_2d", {"smoke": args.smoke, "t_end_s": args.t_end, "cases": rows}, results_dir(args))


if __name__ == "__main__":
    main()

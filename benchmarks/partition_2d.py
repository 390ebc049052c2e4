"""One 2-D run split over several devices against the same run on one device: the largest
difference of the final state, and the stepping time per step of both, for each way of
splitting (jaxfsi.partition.Decomposition): ``partitioner`` (the particle axis over a device
mesh, XLA's automatic partitioning) and ``slabs`` (spatial slabs with halo exchange,
jaxfsi.fluid.slabs; fluid-only scenes).

    python benchmarks/partition_2d.py [--devices 4] [--dx 0.01 0.005 0.0025 0.00125] [--t-end 0.02]
    python benchmarks/partition_2d.py --smoke [--results DIR]   # dx = 2 cm partitioner, 5 mm slabs

The smoke run's cases are those of tests/test_partition.py (the partitioner at dx = 2 cm)
and tests/test_slabs.py (slabs at 5 mm): the same compiled programs, which the test
session's compilation cache then holds once (conftest.py schedules the three together).

Each case runs in a child process that sees ``--devices`` devices: the visible accelerators,
or on the CPU that many forced host devices (``--xla_force_host_platform_device_count``,
which share the machine's cores: they show what the communication and the halo's extra
work cost, never a speed-up). In the child the case runs through
:func:`jaxfsi.simulate.simulate_flow` (the dam break, float32) or
:func:`jaxfsi.simulate.simulate` (the elastic wall, its default scheme, partitioner only),
first with ``devices=1`` and then with ``devices=D``, each twice: the second run's stepping
time (compile excluded; the same compiled programs) is the one reported. A slab layout whose
inner slabs are narrower than the halo is reported as not run (``slabs_error``).
Writes benchmarks/results/partition_2d.json.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

from _common import add_options, results_dir, write


def child(scene: str, dx: float, t_end: float, devices: int, decomposition: str) -> dict:
    """Run ``scene`` at ``dx`` (m) to ``t_end`` (s) on 1 and on ``devices`` devices."""
    import dataclasses

    import jax
    import numpy as np

    from jaxfsi.fluid import slabs
    from jaxfsi.partition import Decomposition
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
            how = Decomposition(decomposition)
            kw = {"monitor": monitor, "progress": False, "devices": d, "decomposition": how}
            outs = [simulate_flow(model, cfg, f0, steps, **kw) for _ in range(2)]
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
        placed = str(getattr(fluid.x, "sharding", "host arrays (gathered from the slabs)"))
        return state, steps, int(f0.x.shape[0]), outs[0].compile_time_s, outs[-1].wall_time_s, placed

    one, steps, n, c1, w1, _ = run(1)
    row = {"scene": scene, "dx": dx, "particles": n, "steps": steps, "devices": devices, "decomposition": decomposition}
    row.update({"dtype": str(one["x"].dtype), "backend": jax.default_backend()})
    if decomposition == "slabs":
        p = dataclasses.replace(db.DamBreakParams(), fluid=dataclasses.replace(db.DamBreakParams().fluid, dx=dx))
        model, cfg, f0 = db.build(p)
        try:
            plan = slabs.plan(cfg, np.asarray(f0.x), devices)
        except ValueError as e:  # inner slabs narrower than the halo: not run
            row.update({"compile_s": {"1": c1}, "ms_per_step": {"1": 1e3 * w1 / steps}, "slabs_error": str(e)})
            return row
        # the buffers of the start against the particles a device owns: the halo's extra work
        row["slab_plan"] = {"capacity": plan.capacity, "halo_capacity": plan.halo_capacity, "halo_m": float(plan.halo)}
        row["buffer_over_owned"] = plan.capacity / slabs.MARGIN / (n / devices)
    many, _, _, cd, wd, sharding = run(devices)
    diff = {k: float(np.max(np.abs(many[k] - one[k])) / max(float(np.max(np.abs(one[k]))), 1e-30)) for k in one}
    row.update(
        {
            "max_relative_difference": diff,
            "compile_s": {"1": c1, str(devices): cd},
            "ms_per_step": {"1": 1e3 * w1 / steps, str(devices): 1e3 * wd / steps},
            "slowdown": wd / w1,
            "final_sharding": str(sharding),
        }
    )
    return row


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--devices", type=int, default=4)
    ap.add_argument("--dx", type=float, nargs="+", default=[0.01, 0.005, 0.0025, 0.00125], help="dam-break spacings, m")
    ap.add_argument(
        "--decompositions", nargs="+", default=["partitioner", "slabs"], help="ways of splitting the dam break"
    )
    ap.add_argument("--t-end", type=float, default=0.02, help="physical time of each run, s")
    ap.add_argument("--wall-dx", type=float, default=0.005, help="the elastic wall's spacing, m (0: not run)")
    ap.add_argument("--child", type=str, default=None, help=argparse.SUPPRESS)
    add_options(ap)
    args = ap.parse_args(argv)
    if args.child:
        scene, dx, how = args.child.split(",")
        print("RESULT " + json.dumps(child(scene, float(dx), args.t_end, args.devices, how)))
        return
    cases = [("dam-break", dx, how) for dx in args.dx for how in args.decompositions]
    if args.wall_dx:
        cases.append(("dam-break-elastic-wall", args.wall_dx, "partitioner"))
    if args.smoke:
        cases, args.t_end = [("dam-break", 0.02, "partitioner"), ("dam-break", 0.005, "slabs")], 0.005
    env = os.environ.copy()
    env["XLA_FLAGS"] = f"{env.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count={args.devices}".strip()
    rows = []
    for scene, dx, how in cases:
        cmd = [sys.executable, __file__, "--child", f"{scene},{dx!r},{how}", "--devices", str(args.devices)]
        cmd += ["--t-end", str(args.t_end)]
        out = subprocess.run(cmd, capture_output=True, text=True, env=env)
        line = [ln for ln in out.stdout.splitlines() if ln.startswith("RESULT ")]
        if out.returncode or not line:
            raise RuntimeError(f"{scene} at dx {dx} failed:\n{out.stderr[-3000:]}")
        r = json.loads(line[0][7:])
        rows.append(r)
        if "slabs_error" in r:
            print(f"{scene:>24s} N = {r['particles']:>7d}: {how} not run ({r['slabs_error']})", flush=True)
            continue
        worst = max(r["max_relative_difference"].values())
        print(
            f"{scene:>24s} N = {r['particles']:>7d}: {how:>11s} on {r['devices']} devices "
            f"{r['ms_per_step'][str(args.devices)]:.2f} ms/step against {r['ms_per_step']['1']:.2f} on one "
            f"({r['slowdown']:.2f}x), largest relative difference {worst:.2e}",
            flush=True,
        )
    write("partition_2d", {"smoke": args.smoke, "t_end_s": args.t_end, "cases": rows}, results_dir(args))


if __name__ == "__main__":
    main()

"""2-D fluid throughput on the dam break: particle-steps per second, compile time, peak
memory, the neighbour-list rebuild policy, and a profile of one step.

    python benchmarks/fluid_2d.py                     # 10k, 40k, 160k particles, float32
    python benchmarks/fluid_2d.py --sizes 160000 1000000 --skins 0.3   # e.g. on a GPU
    python benchmarks/fluid_2d.py --smoke [--results DIR]   # 300 particles, a few steps

Each size is a sweep of ``--sweep`` lattice spacings near it (particle counts within a few
percent, half of them odd, half even: the XLA CPU code of the pair passes once depended on
the parity, docs/performance.md), each point in its own process (so its peak memory is its
own): a scan of ``--steps`` steps is compiled (compile time), run until the dam break has
advanced 100 steps (a moving, disordered state), then run ``--repeats`` times (median).
Per size the min, median and max rate over the sweep and their spread (max/min) are
reported. Memory per particle: the slope of the points' peak RSS against their particle
count (the process's fixed costs, the runtime, the compiler and Python, drop out; the peak
above the start, divided by N, is reported per point too and is mostly those fixed costs),
and XLA's own count of the compiled chunk's buffers. Writes
``benchmarks/results/fluid_2d.json``. Runs unchanged on a GPU (``jax[cuda]``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import time

A = 0.146  # column width, m (the column is A x 2A)


def dx_for(n: int) -> float:
    """Lattice spacing giving about ``n`` particles in the A x 2A column."""
    return A * math.sqrt(2.0 / n)


def lattice_count(dx: float) -> int:
    """Particles of the A x 2A column at spacing ``dx`` (as jaxfsi.fluid.geometry.lattice_block)."""
    return math.floor(A / dx + 1e-9) * math.floor(2.0 * A / dx + 1e-9)


def sweep_dx(n: int, points: int) -> list[float]:
    """``points`` spacings near ``dx_for(n)`` with distinct particle counts, half odd and half
    even (closest to ``n`` first)."""
    want = {1: points // 2, 0: points - points // 2}  # parity -> how many
    out, seen, j = [], set(), 0
    while any(want.values()) and j < 10_000:
        for sign in (1, -1) if j else (1,):
            dx = dx_for(n) * (1.0 + sign * 2e-3 * j)
            m = lattice_count(dx)
            if m not in seen and want[m % 2]:
                seen.add(m)
                want[m % 2] -= 1
                out.append(dx)
        j += 1
    return out


def _median(values: list[float]) -> float | None:
    return float(statistics.median(values)) if values else None


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _xla_bytes(compiled) -> dict:
    """XLA's buffer accounting of a compiled chunk (bytes): its arguments (state, lists,
    model), outputs and temporaries, and ``total`` = arguments + outputs + temporaries less
    what the outputs alias (the memory the chunk needs on its device, without the process's
    fixed costs: the runtime, the compiler, Python)."""
    ma = compiled.memory_analysis()
    out = {
        "arguments": int(ma.argument_size_in_bytes),
        "outputs": int(ma.output_size_in_bytes),
        "temporaries": int(ma.temp_size_in_bytes),
        "aliased": int(ma.alias_size_in_bytes),
    }
    out["total"] = out["arguments"] + out["outputs"] + out["temporaries"] - out["aliased"]
    return out


def marginal_memory(points: list[dict]) -> dict:
    """Memory per particle from the sweep's points: the least-squares slope of the peak RSS
    against the particle count (bytes per particle; the fixed costs, the same at every size,
    drop out) with its intercept (MB), and the median of XLA's own count per particle
    (:func:`_xla_bytes`) per size."""
    import numpy as np

    n = np.array([p["particles"] for p in points], dtype=float)
    mb = np.array([p["peak_rss_mb"] for p in points], dtype=float)
    out = {"points": len(points), "rss_slope_bytes_per_particle": None, "rss_intercept_mb": None}
    if len(set(n)) > 1 and n.max() > 1.5 * n.min():  # sizes far enough apart for a slope
        slope, intercept = np.polyfit(n, mb, 1)
        out["rss_slope_bytes_per_particle"] = float(slope * 2**20)
        out["rss_intercept_mb"] = float(intercept)
    by_size: dict = {}
    for p in points:
        by_size.setdefault(str(p.get("size", p["particles"])), []).append(p["xla_bytes_per_particle"])
    out["xla_bytes_per_particle_median"] = {k: float(np.median(v)) for k, v in by_size.items()}
    return out


def child(dx: float, skin: float, steps: int, repeats: int, profile: bool, pad_multiple: int | None = None) -> dict:
    """One measurement at lattice spacing ``dx`` (m) (runs in a subprocess)."""
    import dataclasses

    import jax
    import numpy as np

    from jaxfsi.fluid import flow, verlet
    from jaxfsi.scenes import dam_break as db

    base_mb = _rss_mb()
    p = db.DamBreakParams()
    p = dataclasses.replace(p, fluid=dataclasses.replace(p.fluid, dx=dx, skin=skin))
    model, cfg, f0 = db.build(p)
    if pad_multiple is not None:
        cfg = dataclasses.replace(cfg, pad_multiple=pad_multiple)
    n_particles = int(f0.x.shape[0])
    state = jax.jit(flow.init)(model, cfg, f0)

    def run_chunk(model, cfg, s, length):
        return jax.lax.scan(lambda c, _: (flow.step(model, cfg, c), None), s, None, length=length)[0]

    def compile_chunk(cfg, state):
        t0 = time.perf_counter()
        compiled = jax.jit(run_chunk, static_argnums=3).lower(model, cfg, state, steps).compile()
        return compiled, time.perf_counter() - t0

    compiled, compile_s = compile_chunk(cfg, state)
    done = 0
    while done < 100:  # 100 steps to a moving state; grow the lists if they overflowed
        new = compiled(model, cfg, state)
        if bool(new.lists.overflow):
            cfg = cfg.grown(jax.device_get(new.lists))
            state = dataclasses.replace(state, lists=jax.jit(verlet.build)(cfg, state.fluid.x, model.walls.rigid.x))
            compiled, compile_s = compile_chunk(cfg, state)
            continue
        state = dataclasses.replace(new, lists=verlet.clear_flags(new.lists))
        done += steps
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = compiled(model, cfg, state)
        jax.block_until_ready(out)
        times.append(time.perf_counter() - t0)
    builds = int(out.lists.builds)
    med = float(np.median(times))
    build = jax.jit(lambda x: verlet.build(cfg, x, model.walls.rigid.x))
    jax.block_until_ready(build(state.fluid.x))
    bt = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(build(state.fluid.x))
        bt.append(time.perf_counter() - t0)
    xla = _xla_bytes(compiled)
    res = {
        "particles": n_particles,
        "padded_to": int(state.lists.pairs.idx.shape[1]),
        "pad_multiple": cfg.pad_multiple,
        "neighbour_build_s": float(np.median(bt)),
        "dx": dx,
        "skin_over_h": skin,
        "capacities": list(cfg.capacities),
        "steps_timed": steps,
        "run_times_s": times,
        "median_s": med,
        "particle_steps_per_s": n_particles * steps / med,
        "ns_per_particle_step": med / (n_particles * steps) * 1e9,
        "compile_s": compile_s,
        "list_builds_per_step": builds / steps,
        "overflow": bool(out.lists.overflow),
        "xla_bytes": xla,
        "xla_bytes_per_particle": xla["total"] / n_particles,
        "peak_rss_mb": _rss_mb(),
        "baseline_rss_mb": base_mb,
        "bytes_per_particle": (_rss_mb() - base_mb) * 2**20 / n_particles,
        "load_average_1min": os.getloadavg()[0],  # the machine's load while this point ran
        "backend": jax.default_backend(),
        "dtype": str(f0.x.dtype),
    }
    if profile:
        res["profile_ms"] = _profile(model, cfg, state, build, 1e3 * med / steps)
    return res


def policy_child(n: int, skin: float, t_end: float) -> dict:
    """A whole dam-break run to ``t_end`` (simulate_flow): the rebuild rate of a skin."""
    import dataclasses

    from jaxfsi.scenes import dam_break as db
    from jaxfsi.simulate import simulate_flow

    p = db.DamBreakParams(t_end=t_end)
    p = dataclasses.replace(p, fluid=dataclasses.replace(p.fluid, dx=dx_for(n), skin=skin))
    model, cfg, f0 = db.build(p)
    steps = db.steps(p, model)
    out = simulate_flow(model, cfg, f0, steps, chunk=steps // 4 + 1, progress=False)
    n_p = int(f0.x.shape[0])
    return {
        "particles": n_p,
        "skin_over_h": skin,
        "t_end_s": t_end,
        "steps": steps,
        "list_builds_per_step": out.builds / steps,
        "capacities": list(out.cfg.capacities),
        "reallocations": out.reallocations,
        "wall_time_s": out.wall_time_s,
        # None where every chunk call also loaded or compiled a program (a smoke run's few
        # steps with a warm persistent cache): no stepping time was measured
        "particle_steps_per_s": n_p * steps / out.wall_time_s if out.wall_time_s > 0 else None,
    }


def _profile(model, cfg, state, build, step_ms: float) -> dict:
    """Median time (ms) of each part of one step, each compiled on its own (``build``: the
    compiled list build of ``cfg``, positions -> lists); ``whole_step`` is ``step_ms``, the
    measured chunk's median per step (the same program as the throughput, not compiled again)."""
    import jax
    import numpy as np

    from jaxfsi.fluid import boundary, padding
    from jaxfsi.fluid import rates as fr

    m, lists = model.fluid, state.lists
    f = padding.pad_state(state.fluid, padding.width(lists.pairs))  # the passes run padded
    facets = boundary.assemble_facets(boundary.no_facets(2, f.x.dtype), model.walls, f)

    def t(fn, *args):
        """Median time of the compiled ``fn`` on ``args`` (7 calls after a warm-up), ms."""
        jax.block_until_ready(fn(*args))
        ts = []
        for _ in range(7):
            t0 = time.perf_counter()
            jax.block_until_ready(fn(*args))
            ts.append(time.perf_counter() - t0)
        return float(np.median(ts)) * 1e3

    # each part compiled once: the same program gives the next part's inputs and its timing
    gradient_pass = jax.jit(lambda s: fr.particle_fields(m, s, lists.pairs))
    facet_relation = jax.jit(lambda s, fl: fr.facet_relation(m, s, fl, facets, lists.facets, lists.pairs))
    fields = gradient_pass(f)
    relation = facet_relation(f, fields)
    v0 = jax.numpy.zeros(facets.count, f.x.dtype)
    c = jax.jit(lambda s, fl, r: fr._correction(m, s, lists.pairs, fl, r))(f, fields, relation)

    def _flux(s, fl, c, r):
        fix = lambda v: fr._apply_correction(c, lists.facets, v, False)  # noqa: E731
        return fr._pair_flux(m, s, fl, lists.pairs, fix, fr._slope_fix(m, s, lists.pairs, fl, r, fix))

    flux_pass = jax.jit(_flux)
    return {
        "neighbour_build": t(build, state.fluid.x),
        "gradient_pass": t(gradient_pass, f),
        "facet_relation": t(facet_relation, f, fields),
        "flux_pass": t(flux_pass, f, fields, c, relation),
        "stage_rates_with_walls": t(
            jax.jit(lambda s, fl, r: fr.stage_rates(m, s, lists.pairs, fl, facets, r, v0, slice(0, 0))),
            f,
            fields,
            relation,
        ),
        "whole_step_fixed_lists": t(
            jax.jit(lambda s: boundary.rk2_step(m, lists.pairs, model.walls, s, model.dt, lists.facets)), f
        ),
        "whole_step": step_ms,
    }


def main(argv=None) -> None:
    sys.path.insert(0, os.path.dirname(__file__))
    from _common import add_options, results_dir, write

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10_000, 40_000, 160_000])
    ap.add_argument("--skins", type=float, nargs="+", default=[0.3], help="Verlet skin / h values")
    ap.add_argument("--sweep", type=int, default=8, help="lattice spacings per size (half odd, half even counts)")
    ap.add_argument(
        "--pad-multiple", type=int, default=None, help="particle-axis padding (default: the scenes'; 1 shows the cliff)"
    )
    ap.add_argument("--policy-size", type=int, default=5_000, help="size of the whole runs comparing skins")
    ap.add_argument("--policy-t-end", type=float, default=0.15, help="physical time of those runs, s")
    ap.add_argument("--policy-skins", type=float, nargs="*", default=[0.0, 0.15, 0.3, 0.5])
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--profile-size", type=int, default=40_000)
    ap.add_argument("--out", default="fluid_2d")
    ap.add_argument("--child", type=str, default=None, help=argparse.SUPPRESS)
    add_options(ap)
    args = ap.parse_args(argv)
    if args.smoke:
        args.sizes, args.skins, args.policy_size, args.policy_t_end, args.policy_skins = [300], [0.3], 300, 0.02, [0.3]
        args.steps, args.repeats, args.profile_size, args.sweep = 5, 1, 300, 1
    if args.child:
        kind, n, skin, profile = args.child.split(",")
        if kind == "policy":
            res = policy_child(int(n), float(skin), args.policy_t_end)
        else:
            res = child(float(n), float(skin), args.steps, args.repeats, profile == "1", args.pad_multiple)
        print("RESULT " + json.dumps(res))
        return

    def run_child(spec):
        if args.smoke:  # in this process: the smoke mode checks that the code runs, not its memory
            kind, n, skin, _ = spec.split(",")
            return policy_child(int(n), float(skin), args.policy_t_end)
        cmd = [sys.executable, __file__, "--child", spec, "--steps", str(args.steps)]
        cmd += ["--repeats", str(args.repeats), "--policy-t-end", str(args.policy_t_end)]
        out = subprocess.run(cmd, capture_output=True, text=True, env=os.environ.copy())
        line = [ln for ln in out.stdout.splitlines() if ln.startswith("RESULT ")]
        if out.returncode or not line:
            raise RuntimeError(f"{spec} failed:\n{out.stderr[-3000:]}")
        return json.loads(line[0][7:])

    def policy(skin):
        r = run_child(f"policy,{args.policy_size},{skin},0")
        print(
            f"whole run N = {r['particles']}, skin {skin:4.2f} h: {r['list_builds_per_step']:.3f} builds/step, "
            f"{r['particle_steps_per_s'] or float('nan'):.3g} particle-steps/s, capacities {r['capacities']}",
            flush=True,
        )
        return r

    def measure(dx, skin, profile=False):
        if args.smoke:  # in this process (see run_child)
            return _report(child(float(dx), float(skin), args.steps, args.repeats, profile, args.pad_multiple), skin)
        cmd = [sys.executable, __file__, "--child", f"size,{dx!r},{skin},{int(profile)}", "--steps", str(args.steps)]
        if args.pad_multiple is not None:
            cmd += ["--pad-multiple", str(args.pad_multiple)]
        cmd += ["--repeats", str(args.repeats)]
        out = subprocess.run(cmd, capture_output=True, text=True, env=os.environ.copy())
        line = [ln for ln in out.stdout.splitlines() if ln.startswith("RESULT ")]
        if out.returncode or not line:
            raise RuntimeError(f"dx {dx} skin {skin} failed:\n{out.stderr[-3000:]}")
        return _report(json.loads(line[0][7:]), skin)

    def _report(r, skin):
        print(
            f"N = {r['particles']:>8d}  skin {skin:4.2f} h  {r['particle_steps_per_s']:.3g} particle-steps/s "
            f"({r['ns_per_particle_step']:.0f} ns each)  compile {r['compile_s']:.1f} s  "
            f"builds/step {r['list_builds_per_step']:.2f}  peak {r['peak_rss_mb']:.0f} MB "
            f"({r['bytes_per_particle']:.0f} B/particle above baseline; XLA's count "
            f"{r['xla_bytes_per_particle']:.0f} B/particle)",
            flush=True,
        )
        return r

    policies = [policy(s) for s in args.policy_skins]
    sizes, sweeps = [], []
    for n in args.sizes:
        for s in args.skins:
            points = [
                measure(dx, s, profile=(k == 0 and n == args.profile_size and s == args.skins[0]))
                for k, dx in enumerate(sweep_dx(n, args.sweep))
            ]
            for r in points:
                r["size"] = n
            rates = sorted(r["particle_steps_per_s"] for r in points)
            sweeps.append(
                {
                    "size": n,
                    "skin_over_h": s,
                    "particles": [r["particles"] for r in points],
                    "rate_min": rates[0],
                    "rate_median": float(statistics.median(rates)),
                    "rate_max": rates[-1],
                    "spread_max_over_min": rates[-1] / rates[0],
                    "rate_odd_median": _median([r["particle_steps_per_s"] for r in points if r["particles"] % 2]),
                    "rate_even_median": _median([r["particle_steps_per_s"] for r in points if not r["particles"] % 2]),
                }
            )
            w = sweeps[-1]
            print(
                f"size {n}, skin {s:4.2f} h, {len(points)} counts {min(w['particles'])}..{max(w['particles'])}: "
                f"particle-steps/s min {w['rate_min']:.3g} median {w['rate_median']:.3g} max {w['rate_max']:.3g} "
                f"(spread {w['spread_max_over_min']:.2f}x; odd {w['rate_odd_median']}, even {w['rate_even_median']})",
                flush=True,
            )
            sizes += points
    rate = {p["skin_over_h"]: p["list_builds_per_step"] for p in policies}
    for r in sizes:  # the rebuild rate of a whole run (scale-free: skin and step both ~ dx)
        if r["skin_over_h"] in rate:
            extra = max(0.0, rate[r["skin_over_h"]] - r["list_builds_per_step"])
            per_step = r["median_s"] / r["steps_timed"] + extra * r["neighbour_build_s"]
            r["builds_per_step_whole_run"] = rate[r["skin_over_h"]]
            r["effective_particle_steps_per_s"] = r["particles"] / per_step
            print(f"N = {r['particles']}: with the whole run's rebuilds {r['effective_particle_steps_per_s']:.3g} ps/s")
    ns = [1e9 / w["rate_median"] for w in sweeps if w["skin_over_h"] == args.skins[0]]
    memory = marginal_memory([r for r in sizes if r["skin_over_h"] == args.skins[0]])
    slope = memory["rss_slope_bytes_per_particle"]
    print(
        f"memory per particle: peak RSS slope {slope if slope is None else round(slope)} B "
        f"(intercept {memory['rss_intercept_mb']} MB); XLA's count {memory['xla_bytes_per_particle_median']}",
        flush=True,
    )
    payload = {
        "scene": "dam-break",
        "precision": "float32",
        "pad_multiple": args.pad_multiple,
        "sweeps": sweeps,
        "sizes": sizes,
        "rebuild_policy": policies,
        "cost_ratio_largest_to_smallest": ns[-1] / ns[0] if len(ns) > 1 else None,
        "memory": memory,
        "profile_ms": next((r["profile_ms"] for r in sizes if "profile_ms" in r), None),
    }
    write(args.out, payload, results_dir(args))


if __name__ == "__main__":
    main()

"""Compile times of every scene: cold (empty persistent cache), warm (a second process with
the cache of the first), the size of the compiled step chunk (StableHLO ops) and the
stepping time per step.

Each measurement is a fresh process (``--child``), as a user's ``jaxfsi run`` is. The scenes
run at their default parameters to a short end time (the compiled chunk does not depend on
the end time: jaxfsi.hostloop.CHUNK_ROWS).

    python benchmarks/compile_times.py [--repeats 3]   # all five scenes -> benchmarks/results/compile_times.json
    python benchmarks/compile_times.py --smoke    # shock-1d, tiny, JSON to a temporary directory
    python benchmarks/compile_times.py --against ../old   # and a cold run of another checkout per round

``--against DIR``: a checkout of another version (``git worktree add ../old COMMIT``); every
round also runs each scene cold with that version's ``jaxfsi`` (imported from DIR), right
after the current one, and the JSON gets its cold compile and stepping beside the current
ones and their ratio. The machine's speed drifts by up to 2x within an hour, so a before and
after from separate runs of this script says little; interleaved, it does.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: per scene: overrides that keep the default structure but stop early (compile is unchanged)
SHORT = {
    "shock-1d": {"t_end": 2e-4},
    "still-tank": {"t_end": 0.05},
    "dam-break": {"t_end": 0.02},
    "hydrostatic-plate": {"t_end": 2e-3},
    "dam-break-elastic-wall": {"t_end": 0.01},
}
SMOKE = {"shock-1d": {"t_end": 1e-4, "fluid.particles": 100, "solid.elements": 10}}

#: the issue's cold-compile targets on 2 cores, s
TARGETS = {
    "shock-1d": 3.0,
    "still-tank": 8.0,
    "dam-break": 8.0,
    "hydrostatic-plate": 8.0,
    "dam-break-elastic-wall": 15.0,
}


#: why a scene's cold compile stays above its target (what the measurements of
#: docs/compilation.md found); printed with the largest parts of each miss
WHY = {
    "shock-1d": "the chunk is 182 fused kernels (and 122 copies) and the start 74; XLA CPU emits and "
    "LLVM-compiles each kernel (about 10-20 ms apiece on 2 cores); compile-for-speed flags cost 2-5x in stepping",
    "still-tank": "the 2-D fluid chunk (369 fused kernels at dx = 0.02 m: the RK2 stage traced once, the "
    "list rebuild, walls and near-wall corrections) is most of it; the start no longer builds lists",
    "dam-break": "as still-tank: the 2-D fluid chunk",
    "hydrostatic-plate": "the coupled chunk, the MGC start (the solid's response), and the scene build's "
    "one-off programs (the two fixed list builds, the solid's stability limit, the static reference solve)",
    "dam-break-elastic-wall": "the coupled chunk with moving lists and interface (~7,400 StableHLO ops) and "
    "the start (lists, stage cache, the GC operator)",
}


def what_is_left(name: str, by_function: dict[str, float], cold: float, target: float) -> str | None:
    """``None`` where the target is met, else the miss, its three largest parts and why."""
    if cold <= target:
        return None
    top = sorted(by_function.items(), key=lambda kv: -kv[1])[:3]
    parts = ", ".join(f"{k} {v:.1f} s" for k, v in top)
    return f"{cold - target:.1f} s over the {target:g} s target; largest parts: {parts}. Why: {WHY[name]}"


def hlo_ops(name: str, params) -> int:
    """StableHLO ops of the scene's compiled step chunk (lines that define a value)."""
    import jax.numpy as jnp

    from jaxfsi import simulate as sim
    from jaxfsi.hostloop import CHUNK_ROWS as rows
    from jaxfsi.scenes.registry import get

    scene = get(name)
    built = scene.build(params)
    if scene.kind == "fluid":
        model, cfg, f0 = built
        monitor = scene.monitor(params) if scene.monitor else None
        state, _ = sim._flow_start(model, cfg, monitor, f0)
        text = sim._flow_chunk.lower(model, cfg, monitor, state, jnp.int32(1), length=rows).as_text()
    else:
        model, scheme, f0, s0 = built
        program = scheme.traced_ratio()  # as the host loop's programs take it
        aux, state, _ = sim._coupled_start(model, program, f0, s0)
        text = sim._coupled_chunk.lower(model, program, aux, state, jnp.int32(1), length=rows).as_text()
    return sum(1 for line in text.splitlines() if " = " in line and not line.lstrip().startswith("//"))


def child(name: str, sets: dict, ops: bool) -> dict:
    import collections

    import jax

    jax.config.update("jax_enable_x64", True)
    by_name: dict[str, float] = collections.defaultdict(float)

    def on(event, duration, **kw):
        if event.startswith("/jax/core/compile/"):
            by_name[str(kw.get("fun_name", "?")).removeprefix("jit(").removesuffix(")")] += duration

    jax.monitoring.register_event_duration_secs_listener(on)
    from jaxfsi.runner import run_scene
    from jaxfsi.scenes.params import unflatten
    from jaxfsi.scenes.registry import get

    scene = get(name)
    params = unflatten(scene.params, sets)
    t0 = time.perf_counter()
    s = run_scene(name, params, None, progress=False, plots=False)
    res = {
        "total_s": time.perf_counter() - t0,
        "compile_time_s": s["compile_time_s"],
        "wall_time_s": s["wall_time_s"],
        "steps": s["steps"],
        "time_per_step_s": s["wall_time_s"] / s["steps"],
        "compile_cache": s["compile_cache"],
        "backend_compiles": s["backend_compiles"],
    }
    top = sorted(by_name.items(), key=lambda kv: -kv[1])
    res["compile_by_function_s"] = {k: round(v, 3) for k, v in top[:8]}
    res["compile_rest_s"] = round(sum(v for _, v in top[8:]), 3)
    if ops:
        res["hlo_ops"] = hlo_ops(name, params)
    return res


def measure(name: str, sets: dict, cache: Path | str, ops: bool, against: Path | None = None) -> dict:
    """One fresh process of ``child`` with the persistent cache at ``cache`` (or ``"off"``);
    ``against``: import ``jaxfsi`` from that checkout instead of this one."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("JAX_")}
    env["JAXFSI_CACHE_DIR"] = str(cache)
    if against is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(against), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    cmd = [sys.executable, __file__, "--child", name, "--sets", json.dumps(sets)] + (["--ops"] if ops else [])
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=3600)
    if p.returncode != 0:
        raise RuntimeError(f"{name}: {p.stderr[-2000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def _commit(tree: Path) -> str | None:
    """The commit checked out at ``tree`` (None if it is not a git checkout)."""
    p = subprocess.run(["git", "-C", str(tree), "rev-parse", "HEAD"], capture_output=True, text=True)
    return p.stdout.strip() or None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--smoke", action="store_true", help="shock-1d only, tiny; JSON to a temporary directory")
    ap.add_argument("--scenes", nargs="*", default=None)
    ap.add_argument("--repeats", type=int, default=3, help="cold/warm pairs per scene, interleaved (medians)")
    ap.add_argument("--out", default=None, help="JSON path (default: benchmarks/results/compile_times.json)")
    ap.add_argument("--against", type=Path, default=None, help="a checkout of another version, run cold beside")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--sets", default="{}", help=argparse.SUPPRESS)
    ap.add_argument("--ops", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.against is not None and not (args.against / "jaxfsi" / "__init__.py").is_file():
        ap.error(f"--against must be a checkout of jaxfsi (no jaxfsi/__init__.py in {args.against})")
    if args.child:
        print(json.dumps(child(args.child, json.loads(args.sets), args.ops)))
        return 0
    if args.smoke:
        args.repeats = 1
        args.against = args.against or HERE.parent  # the baseline's path, run against this checkout
    table = SMOKE if args.smoke else {k: v for k, v in SHORT.items() if not args.scenes or k in args.scenes}
    out = Path(args.out) if args.out else None
    if out is None:
        out = Path(tempfile.mkdtemp()) / "compile_times.json" if args.smoke else HERE / "results" / "compile_times.json"
    # rounds interleaved across the scenes (round r runs every scene once, cold then warm),
    # so that a machine whose speed drifts slows every scene alike; medians over the rounds
    runs: dict[str, list[tuple[dict, dict]]] = {name: [] for name in table}
    base: dict[str, list[dict]] = {name: [] for name in table}
    for r in range(args.repeats):
        for name, sets in table.items():
            with tempfile.TemporaryDirectory(prefix="jaxfsi-xla-") as cache:
                cold = measure(name, sets, Path(cache), ops=(r == 0))
                warm = measure(name, sets, Path(cache), ops=False)
            runs[name].append((cold, warm))
            c, w = cold["compile_time_s"], warm["compile_time_s"]
            line = f"round {r + 1}: {name:24s} cold {c:6.1f} s  warm {w:5.2f} s"
            if args.against is not None:
                base[name].append(measure(name, sets, "off", ops=False, against=args.against))
                line += f"  against: cold {base[name][-1]['compile_time_s']:6.1f} s"
            print(line, flush=True)
    rows = {}
    for name, sets in table.items():
        pairs = runs[name]
        colds = [c["compile_time_s"] for c, _ in pairs]
        warms = [w["compile_time_s"] for _, w in pairs]
        cold_s, warm_s = statistics.median(colds), statistics.median(warms)
        cold = min((c for c, _ in pairs), key=lambda c: abs(c["compile_time_s"] - cold_s))  # the median run
        warm = min((w for _, w in pairs), key=lambda w: abs(w["compile_time_s"] - warm_s))
        target = TARGETS[name]
        rows[name] = {
            "overrides": sets,
            "cold_compile_s": cold_s,
            "warm_compile_s": warm_s,
            "cold_runs_s": colds,
            "warm_runs_s": warms,
            "warm_cache": warm["compile_cache"],
            "backend_compiles": cold["backend_compiles"],
            "cold_compile_by_function_s": cold["compile_by_function_s"],
            "cold_compile_rest_s": cold["compile_rest_s"],
            "warm_compile_by_function_s": warm["compile_by_function_s"],
            "hlo_ops_step_chunk": pairs[0][0]["hlo_ops"],
            "time_per_step_s": {
                "cold_process": statistics.median(c["time_per_step_s"] for c, _ in pairs),
                "warm_process": statistics.median(w["time_per_step_s"] for _, w in pairs),
            },
            "steps": cold["steps"],
            "target_cold_s": target,
            "cold_target_met": cold_s <= target,
            "warm_target_met": warm_s <= 2.0,
            "cold_miss": what_is_left(name, cold["compile_by_function_s"], cold_s, target),
        }
        if args.against is not None:
            b_cold = statistics.median(b["compile_time_s"] for b in base[name])
            b_step = statistics.median(b["time_per_step_s"] for b in base[name])
            rows[name]["against"] = {
                "cold_compile_s": b_cold,
                "cold_runs_s": [b["compile_time_s"] for b in base[name]],
                "time_per_step_s": b_step,
                "backend_compiles": base[name][0]["backend_compiles"],
                "cold_ratio": cold_s / b_cold,
                "step_ratio": rows[name]["time_per_step_s"]["cold_process"] / b_step,
            }
        print(
            f"{name:24s} cold {cold_s:6.1f} s (runs {min(colds):.1f}-{max(colds):.1f})  warm {warm_s:5.2f} s"
            f" ({warm['compile_cache']})  hlo ops {rows[name]['hlo_ops_step_chunk']:6d}"
            f"  step {1e3 * rows[name]['time_per_step_s']['warm_process']:8.3f} ms",
            flush=True,
        )
    import jax

    doc = {
        "what": "compile time per scene: cold (empty persistent cache, fresh process) and warm (second process); "
        "medians of the interleaved rounds",
        "repeats": args.repeats,
        "machine": f"{os.cpu_count()} CPUs",
        "jax_version": jax.__version__,
        "date": time.strftime("%Y-%m-%d"),
        "scenes": rows,
    }
    if args.against is not None:
        doc["against"] = {"checkout": str(args.against.resolve()), "commit": _commit(args.against)}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Where a coupled macro step spends its time, part by part.

Each part of a macro step is compiled on its own and timed on the state after a few steps
(many evaluations inside one compiled loop, so no dispatch cost; the median of 3 such runs);
the whole step is timed as the compiled chunk of the host loop (256 steps). ``other`` is
the step less its parts (state updates, the predictor's advance, the scan's own cost, and
whatever a part costs more inside the chunk than alone). ``in_chunk`` attributes the chunk's
own kernel time to the parts instead: a profiler trace of the compiled chunk, each kernel
counted for the part whose name (:mod:`jaxfsi.profiling`) its instructions carry.
Parts, with how many times a macro step runs each:

- ``list_refresh``   Verlet check (and rebuild) of the particle and facet lists (moving interface only)
- ``geometry``       interface normals and lengths of the current configuration (moving only)
- ``prepare``        the scheme's operators (GC: ``B dt_s/2 M^-1 L_p``; moving: every step)
- ``fields``         a fluid gradient pass (the particle fields of a stage)
- ``relation``       the facet relation of a stage (seed eq. 3: every facet's ``g`` and ``K``);
                     a moving interface evaluates it at the mid-point and for the next step
                     (same-step: also at the end, for its solve at t^{n+1})
- ``fluid_stage``    a fluid flux pass (rates with the interface velocity given)
- ``solid_micro``    the solid's micro-steps with their multiplier solves (GC), or the free
                     micro-steps (MGC), or the two Newmark stages (same-step)
- ``records``        the step's energy audit (energies, works, impulses, probes)

The fluid-alone step of the same tank (``dam-break`` at the same ``dx``) is timed too, as the
yardstick of issue "the coupled step at the fluid's cost" for the elastic wall; for the
plate (no fluid-only scene of its tank) the yardstick is its own fluid parts plus its solid
micro-steps (``over_fluid_and_solid_parts``).

    python benchmarks/coupled_profile.py           # -> benchmarks/results/coupled_profile.json
    python benchmarks/coupled_profile.py --smoke   # tiny, JSON to a temporary directory
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402

HERE = Path(__file__).resolve().parent


def _time(fn, args, repeat: int) -> float:
    """Median wall time (s) of ``fn(*args)`` after a compile call."""
    return _times(fn, args, repeat)[0]


def _times(fn, args, repeat: int) -> tuple[float, float]:
    """Median wall time and median process CPU time (s, all threads) of ``fn(*args)`` after a
    compile call. On a machine shared with other work the wall time of the same program moves
    with the load; its CPU time much less, so ratios between programs are quoted in both."""
    jax.block_until_ready(fn(*args))
    ts, cs = [], []
    for _ in range(repeat):
        c, t = time.process_time(), time.perf_counter()
        jax.block_until_ready(fn(*args))
        ts.append(time.perf_counter() - t)
        cs.append(time.process_time() - c)
    return statistics.median(ts), statistics.median(cs)


def _net(fn, args, repeat: int, empty=None) -> float:
    """Time (s) of one evaluation of ``fn(*args)``: ``repeat`` evaluations inside one compiled
    loop, each made to depend on the last (every floating input array is shifted by ``0 x``
    the running sum, so that the compiler cannot hoist the part out of the loop), no dispatch."""

    def shift(a, acc):
        if isinstance(a, jax.Array) and a.ndim >= 1 and jnp.issubdtype(a.dtype, jnp.floating):
            return a + (0.0 * acc).astype(a.dtype)
        return a  # scalars (time steps, parameters) and integers as they are

    def shifted(args, acc):
        return jax.tree.map(lambda a: shift(a, acc), args)

    @jax.jit
    def loop(*args):
        def body(i, acc):
            out = fn(*shifted(args, acc))  # every output leaf is used: nothing of the part is dead code
            return acc + sum(jnp.sum(leaf).astype(acc.dtype) for leaf in jax.tree.leaves(out))

        return jax.lax.fori_loop(0, repeat, body, jnp.zeros((), jnp.float64))

    return _time(loop, args, 3) / repeat


def profile_coupled(name: str, sets: dict, repeat: int, warm_steps: int = 4) -> dict:
    from jaxfsi import simulate as sim
    from jaxfsi.coupling import system as sy
    from jaxfsi.coupling.moving import MovingInterface
    from jaxfsi.coupling.schemes.gc import GC
    from jaxfsi.coupling.schemes.mgc import MGC, micro_steps
    from jaxfsi.coupling.schemes.same_step import SameStep
    from jaxfsi.hostloop import CHUNK_ROWS
    from jaxfsi.scenes.params import unflatten
    from jaxfsi.scenes.registry import get
    from jaxfsi.solid import newmark

    scene = get(name)
    params = unflatten(scene.params, sets)
    model, scheme, f0, s0 = scene.build(params)
    program = scheme.traced_ratio()  # the scheme as the host loop's programs take it
    aux, st, _ = sim._coupled_start(model, program, f0, s0)
    st, _ = sim._coupled_chunk(model, program, aux, st, jnp.int32(warm_steps), length=CHUNK_ROWS)
    moving = isinstance(scheme, MovingInterface)
    inner = scheme.inner if moving else scheme

    # the whole macro step: the host loop's compiled chunk, all rows steps
    n = CHUNK_ROWS
    t_chunk, cpu_chunk = _times(
        lambda: sim._coupled_chunk(model, program, aux, st, jnp.int32(n), length=n), (), max(3, repeat // 6)
    )
    parts, counts = {}, {}
    now = model
    if moving:
        lists = jax.jit(lambda sch, m, s: sch.refreshed(m, s))(scheme, model, st)
        parts["list_refresh"] = _net(
            jax.jit(lambda sch, m, s: sch.refreshed(m, s).pairs.idx), (scheme, model, st), repeat
        )
        geo = jax.jit(lambda sch, m, u, ls: sch.current(m, u, ls))
        now = geo(scheme, model, st.solid.u, lists)
        parts["geometry"] = _net(
            jax.jit(lambda sch, m, u, ls: sch.current(m, u, ls).interface.normals),
            (scheme, model, st.solid.u, lists),
            repeat,
        )
        parts["prepare"] = _net(jax.jit(lambda sch, m: sch.prepare(m)), (inner, now), repeat)
        counts.update(list_refresh=1, geometry=1, prepare=1)
    from jaxfsi.fluid import rates as fr

    fields_fn = jax.jit(lambda m, f: fr.particle_fields(m.fluid, f, m.neighbours).grad_p)
    parts["fields"] = _net(fields_fn, (now, st.fluid), repeat)
    relation_fn = jax.jit(
        lambda m, f, c: fr.facet_relation(m.fluid, f, c.fields, c.facets, m.facet_slots, m.neighbours).g
    )
    parts["relation"] = _net(relation_fn, (now, st.fluid, st.cache), repeat)
    v = now.interface.B(st.solid.v)
    rates_fn = jax.jit(lambda m, f, c, v: sy.fluid_rates(m, f, c, v)[0].mv)
    parts["fluid_stage"] = _net(rates_fn, (now, st.fluid, st.cache, v), repeat)
    counts["fluid_stage"] = 2
    counts["fields"] = 2
    counts["relation"] = 3 if moving and isinstance(inner, SameStep) else 2
    iface, _, _ = now.slices()
    K, g = st.cache.relation.K[iface], st.cache.relation.g[iface]
    if isinstance(inner, GC):  # the scheme's own micro-steps (leapfrog, summed records)
        args = (now, inner.prepare(now), st.solid, st.lam, K, g)
        parts["solid_micro"] = _net(jax.jit(inner.micro_steps), args, repeat)
    elif isinstance(inner, MGC):
        zero = jnp.zeros(now.n_interface, st.solid.u.dtype)
        fn = jax.jit(lambda m, s, z: micro_steps(m, s, z, inner.dt_s, inner.m_ratio).u)
        parts["solid_micro"] = _net(fn, (now, st.solid, zero), repeat)
    elif isinstance(inner, SameStep):

        def stages(m, s):
            a = newmark.predict(m.solid, s, 0.5 * inner.dt)
            b = newmark.predict(m.solid, s, inner.dt)
            return a.u + b.u

        parts["solid_micro"] = _net(jax.jit(stages), (now, st.solid), repeat)
    counts["solid_micro"] = 1

    def records(sch, m, s):  # the record's audit with zero works: what a step adds to it
        return sch.initial_record(m, s).fluid_kinetic

    parts["records"] = _net(jax.jit(records), (inner, now, st), repeat)
    counts["records"] = 1
    parts_per_step = {k: parts[k] * counts[k] for k in parts}
    step = t_chunk / n
    traced = in_chunk(lambda k: sim._coupled_chunk(model, program, aux, st, jnp.int32(k), length=k))
    return {
        "scene": name,
        "overrides": sets,
        "scheme": scheme.name,
        "m": scheme.m,
        "particles": int(f0.x.shape[0]),
        "solid_nodes": int(s0.u.shape[0]),
        "macro_step_s": step,
        "macro_step_cpu_s": cpu_chunk / n,
        "part_once_s": parts,
        "per_macro_step": counts,
        "part_per_step_s": parts_per_step,
        "parts_sum_s": sum(parts_per_step.values()),
        "other_s": step - sum(parts_per_step.values()),
        "share_of_step": {
            **{k: v / step for k, v in parts_per_step.items()},
            "other": 1 - sum(parts_per_step.values()) / step,
        },
        "in_chunk": traced,
    }


#: rows of the traced chunk (a short one: the trace holds one event per kernel launch)
TRACE_ROWS = 16


def in_chunk(chunk) -> dict:
    """The parts' kernel time inside the compiled chunk (:mod:`jaxfsi.profiling`): ``chunk(k)``
    runs ``k`` steps; one call of ``TRACE_ROWS`` steps is traced by the profiler after a
    plain one. Per part: its kernels' traced time per step (``kernel_s``), their launches per
    step and the part's share of all kernel time. ``traced_step_s`` against ``step_s`` is
    the profiler's own cost, about 1 us per launch on a CPU: parts made of many tiny kernels
    (the loops over neighbour slots, the solid's micro-steps) read high."""
    from jaxfsi import profiling

    k = TRACE_ROWS
    compiled = jax.jit(lambda: chunk(k)).lower().compile()
    jax.block_until_ready(compiled())
    t0 = time.perf_counter()
    jax.block_until_ready(compiled())
    plain = (time.perf_counter() - t0) / k
    folder = Path(tempfile.mkdtemp(prefix="jaxfsi-trace-"))
    with jax.profiler.trace(str(folder), create_perfetto_trace=True):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled())
        traced = (time.perf_counter() - t0) / k
    parts = profiling.attribute(folder, compiled.as_text(), k)
    total = sum(p["us"] for p in parts.values())
    rows = {
        name: {"kernel_s": p["us"] * 1e-6, "launches": p["launches"], "share": p["us"] / total if total else 0.0}
        for name, p in parts.items()
    }
    return {"step_s": plain, "traced_step_s": traced, "parts": rows}


def profile_fluid(sets: dict, repeat: int) -> dict:
    from jaxfsi import simulate as sim
    from jaxfsi.hostloop import CHUNK_ROWS
    from jaxfsi.scenes.params import unflatten
    from jaxfsi.scenes.registry import get

    scene = get("dam-break")
    params = unflatten(scene.params, sets)
    model, cfg, f0 = scene.build(params)
    mon = scene.monitor(params)
    st, _ = sim._flow_start(model, cfg, mon, f0)
    n = CHUNK_ROWS
    t, c = _times(lambda: sim._flow_chunk(model, cfg, mon, st, jnp.int32(n), length=n), (), max(3, repeat // 6))
    particles = int(f0.x.shape[0])
    return {"scene": "dam-break", "overrides": sets, "particles": particles, "step_s": t / n, "step_cpu_s": c / n}


CASES = {
    "shock-1d same-step (200 particles, 1000 elements)": ("shock-1d", {"fluid.particles": 200, "solid.elements": 1000}),
    "shock-1d MGC m = 14": ("shock-1d", {"fluid.particles": 200, "solid.elements": 1000, "scheme": "mgc", "m": 14}),
    "shock-1d GC m = 14": ("shock-1d", {"fluid.particles": 200, "solid.elements": 1000, "scheme": "gc", "m": 14}),
    "dam-break-elastic-wall GC (defaults)": ("dam-break-elastic-wall", {"precision": "float32"}),
    "dam-break-elastic-wall same-step": ("dam-break-elastic-wall", {"precision": "float32", "scheme": "same-step"}),
    "hydrostatic-plate MGC m = 20 (dx = 0.1)": ("hydrostatic-plate", {"fluid.dx": 0.1, "m": 20}),
    "hydrostatic-plate MGC m = 50 (dx = 0.1)": ("hydrostatic-plate", {"fluid.dx": 0.1, "m": 50}),
    # the scene's default spacing, at the seed's ratio and at m from both limits
    "hydrostatic-plate MGC m = 20 (dx = 0.05, the default)": ("hydrostatic-plate", {"m": 20}),
    "hydrostatic-plate MGC m from the limits (defaults)": ("hydrostatic-plate", {}),
    # a size where the fluid's work, not the step's fixed cost, is most of a step
    "hydrostatic-plate MGC m = 20 (dx = 0.025)": ("hydrostatic-plate", {"fluid.dx": 0.025, "m": 20}),
    "hydrostatic-plate MGC m = 50 (dx = 0.025)": ("hydrostatic-plate", {"fluid.dx": 0.025, "m": 50}),
}
#: the plate's yardstick (issue "the coupled step at the fluid's cost"): its own fluid parts
#: (two gradient passes, two facet relations, two flux passes) plus its solid micro-steps
FLUID_PARTS = ("fields", "relation", "fluid_stage")
#: the fluid-alone yardstick: the same tank, spacing and fluid options as the elastic wall's
#: defaults (its wall state and slopes, jaxfsi/scenes/dam_break_elastic_wall.py)
FLUID = {"fluid.dx": 0.004, "precision": "float32", "fluid.slopes": "raw", "fluid.wall_state": "particle"}
SMOKE = {
    "shock-1d MGC m = 4 (smoke)": ("shock-1d", {"fluid.particles": 100, "solid.elements": 40, "scheme": "mgc", "m": 4})
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--smoke", action="store_true", help="one tiny case; JSON to a temporary directory")
    ap.add_argument("--repeat", type=int, default=30)
    ap.add_argument("--out", default=None)
    ap.add_argument(
        "--only",
        default=None,
        help="run the cases whose label contains this text and merge them into the existing JSON "
        "(each case dated; its ratios are within the case, so they compare across runs)",
    )
    args = ap.parse_args(argv)
    cases = SMOKE if args.smoke else CASES
    if args.only is not None:
        cases = {k: v for k, v in cases.items() if args.only in k}
        if not cases:
            ap.error(f"--only {args.only!r}: no case label contains it")
        if any(name == "dam-break-elastic-wall" for name, _ in cases.values()):
            # their ratio is to the fluid-alone yardstick, re-measured here: all of them with it
            cases |= {k: v for k, v in CASES.items() if v[0] == "dam-break-elastic-wall"}
    repeat = 5 if args.smoke else args.repeat
    rows = {}
    for label, (name, sets) in cases.items():
        r = profile_coupled(name, sets, repeat)
        r["date"] = time.strftime("%Y-%m-%d")
        rows[label] = r
        shares = ", ".join(f"{k} {100 * v:.0f}%" for k, v in r["share_of_step"].items())
        print(f"{label}: {1e3 * r['macro_step_s']:.3f} ms per macro step; {shares}", flush=True)
        inside = ", ".join(f"{k} {100 * v['share']:.0f}%" for k, v in r["in_chunk"]["parts"].items())
        print(f"  inside the chunk (traced kernel time): {inside}", flush=True)
    doc = {
        "what": "parts of a coupled macro step, each compiled and timed alone, and inside the chunk (traced)",
        "cases": rows,
    }
    out = Path(args.out) if args.out else None
    if out is None:
        out = (
            Path(tempfile.mkdtemp()) / "coupled_profile.json"
            if args.smoke
            else HERE / "results" / "coupled_profile.json"
        )
    walls = any(r["scene"] == "dam-break-elastic-wall" for r in rows.values())
    if args.only is not None and out.exists():  # merged: the other cases as they were
        old = json.loads(out.read_text())
        doc = {**old, "cases": {**old["cases"], **rows}}
    if not args.smoke and (args.only is None or walls):  # the yardstick in the same run as its cases
        doc["fluid_alone"] = profile_fluid(FLUID, repeat)
        fa = doc["fluid_alone"]
        print(f"dam-break alone at dx = 4 mm: {1e3 * fa['step_s']:.3f} ms per step ({1e3 * fa['step_cpu_s']:.3f} CPU)")
        for label, r in rows.items():
            if r["scene"] == "dam-break-elastic-wall":
                wall, cpu = r["macro_step_s"] / fa["step_s"], r["macro_step_cpu_s"] / fa["step_cpu_s"]
                r["over_fluid_alone"] = {"wall": wall, "cpu": cpu}
                print(f"  {label}: {wall:.2f}x the fluid alone (wall), {cpu:.2f}x (CPU)")
    for label, r in rows.items():
        if r["scene"] == "hydrostatic-plate":
            own = sum(r["part_per_step_s"][k] for k in (*FLUID_PARTS, "solid_micro"))
            r["over_fluid_and_solid_parts"] = r["macro_step_s"] / own
            print(f"  {label}: {r['over_fluid_and_solid_parts']:.2f}x its fluid parts plus its micro-steps")
    doc.update(machine=f"{os.cpu_count()} CPUs", jax_version=jax.__version__, date=time.strftime("%Y-%m-%d"))
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

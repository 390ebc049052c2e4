"""Named parts of a step, for profiles of the compiled chunk.

:func:`part` wraps a function in ``jax.named_scope("jaxfsi.<part>")``. The name only labels
the operations the function emits (it costs nothing at run time and changes no number): every
instruction of the compiled program carries it in its ``op_name`` metadata. A profiler trace
of the compiled chunk then attributes each kernel's time to the part that emitted it
(:func:`attribute`; ``benchmarks/coupled_profile.py``), inside the chunk as it runs, instead
of timing each part compiled on its own (where the compiler fuses and schedules it apart from
the rest of the step).

Parts: ``fields`` (gradient pass), ``relation`` (facet relation), ``fluid_stage`` (flux pass
with the walls), ``multiplier`` (interface solve), ``solid_micro`` (the solid's steps),
``records`` (energy audit), ``list_refresh`` and ``geometry`` (moving interface), ``prepare``.
"""

from __future__ import annotations

import collections
import functools
import gzip
import json
import re
from pathlib import Path

import jax

PREFIX = "jaxfsi."


def part(name: str):
    """Decorator: run the function inside ``jax.named_scope(PREFIX + name)``."""

    def wrap(fn):
        @functools.wraps(fn)
        def scoped(*args, **kwargs):
            with jax.named_scope(PREFIX + name):
                return fn(*args, **kwargs)

        return scoped

    return wrap


def part_of(op_name: str) -> str:
    """The innermost part named in an instruction's ``op_name`` (``"unnamed"`` if none)."""
    inner = [p[len(PREFIX) :] for p in op_name.split("/") if p.startswith(PREFIX)]
    return inner[-1] if inner else "unnamed"


_INSTRUCTION = re.compile(r"^\s*(?:ROOT )?%([\w.\-]+) = .*? ([\w\-]+)\(.*?op_name=\"([^\"]*)\"")
#: instructions that only hold others (their trace events contain their body's)
_CONTAINERS = ("while", "conditional", "call")


def fusion_instructions(hlo_text: str) -> int:
    """Instructions inside the fusions of a compiled program's HLO text
    (``compiled.as_text()``): the code XLA emits and compiles kernel by kernel."""
    sizes: dict[str, int] = {}
    current = None
    for line in hlo_text.splitlines():
        if line and not line.startswith(" ") and line.endswith("{"):
            current = line.split()[0].lstrip("%")
            sizes[current] = 0
        elif current is not None and line.strip() not in ("", "}"):
            sizes[current] += 1
    return sum(sizes.get(c, 0) for c in re.findall(r"= \S+ fusion\(.*?calls=%?([\w.\-]+)", hlo_text))


def instruction_parts(hlo_text: str) -> dict[str, str]:
    """Instruction name -> part, for the leaf instructions of a compiled program's HLO text
    (``compiled.as_text()``); loops and conditionals are left out (their time is their body's)."""
    out = {}
    for line in hlo_text.splitlines():
        m = _INSTRUCTION.match(line)
        if m and m.group(2) not in _CONTAINERS:
            out[m.group(1)] = part_of(m.group(3))
    return out


def attribute(trace_dir: Path, hlo_text: str, steps: int) -> dict[str, dict[str, float]]:
    """Per part: traced kernel time per step (``us``) and kernel launches per step
    (``launches``), from the Perfetto trace that ``jax.profiler.trace(trace_dir,
    create_perfetto_trace=True)`` wrote around ``steps`` steps of the program ``hlo_text``.

    Traced times are inflated by the profiler's cost per launch (about 1 us on a CPU), so
    parts made of many small kernels (loops over slots, the solid's micro-steps) read high;
    compare parts by their kernel time less ``launches`` x that cost."""
    files = sorted(Path(trace_dir).glob("**/*.trace.json.gz"))
    if not files:
        raise FileNotFoundError(f"no Perfetto trace under {trace_dir}")
    events = json.loads(gzip.decompress(files[-1].read_bytes()))
    events = events["traceEvents"] if isinstance(events, dict) else events
    parts = instruction_parts(hlo_text)
    us, launches = collections.Counter(), collections.Counter()
    for e in events:
        name = e.get("name")
        if e.get("ph") == "X" and name in parts:
            us[parts[name]] += float(e["dur"]) / steps
            launches[parts[name]] += 1.0 / steps
    return {k: {"us": us[k], "launches": launches[k]} for k in sorted(us, key=lambda k: -us[k])}

"""Named parts (jaxfsi.profiling): the compiled program's instructions carry the part that
emitted them, and a profiler trace of it attributes kernel time to those parts."""

import jax
import jax.numpy as jnp
import pytest

from jaxfsi import profiling


@profiling.part("inner")
def _inner(x):
    return jnp.sin(x) * 2.0 + jnp.cos(x)


def _program(x):
    y = jnp.exp(x)  # no part: "unnamed"
    return profiling.part("outer")(lambda z: _inner(z) + jnp.sum(z))(y)


def test_part_names_the_instructions_and_the_innermost_wins():
    compiled = jax.jit(_program).lower(jnp.arange(64.0)).compile()
    parts = set(profiling.instruction_parts(compiled.as_text()).values())
    assert "inner" in parts and "unnamed" in parts, parts
    assert profiling.part_of("jit(f)/jaxfsi.outer/jaxfsi.inner/sin") == "inner"
    assert profiling.part_of("jit(f)/exp") == "unnamed"
    # the name changes no number
    x = jnp.linspace(0.0, 1.0, 64)
    assert bool(jnp.all(_inner(x) == jnp.sin(x) * 2.0 + jnp.cos(x)))


def test_trace_attributes_kernels_to_parts(tmp_path):
    f = jax.jit(_program).lower(jnp.arange(4096.0)).compile()
    x = jnp.arange(4096.0) * 1e-3
    jax.block_until_ready(f(x))
    with jax.profiler.trace(str(tmp_path), create_perfetto_trace=True):
        for _ in range(3):
            jax.block_until_ready(f(x))
    rows = profiling.attribute(tmp_path, f.as_text(), steps=3)
    named = {k for k, v in rows.items() if v["launches"] > 0 and v["us"] > 0}
    assert named & {"inner", "outer"}, rows
    # every launch counted once per call: whole numbers of launches per step
    for v in rows.values():
        assert v["launches"] == pytest.approx(round(v["launches"]), abs=1e-9)


def test_no_trace_is_an_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="no Perfetto trace"):
        profiling.attribute(tmp_path, "", steps=1)

"""The small-vector helpers of the particle passes (jaxfsi.fluid.vec) against NumPy."""

import jax.numpy as jnp
import numpy as np
import pytest

from jaxfsi.fluid import vec


@pytest.mark.parametrize("slots", [1, 2, 3, 7, 16, 17, 33, 40])
def test_slot_sum_and_any_equal_the_reductions(slots):
    """The pairwise trees give the sums over the slot axis to 1e-14 relative (float64; only
    the order of the additions differs) and the exact ``any``."""
    rng = np.random.default_rng(slots)
    a = rng.normal(size=(slots, 257))
    np.testing.assert_allclose(vec.slot_sum(jnp.asarray(a)), a.sum(axis=0), rtol=1e-14, atol=1e-14 * slots)
    m = rng.random((slots, 257)) < 0.05
    np.testing.assert_array_equal(vec.slot_any(jnp.asarray(m)), m.any(axis=0))


def test_slot_sum_program_grows_with_log_of_the_slots():
    """40 slots: 6 levels of one add each (plus the odd levels' carried rows), not 39 adds."""
    import jax

    text = jax.jit(vec.slot_sum).lower(jnp.zeros((40, 8))).as_text()
    adds = sum(1 for line in text.splitlines() if "stablehlo.add" in line)
    assert adds <= 8

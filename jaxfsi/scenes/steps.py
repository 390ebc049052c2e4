"""Time steps of a coupled scene from the two stability limits (the 2-D scenes' rule)."""

from __future__ import annotations

import math

from .. import solid as so
from .params import require_positive
from .shock_1d import _ratio_steps


def solid_finer_steps(
    same_step: bool,
    scheme: str,
    dt_f: float | None,
    dt_s: float | None,
    m: int | None,
    fluid_limit: float,
    solid_limit: float,
    fluid_cfl: float,
    solid_cfl: float,
) -> tuple[float, float, int]:
    """``(dt_f, dt_s, m)`` (s, s, -) of a same-step or a solid-finer scheme named ``scheme``.

    Same-step: ``dt_f = dt_s`` (default the smaller of ``fluid_cfl x fluid_limit`` and
    ``solid_cfl x solid_limit``). Otherwise ``dt_f = m dt_s``; whatever of ``dt_f``, ``dt_s``,
    ``m`` is not set is derived from the others and the limits (``m`` alone: ``dt_f =
    min(fluid limit, m x solid limit)``, each times its cfl). A ratio that is not an integer is a
    ``ValueError``, never a rounding; so is a step above its limit (``dt_s`` checked by
    :func:`jaxfsi.solid.check_time_step`).
    """
    for name, v in (("dt_f", dt_f), ("dt_s", dt_s)):
        if v is not None:
            require_positive(name, v)
    if m is not None and m < 1:
        raise ValueError(f"m must be an integer >= 1 (got {m})")
    auto_f, auto_s = fluid_cfl * fluid_limit, solid_cfl * solid_limit
    if same_step:
        if m not in (None, 1):
            raise ValueError(f"m must be 1 for scheme=same-step (got {m})")
        if dt_f is not None and dt_s is not None and not math.isclose(dt_f, dt_s, rel_tol=1e-12):
            raise ValueError(f"scheme=same-step needs dt_f == dt_s (got {dt_f} and {dt_s}); use scheme=mgc or gc")
        dt = dt_f if dt_f is not None else dt_s
        f = s = dt if dt is not None else min(auto_f, auto_s)
        k = 1
    else:
        f, s, k = _ratio_steps(dt_f, dt_s, m, auto_f, auto_s, "dt_f/dt_s", scheme)
    if f > fluid_limit * (1 + 1e-12):
        raise ValueError(
            f"dt_f = {f:.6g} s is above the fluid stability limit {fluid_limit:.6g} s "
            f"(allowed: 0 < dt_f <= {fluid_limit:.6g})"
        )
    so.check_time_step(s * (1 - 1e-12), solid_limit)
    return f, s, k

"""Martin & Moyce (1952) surge front of a collapsing water column, ``n^2 = H/a = 2``.

Phil. Trans. R. Soc. A 244:312-324, Fig. 3 (case a = 2.25 in), as tabulated in
``../shared/design/reference/martin_moyce_1952_dam_break_front.tsv``: dimensionless time
``T = t sqrt(2 g / a)`` and front position ``Z = z / a`` (``a`` the initial column width).
"""

from __future__ import annotations

import numpy as np

_T = np.array([0.832, 1.219, 1.997, 2.547, 3.345, 4.034, 4.418, 5.091, 5.685, 6.306, 6.822, 7.439, 8.031, 8.633, 9.237])
_Z = np.array(
    [1.217, 1.474, 2.292, 2.995, 4.134, 4.944, 5.881, 6.980, 7.945, 8.966, 9.986, 10.963, 11.977, 13.005, 13.970]
)


def data() -> tuple[np.ndarray, np.ndarray]:
    """``(T, Z)`` of the published points."""
    return _T.copy(), _Z.copy()


def front_position(t: np.ndarray, a: float, g: float = 9.81) -> np.ndarray:
    """Front position (m) at times ``t`` (s) for a column of width ``a`` (m), linearly
    interpolated between the published points; NaN outside them."""
    tt = np.asarray(t, np.float64) * np.sqrt(2.0 * g / a)
    z = np.interp(tt, _T, _Z, left=np.nan, right=np.nan)
    return z * a

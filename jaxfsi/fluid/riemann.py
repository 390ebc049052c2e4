"""Acoustic (linearised) Riemann solvers, written for one interface.

Left = particle ``i``, right = particle ``j``; ``u`` are velocities along ``e_ij``;
impedances ``Z = rho c`` (Pa s/m).
"""

from __future__ import annotations


def acoustic(z_l, u_l, p_l, z_r, u_r, p_r):
    """Star state of the linear acoustic Riemann problem.

    ``u_E = (Z_L u_L + Z_R u_R + p_L - p_R)/(Z_L + Z_R)``,
    ``p_E = (Z_R p_L + Z_L p_R + Z_L Z_R (u_L - u_R))/(Z_L + Z_R)``.
    Returns ``(u_E, p_E)`` in m/s and Pa.
    """
    inv = 1.0 / (z_l + z_r)
    u_e = (z_l * u_l + z_r * u_r + p_l - p_r) * inv
    p_e = (z_r * p_l + z_l * p_r + z_l * z_r * (u_l - u_r)) * inv
    return u_e, p_e


def wall_pressure(p_i, z_i, u_i, v_fb):
    """Marongiu's partial Riemann problem at a wall (seed eq. 2).

    Only the wave back into the fluid exists; the wall imposes its normal velocity ``v_fb``:
    ``p_E = p_i - Z_i (v_fb - u_i)`` with ``u_i = v_i . n_k``.
    """
    return p_i - z_i * (v_fb - u_i)

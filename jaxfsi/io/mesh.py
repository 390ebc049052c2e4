"""Output of a 2-D solid mesh (host side): drawable 4-node cells and stress measures.

A Lagrange quadrilateral of order ``p`` (Q9: ``p = 2``; Q4: ``p = 1``) is split along its node
lines into ``p x p`` 4-node quadrilaterals ("cells": a Q9 gives four), which matplotlib and
ParaView's XDMF reader (``Quadrilateral``) draw reliably. Each cell carries the stress at its
centre, evaluated from the element's own shape functions (not an average of Gauss values:
a uniform field is reproduced exactly, a bending field is resolved on the cells).

Stress measures per cell, Pa, in plane strain (``F_zz = 1``): the in-plane Cauchy components
``sigma_xx``, ``sigma_yy``, ``sigma_xy`` (``Material.cauchy``), the out-of-plane normal stress
``sigma_zz`` and the von Mises stress of the full 3-D tensor

    von_mises = sqrt(((sxx - syy)^2 + (syy - szz)^2 + (szz - sxx)^2) / 2 + 3 sxy^2).

``sigma_zz`` is ``P_zz`` of ``P = dpsi/dH``, the energy density's gradient on the 3-D
displacement gradient ``H3 = [[H, 0], [0, 0]]``: as it is for a small-strain material (whose
Cauchy stress is ``P``: ``sigma_zz = lambda tr(eps)``), divided by ``det F`` for a finite-strain
one (``sigma = P F^T / det F`` and ``F_zz = 1``; Saint-Venant-Kirchhoff: ``S_zz / det F``,
``S_zz = lambda tr(E)``). Exact for the materials of :mod:`jaxfsi.solid.materials`, whose
energy densities are written for a square ``H`` of any size.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from ..solid.continuum import Continuum2D
from ..solid.elements import ElementType
from ..solid.materials import Material, SmallStrain

#: names of the per-cell stress measures (Pa) in the order :func:`stress_measures` returns them
STRESS_FIELDS = ("sigma_xx", "sigma_yy", "sigma_xy", "sigma_zz", "von_mises")


def _local_cells(element: ElementType) -> np.ndarray:
    """Local node indices (p^2, 4) of the sub-quadrilaterals of one element, each counter-
    clockwise, row by row (``eta`` outer, ``xi`` inner)."""
    p = element.order
    where = {ij: a for a, ij in enumerate(element.local)}
    return np.array(
        [
            [where[(i, j)], where[(i + 1, j)], where[(i + 1, j + 1)], where[(i, j + 1)]]
            for j in range(p)
            for i in range(p)
        ]
    )


def cell_centres_reference(element: ElementType) -> np.ndarray:
    """Reference coordinates ``(xi, eta)`` (p^2, 2) of the sub-quadrilaterals' centres, in the
    order of :func:`sub_cells`."""
    r = element.nodes_1d
    mid = 0.5 * (r[:-1] + r[1:])
    p = element.order
    return np.array([[mid[i], mid[j]] for j in range(p) for i in range(p)])


def sub_cells(element: ElementType, elements: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split every element (n_el, n_en) into ``p^2`` 4-node quadrilaterals.

    Returns ``cells`` (n_el p^2, 4) int32 mesh node indices (counter-clockwise, the cells of
    element ``e`` at rows ``e p^2 ... (e + 1) p^2 - 1``) and ``cell_element`` (n_el p^2,)
    int32, the element each cell belongs to.
    """
    elements = np.asarray(elements)
    local = _local_cells(element)
    cells = elements[:, local].reshape(-1, 4).astype(np.int32)
    parent = np.repeat(np.arange(elements.shape[0], dtype=np.int32), local.shape[0])
    return cells, parent


def mesh_arrays(mesh: Continuum2D) -> dict[str, np.ndarray]:
    """The time-invariant arrays of a mesh's output: ``X`` (n, 2) m reference nodes,
    ``elements`` (n_el, n_en) the finite-element connectivity (local order of
    :mod:`jaxfsi.solid.elements`), ``cells`` (n_c, 4) and ``cell_element`` (n_c,) of
    :func:`sub_cells`."""
    elements = np.asarray(mesh.elements)
    cells, parent = sub_cells(mesh.element, elements)
    return {"X": np.asarray(mesh.X), "elements": elements, "cells": cells, "cell_element": parent}


def cell_gradients(mesh: Continuum2D) -> np.ndarray:
    """Shape-function gradients ``dN/dX`` (n_el, p^2, n_en, 2), 1/m, at the cell centres, from
    the reference nodes (float64, host side)."""
    _, dN = mesh.element.shape(cell_centres_reference(mesh.element))  # (n_c_el, n_en, 2)
    Xe = np.asarray(mesh.X, np.float64)[np.asarray(mesh.elements)]  # (n_el, n_en, 2)
    J = np.einsum("eai,caj->ecij", Xe, dN)  # dX_i / dxi_j
    return np.einsum("caj,ecji->ecai", dN, np.linalg.inv(J))


def _plane_strain_stress(material: Material, H: Array) -> Array:
    """``(sxx, syy, sxy, szz, von Mises)`` (5,), Pa, at one point of gradient ``H`` (2, 2)."""
    s = material.cauchy(H)
    H3 = jnp.zeros((3, 3), H.dtype).at[:2, :2].set(H)
    szz = jax.grad(material.energy_density)(H3)[2, 2]
    if not isinstance(material, SmallStrain):  # finite strain: sigma_zz = P_zz F_zz / det F
        szz = szz / jnp.linalg.det(jnp.eye(2, dtype=H.dtype) + H)
    sxx, syy, sxy = s[0, 0], s[1, 1], 0.5 * (s[0, 1] + s[1, 0])
    vm = jnp.sqrt(0.5 * ((sxx - syy) ** 2 + (syy - szz) ** 2 + (szz - sxx) ** 2) + 3.0 * sxy**2)
    return jnp.stack([sxx, syy, sxy, szz, vm])


@eqx.filter_jit
def _cell_stress(material: Material, H: Array) -> Array:
    return jax.vmap(lambda h: _plane_strain_stress(material, h))(H)


def stress_measures(mesh: Continuum2D, u, gradients: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Stress measures per cell (n_c,), Pa, of the displacement ``u`` (n_nodes, 2), m:
    :data:`STRESS_FIELDS`, at the centres of the cells of :func:`sub_cells`, in the dtype of
    ``u``. ``gradients``: :func:`cell_gradients` of the mesh, if already at hand."""
    u = jnp.asarray(u)
    dNdX = cell_gradients(mesh) if gradients is None else gradients
    H = jnp.einsum("eai,ecaj->ecij", u[mesh.elements], jnp.asarray(dNdX, u.dtype)).reshape(-1, 2, 2)
    s = np.asarray(_cell_stress(mesh.material, H))
    return {name: s[:, k] for k, name in enumerate(STRESS_FIELDS)}


def solid_snapshot(mesh: Continuum2D, u, v) -> dict[str, np.ndarray]:
    """The solid part of a 2-D coupled snapshot: ``X`` (n, 2) m, ``u`` (n, 2) m, ``v`` (n, 2)
    m/s and the per-cell :func:`stress_measures` (n_c,) Pa; what
    :func:`jaxfsi.runner.run_scene` writes, draws and describes in ``run.xdmf``."""
    return {"X": np.asarray(mesh.X), "u": np.asarray(u), "v": np.asarray(v), **stress_measures(mesh, u)}

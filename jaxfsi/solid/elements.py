"""Reference quadrilaterals: Lagrange shape functions, Gauss rules and edges (host side, NumPy).

Two element types, interchangeable wherever an ``ElementType`` is asked for:

* :class:`Q9` -- biquadratic 9-node Lagrange quadrilateral, full 3x3 Gauss integration. The
  default: it represents pure bending exactly and bends correctly with one or two elements
  through the thickness (docs/solid_2d.md measures it), and its row-sum lumped mass is
  positive (1/36, 4/36, 16/36 of the element for corner, mid-edge and centre nodes of a
  parallelogram).
* :class:`Q4` -- bilinear 4-node quadrilateral, full 2x2 Gauss integration. Kept as the
  counter-example: it locks in bending (parasitic shear), see docs/solid_2d.md.

Local node order (counter-clockwise): corners ``0-3`` at ``(-1,-1), (1,-1), (1,1), (-1,1)``,
then (Q9) the mid-edge nodes ``4-7`` of edges ``0-1, 1-2, 2-3, 3-0`` and the centre ``8``.
Each edge lists its nodes from its first to its last corner, counter-clockwise around the
element, so the element lies on the left of the edge and its outward normal is the edge
tangent turned clockwise.
"""

from __future__ import annotations

import abc
from typing import ClassVar

import equinox as eqx
import numpy as np


def lagrange_1d(nodes: np.ndarray, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """1-D Lagrange polynomials on ``nodes`` (p+1,) and their derivatives at ``xi`` (m,).

    Returns ``L`` and ``dL`` of shape (m, p+1).
    """
    xi = np.asarray(xi, dtype=np.float64)[:, None]
    p1 = nodes.shape[0]
    L = np.ones((xi.shape[0], p1))
    dL = np.zeros((xi.shape[0], p1))
    for i in range(p1):
        others = [j for j in range(p1) if j != i]
        denom = np.prod([nodes[i] - nodes[j] for j in others])
        L[:, i] = np.prod([xi[:, 0] - nodes[j] for j in others], axis=0) / denom
        for k in others:
            rest = [j for j in others if j != k]
            dL[:, i] += np.prod([xi[:, 0] - nodes[j] for j in rest], axis=0) / denom
    return L, dL


class ElementType(eqx.Module):
    """A Lagrange quadrilateral of order ``order`` with a ``gauss`` x ``gauss`` rule (structure:
    hashable, used as a static field). Subclasses fix ``order``, ``gauss`` and ``local``."""

    order: ClassVar[int]
    gauss: ClassVar[int]
    local: ClassVar[tuple[tuple[int, int], ...]]  # (i, j) 1-D node indices of each local node

    @property
    def nodes_per_element(self) -> int:
        return len(self.local)

    @property
    def nodes_per_edge(self) -> int:
        return self.order + 1

    @property
    def nodes_1d(self) -> np.ndarray:
        """Reference coordinates of the 1-D nodes, (p+1,)."""
        return np.linspace(-1.0, 1.0, self.order + 1)

    @property
    def reference_nodes(self) -> np.ndarray:
        """Reference coordinates ``(xi, eta)`` of the local nodes, (n_en, 2)."""
        r = self.nodes_1d
        return np.array([[r[i], r[j]] for i, j in self.local])

    def shape(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Shape functions ``N`` (m, n_en) and reference gradients ``dN/dxi`` (m, n_en, 2) at
        ``points`` (m, 2) of the reference square."""
        points = np.atleast_2d(points)
        Lx, dLx = lagrange_1d(self.nodes_1d, points[:, 0])
        Ly, dLy = lagrange_1d(self.nodes_1d, points[:, 1])
        i = np.array([a for a, _ in self.local])
        j = np.array([b for _, b in self.local])
        N = Lx[:, i] * Ly[:, j]
        dN = np.stack([dLx[:, i] * Ly[:, j], Lx[:, i] * dLy[:, j]], axis=-1)
        return N, dN

    def quadrature(self) -> tuple[np.ndarray, np.ndarray]:
        """Tensor Gauss rule: points (n_q, 2) and weights (n_q,) on the reference square."""
        g, w = np.polynomial.legendre.leggauss(self.gauss)
        pts = np.array([[a, b] for b in g for a in g])
        wts = np.array([wa * wb for wb in w for wa in w])
        return pts, wts

    @property
    @abc.abstractmethod
    def edges(self) -> np.ndarray:
        """Local node lists of the four edges (4, p+1), counter-clockwise around the element,
        each ordered from its first corner through its interior nodes to its last corner."""

    def edge_shape(self, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Edge shape functions and ``d/dxi`` at ``xi`` (m,) in [-1, 1], (m, p+1) each, in the
        node order of :attr:`edges`."""
        return lagrange_1d(self.nodes_1d, xi)


class Q4(ElementType):
    """Bilinear 4-node quadrilateral, 2x2 Gauss (locks in bending: the counter-example)."""

    order: ClassVar[int] = 1
    gauss: ClassVar[int] = 2
    local: ClassVar[tuple[tuple[int, int], ...]] = ((0, 0), (1, 0), (1, 1), (0, 1))

    @property
    def edges(self) -> np.ndarray:
        return np.array([[0, 1], [1, 2], [2, 3], [3, 0]])


class Q9(ElementType):
    """Biquadratic 9-node Lagrange quadrilateral, full 3x3 Gauss (the default)."""

    order: ClassVar[int] = 2
    gauss: ClassVar[int] = 3
    local: ClassVar[tuple[tuple[int, int], ...]] = (
        (0, 0),
        (2, 0),
        (2, 2),
        (0, 2),
        (1, 0),
        (2, 1),
        (1, 2),
        (0, 1),
        (1, 1),
    )

    @property
    def edges(self) -> np.ndarray:
        return np.array([[0, 4, 1], [1, 5, 2], [2, 6, 3], [3, 7, 0]])

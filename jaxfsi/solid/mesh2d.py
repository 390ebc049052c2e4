"""2-D quadrilateral meshes: nodes, connectivity, named node and edge sets, wet-surface facets.

A :class:`Mesh2D` is host-side structure (NumPy): reference node positions ``X`` (n, 2) m,
connectivity ``elements`` (n_el, n_en) in the local order of :mod:`.elements`, and named sets.
Edge sets list boundary edges (n_edges, p+1) with the solid on the left of each edge (counter-
clockwise around the solid), so the outward normal is the tangent turned clockwise.

:class:`WetSurface` is what the coupling needs on a set of boundary edges: facet points with
their shape-function weights (the rows of ``B``), and in any configuration ``x = X + u`` the
facet centres, outward unit normals and lengths (m, times unit depth). physics.md §1's facet
normal points out of the fluid, into the wall: for a solid wetted on its outside that is
``-outward``.
"""

from __future__ import annotations

import abc

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from .elements import Q9, ElementType

Q9_ELEMENT = Q9()


class Mesh2D(eqx.Module):
    """Quadrilateral mesh (host side): ``X`` (n, 2) m, ``elements`` (n_el, n_en) int, the
    element type (static), ``node_sets`` name -> node indices, ``edge_sets`` name -> edges
    (n_edges, p+1) node lists ordered counter-clockwise around the solid."""

    X: np.ndarray
    elements: np.ndarray
    element: ElementType = eqx.field(static=True)
    node_sets: dict[str, np.ndarray]
    edge_sets: dict[str, np.ndarray]

    def __check_init__(self):
        if self.X.ndim != 2 or self.X.shape[1] != 2 or not np.all(np.isfinite(self.X)):
            raise ValueError(f"mesh X must be a finite (n_nodes, 2) array (got shape {self.X.shape})")
        n_en = self.element.nodes_per_element
        if self.elements.ndim != 2 or self.elements.shape[1] != n_en or self.elements.shape[0] < 1:
            raise ValueError(f"mesh elements must be (n_el >= 1, {n_en}) (got shape {self.elements.shape})")
        if self.elements.min() < 0 or self.elements.max() >= self.X.shape[0]:
            raise ValueError(f"mesh elements must index nodes in [0, {self.X.shape[0] - 1}]")
        for e in self.elements:
            if len(set(e.tolist())) != n_en:
                raise ValueError(f"mesh element {e.tolist()} repeats a node (degenerate element)")

    @property
    def n_nodes(self) -> int:
        return self.X.shape[0]

    def nodes(self, *names: str) -> np.ndarray:
        """Sorted union of the named node sets (int array)."""
        for name in names:
            if name not in self.node_sets:
                raise ValueError(f"unknown node set {name!r}; the mesh has {sorted(self.node_sets)}")
        return np.unique(np.concatenate([self.node_sets[n] for n in names]))

    def edges(self, *names: str) -> np.ndarray:
        """The named edge sets, concatenated in order (n_edges, p+1)."""
        for name in names:
            if name not in self.edge_sets:
                raise ValueError(f"unknown edge set {name!r}; the mesh has {sorted(self.edge_sets)}")
        return np.concatenate([self.edge_sets[n] for n in names], axis=0)

    def free(self, *clamped: str, dtype=jnp.float64) -> Array:
        """``free`` mask (n_nodes, 2) for :class:`SolidModel`: 0 on the nodes of the named sets
        (both components clamped), 1 elsewhere."""
        mask = np.ones((self.n_nodes, 2))
        if clamped:
            mask[self.nodes(*clamped)] = 0.0
        return jnp.asarray(mask, dtype=dtype)

    def boundary(self) -> np.ndarray:
        """All boundary edges (n_b, p+1) (edges of one element only), counter-clockwise around
        the solid; for meshes built without edge sets."""
        local = self.element.edges
        seen: dict[tuple[int, int], list] = {}
        for e in self.elements:
            for le in local:
                nodes = e[le]
                key = (min(nodes[0], nodes[-1]), max(nodes[0], nodes[-1]))
                seen.setdefault(key, []).append(nodes)
        return np.array([v[0] for v in seen.values() if len(v) == 1])


def rectangle(
    origin: tuple[float, float],
    size: tuple[float, float],
    divisions: tuple[int, int],
    element: ElementType = Q9_ELEMENT,
) -> Mesh2D:
    """Structured mesh of ``[x0, x0 + w] x [y0, y0 + h]`` with ``nx x ny`` elements.

    Node sets: ``left``, ``right``, ``bottom``, ``top`` (sides), ``bottom_left``,
    ``bottom_right``, ``top_left``, ``top_right`` (corners), and where a node line exists
    there, ``mid_span`` (nodes on ``x = x0 + w/2``), ``mid_height`` (on ``y = y0 + h/2``) and
    ``centre``. Edge sets: ``bottom``, ``right``, ``top``, ``left``.
    """
    (x0, y0), (w, h), (nx, ny) = origin, size, divisions
    for name, v in (("width", w), ("height", h)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"rectangle {name} must be in (0, inf) m (got {v})")
    for name, v in (("nx", nx), ("ny", ny)):
        if int(v) != v or v < 1:
            raise ValueError(f"rectangle {name} must be an integer >= 1 (got {v})")
    p = element.order
    mx, my = p * nx + 1, p * ny + 1
    gx, gy = np.meshgrid(np.linspace(x0, x0 + w, mx), np.linspace(y0, y0 + h, my))
    X = np.stack([gx.ravel(), gy.ravel()], axis=1)
    ij = np.array(element.local)

    def node(i, j):
        return j * mx + i

    elements = np.array(
        [[node(p * ex + a, p * ey + b) for a, b in ij] for ey in range(ny) for ex in range(nx)], dtype=np.int64
    )

    def side(cells, local_edge):
        return np.array([elements[ey * nx + ex][element.edges[local_edge]] for ex, ey in cells])

    edge_sets = {
        "bottom": side([(ex, 0) for ex in range(nx)], 0),
        "right": side([(nx - 1, ey) for ey in range(ny)], 1),
        "top": side([(ex, ny - 1) for ex in reversed(range(nx))], 2),
        "left": side([(0, ey) for ey in reversed(range(ny))], 3),
    }
    i_all, j_all = np.arange(mx), np.arange(my)
    node_sets = {
        "left": node(0, j_all),
        "right": node(mx - 1, j_all),
        "bottom": node(i_all, 0),
        "top": node(i_all, my - 1),
        "bottom_left": np.array([node(0, 0)]),
        "bottom_right": np.array([node(mx - 1, 0)]),
        "top_left": np.array([node(0, my - 1)]),
        "top_right": np.array([node(mx - 1, my - 1)]),
    }
    if (mx - 1) % 2 == 0:
        node_sets["mid_span"] = node((mx - 1) // 2, j_all)
    if (my - 1) % 2 == 0:
        node_sets["mid_height"] = node(i_all, (my - 1) // 2)
    if (mx - 1) % 2 == 0 and (my - 1) % 2 == 0:
        node_sets["centre"] = np.array([node((mx - 1) // 2, (my - 1) // 2)])
    return Mesh2D(X=X, elements=elements, element=element, node_sets=node_sets, edge_sets=edge_sets)


class FacetRule(eqx.Module):
    """Where the facets of one edge sit: reference points ``xi`` (m,) in [-1, 1] and weights
    (m,) summing to 2 (a facet's length is its weight times ``|dx/dxi|`` there)."""

    per_edge: int = eqx.field(static=True, default=2)

    def __check_init__(self):
        if int(self.per_edge) != self.per_edge or self.per_edge < 1:
            raise ValueError(f"facets per_edge must be an integer >= 1 (got {self.per_edge})")

    @abc.abstractmethod
    def points(self) -> tuple[np.ndarray, np.ndarray]: ...


class GaussFacets(FacetRule):
    """Facets at the Gauss points of each edge, lengths from the Gauss weights: ``L_p = B^T S``
    is then the consistent load of a pressure of degree ``<= 2 per_edge - 1 - p`` on straight
    edges (exact for uniform pressure with ``per_edge >= 2`` on Q9)."""

    def points(self):
        return np.polynomial.legendre.leggauss(self.per_edge)


class MidpointFacets(FacetRule):
    """Equal sub-segments of each edge, the facet point at each sub-segment's parametric centre
    (facets tile the edge; the load is a mid-point quadrature of the consistent one)."""

    def points(self):
        d = 2.0 / self.per_edge
        return -1.0 + d * (np.arange(self.per_edge) + 0.5), np.full(self.per_edge, d)


class WetSurface(eqx.Module):
    """Facets on boundary edges (K facets, ``n_fn`` nodes each; ``K = per_edge x n_edges``).

    ``nodes`` (K, n_fn) int32, ``N`` (K, n_fn) edge shape functions at the facet points (the
    interpolation weights of ``B``), ``dN`` (K, n_fn) their ``d/dxi`` times the facet weight,
    so that ``sum_a dN_a x_a`` is the facet's tangent times its length.
    """

    nodes: Array
    N: Array
    dN: Array

    @property
    def count(self) -> int:
        return self.nodes.shape[0]

    def interpolate(self, field: Array) -> Array:
        """A nodal field (n_nodes, 2) at the facet points (K, 2), e.g. velocities."""
        return jnp.einsum("ka,kad->kd", self.N, field[self.nodes])

    def geometry(self, x: Array) -> tuple[Array, Array, Array]:
        """Facet centres (K, 2) m, outward unit normals (K, 2) and lengths (K,) m in the
        configuration with nodal positions ``x = X + u`` (n_nodes, 2)."""
        t = jnp.einsum("ka,kad->kd", self.dN, x[self.nodes])
        sq = jnp.sum(t * t, axis=-1)
        length = jnp.where(sq > 0, jnp.sqrt(jnp.where(sq > 0, sq, 1.0)), 0.0)  # NaN-safe (collapsed facet)
        normal = jnp.stack([t[:, 1], -t[:, 0]], axis=-1) / jnp.where(sq > 0, length, 1.0)[:, None]
        return self.interpolate(x), normal, length

    def B_rows(self, x: Array) -> Array:
        """Rows of ``B`` (K, n_fn, 2) in the configuration ``x``: ``(B v)_k = sum_a rows[k, a] .
        v[nodes[k, a]] = n_k . v(x_k)`` with the outward normal ``n_k``."""
        _, n, _ = self.geometry(x)
        return self.N[:, :, None] * n[:, None, :]

    def B(self, x: Array, v: Array) -> Array:
        """Outward normal components (K,) of the nodal field ``v`` (n_nodes, 2) at the facets."""
        return jnp.einsum("kad,kad->k", self.B_rows(x), v[self.nodes])


@jax.jit
def wet_geometry(wet: WetSurface, x: Array) -> tuple[Array, Array, Array]:
    """:meth:`WetSurface.geometry` as one compiled program, for the scene builds (run
    eagerly, its dozen operations were a compile each: 0.5 s of a cold build, 2-core CPU)."""
    return wet.geometry(x)


def wet_surface(
    mesh: Mesh2D,
    edges: np.ndarray,
    rule: FacetRule | None = None,
    dtype=jnp.float64,
) -> WetSurface:
    """Facets on ``edges`` (n_edges, p+1) (e.g. ``mesh.edges("left", "top", "right")``),
    ``rule.per_edge`` facets per edge (default ``GaussFacets(2)``), ordered edge by edge."""
    rule = GaussFacets() if rule is None else rule
    edges = np.asarray(edges)
    if edges.ndim != 2 or edges.shape[1] != mesh.element.nodes_per_edge:
        raise ValueError(f"edges must be (n_edges, {mesh.element.nodes_per_edge}) (got shape {edges.shape})")
    xi, w = rule.points()
    L, dL = mesh.element.edge_shape(xi)
    k = edges.shape[0] * xi.shape[0]
    nodes = np.repeat(edges, xi.shape[0], axis=0)
    N = np.tile(L, (edges.shape[0], 1)).reshape(k, -1)
    dN = np.tile(dL * w[:, None], (edges.shape[0], 1)).reshape(k, -1)
    return WetSurface(nodes=jnp.asarray(nodes, jnp.int32), N=jnp.asarray(N, dtype), dN=jnp.asarray(dN, dtype))

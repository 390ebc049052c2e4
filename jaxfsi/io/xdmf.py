"""XDMF (version 3) descriptions of the snapshots in ``run.h5``, so that ParaView (or VisIt)
opens the particles — and, where a run has one, the deformed mesh — as a time series.

The XDMF file holds no data: it points at ``/snapshots/<subdomain>/<field>`` datasets of
shape ``(k, N, ...)`` in the HDF5 file beside it (hyperslabs select snapshot ``i``).
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import h5py
import numpy as np


def _slab(h5name: str, path: str, i: int, shape: tuple[int, ...], dtype: np.dtype) -> str:
    """A DataItem selecting snapshot ``i`` of the dataset ``path`` of shape ``shape``."""
    k, rest = shape[0], shape[1:]
    dims = " ".join(str(s) for s in rest)
    start = " ".join([str(i)] + ["0"] * len(rest))
    stride = " ".join(["1"] * (len(rest) + 1))
    count = " ".join(["1"] + [str(s) for s in rest])
    full = " ".join(str(s) for s in (k, *rest))
    prec = np.dtype(dtype).itemsize
    kind = "Int" if np.issubdtype(dtype, np.integer) else "Float"
    return (
        f'<DataItem ItemType="HyperSlab" Dimensions="{dims}" Type="HyperSlab">'
        f'<DataItem Dimensions="3 {len(rest) + 1}" Format="XML">{start} {stride} {count}</DataItem>'
        f'<DataItem Dimensions="{full}" NumberType="{kind}" Precision="{prec}" Format="HDF">'
        f"{h5name}:{path}</DataItem></DataItem>"
    )


def _attribute(name: str, item: str, n_comp: int, center: str) -> str:
    kind = "Scalar" if n_comp == 1 else "Vector"
    return f'<Attribute Name={quoteattr(name)} AttributeType="{kind}" Center="{center}">{item}</Attribute>'


def _solid_mesh(f: h5py.File):
    """``((X path, X), (cells path, cells))`` of the time-invariant solid mesh: ``/mesh/solid/``
    (what :func:`jaxfsi.runner.run_scene` writes) or, failing that, ``/snapshots/solid/`` with
    an ``X`` (n, 2) and ``cells`` (n_c, 4) stored once; ``None`` where the file has no 2-D mesh."""
    for group in ("mesh/solid", "snapshots/solid"):
        if group in f and {"X", "cells"} <= set(f[group]):
            X, cells = f[group]["X"], f[group]["cells"]
            if X.ndim == 2 and X.shape[1] == 2 and cells.ndim == 2 and cells.shape[1] == 4:
                return (f"/{group}/X", X), (f"/{group}/cells", cells)
    return None


def write_xdmf(h5_path: str | Path, xdmf_path: str | Path | None = None) -> Path:
    """Write ``run.xdmf`` beside ``run.h5`` describing every snapshot subdomain:

    - ``fluid``: particles (``x`` (k, N, 2)) as a Polyvertex grid with every other
      ``(k, N)`` / ``(k, N, d)`` field as a node attribute;
    - ``solid`` (if the file has a 2-D mesh, see :func:`_solid_mesh`, and ``/snapshots/solid/u``):
      the reference nodes ``X`` (n, 2) and the 4-node cells ``cells`` (n_c, 4) as a
      Quadrilateral grid with the displacement ``u`` (k, n, 2) as a node vector (geometry
      ``X``: ParaView's "Warp By Vector" on ``u`` draws the deformed mesh, with a scale factor
      for a small deformation), every other ``(k, n, ...)`` field of ``/snapshots/solid/`` as a
      node attribute and every ``(k, n_c)`` one (the stress measures) as a cell attribute.

    Returns the path written. Raises ``ValueError`` if the file has no snapshots.
    """
    h5_path = Path(h5_path)
    xdmf_path = Path(xdmf_path) if xdmf_path else h5_path.with_suffix(".xdmf")
    name = h5_path.name
    with h5py.File(h5_path, "r") as f:
        if "snapshots" not in f or "t" not in f["snapshots"]:
            raise ValueError(f"{h5_path} holds no /snapshots/")
        times = np.asarray(f["snapshots/t"])
        subs = {k: f["snapshots"][k] for k in f["snapshots"] if isinstance(f["snapshots"][k], h5py.Group)}
        grids = []
        for i, t in enumerate(times):
            parts = []
            if "fluid" in subs and "x" in subs["fluid"]:
                g = subs["fluid"]
                x = g["x"]
                n, d = x.shape[1], x.shape[2]
                geo = "XY" if d == 2 else "X"
                top = f'<Topology TopologyType="Polyvertex" NumberOfElements="{n}"/>'
                geometry = _slab(name, "/snapshots/fluid/x", i, x.shape, x.dtype)
                items = [
                    f'<Grid Name="fluid" GridType="Uniform">{top}',
                    f'<Geometry GeometryType="{geo}">{geometry}</Geometry>',
                ]
                for field, ds in g.items():
                    if field == "x" or ds.ndim < 2 or ds.shape[1] != n:
                        continue
                    comp = 1 if ds.ndim == 2 else ds.shape[2]
                    items.append(
                        _attribute(field, _slab(name, f"/snapshots/fluid/{field}", i, ds.shape, ds.dtype), comp, "Node")
                    )
                items.append("</Grid>")
                parts.append("".join(items))
            mesh = _solid_mesh(f)
            if mesh is not None and "solid" in subs and "u" in subs["solid"]:
                g = subs["solid"]
                ((x_path, X), (c_path, cells)), u = mesh, g["u"]
                n_nodes, n_cells = X.shape[0], cells.shape[0]
                items = [
                    f'<Grid Name="solid" GridType="Uniform"><Topology TopologyType="Quadrilateral" '
                    f'NumberOfElements="{n_cells}"><DataItem Dimensions="{n_cells} 4" NumberType="Int" '
                    f'Precision="{cells.dtype.itemsize}" Format="HDF">{name}:{c_path}</DataItem></Topology>',
                    f'<Geometry GeometryType="XY"><DataItem Dimensions="{n_nodes} 2" NumberType="Float" '
                    f'Precision="{X.dtype.itemsize}" Format="HDF">{name}:{x_path}</DataItem></Geometry>',
                    _attribute("u", _slab(name, "/snapshots/solid/u", i, u.shape, u.dtype), 2, "Node"),
                ]
                for field, ds in g.items():
                    if field in ("X", "cells", "u") or ds.ndim < 2 or ds.shape[1] not in (n_nodes, n_cells):
                        continue
                    center = "Cell" if ds.shape[1] == n_cells else "Node"
                    comp = 1 if ds.ndim == 2 else ds.shape[2]
                    items.append(
                        _attribute(field, _slab(name, f"/snapshots/solid/{field}", i, ds.shape, ds.dtype), comp, center)
                    )
                items.append("</Grid>")
                parts.append("".join(items))
            grids.append(
                f'<Grid Name="t{i}" GridType="Collection" CollectionType="Spatial"><Time Value="{float(t):.9g}"/>'
                + "".join(parts)
                + "</Grid>"
            )
    body = "\n".join(grids)
    xdmf_path.write_text(
        '<?xml version="1.0"?>\n<Xdmf Version="3.0"><Domain>\n'
        '<Grid Name="run" GridType="Collection" CollectionType="Temporal">\n'
        f"{body}\n</Grid></Domain></Xdmf>\n"
    )
    return xdmf_path

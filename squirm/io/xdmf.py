"""XDMF side file of a run's field snapshots, so ParaView (or meshio) opens the
velocity and pressure on the mesh and the particles as points.

``run.h5`` gets ``run.xdmf``: a temporal collection of grids, one per snapshot,
each the triangle mesh of ``/fields/mesh`` with the snapshot's velocity (two
components per node) and pressure as hyperslabs of ``/fields/{velocity,
pressure}/value``, plus a polyvertex grid of the particle centres at the same step.
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import h5py
import numpy as np

FIELDS = {"velocity": "Vector", "pressure": "Scalar"}


def _slab(h5: str, path: str, k: int, shape: tuple) -> str:
    """A HyperSlab DataItem selecting entry ``k`` of the dataset ``path`` of shape ``shape``."""
    rank = len(shape)
    start = " ".join([str(k)] + ["0"] * (rank - 1))
    stride = " ".join(["1"] * rank)
    count = " ".join(["1"] + [str(s) for s in shape[1:]])
    dims = " ".join(str(s) for s in shape)
    out = " ".join(str(s) for s in shape[1:])
    return (f'<DataItem ItemType="HyperSlab" Dimensions="{out}" Type="HyperSlab">'
            f'<DataItem Dimensions="3 {rank}" Format="XML">{start} {stride} {count}</DataItem>'
            f'<DataItem Dimensions="{dims}" NumberType="Float" Precision="8" Format="HDF">{h5}:{path}</DataItem>'
            "</DataItem>")


def write_xdmf(h5_path: str | Path, f: h5py.File) -> Path | None:
    """Write ``<h5_path>.xdmf`` describing the snapshots in the open file ``f``; None if none."""
    if "fields/mesh" not in f or "fields/velocity" not in f:
        return None
    h5_path = Path(h5_path)
    h5 = h5_path.name
    nodes, tris = f["fields/mesh/nodes"], f["fields/mesh/triangles"]
    pos = f["particles/squirmers/position"]
    psteps = pos["step"][: pos["step"].shape[0]]
    vel = f["fields/velocity"]
    n = vel["step"].shape[0]
    steps, times = vel["step"][:n], vel["time"][:n]
    parts = ['<?xml version="1.0"?>', '<Xdmf Version="3.0"><Domain>',
             '<Grid Name="fields" GridType="Collection" CollectionType="Temporal">']
    for k, (s, t) in enumerate(zip(steps, times)):
        parts.append(f'<Grid Name={quoteattr(f"step {s}")} GridType="Uniform"><Time Value="{float(t)!r}"/>')
        parts.append(f'<Topology TopologyType="Triangle" NumberOfElements="{tris.shape[0]}">'
                     f'<DataItem Dimensions="{tris.shape[0]} 3" NumberType="Int" Precision="8" Format="HDF">'
                     f"{h5}:/fields/mesh/triangles</DataItem></Topology>")
        parts.append(f'<Geometry GeometryType="XY"><DataItem Dimensions="{nodes.shape[0]} 2" NumberType="Float" '
                     f'Precision="8" Format="HDF">{h5}:/fields/mesh/nodes</DataItem></Geometry>')
        for name, kind in FIELDS.items():
            g = f.get(f"fields/{name}")
            if g is None or g["value"].shape[0] <= k:
                continue
            shape = (g["value"].shape[0],) + g["value"].shape[1:]
            parts.append(f'<Attribute Name="{name}" AttributeType="{kind}" Center="Node">'
                         + _slab(h5, f"/fields/{name}/value", k, shape) + "</Attribute>")
        parts.append("</Grid>")
    parts.append("</Grid>")
    parts.append('<Grid Name="particles" GridType="Collection" CollectionType="Temporal">')
    pv = pos["value"]
    for s, t in zip(steps, times):
        i = int(np.searchsorted(psteps, s))
        if i >= len(psteps) or psteps[i] != s or pv.shape[1] == 0:
            continue
        parts.append(f'<Grid Name={quoteattr(f"particles {s}")} GridType="Uniform"><Time Value="{float(t)!r}"/>'
                     f'<Topology TopologyType="Polyvertex" NumberOfElements="{pv.shape[1]}"/>'
                     f'<Geometry GeometryType="XY">{_slab(h5, "/particles/squirmers/position/value", i, pv.shape)}'
                     "</Geometry></Grid>")
    parts.append("</Grid></Domain></Xdmf>")
    out = h5_path.with_suffix(".xdmf")
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text("\n".join(parts) + "\n")
    tmp.replace(out)
    return out

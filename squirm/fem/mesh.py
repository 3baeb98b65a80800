"""Structured triangular mesh of the box and the periodic DOF map.

``grid = N`` means ``N`` cells per unit length along each side (FreeFem++'s
``square(N, N)``, the paper's "350 nodes on each side"), so the cell size is
``dx = 1/N`` and ``R/dx`` is the number of cells per radius.  Patterns:

* ``diagonal``: each square cut by one diagonal (FreeFem++ default, the paper's);
* ``crisscross``: each square cut by both diagonals into four triangles around a
  centre node (reflection symmetric; twice the unknowns).

``h`` is the longest element edge (the contact margin of paper §6.1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import skfem

from ..geometry import Box

PATTERNS = ("diagonal", "crisscross")


@dataclass
class StructuredMesh:
    box: Box
    nx: int
    ny: int
    pattern: str
    mesh: skfem.MeshTri  # the non-periodic mesh; periodicity is a DOF map
    node_map: np.ndarray  # full node -> reduced (periodic) node
    n_reduced: int
    etype: np.ndarray  # element shape class: congruent elements share a class
    per_cell: int

    @property
    def p(self) -> np.ndarray:
        return self.mesh.p

    @property
    def t(self) -> np.ndarray:
        return self.mesh.t

    @property
    def n_elements(self) -> int:
        return self.mesh.t.shape[1]

    @property
    def dx(self) -> float:
        return self.box.Lx / self.nx

    @property
    def dy(self) -> float:
        return self.box.Ly / self.ny

    @property
    def h(self) -> float:
        """Longest element edge."""
        if self.pattern == "diagonal":
            return float(np.hypot(self.dx, self.dy))
        return float(max(self.dx, self.dy, 0.5 * np.hypot(self.dx, self.dy)))

    def cells_in_box(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Element ids of the cells meeting the rectangle ``[lo, hi]`` (clipped to the box)."""
        i0 = max(int(np.floor(lo[0] / self.dx)), 0)
        i1 = min(int(np.floor(hi[0] / self.dx)), self.nx - 1)
        j0 = max(int(np.floor(lo[1] / self.dy)), 0)
        j1 = min(int(np.floor(hi[1] / self.dy)), self.ny - 1)
        if i1 < i0 or j1 < j0:
            return np.zeros(0, dtype=np.int64)
        I, J = np.meshgrid(np.arange(i0, i1 + 1), np.arange(j0, j1 + 1), indexing="xy")
        cells = (J * self.nx + I).ravel()
        return (cells[:, None] * self.per_cell + np.arange(self.per_cell)[None, :]).ravel()

    def boundary_nodes(self, side: str) -> np.ndarray:
        """Full node indices on a side: 'bottom', 'top', 'left', 'right'."""
        x, y = self.p
        tol = 1e-9 * max(self.box.Lx, self.box.Ly)
        sel = {
            "bottom": np.abs(y) < tol,
            "top": np.abs(y - self.box.Ly) < tol,
            "left": np.abs(x) < tol,
            "right": np.abs(x - self.box.Lx) < tol,
        }[side]
        return np.nonzero(sel)[0]


def _cells_per_unit(length: float, grid: int) -> int:
    n = int(round(grid * length))
    return max(n, 1)


def structured_mesh(box: Box, grid: int, pattern: str = "diagonal") -> StructuredMesh:
    """Mesh of ``box`` with ``grid`` cells per unit length (see module docstring)."""
    if pattern not in PATTERNS:
        raise ValueError(f"unknown mesh pattern {pattern!r}")
    nx, ny = _cells_per_unit(box.Lx, grid), _cells_per_unit(box.Ly, grid)
    xs = np.linspace(0.0, box.Lx, nx + 1)
    ys = np.linspace(0.0, box.Ly, ny + 1)
    X, Y = np.meshgrid(xs, ys, indexing="xy")
    p = np.vstack([X.ravel(), Y.ravel()])
    I, J = np.meshgrid(np.arange(nx), np.arange(ny), indexing="xy")
    I, J = I.ravel(), J.ravel()  # cell (I, J), cell index J*nx + I
    n00 = J * (nx + 1) + I
    n10, n01, n11 = n00 + 1, n00 + nx + 1, n00 + nx + 2
    if pattern == "diagonal":
        t = np.stack([np.stack([n00, n10, n11]), np.stack([n00, n11, n01])], axis=1)  # (3, 2, ncell)
        t = t.transpose(0, 2, 1).reshape(3, -1)
        per_cell = 2
    else:
        centre = np.vstack([xs[I] + 0.5 * box.Lx / nx, ys[J] + 0.5 * box.Ly / ny])
        c = p.shape[1] + np.arange(nx * ny)
        p = np.hstack([p, centre])
        tris = [np.stack([n00, n10, c]), np.stack([n10, n11, c]), np.stack([n11, n01, c]), np.stack([n01, n00, c])]
        t = np.stack(tris, axis=1).transpose(0, 2, 1).reshape(3, -1)
        per_cell = 4
    etype = np.tile(np.arange(per_cell), nx * ny)

    # periodic identification of grid nodes: (i, j) -> (i mod nx, j mod ny)
    n_grid = (nx + 1) * (ny + 1)
    gi, gj = np.meshgrid(np.arange(nx + 1), np.arange(ny + 1), indexing="xy")
    gi, gj = gi.ravel(), gj.ravel()
    if box.periodic[0]:
        gi = gi % nx
    if box.periodic[1]:
        gj = gj % ny
    key = gj * (nx + 1) + gi
    _, grid_map = np.unique(key, return_inverse=True)
    node_map = grid_map.astype(np.int64)
    n_red = int(node_map.max()) + 1
    if pattern == "crisscross":
        node_map = np.concatenate([node_map, n_red + np.arange(nx * ny)])
        n_red += nx * ny
    mesh = skfem.MeshTri(p, t.astype(np.int64), sort_t=False)
    assert node_map.shape[0] == mesh.p.shape[1] and n_grid <= mesh.p.shape[1]
    return StructuredMesh(box, nx, ny, pattern, mesh, node_map, n_red, etype, per_cell)

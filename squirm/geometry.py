"""The box and the particles: sizes, periodic flags, wall velocities (docs/physics.md#units-and-conventions)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Box:
    """Rectangle ``[0, Lx] x [0, Ly]``.

    ``periodic = (px, py)``.  A non-periodic axis has no-slip walls on both of its
    sides.  ``wall_speed = (S_bottom, S_top)``: tangential speeds (along x) of the
    walls ``y = 0`` and ``y = Ly`` when y is not periodic (rheometer: ``(-S, +S)``).
    """

    Lx: float = 1.0
    Ly: float = 1.0
    periodic: tuple[bool, bool] = (True, True)
    wall_speed: tuple[float, float] = (0.0, 0.0)

    @property
    def lengths(self) -> np.ndarray:
        return np.array([self.Lx, self.Ly])

    @property
    def area(self) -> float:
        return self.Lx * self.Ly

    @property
    def is_finite(self) -> bool:
        """Both edges finite and positive (a box read from a damaged file may not be)."""
        return all(np.isfinite(e) and e > 0 for e in (self.Lx, self.Ly))

    @property
    def boundary(self) -> tuple[str, str]:
        """H5MD boundary per axis."""
        return tuple("periodic" if p else "none" for p in self.periodic)

    def wrap(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions folded into the box along periodic axes, and the image counts."""
        L = self.lengths
        per = np.array(self.periodic)
        image = np.where(per, np.floor(x / L), 0.0)
        return x - image * L, image.astype(np.int64)

    def kdtree(self, x: np.ndarray):
        """A ``scipy.spatial.cKDTree`` of the positions ``x`` (n, 2) whose distances are the minimum-image
        ones: periodic axes toroidal, a non-periodic axis shifted into a period of three box lengths,
        so it never wraps.  Its ``data`` are the shifted positions."""
        from scipy.spatial import cKDTree

        L = self.lengths
        per = np.array(self.periodic)
        return cKDTree(np.where(per, np.mod(x, L), x + L), boxsize=np.where(per, L, 3.0 * L))

    def min_gap(self, x: np.ndarray, R: float) -> float:
        """Smallest gap of disks of radius ``R`` at ``x``: between two disks (minimum image, each
        disk's nearest neighbour from ``kdtree``) or to a wall; ``inf`` if there is none."""
        wg = self.wall_gaps(x, R)
        g = float(wg.min()) if wg.size else np.inf
        if len(x) > 1:
            tree = self.kdtree(x)
            d, _ = tree.query(tree.data, k=2)
            g = min(g, float(d[:, 1].min()) - 2 * R)
        return g

    def minimum_image(self, d: np.ndarray) -> np.ndarray:
        """Separation vectors ``d`` reduced to the minimum image."""
        L = self.lengths
        per = np.array(self.periodic)
        return np.where(per, d - L * np.round(d / L), d)

    def wall_gaps(self, x: np.ndarray, R: float) -> np.ndarray:
        """Gaps ``dist(B_i, wall) `` to every wall, shape (n, n_walls) (may be empty)."""
        cols = []
        for axis, L in ((0, self.Lx), (1, self.Ly)):
            if not self.periodic[axis]:
                cols += [x[:, axis] - R, L - x[:, axis] - R]
        return np.stack(cols, axis=1) if cols else np.zeros((len(x), 0))


@dataclass
class Particles:
    """Disks of one radius ``R``: centres ``x`` (n, 2), orientations ``theta`` (n,),
    slip amplitudes ``alpha`` (n,) (``alpha = 0``: passive) and second-mode ratios ``beta``
    (n,) (``beta > 0``: pullers, ``< 0``: pushers, ``0``: neutral; ``squirm.squirmer``)."""

    x: np.ndarray
    theta: np.ndarray
    alpha: np.ndarray
    R: float
    image: np.ndarray = field(default=None)
    beta: np.ndarray = field(default=0.0)

    def __post_init__(self):
        self.x = np.atleast_2d(np.asarray(self.x, dtype=float)).reshape(-1, 2)
        n = len(self.x)
        self.theta = np.broadcast_to(np.asarray(self.theta, dtype=float), (n,)).copy()
        self.alpha = np.broadcast_to(np.asarray(self.alpha, dtype=float), (n,)).copy()
        self.beta = np.broadcast_to(np.asarray(self.beta, dtype=float), (n,)).copy()
        if self.image is None:
            self.image = np.zeros((n, 2), dtype=np.int64)

    def __len__(self) -> int:
        return len(self.x)

    @property
    def active(self) -> np.ndarray:
        return self.alpha != 0.0

    def copy(self) -> Particles:
        return Particles(self.x.copy(), self.theta.copy(), self.alpha.copy(), self.R, self.image.copy(),
                         self.beta.copy())

    def unwrapped(self, box: Box) -> np.ndarray:
        return self.x + self.image * box.lengths

"""Wall-normal profiles of a channel suspension (walls at ``y = 0`` and ``y = H``), averaged over
the frames of a run: where the disks sit and where they point.

Area fraction in the strip ``a < y < b``: the area of each disk inside it, summed over the
disks, over ``L (b - a)``.  The area of the disk of radius R centred at height ``c`` below
``y = c + t`` (``|t| <= R``) is the integral of its chord ``2 sqrt(R^2 - s^2)``::

    A(t) = t sqrt(R^2 - t^2) + R^2 arcsin(t / R) + pi R^2 / 2,

0 below ``t = -R`` and ``pi R^2`` above ``t = R``; the disk's share of the strip is
``A(b - c) - A(a - c)``.  Over strips that tile ``[0, H]`` the profile's mean is the overall area
fraction ``N pi R^2 / (L H)`` exactly.

Polar order: the mean orientation ``p = (cos theta, sin theta)`` of the disks whose centres lie in
the strip.  The rheometer is point-symmetric about the channel's centre (the half-turn maps the
bottom wall, moving at ``-S e_x``, onto the top one and ``p`` onto ``-p``), so the profiles are
folded onto the distance ``d`` from the nearer wall with ``p`` of the top half turned,
``p -> -p``: then ``p_x > 0`` is swimming against the nearer wall's motion and ``p_y < 0`` toward
that wall, in both halves.
"""

from __future__ import annotations

import numpy as np

from ..rheology import correlated_stderr


def area_below(t: np.ndarray, R: float) -> np.ndarray:
    """``A(t)``: the area of a disk of radius ``R`` below the height ``t`` from its centre."""
    s = np.clip(np.asarray(t, dtype=float), -R, R)
    return s * np.sqrt(R * R - s * s) + R * R * np.arcsin(s / R) + np.pi * R * R / 2


def area_fraction(y: np.ndarray, R: float, L: float, edges: np.ndarray) -> np.ndarray:
    """Area fraction of each strip ``edges[j] < y < edges[j+1]`` covered by disks of radius ``R``
    centred at heights ``y`` (one frame, or several stacked: then their mean), in a channel of
    length ``L``."""
    c = np.atleast_2d(np.asarray(y, dtype=float))
    e = np.asarray(edges, dtype=float)
    cum = area_below(e[None, None, :] - c[:, :, None], R).sum(axis=1)  # (frames, edges)
    return (np.diff(cum, axis=1) / (L * np.diff(e))).mean(axis=0)


def folded(y: np.ndarray, theta: np.ndarray, H: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance from the nearer wall and the orientation with the top half turned (``p -> -p``,
    the half-turn of the module's docstring)."""
    y = np.asarray(y, dtype=float)
    top = y > H / 2
    d = np.where(top, H - y, y)
    px, py = np.cos(theta), np.sin(theta)
    return d, np.where(top, -px, px), np.where(top, -py, py)


def _stderr(x: np.ndarray, fill: float) -> float:
    """``rheology.correlated_stderr`` of a series of frames' means; a frame without a centre in
    the strip holds the mean (no information) and does not count as a sample."""
    k = np.isfinite(x)
    if k.sum() < 2:
        return float("nan")
    return correlated_stderr(np.where(k, x, fill)) * np.sqrt(len(x) / k.sum())


def wall_profiles(y: np.ndarray, theta: np.ndarray, R: float, L: float, H: float, width: float) -> dict:
    """Folded profiles over frames ``y, theta`` (frames, disks): strips of ``width`` from the wall
    to the centre line; per strip the area fraction (of both halves' strips together), the number
    of centres per frame and the mean ``p_x``, ``p_y`` of those centres, with the standard error
    of the mean from the series of the frames' means, correlated frames taken into account."""
    y, theta = np.atleast_2d(y), np.atleast_2d(theta)
    nb = int(np.floor(H / 2 / width + 1e-9))
    e = np.arange(nb + 1) * width
    phi = 0.5 * (area_fraction(y, R, L, e) + area_fraction(H - y, R, L, e))
    d, px, py = folded(y, theta, H)
    j = np.minimum((d / width).astype(int), nb)  # centres beyond the last full strip: dropped
    out = {"d": 0.5 * (e[1:] + e[:-1]), "edges": e, "area_fraction": phi}
    counts = np.stack([np.bincount(jf, minlength=nb + 1)[:nb] for jf in j])  # (frames, strips)
    out["centres_per_frame"] = counts.mean(axis=0)
    for name, p in (("p_x", px), ("p_y", py)):
        s = np.stack([np.bincount(jf, weights=pf, minlength=nb + 1)[:nb] for jf, pf in zip(j, p)])
        tot, n = s.sum(axis=0), counts.sum(axis=0)
        mean = np.divide(tot, n, out=np.full(nb, np.nan), where=n > 0)
        per_frame = np.divide(s, counts, out=np.full(s.shape, np.nan), where=counts > 0)
        out[name] = mean
        out[name + "_stderr"] = np.array([_stderr(per_frame[:, b], mean[b]) for b in range(nb)])
    return out

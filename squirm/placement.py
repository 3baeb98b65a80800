"""Initial configurations: random non-overlapping placement and ``--init`` CSV files."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import PlacementError, not_a_file
from .geometry import Box


def _gaps_to(box: Box, x: np.ndarray, c: np.ndarray, R: float) -> np.ndarray:
    d = box.minimum_image(x - c)
    return np.hypot(d[:, 0], d[:, 1]) - 2 * R


def random_placement(box: Box, n: int, R: float, h: float, rng: np.random.Generator,
                     attempts_per_particle: int = 2000) -> np.ndarray:
    """Random sequential addition: ``n`` centres with every gap ``>= h`` (also to walls)."""
    lo = np.array([0.0 if box.periodic[a] else R + h for a in range(2)])
    hi = box.lengths - lo
    x = np.zeros((0, 2))
    fails = 0
    while len(x) < n:
        c = lo + (hi - lo) * rng.random(2)
        if len(x) == 0 or _gaps_to(box, x, c, R).min() >= h:
            x = np.vstack([x, c])
            fails = 0
            continue
        fails += 1
        if fails > attempts_per_particle:
            frac = len(x) * np.pi * R**2 / box.area
            raise PlacementError(f"placed only {len(x)} of {n} particles (area fraction {frac:.3f} reached "
                                 f"with gaps >= h = {h:.3g}); ask for fewer")
    return x


def read_init(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """``x,y,theta`` per line, comma separated.

    Skipped: blank lines, ``#`` comments, and a header as the first line that is not
    all numbers (``x,y,theta``, as spreadsheets and pandas write it).  Refused with a
    message naming the line: another delimiter, a missing or extra column, a value that
    is not a number or not finite; and a file that is not text or holds no particle.
    """
    path = Path(path)
    if why := not_a_file(path):
        raise PlacementError(why)
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise PlacementError(f"{path}: not a text file (byte {e.start} is not UTF-8); "
                             "expected lines x,y,theta") from None
    except OSError as e:
        raise PlacementError(f"{path}: cannot be read ({e.strerror})") from None
    rows = []
    first = True
    for k, line in enumerate(text.splitlines(), start=1):
        s = line.split("#", 1)[0].strip()
        if not s:
            continue
        parts = [p.strip() for p in s.split(",")]
        numbers = [_number(p) for p in parts]
        if first and len(parts) > 1 and all(v is None for v in numbers):
            first = False  # a header line: column names
            continue
        first = False
        where = f"{path}:{k}"
        if len(parts) == 1:
            sep = next((d for d in (";", "\t", "|", " ") if d in s), None)
            if sep is not None:
                raise PlacementError(f"{where}: columns separated by {sep!r}; separate x,y,theta by commas")
        if len(parts) != 3:
            s = "s" if len(parts) != 1 else ""
            raise PlacementError(f"{where}: {len(parts)} column{s}, expected 3 (x,y,theta)")
        for name, p, v in zip(("x", "y", "theta"), parts, numbers):
            if v is None:
                raise PlacementError(f"{where}: {name} = {p!r} is not a number")
            if not np.isfinite(v):
                raise PlacementError(f"{where}: {name} = {p!r} is not finite")
        rows.append(numbers)
    if not rows:
        raise PlacementError(f"{path} holds no particle (expected lines x,y,theta)")
    a = np.array(rows)
    return a[:, :2], a[:, 2]


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def check_configuration(box: Box, x: np.ndarray, R: float, h: float) -> None:
    """Every centre inside the box and every gap (pairs, walls) at least ``h``."""
    for axis, name in ((0, "x"), (1, "y")):
        bad = np.nonzero((x[:, axis] < 0) | (x[:, axis] > box.lengths[axis]))[0]
        if bad.size:
            i = int(bad[0])
            raise PlacementError(f"particle {i} has {name} = {x[i, axis]:g} outside [0, {box.lengths[axis]:g}]")
    wg = box.wall_gaps(x, R)
    if wg.size and wg.min() < h - 1e-12:
        i = int(np.argmin(wg.min(axis=1)))
        raise PlacementError(f"particle {i} is {wg[i].min():.4g} from a wall; the minimum gap is h = {h:.4g}")
    n = len(x)
    if n > 1:
        i, j = np.triu_indices(n, 1)
        d = box.minimum_image(x[j] - x[i])
        g = np.hypot(d[:, 0], d[:, 1]) - 2 * R
        k = int(np.argmin(g))
        if g[k] < h - 1e-12:
            what = "overlap" if g[k] < 0 else "are closer than h"
            raise PlacementError(f"particles {i[k]} and {j[k]} {what} (gap {g[k]:.4g}; the minimum is h = {h:.4g})")

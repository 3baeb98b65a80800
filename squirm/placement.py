"""Initial configurations: random non-overlapping placement (random sequential addition, and
beyond what it reaches a compression with the contact projection) and ``--init`` CSV files."""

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


def _shaken(box: Box, x: np.ndarray, r: float, h: float, X: np.ndarray) -> np.ndarray | None:
    """``x + X`` with ``X`` projected onto the gaps of disks of radius ``r`` linearised at ``x``
    (eq. 22 with ``dt = 1``: ``D_k(r) + G_k . X >= h``, ``squirm.contact.project_newton``),
    wrapped; None where the projection does not end or a true gap ends below ``h``.  The
    distance ``|x_j - x_i + X_j - X_i|`` is convex in ``X``, so the linearised gap is a lower
    bound of the true one: the check fails only by round-off or on an empty set."""
    from .contact import near_gaps, project_newton

    gaps = near_gaps(box, x, r, X, 1.0, h * (1 + 1e-12))
    if len(gaps.b):
        V, _, _ = project_newton(X.ravel(), gaps, max_outer=20)
        if V is None:
            return None
        X = V.reshape(-1, 2)
    xn, _ = box.wrap(x + X)
    return xn if box.min_gap(xn, r) >= h else None


def compressed_placement(box: Box, n: int, R: float, h: float, rng: np.random.Generator,
                         start: float = 0.3, shake: float = 0.05, min_growth: float = 1e-3) -> tuple[np.ndarray, float]:
    """``n`` centres with every gap ``>= h`` by compression: radii growing under the contact
    projection (a Lubachevsky-Stillinger-like protocol with projected, not event-driven, moves).

    Random sequential addition at the radius ``r0`` whose effective area fraction
    ``n pi (r0 + h/2)^2 / |box|`` is ``start``; then, while ``r < R``: ``r' = min(R, r (1 + g))``
    and the centres move by the projection (``_shaken``) of a random shake
    ``X* ~ N(0, (shake r)^2)`` onto the gaps at radius ``r'``.  A growth the projection cannot
    realise is retried at ``g / 2``; a realised one raises ``g`` by 1.2 (``g <= 0.05``).  Below
    ``g = min_growth`` the packing is jammed for this protocol.  Returns the centres and the
    radius reached (``R``, or less where it jammed).  Everything random comes from ``rng``."""
    r = min(R, np.sqrt(start * box.area / (n * np.pi)) - h / 2)
    x = random_placement(box, n, r, h, rng)
    g = 0.02
    while r < R and g >= min_growth:
        r_new = min(R, r * (1 + g))
        xn = _shaken(box, x, r_new, h, shake * r * rng.standard_normal(x.shape))
        if xn is None:
            g /= 2
        else:
            x, r, g = xn, r_new, min(1.2 * g, 0.05)
    return x, r


def lattice_placement(box: Box, n: int, R: float, h: float, rng: np.random.Generator,
                      sweeps: int = 200, shake: float = 0.05) -> np.ndarray | None:
    """``n`` centres with every gap ``>= h`` from a triangular lattice, then shaken.

    The lattice: ``nx`` sites per row, ``ny`` rows (even where y is periodic, so the staggered
    rows close), spacings ``ax = Lx / nx`` and ``ay = Ly / ny`` (``R + h`` from the walls), with
    ``nx ny >= n`` and the smallest distance ``min(ax, sqrt(ax^2/4 + ay^2), 2 ay)`` largest; ``n`` of its
    sites drawn at random.  Then ``sweeps`` random shakes ``X* ~ N(0, (shake R)^2)``, each
    projected onto the gaps (``_shaken``), melt what order the vacancies and the density
    allow.  None if no such lattice has every gap ``>= h``."""
    best = None
    for nx in range(1, 4 * int(np.sqrt(n)) + 4):
        ny = int(np.ceil(n / nx))
        ny += int(box.periodic[1] and ny % 2 == 1)
        wx = box.Lx if box.periodic[0] else box.Lx - 2 * (R + h)
        wy = box.Ly if box.periodic[1] else box.Ly - 2 * (R + h)
        ax = wx / nx if box.periodic[0] else wx / max(nx - 0.5, 1e-300)
        ay = wy / ny if box.periodic[1] else wy / max(ny - 1, 1e-300)
        dmin = min(ax if nx > 1 else np.inf, np.hypot(ax / 2, ay) if ny > 1 else np.inf,
                   2 * ay if ny > 2 else np.inf)
        if best is None or dmin > best[0]:
            best = (dmin, nx, ny, ax, ay)
    dmin, nx, ny, ax, ay = best
    if dmin < 2 * R + h:
        return None
    ox = 0.0 if box.periodic[0] else R + h
    oy = 0.0 if box.periodic[1] else R + h
    sites = np.array([[ox + (i + 0.5 * (j % 2)) * ax, oy + j * ay] for j in range(ny) for i in range(nx)])
    x, _ = box.wrap(sites[np.sort(rng.choice(len(sites), n, replace=False))])
    for _ in range(sweeps):
        xn = _shaken(box, x, R, h, shake * R * rng.standard_normal(x.shape))
        if xn is not None:
            x = xn
    return x


def place(box: Box, n: int, R: float, h: float, rng: np.random.Generator) -> np.ndarray:
    """``n`` centres of radius ``R`` with every gap ``>= h``: random sequential addition
    (``random_placement``) where it places all ``n``; beyond, the compression
    (``compressed_placement``); beyond what it reaches (jammed), a shaken triangular lattice
    (``lattice_placement``).  ``PlacementError`` names the largest fraction reached."""
    try:
        return random_placement(box, n, R, h, rng)
    except PlacementError:
        pass
    x, r = compressed_placement(box, n, R, h, rng)
    if r >= R:
        return x
    x = lattice_placement(box, n, R, h, rng)
    if x is not None:
        return x
    target = n * np.pi * R**2 / box.area
    reached = n * np.pi * r**2 / box.area
    raise PlacementError(f"area fraction {target:.3f} cannot be placed with gaps >= h = {h:.3g}: the compression "
                         f"jammed at {reached:.3f} and no triangular lattice of {n} sites fits; ask for fewer")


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


# Positions read back from squirm's float32 trajectories (squirm.io.trajectory) are rounded to
# half a unit in the last place, at most 2^-25 L per coordinate for coordinates in [0, L]; a
# gap (a distance of two such points, or one to a wall) moves by at most 2 sqrt(2) 2^-25 L
# < 2^-23 L.  A gap within that of the margin is the margin.
FLOAT32_SLACK = 2.0**-23


def _pair(a: float, b: float) -> tuple[str, str]:
    """``a`` and ``b`` with the fewest significant digits (at least 4) that tell them apart."""
    for d in range(4, 18):
        sa, sb = f"{a:.{d}g}", f"{b:.{d}g}"
        if sa != sb:
            return sa, sb
    return sa, sb


def check_configuration(box: Box, x: np.ndarray, R: float, h: float) -> None:
    """Every centre inside the box and every gap (pairs, walls) at least ``h``, less the
    rounding of float32 coordinates (``FLOAT32_SLACK`` times the longer box side), so that a
    configuration of squirm's own trajectories at the margin is accepted; the message of a gap
    below it prints the digits that show the difference."""
    tol = FLOAT32_SLACK * max(box.Lx, box.Ly)
    for axis, name in ((0, "x"), (1, "y")):
        bad = np.nonzero((x[:, axis] < 0) | (x[:, axis] > box.lengths[axis]))[0]
        if bad.size:
            i = int(bad[0])
            raise PlacementError(f"particle {i} has {name} = {x[i, axis]:g} outside [0, {box.lengths[axis]:g}]")
    wg = box.wall_gaps(x, R)
    if wg.size and wg.min() < h - tol:
        i = int(np.argmin(wg.min(axis=1)))
        g, m = _pair(float(wg[i].min()), h)
        raise PlacementError(f"particle {i} is {g} from a wall; the minimum gap is h = {m}")
    n = len(x)
    if n > 1:
        i, j = np.triu_indices(n, 1)
        d = box.minimum_image(x[j] - x[i])
        g = np.hypot(d[:, 0], d[:, 1]) - 2 * R
        k = int(np.argmin(g))
        if g[k] < h - tol:
            what = "overlap" if g[k] < 0 else "are closer than h"
            a, m = _pair(float(g[k]), h)
            raise PlacementError(f"particles {i[k]} and {j[k]} {what} (gap {a}; the minimum is h = {m})")

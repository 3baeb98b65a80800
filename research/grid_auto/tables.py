"""Markdown tables of squirm/grid_table.py (the errors behind --grid auto), in percent, one row per
(quantity, margin/R, beta), and the grid each scene's default picks.

    python research/grid_auto/tables.py
"""

from squirm import resolution
from squirm.grid_table import ERRORS
from squirm.scenes import PAPER_MARGIN

rs = resolution.ratios()
print("| quantity (target, tol = 1 %) | margin/R | beta | " + " | ".join(f"{r:g}" for r in rs) + " |")
print("|---|---|---|" + "---|" * len(rs))
k_of = {q: k for t in resolution.TARGETS.values() for q, k in t}
for q in resolution.NAMES:
    for (m, b), row in sorted(ERRORS[q].items(), key=lambda kv: (kv[0][0] or 0, kv[0][1] or 0)):
        cells = []
        for r in rs:
            e = row.get(r)
            s = "–" if e is None else f"{100 * e:.2g}"
            cells.append(f"**{s}**" if e is not None and e <= k_of[q] * 0.01 else s)
        print(f"| {resolution.NAMES[q]} ({k_of[q]:g} %) | {'any' if m is None else m} | "
              f"{'any' if b is None else f'{b:g}'} | " + " | ".join(cells) + " |")

print()
print("| scene | R | margin/R | beta | grid | R/dx | bound by |")
print("|---|---|---|---|---|---|---|")
for scene, R in (("single", 0.05), ("pair", 0.05), ("wall", 0.05), ("suspension", 0.0195), ("rheometer", 0.015),
                 ("suspension", 0.05), ("rheometer", 0.05)):
    for beta in (0.0, -2.0, 2.0):
        try:
            c = resolution.choose(scene, R, 0.01, PAPER_MARGIN, beta)
            print(f"| {scene} | {R:g} | {PAPER_MARGIN / R:.3g} | {beta:g} | {c.grid} | {c.r:g} | "
                  f"{resolution.NAMES[c.worst]} {100 * c.worst_error:.2g} % of {100 * c.worst_target:.2g} % |")
        except resolution.NoResolution as e:
            print(f"| {scene} | {R:g} | {PAPER_MARGIN / R:.3g} | {beta:g} | – | – | {e} |")

"""The table behind ``--grid auto`` (``squirm/grid_table.py``): the error of every target quantity
at R/dx cells per radius, for each contact margin in units of R and each beta (JSON lines on
stdout, one per measurement, so an interrupted run keeps what it measured).

Geometry in units of R (``--R``, default 0.1: the unit box is 10 R wide); each quantity is
measured at the working grids and against ``--ref-grid`` (at least twice finer than every
working grid; the isolated cases also at ``--check-grid``, whose distance to the reference
bounds the reference's own error).

* ``--part isolated``: ``squirm.studies.accuracy.isolated_cases`` for every margin and beta:
  the single squirmer, pairs at 2.5 R, 3 R and at the margin, walls at 1.5 R, 2 R and at the
  margin, the passive disk in shear, and a squirmer at the margin from the sheared wall swimming
  both ways (``eta_app`` and its active part).
* ``--part dense``: for every margin and beta, ``--seeds`` random placements of ``--n`` disks
  (10 of R = 0.1: 31 %) with every gap >= the margin, and the configurations ``--stepped`` of a
  run with contacts from the first (a swimmer moves 0.1 R per step, so the contacts hold pairs
  at the margin); the worst particle's velocity and rotation errors.
* ``--assemble FILE [FILE ...]``: read the JSON lines of the parts and write the table module.

Usage (the table in squirm/grid_table.py; each part runs on one thread, the two side by side)::

    OMP_NUM_THREADS=1 python benchmarks/grid_table.py --part isolated > isolated.jsonl
    OMP_NUM_THREADS=1 python benchmarks/grid_table.py --part dense > dense.jsonl
    OMP_NUM_THREADS=1 python benchmarks/grid_table.py --part dense --betas=-2,2 --seeds 1,2,3,4 > dense_beta.jsonl
    python benchmarks/grid_table.py --assemble isolated.jsonl dense.jsonl dense_beta.jsonl --write squirm/grid_table.py
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from _common import header, parser

from squirm.studies.accuracy import errors, isolated_cases, method, nearest_gaps, random_config, stepped_configs

MARGINS = "0.08,0.1,0.2,0.269,0.5"  # 0.269: the rheometer's, sqrt(2)/350 / 0.015 = 0.2694
GRIDS = "25,30,35,40,50,55,60,75,100,125,150,200"
# quantities that do not depend on the margin, and those that do not depend on beta
NO_MARGIN = ("single_speed", "single_transverse", "pair2.5_omega", "pair3_omega", "wall1.5_omega",
             "wall2_omega", "shear_omega")
NO_BETA = ("shear_omega", "shearwallM_eta0")


def line(**fields) -> None:
    print(json.dumps(fields), flush=True)


def isolated(a, margins, betas, grids):
    for g in [*grids, a.check_grid, a.ref_grid]:
        built = {}
        for m in margins:
            for b in betas:
                for name, (box, P, value) in isolated_cases(a.R, m * a.R, b).items():
                    if (name in NO_MARGIN and m != margins[0]) or (name in NO_BETA and b != betas[0]):
                        continue
                    key = (box.periodic, box.wall_speed)
                    if key not in built:
                        built[key] = method(g, box=box)
                    t0 = time.perf_counter()
                    s = built[key].solve(P)
                    line(kind="isolated", case=name, margin=None if name in NO_MARGIN else m,
                         beta=None if name in NO_BETA else b, grid=g, r=a.R * g, value=float(value(s, built[key])),
                         solve_s=time.perf_counter() - t0)


def dense(a, margins, betas, grids):
    working = {g: method(g) for g in grids}
    ref_m = method(a.ref_grid)
    stepped = [int(k) for k in a.stepped.split(",")] if a.stepped else []
    for m in margins:
        for b in betas:
            seeds = [int(s) for s in a.seeds.split(",")]
            configs = [(f"seed {s}", random_config(s, a.n, a.R, m * a.R, b)) for s in seeds]
            if stepped:
                run = stepped_configs(configs[0][1], method(a.step_grid), max(stepped), m * a.R, move=0.1 * a.R)
                configs += [(f"seed {seeds[0]} step {k}", run[k]) for k in stepped]
            for name, P in configs:
                t0 = time.perf_counter()
                ref = ref_m.solve(P)
                ref_s = time.perf_counter() - t0
                gaps = nearest_gaps(P)
                for g in grids:
                    e = errors(working[g].solve(P), ref)
                    line(kind="dense", margin=m, beta=b, config=name, grid=g, r=a.R * g, ref_grid=a.ref_grid,
                         ref_s=ref_s, min_gap_R=float(gaps.min() / a.R),
                         worst_w_gap_R=float(gaps[e["worst_w"]] / a.R), **e)


def assemble(files: list[str]) -> dict:
    """``{quantity: {(margin, beta): {r: |relative error|}}}`` from the JSON lines; the worst
    over configurations (dense) and over swimming directions (the sheared wall)."""
    iso: dict = {}
    table: dict = {}
    cmds = []
    for f in files:
        for text in Path(f).read_text().splitlines():
            d = json.loads(text)
            if "benchmark" in d:
                cmds.append(d["command"])
            elif d["kind"] == "isolated":
                iso.setdefault((d["case"], d["margin"], d["beta"]), {})[d["r"]] = d["value"]
            elif d["kind"] == "dense":
                for q, key in (("dense_v", "max_dv"), ("dense_omega", "max_dw")):
                    row = table.setdefault(q, {}).setdefault((d["margin"], d["beta"]), {})
                    row[d["r"]] = max(row.get(d["r"], 0.0), d[key])

    def put(q, m, b, errs):
        row = table.setdefault(q, {}).setdefault((m, b), {})
        for r, e in errs.items():
            row[r] = max(row.get(r, 0.0), e)

    rmax = max(r for v in iso.values() for r in v)
    work = lambda vals: {r: v for r, v in vals.items() if r <= rmax / 2}  # noqa: E731 - against a grid >= 2x finer
    for (case, m, b), vals in iso.items():
        if case.startswith("shearwallM"):
            continue
        ref = vals[rmax]
        scale = abs(ref) if case != "single_transverse" else abs(iso[("single_speed", None, b)][rmax])
        put(case, m, b, {r: abs(v - ref) / scale for r, v in work(vals).items()})
    for (case, m, b), vals in iso.items():
        if case in ("shearwallM_eta+", "shearwallM_eta-"):
            passive = iso[("shearwallM_eta0", m, None)]
            put("shearwallM_eta", m, b, {r: abs(v - vals[rmax]) / abs(vals[rmax]) for r, v in work(vals).items()})
            act_ref = vals[rmax] - passive[rmax]
            put("shearwallM_active", m, b, {r: abs((v - passive[r]) - act_ref) / abs(act_ref)
                                             for r, v in work(vals).items()})
    return {"commands": cmds, "table": table}


def write_module(t: dict, path: str) -> None:
    rows = []
    for q in sorted(t["table"]):
        rows.append(f"    {q!r}: {{")
        for (m, b), errs in sorted(t["table"][q].items(), key=lambda kv: (kv[0][0] or 0, kv[0][1] or 0)):
            cells = ", ".join(f"{r:g}: {e:.3g}" for r, e in sorted(errs.items()))
            rows.append(f"        ({m!r}, {b!r}): {{{cells}}},")
        rows.append("    },")
    cmds = "\n".join(f"#   {c}" for c in t["commands"])
    Path(path).write_text(f'''"""The measured errors behind ``--grid auto`` (``squirm.resolution``): written by
``python benchmarks/grid_table.py --assemble ... --write squirm/grid_table.py``; do not edit.

``ERRORS[quantity][(margin / R, beta)][R / dx]`` is the |relative error| against a grid at least
twice finer (``None``: the quantity depends on neither); docs/accuracy.md#choosing-the-grid---grid-auto.
"""

# measured with:
{cmds}
ERRORS = {{
{chr(10).join(rows)}
}}
''')


def main():
    ap = parser(__doc__)
    ap.add_argument("--part", choices=("isolated", "dense"))
    ap.add_argument("--R", type=float, default=0.1)
    ap.add_argument("--n", type=int, default=10, help="disks per dense configuration (10 of R = 0.1: 31 %%)")
    ap.add_argument("--margins", default=MARGINS, help="contact margins in units of R")
    ap.add_argument("--betas", default="0", help="betas (isolated: 0,-2,2)")
    ap.add_argument("--seeds", default="1,2,3,4,5,6")
    ap.add_argument("--stepped", default="5,10,15", help="steps of the contact run kept (empty: none)")
    ap.add_argument("--step-grid", type=int, default=75, help="grid of the contact run")
    ap.add_argument("--grids", default=GRIDS)
    ap.add_argument("--ref-grid", type=int, default=400)
    ap.add_argument("--check-grid", type=int, default=300)
    ap.add_argument("--assemble", nargs="+", default=None, metavar="FILE")
    ap.add_argument("--write", default=None, help="with --assemble: the module to write")
    a = ap.parse_args()
    if a.assemble:
        t = assemble(a.assemble)
        if a.write:
            write_module(t, a.write)
        else:
            json.dump({q: {str(k): v for k, v in rows.items()} for q, rows in t["table"].items()}, sys.stdout, indent=1)
        return
    margins = [float(m) for m in a.margins.split(",")]
    betas = [float(b) for b in a.betas.split(",")]
    grids = [int(g) for g in a.grids.split(",")]
    print(json.dumps({"benchmark": "grid_table", **header()}), flush=True)
    (isolated if a.part == "isolated" else dense)(a, margins, betas, grids)


if __name__ == "__main__":
    main()

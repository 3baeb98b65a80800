"""METIS in its child process (``squirm/fem/metis.py``) against METIS in the process itself, on
one step's graph (JSON on stdout).

One step's constrained system of the rheometer (``--n`` disks of ``--radius``, seed 0, the
defaults otherwise: ``--grid auto``, cut-FEM) is assembled once, and the vertex graph that
``ordering.metis_order`` hands to METIS is caught.  Then, alternately ``--repeat`` times each,
in the same process: ``pymetis.nested_dissection`` called here (the path before the child) and
``metis.nested_dissection`` (the child: the graph through a pipe, the order back).  The
child is started before the first timed call, as a run starts it on its first step.
Reported: the median time of each, their ratio, and whether the two orders are equal
(expected: the same library, the same seed).  Usage: ``OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
python research/step_performance/metis_child.py [--n 450] [--radius 0.015] [--grid auto] [--repeat 5]``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from squirm import __version__


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=450)
    ap.add_argument("--radius", type=float, default=0.015)
    ap.add_argument("--grid", default="auto")
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    import pymetis

    from squirm.fem import metis, ordering
    from squirm.scenes import Common, build_method, rheometer

    c = Common(grid=a.grid if a.grid == "auto" else int(a.grid), radius=a.radius, seed=0)
    sc = rheometer(c, n=a.n)
    m = build_method(sc.box, c)
    S = m.assemble(sc.particles)
    caught = {}
    inner = ordering._nested_dissection

    def catch(xadj, adj, wt):
        caught.update(xadj=xadj, adj=adj, wt=wt)
        return inner(xadj, adj, wt)

    ordering._nested_dissection = catch
    m._metis_order(S, len(sc.particles))
    ordering._nested_dissection = inner
    g = caught

    def here():
        return np.asarray(pymetis.nested_dissection(pymetis.CSRAdjacency(g["xadj"], g["adj"]), vweights=g["wt"],
                                                    options=pymetis.Options(seed=0))[0], dtype=np.int64)

    def child():
        return metis.nested_dissection(g["xadj"], g["adj"], g["wt"])

    runs, perms = {"in_process": [], "child": []}, {}
    for _ in range(a.repeat):
        for name, f in (("in_process", here), ("child", child)):
            t0 = time.perf_counter()
            perms[name] = f()
            runs[name].append(time.perf_counter() - t0)
    med = {k: float(np.median(v)) for k, v in runs.items()}
    print(json.dumps({"benchmark": "metis_child", "version": __version__, "grid": c.grid, "n": len(sc.particles),
                      "graph_vertices": int(len(g["wt"])), "graph_adjacency": int(len(g["adj"])),
                      "repeat": a.repeat, "median_s": med,
                      "ratio_child_to_in_process": med["child"] / med["in_process"],
                      "overhead_s": med["child"] - med["in_process"],
                      "same_order": bool(np.array_equal(perms["in_process"], perms["child"])), "runs_s": runs},
                     indent=1))


if __name__ == "__main__":
    main()

"""How far the campaign's error bars can be trusted (issue: the campaign, "error bars that mean
something").

For every eta_app series of the campaign directories given (``squirm viscosity --out DIR`` or
the committed ``docs/*/eta_app/*.csv``), over its steady window (``rheology.steady_mean``):

* the reported standard error ``sqrt(2 tau_int var / n)``;
* the blocking curve of Flyvbjerg & Petersen (J. Chem. Phys. 91, 461, 1989): the naive
  standard error of the means of blocks of ``B = 1, 2, 4, ...`` samples.  It rises with ``B``
  and levels off at the true standard error once a block is much longer than the correlation;
  without a plateau the series is too short to show one, and the largest blocks (few of them,
  so the error of the error is ``1/sqrt(2 (m - 1))`` for ``m`` blocks) bound it from below;
* the calibration of the estimator on a surrogate of the same length: AR(1) series
  ``x_t = phi x_{t-1} + e_t`` with ``phi = (2 tau - 1)/(2 tau + 1)`` (so
  ``tau_int = (1 + phi)/(2 (1 - phi)) = tau`` exactly), whose true standard error of the mean
  is the spread of the means of ``K`` independent series.  On a short series the estimator
  reports a ``tau_int`` below the true one, so the surrogate's ``tau`` is the one whose
  *estimated* ``tau_int`` (mean over the series) equals the run's, found by a few secant-free
  rescalings ``tau <- tau * observed / estimated`` (capped at ``n / 8``: beyond that a run
  this long cannot tell its correlation time, and ``resolved`` is false).  ``calibration`` =
  mean estimated error / true error: below 1, the reported error is low by that factor.

Prints JSON::

    python benchmarks/error_bars.py docs/visc_paper docs/visc_paper_penalty > docs/bench_error_bars.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


from squirm.rheology import K, blocking, calibration, steady_mean
from squirm.studies.viscosity import collect

def report(dirs: list[str]) -> dict:
    res = {"K": K, "runs": {}}
    for d in dirs:
        for r in collect(Path(d)):
            s = steady_mean(r.eta_app)
            w = r.eta_app[s["start"]:]
            bl = blocking(w)
            cal = calibration(s["tau_int"], s["n"])
            res["runs"][f"{d}:{r.id}"] = {
                "method": r.meta.get("method"), "finished": r.finished, "steps": r.steps,
                "eta_eff": s["mean"], "stderr": s["stderr"], "tau_int": s["tau_int"], "n": s["n"],
                "start": s["start"], "blocking": bl, "stderr_largest_blocks": bl[-1]["stderr"] if bl else None,
                "surrogate": cal, "stderr_calibrated": s["stderr"] / cal["calibration"],
            }
    return res


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    print(json.dumps(report(sys.argv[1:]), indent=1))

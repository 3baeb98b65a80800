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

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from squirm.rheology import integrated_autocorrelation_time, steady_mean  # noqa: E402
from squirm.viscosity import collect  # noqa: E402

K = 4000  # surrogate series per calibration: the true error to 1/sqrt(2 K) = 1.1 %
ITER_K = 1000  # per rescaling of the surrogate's tau


def blocking(w: np.ndarray) -> list[dict]:
    """Naive standard errors of block means, block length doubling while >= 8 blocks remain."""
    out, b, size = [], np.asarray(w, dtype=float), 1
    while len(b) >= 8:
        m = len(b)
        out.append({"block": size, "blocks": m, "stderr": float(np.sqrt(b.var(ddof=1) / m)),
                    "rel_err_of_err": float(1 / np.sqrt(2 * (m - 1)))})
        b = 0.5 * (b[0:m // 2 * 2:2] + b[1:m // 2 * 2:2])
        size *= 2
    return out


def ar1(rng: np.random.Generator, phi: float, n: int, k: int) -> np.ndarray:
    """``k`` stationary AR(1) series of ``n`` samples, unit innovations."""
    e = rng.normal(size=(k, n))
    x = np.empty((k, n))
    x[:, 0] = e[:, 0] / np.sqrt(1 - phi**2)
    for t in range(1, n):
        x[:, t] = phi * x[:, t - 1] + e[:, t]
    return x


def _surrogate(tau: float, n: int, k: int, seed: int) -> tuple[np.ndarray, np.ndarray, float]:
    phi = (2 * tau - 1) / (2 * tau + 1)
    x = ar1(np.random.default_rng(seed), phi, n, k)
    taus = np.array([integrated_autocorrelation_time(s) for s in x])
    return x, taus, float(x.mean(axis=1).std(ddof=1))


def calibration(tau_obs: float, n: int, seed: int = 0, rounds: int = 4) -> dict:
    """The estimator against the truth on AR(1) surrogates of ``n`` samples whose estimated
    ``tau_int`` matches the run's ``tau_obs`` (module docstring)."""
    tau_obs = max(tau_obs, 0.5 + 1e-9)
    tau, cap, resolved = tau_obs, n / 8, True
    for i in range(rounds):
        _, taus, _ = _surrogate(tau, n, ITER_K, seed + 1 + i)
        tau = tau * tau_obs / taus.mean()
        if tau > cap:
            tau, resolved = cap, False
            break
    x, taus, true = _surrogate(tau, n, K, seed)
    est = np.sqrt(2 * taus * x.var(axis=1, ddof=1) / n)
    return {"tau_true": float(tau), "tau_estimated_mean": float(taus.mean()), "resolved": resolved,
            "stderr_true_unit": true, "calibration": float(est.mean() / true),
            "calibration_median": float(np.median(est) / true)}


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

"""Coverage of the mean's 95% interval on lognormal samples: bootstrap-t against t and percentile.

    python bench/interval_coverage.py

Prints, per (sigma, runs), the share of 2000 seeded samples whose interval
holds the true mean exp(sigma^2 / 2): the library's interval
(``aggregate.mean_interval``, studentized bootstrap), Student's t, and the
percentile bootstrap (2000 resamples).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from tlqr_drake.analysis.aggregate import mean_interval

SETTINGS = ((0.5, 100), (0.8, 100), (1.0, 200))
REPETITIONS = 2000


def main() -> None:
    print("| lognormal σ | runs | bootstrap-t (library) | Student's t | percentile bootstrap |")
    print("|---|---|---|---|---|")
    for sigma, runs in SETTINGS:
        rng = np.random.default_rng(2026)
        true_mean = math.exp(sigma ** 2 / 2)
        hits = np.zeros(3)
        for _ in range(REPETITIONS):
            x = rng.lognormal(0.0, sigma, runs)
            half = stats.t.ppf(0.975, runs - 1) * x.std(ddof=1) / math.sqrt(runs)
            means = x[np.random.default_rng(0).integers(0, runs, (2000, runs))].mean(axis=1)
            intervals = (mean_interval(x), (x.mean() - half, x.mean() + half),
                         tuple(np.quantile(means, [0.025, 0.975])))
            hits += [low <= true_mean <= high for low, high in intervals]
        print(f"| {sigma:g} | {runs} | " + " | ".join(f"{h / REPETITIONS:.2%}" for h in hits)
              + " |", flush=True)


if __name__ == "__main__":
    main()

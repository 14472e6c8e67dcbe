"""How often the benchmark's 95 % intervals over seeds hold the true value, with few seeds.

Simulates studies whose per-seed zero-shot rates are ``base + slope * k`` plus normal seed noise of
SD ``--sd`` percentage points, with ``--seeds`` seeds at each k, and counts how often each interval
holds the true slope: the t-interval of the least-squares slope (what ``getup_bench.eval.stats.trend``
reports) and a BCa bootstrap that resamples the seeds within each k, and how often the trend's
one-sided t-test finds the slope above zero at p < 0.05 (its power at that slope). Then, for each seed count
of ``--mean-seeds``, how often the 95 % BCa bootstrap CI of a mean (``stats.summarize``, the
paper's interval, which every entry reports) holds the true mean.

    .venv/bin/python tools/interval_coverage.py --seeds 1:3,2:3,3:3,4:2,5:2,6:3 --sd 22 --studies 1000
"""

from __future__ import annotations

import argparse
import sys
import warnings

import numpy as np
from scipy import stats as st

from getup_bench.eval.stats import CONFIDENCE, summarize, trend


class ToolError(Exception):
    """Bad input, reported as one line."""


def seeds_per_k(text: str) -> dict[int, int]:
    try:
        design = {int(k): int(n) for k, _, n in (item.partition(":") for item in text.split(","))}
    except ValueError:
        raise ToolError(f"--seeds {text}: give K:SEEDS pairs, e.g. 1:3,2:2,6:3") from None
    if len(design) < 2 or min(design.values()) < 1 or sum(design.values()) < 3:
        raise ToolError(f"--seeds {text}: give two or more k, at least one seed each and three in all")
    return design


def bootstrap_within_k(values: dict[int, np.ndarray], n_resamples: int, seed: int) -> tuple[float, float] | None:
    """BCa bootstrap interval of the OLS slope, the seeds resampled within each k."""
    ks = list(values)

    def slope(*samples, axis=-1):  # the jackknife of BCa passes samples with one seed left out
        x = np.concatenate([np.full(s.shape[-1], k, float) for k, s in zip(ks, samples, strict=True)])
        dx = x - x.mean()
        y = np.concatenate(samples, axis=-1)
        return (y - y.mean(axis=-1, keepdims=True)) @ dx / (dx @ dx)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            res = st.bootstrap(tuple(values[k] for k in ks), slope, n_resamples=n_resamples,
                               confidence_level=CONFIDENCE, method="BCa", vectorized=True,
                               random_state=np.random.RandomState(seed))  # fmt: skip
        except ValueError:
            return None
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    return (lo, hi) if np.isfinite(lo) and np.isfinite(hi) else None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1:3,2:3,3:3,4:2,5:2,6:3", help="K:SEEDS pairs (default: the v2 study)")
    ap.add_argument("--sd", type=float, default=22.0, help="seed-to-seed SD, percentage points")
    ap.add_argument("--slope", type=float, default=6.7, help="true slope, pp per morphology")
    ap.add_argument("--studies", type=int, default=1000)
    ap.add_argument("--resamples", type=int, default=2000, help="bootstrap resamples a study")
    ap.add_argument("--mean-seeds", default="2,3,5,10", help="seed counts of the means' CIs (comma-separated)")
    args = ap.parse_args(argv)
    try:
        design = seeds_per_k(args.seeds)
        try:
            mean_seeds = [int(n) for n in args.mean_seeds.split(",")]
        except ValueError:
            raise ToolError(f"--mean-seeds {args.mean_seeds}: give seed counts, e.g. 2,3,5,10") from None
        if min(mean_seeds) < 2:
            raise ToolError(f"--mean-seeds {args.mean_seeds}: a mean's CI needs two or more seeds")
        if args.studies < 1 or args.resamples < 100 or args.sd <= 0:
            raise ToolError("--studies >= 1, --resamples >= 100 and --sd > 0, e.g. --studies 1000 --sd 22")
    except ToolError as exc:
        print(f"interval_coverage: {exc}", file=sys.stderr)
        return 2
    rng = np.random.default_rng(0)
    held = {"t-interval": [], "bootstrap within k": []}
    found = []
    widths = {name: [] for name in held}
    for i in range(args.studies):
        values = {k: 30 + args.slope * k + args.sd * rng.standard_normal(n) for k, n in design.items()}
        fit = trend(values)
        found.append(fit.p is not None and fit.p < 0.05)
        for name, ci in (("t-interval", fit.ci95), ("bootstrap within k", bootstrap_within_k(values, args.resamples, i))):
            if ci is not None:
                held[name].append(ci[0] <= args.slope <= ci[1])
                widths[name].append(ci[1] - ci[0])
    print(f"slope: seeds per k {design}, seed SD {args.sd:g} pp, true slope {args.slope:g} pp, {args.studies} studies")
    print("| interval | covers the true slope | median width, pp | studies with an interval |")
    print("|---|---:|---:|---:|")
    for name, hits in held.items():
        print(f"| {name} | {np.mean(hits):.1%} | {np.median(widths[name]):.1f} | {len(hits)} |")
    print(f"the trend's t-test finds the slope above zero (p < 0.05) in {np.mean(found):.1%} of the studies")
    print(f"\nmean: seed SD {args.sd:g} pp, {args.studies} studies a seed count")
    print("| seeds | BCa bootstrap CI covers the true mean | median width, pp |")
    print("|---:|---:|---:|")
    for n in mean_seeds:
        cis = [summarize(50 + args.sd * rng.standard_normal(n), seed=i).ci95 for i in range(args.studies)]
        hits = [lo <= 50 <= hi for lo, hi in cis]
        print(f"| {n} | {np.mean(hits):.1%} | {np.median([hi - lo for lo, hi in cis]):.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

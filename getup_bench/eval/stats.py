"""Statistics over per-seed success rates; the means' CIs as the paper computes them.

One value per independently trained policy (seed). ``summarize`` gives mean, sample SD, SEM and a
95 % BCa bootstrap CI (10,000 resamples, seeded); ``welch`` gives Welch's t-test and the Welch CI
of the difference of means; ``wilson`` is the binomial CI of one policy's rate over N episodes;
``trend`` is the least-squares slope of per-seed rates against the number of training robots.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy import stats as st

N_RESAMPLES = 10_000
CONFIDENCE = 0.95


@dataclass(frozen=True)
class Summary:
    """Summary of per-seed values. ``ci95`` is ``None`` when it cannot be computed (see ``note``)."""

    mean: float
    sd: float | None
    sem: float | None
    ci95: tuple[float, float] | None
    n_seeds: int
    note: str | None = None

    def to_dict(self) -> dict:
        d = asdict(self)
        d["ci95"] = list(self.ci95) if self.ci95 is not None else None
        if d["note"] is None:
            del d["note"]
        return d


@dataclass(frozen=True)
class Welch:
    """Welch's unequal-variance t-test of ``a`` vs ``b``; ``diff`` = mean(a) - mean(b)."""

    t: float | None
    p: float | None
    df: float | None
    diff: float
    diff_ci95: tuple[float, float] | None
    mean_a: float
    mean_b: float
    n_a: int
    n_b: int
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["diff_ci95"] = list(self.diff_ci95) if self.diff_ci95 is not None else None
        return d


def _as_array(values: Sequence[float]) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError("expected a non-empty 1-D sequence of per-seed values")
    if not np.all(np.isfinite(arr)):
        raise ValueError("per-seed values must be finite")
    return arr


def bca_ci(values: Sequence[float], seed: int = 0, n_resamples: int = N_RESAMPLES) -> tuple[float, float]:
    """95 % BCa bootstrap CI of the mean (``scipy.stats.bootstrap``; ``random_state=seed``).

    ``random_state`` (a seeded ``RandomState``) is what reproduces paper-results.json; scipy's
    newer ``rng`` argument draws a different stream.
    """
    arr = _as_array(values)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = st.bootstrap(
            (arr,),
            np.mean,
            n_resamples=n_resamples,
            confidence_level=CONFIDENCE,
            method="BCa",
            random_state=np.random.RandomState(seed),
        )
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def summarize(per_seed_rates: Sequence[float], seed: int = 0) -> Summary:
    """Mean, SD (ddof=1), SEM, 95 % BCa CI over per-seed values.

    All-equal samples get the CI ``[v, v]``; a single seed gets ``sd``/``sem``/``ci95`` = ``None``.
    """
    arr = _as_array(per_seed_rates)
    n = int(arr.size)
    mean = float(arr.mean())
    if n == 1:
        return Summary(mean, None, None, None, 1, note="one seed: no spread or confidence interval")
    sd = float(arr.std(ddof=1))
    sem = sd / math.sqrt(n)
    if np.all(arr == arr[0]):
        return Summary(mean, 0.0, 0.0, (mean, mean), n, note="all seeds equal: degenerate CI [v, v]")
    lo, hi = bca_ci(arr, seed=seed)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        # BCa can fail on nearly-degenerate samples; fall back to the percentile bootstrap.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = st.bootstrap(
                (arr,),
                np.mean,
                n_resamples=N_RESAMPLES,
                method="percentile",
                random_state=np.random.RandomState(seed),
            )
        lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
        return Summary(mean, sd, sem, (lo, hi), n, note="BCa undefined; percentile bootstrap CI")
    return Summary(mean, sd, sem, (lo, hi), n)


def welch(a: Sequence[float], b: Sequence[float]) -> Welch:
    """Welch's t-test (``ttest_ind(equal_var=False)``) and the Welch-Satterthwaite 95 % CI of the
    difference ``mean(a) - mean(b)``. Undefined statistics (n < 2, zero variance in both) are ``None``."""
    xa, xb = _as_array(a), _as_array(b)
    na, nb = int(xa.size), int(xb.size)
    ma, mb = float(xa.mean()), float(xb.mean())
    diff = ma - mb
    if na < 2 or nb < 2:
        return Welch(None, None, None, diff, None, ma, mb, na, nb, ["needs at least 2 seeds on each side"])
    # A constant sample has variance exactly 0; float arithmetic can leave ~1e-34 (e.g. ten 0.07s),
    # which would turn "undefined" into t ~ 1e15, so compare the values themselves (as summarize does).
    va = 0.0 if np.all(xa == xa[0]) else float(xa.var(ddof=1)) / na
    vb = 0.0 if np.all(xb == xb[0]) else float(xb.var(ddof=1)) / nb
    se2 = va + vb
    if se2 == 0.0:  # no spread on either side: no interval either (a [d, d] would read as certainty)
        return Welch(
            None,
            None,
            None,
            diff,
            None,
            ma,
            mb,
            na,
            nb,
            ["zero variance on both sides: t-test undefined"],
        )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = st.ttest_ind(xa, xb, equal_var=False)
    df = se2**2 / (va**2 / (na - 1) + vb**2 / (nb - 1))
    half = float(st.t.ppf(0.5 + CONFIDENCE / 2, df)) * math.sqrt(se2)
    return Welch(
        float(res.statistic), float(res.pvalue), float(df), diff, (diff - half, diff + half), ma, mb, na, nb
    )


def wilson(successes: int, episodes: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval of a binomial rate (one policy, ``episodes`` evaluation episodes)."""
    if episodes <= 0 or not 0 <= successes <= episodes:
        raise ValueError(f"need 0 <= successes <= episodes and episodes > 0, got {successes}/{episodes}")
    z = float(st.norm.ppf(0.5 + confidence / 2))
    p = successes / episodes
    denom = 1 + z * z / episodes
    centre = (p + z * z / (2 * episodes)) / denom
    half = z * math.sqrt(p * (1 - p) / episodes + z * z / (4 * episodes * episodes)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclass(frozen=True)
class Trend:
    """Least-squares slope of per-seed values against the number of training morphologies k.

    ``ci95``: the slope's t-interval (``scipy.stats.linregress``'s standard error, n − 2 degrees of
    freedom), ``None`` with two points; ``p``: one-sided t-test of slope > 0, the same model. A
    bootstrap over the seeds within each k is not used: with two or three seeds a k it resamples
    too little spread and its 95 % interval covers the true slope far less often
    (``tools/interval_coverage.py``)."""

    slope: float
    ci95: tuple[float, float] | None
    p: float | None
    ks: tuple[int, ...]
    n_seeds: int
    note: str | None = None

    def to_dict(self) -> dict:
        d = asdict(self)
        d["ci95"] = list(self.ci95) if self.ci95 is not None else None
        d["ks"] = list(self.ks)
        return d


def trend(values_by_k: dict[int, Sequence[float]]) -> Trend:
    """The scaling trend of per-seed values ``{k: [value per seed]}`` (at least two k)."""
    ks = tuple(sorted(k for k, v in values_by_k.items() if len(v)))
    if len(ks) < 2:
        raise ValueError(f"a trend needs per-seed values at two or more k, got k = {list(ks)}")
    x = np.concatenate([np.full(len(values_by_k[k]), k, float) for k in ks])
    y = np.concatenate([_as_array(values_by_k[k]) for k in ks])
    n = len(y)
    dx = x - x.mean()
    slope = float((y - y.mean()) @ dx / (dx @ dx))
    if n == 2:
        return Trend(slope, None, None, ks, n, note="two points: no interval or test")
    if np.ptp(y) == 0:
        return Trend(slope, (slope, slope), None, ks, n, note="all values equal: degenerate CI")
    fit = st.linregress(x, y, alternative="greater")
    half = float(st.t.ppf(0.5 + CONFIDENCE / 2, n - 2) * fit.stderr)
    note = "every point on the line: degenerate CI" if half == 0 else None
    return Trend(slope, (slope - half, slope + half), float(fit.pvalue), ks, n, note=note)

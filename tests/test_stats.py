"""Statistics reproduce the paper's numbers (paper-results.json) from its per-seed values."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as st

from getup_bench.eval.stats import summarize, trend, welch, wilson

PAPER_RESULTS = Path(__file__).resolve().parents[2] / "shared" / "reference" / "paper-results.json"

ROBOTS = ["bez1", "op3_rot", "bez2", "bez3", "sigmaban", "wolfgang", "nugus"]


@pytest.fixture(scope="module")
def paper() -> dict:
    if not PAPER_RESULTS.exists():
        pytest.skip(f"paper results not found at {PAPER_RESULTS}")
    return json.loads(PAPER_RESULTS.read_text())


@pytest.mark.parametrize("robot", ROBOTS)
def test_loo_diagonal_matches_paper(paper, robot):
    cell = paper["loo"][robot][robot]
    s = summarize(cell["per_seed"], seed=0)
    assert s.n_seeds == 10
    assert s.mean == pytest.approx(cell["mean"], abs=1e-9)
    assert s.sd == pytest.approx(cell["std"], abs=6e-4)
    assert s.sem == pytest.approx(cell["sem"], abs=6e-4)
    assert s.ci95 == pytest.approx(tuple(cell["ci95_bca"]), abs=6e-4)
    w = welch(cell["per_seed"], paper["specialist"][robot]["per_seed"])
    assert w.p == pytest.approx(cell["welch_p_vs_specialist"], rel=1e-9)
    assert w.t == pytest.approx(cell["welch_t_vs_specialist"], abs=1e-4)


def test_every_paper_ci_reproduces(paper):
    cells = [paper["specialist"][r] for r in ROBOTS]
    cells += [paper["loo"][h][t] for h in ROBOTS for t in ROBOTS]
    for key in ("scaling_wolfgang_test", "scaling_sigmaban_test"):
        cells += list(paper[key].values())
    for cell in cells:
        assert summarize(cell["per_seed"]).ci95 == pytest.approx(tuple(cell["ci95_bca"]), abs=6e-4)


def test_scaling_p_vs_wolfgang_specialist(paper):
    spec = paper["specialist"]["wolfgang"]["per_seed"]
    for key in ("scaling_wolfgang_test", "scaling_sigmaban_test"):
        for cell in paper[key].values():
            assert welch(cell["per_seed"], spec).p == pytest.approx(cell["welch_p_vs_wolfgang_specialist"])


def test_welch_ci_bez1_shared_vs_specialist(paper):
    # The notebook's hand-computed Welch CI: shared - specialist = -13.2 pp, 95 % CI -46.0 ... 19.6.
    w = welch(paper["loo"]["wolfgang"]["bez1"]["per_seed"], paper["specialist"]["bez1"]["per_seed"])
    assert w.diff == pytest.approx(-13.2)
    assert w.diff_ci95[0] == pytest.approx(-46.0, abs=0.05)
    assert w.diff_ci95[1] == pytest.approx(19.6, abs=0.05)


def test_welch_ci_matches_scipy():
    rng = np.random.default_rng(3)
    a, b = rng.normal(0.6, 0.2, 7), rng.normal(0.4, 0.05, 12)
    w = welch(a, b)
    ci = st.ttest_ind(a, b, equal_var=False).confidence_interval(0.95)
    assert w.diff_ci95 == pytest.approx((ci.low, ci.high))
    assert w.diff == pytest.approx(a.mean() - b.mean())


def test_degenerate_and_single_seed():
    s = summarize([0.9, 0.9, 0.9])
    assert s.ci95 == (0.9, 0.9) and s.sd == 0.0 and s.note
    one = summarize([0.42])
    assert one.ci95 is None and one.sd is None and one.sem is None and "one seed" in one.note
    assert one.to_dict()["ci95"] is None
    w = welch([1.0, 1.0], [1.0, 1.0])
    assert w.p is None and w.notes
    assert welch([1.0, 1.0], [0.0, 0.0]).diff_ci95 is None  # no spread: no interval, not [1, 1]
    assert welch([0.5], [0.1, 0.2]).p is None
    with pytest.raises(ValueError):
        summarize([])
    with pytest.raises(ValueError):
        summarize([0.1, float("nan")])


@pytest.mark.filterwarnings("ignore:Precision loss occurred")  # scipy's own var of a constant sample
@pytest.mark.parametrize("rate", [0.07, 0.29, 0.57, 0.91])
def test_welch_constant_samples_are_undefined_not_infinitely_significant(rate):
    # ten equal float rates have a float variance of ~1e-34, not 0: that must not read as p ~ 0
    w = welch([rate] * 10, [0.0] * 10)
    assert w.t is None and w.p is None and w.diff == pytest.approx(rate)
    assert "zero variance" in w.notes[0]
    # one constant side: Welch's test uses only the other side's variance
    b = [0.1, 0.3, 0.2, 0.0, 0.4]
    ref = st.ttest_ind([rate] * 10, b, equal_var=False)
    assert welch([rate] * 10, b).p == pytest.approx(ref.pvalue, rel=1e-9)


def test_summarize_is_seeded():
    x = list(np.random.default_rng(0).uniform(0, 1, 8))
    assert summarize(x, seed=0).ci95 == summarize(x, seed=0).ci95
    assert summarize(x, seed=0).ci95 != summarize(x, seed=1).ci95


def test_wilson():
    lo, hi = wilson(50, 100)
    assert lo == pytest.approx(0.4038, abs=1e-4) and hi == pytest.approx(0.5962, abs=1e-4)
    assert wilson(0, 20)[0] == 0.0 and wilson(20, 20)[1] == 1.0
    with pytest.raises(ValueError):
        wilson(5, 3)


def test_trend_recovers_a_slope_and_its_uncertainty():
    rng = np.random.default_rng(1)
    values = {k: list(10.0 * k + rng.normal(0, 5, size=6)) for k in range(1, 7)}
    t = trend(values)
    x = np.repeat(np.arange(1, 7), 6)
    ols = st.linregress(x, np.concatenate([values[k] for k in range(1, 7)]), alternative="greater")
    assert t.slope == pytest.approx(ols.slope) and t.p == pytest.approx(ols.pvalue) and t.p < 1e-6
    assert t.ci95[0] < 10.0 < t.ci95[1] and t.ci95[1] - t.ci95[0] < 4
    assert t.ks == (1, 2, 3, 4, 5, 6) and t.n_seeds == 36 and trend(values) == t  # seeded


def test_trend_of_bimodal_seeds_without_a_trend_spans_zero():
    t = trend({1: [0, 95, 0, 96], 2: [0, 0, 96, 94], 3: [95, 0, 0, 97]})
    assert t.ci95[0] < 0 < t.ci95[1] and t.p > 0.2


def test_trend_needs_two_k_and_says_when_it_has_no_interval():
    with pytest.raises(ValueError, match="two or more k"):
        trend({3: [10.0, 20.0], 4: []})
    two = trend({1: [10.0], 2: [30.0]})
    assert two.slope == pytest.approx(20.0) and two.ci95 is None and two.p is None and "two points" in two.note
    line = trend({1: [10.0, 10.0], 2: [30.0, 30.0]})
    assert line.ci95 == pytest.approx((20.0, 20.0)) and "degenerate" in line.note
    flat = trend({1: [50.0], 2: [50.0], 3: [50.0]})
    assert flat.slope == 0.0 and flat.ci95 == (0.0, 0.0) and flat.p is None and "all values equal" in flat.note
    one_seed_a_k = trend({1: [10.0], 2: [30.0], 3: [35.0]})  # three points: an interval from the fit
    assert one_seed_a_k.ci95[0] < one_seed_a_k.slope < one_seed_a_k.ci95[1] and one_seed_a_k.note is None


def test_the_trend_interval_is_the_slopes_t_interval_and_holds_its_level_with_few_seeds():
    """With two or three seeds a k (the study's design) the 95 % interval covers the true slope in
    about 95 % of simulated studies; a bootstrap over the seeds within each k covers far less."""
    design = {1: 3, 2: 3, 3: 3, 4: 2, 5: 2, 6: 3}
    rng = np.random.default_rng(0)
    held = []
    for _ in range(400):
        values = {k: 30 + 6.7 * k + 22 * rng.standard_normal(n) for k, n in design.items()}
        t = trend(values)
        x = np.concatenate([np.full(n, k, float) for k, n in design.items()])
        fit = st.linregress(x, np.concatenate(list(values.values())))
        half = st.t.ppf(0.975, len(x) - 2) * fit.stderr
        assert t.ci95 == pytest.approx((fit.slope - half, fit.slope + half))
        held.append(t.ci95[0] <= 6.7 <= t.ci95[1])
    assert 0.92 <= np.mean(held) <= 0.98

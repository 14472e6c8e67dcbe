"""tools/interval_coverage.py: coverage of the 95 % intervals over seeds, one-line errors."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="module")
def tool(load_script):
    return load_script("tools/interval_coverage.py")


def test_the_slopes_t_interval_holds_its_level_and_few_seed_bootstraps_do_not(tool, capsys):
    assert tool.main(["--seeds", "1:2,2:2,3:2,4:2", "--studies", "200", "--resamples", "200", "--mean-seeds", "2"]) == 0
    out = capsys.readouterr().out
    assert "the trend's t-test finds the slope above zero (p < 0.05) in " in out
    rows = {line.split(" | ")[0].strip("| "): line for line in out.splitlines() if line.startswith("| ")}
    coverage = {name: float(rows[name].split(" | ")[1].rstrip("%")) for name in ("t-interval", "bootstrap within k", "2")}
    assert coverage["t-interval"] >= 90 and coverage["bootstrap within k"] < 88 and coverage["2"] < 70


@pytest.mark.parametrize(
    "args, message",
    [
        (["--seeds", "1:3"], "--seeds 1:3: give two or more k"),
        (["--seeds", "1-3,2-3"], "--seeds 1-3,2-3: give K:SEEDS pairs"),
        (["--mean-seeds", "1,3"], "a mean's CI needs two or more seeds"),
        (["--mean-seeds", "two"], "--mean-seeds two: give seed counts"),
        (["--studies", "0"], "--studies >= 1"),
    ],
)
def test_bad_input_is_one_line(tool, capsys, args, message):
    assert tool.main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("interval_coverage: ") and message in err and "\n" not in err

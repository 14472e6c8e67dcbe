"""The reference pages: their relative links lead somewhere (the file exists and so does the heading),
and their generated tables match the data."""

from __future__ import annotations

import functools
import re
from collections import Counter
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
PAGES = sorted([ROOT / "README.md", ROOT / "leaderboards" / "README.md", *(ROOT / "docs").glob("*.md")])
LINK = re.compile(r"\]\(([^)\s]+)\)|<img [^>]*src=\"([^\"]+)\"")
FENCE = re.compile(r"^(```|~~~).*?^\1", re.M | re.S)


@functools.cache
def slugs(page: Path) -> set[str]:
    """GitHub's heading anchors: lower case, punctuation dropped, spaces to '-', repeats numbered."""
    seen: Counter[str] = Counter()
    out = set()
    for line in FENCE.sub("", page.read_text()).splitlines():
        if not line.startswith("#"):
            continue
        text = line.lstrip("#").strip().lower()
        slug = re.sub(r"[^\w\- ]", "", text).replace(" ", "-")
        out.add(f"{slug}-{seen[slug]}" if seen[slug] else slug)
        seen[slug] += 1
    return out


def links(page: Path) -> list[str]:
    text = FENCE.sub("", page.read_text())
    return [a or b for a, b in LINK.findall(text)]


def broken_links(page: Path) -> list[str]:
    """The relative links of ``page`` whose file or heading is missing (web links are not checked)."""
    broken = []
    for link in links(page):
        if re.match(r"[a-z]+:", link):
            continue
        path, _, anchor = link.partition("#")
        target = (page.parent / path).resolve() if path else page
        if not target.exists():
            broken.append(f"{link}: no such file")
        elif anchor and target.suffix == ".md" and anchor not in slugs(target):
            broken.append(f"{link}: no heading with that anchor")
    return broken


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page: Path):
    broken = broken_links(page)
    assert not broken, f"{page.relative_to(ROOT)}:\n  " + "\n  ".join(broken)


def test_a_missing_file_or_heading_is_found(tmp_path: Path):
    (tmp_path / "other.md").write_text("# Other page\n\n## A `code` heading (v2)\n")
    page = tmp_path / "page.md"
    page.write_text(
        "# Page\n[ok](other.md#a-code-heading-v2) [ok](#page) [web](https://example.org/x#y)\n"
        "[gone](missing.md) [wrong](other.md#a-heading) <img src=\"img.png\">\n"
        "```\n[in code](nowhere.md)\n```\n"
    )
    assert broken_links(page) == [
        "missing.md: no such file", "other.md#a-heading: no heading with that anchor", "img.png: no such file"
    ]


def test_slugs_follow_github():
    page = ROOT / "docs" / "results.md"
    assert "the-rise-starts-on-wolfgang-crossq---preset-cpu-rise-getup-wolfgang-v2" in slugs(page)
    assert "the-cross-morphology-study-task-v2" in slugs(page)


def test_the_study_tables_in_results_md_match_the_leaderboards():
    """docs/results.md's study block is what `getup-bench leaderboard study` makes of leaderboards/."""
    from getup_bench.leaderboard import cross_eval, store, study

    text = (ROOT / "docs" / "results.md").read_text()
    board = ROOT / "leaderboards"
    fresh = study.study_markdown(store.all_entries(board), cross=cross_eval.load(board, study.MEASURED_VERSION))
    assert study.block_of(text, "docs/results.md") == fresh, (
        "docs/results.md's study tables are stale: run `getup-bench leaderboard study --write docs/results.md`"
    )


def test_the_committed_cross_evaluation_covers_the_study_specialists():
    """leaderboards/cross-eval-v2.json has every seed of each specialist the study uses, and each
    seed's rate on its own robot reproduces the entry's claim (as `getup-bench verify` judges it)."""
    from getup_bench.leaderboard import cross_eval, store
    from getup_bench.leaderboard.verify import agrees

    board = ROOT / "leaderboards"
    entries = store.all_entries(board)
    data = cross_eval.load(board, "v2")
    chosen = cross_eval.specialists(entries, "v2")
    missing = sorted(set(chosen) - set(cross_eval.current_rows(data, entries)))
    assert not missing, f"run `getup-bench leaderboard cross-eval`: no current row for {missing}"
    for robot, entry in chosen.items():
        claimed = {s["seed"]: s["per_robot"][robot] for s in entry["seeds"]}
        for seed in data["rows"][robot]["seeds"]:
            own, claim = seed["per_robot"][robot], claimed[seed["seed"]]
            assert agrees(claim["successes"], claim["episodes"], own["successes"], own["episodes"])[0], (robot, seed["seed"])


def _expand(pattern: str) -> list[str]:
    """Shell-style braces, as the study's progress table writes task groups: ``{a,b}`` and ``{1..5}``."""
    m = re.search(r"\{([^{}]*)\}", pattern)
    if m is None:
        return [pattern]
    body = m.group(1)
    span = re.fullmatch(r"(\d+)\.\.(\d+)", body)
    options = [str(i) for i in range(int(span[1]), int(span[2]) + 1)] if span else body.split(",")
    return [x for o in options for x in _expand(pattern[: m.start()] + o + pattern[m.end() :])]


def test_the_study_progress_table_counts_the_committed_seeds():
    """Each row of docs/results.md's study progress table claims as many finished seeds as
    docs/data/runs holds for its tasks (a seed is finished with its eval.json committed), out of
    as many as the study file runs."""
    text = (ROOT / "docs" / "results.md").read_text()
    study = text[text.index("## The cross-morphology study") :]
    rows = re.findall(r"^\| [^|]*`(GetUp-[^`]+)`[^|]* \| [^|]+ \| [^|]+ \| (\d+) of (\d+)", study, re.M)
    assert len(rows) >= 6, "the progress table was not found"
    from getup_bench.sweep.spec import load_config

    # the study's own run folders (a side experiment on the same task has another label)
    runs = load_config(ROOT / "studies" / "cross-morphology-v2.toml").runs
    folders = {r.key.task: r.key.group_dir(ROOT / "docs" / "data" / "runs") for r in runs}
    for pattern, done, total in rows:
        tasks = _expand(pattern)
        assert set(tasks) <= set(folders), f"{pattern}: not all of {tasks} are runs of the study"
        found = [p for t in tasks for p in folders[t].glob("seed-*/eval.json")]
        assert len(found) == int(done), f"{pattern}: the table says {done} seeds done, docs/data/runs holds {len(found)}"
        planned = sum(r.key.task in tasks for r in runs)
        assert int(total) == planned, f"{pattern}: the table says {total} seeds, the study file runs {planned}"

"""``getup-bench compare A B``: per-robot Welch tests between two results (files or entry ids)."""

from __future__ import annotations

import argparse
from pathlib import Path

from getup_bench.cli import CliError


def _load(ref: str, leaderboards: str | None) -> tuple[dict, str]:
    from getup_bench.leaderboard import store
    from getup_bench.results import ResultError, load_result

    path = Path(ref)
    if path.exists() or ref.endswith(".json"):
        try:
            return load_result(path), str(path)
        except ResultError as exc:
            raise CliError(str(exc)) from None
    try:
        _, entry = store.find_entry(leaderboards or store.default_dir(), ref)
    except store.LeaderboardError as exc:
        raise CliError(f"{ref!r} is neither a result file nor a leaderboard entry: {exc}") from None
    return entry, f"entry {entry['entry_id']} ({entry['submitter']['name']}, {entry['status']})"


def run(args: argparse.Namespace) -> int:
    from getup_bench.results import ResultError
    from getup_bench.results.compare import compare_results, format_comparison

    a, label_a = _load(args.a, args.leaderboards)
    b, label_b = _load(args.b, args.leaderboards)
    try:
        comparison = compare_results(a, b)
    except ResultError as exc:
        raise CliError(str(exc)) from None
    print(format_comparison(comparison, args.format, label_a, label_b))
    return 0


def register(sub) -> None:
    p = sub.add_parser("compare", help="compare two results robot by robot (Welch's t-test, difference CI)")
    p.add_argument("a", help="result JSON file or leaderboard entry id (A)")
    p.add_argument("b", help="result JSON file or leaderboard entry id (B)")
    p.add_argument("--format", choices=["text", "markdown", "json"], default="text")
    p.add_argument("--leaderboards", help="leaderboard folder for entry ids (default: the repository's)")
    p.set_defaults(func=run)

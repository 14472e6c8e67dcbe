"""``getup-bench zoo``: list the trained policies stored with leaderboard entries."""

from __future__ import annotations

import argparse

from getup_bench.cli import CliError


def run(args: argparse.Namespace) -> int:
    from getup_bench.cli.tasks import format_table
    from getup_bench.leaderboard import store, zoo

    try:
        rows = zoo.rows(args.leaderboards)
    except store.LeaderboardError as exc:
        raise CliError(str(exc)) from None
    print(format_table(zoo.HEADER, rows) if rows else "(no entries with stored policies)")
    print("\nevaluate one: getup-bench eval --policy zoo:<entry>[:s<seed>] (task: the entry's, unless --task)")
    return 0


def register(sub) -> None:
    p = sub.add_parser("zoo", help="list trained reference policies (zoo:<entry>) with task, budget and success")
    p.add_argument("--leaderboards", help="leaderboard folder (default: the repository's leaderboards/)")
    p.set_defaults(func=run)

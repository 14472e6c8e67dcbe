"""``getup-bench zoo``: list the trained policies stored with leaderboard entries."""

from __future__ import annotations

import argparse

from getup_bench.cli import CliError


def run(args: argparse.Namespace) -> int:
    from getup_bench.leaderboard import store, zoo

    try:
        print(zoo.table(args.leaderboards))
    except store.LeaderboardError as exc:
        raise CliError(str(exc)) from None
    print("\nevaluate one: getup-bench eval --policy zoo:<entry>[:s<seed>] (task: the entry's, unless --task)")
    return 0


def register(sub) -> None:
    p = sub.add_parser("zoo", help="list trained reference policies (zoo:<entry>) with task, budget and success")
    p.add_argument("--leaderboards", help="leaderboard folder (default: the repository's leaderboards/)")
    p.set_defaults(func=run)

"""``getup-bench verify ENTRY_ID``: re-evaluate an entry's ONNX policy and mark it verified."""

from __future__ import annotations

import argparse

from getup_bench.cli import CliError


def run(args: argparse.Namespace) -> int:
    from getup_bench.leaderboard import store
    from getup_bench.leaderboard.verify import VerificationError, verify

    try:
        v = verify(args.entry_id, args.leaderboards or store.default_dir(), render=not args.no_render)
    except (VerificationError, store.LeaderboardError) as exc:
        raise CliError(f"cannot verify: {exc}") from None
    for robot, r in v.per_robot.items():
        lo, hi = r["ci95"]
        print(f"{robot:10s} claimed {100 * r['claimed']:5.1f}%  measured {100 * r['measured']:5.1f}% "
              f"({r['successes']}/{r['episodes']}, 95% CI {100 * lo:.1f}-{100 * hi:.1f})  "
              f"{'ok' if r['ok'] else 'OUTSIDE'}")  # fmt: skip
    print(f"entry {v.entry_id}: {'verified' if v.passed else 'NOT verified'}")
    return 0 if v.passed else 1


def register(sub) -> None:
    p = sub.add_parser("verify", help="re-evaluate a leaderboard entry's ONNX policy on the evaluation banks")
    p.add_argument("entry_id", help="entry id (or a unique prefix of at least 6 hex digits)")
    p.add_argument("--leaderboards", help="leaderboard folder (default: the repository's leaderboards/)")
    p.add_argument("--no-render", action="store_true", help="do not regenerate README.md and plots")
    p.set_defaults(func=run)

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
    for rec in v.seeds:
        for robot, r in rec["per_robot"].items():
            lo, hi = r["ci95"]
            line = (f"seed {rec['seed']:<4} {robot:10s} claimed {100 * r['claimed']:5.1f}%  "
                    f"measured {100 * r['measured']:5.1f}% ({r['successes']}/{r['episodes']}, "
                    f"95% CI {100 * lo:.1f}-{100 * hi:.1f})")  # fmt: skip
            if "claimed_ci95" in r and not lo <= r["claimed"] <= hi:  # the claimed count's interval decides
                c_lo, c_hi = r["claimed_ci95"]
                line += f", claimed's 95% CI {100 * c_lo:.1f}-{100 * c_hi:.1f}"
            print(f"{line}  {'ok' if r['ok'] else 'OUTSIDE'}")
    for gap in v.gaps:
        print(f"  {gap}")
    print(f"entry {v.entry_id}: {'verified' if v.passed else 'NOT verified'}")
    return 0 if v.passed else 1


def register(sub) -> None:
    p = sub.add_parser("verify", help="re-evaluate every stored seed policy of a leaderboard entry on the evaluation banks")
    p.add_argument("entry_id", help="entry id (or a unique prefix of at least 6 hex digits)")
    p.add_argument("--leaderboards", help="leaderboard folder (default: the repository's leaderboards/)")
    p.add_argument("--no-render", action="store_true", help="do not regenerate README.md and plots")
    p.set_defaults(func=run)

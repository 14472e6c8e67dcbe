"""``getup-bench submit RESULT.json``: validate a result and merge it into the leaderboards."""

from __future__ import annotations

import argparse
import getpass

from getup_bench.cli import CliError


def run(args: argparse.Namespace) -> int:
    from getup_bench.leaderboard import store
    from getup_bench.leaderboard.submit import SubmissionError, submit

    directory = args.leaderboards or store.default_dir()
    try:
        sub = submit(
            args.result, directory, name=args.name or getpass.getuser(), url=args.url, policy_path=args.policy,
            policy_seed=args.policy_seed, policies_dir=args.policies, render=not args.no_render,
            replaces=args.replaces,
        )  # fmt: skip
    except (SubmissionError, store.LeaderboardError) as exc:
        raise CliError(f"submission refused: {exc}") from None
    where = f"rank {sub.rank}" if sub.rank else "provisional: " + "; ".join(sub.standing["reasons"])
    replaced = f"; replaces {args.replaces}" if args.replaces else ""
    print(f"submitted {sub.entry_id} to {sub.board} ({sub.task}, {where}){replaced}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("submit", help="validate a result file and add it to the leaderboards")
    p.add_argument("result", help="result JSON (from `getup-bench run`)")
    p.add_argument("--name", help="submitter name (default: your user name)")
    p.add_argument("--url", help="http(s) link to the method / code")
    p.add_argument("--policies", metavar="RUN_DIR",
                   help="the run folder: every seed's ONNX policy (seed-K/policy.onnx), so all seeds can be verified")
    p.add_argument("--policy", help="one seed's ONNX policy ([N,27] float32 -> [N,5])")
    p.add_argument("--policy-seed", type=int, help="which seed of the result the ONNX policy is")
    p.add_argument("--replaces", metavar="ENTRY",
                   help="the entry (id or unique prefix) this result adds seeds to: it leaves the board, with its policies")
    p.add_argument("--leaderboards", help="leaderboard folder (default: the repository's leaderboards/)")
    p.add_argument("--no-render", action="store_true", help="do not regenerate README.md and plots")
    p.set_defaults(func=run)

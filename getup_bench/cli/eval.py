"""``getup-bench eval``: evaluate an exported ONNX policy on a task's fixed evaluation banks."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from getup_bench.cli import CliError
from getup_bench.cli.run import _positive


def cmd_eval(args: argparse.Namespace) -> int:
    from getup_bench.agents.base import AgentError
    from getup_bench.agents.run import evaluate_file
    from getup_bench.cli.run import _summary_lines
    from getup_bench.results import ResultError
    from getup_bench.robots.render import RenderError
    from getup_bench.robots.robot import RobotModelError
    from getup_bench.tasks.registry import UnknownTaskError

    policy, task, seed, assets = args.policy, args.task, args.seed, args.assets
    if policy.startswith("zoo:"):
        from getup_bench.leaderboard import store, zoo

        try:
            z = zoo.resolve(policy, args.leaderboards)
        except store.LeaderboardError as exc:
            raise CliError(str(exc)) from None
        policy, task = str(z.path), task or z.entry["task"]["id"]
        seed = z.seed if seed is None else seed
        assets = assets or z.entry["task"]["assets"]
        print(f"{args.policy}: seed {z.seed} of entry {z.entry['entry_id']} ({z.entry['task']['id']})", file=sys.stderr)
    if task is None:
        raise CliError("--task is required (it defaults to the entry's task only for zoo: policies)")
    if args.picture:
        from getup_bench.robots.render import image_format

        try:
            image_format(args.picture)
        except RenderError as exc:
            raise CliError(f"--picture: {exc}") from None
    try:
        result = evaluate_file(
            policy,
            task,
            action_scale=args.action_scale,
            seed=seed or 0,
            episodes=args.eval_episodes,
            video=Path(args.video) if args.video else None,
            picture=Path(args.picture) if args.picture else None,
            out=Path(args.out) if args.out else None,
            log=lambda msg: print(msg, file=sys.stderr),
            assets=assets,
        )
    except (AgentError, UnknownTaskError, ResultError, RobotModelError) as exc:
        raise CliError(str(exc)) from None
    except RenderError as exc:
        kept = (
            f"; the evaluation was written to {args.out}"
            if args.out
            else " (add --out to keep the evaluation)"
        )
        raise CliError(f"--video/--picture: {exc}{kept}") from None
    print("\n".join(_summary_lines(result)))
    if args.out:
        print(f"result: {args.out}")
    return 0


def register(sub) -> None:
    p = sub.add_parser(
        "eval",
        help="evaluate an ONNX policy (obs [N,27] float32 -> actions [N,5]) on a task",
        description="Deterministic evaluation on the task's fixed evaluation banks (100 episodes per robot).",
    )
    p.add_argument(
        "--policy",
        required=True,
        help="ONNX file: input [N, 27] float32, output [N, 5] actions; zoo:<entry>[:s<seed>] is a policy "
        "stored with a leaderboard entry (`getup-bench zoo`); uhg:crossq_live.onnx is the authors' released "
        "policy from the installed official assets (with --action-scale 6.2832)",
    )
    p.add_argument("--task", help="task id, e.g. GetUp-LOO-Wolfgang-v1 (zoo: policies default to their entry's)")
    p.add_argument("--leaderboards", help="zoo: the leaderboard folder (default: the repository's leaderboards/)")
    p.add_argument("--assets", help="asset set: builtin (default) or uhg, the official models")
    p.add_argument(
        "--action-scale",
        type=float,
        default=1.0,
        help="multiply the outputs by S (2*pi = 6.2832 for SB3/SBX exports that emit tanh actions in [-1, 1])",
    )
    p.add_argument("--seed", type=int, help="training seed of the policy, recorded in the result (default 0)")
    p.add_argument("--video", help="also render a few evaluation episodes to this mp4")
    p.add_argument("--picture", help="also draw the get-up (two evaluation episodes at 0-5 s) to this .png/.jpg")
    p.add_argument("--out", help="write the result JSON here")
    p.add_argument("--eval-episodes", type=_positive, help=argparse.SUPPRESS)  # quick tests only
    p.set_defaults(func=cmd_eval)

"""``getup-bench run``: train an agent on a task for several seeds, evaluate, write a result JSON."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from getup_bench.cli import CliError


def _summary_lines(result: dict) -> list[str]:
    lines = [f"{'robot':<10} {'success':>8} {'95% CI':>17} {'seeds':>5}"]
    for robot, row in result["summary"].items():
        ci = row["ci95"]
        ci_text = f"[{ci[0]:6.1%}, {ci[1]:6.1%}]" if ci else "-"
        mark = " (zero-shot)" if row["zero_shot"] else ""
        lines.append(f"{robot:<10} {row['mean']:>8.1%} {ci_text:>17} {row['n_seeds']:>5}{mark}")
    return lines


def cmd_run(args: argparse.Namespace) -> int:
    from getup_bench.agents.base import AgentError
    from getup_bench.agents.run import RunConfig, RunError, parse_seeds, run, run_dir
    from getup_bench.results import ResultError
    from getup_bench.robots.render import RenderError
    from getup_bench.tasks.registry import UnknownTaskError

    log = lambda msg: print(msg, file=sys.stderr)  # noqa: E731 - progress on stderr, summary on stdout
    try:
        cfg = RunConfig(
            agent=args.agent,
            task=args.task,
            preset=args.preset,
            seeds=parse_seeds(args.seeds),
            steps=args.steps,
            num_envs=args.num_envs,
            backend=args.backend,
            device=args.device,
            out=Path(args.out),
            video=Path(args.video) if args.video else None,
            progress=not args.no_progress,
            eval_episodes=args.eval_episodes,
            train_bank_size=args.train_bank_size,
            overrides=tuple(args.set),
            extend=args.extend,
        )
        result = run(cfg, log=log)
    except (AgentError, RunError, UnknownTaskError, ResultError) as exc:
        raise CliError(str(exc)) from None
    except RenderError as exc:  # raised after result.json was written
        raise CliError(f"--video: {exc}; the run's result.json was written before rendering") from None
    root = run_dir(cfg.out, result["task"]["id"], result["agent"]["name"], result["agent"]["preset"])
    print("\n".join(_summary_lines(result)))
    print(f"result: {root / 'result.json'}")
    return 0


def _positive(text: str) -> int:
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text}")
    return value


def register(sub) -> None:
    p = sub.add_parser(
        "run",
        help="train an agent on a task (several seeds), evaluate each seed, write a result JSON",
        description="Train, evaluate (100 episodes per evaluation robot) and summarize. Restarting the "
        "same command resumes: finished seeds are skipped, training continues from checkpoints.",
    )
    p.add_argument("--agent", required=True, help="crossq, sac, tqc, ppo, zero, random")
    p.add_argument("--task", required=True, help="task id, e.g. GetUp-Sigmaban-v0")
    p.add_argument("--preset", help="hyperparameter preset (crossq: paper, fast; ppo: fast, gpu; ...)")
    p.add_argument("--seeds", default="0", help="seeds: 0-9, 0,3,5 or 0-2,7 (default 0)")
    p.add_argument("--steps", type=int, help="environment steps per seed (default: the preset's)")
    p.add_argument("--num-envs", type=_positive, help="parallel environments (default: the preset's)")
    p.add_argument("--backend", choices=["mujoco", "warp"], help="physics backend (default: the preset's)")
    p.add_argument("--device", help="torch device: cpu, cuda, cuda:1 ... (default: the preset's)")
    p.add_argument("--out", default="runs", help="output folder (default: runs)")
    p.add_argument("--video", help="also render a few evaluation episodes of the first seed to this mp4")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument(
        "--extend",
        action="store_true",
        help="raise --steps of an existing run: finished seeds resume from their checkpoints "
        "(earlier evaluations move to seed-K/at-N-steps/)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="change one hyperparameter of the preset (repeatable), e.g. --set gamma=0.995; "
        "the run folder and result are labelled PRESET+<hash>",
    )
    # quick tests only: fewer evaluation episodes / a smaller training bank than the task defines
    p.add_argument("--eval-episodes", type=_positive, help=argparse.SUPPRESS)
    p.add_argument("--train-bank-size", type=_positive, help=argparse.SUPPRESS)
    p.set_defaults(func=cmd_run)

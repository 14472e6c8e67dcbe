"""``getup-bench banks``: build a task's or robot's fallen-state banks, and import explicit start states."""

from __future__ import annotations

import argparse
import difflib
import json
from typing import Any

from getup_bench.cli import CliError
from getup_bench.cli.tasks import _spec, format_table

SPLITS = {"train": ("train",), "eval": ("eval",), "both": ("train", "eval")}


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("banks", help="build fallen-state banks or import start states")
    sub = parser.add_subparsers(dest="banks_command", metavar="ACTION")
    sub.required = True

    build = sub.add_parser("build", help="generate (or load from the cache) banks and summarize them")
    build.add_argument("task", nargs="?", metavar="TASK", help="task id: its train and/or eval robots")
    build.add_argument("--robot", help="one robot instead of a task (built-in name, uhg:<robot>, MJCF path)")
    build.add_argument("--split", choices=tuple(SPLITS), default="both", help="which banks (default both)")
    build.add_argument("--assets", help="asset set of the task's robots, e.g. uhg")
    build.add_argument("--train-size", type=int, metavar="N", help="override the training-bank size")
    build.add_argument("--json", action="store_true", help="print the summaries as JSON")
    build.add_argument(
        "--rebuild", action="store_true", help="delete the cached banks first and build them again"
    )
    build.set_defaults(func=cmd_build)

    imp = sub.add_parser("import", help="turn explicit start states (.npz or .json) into a cached bank")
    imp.add_argument("file", metavar="FILE", help=".npz with qpos (M,nq) and ctrl (M,nu), or JSON list")
    imp.add_argument("--robot", required=True, help="the robot the states are for (name or uhg:<robot>)")
    imp.add_argument("--name", help="bank name (default: the file's stem)")
    imp.set_defaults(func=cmd_import)


def load_robot(name: str):
    """A robot by built-in name, ``uhg:<robot>`` or MJCF path; CliError with close matches otherwise."""
    from getup_bench.robots import BUILTIN_ROBOTS, load
    from getup_bench.robots.robot import RobotModelError

    try:
        return load(name)
    except (RobotModelError, ValueError) as exc:
        close = difflib.get_close_matches(name, list(BUILTIN_ROBOTS), n=2, cutoff=0.6)
        hint = f"; did you mean {' or '.join(close)}?" if close else ""
        raise CliError(f"{exc}{hint}") from exc


def _pct(x: float) -> str:
    return f"{100 * x:.0f}%"


def summary_table(summaries: list[dict]) -> str:
    header = ("robot", "split", "states", "prone", "supine", "side/other", "head<feet", "head p5/p50/p95 m")
    header += ("nominal m", "bank hash", "status")
    rows = []
    for s in summaries:
        q = s["head_height_p5_p50_p95"]
        heights = "/".join(f"{v:.3f}" for v in q) if q else "-"
        rows.append(
            (
                s["robot"],
                s["split"],
                str(s["states"]),
                _pct(s["prone"]),
                _pct(s["supine"]),
                _pct(s["side_or_other"]),
                _pct(s["head_below_feet"]),
                heights,
                f"{s['nominal_head_height']:.3f}",
                s["bank_hash"],
                s["status"],
            )
        )
    return format_table(header, rows, right=(2, 3, 4, 5, 6, 8))


def _jobs(args: argparse.Namespace) -> list[tuple[Any, str, int, int, str]]:
    """(robot, split, seed, size, generator) of every bank the command asks for."""
    from getup_bench.tasks.envs import default_train_bank_size, task_robots
    from getup_bench.tasks.spec import BankSpec

    if args.train_size is not None and args.train_size < 1:
        raise CliError("--train-size must be positive")
    if (args.task is None) == (args.robot is None):
        raise CliError("give a TASK id or --robot NAME (one of the two)")
    if args.robot is not None:
        if args.assets:
            raise CliError("--assets applies to a TASK; name the robot as uhg:<robot> instead")
        pairs, b, train_size = [(load_robot(args.robot), s) for s in SPLITS[args.split]], BankSpec(), None
    else:
        spec = _spec(args.task, args.assets)
        pairs = [(r, s) for s in SPLITS[args.split] for r in task_robots(spec, s)]
        b, train_size = spec.banks, default_train_bank_size(spec)
    jobs = []
    for robot, split in pairs:
        if split == "train":
            jobs.append((robot, split, b.train_seed, args.train_size or train_size or b.train_size, b.train_generator))
        else:
            jobs.append((robot, split, b.eval_seed, b.eval_size, b.eval_generator))
    return jobs


def cmd_build(args: argparse.Namespace) -> int:
    from getup_bench._io import cache_dir
    from getup_bench.tasks.banks import BankError, bank_path, bank_summary, load_or_build, pinned_hash

    folder = cache_dir("banks")
    summaries = []
    for robot, split, seed, size, generator in _jobs(args):
        shipped = pinned_hash(robot, split, seed, size, generator) is not None
        path = bank_path(robot, split, seed, size, generator)
        if args.rebuild and not shipped:
            path.unlink(missing_ok=True)
        existed = path.exists()
        try:
            bank = load_or_build(robot, split, seed, size, generator, progress=True)
        except BankError as exc:
            raise CliError(str(exc)) from exc
        status = "shipped" if shipped else "cached" if existed else "built"
        summaries.append({**bank_summary(robot, bank), "split": split, "status": status})
    if args.json:
        print(json.dumps(summaries, indent=2))
    else:
        print(summary_table(summaries))
        print(f"\nbank cache: {folder} (built-in robots' banks ship with the package)")
    return 0


def cmd_import(args: argparse.Namespace) -> int:
    from getup_bench.tasks.bank_files import import_bank
    from getup_bench.tasks.banks import BankError, bank_summary
    from getup_bench.tasks.registry import ROBOT_TOKENS

    robot = load_robot(args.robot)
    try:
        bank, path = import_bank(args.file, robot, args.name)
    except BankError as exc:
        raise CliError(str(exc)) from exc
    print(f"imported {len(bank)} state(s) for {robot.name} (model {robot.model_hash}) -> {path}")
    print(summary_table([{**bank_summary(robot, bank), "split": bank.split, "status": "imported"}]))
    task = f"GetUp-{ROBOT_TOKENS[robot.name]}-v0" if robot.name in ROBOT_TOKENS else "TASK"
    assets = "" if robot.source == "builtin" else f", assets={robot.source!r}"
    print(f'\nuse it: GetUpEnv("{task}", split="eval"{assets}, bank_file="{path}")')
    return 0

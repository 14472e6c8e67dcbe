"""``getup-bench tasks``: list the standardized tasks and describe one (spec hash, semantics, banks)."""

from __future__ import annotations

import argparse
import dataclasses
import json
from collections.abc import Sequence

from getup_bench.cli import CliError
from getup_bench.tasks.registry import (
    EPISODE_STEPS,
    ROBOT_TOKENS,
    ROBOTS,
    TASKS,
    VERSION_NOTES,
    VERSIONS,
    UnknownTaskError,
    get_spec,
    task_ids,
)
from getup_bench.tasks.spec import TaskSpec

FAMILIES = ("specialist", "loo", "all", "scale", "procedural")
FAMILY_ALIASES = {"shared": "all", "scaling": "scale", "leave-one-out": "loo", "specialists": "specialist"}


def family_name(text: str) -> str:
    """A family from its registry name or the README's words (shared, scaling, leave-one-out)."""
    key = text.strip().lower()
    key = FAMILY_ALIASES.get(key, key)
    if key not in FAMILIES:
        names = ", ".join((*FAMILIES, *FAMILY_ALIASES))
        raise argparse.ArgumentTypeError(f"unknown task family {text!r}; choose one of {names}")
    return key


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("tasks", help="list and describe the standardized tasks")
    sub = parser.add_subparsers(dest="tasks_command", metavar="ACTION")
    sub.required = True

    lst = sub.add_parser("list", help="table of task ids with their train, eval and zero-shot robots")
    lst.add_argument("--family", type=family_name, help="only this task family: " + ", ".join(FAMILIES)
                     + " (or shared, scaling, leave-one-out)")  # fmt: skip
    lst.add_argument(
        "--task-version", choices=VERSIONS, help="only this task version (v1: the paper's task; v0: deprecated)"
    )
    lst.add_argument("--json", action="store_true", help="print the specs as JSON")
    lst.set_defaults(func=cmd_list)

    show = sub.add_parser("show", help="full description of one task: spec hash, semantics, DR, banks")
    show.add_argument("task_id", metavar="ID", help="task id, e.g. GetUp-LOO-Wolfgang-v0")
    show.add_argument("--assets", help="asset set (default: the task's, 'builtin'); e.g. uhg")
    show.add_argument("--json", action="store_true", help="print the spec, hash and semantics as JSON")
    show.set_defaults(func=cmd_show)


def format_table(header: Sequence[str], rows: Sequence[Sequence[str]], right: Sequence[int] = ()) -> str:
    """Plain-text table with a rule under the header; columns in ``right`` are right-aligned."""
    cells = [tuple(header), *(tuple(r) for r in rows)]
    widths = [max(len(c[i]) for c in cells) for i in range(len(header))]
    lines = []
    for k, c in enumerate(cells):
        parts = [
            v.rjust(w) if i in right else v.ljust(w) for i, (v, w) in enumerate(zip(c, widths, strict=True))
        ]
        lines.append("  ".join(parts).rstrip())
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _robots(names: Sequence[str]) -> str:
    if tuple(names) == ROBOTS:
        return f"all {len(ROBOTS)}"
    return ",".join(ROBOT_TOKENS.get(n, n) for n in names) or "-"


def _train(spec: TaskSpec) -> str:
    if spec.procedural is not None:
        return f"{spec.procedural.num_morphologies} sampled (seed {spec.procedural.seed})"
    return _robots(spec.train_robots)


def _revisions(spec: TaskSpec) -> str:
    """The line naming the revised built-in models a task runs ('' if none)."""
    revised = [(r, spec.revision(r)) for r, _ in spec.builtin_revisions]
    text = ", ".join(f"{ROBOT_TOKENS.get(r, r)} revision {n}" for r, n in revised if n is not None)
    return f"  robot models   {text}" if text else ""


def _spec(task_id: str, assets: str | None = None) -> TaskSpec:
    try:
        return get_spec(task_id, assets=assets)
    except UnknownTaskError as exc:
        raise CliError(str(exc)) from exc


def cmd_list(args: argparse.Namespace) -> int:
    specs = [TASKS[i] for i in task_ids(args.family, args.task_version)]
    if args.json:
        print(json.dumps([{**s.to_dict(), "hash": s.hash} for s in specs], indent=2))
        return 0
    rows = [(s.id, s.family, _train(s), _robots(s.eval_robots), _robots(s.zero_shot_robots)) for s in specs]
    print(format_table(("id", "family", "train robots", "eval robots", "zero-shot"), rows))
    versions = "; ".join(f"{v}: {VERSION_NOTES[v]}" for v in VERSIONS)
    print(f"\n{len(specs)} task(s) ({versions}). `getup-bench tasks show ID` describes one.")
    return 0


def _fields(obj) -> list[tuple[str, object]]:
    return [(f.name, getattr(obj, f.name)) for f in dataclasses.fields(obj)]


def semantics_constants(version: str = "v0") -> dict[str, object]:
    from getup_bench.tasks.semantics import semantics_of

    sem = semantics_of(version)
    return {**dict(_fields(sem)), "taps": sem.taps}


def describe(spec: TaskSpec) -> str:
    """Multi-line description of a task: robots, hash, semantics constants, DR ranges, bank settings."""
    lines = [
        f"{spec.id}  ({spec.family})",
        f"  {spec.description}" if spec.description else "",
        f"  spec hash      {spec.hash}",
        f"  assets         {spec.assets}",
        _revisions(spec),
        f"  train robots   {_train(spec)}",
        f"  eval robots    {_robots(spec.eval_robots)}",
        f"  zero-shot      {_robots(spec.zero_shot_robots)}",
        f"  gymnasium      gymnasium.make('getup_bench:{spec.id}'), make_vec(..., num_envs=N); "
        f"{EPISODE_STEPS[spec.semantics]} steps",
        f"  semantics      {spec.semantics} ({VERSION_NOTES[spec.semantics]})",
    ]
    lines += [f"    {k:<20} {v}" for k, v in semantics_constants(spec.semantics).items() if k != "version"]
    for title, dr in (("train", spec.train_randomization), ("eval", spec.eval_randomization)):
        ranges = ", ".join(f"{k} ±{v:g}" for k, v in _fields(dr))
        off = all(v == 0 for _, v in _fields(dr))
        lines.append(f"  {f'DR ({title})':<14} {'none' if off else ranges}")
    from getup_bench.tasks.envs import default_train_bank_size

    b = spec.banks
    train_size = default_train_bank_size(spec)
    per = " per morphology" if spec.procedural is not None else " per robot"
    lines += [
        "  banks",
        f"    train        {train_size} states{per}, seed {b.train_seed}, generator {b.train_generator}",
        f"    eval         {b.eval_size} states per robot, seed {b.eval_seed}, generator {b.eval_generator}"
        " (fixed; unrandomized)",
    ]
    return "\n".join(line for line in lines if line)


def cmd_show(args: argparse.Namespace) -> int:
    spec = _spec(args.task_id, args.assets)
    if args.json:
        out = {**spec.to_dict(), "hash": spec.hash, "semantics_constants": semantics_constants(spec.semantics)}
        print(json.dumps(out, indent=2))
    else:
        print(describe(spec))
    return 0

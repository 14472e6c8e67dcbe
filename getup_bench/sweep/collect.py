"""Read finished runs from the sweep folder and merge each task+agent+preset into one result."""

from __future__ import annotations

import json
from collections import defaultdict
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from getup_bench.results import ResultError, seed_record, write_result
from getup_bench.sweep.spec import RunKey


def read_eval(key: RunKey, out_dir: str | Path) -> dict[str, Any]:
    """The checked ``eval.json`` record of a finished run (``getup_bench.agents.run`` writes it):
    ``{seed, env_steps, wall_time_s, per_robot: {robot: {successes, episodes, ...}}, ...}``."""
    path = key.eval_path(out_dir)
    try:
        ev = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ResultError(f"{path}: not valid JSON ({exc.msg}, line {exc.lineno}); truncated?") from None
    if not isinstance(ev, dict) or not isinstance(ev.get("per_robot"), dict) or not ev["per_robot"]:
        raise ResultError(f"{path}: not a seed evaluation (no per_robot results)")
    if ev.get("seed") != key.seed:
        raise ResultError(f"{path}: holds seed {ev.get('seed')!r}, expected {key.seed}")
    try:
        rows = seed_record(key.seed, ev["per_robot"])["per_robot"]
    except (KeyError, TypeError, ValueError) as exc:
        raise ResultError(f"{path}: malformed per_robot entry ({exc!r})") from None
    bad = [
        r for r, row in rows.items() if not 0 <= row["successes"] <= row["episodes"] or row["episodes"] < 1
    ]
    if bad:
        raise ResultError(f"{path}: impossible success counts for {', '.join(bad)}")
    return ev


def is_finished(key: RunKey, out_dir: str | Path) -> bool:
    try:
        read_eval(key, out_dir)
    except (OSError, ValueError):
        return False
    return True


def merge_group(keys: list[RunKey], out_dir: str | Path) -> dict[str, Any]:
    """One validated result from the finished seeds of one task+agent+preset, with the settings the
    runs recorded in ``run.json`` (built by ``getup_bench.agents.run.build_result``)."""
    from getup_bench.agents import get_agent
    from getup_bench.agents.run import EVAL_EPISODES, build_result
    from getup_bench.tasks import get_spec

    task, agent, preset = keys[0].group
    if any(k.group != keys[0].group for k in keys):
        raise ValueError("merge_group: keys of several groups")
    root = keys[0].group_dir(out_dir)
    settings_path = root / "run.json"
    try:
        settings = json.loads(settings_path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ResultError(f"{settings_path}: the run settings are missing or unreadable ({exc})") from None
    evals = [read_eval(k, out_dir) for k in sorted(keys)]
    extra = {
        "run_dir": str(root),
        "eval_backend": "mujoco",
        "eval_episodes_per_robot": settings.get("eval_episodes") or EVAL_EPISODES,
        "total_env_steps": int(sum(e.get("env_steps") or 0 for e in evals)),
        "merged_by": "getup-bench sweep",
    }
    if settings.get("train_bank_size"):
        extra["train_bank_size"] = settings["train_bank_size"]
    hp = {**settings.get("hyperparameters", {}), "steps": settings.get("steps")}
    return build_result(
        get_spec(task), get_agent(agent), preset, hp, settings.get("backend"), settings.get("device"),
        evals, root, extra,
    )  # fmt: skip


def merge_groups(keys: Iterable[RunKey], out_dir: str | Path) -> dict[tuple[str, str, str], Path]:
    """Write ``<task>/<agent>-<preset>/result.json`` from the finished seeds of each group."""
    groups: dict[tuple[str, str, str], list[RunKey]] = defaultdict(list)
    for k in keys:
        groups[k.group].append(k)
    return {
        group: write_result(ks[0].group_dir(out_dir) / "result.json", merge_group(ks, out_dir))
        for group, ks in sorted(groups.items())
    }

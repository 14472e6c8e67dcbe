"""Leaderboard files: one JSON per task family, entries = result + submitter/status/entry_id.

Writes are atomic (temp file + rename) and serialized by an exclusive ``fcntl.flock`` on the
leaderboard folder itself (no lock file is created, so a refused submission changes nothing).
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
from pathlib import Path
from typing import Any

from getup_bench._io import atomic_write_json, locked
from getup_bench.results import ResultError, result_schema, seed_rates, summary_row
from getup_bench.results.core import consistency_errors

SCHEMA_VERSION = 1
SCHEMA_PATH = Path(__file__).with_name("leaderboard.schema.json")
FAMILY_FILES: dict[str, str] = {
    "specialist": "specialist.json",
    "loo": "loo.json",
    "scale": "scaling.json",
    "all": "all.json",
    "procedural": "procedural.json",
}
# Fields of an entry that are not part of the result (excluded from the content hash).
ENTRY_FIELDS = ("entry_id", "status", "submitter", "submitted", "rank", "score", "policy", "verification")
STATUSES = ("reported", "submitted", "verified")


class LeaderboardError(ValueError):
    """A leaderboard file or entry that is malformed or inconsistent."""


def default_dir() -> Path:
    """``$GETUP_BENCH_LEADERBOARDS``, else the checkout's ``leaderboards/``, else ``./leaderboards``."""
    env = os.environ.get("GETUP_BENCH_LEADERBOARDS")
    if env:
        return Path(env)
    repo = Path(__file__).resolve().parents[2] / "leaderboards"
    return repo if repo.is_dir() else Path.cwd() / "leaderboards"


@functools.cache
def leaderboard_schema() -> dict:
    return json.loads(SCHEMA_PATH.read_text())


@functools.cache
def _validator():
    import jsonschema
    from referencing import Registry, Resource

    res = result_schema()
    registry = Registry().with_resource(res["$id"], Resource.from_contents(res))
    return jsonschema.Draft202012Validator(leaderboard_schema(), registry=registry)


def board_errors(board: Any) -> list[str]:
    """Schema and consistency problems of a whole leaderboard file, as ``"path: message"``."""
    errors = sorted(
        {
            f"{'/'.join(str(p) for p in e.absolute_path) or '(top level)'}: {e.message[:300]}"
            for e in _validator().iter_errors(board)
        }
    )
    if errors:
        return errors
    for i, entry in enumerate(board["entries"]):
        errors += [f"entries/{i}/{m}" for m in entry_errors(entry)]
        if entry["task"]["family"] != board["family"]:
            errors.append(
                f"entries/{i}/task/family: {entry['task']['family']!r} in the {board['family']} board"
            )
    ids = [e["entry_id"] for e in board["entries"]]
    if len(set(ids)) != len(ids):
        errors.append("entries: duplicate entry_id")
    return errors


def entry_errors(entry: dict[str, Any]) -> list[str]:
    """Consistency of one entry: its result, content hash and status."""
    errors = consistency_errors(entry)
    if entry["entry_id"] != entry_id(entry):
        errors.append(f"entry_id: {entry['entry_id']} is not the content hash {entry_id(entry)}")
    if (entry["status"] == "reported") != ("reported" in entry):
        errors.append("status: 'reported' status and a 'reported' block go together")
    return errors


def result_part(entry: dict[str, Any]) -> dict[str, Any]:
    """The result fields of an entry (everything but the leaderboard's own fields)."""
    return {k: v for k, v in entry.items() if k not in ENTRY_FIELDS}


def entry_id(entry_or_result: dict[str, Any]) -> str:
    """sha256 (16 hex) of the canonical JSON of the result fields."""
    text = json.dumps(result_part(entry_or_result), sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def primary_robots(task: dict[str, Any]) -> tuple[str, list[str]]:
    """The robots an entry is ranked on: the scaling target, else the zero-shot robots, else all."""
    if task["family"] == "scale":
        from getup_bench.leaderboard.naming import robot_from_token

        target = robot_from_token(task["id"].split("-")[2])
        if target:
            return "target", [target]
    if task["zero_shot_robots"]:
        return "zero_shot", list(task["zero_shot_robots"])
    return "eval", list(task["eval_robots"])


def compute_score(entry: dict[str, Any]) -> dict[str, Any]:
    """Per-seed mean over the primary robots, summarized like any robot (mean, BCa CI)."""
    metric, robots = primary_robots(entry["task"])
    per_seed = []
    for s in entry["seeds"]:
        rates = [s["per_robot"][r]["success_rate"] for r in robots if r in s["per_robot"]]
        if rates:
            per_seed.append(sum(rates) / len(rates))
    if not per_seed:
        return {"metric": metric, "robots": robots, "mean": None, "ci95": None, "n_seeds": 0}
    row = summary_row(per_seed, zero_shot=False)
    return {
        "metric": metric,
        "robots": robots,
        "mean": row["mean"],
        "ci95": row["ci95"],
        "n_seeds": len(per_seed),
    }


def make_entry(
    result: dict[str, Any],
    *,
    status: str,
    submitter: dict[str, Any],
    submitted: str | None,
    policy: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """An entry from a validated result (``rank`` is filled by :func:`rerank`)."""
    entry = dict(result_part(result))
    entry["entry_id"] = entry_id(entry)
    entry["status"] = status
    entry["submitter"] = {"name": submitter["name"], "url": submitter.get("url")}
    entry["submitted"] = submitted
    entry["rank"] = 1
    entry["score"] = compute_score(entry)
    if policy is not None:
        entry["policy"] = policy
    return entry


def _task_order() -> dict[str, int]:
    try:
        from getup_bench.tasks import task_ids

        return {t: i for i, t in enumerate(task_ids())}
    except ImportError:  # registry not installed: order by id
        return {}


def rerank(board: dict[str, Any]) -> dict[str, Any]:
    """Sort entries by task (registry order) then score (best first); ``rank`` counts within a task."""
    order = _task_order()

    def key(e: dict[str, Any]):
        tid = e["task"]["id"]
        mean = e["score"]["mean"]
        return (order.get(tid, len(order)), tid, -(mean if mean is not None else -1.0), e["entry_id"])

    board["entries"].sort(key=key)
    counts: dict[str, int] = {}
    for e in board["entries"]:
        counts[e["task"]["id"]] = counts.get(e["task"]["id"], 0) + 1
        e["rank"] = counts[e["task"]["id"]]
    return board


def board_path(directory: str | os.PathLike, family: str) -> Path:
    if family not in FAMILY_FILES:
        raise LeaderboardError(f"unknown task family {family!r}; families: {', '.join(FAMILY_FILES)}")
    return Path(directory) / FAMILY_FILES[family]


def empty_board(family: str) -> dict[str, Any]:
    return {"schema_version": SCHEMA_VERSION, "family": family, "entries": []}


def load_board(directory: str | os.PathLike, family: str) -> dict[str, Any]:
    """The family's leaderboard (empty if the file does not exist); validated."""
    path = board_path(directory, family)
    if not path.exists():
        return empty_board(family)
    try:
        board = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise LeaderboardError(f"{path}: not valid JSON: {exc}") from None
    errors = board_errors(board)
    if errors:
        raise LeaderboardError(f"{path} is invalid:\n  - " + "\n  - ".join(errors[:20]))
    return board


def save_board(directory: str | os.PathLike, board: dict[str, Any]) -> Path:
    """Re-rank, validate and write one family file atomically."""
    rerank(board)
    errors = board_errors(board)
    if errors:
        raise LeaderboardError("refusing to write an invalid leaderboard:\n  - " + "\n  - ".join(errors[:20]))
    return atomic_write_json(board_path(directory, board["family"]), board)


def load_all(directory: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """Every family's board. A folder that does not exist is an error: a mistyped
    ``--leaderboards`` would otherwise show empty boards (``submit`` creates its folder first)."""
    if not Path(directory).is_dir():
        raise LeaderboardError(
            f"leaderboard folder {directory} does not exist; pass --leaderboards DIR (or set "
            f"GETUP_BENCH_LEADERBOARDS) with a folder holding {', '.join(FAMILY_FILES.values())}"
        )
    return {f: load_board(directory, f) for f in FAMILY_FILES}


def all_entries(directory: str | os.PathLike) -> list[dict[str, Any]]:
    return [e for board in load_all(directory).values() for e in board["entries"]]


def find_entry(directory: str | os.PathLike, ref: str) -> tuple[str, dict[str, Any]]:
    """``(family, entry)`` for an entry id or a unique prefix of one (at least 6 hex digits)."""
    ref = ref.strip().lower()
    if len(ref) < 6:
        raise LeaderboardError(f"entry id {ref!r} is too short (give at least 6 hex digits)")
    hits = [
        (f, e) for f, b in load_all(directory).items() for e in b["entries"] if e["entry_id"].startswith(ref)
    ]
    if not hits:
        raise LeaderboardError(f"no entry {ref!r} in {directory}")
    if len(hits) > 1:
        raise LeaderboardError(
            f"entry id prefix {ref!r} is ambiguous: {', '.join(e['entry_id'] for _, e in hits)}"
        )
    return hits[0]


def entry_rates(entry: dict[str, Any], robot: str) -> list[float]:
    return seed_rates(entry, robot)


__all__ = [
    "FAMILY_FILES",
    "LeaderboardError",
    "ResultError",
    "all_entries",
    "board_errors",
    "compute_score",
    "default_dir",
    "entry_id",
    "find_entry",
    "load_all",
    "load_board",
    "locked",
    "make_entry",
    "primary_robots",
    "rerank",
    "save_board",
]

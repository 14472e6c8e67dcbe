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

import numpy as np

from getup_bench._io import atomic_write_json, locked
from getup_bench.results import ResultError, result_schema, seed_rates, summary_row
from getup_bench.results.core import consistency_errors, first_problem

SCHEMA_VERSION = 2
SCHEMA_PATH = Path(__file__).with_name("leaderboard.schema.json")
MAX_BOARD_BYTES = 50 * 1024 * 1024
MIN_RANKED_SEEDS = 5
FAMILY_FILES: dict[str, str] = {
    "specialist": "specialist.json",
    "loo": "loo.json",
    "scale": "scaling.json",
    "all": "all.json",
    "procedural": "procedural.json",
}
# Fields of an entry that are not part of the result (excluded from the content hash).
ENTRY_FIELDS = (
    "entry_id", "status", "submitter", "submitted", "rank", "standing", "score", "policies", "verification",
)  # fmt: skip
# Result fields that change between two writes of the same seeds (not part of the content hash either).
VOLATILE_FIELDS = ("created", "extra")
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
    """Schema and consistency problems of a whole leaderboard file, as ``"path: message"``.

    Beyond the schema, every derived field is recomputed and compared: each entry's content hash,
    task (against the installed spec), score, standing, rank and the evidence behind ``verified``.
    """
    if isinstance(board, dict) and board.get("schema_version") == 1:
        return ["schema_version: 1 is the old leaderboard format; run `getup-bench leaderboard migrate`"]
    errors = sorted(
        {
            f"{'/'.join(str(p) for p in e.absolute_path) or '(top level)'}: {e.message[:300]}"
            for e in _validator().iter_errors(board)
        }
    )
    if errors:
        return errors
    for i, entry in enumerate(board["entries"]):
        errors += [f"entries/{i} ({entry['entry_id']})/{m}" for m in entry_errors(entry)]
        if entry["task"]["family"] != board["family"]:
            errors.append(
                f"entries/{i}/task/family: {entry['task']['family']!r} in the {board['family']} board"
            )
    ids = [e["entry_id"] for e in board["entries"]]
    if len(set(ids)) != len(ids):
        errors.append("entries: duplicate entry_id")
    if errors:
        return errors
    expected = rerank(json.loads(json.dumps(board)))
    by_id = {e["entry_id"]: e for e in expected["entries"]}
    for i, entry in enumerate(board["entries"]):
        want = by_id[entry["entry_id"]]
        for key in ("rank", "standing"):
            if entry[key] != want[key]:
                errors.append(
                    f"entries/{i} ({entry['entry_id']})/{key}: stored {json.dumps(entry[key])}, "
                    f"but the ranking rules give {json.dumps(want[key])}"
                )
    return errors


def entry_errors(entry: dict[str, Any]) -> list[str]:
    """Consistency of one entry: its result, content hash, task, score and status evidence."""
    errors = consistency_errors(entry)
    if entry["entry_id"] != entry_id(entry):
        errors.append(f"entry_id: {entry['entry_id']} is not the content hash {entry_id(entry)}")
    if (entry["status"] == "reported") != ("reported" in entry):
        errors.append("status: 'reported' status and a 'reported' block go together")
    errors += task_errors(entry["task"])
    score = compute_score(entry)
    stored = entry["score"]
    if score["metric"] != stored["metric"] or score["robots"] != stored["robots"] or score["n_seeds"] != stored["n_seeds"]:
        errors.append(f"score: stored {json.dumps(stored)} is not the recomputed {json.dumps(score)}")
    else:
        for key in ("mean", "ci95"):
            a, b = np.atleast_1d(np.array(stored[key], float)), np.atleast_1d(np.array(score[key], float))
            if a.shape != b.shape or not np.allclose(a, b, rtol=0, atol=1e-9, equal_nan=True):
                errors.append(f"score/{key}: stored {stored[key]} is not the recomputed {score[key]}")
    if entry["status"] == "verified":
        errors += [f"status: {m}" for m in verification_gaps(entry)]
    for p in entry.get("policies", []):
        if p["seed"] not in {s["seed"] for s in entry["seeds"]}:
            errors.append(f"policies: seed {p['seed']} is not a seed of the entry")
        if p["file"] != policy_file(entry["entry_id"], p["seed"]):
            errors.append(f"policies: file {p['file']} is not {policy_file(entry['entry_id'], p['seed'])}")
    return errors


def verification_gaps(entry: dict[str, Any]) -> list[str]:
    """Why ``entry`` may not be ``verified`` (empty: every seed's policy is stored and reproduced)."""
    v = entry.get("verification")
    if v is None:
        return ["'verified' without a verification record"]
    gaps = []
    checked = {r["seed"]: r for r in v["seeds"]}
    stored = {p["seed"] for p in entry.get("policies", [])}
    for s in entry["seeds"]:
        seed = s["seed"]
        if seed not in stored:
            gaps.append(f"'verified' but seed {seed} has no stored policy")
        elif seed not in checked:
            gaps.append(f"'verified' but seed {seed} was never re-evaluated")
        elif not checked[seed]["ok"]:
            gaps.append(f"'verified' but seed {seed} did not reproduce")
    if not v["passed"]:
        gaps.append("'verified' but the verification record did not pass")
    return gaps


def policy_file(eid: str, seed: int) -> str:
    return f"policies/{eid}-s{seed}.onnx"


def installed_spec(task: dict[str, Any]):
    """The installed spec of an entry's task (None when the registry does not know the id)."""
    from getup_bench.results import wiring

    try:
        return wiring.get_task_spec(task["id"], assets=task["assets"])
    except (KeyError, ValueError):
        return None


def task_errors(task: dict[str, Any]) -> list[str]:
    """An entry's task block against the installed spec: nothing about the task is taken on trust."""
    spec = installed_spec(task)
    if spec is None:
        return [f"task/id: {task['id']!r} (assets {task['assets']!r}) is not a task of this getup-bench"]
    errors = []
    derived = {
        "family": spec.family,
        "semantics": spec.semantics,
        "train_robots": list(spec.train_robots),
        "eval_robots": list(spec.eval_robots),
        "zero_shot_robots": list(spec.zero_shot_robots),
    }
    for key, want in derived.items():
        if task.get(key) != want:
            errors.append(f"task/{key}: {json.dumps(task.get(key))}, but {task['id']} has {json.dumps(want)}")
    if task.get("spec_hash") is not None and task["spec_hash"] != spec.hash:
        errors.append(f"task/spec_hash: {task['spec_hash']}, but the installed {task['id']} hashes to {spec.hash}")
    return errors


def pinned_eval_hashes(spec) -> dict[str, str]:
    """``{robot: pinned evaluation-bank hash}`` of an installed task spec whose banks ship with the package."""
    if spec is None or spec.assets != "builtin":
        return {}
    from getup_bench import robots as robot_lib
    from getup_bench.tasks.banks import pinned_hash

    b, out = spec.banks, {}
    for name in spec.eval_robots:
        if name in robot_lib.BUILTIN_ROBOTS:
            robot = robot_lib.builtin(name, spec.revision(name))
            h = pinned_hash(robot, "eval", b.eval_seed, b.eval_size, b.eval_generator)
            if h is not None:
                out[name] = h
    return out


def standing(entry: dict[str, Any]) -> dict[str, Any]:
    """Whether ``entry`` is ranked, and if not, every reason (the ranking rules, docs/submitting.md)."""
    if entry["status"] == "reported":
        return {"ranked": False, "reasons": ["reported: numbers from a publication, listed apart"]}
    reasons = []
    n = len(entry["seeds"])
    if n < MIN_RANKED_SEEDS:
        reasons.append(f"{n} seed(s); ranking needs at least {MIN_RANKED_SEEDS}")
    spec = installed_spec(entry["task"])
    size = spec.banks.eval_size if spec is not None else None
    for robot in entry["task"]["eval_robots"]:
        short = sorted(
            {s["per_robot"].get(robot, {}).get("episodes", 0) for s in entry["seeds"]} - {size}
        )
        if short:
            reasons.append(
                f"{robot}: a seed evaluated {short[0]} of the {size} states of the evaluation bank"
            )
    for robot, pinned in pinned_eval_hashes(spec).items():
        if entry["banks"].get(robot) != pinned:
            reasons.append(f"{robot}: evaluated on bank {entry['banks'].get(robot)}, not the pinned {pinned}")
    return {"ranked": not reasons, "reasons": reasons}


def result_part(entry: dict[str, Any]) -> dict[str, Any]:
    """The result fields of an entry (everything but the leaderboard's own fields)."""
    return {k: v for k, v in entry.items() if k not in ENTRY_FIELDS}


def entry_id(entry_or_result: dict[str, Any]) -> str:
    """sha256 (16 hex) of the canonical JSON of the result fields, volatile ones left out: the same
    seeds submitted twice are the same entry."""
    part = {k: v for k, v in result_part(entry_or_result).items() if k not in VOLATILE_FIELDS}
    text = json.dumps(part, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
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
    policies: list[dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """An entry from a validated result (``rank`` is filled by :func:`rerank`)."""
    entry = dict(result_part(result))
    entry["entry_id"] = entry_id(entry)
    entry["status"] = status
    entry["submitter"] = {"name": submitter["name"], "url": submitter.get("url")}
    entry["submitted"] = submitted
    entry["score"] = compute_score(entry)
    entry["standing"] = standing(entry)
    entry["rank"] = None
    entry["policies"] = list(policies or [])
    return entry


def _task_order() -> dict[str, int]:
    try:
        from getup_bench.tasks import task_ids

        return {t: i for i, t in enumerate(task_ids())}
    except ImportError:  # registry not installed: order by id
        return {}


def rerank(board: dict[str, Any]) -> dict[str, Any]:
    """Recompute every entry's standing, then sort by task (registry order), ranked entries first
    (best score first), then provisional ones, then reported rows; ``rank`` counts the ranked
    entries within a task and is null for the others."""
    order = _task_order()
    for e in board["entries"]:
        e["standing"] = standing(e)

    def key(e: dict[str, Any]):
        tid, mean = e["task"]["id"], e["score"]["mean"]
        return (order.get(tid, len(order)), tid, KINDS.index(kind(e)), -(mean if mean is not None else -1.0), e["entry_id"])

    board["entries"].sort(key=key)
    counts: dict[str, int] = {}
    for e in board["entries"]:
        if e["standing"]["ranked"]:
            counts[e["task"]["id"]] = counts.get(e["task"]["id"], 0) + 1
            e["rank"] = counts[e["task"]["id"]]
        else:
            e["rank"] = None
    return board


KINDS = ("ranked", "provisional", "reported")


def kind(e: dict[str, Any]) -> str:
    """An entry's place under the ranking rules: one of :data:`KINDS` (best first)."""
    return "ranked" if e["standing"]["ranked"] else "reported" if e["status"] == "reported" else "provisional"


def preference(e: dict[str, Any]) -> tuple:
    """Sort key, best first: ranked entries by rank, then provisional, then reported, each by score."""
    mean = e["score"]["mean"]
    return (KINDS.index(kind(e)), e["rank"] or 0, -(mean if mean is not None else -1.0), e["entry_id"])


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
    from getup_bench.results.core import loads_json, read_capped

    try:
        board = loads_json(read_capped(path, MAX_BOARD_BYTES, "leaderboard file"), str(path), LeaderboardError)
    except ResultError as exc:
        raise LeaderboardError(str(exc)) from None
    errors = board_errors(board)
    if errors:
        raise LeaderboardError(first_problem(f"{path} is invalid", errors))
    return board


def save_board(directory: str | os.PathLike, board: dict[str, Any]) -> Path:
    """Re-rank, validate and write one family file atomically."""
    rerank(board)
    errors = board_errors(board)
    if errors:
        raise LeaderboardError(first_problem("refusing to write an invalid leaderboard", errors))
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
    return match_entry(load_all(directory), ref, directory)


def match_entry(boards: dict[str, dict[str, Any]], ref: str, directory: str | os.PathLike) -> tuple[str, dict[str, Any]]:
    """:func:`find_entry` among loaded ``boards``."""
    ref = ref.strip().lower()
    if len(ref) < 6:
        raise LeaderboardError(f"entry id {ref!r} is too short (give at least 6 hex digits)")
    hits = [(f, e) for f, b in boards.items() for e in b["entries"] if e["entry_id"].startswith(ref)]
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

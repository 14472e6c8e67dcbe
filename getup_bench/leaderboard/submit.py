"""Submitting a result: validate everything first, then merge under the folder lock, atomically.

A refused submission raises :class:`SubmissionError` before anything is written.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from getup_bench._io import atomic_write_bytes
from getup_bench.leaderboard import onnx_policy, store
from getup_bench.results import MAX_RESULT_BYTES, ResultError, parse_result_bytes, summarize_result, wiring
from getup_bench.results.core import first_problem, now_iso, read_capped


class SubmissionError(ValueError):
    """A refused submission (nothing was written)."""


@dataclass
class Submission:
    entry_id: str
    family: str
    task: str
    rank: int | None
    board: Path
    standing: dict[str, Any]


def check_against_installed(result: dict[str, Any]) -> None:
    """Task id, spec hash, family, robots and every evaluation bank hash must be this getup-bench's:
    nothing about the task is taken from the result on trust."""
    task = result["task"]
    try:
        spec = wiring.get_task_spec(task["id"], assets=task["assets"])
    except KeyError as exc:
        raise SubmissionError(f"task: {exc}") from None
    if spec.hash != task["spec_hash"]:
        raise SubmissionError(
            f"task spec hash mismatch for {task['id']}: the result has {task['spec_hash']}, this getup-bench "
            f"has {spec.hash} (the result was produced by a different task definition or version)"
        )
    errors = store.task_errors(task)
    if errors:
        raise SubmissionError(f"{errors[0]} (the task block must be the installed spec's)")
    robots = sorted({r for s in result["seeds"] for r in s["per_robot"]})
    for robot in robots:
        claimed = result["banks"].get(robot)
        if claimed is None:
            raise SubmissionError(f"banks/{robot}: missing evaluation bank hash for {robot}")
        have = wiring.bank_hash(spec, robot)
        if claimed != have:
            raise SubmissionError(
                f"banks/{robot}: bank hash mismatch: the result has {claimed}, this getup-bench has {have} "
                "(evaluated on different fallen states)"
            )


def _normalized(result: dict[str, Any]) -> dict[str, Any]:
    """Recompute the summary from the seeds; refuse summaries whose means disagree."""
    claimed = {r: row["mean"] for r, row in result["summary"].items()}
    summarize_result(result)
    for r, mean in claimed.items():
        if not math.isclose(mean, result["summary"][r]["mean"], abs_tol=1e-9):
            raise SubmissionError(f"summary/{r}/mean: {mean} is not the mean of the per-seed rates")
    return result


def _policy_seed(result: dict[str, Any], policy: Path, seed: int | None) -> int:
    seeds = [s["seed"] for s in result["seeds"]]
    if seed is not None:
        if seed not in seeds:
            raise SubmissionError(f"--policy-seed {seed} is not a seed of the result (seeds: {seeds})")
        return seed
    if len(seeds) == 1:
        return seeds[0]
    named = [s["seed"] for s in result["seeds"] if Path(s.get("policy_path", "")).name == policy.name]
    if len(named) == 1:
        return named[0]
    raise SubmissionError(
        f"the result has {len(seeds)} seeds; say which one {policy.name} is with --policy-seed, "
        "or give the run folder with --policies"
    )


def policy_files(
    result: dict[str, Any],
    policy_path: str | os.PathLike | None = None,
    policy_seed: int | None = None,
    policies_dir: str | os.PathLike | None = None,
) -> dict[int, Path]:
    """``{seed: ONNX file}``: one ``--policy`` (its seed named or implied), or every seed's
    ``policy_path`` under ``--policies DIR`` (a run folder)."""
    if policy_path is not None and policies_dir is not None:
        raise SubmissionError("give --policy FILE (one seed) or --policies DIR (every seed), not both")
    if policy_path is not None:
        return {_policy_seed(result, Path(policy_path), policy_seed): Path(policy_path)}
    if policies_dir is None:
        return {}
    root = Path(policies_dir)
    if not root.is_dir():
        raise SubmissionError(f"--policies {root}: not a folder (give the run folder holding seed-K/policy.onnx)")
    files, missing = {}, []
    for s in result["seeds"]:
        rel = s.get("policy_path") or f"seed-{s['seed']}/policy.onnx"
        path = (root / rel).resolve()
        if root.resolve() not in path.parents:
            raise SubmissionError(f"seeds: policy_path {rel!r} points outside {root}")
        if path.is_file():
            files[s["seed"]] = path
        else:
            missing.append(f"seed {s['seed']} ({rel})")
    if missing:
        raise SubmissionError(f"--policies {root}: no ONNX policy for {', '.join(missing)}")
    return files


def prepare(
    result_path: str | os.PathLike,
    *,
    policy_path: str | os.PathLike | None = None,
    policy_seed: int | None = None,
    policies_dir: str | os.PathLike | None = None,
    max_result_bytes: int = MAX_RESULT_BYTES,
    max_onnx_bytes: int = onnx_policy.MAX_ONNX_BYTES,
) -> tuple[dict[str, Any], dict[int, bytes]]:
    """All checks that need no lock: size, JSON, schema, task, hashes, summary, every ONNX policy
    (the same probe as ``verify``: interface, then finite actions on evaluation states)."""
    try:
        data = read_capped(result_path, max_result_bytes, "result file")
        result = parse_result_bytes(data, source=str(result_path))
    except ResultError as exc:
        raise SubmissionError(str(exc)) from None
    if "reported" in result:
        raise SubmissionError(
            "results with a 'reported' block are reference rows; `leaderboard import-paper` adds them"
        )
    for key in store.ENTRY_FIELDS:
        if key in result:
            raise SubmissionError(f"{key}: leaderboard fields are set by submit, not by the result")
    check_against_installed(result)
    _normalized(result)
    onnx: dict[int, bytes] = {}
    files = policy_files(result, policy_path, policy_seed, policies_dir)
    spec = wiring.get_task_spec(result["task"]["id"], assets=result["task"]["assets"]) if files else None
    for seed, path in files.items():
        try:
            blob = onnx_policy.read_onnx_bytes(path, max_onnx_bytes)
            onnx_policy.probe(blob, spec)
        except onnx_policy.PolicyError as exc:
            raise SubmissionError(f"seed {seed}: {path}: {exc}") from None
        onnx[seed] = blob
    return result, onnx


def check_text(name: str, url: str | None) -> None:
    if url is not None and not (
        url.startswith(("http://", "https://")) and len(url) <= 500 and url.isprintable() and " " not in url
    ):
        raise SubmissionError(f"--url must be an http(s) URL of at most 500 characters, got {url[:80]!r}")
    if not name.strip() or len(name) > 200:
        raise SubmissionError("--name must be 1-200 characters")
    if not name.isprintable():  # newlines, ESC sequences and other control characters
        raise SubmissionError(f"--name must be one line of printable text, got {name[:80]!r}")


def check_replacement(old: dict[str, Any], new: dict[str, Any]) -> None:
    """A replacement adds seeds to an entry and changes nothing else: the same task, agent and
    preset, and every seed the entry had with the same steps and outcomes (so no seed can be
    dropped or retrained)."""
    ref = f"--replaces {old['entry_id']}"
    if old["status"] == "reported":
        raise SubmissionError(f"{ref}: a reported row is not replaced by a submission")
    for what, key in (("task", ("task", "id")), ("agent", ("agent", "name")), ("preset", ("agent", "preset"))):
        a, b = old[key[0]][key[1]], new[key[0]][key[1]]
        if a != b:
            raise SubmissionError(f"{ref}: its {what} is {a}, this result's {b}; a replacement only adds seeds")
    seeds = {s["seed"]: s for s in new["seeds"]}
    for before in old["seeds"]:
        after = seeds.get(before["seed"])
        if after is None:
            raise SubmissionError(f"{ref}: seed {before['seed']} of that entry is missing here; a replacement keeps every seed")
        same = after["env_steps"] == before["env_steps"] and {
            r: v["successes"] for r, v in after["per_robot"].items()
        } == {r: v["successes"] for r, v in before["per_robot"].items()}
        if not same:
            raise SubmissionError(
                f"{ref}: seed {before['seed']} differs from that entry's (steps or successes); a replacement keeps every seed as it was"
            )
    if len(seeds) == len(old["seeds"]):
        raise SubmissionError(f"{ref}: this result has no seed that entry lacks; nothing to replace")


def submit(
    result_path: str | os.PathLike,
    directory: str | os.PathLike,
    *,
    name: str,
    url: str | None = None,
    policy_path: str | os.PathLike | None = None,
    policy_seed: int | None = None,
    policies_dir: str | os.PathLike | None = None,
    render: bool = True,
    replaces: str | None = None,
    max_result_bytes: int = MAX_RESULT_BYTES,
    max_onnx_bytes: int = onnx_policy.MAX_ONNX_BYTES,
) -> Submission:
    """Validate ``result_path`` and merge it into ``directory``'s leaderboard (status ``submitted``).

    ``replaces``: the id (or a unique prefix) of an entry this result adds seeds to; it leaves the
    board, with its policies, once the new entry is saved (see :func:`check_replacement`)."""
    check_text(name, url)
    result, onnx = prepare(
        result_path, policy_path=policy_path, policy_seed=policy_seed, policies_dir=policies_dir,
        max_result_bytes=max_result_bytes, max_onnx_bytes=max_onnx_bytes,
    )  # fmt: skip
    directory = Path(directory)
    family = result["task"]["family"]
    eid = store.entry_id(result)
    policies = [
        {"file": store.policy_file(eid, seed), "sha256": onnx_policy.sha256(blob), "bytes": len(blob), "seed": seed}
        for seed, blob in sorted(onnx.items())
    ]
    entry = store.make_entry(result, status="submitted", submitter={"name": name.strip(), "url": url},
                             submitted=now_iso(), policies=policies)  # fmt: skip
    with store.locked(directory):
        boards = store.load_all(directory)
        board = boards[family]
        for other in (e for b in boards.values() for e in b["entries"]):
            if other["entry_id"] == entry["entry_id"]:
                raise SubmissionError(
                    f"duplicate: this result is already on the leaderboard as entry {entry['entry_id']} "
                    f"({other['status']}, submitted by {other['submitter']['name']})"
                )
        old = None
        if replaces is not None:
            _, old = store.match_entry(boards, replaces, directory)
            check_replacement(old, entry)
            board["entries"].remove(old)
        board["entries"].append(entry)
        store.rerank(board)
        errors = store.board_errors(board)
        if errors:
            raise SubmissionError(first_problem("the merged leaderboard would be invalid", errors))
        written: list[Path] = []
        try:
            for p in policies:
                written.append(atomic_write_bytes(directory / p["file"], onnx[p["seed"]]))
            path = store.save_board(directory, board)
        except BaseException:
            for w in written:
                w.unlink(missing_ok=True)
            raise
        for p in old["policies"] if old else []:  # named by the old entry's id, never the new one's
            (directory / p["file"]).unlink(missing_ok=True)
        if render:
            from getup_bench.leaderboard.render import render_all

            render_all(directory)
    return Submission(entry["entry_id"], family, entry["task"]["id"], entry["rank"], path, entry["standing"])

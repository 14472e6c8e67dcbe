"""Verifying an entry: re-evaluate its ONNX policy on the fixed evaluation banks.

The submitted policy is one seed's policy, so its claimed per-robot rates are that seed's rates.
The entry becomes ``verified`` when every claimed rate lies inside the 95 % Wilson interval of the
re-measured rate (successes / episodes of the one deterministic policy on the same banks).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from getup_bench.eval.stats import wilson
from getup_bench.leaderboard import onnx_policy, store
from getup_bench.leaderboard.submit import SubmissionError, check_against_installed
from getup_bench.results import collect_versions, wiring
from getup_bench.results.core import now_iso


class VerificationError(ValueError):
    """The entry cannot be verified (no policy, hash mismatch, bad ONNX)."""


@dataclass
class Verification:
    entry_id: str
    passed: bool
    per_robot: dict[str, dict[str, Any]]


def _claimed(entry: dict[str, Any]) -> dict[str, float]:
    seed = entry["policy"]["seed"]
    rec = next((s for s in entry["seeds"] if s["seed"] == seed), None)
    if rec is None:
        raise VerificationError(f"entry {entry['entry_id']}: policy seed {seed} is not among its seeds")
    return {r: v["success_rate"] for r, v in rec["per_robot"].items()}


def verify(
    ref: str,
    directory: str | os.PathLike,
    *,
    render: bool = True,
    max_onnx_bytes: int = onnx_policy.MAX_ONNX_BYTES,
) -> Verification:
    """Re-evaluate entry ``ref`` and record the outcome (``status`` becomes ``verified`` if it passes)."""
    directory = Path(directory)
    family, entry = store.find_entry(directory, ref)
    if entry["status"] == "reported":
        raise VerificationError(
            f"entry {entry['entry_id']} is a reported (paper) row; it has no policy to run"
        )
    if "policy" not in entry:
        raise VerificationError(f"entry {entry['entry_id']} was submitted without an ONNX policy (--policy)")
    try:
        check_against_installed(entry)
    except SubmissionError as exc:
        raise VerificationError(
            f"entry {entry['entry_id']} no longer matches this getup-bench: {exc}"
        ) from None
    path = directory / entry["policy"]["file"]
    try:
        data = onnx_policy.read_onnx_bytes(path, max_onnx_bytes)
        if onnx_policy.sha256(data) != entry["policy"]["sha256"]:
            raise VerificationError(f"{path}: sha256 differs from the one recorded at submission")
        policy_fn = onnx_policy.load_policy(data)
    except onnx_policy.PolicyError as exc:
        raise VerificationError(str(exc)) from None
    claimed = _claimed(entry)
    spec = wiring.get_task_spec(entry["task"]["id"], assets=entry["task"]["assets"])
    measured = wiring.evaluate_policy(policy_fn, spec, robots=list(claimed), episodes=None)
    per_robot: dict[str, dict[str, Any]] = {}
    for robot, rate in claimed.items():
        if robot not in measured:
            raise VerificationError(f"the evaluator returned no result for {robot}")
        m = measured[robot]
        k, n = int(m["successes"]), int(m["episodes"])
        lo, hi = wilson(k, n)
        per_robot[robot] = {"claimed": rate, "measured": k / n, "successes": k, "episodes": n,
                            "ci95": [lo, hi], "ok": lo - 1e-12 <= rate <= hi + 1e-12}  # fmt: skip
    passed = all(v["ok"] for v in per_robot.values())
    record = {"passed": passed, "at": now_iso(), "versions": collect_versions(), "per_robot": per_robot}
    with store.locked(directory):
        board = store.load_board(directory, family)
        for e in board["entries"]:
            if e["entry_id"] == entry["entry_id"]:
                e["verification"] = record
                e["status"] = "verified" if passed else "submitted"
        store.save_board(directory, board)
        if render:
            from getup_bench.leaderboard.render import render_all

            render_all(directory)
    return Verification(entry["entry_id"], passed, per_robot)

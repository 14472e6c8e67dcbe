"""Verifying an entry: re-evaluate every stored seed's ONNX policy on the fixed evaluation banks.

Each stored policy is one seed's policy, so its claimed per-robot rates are that seed's rates. A
seed reproduces when every claimed rate lies inside the 95 % Wilson interval of the re-measured
rate (successes / episodes of the one deterministic policy on the same banks); on the machine
that produced it the re-measured rate is the claimed one. The entry becomes ``verified`` when
every seed of the result has a stored policy and every one reproduced.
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

TOLERANCE = "every claimed per-robot rate inside the 95 % Wilson interval of the re-measured rate"


class VerificationError(ValueError):
    """The entry cannot be verified (no policy, hash mismatch, bad ONNX)."""


@dataclass
class Verification:
    entry_id: str
    passed: bool
    seeds: list[dict[str, Any]]
    gaps: list[str]


def _claimed(entry: dict[str, Any], seed: int) -> dict[str, float]:
    rec = next((s for s in entry["seeds"] if s["seed"] == seed), None)
    if rec is None:
        raise VerificationError(f"entry {entry['entry_id']}: policy seed {seed} is not among its seeds")
    return {r: v["success_rate"] for r, v in rec["per_robot"].items()}


def _check_seed(entry, policy, directory: Path, spec, max_onnx_bytes: int) -> dict[str, Any]:
    path = directory / policy["file"]
    try:
        policy_fn = onnx_policy.stored_policy(path, policy["sha256"], spec, max_onnx_bytes)
    except onnx_policy.PolicyError as exc:
        raise VerificationError(f"seed {policy['seed']}: {path}: {exc}") from None
    claimed = _claimed(entry, policy["seed"])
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
    return {"seed": policy["seed"], "ok": all(v["ok"] for v in per_robot.values()), "per_robot": per_robot}


def verify(
    ref: str,
    directory: str | os.PathLike,
    *,
    render: bool = True,
    max_onnx_bytes: int = onnx_policy.MAX_ONNX_BYTES,
) -> Verification:
    """Re-evaluate every stored seed of entry ``ref`` and record the outcome (``status`` becomes
    ``verified`` only if every seed of the result has a policy and all reproduced)."""
    directory = Path(directory)
    family, entry = store.find_entry(directory, ref)
    if entry["status"] == "reported":
        raise VerificationError(
            f"entry {entry['entry_id']} is a reported (paper) row; it has no policy to run"
        )
    if not entry["policies"]:
        raise VerificationError(
            f"entry {entry['entry_id']} was submitted without ONNX policies (--policies RUN_DIR)"
        )
    try:
        check_against_installed(entry)
    except SubmissionError as exc:
        raise VerificationError(
            f"entry {entry['entry_id']} no longer matches this getup-bench: {exc}"
        ) from None
    spec = wiring.get_task_spec(entry["task"]["id"], assets=entry["task"]["assets"])
    seeds = [_check_seed(entry, p, directory, spec, max_onnx_bytes) for p in entry["policies"]]
    record = {"passed": all(s["ok"] for s in seeds), "at": now_iso(), "versions": collect_versions(),
              "tolerance": TOLERANCE, "seeds": seeds}  # fmt: skip
    gaps = store.verification_gaps({**entry, "verification": record})
    with store.locked(directory):
        board = store.load_board(directory, family)
        for e in board["entries"]:
            if e["entry_id"] == entry["entry_id"]:
                e["verification"] = record
                e["status"] = "submitted" if gaps else "verified"
        store.save_board(directory, board)
        if render:
            from getup_bench.leaderboard.render import render_all

            render_all(directory)
    return Verification(entry["entry_id"], not gaps, seeds, gaps)

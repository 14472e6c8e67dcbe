"""Verifying an entry: re-evaluate every stored seed's ONNX policy on the fixed evaluation banks.

Each stored policy is one seed's policy, so its claimed per-robot rates are that seed's rates. A
seed reproduces when, on every robot, its claimed and re-measured counts agree: the claimed rate
lies inside the 95 % Wilson interval of the re-measured count, or the re-measured rate inside
that of the claimed count. Both are counts of the one deterministic policy on the same banks, yet
the ONNX export and another machine's floating point may turn an episode or two; the interval of
either count holds the other's rate unless they differ by more than such noise. Taking both
directions keeps one turned episode at 100 % from failing (the interval of 99 of 100 excludes
100 %). The entry becomes ``verified`` when every seed of the result has a stored policy and
every one reproduced.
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

TOLERANCE = (
    "every claimed per-robot rate inside the 95 % Wilson interval of the re-measured count, "
    "or the re-measured rate inside that of the claimed count"
)


class VerificationError(ValueError):
    """The entry cannot be verified (no policy, hash mismatch, bad ONNX)."""


@dataclass
class Verification:
    entry_id: str
    passed: bool
    seeds: list[dict[str, Any]]
    gaps: list[str]


def _claimed(entry: dict[str, Any], seed: int) -> dict[str, dict[str, Any]]:
    """The seed's claimed per-robot record: ``success_rate``, ``successes``, ``episodes``."""
    rec = next((s for s in entry["seeds"] if s["seed"] == seed), None)
    if rec is None:
        raise VerificationError(f"entry {entry['entry_id']}: policy seed {seed} is not among its seeds")
    return rec["per_robot"]


def agrees(claimed_k: int, claimed_n: int, k: int, n: int) -> tuple[bool, tuple[float, float], tuple[float, float]]:
    """Whether two counts of one policy on one bank agree (either rate inside the other count's
    95 % Wilson interval), with both intervals (re-measured, claimed)."""
    lo, hi = wilson(k, n)
    c_lo, c_hi = wilson(claimed_k, claimed_n)
    rate, measured = claimed_k / claimed_n, k / n
    eps = 1e-12
    return (lo - eps <= rate <= hi + eps) or (c_lo - eps <= measured <= c_hi + eps), (lo, hi), (c_lo, c_hi)


def _check_seed(entry, policy, directory: Path, spec, max_onnx_bytes: int) -> dict[str, Any]:
    path = directory / policy["file"]
    try:
        policy_fn = onnx_policy.stored_policy(path, policy["sha256"], spec, max_onnx_bytes)
    except onnx_policy.PolicyError as exc:
        raise VerificationError(f"seed {policy['seed']}: {path}: {exc}") from None
    claimed = _claimed(entry, policy["seed"])
    measured = wiring.evaluate_policy(policy_fn, spec, robots=list(claimed), episodes=None)
    per_robot: dict[str, dict[str, Any]] = {}
    for robot, claim in claimed.items():
        if robot not in measured:
            raise VerificationError(f"the evaluator returned no result for {robot}")
        m = measured[robot]
        k, n = int(m["successes"]), int(m["episodes"])
        ok, ci, claimed_ci = agrees(int(claim["successes"]), int(claim["episodes"]), k, n)
        per_robot[robot] = {"claimed": claim["success_rate"], "measured": k / n, "successes": k, "episodes": n,
                            "ci95": list(ci), "claimed_ci95": list(claimed_ci), "ok": ok}  # fmt: skip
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

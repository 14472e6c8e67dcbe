"""Import the paper's per-seed results (paper-results.json) as ``reported`` leaderboard rows."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from getup_bench.leaderboard import store
from getup_bench.leaderboard.naming import ROBOTS, SCALING_KEYS, loo_task, scale_task, specialist_task
from getup_bench.results import SCHEMA_VERSION, ResultError, summarize_result, validate_result, wiring

UPSTREAM = "utra-robosoccer/unified-humanoid-getup@2d64e11 (v1.0.0)"
SUBMITTER = {
    "name": "UHG paper (RoboCup 2025)",
    "url": "https://github.com/utra-robosoccer/unified-humanoid-getup",
}
NOTE = (
    "Reported by the paper and imported from its per-seed CSVs. These policies ran in the upstream "
    "environment, which task v1 reproduces step for step, but were evaluated on states drawn from the "
    "upstream training cache rather than getup-bench's held-out fallen-state banks, so spec_hash and "
    "bank hashes are null. A reference row, listed apart from measured entries."
)
# The SBX CrossQ hyperparameters of the paper runs (the upstream rl_zoo3 configuration).
PAPER_HYPERPARAMETERS: dict[str, Any] = {
    "algorithm": "SBX CrossQ via rl_zoo3",
    "n_timesteps": 600_000,
    "n_envs": 16,
    "learning_rate": 1e-3,
    "batch_size": 256,
    "buffer_size": 1_000_000,
    "gamma": 0.99,
    "learning_starts": 100_000,
    "train_freq": 4,
    "gradient_steps": 512,
    "policy_delay": 3,
    "ent_coef": "auto",
    "net_arch": [512, 512, 256],
    "batch_renorm": True,
    "adam_b1": 0.5,
    "eval_episodes_per_robot": 100,
}
ASSETS = "uhg"
PAPER_KEYS = ("mean", "std", "sem", "ci95_bca", "welch_t_vs_specialist", "welch_p_vs_specialist",
              "welch_t_vs_wolfgang_specialist", "welch_p_vs_wolfgang_specialist")  # fmt: skip


RELEASED_POLICY = "crossq_live.onnx"
RELEASED_SUBMITTER = {
    "name": "UHG authors' released policy (crossq_live.onnx)",
    "url": "https://github.com/utra-robosoccer/unified-humanoid-getup",
}
RELEASED_NOTE = (
    "The CrossQ policy the paper's authors released (trained on all seven robots in their environment), "
    "evaluated by getup-bench on this task's held-out evaluation banks of the official models "
    "(`getup-bench eval --policy uhg:crossq_live.onnx --action-scale 6.2832 --assets uhg`). "
    "A reference row: its training is the authors', not a submission."
)


# The paper's specialist cross-evaluation (its analysis/special_all.csv, not plotted there): the mean
# success % over its 10 seeds of the specialist trained on each robot (key) on every robot, in
# naming.ROBOTS order (bez1, op3_rot, bez2, bez3, sigmaban, wolfgang, nugus); 100 episodes per seed.
PAPER_CROSS_EVAL: dict[str, tuple[float, ...]] = {
    "bez1": (70.7, 20.0, 52.0, 17.2, 18.6, 40.1, 3.8),
    "op3_rot": (14.7, 91.2, 23.6, 10.2, 29.0, 37.1, 7.6),
    "bez2": (36.3, 18.9, 97.8, 27.8, 34.7, 51.4, 3.1),
    "bez3": (0.1, 0.8, 1.9, 94.7, 2.9, 3.9, 0.6),
    "sigmaban": (8.2, 46.7, 29.2, 25.3, 95.2, 62.3, 35.2),
    "wolfgang": (14.3, 52.9, 48.8, 46.8, 38.6, 92.6, 61.8),
    "nugus": (0.3, 0.4, 1.1, 1.3, 0.0, 24.2, 10.3),
}

# The paper's task is v1: the released environment step for step (docs/task-v1.md).
PAPER_VERSION = "v1"


def _reported_result(task_id: str, cells: dict[str, dict[str, Any]], source: str) -> dict[str, Any]:
    """A reported result from ``{robot: paper cell}`` (per_seed in percent, 100 episodes each)."""
    spec = wiring.get_task_spec(task_id)
    n = {len(c["per_seed"]) for c in cells.values()}
    if len(n) != 1:
        raise ResultError(f"{task_id}: robots have different numbers of seeds {sorted(n)}")
    seeds = []
    for i in range(n.pop()):
        per_robot = {}
        for robot, cell in cells.items():
            pct = float(cell["per_seed"][i])
            if abs(pct - round(pct)) > 1e-9:
                raise ResultError(f"{task_id}/{robot}: per-seed value {pct} is not k/100 episodes")
            per_robot[robot] = {
                "success_rate": round(pct) / 100, "successes": round(pct), "episodes": 100,
                "time_to_stand_mean_s": None,
            }  # fmt: skip
        seeds.append({"seed": None, "env_steps": PAPER_HYPERPARAMETERS["n_timesteps"], "wall_time_s": None,
                      "per_robot": per_robot})  # fmt: skip
    obj: dict[str, Any] = {
        "schema_version": SCHEMA_VERSION,
        "task": {
            "id": spec.id,
            "spec_hash": None,
            "family": spec.family,
            "semantics": spec.semantics,
            "assets": ASSETS,
            "train_robots": list(spec.train_robots),
            "eval_robots": list(spec.eval_robots),
            "zero_shot_robots": list(spec.zero_shot_robots),
        },
        "banks": {r: None for r in cells},
        "agent": {"name": "crossq", "preset": "uhg-paper", "hyperparameters": dict(PAPER_HYPERPARAMETERS)},
        "backend": "upstream-mujoco",
        "device": None,
        "versions": {"sbx_rl": "0.18.0"},
        "git_commit": None,
        "created": None,
        "seeds": seeds,
        "summary": {},
        "reported": {
            "source": source,
            "note": NOTE,
            "upstream": UPSTREAM,
            "paper_values_percent": {r: {k: c[k] for k in PAPER_KEYS if k in c} for r, c in cells.items()},
        },
    }
    summarize_result(obj)
    validate_result(obj)
    return obj


def paper_results(paper: dict[str, Any]) -> list[dict[str, Any]]:
    """Every reported result: 7 specialists, 7 LOO rows, 2 x (6 scaling points + diverse-3)."""
    src = "paper-results.json"
    out = []
    for r in ROBOTS:
        out.append(_reported_result(specialist_task(r, PAPER_VERSION), {r: paper["specialist"][r]},
                                    f"{src}: specialist.{r} (analysis/special.csv)"))  # fmt: skip
    for held in ROBOTS:
        out.append(_reported_result(loo_task(held, PAPER_VERSION), {t: paper["loo"][held][t] for t in ROBOTS},
                                    f"{src}: loo.{held} (analysis/loo.csv)"))  # fmt: skip
    for target, key, csv in (("wolfgang", "scaling_wolfgang_test", "s3_bb.csv"),
                             ("sigmaban", "scaling_sigmaban_test", "s3.csv")):  # fmt: skip
        curve = paper[key]
        columns = dict(zip(SCALING_KEYS, ("1", "2", "3", "5", "6", "7"), strict=True)) | {"Diverse3": "4"}
        for k, col in columns.items():
            out.append(_reported_result(scale_task(target, k, PAPER_VERSION), {target: curve[col]},
                                        f"{src}: {key}.{col} (analysis/{csv} column {col})"))  # fmt: skip
    return out


def import_paper(directory: str | os.PathLike, paper_path: str | os.PathLike) -> dict[str, int]:
    """Replace the paper's ``reported`` entries of every leaderboard with those of ``paper_path``
    (the paper's per-seed results as JSON); keep all others.

    Returns the number of reported entries written per family file.
    """
    path = Path(paper_path)
    if not path.is_file():
        raise store.LeaderboardError(f"paper results not found at {path}; give the file with --paper PATH")
    entries = [
        store.make_entry(res, status="reported", submitter=SUBMITTER, submitted=None)
        for res in paper_results(json.loads(path.read_text()))
    ]
    counts: dict[str, int] = {}
    with store.locked(directory):
        for family in store.FAMILY_FILES:
            board = store.load_board(directory, family)
            mine = [e for e in entries if e["task"]["family"] == family]
            board["entries"] = [e for e in board["entries"] if e["submitter"]["name"] != SUBMITTER["name"]] + mine
            store.save_board(directory, board)
            counts[family] = len(mine)
    return counts


def import_released(directory: str | os.PathLike, result_path: str | os.PathLike) -> dict[str, Any]:
    """Add the released policy's evaluation (a ``getup-bench eval`` result of ``uhg:crossq_live.onnx``)
    as a ``reported`` reference row, replacing an earlier one of the same task; returns the entry."""
    from getup_bench.robots.assets import load_manifest

    try:
        result = json.loads(Path(result_path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise store.LeaderboardError(f"{result_path}: not a readable result ({exc})") from None
    want = load_manifest()["files"][RELEASED_POLICY]["sha256"]
    got = result.get("agent", {}).get("hyperparameters", {}).get("policy_sha256")
    if got != want:
        raise store.LeaderboardError(
            f"{result_path}: not an evaluation of the released {RELEASED_POLICY} (policy sha256 {got}, "
            f"expected {want}); evaluate it with `getup-bench eval --policy uhg:{RELEASED_POLICY} ...`"
        )
    if result["task"].get("assets") != ASSETS:
        raise store.LeaderboardError(f"{result_path}: evaluate the released policy on the official models (--assets uhg)")
    result["reported"] = {"source": f"uhg:{RELEASED_POLICY} (sha256 {want[:16]})", "note": RELEASED_NOTE,
                          "upstream_task": UPSTREAM}  # fmt: skip
    validate_result(result)
    entry = store.make_entry(result, status="reported", submitter=RELEASED_SUBMITTER, submitted=None)
    with store.locked(directory):
        board = store.load_board(directory, result["task"]["family"])
        keep = [
            e for e in board["entries"]
            if not (e["submitter"]["name"] == RELEASED_SUBMITTER["name"] and e["task"]["id"] == result["task"]["id"])
        ]  # fmt: skip
        board["entries"] = [*keep, entry]
        store.save_board(directory, board)
    return entry

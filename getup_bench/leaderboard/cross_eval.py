"""The specialists on the other robots: every stored seed policy of each robot's best measured
specialist entry evaluated zero-shot on the evaluation banks of all seven robots.

It is the single-robot baseline of the leave-one-out study (does training on six robots beat
the best policy trained on one?) and the paper's own cross-evaluation table. The rates live in
``leaderboards/cross-eval-<version>.json`` beside the entries they were measured from; a row
whose entry has since been replaced is stale until its new seeds are measured.
``getup-bench leaderboard cross-eval`` measures what is missing (a replaced entry's seeds with
the same policy files are kept); the file is written after every seed, so a stopped run keeps
what it measured.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from getup_bench._io import atomic_write_json
from getup_bench.leaderboard import onnx_policy, store
from getup_bench.leaderboard.naming import ALL_TASK, ROBOTS, specialist_task
from getup_bench.leaderboard.render import pick
from getup_bench.results import collect_versions, wiring
from getup_bench.results.core import first_problem, now_iso

FORMAT = "getup-bench cross-eval 1"


def path_for(directory: str | Path, version: str) -> Path:
    return Path(directory) / f"cross-eval-{version}.json"


def empty(version: str) -> dict[str, Any]:
    return {"format": FORMAT, "task_version": version, "banks_of": f"{ALL_TASK}-{version}", "rows": {}}


def _problem(path: Path, what: str) -> store.LeaderboardError:
    return store.LeaderboardError(
        f"{path}: {what}; delete it and run `getup-bench leaderboard cross-eval` to measure it again"
    )


SCHEMA_PATH = Path(__file__).with_name("cross_eval.schema.json")


@functools.cache
def schema() -> dict[str, Any]:
    return json.loads(SCHEMA_PATH.read_text())


@functools.cache
def _validator():
    import jsonschema

    return jsonschema.Draft202012Validator(schema())


def problems(data: Any) -> list[str]:
    """Schema problems (``"path: message"``) and counts that cannot be (more successes than episodes)."""
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        return [f"format: not a {FORMAT!r} file"]
    errors = sorted(
        f"{'/'.join(map(str, e.absolute_path)) or '(top level)'}: {e.message[:200]}"
        for e in _validator().iter_errors(data)
    )
    if errors:
        return errors
    return [
        f"rows/{robot}/seeds/{i}/per_robot/{tested}: {c['successes']} successes of {c['episodes']} episodes"
        for robot, row in data["rows"].items()
        for i, s in enumerate(row["seeds"])
        for tested, c in s["per_robot"].items()
        if c["successes"] > c["episodes"]
    ]


def load(directory: str | Path, version: str) -> dict[str, Any]:
    """The cross-evaluation of ``version`` stored in ``directory`` (empty when there is none)."""
    path = path_for(directory, version)
    if not path.exists():
        return empty(version)
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise _problem(path, f"unreadable ({exc})") from None
    errors = problems(data)
    if not errors and data["task_version"] != version:
        errors = [f"task_version: {data['task_version']!r}, expected {version!r}"]
    if errors:
        raise _problem(path, first_problem("invalid", errors))
    return data


def _key(seed_or_policy: dict[str, Any]) -> tuple[int, str]:
    """What identifies a measured seed: its number and its policy file's sha256."""
    return seed_or_policy["seed"], seed_or_policy["sha256"]


def _new_row(entry: dict[str, Any], seeds: list[dict[str, Any]]) -> dict[str, Any]:
    return {"task": entry["task"]["id"], "entry_id": entry["entry_id"], "seeds": seeds}


@dataclass(frozen=True)
class Row:
    """One specialist's per-seed zero-shot rates on every robot (fractions)."""

    robot: str
    entry_id: str
    rates: dict[str, list[float]]

    def mean(self, robot: str) -> float | None:
        r = self.rates.get(robot)
        return float(np.mean(r)) if r else None


def current_rows(data: dict[str, Any], entries: list[dict[str, Any]]) -> dict[str, Row]:
    """The rows measured from the entries the study uses now (:func:`specialists`) with every one
    of their stored seeds; stale or partial rows are left out."""
    rows: dict[str, Row] = {}
    for robot, entry in specialists(entries, data["task_version"]).items():
        row = data["rows"].get(robot)
        if row is None or row.get("entry_id") != entry["entry_id"]:
            continue
        wanted = {_key(p) for p in entry["policies"]}
        seeds = [s for s in row["seeds"] if _key(s) in wanted]
        if {_key(s) for s in seeds} != wanted:
            continue
        tested = sorted({t for s in seeds for t in s["per_robot"]}, key=ROBOTS.index)
        rates = {
            t: [s["per_robot"][t]["successes"] / s["per_robot"][t]["episodes"] for s in seeds] for t in tested
        }
        rows[robot] = Row(robot, entry["entry_id"], rates)
    return rows


def specialists(entries: list[dict[str, Any]], version: str) -> dict[str, dict[str, Any]]:
    """Each robot's best submitted or verified specialist entry of ``version`` with stored policies."""
    chosen = pick(entries, "submitted", version)
    out = {}
    for robot in ROBOTS:
        entry = chosen.get(specialist_task(robot))
        if entry is not None and entry.get("policies"):
            out[robot] = entry
    return out


def measure(
    directory: str | Path,
    version: str,
    *,
    episodes: int | None = None,
    report: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Evaluate every stored seed policy of each specialist that the stored cross-evaluation lacks
    on all robots' evaluation banks; write the file after each seed and return its contents.
    ``episodes`` caps the states per robot (tests); the study uses every state."""
    directory = Path(directory)
    path = path_for(directory, version)
    data = load(directory, version)
    loaded = json.dumps(data, sort_keys=True)
    chosen = specialists(store.all_entries(directory), version)
    for robot, row in list(data["rows"].items()):
        entry = chosen.get(robot)
        if entry is None:
            report(f"{robot}: dropping the row of entry {row['entry_id'][:8]} (no specialist with policies now)")
            del data["rows"][robot]
        elif row["entry_id"] != entry["entry_id"]:  # replaced, e.g. by one with more seeds
            same = {_key(p) for p in entry["policies"]}
            seeds = [s for s in row["seeds"] if _key(s) in same]
            report(
                f"{robot}: entry {row['entry_id'][:8]} is now {entry['entry_id'][:8]}; "
                f"{len(seeds)} of its seed policies are the same and are kept"
            )
            data["rows"][robot] = _new_row(entry, seeds)
    for robot, entry in chosen.items():
        row = data["rows"].setdefault(robot, _new_row(entry, []))
        done = {_key(s) for s in row["seeds"]}
        spec = wiring.get_task_spec(f"{ALL_TASK}-{version}", assets=entry["task"]["assets"])
        for policy in sorted(entry["policies"], key=lambda p: p["seed"]):
            if _key(policy) in done:
                continue
            file = directory / policy["file"]
            try:
                policy_fn = onnx_policy.stored_policy(file, policy["sha256"], spec)
            except onnx_policy.PolicyError as exc:
                raise store.LeaderboardError(f"{file}: {exc}") from None
            measured = wiring.evaluate_policy(policy_fn, spec, robots=list(ROBOTS), episodes=episodes)
            row["seeds"].append({
                "seed": policy["seed"],
                "sha256": policy["sha256"],
                "per_robot": {t: {k: measured[t][k] for k in ("successes", "episodes", "bank_hash")} for t in ROBOTS},
                "measured": now_iso(),
            })  # fmt: skip
            data["versions"] = collect_versions()
            atomic_write_json(path, data)
            cells = " ".join(f"{t} {100 * measured[t]['success_rate']:.0f}" for t in ROBOTS)
            report(f"{robot} seed {policy['seed']} (entry {entry['entry_id'][:8]}): {cells}")
    if not path.exists() or json.dumps(data, sort_keys=True) != loaded:  # a row dropped or rekeyed, nothing new
        atomic_write_json(path, data)
    return data


PLOT = "specialist_cross_eval.png"


def plot(rows: dict[str, Row], version: str) -> bytes:
    """Two heat-maps, measured (task ``version``) and the paper's: rows = the robot a specialist was
    trained on, columns = the robot it is evaluated on; the diagonal (its own robot) boxed."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    from getup_bench._io import figure_png
    from getup_bench.leaderboard.naming import token
    from getup_bench.leaderboard.paper import PAPER_CROSS_EVAL

    n = len(ROBOTS)
    measured = np.array([[100 * (rows[a].mean(b) if a in rows and rows[a].mean(b) is not None else np.nan)
                          for b in ROBOTS] for a in ROBOTS])  # fmt: skip
    reported = np.array([PAPER_CROSS_EVAL[a] for a in ROBOTS], dtype=float)
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.6))
    cmap = plt.get_cmap("viridis").with_extremes(bad="#dddddd")
    labels = [token(r) for r in ROBOTS]
    for ax, m, title in (
        (axes[0], measured, f"measured, task {version}"),
        (axes[1], reported, "paper, task v1"),
    ):
        im = ax.imshow(np.ma.masked_invalid(m), cmap=cmap, vmin=0, vmax=100)
        for i in range(n):
            for j in range(n):
                text, colour = (
                    ("n/a", "#666666")
                    if np.isnan(m[i, j])
                    else (f"{m[i, j]:.0f}", "white" if m[i, j] < 60 else "black")
                )
                ax.text(j, i, text, ha="center", va="center", fontsize=9, color=colour)
            ax.add_patch(Rectangle((i - 0.5, i - 0.5), 1, 1, fill=False, edgecolor="red", linewidth=2.5))
        ax.set_xticks(range(n), labels, rotation=30, ha="right")
        ax.set_yticks(range(n), labels)
        ax.set_xlabel("evaluated on")
        ax.set_title(title, fontsize=10)
    axes[0].set_ylabel("specialist trained on")
    fig.colorbar(im, ax=axes, fraction=0.025, pad=0.02, label="success % (mean over seeds)")
    fig.suptitle("Specialists on every robot: zero-shot success % (red box = its own robot)", fontsize=11)
    data = figure_png(fig)
    plt.close(fig)
    return data

"""Read finished runs from the sweep folder and merge each task+agent+preset into one result."""

from __future__ import annotations

import json
from collections import defaultdict
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from getup_bench.results import ResultError, finalize, load_result, new_result, seed_record, write_result
from getup_bench.sweep.spec import RunKey


def _load_json(path: Path) -> dict[str, Any]:
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ResultError(f"{path}: not valid JSON ({exc.msg}, line {exc.lineno}); truncated?") from None
    if not isinstance(obj, dict):
        raise ResultError(f"{path}: expected a JSON object")
    return obj


def read_eval(key: RunKey, out_dir: str | Path) -> dict[str, Any]:
    """The validated single-seed result in ``key``'s eval.json (a plain seed record is wrapped)."""
    path = key.eval_path(out_dir)
    obj = _load_json(path)
    if "seeds" in obj:
        res = load_result(path)
    elif "per_robot" in obj:
        res = new_result(key.task, agent=key.agent, preset=key.preset, banks={}, git_commit=None)
        res["seeds"].append(seed_record(key.seed, obj["per_robot"], env_steps=obj.get("env_steps"),
                                        wall_time_s=obj.get("wall_time_s"), policy_path=obj.get("policy_path")))  # fmt: skip
        finalize(res)
    else:
        raise ResultError(f"{path}: neither a result (seeds) nor a seed record (per_robot)")
    ids = {s["seed"] for s in res["seeds"]}
    if res["task"]["id"].split(":")[-1] != key.task.split(":")[-1] or ids != {key.seed}:
        raise ResultError(f"{path}: holds task {res['task']['id']} seeds {sorted(ids)}, expected {key.label}")
    return res


def read_seed_eval(key: RunKey, out_dir: str | Path) -> dict[str, Any]:
    """The seed record of a finished run (raises ``OSError``/``ResultError`` if not finished)."""
    return read_eval(key, out_dir)["seeds"][0]


def is_finished(key: RunKey, out_dir: str | Path) -> bool:
    try:
        read_eval(key, out_dir)
    except (OSError, ValueError):
        return False
    return True


def merge_seeds(results: list[dict[str, Any]]) -> dict[str, Any]:
    """One result holding the seeds of several single-seed results of one task+agent+preset."""
    results = sorted(results, key=lambda r: r["seeds"][0]["seed"])
    base = {k: v for k, v in results[0].items() if k not in ("seeds", "summary")}
    for r in results[1:]:
        for field in ("task", "agent"):
            if r[field] != base[field]:
                raise ResultError(
                    f"seed {r['seeds'][0]['seed']} of {base['task']['id']} has another {field} block than "
                    f"seed {results[0]['seeds'][0]['seed']}: {r[field]} vs {base[field]}"
                )
    merged = base | {"seeds": [s for r in results for s in r["seeds"]], "summary": {}}
    merged["banks"] = {k: v for r in results for k, v in r["banks"].items()}
    return finalize(merged)


def merge_groups(keys: Iterable[RunKey], out_dir: str | Path) -> dict[tuple[str, str, str], Path]:
    """Write ``<task>/<agent>-<preset>/result.json`` from the finished seeds of each group."""
    groups: dict[tuple[str, str, str], list[RunKey]] = defaultdict(list)
    for k in keys:
        groups[k.group].append(k)
    written = {}
    for group, ks in sorted(groups.items()):
        results = [read_eval(k, out_dir) for k in sorted(ks)]
        if results:
            written[group] = write_result(ks[0].group_dir(out_dir) / "result.json", merge_seeds(results))
    return written

"""``getup-bench leaderboard migrate``: rewrite schema-1 boards in the schema-2 format.

Schema 2 changes what is derived, not what was measured: entry ids leave out volatile fields
(``created``, ``extra``), one policy becomes a per-seed list, a verification record lists seeds,
``verified`` needs every seed's policy reproduced (an entry verified on one of its seeds becomes
``submitted`` with that seed's record kept), and standing and rank follow the ranking rules.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from getup_bench._io import atomic_write_bytes, atomic_write_json
from getup_bench.leaderboard import store
from getup_bench.leaderboard.verify import TOLERANCE
from getup_bench.results.core import first_problem


def migrate_entry(old: dict[str, Any], directory: Path) -> tuple[dict[str, Any], list[tuple[Path, Path]]]:
    """The schema-2 entry of a schema-1 entry, and the policy files to rename (old, new)."""
    entry = {k: v for k, v in old.items() if k not in ("policy", "verification")}
    if entry["task"]["semantics"] == "uhg-upstream":  # the paper's rows: its task is v1
        from getup_bench.leaderboard.naming import base_id
        from getup_bench.leaderboard.paper import NOTE, PAPER_VERSION

        task = dict(entry["task"], id=f"{base_id(entry['task']['id'])}-{PAPER_VERSION}", semantics=PAPER_VERSION)
        entry["task"] = task
        entry["reported"] = dict(entry["reported"], note=NOTE)
        entry["reported"]["source"] = entry["reported"]["source"].replace("shared/reference/", "")
    eid = store.entry_id(entry)
    entry["entry_id"] = eid
    renames, policies = [], []
    if "policy" in old:
        p = old["policy"]
        seed = p["seed"] if p["seed"] is not None else old["seeds"][0]["seed"]
        new = store.policy_file(eid, seed)
        policies.append({"file": new, "sha256": p["sha256"], "bytes": p["bytes"], "seed": seed})
        renames.append((directory / p["file"], directory / new))
        if "verification" in old:
            v = old["verification"]
            entry["verification"] = {
                "passed": v["passed"],
                "at": v["at"],
                "versions": v.get("versions", {}),
                "tolerance": TOLERANCE,
                "seeds": [{"seed": seed, "ok": v["passed"], "per_robot": v["per_robot"]}],
            }
    entry["policies"] = policies
    entry["score"] = store.compute_score(entry)
    if entry["status"] == "verified" and store.verification_gaps(entry):
        entry["status"] = "submitted"
    entry["standing"] = store.standing(entry)
    entry["rank"] = None
    return entry, renames


def migrate(directory: str | os.PathLike) -> dict[str, int]:
    """Migrate every schema-1 board in ``directory``; returns ``{family: entries migrated}``."""
    directory = Path(directory)
    counts: dict[str, int] = {}
    with store.locked(directory):
        staged = []
        for family in store.FAMILY_FILES:
            path = store.board_path(directory, family)
            if not path.exists():
                continue
            board = json.loads(path.read_text())
            if board.get("schema_version") != 1:
                continue
            renames: list[tuple[Path, Path]] = []
            entries = []
            for old in board["entries"]:
                entry, moved = migrate_entry(old, directory)
                entries.append(entry)
                renames += moved
            new = store.rerank({"schema_version": store.SCHEMA_VERSION, "family": family, "entries": entries})
            errors = store.board_errors(new)
            if errors:
                raise store.LeaderboardError(first_problem(f"{path}: migrated board is invalid", errors))
            staged.append((family, new, renames))
        # every board checked before anything is written
        for family, board, renames in staged:
            for src, dst in renames:
                if src.exists():
                    atomic_write_bytes(dst, src.read_bytes())
            atomic_write_json(store.board_path(directory, family), board)
            for src, dst in renames:
                if src != dst:
                    src.unlink(missing_ok=True)
            counts[family] = len(board["entries"])
    return counts

"""The policy zoo: the ONNX policies stored with measured leaderboard entries, addressable by name.

``zoo:<entry>`` names an entry by its id (or a unique prefix of at least 6 hex digits) and means
its best stored seed on the ranked robots; ``zoo:<entry>:s<seed>`` names one seed.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from getup_bench.leaderboard import store, tables

_REF = re.compile(r"^zoo:([0-9a-fA-F]{6,16})(?::s([0-9]+))?$")


@dataclass
class ZooPolicy:
    entry: dict[str, Any]
    seed: int
    path: Path
    success: float  # the seed's mean success rate on the entry's ranked robots


def _seed_success(entry: dict[str, Any], seed: int) -> float:
    robots = entry["score"]["robots"]
    rec = next(s for s in entry["seeds"] if s["seed"] == seed)
    rates = [rec["per_robot"][r]["success_rate"] for r in robots if r in rec["per_robot"]]
    return sum(rates) / len(rates) if rates else 0.0


def policies(entry: dict[str, Any], directory: Path) -> list[ZooPolicy]:
    return [
        ZooPolicy(entry, p["seed"], directory / p["file"], _seed_success(entry, p["seed"]))
        for p in entry.get("policies", [])
    ]


def best(stored: list[ZooPolicy]) -> ZooPolicy:
    """The stored seed with the highest success (the lowest seed among equals)."""
    return max(stored, key=lambda z: (z.success, -z.seed))


def resolve(ref: str, directory: str | os.PathLike | None = None) -> ZooPolicy:
    """The zoo policy ``ref`` names (``zoo:<entry>[:s<seed>]``); LeaderboardError if there is none."""
    m = _REF.match(ref.strip())
    if not m:
        raise store.LeaderboardError(f"{ref!r}: a zoo policy is zoo:<entry id>[:s<seed>], e.g. zoo:4a4dcc81:s0")
    directory = Path(directory or store.default_dir())
    _, entry = store.find_entry(directory, m.group(1))
    stored = policies(entry, directory)
    if not stored:
        raise store.LeaderboardError(f"entry {entry['entry_id']} stores no policy; `getup-bench zoo` lists those that do")
    if m.group(2) is None:
        chosen = best(stored)
    else:
        seed = int(m.group(2))
        chosen = next((z for z in stored if z.seed == seed), None)
        if chosen is None:
            have = ", ".join(f"s{z.seed}" for z in stored)
            raise store.LeaderboardError(f"entry {entry['entry_id']} has no stored policy for seed {seed} (has {have})")
    if not chosen.path.is_file():
        raise store.LeaderboardError(f"{chosen.path}: the policy file of entry {entry['entry_id']} is missing")
    return chosen


HEADER = ("policy", "task", "agent", "budget", "entry mean %", "stored seeds", "best seed %", "standing")


def rows(directory: str | os.PathLike | None = None) -> list[tuple[str, ...]]:
    """One row (:data:`HEADER`) per measured entry that stores policies."""
    directory = Path(directory or store.default_dir())
    out = []
    for e in sorted(store.all_entries(directory), key=lambda e: (e["task"]["id"], store.preference(e))):
        stored = policies(e, directory)
        if not stored:
            continue
        top = best(stored)
        out.append((
            f"zoo:{e['entry_id'][:8]}", e["task"]["id"], tables.agent_label(e), tables.budget(e),
            tables._pct(e["score"]["mean"]), ", ".join(f"s{z.seed}" for z in stored),
            f"s{top.seed}: {100 * top.success:.0f}", tables.standing_text(e),
        ))  # fmt: skip
    return out

"""Ranked leaderboard tables (text, markdown, json) with p-values against the specialist."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from typing import Any

from getup_bench.eval.stats import welch
from getup_bench.leaderboard import store
from getup_bench.leaderboard.naming import specialist_task, token, version_of
from getup_bench.results import seed_rates


@dataclass
class Row:
    """One ranked row of a task's table (rates are fractions)."""

    task: str
    rank: int | None  # None: provisional or reported (see ``standing``)
    entry_id: str
    status: str
    standing: str  # "ranked", "provisional (reasons)" or "reported"
    budget: str
    submitter: str
    agent: str
    metric: str
    robots: list[str]
    mean: float | None
    ci95: list[float] | None
    n_seeds: int
    all_robots_mean: float | None
    p_vs_specialist: float | None
    specialist_entry: str | None


def specialist_reference(entry: dict[str, Any], robot: str, specialists: list[dict[str, Any]]) -> dict | None:
    """Top-ranked specialist entry for ``robot`` with the same semantics and assets as ``entry``."""
    tid = specialist_task(robot, version_of(entry["task"]["id"]))
    same = [
        s for s in specialists
        if s["task"]["id"] == tid
        and s["task"]["semantics"] == entry["task"]["semantics"]
        and s["task"]["assets"] == entry["task"]["assets"]
        and s["entry_id"] != entry["entry_id"]
    ]  # fmt: skip
    return min(same, key=store.preference) if same else None


def p_vs_specialist(entry: dict[str, Any], robot: str, specialists: list[dict[str, Any]]) -> tuple:
    """``(p, specialist entry id)`` of Welch's test of ``entry`` on ``robot`` vs its specialist."""
    ref = specialist_reference(entry, robot, specialists)
    if ref is None or robot not in ref["summary"] or robot not in entry["summary"]:
        return None, None
    return welch(seed_rates(entry, robot), seed_rates(ref, robot)).p, ref["entry_id"]


def rows_for(entries: list[dict[str, Any]], specialists: list[dict[str, Any]]) -> list[Row]:
    rows = []
    for e in entries:
        sc = e["score"]
        p, ref = (None, None)
        if e["task"]["family"] != "specialist" and len(sc["robots"]) == 1:
            p, ref = p_vs_specialist(e, sc["robots"][0], specialists)
        means = [v["mean"] for v in e["summary"].values()]
        rows.append(Row(
            task=e["task"]["id"], rank=e["rank"], entry_id=e["entry_id"], status=e["status"],
            standing=standing_text(e), budget=budget(e),
            submitter=e["submitter"]["name"],
            agent=agent_label(e),
            metric=sc["metric"], robots=sc["robots"], mean=sc["mean"], ci95=sc["ci95"], n_seeds=sc["n_seeds"],
            all_robots_mean=sum(means) / len(means) if len(means) > 1 else None,
            p_vs_specialist=p, specialist_entry=ref,
        ))  # fmt: skip
    return rows


def agent_label(e: dict[str, Any]) -> str:
    return e["agent"]["name"] + (f" ({e['agent']['preset']})" if e["agent"]["preset"] else "")


def standing_text(e: dict[str, Any]) -> str:
    k = store.kind(e)
    return k if k != "provisional" else "provisional: " + "; ".join(e["standing"]["reasons"])


def _steps(n: float) -> str:
    return f"{n / 1e6:.3g}M" if n >= 1e6 else f"{n / 1e3:.3g}k" if n >= 1e3 else f"{n:.0f}"


def budget(e: dict[str, Any]) -> str:
    """Training budget per seed: median env steps and wall time, and the hardware it ran on."""
    steps = sorted(s["env_steps"] for s in e["seeds"] if s["env_steps"])
    wall = sorted(s["wall_time_s"] for s in e["seeds"] if s["wall_time_s"])
    parts = []
    if steps:
        parts.append(f"{_steps(steps[len(steps) // 2])} steps")
    if wall and steps:  # evaluation-only results record no training budget
        parts.append(f"{wall[len(wall) // 2] / 60:.0f} min/seed")
    if e["status"] != "reported":
        cpu = (e["versions"].get("cpu") or "").split(" (")[0]
        device = e.get("device") or "cpu"
        parts.append(device if device != "cpu" or not cpu else f"cpu: {cpu}")
    return ", ".join(parts) or "—"


def select(directory, target: str | None = None) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """(entries matching a task id / family / nothing, all specialist entries)."""
    boards = store.load_all(directory)
    entries = [e for b in boards.values() for e in b["entries"]]
    if target:
        fam = {"scaling": "scale"}.get(target, target)
        if fam in store.FAMILY_FILES:
            entries = [e for e in entries if e["task"]["family"] == fam]
        else:
            entries = [e for e in entries if e["task"]["id"] == target]
            if not entries:
                raise store.LeaderboardError(f"no leaderboard entries for {target!r} (a task id or family)")
    return entries, boards["specialist"]["entries"]


def _pct(v: float | None) -> str:
    return "—" if v is None else f"{100 * v:.1f}"


def _ci(ci: list[float] | None) -> str:
    return "—" if ci is None else f"{100 * ci[0]:.1f}–{100 * ci[1]:.1f}"


def _p(p: float | None) -> str:
    if p is None:
        return "—"
    return f"{p:.2g}" + ("*" if p < 0.05 else "")


HEADER = ["task", "#", "entry", "status", "submitter", "agent", "ranked on", "mean %", "95% CI", "seeds",
          "all robots %", "p vs specialist", "budget", "standing"]  # fmt: skip


def _cells(r: Row) -> list[str]:
    on = f"{r.metric}: {', '.join(token(x) for x in r.robots)}" if len(r.robots) <= 2 else r.metric
    rank = str(r.rank) if r.rank is not None else "—"
    return [r.task, rank, r.entry_id[:8], r.status, r.submitter, r.agent, on, _pct(r.mean), _ci(r.ci95),
            str(r.n_seeds), _pct(r.all_robots_mean), _p(r.p_vs_specialist), r.budget, r.standing]  # fmt: skip


def markdown_table(header: list[str], rows: list[list[str]]) -> list[str]:
    """The lines of a markdown table (``|`` in cells escaped)."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in rows]


def format_rows(rows: list[Row], fmt: str = "text") -> str:
    """Render rows as an aligned text table, a markdown table, or JSON."""
    if fmt == "json":
        return json.dumps([asdict(r) for r in rows], indent=2)
    cells = [_cells(r) for r in rows]
    if fmt == "markdown":
        return "\n".join(markdown_table(HEADER, cells))
    if fmt != "text":
        raise ValueError(f"unknown format {fmt!r}")
    widths = [max(len(h), *(len(c[i]) for c in cells)) if cells else len(h) for i, h in enumerate(HEADER)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(HEADER, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)) for row in cells]
    return "\n".join(lines)


def sections(entries: list[dict[str, Any]]) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """(measured entries: ranked then provisional, reported rows): never one ranking."""
    return [e for e in entries if store.kind(e) != "reported"], [e for e in entries if store.kind(e) == "reported"]


def table(directory, target: str | None = None, fmt: str = "text") -> str:
    entries, specialists = select(directory, target)
    if not entries:
        return "[]" if fmt == "json" else "(no entries)"
    if fmt == "json":
        return format_rows(rows_for(entries, specialists), fmt)
    measured, reported = sections(entries)
    out = []
    if measured:
        out += ["Measured (ranked, then provisional):", format_rows(rows_for(measured, specialists), fmt)]
    if reported:
        out += [("\n" if out else "") + "Reported (publications; not ranked against measured entries):",
                format_rows(rows_for(reported, specialists), fmt)]  # fmt: skip
    return "\n".join(out)

"""The sweep report ``DIR/report.md``: progress, failures, results vs the paper, plots."""

from __future__ import annotations

import datetime as _dt
from collections import defaultdict
from pathlib import Path
from typing import Any

from getup_bench._io import atomic_write_bytes, atomic_write_text
from getup_bench.results import ResultError, load_result
from getup_bench.results.compare import compare_results
from getup_bench.sweep.manifest import Manifest, format_duration
from getup_bench.sweep.spec import RunKey


def reported_rows() -> tuple[dict[str, dict[str, Any]], str]:
    """The paper's rows keyed by task id without its version (the paper's task is v1; a sweep of
    another version is compared with it by family and robot), from the leaderboards' reported
    entries; ``({}, why)`` when there are none."""
    try:
        from getup_bench.leaderboard import paper, store
        from getup_bench.leaderboard.naming import base_id
    except ImportError as exc:
        return {}, f"leaderboard package unavailable ({exc})"
    try:
        entries = store.all_entries(store.default_dir())
    except (OSError, ValueError) as exc:
        return {}, f"leaderboards unreadable ({exc})"
    rows = {base_id(e["task"]["id"]): e for e in entries if e["submitter"]["name"] == paper.SUBMITTER["name"]}
    if not rows:
        return {}, f"no reported paper entries in {store.default_dir()}"
    return rows, f"the paper's reported entries in {store.default_dir()}"


def _base(task_id: str) -> str:
    from getup_bench.leaderboard.naming import base_id

    return base_id(task_id)


def _primary(task: dict[str, Any]) -> list[str]:
    """The robots a task is ranked on (the leaderboard's rule)."""
    try:
        from getup_bench.leaderboard.store import primary_robots
    except ImportError:
        return list(task["zero_shot_robots"] or task["eval_robots"])
    return primary_robots(task)[1]


def _pct(v: float | None) -> str:
    return "—" if v is None else f"{100 * v:.1f}"


def _ci(ci: list[float] | None) -> str:
    return "—" if not ci else f"[{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]"


def _results_table(
    results: dict[tuple[str, str, str], dict[str, Any]], paper: dict[str, dict[str, Any]]
) -> list[str]:
    lines = [
        "| task | agent | seeds | robot | success % | 95% CI | paper % | paper 95% CI | Δ pp | Welch p |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (task, agent, preset), res in sorted(results.items()):
        ref = paper.get(_base(task))
        cmp = {}
        if ref is not None:
            try:
                cmp = {r.robot: r for r in compare_results(res, ref).robots}
            except ResultError:
                cmp = {}
        for robot in _primary(res["task"]):
            row = res["summary"].get(robot)
            if row is None:
                continue
            c = cmp.get(robot)
            pref = ref["summary"].get(robot) if ref is not None else None
            zs = " (zero-shot)" if row["zero_shot"] else ""
            lines.append(
                f"| {task} | {agent}-{preset} | {row['n_seeds']} | {robot}{zs} | {_pct(row['mean'])} | "
                f"{_ci(row['ci95'])} | {_pct(pref['mean']) if pref else '—'} | {_ci(pref['ci95']) if pref else '—'} | "
                f"{f'{100 * c.diff:+.1f}' if c else '—'} | {f'{c.p:.3g}' if c and c.p is not None else '—'} |"
            )
    return lines


Results = dict[tuple[str, str, str], dict[str, Any]]


def _by_agent(
    results: Results, bases: dict[tuple[str, str, str], str] | None = None
) -> dict[str, dict[str, dict[str, Any]]]:
    """``{"<agent>-<preset>": {task: result}}``. Runs whose preset was changed by a ``set`` table
    join the group of the preset they changed (``bases``: group -> that preset), so a study whose
    schedule grows with k draws one scaling curve; a task the group holds already keeps its label."""
    by_agent: dict[str, dict[str, dict[str, Any]]] = defaultdict(dict)
    for (task, agent, preset), res in sorted(results.items()):
        name = f"{agent}-{(bases or {}).get((task, agent, preset), preset)}"
        by_agent[name if task not in by_agent.get(name, {}) else f"{agent}-{preset}"][task] = res
    return by_agent


def _trends(results: Results, paper: dict[str, Any], bases: dict[tuple[str, str, str], str]) -> list[str]:
    """The scaling trend (slope per added morphology, CI, p) of each agent's and the paper's k1..k6 runs."""
    try:
        from getup_bench.leaderboard.naming import SCALING_TARGETS, scale_specialist, specialist_task, token
        from getup_bench.leaderboard.render import scale_points, trend_table
    except ImportError as exc:
        return [f"_Trend skipped: {exc}._"]
    by_agent = _by_agent(results, bases)
    lines = []
    for label, chosen in sorted(by_agent.items()):
        rows = trend_table(chosen)
        if rows:
            lines += [f"{label}:", "", *rows, ""]
        for target in SCALING_TARGETS:
            points = scale_points(chosen, target)
            if points and 1 not in points and (robot := scale_specialist(target, "k1")):
                lines += [
                    f"{label}, {token(target)}: k = 1 is not in this folder. It trains as the "
                    f"`{specialist_task(robot)}` specialist does; its seeds on {token(target)} are measured by "
                    "`getup-bench leaderboard cross-eval` and stand in on the leaderboard's curve.",
                    "",
                ]
    paper_rows = trend_table(paper) if lines and paper else []
    if paper_rows:
        lines += ["paper (reported):", "", *paper_rows, ""]
    return lines


def _plots(
    out_dir: Path, results: Results, paper: dict[str, Any], bases: dict[tuple[str, str, str], str]
) -> list[str]:
    """LOO heat-map, scaling curves, specialist vs shared (the leaderboard's plot functions)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        from getup_bench.leaderboard.render import plot_loo, plot_scaling, plot_shared
    except ImportError as exc:
        return [f"_Plots skipped: {exc}._"]
    by_agent = _by_agent(results, bases)
    lines = []
    for fam, fn, name, needs in (
        ("loo", plot_loo, "loo_heatmap.png", "GetUp-LOO-"),
        ("scale", plot_scaling, "scaling.png", "GetUp-Scale-"),
        ("shared", plot_shared, "specialist_vs_shared.png", ("GetUp-LOO-Wolfgang", "GetUp-All-")),
    ):
        shown = [
            (label, chosen)
            for label, chosen in sorted(by_agent.items())
            if any(t.startswith(needs) for t in chosen)
        ]
        if shown and paper:
            shown.append(("paper", paper))
        for label, chosen in shown:
            path = out_dir / "plots" / label / name
            atomic_write_bytes(path, fn(chosen, "Paper (reported)" if chosen is paper else f"Sweep: {label}"))
            lines.append(f"![{fam}: {label}]({path.relative_to(out_dir)})")
    return lines


def _training_plot(out_dir: Path, groups: set[tuple[str, str, str]]) -> list[str]:
    """The finished seeds' selection checks over training (:mod:`getup_bench.sweep.curves`)."""
    try:
        from getup_bench.sweep.curves import write_selection_checks

        path = out_dir / "plots" / "selection_checks.png"
        drawn = write_selection_checks(out_dir, groups, path, "Training: the selection checks of each finished seed")
    except ImportError as exc:
        return [f"_Training plot skipped: {exc}._"]
    return [f"![training: selection checks]({path.relative_to(out_dir)})"] if drawn else []


def write_report(m: Manifest, keys: set[RunKey] | None = None) -> Path:
    """Write ``report.md`` (and ``plots/``) for the runs of the sweep in ``m.out_dir``."""
    recs = m.select(keys)
    c = {s: sum(r.state == s for r in recs) for s in ("done", "running", "failed", "pending")}
    durations = [t for r in recs if r.state == "done" and (t := m.run_time(r)) is not None]
    groups = sorted({r.key.group for r in recs if r.state == "done"})
    bases = {r.key.group: r.run.base_preset for r in recs if r.run.base_preset}
    results = {}
    for task, agent, preset in groups:
        path = m.out_dir / task / f"{agent}-{preset}" / "result.json"
        if path.exists():
            results[(task, agent, preset)] = load_result(path)
    paper, source = reported_rows()
    now = _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat()
    lines = [
        f"# Sweep report: {m.name}",
        "",
        f"Generated {now} by `getup-bench sweep`. Folder: `{m.out_dir}`.",
        "",
        f"- runs: {len(recs)} ({c['done']} done, {c['failed']} failed, {c['pending']} pending, {c['running']} running)",
        f"- run time: {format_duration(sum(durations))} in total, "
        f"{format_duration(sum(durations) / len(durations) if durations else None)} per run on average",
        f"- engine: {m.meta.get('engine', '?')}, workers: {m.meta.get('workers', '?')}",
        f"- paper rows: {source}",
        "",
    ]
    if c["failed"]:
        lines += ["## Failed runs", "", "| run | attempts | last error (tail) |", "|---|---|---|"]
        for r in recs:
            if r.state == "failed":
                err = (r.error or "").strip().splitlines()
                tail = " ⏎ ".join(err[-3:]).replace("|", "\\|")[:300]
                lines.append(f"| {r.key.label} | {r.attempts} | {tail} |")
        lines += ["", "Logs: `logs/<task>/<agent>-<preset>/seed-<k>.log`.", ""]
    lines += ["## Results", ""]
    if results:
        lines += [
            "Per task and agent, on the task's ranking robot(s) (specialist: its robot; LOO: the held-out, "
            "zero-shot robot; scaling: the zero-shot target), against the paper's reported row. Δ and Welch's "
            "p compare this sweep's per-seed rates with the paper's. The paper ran on the upstream environment, "
            "so the difference mixes method and environment.",
            "",
            *_results_table(results, paper),
            "",
            "Merged results (one per task and agent, for `getup-bench submit`): "
            "`<task>/<agent>-<preset>/result.json`.",
            "",
        ]
        trends = _trends(results, paper, bases)
        if trends:
            lines += [
                "## Scaling trend",
                "",
                "Least-squares slope of the per-seed zero-shot rates against the number of training "
                "morphologies k; 95 % CI: t-interval of the slope; p: one-sided t-test of slope > 0.",
                "",
                *trends,
            ]
        plots = _plots(m.out_dir, results, paper, bases) + _training_plot(m.out_dir, set(results))
        if plots:
            lines += ["## Plots", "", *[p + "\n" for p in plots]]
    else:
        lines += ["No run has finished yet.", ""]
    return atomic_write_text(m.out_dir / "report.md", "\n".join(lines).rstrip() + "\n")

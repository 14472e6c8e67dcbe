"""Rendered views: ``README.md`` tables and matplotlib plots (LOO heat-map, scaling, specialist vs shared)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from getup_bench._io import atomic_write_bytes, atomic_write_text, figure_png
from getup_bench.eval.stats import Trend, summarize, trend, welch
from getup_bench.leaderboard import store, tables
from getup_bench.leaderboard.naming import (
    ALL_TASK,
    ROBOTS,
    SCALING_KEYS,
    SCALING_TARGETS,
    SHARED_TASK,
    base_id,
    loo_task,
    scale_specialist,
    scale_task,
    specialist_task,
    token,
    version_of,
)
from getup_bench.results import result_schema, seed_rates

PLOTS = {"loo": "loo_heatmap.png", "scaling": "scaling.png", "shared": "specialist_vs_shared.png"}
SOURCES = ("reported", "submitted", "verified", "any")


def pick(entries: list[dict[str, Any]], source: str = "reported", version: str = "v1") -> dict[str, dict[str, Any]]:
    """One entry per task of task version ``version`` (keyed by the id without its version): the
    best one whose status matches ``source``."""
    if source not in SOURCES:
        raise ValueError(f"source must be one of {SOURCES}")
    out: dict[str, dict[str, Any]] = {}
    for e in sorted(entries, key=store.preference):
        if version_of(e["task"]["id"]) != version:
            continue
        if source in ("any", e["status"]) or (source == "submitted" and e["status"] == "verified"):
            out.setdefault(base_id(e["task"]["id"]), e)
    return out


def _by_base(chosen: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """``chosen`` keyed by task ids without their version (what the plots look up)."""
    return {base_id(k): v for k, v in chosen.items()}


def _stat(entry: dict[str, Any] | None, robot: str) -> tuple[float, float, float]:
    if entry is None or robot not in entry["summary"]:
        return (np.nan, np.nan, np.nan)
    row = entry["summary"][robot]
    lo, hi = row["ci95"] if row["ci95"] else (row["mean"], row["mean"])
    return 100 * row["mean"], 100 * lo, 100 * hi


def _p(entry: dict[str, Any] | None, ref: dict[str, Any] | None, robot: str) -> float | None:
    if entry is None or ref is None or robot not in entry["summary"] or robot not in ref["summary"]:
        return None
    return welch(seed_rates(entry, robot), seed_rates(ref, robot)).p


def plot_loo(chosen: dict[str, dict[str, Any]], title: str) -> bytes:
    """Rows = held-out robot, columns = evaluated robot; diagonal (zero-shot) boxed; † p<0.05 vs specialist."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    chosen = _by_base(chosen)
    n = len(ROBOTS)
    m = np.full((n, n), np.nan)
    fig, ax = plt.subplots(figsize=(7.6, 6.4))
    for i, held in enumerate(ROBOTS):
        for j, robot in enumerate(ROBOTS):
            m[i, j] = _stat(chosen.get(loo_task(held)), robot)[0]
    cmap = plt.get_cmap("viridis").with_extremes(bad="#dddddd")
    im = ax.imshow(np.ma.masked_invalid(m), cmap=cmap, vmin=0, vmax=100)
    for i, held in enumerate(ROBOTS):
        entry = chosen.get(loo_task(held))
        for j, robot in enumerate(ROBOTS):
            if np.isnan(m[i, j]):
                ax.text(j, i, "n/a", ha="center", va="center", fontsize=8, color="#666666")
                continue
            p = _p(entry, chosen.get(specialist_task(robot)), robot)
            mark = "†" if p is not None and p < 0.05 else ""
            ax.text(j, i, f"{m[i, j]:.1f}{mark}", ha="center", va="center", fontsize=9,
                    color="white" if m[i, j] < 60 else "black")  # fmt: skip
        ax.add_patch(Rectangle((i - 0.5, i - 0.5), 1, 1, fill=False, edgecolor="red", linewidth=2.5))
    labels = [token(r) for r in ROBOTS]
    ax.set_xticks(range(n), labels, rotation=30, ha="right")
    ax.set_yticks(range(n), labels)
    ax.set_xlabel("evaluated on")
    ax.set_ylabel("held out of training")
    ax.set_title(
        f"{title}\nLeave-one-out success % (red box = zero-shot; † Welch p<0.05 vs specialist)", fontsize=10
    )
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label="success %")
    data = figure_png(fig)
    plt.close(fig)
    return data


def scale_entry(chosen: dict[str, dict[str, Any]], target: str, key: str) -> dict[str, Any] | None:
    """``target``'s scaling entry at ``key`` (``chosen`` keyed by base ids). At k = 6 the training
    set is every other robot, the LOO task's: its entry stands in where the scaling task has none."""
    entry = chosen.get(scale_task(target, key))
    if entry is None and key == SCALING_KEYS[-1]:
        entry = chosen.get(loo_task(target))
    return entry


@dataclass(frozen=True)
class ScalePoint:
    """The per-seed zero-shot rates (fractions) on a scaling target at one k, and their source:
    the scaling task's entry, at k = 6 the LOO task's, at k = 1 the cross-evaluation of the
    specialist of the one training robot (the same training task, so the same runs)."""

    k: int
    source: str  # the task id, without version, whose policies the rates are of
    rates: tuple[float, ...]
    entry: dict[str, Any] | None  # None: measured by the specialists' cross-evaluation
    train_robots: tuple[str, ...]  # the robots the source's policies were trained on

    def stat(self, target: str) -> tuple[float, float, float]:
        """Mean and 95 % CI in percent: the entry's summary, else the same summary of the rates."""
        if self.entry is not None:
            return _stat(self.entry, target)
        s = summarize(self.rates)
        lo, hi = s.ci95 if s.ci95 else (s.mean, s.mean)
        return 100 * s.mean, 100 * lo, 100 * hi


def scale_points(
    chosen: dict[str, dict[str, Any]], target: str, cross: dict[str, Any] | None = None
) -> dict[int, ScalePoint]:
    """``target``'s scaling curve by k: :func:`scale_entry`'s entries, and where k = 1 has none,
    the rates on ``target`` of its training robot's specialist in ``cross`` (the cross-evaluation
    rows, keyed by the robot trained on)."""
    chosen = _by_base(chosen)
    points = {}
    for k, key in enumerate(SCALING_KEYS, start=1):
        entry = scale_entry(chosen, target, key)
        rates = seed_rates(entry, target) if entry is not None else []
        if rates:
            task = entry["task"]
            points[k] = ScalePoint(k, base_id(task["id"]), tuple(rates), entry, tuple(task["train_robots"]))
            continue
        robot = scale_specialist(target, key)
        row = (cross or {}).get(robot) if robot else None
        if row is not None and row.rates.get(target):
            points[k] = ScalePoint(k, specialist_task(robot), tuple(row.rates[target]), None, (robot,))
    return points


def scaling_trend(
    chosen: dict[str, dict[str, Any]], target: str, cross: dict[str, Any] | None = None
) -> Trend | None:
    """The trend of zero-shot success on ``target`` (pp per added training morphology) over the
    points of :func:`scale_points` (per-seed rates; None below two k)."""
    points = scale_points(chosen, target, cross)
    values = {k: [100.0 * r for r in p.rates] for k, p in points.items()}
    return trend(values) if len(values) >= 2 else None


def trend_text(t: Trend) -> str:
    """``+16.6 pp per morphology [13.2, 20.7], p = 3e-06`` (the CI and p where defined)."""
    ci = f" [{t.ci95[0]:+.1f}, {t.ci95[1]:+.1f}]" if t.ci95 else ""
    p = f", p = {t.p:.2g}" if t.p is not None else ""
    return f"{t.slope:+.1f} pp per morphology{ci}{p}"


def trend_table(chosen: dict[str, dict[str, Any]], cross: dict[str, Any] | None = None) -> list[str]:
    """Markdown rows: the scaling trend of each target with at least two k."""
    rows = []
    for target in SCALING_TARGETS:
        t = scaling_trend(chosen, target, cross)
        if t is None:
            continue
        ci = f"[{t.ci95[0]:+.1f}, {t.ci95[1]:+.1f}]" if t.ci95 else "—"
        p = f"{t.p:.2g}" if t.p is not None else "—"
        ks = ", ".join(str(k) for k in t.ks)
        rows.append(f"| {token(target)} | {ks} | {t.n_seeds} | {t.slope:+.1f} | {ci} | {p} |")
    if not rows:
        return []
    return [
        "| zero-shot target | k measured | seeds | slope (pp per added morphology) | 95 % CI | p (slope > 0) |",
        "|---|---|---:|---:|---|---:|",
        *rows,
    ]


def plot_scaling(chosen: dict[str, dict[str, Any]], title: str, cross: dict[str, Any] | None = None) -> bytes:
    """Zero-shot success on the target vs number of training morphologies, with 95 % CI bands
    (points as :func:`scale_points` finds them; one that stands in is labelled by its source)."""
    import matplotlib.pyplot as plt

    chosen = _by_base(chosen)
    fig, axes = plt.subplots(1, len(SCALING_TARGETS), figsize=(11, 4.2), sharey=True)
    for ax, target in zip(axes, SCALING_TARGETS, strict=True):
        ks = np.arange(1, len(SCALING_KEYS) + 1)
        points = scale_points(chosen, target, cross)
        stats = np.array([points[k].stat(target) if k in points else (np.nan,) * 3 for k in ks])
        ax.plot(ks, stats[:, 0], "o-", color="C0", label="k training morphologies")
        for k, point in points.items():  # its seeds; a point that stands in for its task says so
            if point.source == loo_task(target):
                label = "LOO"
            elif point.entry is None:
                label = point.source.removeprefix("GetUp-") + " specialist"
            else:
                label = None
            if label:
                ax.annotate(label, (k, stats[k - 1, 0]), textcoords="offset points", xytext=(6, 6), fontsize=7)
            rates = 100 * np.array(point.rates)
            jitter = np.linspace(-0.12, 0.12, len(rates)) if len(rates) > 1 else np.zeros(len(rates))
            ax.plot(k + jitter, rates, ".", color="C0", alpha=0.45, markersize=4,
                    label="one seed" if k == min(points) else None)  # fmt: skip
        ax.fill_between(ks, stats[:, 1], stats[:, 2], color="C0", alpha=0.25, label="95% CI")
        # the band needs a neighbour; a point between gaps shows its CI as a bar
        ax.errorbar(ks, stats[:, 0], yerr=[stats[:, 0] - stats[:, 1], stats[:, 2] - stats[:, 0]], fmt="none",
                    ecolor="C0", alpha=0.4, capsize=3)  # fmt: skip
        d = _stat(chosen.get(scale_task(target, "Diverse3")), target)
        if not np.isnan(d[0]):
            ax.errorbar([3], [d[0]], yerr=[[d[0] - d[1]], [d[2] - d[0]]], fmt="s", color="red", capsize=4,
                        label="diverse 3 (Bez1+Bez3+NUgus)")  # fmt: skip
        s = _stat(chosen.get(specialist_task(target)), target)
        if not np.isnan(s[0]):
            ax.axhline(s[0], color="gray", linestyle="--", label=f"{token(target)} specialist")
            ax.axhspan(s[1], s[2], color="gray", alpha=0.12)
        if np.all(np.isnan(stats[:, 0])) and np.isnan(d[0]):
            ax.text(3.5, 25, "no entries", ha="center", color="#666666")  # below the legend
        t = scaling_trend(chosen, target, cross)
        ax.set_xticks(ks)
        ax.set_xlim(0.6, len(SCALING_KEYS) + 0.4)
        ax.set_ylim(0, 105)
        ax.set_xlabel("number of training morphologies k")
        ax.set_title(f"zero-shot on {token(target)}" + (f"\ntrend {trend_text(t)}" if t else ""), fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    axes[0].set_ylabel("success %")
    fig.suptitle(f"{title}: morphology scaling", fontsize=11, y=1.06)
    data = figure_png(fig)
    plt.close(fig)
    return data


SHARED_SERIES = (
    (ALL_TASK, "C2", "shared (All: trained on all seven)"),
    (SHARED_TASK, "C0", "shared (LOO-Wolfgang: trained without Wolfgang)"),
)


def shared_series(chosen: dict[str, dict[str, Any]]) -> list[tuple[str, str, str]]:
    """The shared policies ``chosen`` holds (task, colour, label); LOO-Wolfgang alone if neither."""
    chosen = _by_base(chosen)
    return [row for row in SHARED_SERIES if row[0] in chosen] or [SHARED_SERIES[1]]


def plot_shared(chosen: dict[str, dict[str, Any]], title: str) -> bytes:
    """Per-robot specialist vs the shared policies with 95 % CIs (GetUp-All: trained on all
    seven; LOO-Wolfgang: the paper's best shared policy, trained without Wolfgang); * Welch p<0.05."""
    import matplotlib.pyplot as plt

    chosen = _by_base(chosen)
    fig, ax = plt.subplots(figsize=(9, 4.2))
    x = np.arange(len(ROBOTS))
    series = [(None, "C1", "specialist"), *shared_series(chosen)]
    width = 0.8 / len(series)
    for i, (task, color, label) in enumerate(series):
        get = (lambda r: chosen.get(specialist_task(r))) if task is None else (lambda r, t=task: chosen.get(t))
        st = np.array([_stat(get(r), r) for r in ROBOTS])
        err = np.nan_to_num(np.stack([st[:, 0] - st[:, 1], st[:, 2] - st[:, 0]]))
        off = (i - (len(series) - 1) / 2) * width
        have = ~np.isnan(st[:, 0])
        ax.bar((x + off)[have], st[have, 0], width, yerr=err[:, have], capsize=3, color=color, label=label)
        for j in np.flatnonzero(~have):  # no entry: say so rather than draw a zero
            ax.text(j + off, 1.5, "n/a", ha="center", va="bottom", rotation=90, fontsize=7, color="#666666")
        if task is None:
            continue
        for j, r in enumerate(ROBOTS):
            p = _p(chosen.get(task), chosen.get(specialist_task(r)), r)
            if p is not None and p < 0.05:
                ax.text(j + off, min(np.nan_to_num(st[j, 2]) + 2, 103), "*", ha="center", fontsize=12)
    zero_shot = any(task == SHARED_TASK for task, _, _ in series)
    ax.set_xticks(x, [token(r) + ("\n(LOO zero-shot)" if zero_shot and r == "wolfgang" else "") for r in ROBOTS])
    ax.set_xlim(-0.5, len(ROBOTS) - 0.5)
    ax.set_ylim(0, 110)
    ax.set_ylabel("success %")
    ax.set_title(f"{title}: specialist vs shared policy (95% CI; * Welch p<0.05)", fontsize=10)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncols=len(series))
    ax.grid(axis="y", alpha=0.3)
    data = figure_png(fig)
    plt.close(fig)
    return data


MEASURED_VERSION = "v2"  # the measured plots drawn beside the paper's: the benchmark's current task
MEASURED_DIR = f"measured-{MEASURED_VERSION}"


def render_plots(
    entries: list[dict[str, Any]],
    out: Path,
    source: str = "reported",
    version: str = "v1",
    folder: str = "plots",
    prefix: str = "",
    cross: dict[str, Any] | None = None,
) -> dict[str, Path]:
    """The three plots of the best ``source`` entries of task ``version`` in ``out/folder``
    (returned keyed ``prefix + loo|scaling|shared``); ``cross``: the specialists' cross-evaluation
    rows, for the scaling point of one training robot."""
    import matplotlib

    matplotlib.use("Agg")
    chosen = pick(entries, source, version)
    names = {"reported": "Paper (reported)", "any": "Best entries", "submitted": "Measured entries"}
    title = names.get(source, f"{source.title()} entries") + f", task {version}"
    paths = {}
    plots = {"loo": plot_loo(chosen, title), "scaling": plot_scaling(chosen, title, cross),
             "shared": plot_shared(chosen, title)}  # fmt: skip
    for key, data in plots.items():
        paths[prefix + key] = _write_if_changed(out / folder / PLOTS[key], data)
    return paths


def has_measured(entries: list[dict[str, Any]], version: str = MEASURED_VERSION) -> bool:
    return bool(pick(entries, "submitted", version))


def _write_if_changed(path: Path, data: bytes) -> Path:
    if not path.exists() or path.read_bytes() != data:
        atomic_write_bytes(path, data)
    return path


FAMILY_TITLES = {
    "specialist": "Specialists (GetUp-<Robot>-vN)",
    "loo": "Leave-one-out (GetUp-LOO-<Robot>-vN): ranked on the held-out (zero-shot) robot",
    "scale": "Morphology scaling (GetUp-Scale-<Target>-k<N>-vN): ranked on the zero-shot target",
    "all": "All seven robots (GetUp-All-vN)",
    "procedural": "Procedural morphologies (GetUp-Procedural-vN): zero-shot on all seven",
}


def _plot_links(folder: str) -> list[str]:
    return [
        f"![LOO heat-map]({folder}/{PLOTS['loo']})",
        "",
        f"![Morphology scaling]({folder}/{PLOTS['scaling']})",
        "",
        f"![Specialist vs shared]({folder}/{PLOTS['shared']})",
        "",
    ]


def readme(
    boards: dict[str, dict[str, Any]],
    source: str,
    version: str = "v1",
    with_measured: bool = False,
    cross: dict[str, Any] | None = None,
) -> str:
    """The leaderboards' README; ``with_measured``: with the measured plots and the study of task
    MEASURED_VERSION (``cross``: its specialists' cross-evaluation) beside the ``source`` ones."""
    from getup_bench.leaderboard import cross_eval

    specialists = boards["specialist"]["entries"]
    entries = [e for b in boards.values() for e in b["entries"]]
    cross_rows = cross_eval.current_rows(cross, entries) if cross is not None else None
    parts = [
        "# getup-bench leaderboards",
        "",
        "Generated by `getup-bench leaderboard render`; do not edit by hand. Data: one JSON file per task",
        "family in this folder (`schema/leaderboard.schema.json`, entries follow `schema/result.schema.json`);",
        "`cross-eval-<version>.json`: the specialists' seed policies on every robot (`schema/cross-eval.schema.json`,",
        "`getup-bench leaderboard cross-eval`).",
        "",
        "* Success rates are percent of evaluation episodes, averaged over independently trained seeds;",
        "  95 % CI = BCa bootstrap over the per-seed rates (10,000 resamples, seeded), the paper's interval; with",
        "  few seeds it holds the true mean less often than 95 % (about 50 % with 2 seeds, 72 % with 3, 84 % with 5:",
        "  `tools/interval_coverage.py`).",
        "* *p vs specialist*: Welch's t-test of the per-seed rates on the ranked robot against the best",
        "  specialist entry of that robot with the same environment semantics (`*` = p < 0.05, no correction).",
        "  For the scaling curves the paper compared against the Wolfgang specialist throughout; here each",
        "  target is compared with its own specialist.",
        "* *status*: `reported` = numbers from a publication (listed apart, never ranked against measured",
        "  entries); `submitted` = `getup-bench submit` checked the task, spec and pinned bank hashes and",
        "  probed the ONNX policies; `verified` = `getup-bench verify` re-evaluated every seed's policy and",
        "  each reproduced its claimed rates.",
        f"* *#*: rank among entries that meet the ranking rules (at least {store.MIN_RANKED_SEEDS} seeds, every state",
        "  of every evaluation bank, the pinned banks); others are *provisional* with the reasons shown.",
        "  *budget*: median env steps and wall time per seed, and the hardware. Rules: docs/submitting.md.",
        "",
    ]
    if with_measured:
        parts += [
            f"## Plots (measured entries, task {MEASURED_VERSION})",
            "",
            "The best submitted or verified entry of each task; the paper's own figures follow.",
            "",
            *_plot_links(f"plots/{MEASURED_DIR}"),
        ]
        from getup_bench.leaderboard.study import study_markdown

        if cross_rows:
            parts += [f"![Specialists on every robot](plots/{MEASURED_DIR}/{cross_eval.PLOT})", ""]
        parts += [f"## Cross-morphology study (measured, task {MEASURED_VERSION})", "",
                  study_markdown(entries, MEASURED_VERSION, level=3, cross=cross)]  # fmt: skip
    parts += [f"## Plots ({source} entries, task {version})", "", *_plot_links("plots")]
    for family, board in boards.items():
        parts += [f"## {FAMILY_TITLES[family]}", ""]
        measured, reported = tables.sections(board["entries"])
        if measured:
            parts += ["Measured (ranked, then provisional):", ""]
            parts.append(tables.format_rows(tables.rows_for(measured, specialists), "markdown"))
        else:
            parts.append("No measured entries yet.")
        if reported:
            parts += ["", "Reported (publications; not ranked against measured entries):", ""]
            parts.append(tables.format_rows(tables.rows_for(reported, specialists), "markdown"))
        if family == "scale":
            shown = [("submitted", MEASURED_VERSION, "measured")] if with_measured else []
            for src, ver, what in [*shown, (source, version, source)]:
                rows = cross_rows if (src, ver) == ("submitted", MEASURED_VERSION) else None
                trends = trend_table(
                    pick(board["entries"] + boards.get("loo", {}).get("entries", []), src, ver), rows
                )
                if trends:
                    parts += [
                        "",
                        f"Scaling trend ({what} entries, task {ver}): least-squares slope of the per-seed zero-shot",
                        "rates against k; 95 % CI: t-interval of the slope; p: one-sided t-test of slope > 0.",
                        "",
                        *trends,
                    ]
        parts.append("")
    return "\n".join(parts)


def render_all(
    directory: str | os.PathLike,
    out: str | os.PathLike | None = None,
    source: str = "reported",
    version: str = "v1",
) -> dict:
    """Write README.md, index.html (the self-contained page), plots/*.png and schema/*.json for the
    leaderboards in ``directory`` to ``out``."""
    import json

    from getup_bench.leaderboard import cross_eval
    from getup_bench.leaderboard.site import render_html

    directory = Path(directory)
    out = Path(out) if out else directory
    boards = store.load_all(directory)
    entries = [e for b in boards.values() for e in b["entries"]]
    paths = render_plots(entries, out, source, version)
    # beside the paper's figures, the measured entries of the current task
    with_measured = source == "reported" and has_measured(entries)
    cross = cross_eval.load(directory, MEASURED_VERSION) if with_measured else None
    rows = cross_eval.current_rows(cross, entries) if cross is not None else {}
    if with_measured:
        paths |= render_plots(
            entries, out, "submitted", MEASURED_VERSION, f"plots/{MEASURED_DIR}", "measured_", cross=rows
        )
    if rows:
        plot = cross_eval.plot(rows, MEASURED_VERSION)
        paths["measured_cross_eval"] = _write_if_changed(out / "plots" / MEASURED_DIR / cross_eval.PLOT, plot)
    atomic_write_text(out / "README.md", readme(boards, source, version, with_measured, cross))
    paths["readme"] = out / "README.md"
    html = render_html(boards, paths, f"{source}, task {version}", cross)
    paths["html"] = _write_if_changed(out / "index.html", html.encode())
    for name, schema in (
        ("result.schema.json", result_schema()),
        ("leaderboard.schema.json", store.leaderboard_schema()),
        ("cross-eval.schema.json", cross_eval.schema()),
    ):
        _write_if_changed(out / "schema" / name, (json.dumps(schema, indent=2) + "\n").encode())
    return paths

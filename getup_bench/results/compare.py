"""Compare two results robot by robot: Welch's t-test and the difference of means with its CI."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from typing import Any

from getup_bench.eval.stats import welch
from getup_bench.results.core import ResultError, result_robots, seed_rates, summary_row


@dataclass
class RobotComparison:
    """``diff`` = mean(A) - mean(B) (fractions); p and t from Welch's test (``None`` if undefined)."""

    robot: str
    mean_a: float
    mean_b: float
    ci95_a: list[float] | None
    ci95_b: list[float] | None
    n_a: int
    n_b: int
    diff: float
    diff_ci95: list[float] | None
    t: float | None
    p: float | None
    zero_shot_a: bool
    zero_shot_b: bool
    notes: list[str] = field(default_factory=list)


@dataclass
class Comparison:
    task_a: str
    task_b: str
    robots: list[RobotComparison]
    notes: list[str]


def compare_results(a: dict[str, Any], b: dict[str, Any]) -> Comparison:
    """Per robot evaluated in both results, Welch's test of A vs B (as the paper does vs specialists).

    The CIs shown are recomputed from the per-seed rates, not read from the files' summaries.
    """
    ra, rb = result_robots(a), result_robots(b)
    common = [r for r in ra if r in rb]
    if not common:
        raise ResultError(
            f"no robot is evaluated in both results: A ({a['task']['id']}) has {', '.join(ra)}; "
            f"B ({b['task']['id']}) has {', '.join(rb)}"
        )
    ta, tb = a["task"], b["task"]
    notes = _provenance_notes(a, b, common)
    for name, only in (("A", [r for r in ra if r not in rb]), ("B", [r for r in rb if r not in ra])):
        if only:
            notes.append(f"not compared (only {name} evaluates them): {', '.join(only)}")
    rows = []
    for robot in common:
        rates_a, rates_b = seed_rates(a, robot), seed_rates(b, robot)
        w = welch(rates_a, rates_b)
        ci_a = summary_row(rates_a, robot in ta["zero_shot_robots"])["ci95"]
        ci_b = summary_row(rates_b, robot in tb["zero_shot_robots"])["ci95"]
        rows.append(RobotComparison(
            robot=robot, mean_a=w.mean_a, mean_b=w.mean_b, ci95_a=ci_a, ci95_b=ci_b,
            n_a=w.n_a, n_b=w.n_b, diff=w.diff, diff_ci95=list(w.diff_ci95) if w.diff_ci95 else None,
            t=w.t, p=w.p, zero_shot_a=robot in ta["zero_shot_robots"],
            zero_shot_b=robot in tb["zero_shot_robots"], notes=list(w.notes),
        ))  # fmt: skip
    return Comparison(ta["id"], tb["id"], rows, notes)


def _provenance_notes(a: dict[str, Any], b: dict[str, Any], robots: list[str]) -> list[str]:
    """What differs between the two runs' tasks and banks besides the method."""
    ta, tb = a["task"], b["task"]
    notes = []
    if ta["id"] != tb["id"]:
        notes.append(
            f"different tasks: A {ta['id']}, B {tb['id']} (intended when comparing a shared policy "
            "with specialists; otherwise compare runs of the same task)"
        )
    elif ta["spec_hash"] and tb["spec_hash"] and ta["spec_hash"] != tb["spec_hash"]:
        notes.append(
            f"same task id, different task definitions: spec hash A {ta['spec_hash']}, "
            f"B {tb['spec_hash']} (another getup-bench version or a modified spec)"
        )
    if ta["semantics"] != tb["semantics"]:
        notes.append(
            f"different task versions: A {ta['semantics']}, B {tb['semantics']}; the difference measures "
            "the task change together with the method (intended for an ablation of the task), and the "
            "leaderboards never rank the two together"
        )
    if ta["assets"] != tb["assets"]:
        notes.append(
            f"different robot models: A {ta['assets']}, B {tb['assets']}; the difference mixes method "
            "and models"
        )
    for name, res in (("A", a), ("B", b)):
        if "reported" in res:
            notes.append(f"{name} is a reported (paper) row that ran on the upstream environment")
    reported = "reported" in a or "reported" in b
    for robot in robots:
        ha, hb = a["banks"].get(robot), b["banks"].get(robot)
        if ha and hb and ha != hb:
            notes.append(f"{robot}: the results used different evaluation banks ({ha} vs {hb})")
        elif not reported and not (ha and hb):
            notes.append(f"{robot}: a result records no evaluation bank hash; same bank not verified")
    return notes


def _pct(v: float | None, signed: bool = False) -> str:
    if v is None:
        return "—"
    return f"{100 * v:+.1f}" if signed else f"{100 * v:.1f}"


def _ci(ci: list[float] | None, signed: bool = False) -> str:
    return "—" if ci is None else f"[{_pct(ci[0], signed)}, {_pct(ci[1], signed)}]"


def format_comparison(c: Comparison, fmt: str = "text", label_a: str = "A", label_b: str = "B") -> str:
    """Text table, markdown table, or JSON of a comparison (percent in text/markdown)."""
    if fmt == "json":
        return json.dumps({"a": label_a, "b": label_b} | asdict(c), indent=2)
    header = [
        "robot",
        "A %",
        "A 95% CI",
        "B %",
        "B 95% CI",
        "A−B (pp)",
        "95% CI (Welch)",
        "t",
        "p",
        "seeds A/B",
    ]
    body = []
    for r in c.robots:
        robot = (
            r.robot
            + (" (zero-shot A)" if r.zero_shot_a else "")
            + (" (zero-shot B)" if r.zero_shot_b else "")
        )
        sig = "*" if r.p is not None and r.p < 0.05 else ""
        body.append([
            robot, _pct(r.mean_a), _ci(r.ci95_a), _pct(r.mean_b), _ci(r.ci95_b), _pct(r.diff, True),
            _ci(r.diff_ci95, True), "—" if r.t is None else f"{r.t:.3f}",
            "—" if r.p is None else f"{r.p:.3g}{sig}", f"{r.n_a}/{r.n_b}",
        ])  # fmt: skip
    title = f"A = {label_a} ({c.task_a})\nB = {label_b} ({c.task_b})"
    foot = ["* p < 0.05 (Welch's t-test, no multiple-comparison correction)"] + [
        f"note: {n}" for n in c.notes
    ]
    foot += [f"note: {r.robot}: {n}" for r in c.robots for n in r.notes]
    if fmt == "markdown":
        lines = [
            title.replace("\n", "  \n"),
            "",
            "| " + " | ".join(header) + " |",
            "|" + "---|" * len(header),
        ]
        lines += ["| " + " | ".join(row) + " |" for row in body]
        return "\n".join(lines + [""] + foot)
    if fmt != "text":
        raise ValueError(f"unknown format {fmt!r}")
    widths = [max(len(h), *(len(row[i]) for row in body)) for i, h in enumerate(header)]
    lines = [title, "", "  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(x.ljust(w) for x, w in zip(row, widths, strict=True)) for row in body]
    return "\n".join(lines + [""] + foot)

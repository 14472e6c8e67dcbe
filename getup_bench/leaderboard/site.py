"""The leaderboard as one self-contained HTML page: sortable tables per family, the plots, and for
every entry its budget, seeds (per-seed points), status and standing. No network, no external files:
styles, the sorting script and the plots (PNG data URIs) are inline; all text is HTML-escaped."""

from __future__ import annotations

import base64
from html import escape
from pathlib import Path
from typing import Any

from getup_bench.leaderboard import store, tables
from getup_bench.leaderboard.render import FAMILY_TITLES, MEASURED_VERSION, PLOTS, has_measured
from getup_bench.results import seed_rates

COLUMNS = ("task", "#", "entry", "status", "submitter", "agent", "mean %", "95% CI", "seeds", "per-seed %",
           "budget", "standing")  # fmt: skip
NUMERIC = {"#", "mean %", "seeds"}

STYLE = """
body{font:14px/1.4 system-ui,sans-serif;margin:2em auto;max-width:1400px;color:#222;background:#fff}
h1{font-size:1.6em}h2{font-size:1.2em;margin-top:2em}h3{font-size:1em;color:#555}
table{border-collapse:collapse;width:100%;margin:.5em 0 1.5em}
th,td{border-bottom:1px solid #ddd;padding:.3em .5em;text-align:left;vertical-align:top}
th{background:#f2f4f7;cursor:pointer;user-select:none;white-space:nowrap}
th.asc::after{content:" \\25B2"}th.desc::after{content:" \\25BC"}
td.num{text-align:right;font-variant-numeric:tabular-nums}
.dots{white-space:nowrap}.dot{display:inline-block;width:6px;height:6px;border-radius:3px;background:#3b6fb6;margin:0 1px}
.prov{color:#8a5a00}.rep{color:#666}img{max-width:100%;border:1px solid #eee;margin:.5em 0}
"""

SCRIPT = """
function sortTable(th){
  const table=th.closest('table'),body=table.tBodies[0],col=[...th.parentNode.children].indexOf(th);
  const asc=!th.classList.contains('asc');
  table.querySelectorAll('th').forEach(h=>h.classList.remove('asc','desc'));
  th.classList.add(asc?'asc':'desc');
  const key=tr=>{const td=tr.children[col];const v=td.dataset.sort??td.textContent;const n=parseFloat(v);
    return isNaN(n)?v.toLowerCase():n;};
  const rows=[...body.rows].sort((a,b)=>{const x=key(a),y=key(b);
    const c=(typeof x===typeof y)?(x<y?-1:x>y?1:0):(typeof x==='number'?-1:1);return asc?c:-c;});
  rows.forEach(r=>body.appendChild(r));
}
document.querySelectorAll('th').forEach(th=>th.addEventListener('click',()=>sortTable(th)));
"""


def _dots(entry: dict[str, Any], robots: list[str]) -> str:
    """Per-seed rates on the ranked robots as a strip of dots (height = rate) plus the numbers."""
    if len(robots) != 1:
        return ""
    rates = seed_rates(entry, robots[0])
    dots = "".join(
        f'<span class="dot" style="position:relative;top:{8 - 8 * r:.1f}px" title="{100 * r:.0f}%"></span>'
        for r in rates
    )
    return f'<span class="dots">{dots}</span> ' + escape(", ".join(f"{100 * r:.0f}" for r in rates))


def _row(entry: dict[str, Any], row: tables.Row) -> str:
    cls = {"ranked": "", "provisional": ' class="prov"', "reported": ' class="rep"'}[store.kind(entry)]
    cells = [
        (row.task, None),
        ("—" if row.rank is None else str(row.rank), "" if row.rank is None else str(row.rank)),
        (row.entry_id[:8], None),
        (row.status, None),
        (row.submitter, None),
        (row.agent, None),
        (tables._pct(row.mean), "" if row.mean is None else f"{100 * row.mean:.4f}"),
        (tables._ci(row.ci95), None),
        (str(row.n_seeds), str(row.n_seeds)),
        (None, None),
        (row.budget, None),
        (row.standing, None),
    ]
    tds = []
    for (text, sort), col in zip(cells, COLUMNS, strict=True):
        attrs = (' class="num"' if col in NUMERIC else "") + (f' data-sort="{escape(sort)}"' if sort is not None else "")
        body = _dots(entry, row.robots) if col == "per-seed %" else escape(text)
        tds.append(f"<td{attrs}>{body}</td>")
    return f"<tr{cls}>{''.join(tds)}</tr>"


def _table(entries: list[dict[str, Any]], specialists: list[dict[str, Any]]) -> str:
    head = "".join(f"<th>{escape(c)}</th>" for c in COLUMNS)
    rows = "\n".join(_row(e, r) for e, r in zip(entries, tables.rows_for(entries, specialists), strict=True))
    return f"<table><thead><tr>{head}</tr></thead><tbody>\n{rows}\n</tbody></table>"


def render_html(
    boards: dict[str, dict[str, Any]], plots: dict[str, Path], source: str, cross: dict[str, Any] | None = None
) -> str:
    """The page for ``boards`` with the PNG files ``plots`` ({key: path}) embedded."""
    specialists = boards["specialist"]["entries"]
    parts = [
        "<!doctype html>",
        '<html lang="en"><head><meta charset="utf-8"><title>getup-bench leaderboards</title>',
        f"<style>{STYLE}</style></head><body>",
        "<h1>getup-bench leaderboards</h1>",
        "<p>Success rates are percent of evaluation episodes, averaged over independently trained seeds "
        "(95 % CI: BCa bootstrap over the per-seed rates; with 2 or 3 seeds it holds the true mean only about half to "
        "three quarters of the time). <b>#</b> ranks the entries that meet the ranking "
        "rules (at least five seeds, every state of every evaluation bank, the pinned banks); the others are "
        "provisional, with the reasons in <i>standing</i>. Reported rows come from publications and are "
        "listed apart. Click a column header to sort.</p>",
    ]
    entries = [e for b in boards.values() for e in b["entries"]]
    if has_measured(entries):
        from getup_bench.leaderboard.study import study_html

        parts += [f"<h2>Cross-morphology study (measured, task {MEASURED_VERSION})</h2>", study_html(entries, cross=cross)]
    for family, board in boards.items():
        parts.append(f"<h2>{escape(FAMILY_TITLES[family])}</h2>")
        measured, reported = tables.sections(board["entries"])
        if not board["entries"]:
            parts.append("<p>No entries yet.</p>")
        if measured:
            parts += ["<h3>Measured (ranked, then provisional)</h3>", _table(measured, specialists)]
        if reported:
            parts += ["<h3>Reported (publications; not ranked against measured entries)</h3>",
                      _table(reported, specialists)]  # fmt: skip
    sets = [("measured_", f"measured entries, task {MEASURED_VERSION}"), ("", f"{source} entries")]
    for prefix, what in sets:
        shown = [prefix + key for key in (*PLOTS, "cross_eval") if prefix + key in plots and Path(plots[prefix + key]).is_file()]
        if not shown:
            continue
        parts.append(f"<h2>Plots ({escape(what)})</h2>")
        for key in shown:
            data = base64.b64encode(Path(plots[key]).read_bytes()).decode()
            parts.append(f'<img alt="{escape(key)} plot" src="data:image/png;base64,{data}">')
    parts += [f"<script>{SCRIPT}</script>", "</body></html>", ""]
    return "\n".join(parts)

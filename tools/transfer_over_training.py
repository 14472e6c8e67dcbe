"""Zero-shot success along training: each kept model of a seed on the robots it was not trained on.

Each LABEL=SEED_DIR is a finished or running seed folder of a training run (``…/seed-K``). Its
models are every selection check's policy (``checks/policy-<steps>.onnx``) and the selected policy
(``policy.onnx``, at ``train.json``'s selected step) where no check file is of that step; a folder
from before checks were kept also gives its last checkpoint (``checkpoint.zip``, of ``--agent``)
where that is not the selected one. Each is evaluated as ONNX, as the leaderboard stores
policies, deterministically on the evaluation banks of the task's zero-shot robots (``--robots``
names others, or ``all``). The selection never sees those robots, so the spread over a seed's
models is how much its zero-shot rate depends on which model is kept. Prints a markdown table,
with each seed's mean over its models from the end of its training lift on (``run.json``'s
``lift_end``), the level it holds whichever of those models is kept;
``--out`` keeps the counts as JSON (with ``--add``, beside the seeds an earlier ``--out`` of the
same task and robots holds), ``--figure`` draws them over training, ``--export DIR`` keeps each
checkpoint's exported policy as ``DIR/<label>-<steps>.onnx``.

    .venv/bin/python tools/transfer_over_training.py --task GetUp-Scale-Wolfgang-k4-v2 \\
        --out k4.json s1=runs/study/GetUp-Scale-Wolfgang-k4-v2/crossq-cpu-rise+ae7d3e40/seed-1
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from getup_bench._io import atomic_write_bytes, atomic_write_json, figure_png
from getup_bench.agents.base import AgentError, get_agent
from getup_bench.agents.baselines import OnnxPolicy
from getup_bench.agents.run import RunError, read_record
from getup_bench.agents.sb3 import CHECKPOINT, SelectionCallback
from getup_bench.eval.evaluate import evaluate_policy
from getup_bench.tasks.registry import UnknownTaskError, get_spec


class ToolError(Exception):
    """Bad input, reported as one line."""


@dataclass(frozen=True)
class Model:
    steps: int
    kind: str  # "check", "selected" or "final"
    path: Path


def record(path: Path, fix: str) -> dict:
    """A JSON object the tool reads (``read_record``), its problems as one-line ToolErrors."""
    try:
        return read_record(path, fix)
    except RunError as exc:
        raise ToolError(str(exc)) from None


def seed_models(seed_dir: Path) -> tuple[list[Model], dict[str, Any]]:
    """A seed folder's models in step order, and ``train.json``'s selection (empty if it has none)."""
    if not seed_dir.is_dir():
        raise ToolError(f"{seed_dir}: not a folder (give a run's seed-K folder)")
    train_json = seed_dir / "train.json"  # a running seed has none yet
    train = record(train_json, "give a finished or running seed folder") if train_json.exists() else {}
    selection = train.get("selection") or {}
    selected = selection.get("selected_steps")
    models = [Model(steps, "check", p) for steps, p in SelectionCallback.check_policies(seed_dir).items()]
    kept_checks = bool(models)
    # a run resumed onto a version that keeps checks may have selected an earlier model
    if selected is not None and selected not in {m.steps for m in models} and (seed_dir / "policy.onnx").is_file():
        models.append(Model(int(selected), "selected", seed_dir / "policy.onnx"))
    final = train.get("env_steps")
    if not kept_checks and (seed_dir / CHECKPOINT).is_file() and final is not None and final != selected:
        models.append(Model(int(final), "final", seed_dir / CHECKPOINT))  # with checks, the last check is it
    if not models:
        check_file = SelectionCallback.CHECK_POLICY.format(steps="<steps>")
        raise ToolError(
            f"{seed_dir}: no models to evaluate (no {SelectionCallback.CHECKS_DIR}/{check_file}; "
            f"policy.onnx and {CHECKPOINT} need a train.json with selected_steps and env_steps)"
        )
    return sorted(models, key=lambda m: m.steps), selection


def lift_end(seed_dir: Path) -> int | None:
    """The step by which the run's training lift is off (its ``run.json``), if the run has one."""
    run_json = seed_dir.parent / "run.json"
    if not run_json.exists():
        return None
    end = (record(run_json, "give a seed folder of a getup-bench run").get("hyperparameters") or {}).get("lift_end")
    return int(end) if end else None


def rate(per_robot: dict[str, dict]) -> str:
    return " / ".join(f"{100 * v['success_rate']:.0f}" for v in per_robot.values())


def after_lift(row: dict, robots: list[str]) -> tuple[int, dict[str, float]] | None:
    """How many models a seed has from its lift's end on, and their mean success per robot."""
    end = row.get("lift_end")
    late = [m for m in row["models"] if end is not None and m["steps"] >= end]
    if not late:
        return None
    return len(late), {r: sum(m["per_robot"][r]["success_rate"] for m in late) / len(late) for r in robots}


def table(rows: dict[str, dict], robots: list[str]) -> list[str]:
    head = ["seed", "steps", "model", f"{' / '.join(robots)} stood %", "selected"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label, row in rows.items():
        for point in row["models"]:
            mark = "yes" if point["steps"] == row["selected_steps"] else ""
            lines.append(f"| {label} | {point['steps']:,} | {point['kind']} | {rate(point['per_robot'])} | {mark} |")
    for label, row in rows.items():  # the level a seed holds once its lift is off, whichever model is kept
        if late := after_lift(row, robots):
            n, mean = late
            rates = " / ".join(f"{100 * v:.0f}" for v in mean.values())
            lines.append(f"| {label} | ≥ {row['lift_end']:,} | mean of {n} | {rates} |  |")
    return lines


def figure(task: str, rows: dict[str, dict], robots: list[str]) -> bytes:
    """A panel per seed: each robot's success over training steps, the training-start checks
    (the selection's score, grey) and the selected step (dotted)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(rows), figsize=(4.2 * len(rows), 3.7), sharex=True, sharey=True, squeeze=False)
    for ax, (label, row) in zip(axes[0], rows.items(), strict=True):
        steps = [m["steps"] / 1e3 for m in row["models"]]
        for i, robot in enumerate(robots):
            rates = [100 * m["per_robot"][robot]["success_rate"] for m in row["models"]]
            ax.plot(steps, rates, "o-", color=f"C{i}", ms=3, label=robot)
        if checks := row.get("training_checks"):
            ax.plot([c["steps"] / 1e3 for c in checks], [100 * c["stood"] / c["episodes"] for c in checks],
                    "-", color="0.6", lw=1, label="training starts (selection)")  # fmt: skip
        if row["selected_steps"] is not None:
            ax.axvline(row["selected_steps"] / 1e3, color="0.3", ls=":", lw=1)
        ax.set_title(f"{label} (dotted: selected)", fontsize=9)
        ax.set_xlabel("transitions (k)")
        ax.set_ylim(-3, 103)
    axes[0][0].set_ylabel("stood %")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8, frameon=False)
    fig.suptitle(f"{task}: success along training", fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    png = figure_png(fig)
    plt.close(fig)
    return png


def main(argv: list[str] | None = None) -> int:
    with tempfile.TemporaryDirectory() as exported:
        return _main(argv, exported)


def earlier_rows(out: str | None, spec, robots: list[str], labels: list[str]) -> dict[str, dict]:
    """The seeds an earlier ``--out`` holds, for ``--add``: the same task, spec and robots."""
    if not out:
        raise ToolError("--add keeps the seeds of an earlier --out: give --out too")
    if not Path(out).exists():
        return {}
    earlier = record(Path(out), "give the JSON an earlier --out wrote")
    if (earlier.get("task"), earlier.get("spec_hash"), earlier.get("robots")) != (spec.id, spec.hash, robots):
        raise ToolError(
            f"--add {out}: it holds {earlier.get('task')} on {earlier.get('robots')}, not {spec.id} on {robots} "
            "(give the same --task and --robots, or another --out)"
        )
    rows = earlier.get("rows") or {}
    if again := sorted(set(rows) & set(labels)):
        raise ToolError(f"--add {out}: it already holds {', '.join(again)} (give the new seeds other labels)")
    return rows


def _main(argv: list[str] | None, exported: str) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", required=True)
    ap.add_argument("--agent", default="crossq", choices=("crossq", "sac", "tqc"), help=f"of {CHECKPOINT} files")
    ap.add_argument("--robots", help="comma-separated evaluation robots, or all (default: the task's zero-shot robots)")
    ap.add_argument("--out", help="write the counts here as JSON")
    ap.add_argument("--add", action="store_true", help="keep the seeds already in --out (same task and robots)")
    ap.add_argument("--export", metavar="DIR", help="also write each checkpoint's policy as DIR/<label>-<steps>.onnx")
    ap.add_argument("--figure", metavar="PNG", help="also draw the rates over training steps, a panel per seed")
    ap.add_argument("seeds", nargs="+", metavar="LABEL=SEED_DIR")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    try:
        spec = get_spec(args.task)
        robots = list(spec.zero_shot_robots)
        if args.robots:
            robots = list(spec.eval_robots) if args.robots.strip() == "all" else [r.strip() for r in args.robots.split(",") if r.strip()]
        if not robots:
            raise ToolError(f"{args.task} has no zero-shot robots: name the robots to evaluate with --robots")
        if unknown := sorted(set(robots) - set(spec.eval_robots)):
            raise ToolError(f"--robots {','.join(unknown)}: not evaluation robots of {args.task} {list(spec.eval_robots)}")
        robots = [r for r in spec.eval_robots if r in robots]  # the task's order, whatever the order given
        labelled = [item.partition("=") for item in args.seeds]
        if bad := [item for item, (_, eq, _) in zip(args.seeds, labelled, strict=True) if not eq]:
            raise ToolError(f"{bad[0]}: give each seed folder as LABEL=SEED_DIR, e.g. s1=runs/…/seed-1")
        if len({label for label, _, _ in labelled}) < len(labelled):
            raise ToolError("a LABEL is given twice: give each seed folder its own label (s1=…, s2=…)")
        policy_class = get_agent(args.agent).policy_class
        found = {}  # every model is loaded before the first evaluation, so a bad one fails at once
        for label, _, path in labelled:
            models, selection = seed_models(Path(path))
            loaded = []
            for m in models:
                onnx = m.path
                if onnx.suffix != ".onnx":  # evaluated as exported, as every other model here is
                    onnx = Path(args.export or exported) / f"{label}-{m.steps}.onnx"
                    policy = policy_class.load(m.path)
                    try:
                        policy.export_onnx(onnx)
                    except OSError as exc:
                        raise ToolError(f"--export {onnx.parent}: cannot write there ({exc.strerror})") from None
                loaded.append((m, OnnxPolicy.load(onnx)))
            found[label] = (path, loaded, selection, lift_end(Path(path)))
        for flag, out in (("--out", args.out), ("--figure", args.figure)):  # before, not after, the evaluations
            if out and not Path(out).resolve().parent.is_dir():
                raise ToolError(f"{flag} {out}: its folder does not exist (create it first)")
        kept = earlier_rows(args.out, spec, robots, list(found)) if args.add else {}
    except (AgentError, ToolError, UnknownTaskError) as exc:
        print(f"transfer_over_training: {exc}", file=sys.stderr)
        return 2
    rows = dict(kept)
    for label, (path, loaded, selection, end) in found.items():
        points = []
        for model, policy in loaded:
            per_robot = evaluate_policy(policy, spec, robots=robots)
            points.append({"steps": model.steps, "kind": model.kind, "file": model.path.name, "per_robot": per_robot})
        training_checks = [{k: c[k] for k in ("steps", "stood", "episodes")} for c in selection.get("checks", [])]
        rows[label] = {"seed_dir": path, "selected_steps": selection.get("selected_steps"), "lift_end": end,
                       "models": points, "training_checks": training_checks}  # fmt: skip
    print("\n".join(table(rows, robots)))
    if args.out:
        atomic_write_json(args.out, {"task": args.task, "spec_hash": spec.hash, "robots": robots,
                                   "zero_shot_robots": list(spec.zero_shot_robots), "rows": rows})
    if args.figure:
        atomic_write_bytes(args.figure, figure(args.task, rows, robots))
    return 0


if __name__ == "__main__":
    sys.exit(main())

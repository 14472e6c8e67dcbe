"""``getup-bench sweep``: run a protocol (or a sweep file) of many runs, resumably, locally or on Ray."""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from getup_bench.cli import CliError

ACTIONS = ("status", "report")


def register(subparsers: argparse._SubParsersAction) -> None:
    from getup_bench.sweep.engine import ENGINES
    from getup_bench.sweep.spec import PROTOCOLS

    p = subparsers.add_parser(
        "sweep",
        help="run a protocol of many runs (paper-specialists, paper-loo, ...), resumable, local or on Ray",
        description=(
            "Run every (task, agent, preset, seed) of a protocol as one `getup-bench run` each. "
            "Finished runs are found from their result files and skipped, so rerunning the same command "
            "resumes a stopped sweep. `getup-bench sweep status DIR` shows progress; "
            "`getup-bench sweep report DIR` rewrites the merged results and report.md."
        ),
        epilog="Protocols: " + ", ".join(PROTOCOLS) + "; or a sweep file (.toml). See docs/sweeps.md.",
    )
    p.add_argument("protocol", metavar="PROTOCOL", help="a protocol, a sweep .toml file, or status/report")
    p.add_argument("folder", nargs="?", metavar="DIR", help="the sweep folder (status and report only)")
    p.add_argument("--agent", help="agent name (required for protocols; a default for sweep files)")
    p.add_argument("--preset", help="agent preset (default: the agent's default preset)")
    p.add_argument("--seeds", help="seeds, e.g. 0-9 or 0,2,5 (default 0-9)")
    p.add_argument("--steps", type=int, help="training steps per run (default: the preset's)")
    p.add_argument(
        "--task-version",
        help="task version a protocol or family:NAME expands to: v1 (the paper's task, default), v2, v0",
    )
    p.add_argument(
        "--run-args",
        default="",
        metavar="ARGS",
        help='extra `getup-bench run` arguments for every run, e.g. --run-args="--eval-episodes 10"',
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="change one hyperparameter of the preset in every run (repeatable), as `getup-bench run --set`; "
        "the runs' folders carry the changed preset's label",
    )
    p.add_argument(
        "--engine", choices=ENGINES, default="local", help="local process pool or Ray (default local)"
    )
    p.add_argument(
        "--address", help="Ray cluster to join: auto, HOST:6379 or ray://HOST:10001 (default: start one)"
    )
    p.add_argument("--workers", type=int, help="runs at once (default: what fits the CPUs/GPUs)")
    p.add_argument("--cpus-per-run", type=float, default=1.0, metavar="C", help="CPUs per run (default 1)")
    p.add_argument(
        "--gpus-per-run", type=float, default=0.0, metavar="G", help="GPUs per run, may be 0.5 (default 0)"
    )
    p.add_argument(
        "--retries", type=int, default=2, help="retries of a failed run before it is reported (default 2)"
    )
    p.add_argument(
        "--run-timeout", type=float, metavar="S", help="kill a run after S seconds (counts as a failure)"
    )
    p.add_argument(
        "--skip-failed", action="store_true", help="do not retry runs that failed in an earlier invocation"
    )
    p.add_argument(
        "--out", help="sweep folder (default sweeps/<protocol>-<agent>-<preset> or sweeps/<file name>)"
    )
    p.add_argument(
        "--dry-run", action="store_true", help="list the runs and what is already done; run nothing"
    )
    p.add_argument("--no-progress", action="store_true", help="no live progress line")
    p.set_defaults(func=cmd_sweep)


def _default_preset(agent: str, preset: str | None) -> str:
    """``preset`` (checked against the agent) or the agent's default preset."""
    from getup_bench.agents import AgentError, get_agent

    try:
        a = get_agent(agent)
        a.preset(preset)
    except AgentError as exc:
        raise CliError(str(exc)) from None
    return preset or a.default_preset


def _config(args: argparse.Namespace):
    from getup_bench.sweep.spec import (
        PROTOCOLS,
        SweepConfigError,
        check_task_version,
        load_config,
        parse_seeds,
        protocol_config,
    )

    run_args = tuple(shlex.split(args.run_args))
    try:
        seeds = parse_seeds(args.seeds, "--seeds") if args.seeds else None
        if args.protocol in PROTOCOLS:
            if not args.agent:
                raise CliError(f"protocol {args.protocol} needs --agent NAME")
            preset = _default_preset(args.agent, args.preset)
            kw = {"seeds": seeds} if seeds else {}
            if args.task_version:
                kw["version"] = check_task_version(args.task_version, "--task-version")
            cfg = protocol_config(
                args.protocol, args.agent, preset, steps=args.steps, run_args=run_args, sets=args.set, **kw
            )
            tag = f"-{args.task_version}" if args.task_version else ""
            out = args.out or f"sweeps/{args.protocol}{tag}-{args.agent}-{cfg.runs[0].key.preset}"
            return cfg, Path(out)
        path = Path(args.protocol)
        if path.suffix not in (".toml", ".yaml", ".yml") and not path.exists():
            raise CliError(
                f"unknown protocol {args.protocol!r}: use one of {', '.join(PROTOCOLS)}, a sweep .toml file, "
                "or `sweep status DIR` / `sweep report DIR`"
            )
        defaults = {"agent": args.agent, "preset": args.preset, "seeds": list(seeds) if seeds else None,
                    "steps": args.steps, "run_args": list(run_args) or None,
                    "task_version": args.task_version, "set": tuple(args.set) or None}  # fmt: skip
        cfg = load_config(path, defaults)
    except SweepConfigError as exc:
        raise CliError(str(exc)) from None
    for agent, preset in sorted({(r.key.agent, r.base_preset or r.key.preset) for r in cfg.runs}):
        _default_preset(agent, preset)
    return cfg, Path(args.out or f"sweeps/{cfg.name}")


def cmd_sweep(args: argparse.Namespace) -> int:
    if args.protocol in ACTIONS:
        if not args.folder:
            raise CliError(f"usage: getup-bench sweep {args.protocol} DIR")
        return cmd_status(Path(args.folder)) if args.protocol == "status" else cmd_report(Path(args.folder))
    if args.folder:
        raise CliError(f"unexpected argument {args.folder!r} (the sweep folder is --out DIR)")
    from getup_bench.sweep.engine import SweepError, run_sweep
    from getup_bench.sweep.manifest import ManifestError
    from getup_bench.sweep.runner import CliRunner

    cfg, out = _config(args)
    if args.dry_run:
        return _dry_run(cfg, out)
    try:
        res = run_sweep(
            cfg, out, engine=args.engine, workers=args.workers, cpus_per_run=args.cpus_per_run,
            gpus_per_run=args.gpus_per_run, retries=args.retries, address=args.address,
            runner=CliRunner(timeout_s=args.run_timeout), retry_failed=not args.skip_failed,
            progress=not args.no_progress,
        )  # fmt: skip
    except (SweepError, ManifestError) as exc:
        raise CliError(str(exc)) from None
    except KeyboardInterrupt:
        print(
            f"\nsweep stopped; in-flight runs are pending again. Resume: rerun the same command (--out {out})."
        )
        return 130
    c = res.counts
    print(
        f"sweep {cfg.name}: {c['done']}/{sum(c.values())} done ({res.ran} ran now, {res.skipped} already done), "
        f"{c['failed']} failed. Folder: {out}"
    )
    if res.report:
        print(f"report: {res.report}")
    for key in res.failed:
        print(
            f"failed: {key.label} (log: {out}/logs/{key.task}/{key.agent}-{key.preset}/seed-{key.seed}.log)"
        )
    return 1 if res.failed else 0


def _dry_run(cfg, out: Path) -> int:
    from getup_bench.sweep.collect import is_finished

    done = 0
    for r in cfg.runs:
        fin = is_finished(r.key, out)
        done += fin
        print(f"{'done   ' if fin else 'to run '} {r.key.label}  steps={r.steps}")
    print(f"{len(cfg.runs)} runs, {done} done, {len(cfg.runs) - done} to run; folder {out}")
    return 0


def _load(folder: Path):
    from getup_bench.sweep.manifest import Manifest, ManifestError

    try:
        return Manifest.load(folder)
    except ManifestError as exc:
        raise CliError(str(exc)) from None


def cmd_status(folder: Path) -> int:
    from getup_bench.sweep.engine import status_line
    from getup_bench.sweep.manifest import is_locked

    m = _load(folder)
    live = is_locked(folder)
    print(f"sweep {m.name} in {folder}: {status_line(m, m.plan_keys, int(m.meta.get('workers') or 1))}")
    if old := m.outside_plan():
        done = sum(r.state == "done" for r in old)
        never = f"; {len(old) - done} more they listed did not finish" if len(old) > done else ""
        print(f"  and {done} finished run(s) of earlier sweep files, not in this one (their results stay){never}")
    running = m.select(state="running")
    if running and not live:
        print(f"no sweep process holds {folder}; its {len(running)} 'running' run(s) were interrupted "
              "and will run again when the sweep is restarted")  # fmt: skip
    for r in running:
        steps, budget = m.steps_done(r), r.run.steps
        at = "" if steps is None else f", at {steps:,} steps" + (f" of {budget:,} ({steps / budget:.0%})" if budget else "")
        if check := m.last_check(r):
            at += f"; last check {check.stood}/{check.episodes} at {check.steps:,} (best {check.best_stood} at {check.best_steps:,})"
        print(f"  running  {r.key.label}  attempt {r.attempts}{at}")
    for r in m.select(state="failed"):
        last = (r.error or "").strip().splitlines()
        print(f"  FAILED   {r.key.label}  attempts {r.attempts}: {last[-1] if last else '?'}")
    return 0


def cmd_report(folder: Path) -> int:
    from getup_bench.results import ResultError
    from getup_bench.sweep.collect import merge_groups
    from getup_bench.sweep.report import write_report

    m = _load(folder)
    try:
        written = merge_groups([r.key for r in m.select(state="done")], folder)
    except (OSError, ResultError) as exc:
        raise CliError(str(exc)) from None
    print(f"merged {len(written)} result file(s); report: {write_report(m, m.plan_keys)}")
    return 0

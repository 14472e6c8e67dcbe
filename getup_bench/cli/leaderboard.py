"""``getup-bench leaderboard [TASK|FAMILY]``, ``leaderboard render``, ``leaderboard import-paper``."""

from __future__ import annotations

import argparse

from getup_bench.cli import CliError


def run(args: argparse.Namespace) -> int:
    from getup_bench.leaderboard import store

    directory = args.leaderboards or store.default_dir()
    try:
        if args.target == "render":
            from getup_bench.leaderboard.render import render_all

            paths = render_all(directory, out=args.out, source=args.source, version=args.task_version or "v1")
            print("\n".join(f"wrote {p}" for p in paths.values()))
        elif args.target == "study":
            _study(directory, args)
        elif args.target == "cross-eval":
            from getup_bench.leaderboard import cross_eval

            version = args.task_version or "v2"
            cross_eval.measure(directory, version)
            print(f"the specialists' cross-evaluation (task {version}) is in {cross_eval.path_for(directory, version)}")
        elif args.target == "import-paper":
            from getup_bench.leaderboard.paper import import_paper
            from getup_bench.leaderboard.render import render_all

            if not args.paper:
                raise CliError("import-paper needs --paper PATH (the paper's per-seed results, paper-results.json)")
            counts = import_paper(directory, args.paper)
            render_all(directory, out=args.out, source=args.source, version=args.task_version or "v1")
            print(", ".join(f"{f}: {n} reported" for f, n in counts.items()) + f" (in {directory})")
        elif args.target == "migrate":
            from getup_bench.leaderboard.migrate import migrate
            from getup_bench.leaderboard.render import render_all

            counts = migrate(directory)
            if counts:
                render_all(directory, out=args.out, source=args.source, version=args.task_version or "v1")
            print(", ".join(f"{f}: {n} entries" for f, n in counts.items()) or "nothing to migrate")
        elif args.target == "import-released":
            from getup_bench.leaderboard.paper import import_released
            from getup_bench.leaderboard.render import render_all

            if not args.result:
                raise CliError("import-released needs --result RESULT.json (an eval of uhg:crossq_live.onnx)")
            entry = import_released(directory, args.result)
            render_all(directory, out=args.out, source=args.source, version=args.task_version or "v1")
            print(f"{entry['task']['id']}: released-policy reference row {entry['entry_id']} (in {directory})")
        else:
            from getup_bench.leaderboard.tables import table

            print(table(directory, args.target, args.format))
    except store.LeaderboardError as exc:
        raise CliError(str(exc)) from None
    return 0


def _study(directory, args: argparse.Namespace) -> None:
    from getup_bench.leaderboard import cross_eval, store, study

    version = args.task_version or study.MEASURED_VERSION
    entries = store.all_entries(directory)
    cross = cross_eval.load(directory, version)
    if not args.write:
        print(study.study_markdown(entries, version, cross=cross), end="")
        return
    try:
        changed = study.write_block(args.write, entries, version, cross=cross)
    except study.StudyBlockError as exc:
        raise CliError(str(exc)) from None
    print(f"{'wrote' if changed else 'up to date:'} the study tables (task {version}) in {args.write}")


def register(sub) -> None:
    p = sub.add_parser(
        "leaderboard",
        help="show ranked leaderboards; `leaderboard render` / `leaderboard import-paper`",
        description="`leaderboard [TASK|FAMILY]` prints ranked tables; `leaderboard render` writes README.md "
        "and plots; `leaderboard study` prints the cross-morphology study; `leaderboard cross-eval` evaluates "
        "the specialists' stored policies on every robot; `leaderboard import-paper` regenerates the paper's "
        "reported rows.",
    )
    p.add_argument("target", nargs="?", help="task id, family (specialist|loo|scale|all|procedural), "
                   "or the action `render` / `study` / `cross-eval` / `import-paper` / `import-released` / `migrate`")  # fmt: skip
    p.add_argument("--format", choices=["text", "markdown", "json"], default="text")
    p.add_argument("--leaderboards", help="leaderboard folder (default: the repository's leaderboards/)")
    p.add_argument(
        "--out", help="render: output folder for README.md and plots (default: the leaderboard folder)"
    )
    p.add_argument("--source", choices=["reported", "submitted", "verified", "any"], default="reported",
                   help="render: which entries the plots show (best-ranked per task)")  # fmt: skip
    p.add_argument("--task-version", choices=["v0", "v1", "v2"],
                   help="render: the task version the plots show (default v1, the paper's task); "
                   "study, cross-eval: the version measured (default v2)")  # fmt: skip
    p.add_argument("--write", metavar="FILE.md",
                   help="study: refresh the study block of this markdown file instead of printing the tables")  # fmt: skip
    p.add_argument("--paper", help="import-paper: the paper's per-seed results (paper-results.json)")
    p.add_argument("--result", help="import-released: the eval result of uhg:crossq_live.onnx")
    p.set_defaults(func=run)

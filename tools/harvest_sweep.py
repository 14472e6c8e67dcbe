"""Copy a sweep's finished seeds into the repository, so that a long study loses nothing when stopped.

    python tools/harvest_sweep.py runs/study --dest docs/data/runs

For every task+agent+preset of the sweep with finished seeds it re-merges the finished seeds into
``result.json`` and copies that, ``run.json`` and each finished seed's ``eval.json``, ``train.json``
and ``policy.onnx`` to ``DEST/<task>/<agent>-<preset>/``. Files already there with the same bytes
are left alone (the merged result is copied only with new seeds); nothing is deleted, and a seed is
copied only once its evaluation is complete.
It then prints the `getup-bench submit` command for each group that gained seeds, with
``--replaces`` naming the group's entry already on the leaderboards (its seeds are a subset).
With ``--submit NAME`` it runs them instead (``--verify``: and re-evaluates each new entry's
policies), then renders the leaderboards once. ``--figure PNG`` draws the harvested seeds'
selection checks over training.

    python tools/harvest_sweep.py runs/study --submit "my lab (CrossQ cpu-rise)" --verify
"""

from __future__ import annotations

import argparse
import shutil
import sys
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

from getup_bench.leaderboard import store
from getup_bench.leaderboard.submit import SubmissionError
from getup_bench.leaderboard.verify import VerificationError
from getup_bench.results import ResultError
from getup_bench.sweep.collect import is_finished, merge_groups
from getup_bench.sweep.manifest import Manifest, ManifestError
from getup_bench.sweep.spec import RunKey

SEED_FILES = ("eval.json", "train.json", "policy.onnx")


def _copy(src: Path, dst: Path) -> bool:
    """Copy ``src`` to ``dst`` (written beside, then renamed) unless ``dst`` has the same bytes."""
    if dst.exists() and dst.read_bytes() == src.read_bytes():
        return False
    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp = dst.with_name(dst.name + ".tmp")
    shutil.copyfile(src, tmp)
    tmp.replace(dst)
    return True


def _entry_with_seeds(task: str, preset: str, seeds: set[int], entries: list[dict]) -> str | None:
    """The id of an entry of ``task`` and ``preset`` whose seeds are a subset of ``seeds``."""
    for e in entries:
        got = {s["seed"] for s in e.get("seeds", [])}
        if e["task"]["id"] == task and e["agent"]["preset"] == preset and got and got < seeds:
            return e["entry_id"]
    return None


@dataclass(frozen=True)
class Submission:
    """What to submit for a group that gained seeds."""

    result: Path
    policies: Path
    replaces: str | None

    def command(self, name: str = "NAME") -> str:
        cmd = f"getup-bench submit {self.result} --policies {self.policies} --name {name}"
        return cmd + (f" --replaces {self.replaces}" if self.replaces else "")


def harvest(sweep: Path, dest: Path, leaderboards: Path) -> list[Submission]:
    """Copy the finished seeds; returns the submissions of the groups that changed."""
    m = Manifest.load(sweep)
    done: dict[tuple[str, str, str], list[RunKey]] = defaultdict(list)
    for key in m.records:
        if is_finished(key, sweep):
            done[key.group].append(key)
    merged = merge_groups([k for keys in done.values() for k in keys], sweep)
    entries = store.all_entries(leaderboards)
    commands = []
    for group, keys in sorted(done.items()):
        task, agent, preset = group
        src, out = keys[0].group_dir(sweep), dest / task / f"{agent}-{preset}"
        changed = [name for name in ("run.json",) if _copy(src / name, out / name)]
        for k in sorted(keys):
            for name in SEED_FILES:
                if (src / f"seed-{k.seed}" / name).exists() and _copy(
                    src / f"seed-{k.seed}" / name, out / f"seed-{k.seed}" / name
                ):
                    changed.append(f"seed-{k.seed}/{name}")
        seeds_changed = any(c.startswith("seed-") for c in changed)
        # a re-merge differs in its time stamp alone: copy it only with new seeds
        if (seeds_changed or not (out / "result.json").exists()) and _copy(merged[group], out / "result.json"):
            changed.append("result.json")
        seeds = sorted(k.seed for k in keys)
        print(f"{task} {agent}-{preset}: seeds {seeds}, {len(changed)} file(s) new or changed")
        if seeds_changed:
            commands.append(Submission(out / "result.json", out, _entry_with_seeds(task, preset, set(seeds), entries)))
    return commands


def submit_all(subs: list[Submission], leaderboards: Path, name: str, verify: bool) -> None:
    """Submit each harvested group (replacing its earlier entry), optionally verify, render once."""
    from getup_bench.leaderboard.render import render_all
    from getup_bench.leaderboard.submit import submit
    from getup_bench.leaderboard.verify import verify as reevaluate

    for sub in subs:
        done = submit(sub.result, leaderboards, name=name, policies_dir=sub.policies, replaces=sub.replaces,
                      render=False)  # fmt: skip
        replaced = f", replaces {sub.replaces}" if sub.replaces else ""
        print(f"submitted {done.entry_id} ({done.task}{replaced})")
        if verify:
            v = reevaluate(done.entry_id, leaderboards, render=False)
            print(f"{done.entry_id}: " + ("verified" if v.passed else "not verified: " + "; ".join(v.gaps)))
    if subs:
        render_all(leaderboards)


def draw_training(sweep: Path, dest: Path, figure: Path) -> None:
    """The selection checks of the sweep's seeds copied to ``dest`` (its earlier sweep files' too)."""
    from getup_bench.sweep.curves import write_selection_checks

    m = Manifest.load(sweep)
    title = f"{m.name}: selection checks of the finished seeds"
    if drawn := write_selection_checks(dest, {k.group for k in m.records}, figure, title):
        print(f"wrote {figure} ({drawn} seeds)")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sweep", type=Path, help="the sweep folder (holds sweep.json)")
    ap.add_argument("--dest", type=Path, default=Path("docs/data/runs"), help="default docs/data/runs")
    ap.add_argument("--leaderboards", type=Path, default=store.default_dir(), help="default: leaderboards/")
    ap.add_argument("--submit", metavar="NAME", help="submit each group that gained seeds under this name")
    ap.add_argument("--verify", action="store_true", help="with --submit: re-evaluate each new entry's policies")
    ap.add_argument(
        "--figure", type=Path, metavar="PNG", help="also draw the harvested seeds' selection checks over training here"
    )
    args = ap.parse_args(argv)
    if args.verify and not args.submit:
        print("harvest_sweep: --verify needs --submit NAME (the submitter's name)", file=sys.stderr)
        return 2
    try:
        subs = harvest(args.sweep, args.dest, args.leaderboards)
        if args.submit:
            submit_all(subs, args.leaderboards, args.submit, args.verify)
        if args.figure:
            draw_training(args.sweep, args.dest, args.figure)
    except (ManifestError, ResultError, OSError, SubmissionError, VerificationError, store.LeaderboardError) as exc:
        print(f"harvest_sweep: {exc}", file=sys.stderr)
        return 2
    if not args.submit:
        for sub in subs:
            print(sub.command())
    return 0


if __name__ == "__main__":
    sys.exit(main())

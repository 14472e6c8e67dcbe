"""The sweep manifest ``DIR/sweep.json``: every run's state, attempts, last error and timings."""

from __future__ import annotations

import contextlib
import json
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from getup_bench._io import atomic_write_json, holding
from getup_bench.sweep.spec import Run, RunKey, SweepConfig

if TYPE_CHECKING:
    from getup_bench.agents.base import CheckLine

MANIFEST = "sweep.json"
FORMAT = "getup-bench-sweep/1"
STATES = ("pending", "running", "done", "failed")
ERROR_TAIL_CHARS = 2000
LOG_TAIL_BYTES = 16_384  # a run's progress is read from its log's last lines
ATTEMPT_HEADER = "\n=== "  # begins each attempt's part of a run's log (then its time and command)


class ManifestError(ValueError):
    """A manifest that is unreadable, or a sweep that does not match the one already in DIR."""


@dataclass
class RunRecord:
    """One run's state in the manifest (times are epoch seconds)."""

    run: Run
    state: str = "pending"
    attempts: int = 0  # times started, over every invocation of the sweep
    failures: int = 0  # failed attempts since the run was last (re)queued
    error: str | None = None  # tail of the last failed attempt's output
    started: float | None = None
    finished: float | None = None
    duration_s: float | None = None  # of the attempt that finished it
    log: str | None = None  # relative to the sweep folder

    @property
    def key(self) -> RunKey:
        return self.run.key

    def to_json(self) -> dict[str, Any]:
        k = self.run.key
        return {
            "task": k.task, "agent": k.agent, "preset": k.preset, "seed": k.seed,
            "steps": self.run.steps, "run_args": list(self.run.run_args),
            "base_preset": self.run.base_preset, "sets": list(self.run.sets),
            "state": self.state, "attempts": self.attempts, "failures": self.failures, "error": self.error,
            "started": self.started, "finished": self.finished, "duration_s": self.duration_s, "log": self.log,
        }  # fmt: skip

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> RunRecord:
        run = Run(
            RunKey(d["task"], d["agent"], d["preset"], int(d["seed"])), d["steps"], tuple(d["run_args"]),
            d.get("base_preset"), tuple(d.get("sets", ())),
        )  # fmt: skip
        if d["state"] not in STATES:
            raise ManifestError(f"{run.key.label}: unknown state {d['state']!r}")
        return cls(
            run, d["state"], int(d["attempts"]), int(d["failures"]), d.get("error"),
            d.get("started"), d.get("finished"), d.get("duration_s"), d.get("log"),
        )  # fmt: skip


@dataclass
class Manifest:
    """All runs of a sweep folder, saved atomically after every change."""

    out_dir: Path
    name: str
    records: dict[RunKey, RunRecord] = field(default_factory=dict)
    created: float = field(default_factory=time.time)
    meta: dict[str, Any] = field(default_factory=dict)
    # the runs of the last sweep file run here, in its order; None for a manifest written before
    # plans were kept. Records outside it stay (their results are still in the folder) but are
    # not what `sweep status` and the report count.
    plan: list[RunKey] | None = None

    @property
    def path(self) -> Path:
        return self.out_dir / MANIFEST

    @property
    def plan_keys(self) -> set[RunKey] | None:
        return None if self.plan is None else set(self.plan)

    def outside_plan(self) -> list[RunRecord]:
        """Records of earlier sweep files that the last one no longer lists."""
        keys = self.plan_keys
        return [] if keys is None else [r for k, r in sorted(self.records.items()) if k not in keys]

    @classmethod
    def load(cls, out_dir: str | Path) -> Manifest:
        out_dir = Path(out_dir)
        path = out_dir / MANIFEST
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise ManifestError(f"no sweep in {out_dir} ({MANIFEST} not found)") from None
        except (OSError, json.JSONDecodeError) as exc:
            raise ManifestError(f"cannot read {path}: {exc}") from None
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise ManifestError(f"{path} is not a getup-bench sweep manifest ({FORMAT})")
        try:
            recs = [RunRecord.from_json(d) for d in data["runs"]]
            plan = None if data.get("plan") is None else [RunKey(t, a, p, int(s)) for t, a, p, s in data["plan"]]
        except (KeyError, TypeError, ValueError) as exc:
            raise ManifestError(f"{path}: malformed run entry ({exc!r})") from None
        return cls(
            out_dir,
            data["name"],
            {r.key: r for r in recs},
            data.get("created", time.time()),
            data.get("meta", {}),
            plan,
        )

    @classmethod
    def open(cls, out_dir: str | Path, config: SweepConfig) -> Manifest:
        """The manifest of ``out_dir`` with the runs of ``config`` added (a new one if none).

        A run already in the folder must have the same steps and run_args, or mixing budgets
        under one result would go unnoticed.
        """
        out_dir = Path(out_dir)
        m = cls.load(out_dir) if (out_dir / MANIFEST).exists() else cls(out_dir, config.name)
        clashes = []
        for run in config.runs:
            rec = m.records.get(run.key)
            if rec is None:
                m.records[run.key] = RunRecord(run)
            elif rec.run != run:
                clashes.append(
                    f"{run.key.label}: folder has steps={rec.run.steps} run_args={list(rec.run.run_args)}, "
                    f"now steps={run.steps} run_args={list(run.run_args)}"
                )
        if clashes:
            raise ManifestError(
                f"{out_dir} holds a sweep with other settings for {len(clashes)} run(s); use another --out "
                "or the same settings:\n  " + "\n  ".join(clashes[:10])
            )
        m.name, m.plan = config.name, [run.key for run in config.runs]
        return m

    def save(self) -> Path:
        runs = sorted(self.records.values(), key=lambda r: r.key)
        return atomic_write_json(
            self.path,
            {
                "format": FORMAT,
                "name": self.name,
                "created": self.created,
                "updated": time.time(),
                "counts": self.counts(),
                "meta": self.meta,
                "plan": None if self.plan is None else [[k.task, k.agent, k.preset, k.seed] for k in self.plan],
                "runs": [r.to_json() for r in runs],
            },
        )

    def counts(self) -> dict[str, int]:
        """Runs per state, of the plan (of every record for a manifest without one)."""
        c = Counter(r.state for r in self.select(self.plan_keys))
        return {s: c.get(s, 0) for s in STATES}

    def select(self, keys: set[RunKey] | None = None, state: str | None = None) -> list[RunRecord]:
        return sorted(
            (
                r
                for k, r in self.records.items()
                if (keys is None or k in keys) and (state is None or r.state == state)
            ),
            key=lambda r: r.key,
        )

    def eta_s(self, workers: int, keys: set[RunKey] | None = None) -> float | None:
        """Time left for the runs not done, over ``workers``, at the finished runs' pace: seconds
        per training step where every run's budget is known (those of its own group where one of
        them is done, else of every finished run; less the steps a running run's log reports
        done), else seconds per run (``None`` before the first run ends)."""
        recs = self.select(keys)
        done = [(r, t) for r in recs if r.state == "done" and (t := self.run_time(r)) is not None]
        left = [r for r in recs if r.state in ("pending", "running")]
        if not done:
            return None
        budgets = {r.key: _budget(r.run) for r in [*(r for r, _ in done), *left]}
        if not all(budgets.values()):
            return sum(t for _, t in done) / len(done) * len(left) / max(1, workers)
        seconds, steps = Counter(), Counter()
        for r, t in done:
            seconds[r.key.group] += t
            steps[r.key.group] += budgets[r.key]
        pace = sum(seconds.values()) / sum(steps.values())
        left_s = sum(
            (seconds[g] / steps[g] if (g := r.key.group) in steps else pace)
            * max(0, budgets[r.key] - (self.steps_done(r) or 0))
            for r in left
        )
        return left_s / max(1, workers)

    def run_time(self, rec: RunRecord) -> float | None:
        """A finished run's train + evaluation time as its ``eval.json`` records it (every attempt
        of a resumed seed, also of a run copied in from elsewhere); the sweep's timing of its last
        attempt where that is missing."""
        from getup_bench.sweep.collect import read_eval

        try:
            wall = read_eval(rec.key, self.out_dir).get("wall_time_s")
        except (OSError, ValueError):
            wall = None
        return float(wall) if isinstance(wall, int | float) else rec.duration_s

    def _log_tail(self, rec: RunRecord) -> str | None:
        """The last lines of a running run's log (None: not running, or no log)."""
        if rec.state != "running" or rec.log is None:
            return None
        try:
            with (self.out_dir / rec.log).open("rb") as f:
                f.seek(max(0, f.seek(0, 2) - LOG_TAIL_BYTES))
                return f.read().decode(errors="replace")
        except OSError:
            return None

    def steps_done(self, rec: RunRecord) -> int | None:
        """The training steps a running run has logged so far (None: not running, or no line yet)."""
        if (tail := self._log_tail(rec)) is None:
            return None
        from getup_bench.agents.base import last_progress

        # a log holds every attempt; the last attempt's header comes after the earlier ones' lines
        progress = last_progress(tail.rsplit(ATTEMPT_HEADER, 1)[-1])
        return progress[0] if progress else None

    def last_check(self, rec: RunRecord) -> CheckLine | None:
        """A running run's last model-selection check in its log (an earlier attempt's counts too: a
        resumed run keeps its checks), or None."""
        if (tail := self._log_tail(rec)) is None:
            return None
        from getup_bench.agents.base import last_check

        return last_check(tail)


def _budget(run: Run) -> int | None:
    """The training steps of ``run``: its own, else its preset's (None if that is unknown)."""
    if run.steps is not None:
        return run.steps
    from getup_bench.agents import AgentError, get_agent

    try:
        preset = get_agent(run.key.agent).preset(run.base_preset or run.key.preset)
    except (AgentError, ImportError):  # an agent or preset this install lacks
        return None
    steps = preset.get("steps") if isinstance(preset, dict) else getattr(preset, "steps", None)
    return int(steps) if steps else None


@contextlib.contextmanager
def exclusive(out_dir: Path) -> Iterator[None]:
    """Hold an exclusive lock on the sweep folder (one sweep process per folder at a time)."""
    with holding(out_dir / ".sweep.lock", wait=False) as held:
        if not held:
            raise ManifestError(f"another sweep is running in {out_dir} (it holds {out_dir}/.sweep.lock)")
        yield


def is_locked(out_dir: Path) -> bool:
    """Whether a sweep process holds ``out_dir`` now."""
    lock_file = out_dir / ".sweep.lock"
    if not lock_file.exists():  # no sweep ever ran here; probing must not create the folder
        return False
    with holding(lock_file, wait=False) as held:
        return not held


def format_duration(s: float | None) -> str:
    if s is None:
        return "?"
    s = int(round(s))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}h{m:02d}m" if h else (f"{m}m{sec:02d}s" if m else f"{sec}s")

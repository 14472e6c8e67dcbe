"""Sweeps: protocols, sweep files, resume after a kill, retries, merging, report, local and Ray engines."""

from __future__ import annotations

import json
import os
import runpy
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from getup_bench.results import load_result
from getup_bench.sweep import (
    CliRunner,
    Manifest,
    ManifestError,
    Run,
    RunFailed,
    RunKey,
    SweepConfig,
    SweepConfigError,
    config_from_dict,
    grid,
    load_config,
    parse_seeds,
    protocol_config,
    protocol_tasks,
    run_sweep,
)
from getup_bench.tasks import task_ids

TASKS = ["GetUp-Bez1-v0", "GetUp-LOO-Wolfgang-v0"]
CLI_TASKS = ["GetUp-Bez1-v0", "GetUp-Wolfgang-v0"]  # sweeps in a subprocess build these two banks only


@pytest.fixture(autouse=True)
def _fake_banks(monkeypatch):
    """In-process merges record a stand-in bank hash instead of building the seven banks."""
    from getup_bench.results import wiring

    monkeypatch.setattr(wiring, "bank_hash", lambda spec, robot: "ab" * 8)


# A stand-in for `getup-bench run` (same arguments, same files): writes a valid one-seed result to
# OUT/<task>/<agent>-<preset>/seed-<k>/eval.json. FAKE_SLEEP delays it, FAKE_FAIL makes runs of the
# tasks it names fail.
FAKE_RUN = textwrap.dedent(
    """
    import argparse, os, sys, time

    def write_eval(task, agent, preset, seed, out, steps=200):
        from getup_bench._io import atomic_write_json
        from getup_bench.tasks import get_spec

        root = os.path.join(out, task, f"{agent}-{preset}")
        settings = {"agent": agent, "preset": preset, "task": task, "steps": steps, "backend": "mujoco",
                    "device": "cpu", "hyperparameters": {"lr": 0.001}, "eval_episodes": 10}
        atomic_write_json(os.path.join(root, "run.json"), settings)
        per = {}
        for i, r in enumerate(get_spec(task).eval_robots):
            k = (seed * 7 + i * 13) % 11
            per[r] = {"success_rate": k / 10, "successes": k, "episodes": 10, "time_to_stand_mean_s": None}
        ev = {"seed": seed, "env_steps": steps, "wall_time_s": 0.1, "per_robot": per}
        return atomic_write_json(os.path.join(root, f"seed-{seed}", "eval.json"), ev)

    if __name__ == "__main__":
        p = argparse.ArgumentParser()
        p.add_argument("command")
        for a in ("--agent", "--preset", "--task", "--out"):
            p.add_argument(a)
        p.add_argument("--seeds", type=int)
        p.add_argument("--steps", type=int)
        args, extra = p.parse_known_args()
        assert args.command == "run", args.command
        print("fake run", args, extra, flush=True)
        time.sleep(float(os.environ.get("FAKE_SLEEP", "0")))
        if args.task in os.environ.get("FAKE_FAIL", "").split(","):
            print("boom: this run always fails", file=sys.stderr)
            sys.exit(3)
        write_eval(args.task, args.agent, args.preset, args.seeds, args.out)
    """
)


@pytest.fixture(scope="module")
def fake_run(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("fake") / "fake_run.py"
    path.write_text(FAKE_RUN)
    return path


@pytest.fixture(scope="module")
def write_eval(fake_run):
    return runpy.run_path(str(fake_run))["write_eval"]


def small(seeds=(0, 1), **kw) -> SweepConfig:
    return SweepConfig("small", grid(TASKS, ["zero"], ["default"], seeds, steps=200, **kw))


class Recorder:
    """An in-process runner: writes the fake result; fails for ``fail`` keys; counts calls."""

    def __init__(self, write_eval, fail: set[RunKey] = frozenset()) -> None:
        self.write_eval, self.fail, self.calls = write_eval, fail, []

    def __call__(self, run, out_dir, env):
        self.calls.append(run.key)
        if run.key in self.fail:
            raise RunFailed(f"{run.key.label}: exit code 3", "Traceback ...\nValueError: injected failure")
        k = run.key
        return Path(self.write_eval(k.task, k.agent, k.preset, k.seed, str(out_dir)))


# -- definitions ---------------------------------------------------------------------------------


def test_parse_seeds():
    assert parse_seeds("0-9") == tuple(range(10))
    assert parse_seeds("3, 0-1,1") == (0, 1, 3)
    assert parse_seeds([2, 1]) == (1, 2) and parse_seeds(4) == (4,)
    for bad in ("9-0", "a", "", "1,,2", [1.5], True, -1, [-2], []):
        with pytest.raises(SweepConfigError, match="seeds"):
            parse_seeds(bad)


def test_paper_protocols_cover_the_study():
    spec, loo, scale = (
        protocol_tasks("paper-specialists"),
        protocol_tasks("paper-loo"),
        protocol_tasks("paper-scaling"),
    )
    assert (len(spec), len(loo), len(scale)) == (7, 7, 14)
    v1 = {f: [t for t in task_ids(f) if t.endswith("-v1")] for f in ("specialist", "loo", "scale")}
    assert spec == v1["specialist"] and loo == v1["loo"] and scale == v1["scale"]
    assert all(t.startswith("GetUp-Scale-") for t in scale) and sum("Diverse3" in t for t in scale) == 2
    cfg = protocol_config("paper-all", "crossq", "paper", steps=1000)
    assert len(cfg.runs) == 280 and {r.key.seed for r in cfg.runs} == set(range(10))
    assert protocol_tasks("paper-all") == spec + loo + scale
    assert all(t.endswith("-v1") for t in protocol_tasks("paper-all"))  # the paper's task by default
    assert protocol_tasks("paper-loo", "v2") == [t.replace("-v1", "-v2") for t in loo]
    cfg_v2 = config_from_dict(
        {"task_version": "v2", "grid": [{"tasks": ["family:all"]}]}, "x", {"agent": "zero"}
    )
    assert {r.key.task for r in cfg_v2.runs} == {"GetUp-All-v2"}
    assert cfg.runs[0].cli_args("/o") == [
        "run", "--agent", "crossq", "--preset", "paper", "--task", "GetUp-Bez1-v1", "--seeds", "0",
        "--steps", "1000", "--out", "/o",
    ]  # fmt: skip
    with pytest.raises(SweepConfigError, match="unknown protocol"):
        protocol_tasks("paper-everything")
    with pytest.raises(SweepConfigError, match="no '-'"):
        protocol_config("paper-loo", "cross-q")


def test_sweep_file_grid_and_runs(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text(
        textwrap.dedent(
            """
            agents = ["crossq"]
            seeds = "0-2"
            steps = 5000

            [[grid]]
            tasks = ["paper-specialists", "GetUp-All-v0"]
            presets = ["fast", "paper"]

            [[runs]]
            task = "GetUp-LOO-Bez1-v0"
            agent = "sac"
            seed = 7
            steps = 100
            run_args = ["--eval-episodes", "5"]
            """
        )
    )
    cfg = load_config(f)
    assert cfg.name == "mine"
    assert len(cfg.runs) == 8 * 2 * 3 + 1
    last = cfg.runs[-1]
    assert last.key == RunKey("GetUp-LOO-Bez1-v0", "sac", "default", 7)
    assert (last.steps, last.run_args) == (100, ("--eval-episodes", "5"))
    assert {r.steps for r in cfg.runs[:-1]} == {5000}
    # command-line values fill what the file leaves out; the file wins
    cfg2 = config_from_dict(
        {"grid": [{"tasks": ["GetUp-Bez1-v0"]}], "seeds": [3]}, "x", {"agent": "zero", "seeds": [0, 1]}
    )
    assert [r.key for r in cfg2.runs] == [RunKey("GetUp-Bez1-v0", "zero", "default", 3)]
    # no preset named: each agent's own default
    cfg3 = config_from_dict({"agents": ["crossq", "fastsac"], "seeds": 0, "grid": [{"tasks": ["GetUp-Bez1-v0"]}]}, "x")
    assert [r.key.preset for r in cfg3.runs] == ["paper", "gpu"]


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"grid": [{"tasks": ["GetUp-Bez9-v0"]}], "agent": "zero"}, r"grid\[0\]\.tasks\[0\]: unknown task id 'GetUp-Bez9-v0'.*Did you mean"),
        ({"grid": [{"tasks": ["GetUp-Bez1-v0"]}]}, "no agent given"),
        ({"grid": [{"tasks": ["GetUp-Bez1-v0"], "agent": "zero", "seed": 1}]}, r"unknown key\(s\) seed"),
        ({"runs": [{"task": "GetUp-Bez1-v0", "agent": "zero", "seeds": "1-x"}]}, r"runs\[0\]\.seeds: bad --seeds '1-x'"),
        ({"runs": [{"task": "GetUp-Bez1-v0", "agent": "zero", "steps": 0}]}, "steps is a positive integer"),
        ({"agent": "zero"}, "defines no runs"),
        ({"agent": "zero", "grid": [{"tasks": ["GetUp-Bez1-v0"], "steps": 10}], "runs": [{"task": "GetUp-Bez1-v0", "seed": 0}]},
         "defined twice with different settings"),
        ({"grid": [{"tasks": ["family:nope"], "agent": "zero"}]}, "no task family 'nope'"),
        ({"tasks": ["GetUp-Bez1-v0"]}, r"unknown key\(s\) tasks"),
        ({"grid": [{"tasks": ["GetUp-Bez1-v0"], "agent": "crossq", "preset": "cpu", "set": {"gama": 0.9}}]},
         r"grid\[0\]: --set gama: crossq has no hyperparameter 'gama'. Did you mean: gamma"),
        ({"grid": [{"tasks": ["GetUp-Bez1-v0"], "agent": "crossq", "preset": "cpu", "set": {"gamma": "high"}}]},
         r"grid\[0\]: --set gamma='high': expected"),
        ({"grid": [{"tasks": ["GetUp-Bez1-v0"], "agent": "crossq", "preset": "cpu", "set": {"lift_end": 0}}]},
         r"grid\[0\]: lift_share=0.6, lift_end=0"),
        ({"grid": [{"tasks": ["GetUp-Bez1-v0"], "agent": "crossq", "preset": "cpu", "set": []}]}, "set is a table of hyperparameters"),
        ({"grid": [{"tasks": ["GetUp-Bez1-v0"], "agent": "crossq", "run_args": ["--set", "gamma=0.9"]}]},
         r"grid\[0\]\.run_args: hyperparameter changes go in a set table"),
    ],
)  # fmt: skip
def test_sweep_file_errors(data, match):
    with pytest.raises(SweepConfigError, match=match):
        config_from_dict(data, "bad.toml")


def test_sweep_set_table_names_the_run_folder_the_run_writes():
    """A ``set`` table becomes ``--set`` pairs, and the key's preset is the label `getup-bench run`
    gives the run folder for them, so the sweep finds the run's eval.json."""
    from getup_bench.agents import get_agent

    data = {
        "agent": "crossq", "seeds": "1", "steps": 600_000,
        "grid": [
            {"tasks": ["GetUp-Scale-Wolfgang-k2-v2"], "preset": "cpu-rise",
             "set": {"select_every": 40_000, "lift_end": 400_000}},
            {"tasks": ["GetUp-Wolfgang-v2"], "preset": "cpu-rise"},
        ],
    }  # fmt: skip
    scaled, plain = config_from_dict(data, "study.toml").runs
    agent = get_agent("crossq")
    agent.set_overrides(["lift_end=400000", "select_every=40000"], "cpu-rise")
    assert scaled.key.preset == agent.preset_label("cpu-rise") and scaled.key.preset.startswith("cpu-rise+")
    assert (scaled.base_preset, scaled.sets) == ("cpu-rise", ("lift_end=400000", "select_every=40000"))
    assert scaled.cli_args("/o") == [
        "run", "--agent", "crossq", "--preset", "cpu-rise", "--task", "GetUp-Scale-Wolfgang-k2-v2", "--seeds",
        "1", "--steps", "600000", "--set", "lift_end=400000", "--set", "select_every=40000", "--out", "/o",
    ]  # fmt: skip
    assert (plain.key.preset, plain.base_preset, plain.sets) == ("cpu-rise", None, ())
    # the command line's --set pairs give the same runs as the file's table
    cli = protocol_config(
        "paper-loo", "crossq", "cpu-rise", seeds=[1], sets=["select_every=40000", "lift_end=400000"]
    )
    assert {r.key.preset for r in cli.runs} == {
        scaled.key.preset
    } and cli.name == f"paper-loo:crossq-{scaled.key.preset}"
    # the manifest keeps what the runs need
    from getup_bench.sweep.manifest import RunRecord

    assert RunRecord.from_json(RunRecord(scaled).to_json()).run == scaled


def test_sweep_file_not_toml(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("agents = [\n")
    with pytest.raises(SweepConfigError, match=r"bad\.toml: not valid TOML"):
        load_config(f)
    with pytest.raises(SweepConfigError, match="not found"):
        load_config(tmp_path / "missing.toml")


def test_cli_dry_run_and_errors(tmp_path, capsys):
    from getup_bench.cli import main

    assert main(["sweep", "paper-all", "--agent", "zero", "--dry-run", "--out", str(tmp_path)]) == 0
    assert "280 runs, 0 done, 280 to run" in capsys.readouterr().out
    changed = ["sweep", "paper-loo", "--agent", "crossq", "--preset", "cpu-rise", "--seeds", "1", "--dry-run"]
    assert main([*changed, "--set", "lift_end=1200000", "--out", str(tmp_path)]) == 0
    assert "GetUp-LOO-Bez1-v1/crossq-cpu-rise+" in capsys.readouterr().out
    for argv, match in [
        (["sweep", "paper-loo"], "needs --agent"),
        (["sweep", "paper-loo", "--agent", "zero", "--preset", "nope"], "unknown preset 'nope'"),
        (["sweep", "paper-loo", "--agent", "zeroo"], "unknown agent 'zeroo'"),
        (["sweep", "paper-lo", "--agent", "zero"], "unknown protocol 'paper-lo'"),
        (["sweep", "paper-loo", "--agent", "zero", "--task-version", "v9"], "one of v0, v1, v2; got 'v9'"),
        (["sweep", "status"], "usage: getup-bench sweep status DIR"),
        (["sweep", "status", str(tmp_path / "none")], "no sweep in"),
        (["sweep", "paper-loo", "--agent", "zero", "--seeds", "5-1"], "the end is below the start"),
        (["sweep", "paper-loo", "--agent", "crossq", "--preset", "cpu", "--set", "gama=1"], "no hyperparameter 'gama'"),
        (["sweep", "paper-loo", "--agent", "zero", "--run-args=--set steps=2"], "go in a set table"),
    ]:
        assert main(argv) == 2
        assert match in capsys.readouterr().err


# -- local engine, injected runner ---------------------------------------------------------------


def test_local_sweep_merges_reports_and_is_idempotent(tmp_path, write_eval):
    rec = Recorder(write_eval)
    out = run_sweep(small(), tmp_path, workers=2, runner=rec, progress=False)
    assert out.counts == {"pending": 0, "running": 0, "done": 4, "failed": 0} and out.ran == 4
    assert sorted(rec.calls) == sorted(r.key for r in small().runs)
    for task in TASKS:
        res = load_result(tmp_path / task / "zero-default" / "result.json")
        assert [s["seed"] for s in res["seeds"]] == [0, 1]
        assert res["task"]["id"] == task and res["agent"]["preset"] == "default"
        assert all(row["n_seeds"] == 2 for row in res["summary"].values())
    report = (tmp_path / "report.md").read_text()
    assert (
        "4 done, 0 failed" in report
        and "GetUp-LOO-Wolfgang-v0 | zero-default | 2 | wolfgang (zero-shot)" in report
    )
    m = Manifest.load(tmp_path)
    assert {r.attempts for r in m.records.values()} == {1}
    assert all(r.duration_s is not None and r.state == "done" for r in m.records.values())
    # run time is what each seed's eval.json records (every attempt of a resumed seed), not the
    # sweep's timing of the last attempt; a seed without it falls back to that timing
    from getup_bench.sweep.report import write_report

    evals = sorted(tmp_path.glob("*/*/seed-*/eval.json"))
    for path, wall in zip(evals, (3600.0, 3600.0, 3600.0, None), strict=True):
        ev = json.loads(path.read_text())
        path.write_text(json.dumps({**ev, "wall_time_s": wall}))
    last = next(r for r in m.records.values() if r.key.eval_path(tmp_path) == evals[-1])
    last.duration_s = 1800.0
    assert "- run time: 3h30m in total, 52m30s per run on average" in write_report(m).read_text()

    # a second invocation runs nothing and changes no result file
    mtimes = {p: p.stat().st_mtime_ns for p in tmp_path.glob("*/*/seed-*/eval.json")}
    again = run_sweep(small(), tmp_path, workers=2, runner=rec, progress=False, report=False)
    assert again.ran == 0 and again.skipped == 4 and len(rec.calls) == 4
    assert {p: p.stat().st_mtime_ns for p in mtimes} == mtimes

    # adding seeds runs only the new ones; a deleted eval.json is run again
    (tmp_path / TASKS[0] / "zero-default" / "seed-0" / "eval.json").unlink()
    third = run_sweep(small(seeds=(0, 1, 2)), tmp_path, workers=2, runner=rec, progress=False, report=False)
    assert sorted(rec.calls[4:]) == sorted([RunKey(TASKS[0], "zero", "default", 0), RunKey(TASKS[0], "zero", "default", 2),
                                            RunKey(TASKS[1], "zero", "default", 2)])  # fmt: skip
    assert third.counts["done"] == 6
    assert len(load_result(tmp_path / TASKS[1] / "zero-default" / "result.json")["seeds"]) == 3

    # the same folder with another budget is refused
    with pytest.raises(ManifestError, match="other settings"):
        run_sweep(SweepConfig("x", grid(TASKS, ["zero"], ["default"], (0,), steps=999)), tmp_path, runner=rec)


def test_status_and_report_count_the_last_sweep_file_only(tmp_path, write_eval, capsys):
    """A folder that ran an earlier file keeps its records, but status and report count the plan."""
    from getup_bench.cli.sweep import cmd_report, cmd_status

    run_sweep(small(), tmp_path, workers=2, runner=Recorder(write_eval), progress=False, report=False)
    narrow = SweepConfig("narrow", grid(TASKS[:1], ["zero"], ["default"], (1, 2), steps=200))
    out = run_sweep(narrow, tmp_path, workers=1, runner=Recorder(write_eval), progress=False)
    assert out.counts == {"pending": 0, "running": 0, "done": 2, "failed": 0} and out.skipped == 1
    m = Manifest.load(tmp_path)
    assert m.name == "narrow" and m.plan == [r.key for r in narrow.runs] and len(m.records) == 5
    assert sorted(r.key.seed for r in m.outside_plan()) == [0, 0, 1]
    cmd_status(tmp_path)
    shown = capsys.readouterr().out
    assert "2/2 done, 0 running, 0 failed, 0 pending" in shown
    assert "and 3 finished run(s) of earlier sweep files, not in this one (their results stay)\n" in shown
    cmd_report(tmp_path)
    assert "- runs: 2 (2 done, 0 failed" in (tmp_path / "report.md").read_text()
    m.outside_plan()[0].state = "pending"  # an earlier file's run that never finished
    m.save()
    cmd_status(tmp_path)
    assert "and 2 finished run(s) of earlier sweep files, not in this one (their results stay); 1 more they listed did not finish" in capsys.readouterr().out
    m.outside_plan()[0].state = "done"
    m.save()
    # a manifest written before plans were kept counts every record
    data = json.loads(m.path.read_text())
    del data["plan"]
    m.path.write_text(json.dumps(data))
    assert Manifest.load(tmp_path).plan is None and Manifest.load(tmp_path).counts()["done"] == 5


def test_report_tests_the_scaling_trend(tmp_path, write_eval):
    scale = ["GetUp-Scale-Wolfgang-k1-v0", "GetUp-Scale-Wolfgang-k2-v0", "GetUp-Scale-Wolfgang-k3-v0"]
    cfg = SweepConfig("scale", grid(scale, ["zero"], ["default"], (0, 1, 2), steps=200))
    run_sweep(cfg, tmp_path, workers=2, runner=Recorder(write_eval), progress=False)
    report = (tmp_path / "report.md").read_text()
    section = report[report.index("## Scaling trend") :]
    assert section.index("zero-default:") < section.index("| Wolfgang | 1, 2, 3 | 9 |")
    assert "paper (reported):" in section and "| Wolfgang | 1, 2, 3, 4, 5, 6 | 60 | +6.7 |" in section


def test_report_draws_one_curve_for_a_schedule_scaled_by_k(tmp_path, write_eval):
    """Runs whose preset a set table changes per k stay one agent in the trend, and the LOO run
    stands in for k = 6 (the same training set)."""
    cfg = config_from_dict(
        {
            "agent": "zero", "seeds": "0-1",
            "grid": [
                {"tasks": ["GetUp-Scale-Wolfgang-k1-v0"]},
                {"tasks": ["GetUp-Scale-Wolfgang-k2-v0"], "set": {"steps": 2}},
                {"tasks": ["GetUp-LOO-Wolfgang-v0"], "set": {"steps": 6}},
            ],
        },
        "study.toml",
    )  # fmt: skip
    assert len({r.key.preset for r in cfg.runs}) == 3
    run_sweep(cfg, tmp_path, workers=2, runner=Recorder(write_eval), progress=False)
    section = (tmp_path / "report.md").read_text().split("## Scaling trend")[1]
    assert "zero-default:" in section and "| Wolfgang | 1, 2, 6 | 6 |" in section
    assert "zero-default+" not in section and "k = 1 is not in this folder" not in section


def test_report_says_where_k1_is_measured_when_the_sweep_lacks_it(tmp_path, write_eval):
    """A study without the k = 1 runs (its specialist stands in) says so beside its trend."""
    cfg = SweepConfig("scale", grid(["GetUp-Scale-Wolfgang-k2-v0", "GetUp-LOO-Wolfgang-v0"], ["zero"], ["default"], (0, 1), steps=200))
    run_sweep(cfg, tmp_path, workers=2, runner=Recorder(write_eval), progress=False)
    section = (tmp_path / "report.md").read_text().split("## Scaling trend")[1]
    assert "| Wolfgang | 2, 6 | 4 |" in section
    assert "zero-default, Wolfgang: k = 1 is not in this folder. It trains as the `GetUp-OP3Rot` specialist" in section


def test_report_plots_the_finished_seeds_selection_checks(tmp_path, write_eval):
    run_sweep(small(), tmp_path, workers=2, runner=Recorder(write_eval), progress=False)
    assert "selection_checks.png" not in (tmp_path / "report.md").read_text()  # no seed has checks
    from getup_bench.sweep.report import write_report

    seed_dir = tmp_path / TASKS[0] / "zero-default" / "seed-0"
    checks = [{"steps": 100, "stood": 3, "episodes": 20}, {"steps": 200, "stood": 9, "episodes": 20}]
    (seed_dir / "train.json").write_text(json.dumps({"selection": {"selected_steps": 200, "checks": checks}}))
    report = write_report(Manifest.load(tmp_path)).read_text()
    assert "![training: selection checks](plots/selection_checks.png)" in report
    assert (tmp_path / "plots" / "selection_checks.png").read_bytes().startswith(b"\x89PNG")


def test_runs_start_in_the_order_the_file_lists_them(tmp_path, write_eval):
    data = {"agent": "zero", "seeds": "1", "grid": [{"tasks": ["GetUp-Wolfgang-v0", "GetUp-Bez1-v0"]}]}
    rec = Recorder(write_eval)
    run_sweep(config_from_dict(data, "order.toml"), tmp_path, workers=1, runner=rec, progress=False, report=False)
    assert [k.task for k in rec.calls] == ["GetUp-Wolfgang-v0", "GetUp-Bez1-v0"]


def test_failing_run_is_retried_then_reported(tmp_path, write_eval):
    bad = RunKey(TASKS[1], "zero", "default", 1)
    rec = Recorder(write_eval, fail={bad})
    logged = []
    out = run_sweep(small(), tmp_path, workers=2, retries=2, runner=rec, progress=False, log=logged.append)
    assert out.failed == [bad] and out.counts["done"] == 3 and out.counts["failed"] == 1
    assert rec.calls.count(bad) == 3 and len(rec.calls) == 6
    m = Manifest.load(tmp_path)
    r = m.records[bad]
    assert (r.state, r.attempts, r.failures) == ("failed", 3, 3) and "injected failure" in r.error
    assert sum("retrying" in x for x in logged) == 2 and any("FAILED after 3" in x for x in logged)
    assert "## Failed runs" in (tmp_path / "report.md").read_text()
    # the task with a failed seed still gets a result from its finished seed
    assert [
        s["seed"] for s in load_result(tmp_path / TASKS[1] / "zero-default" / "result.json")["seeds"]
    ] == [0]
    # --skip-failed leaves it; a plain rerun gives it a fresh set of retries
    assert run_sweep(small(), tmp_path, runner=rec, retries=0, retry_failed=False, progress=False).ran == 0
    assert len(rec.calls) == 6
    rec.fail = set()
    assert run_sweep(small(), tmp_path, runner=rec, retries=0, progress=False).ran == 1
    assert Manifest.load(tmp_path).records[bad].attempts == 4


def test_one_sweep_per_folder(tmp_path, write_eval):
    from getup_bench.sweep.manifest import exclusive

    with exclusive(tmp_path), pytest.raises(ManifestError, match="another sweep is running"):
        run_sweep(small(), tmp_path, runner=Recorder(write_eval), progress=False)


def test_is_locked_sees_a_running_sweep_and_creates_nothing(tmp_path):
    from getup_bench.sweep.manifest import exclusive, is_locked

    out = tmp_path / "sweep"
    assert not is_locked(out) and not out.exists()
    with exclusive(out):
        assert is_locked(out)
    assert not is_locked(out)


# -- the real subprocess path: CLI, kill and resume, Ray -----------------------------------------


def _cli(*args: str, env: dict | None = None, **kw) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "getup_bench", "sweep", *args],
        env={**os.environ, **(env or {})},
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
        **kw,
    )


def _wait_for(cond, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = cond()
        if got:
            return got
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def _live_runs(out: Path) -> list[int]:
    """Pids of processes whose command line names the sweep folder ``out``."""
    pids = []
    for d in Path("/proc").iterdir():
        try:
            if d.name.isdigit() and str(out).encode() in (d / "cmdline").read_bytes():
                pids.append(int(d.name))
        except OSError:
            continue
    return pids


def _manifest(path: Path) -> dict | None:
    try:
        return json.loads((path / "sweep.json").read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def test_kill_and_resume_loses_and_repeats_nothing(tmp_path, fake_run):
    """Kill the sweep's process group (-9) after the first run finished; restart; nothing finished runs twice."""
    out = tmp_path / "sw"
    env = {"GETUP_BENCH_SWEEP_COMMAND": f"{sys.executable} {fake_run}", "FAKE_SLEEP": "1.5"}
    f = tmp_path / "kill.toml"
    f.write_text(f"agents = ['zero']\nseeds = '0-4'\nsteps = 200\n[[grid]]\ntasks = {CLI_TASKS!r}\n")
    args = [str(f), "--workers", "2", "--out", str(out), "--no-progress"]
    p = _cli(*args, env=env)
    try:
        first = _wait_for(
            lambda: (m := _manifest(out)) and m["counts"]["done"] >= 1 and m, 60, "a finished run"
        )
    finally:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()
    done_before = {(r["task"], r["seed"]) for r in first["runs"] if r["state"] == "done"}
    assert 1 <= len(done_before) < 10

    def finished() -> dict[tuple[str, int], int]:
        paths = out.glob("*/*/seed-*/eval.json")
        return {(p.parent.parent.parent.name, int(p.parent.name[5:])): p.stat().st_mtime_ns for p in paths}

    evals = finished()
    assert set(evals) >= done_before
    if sys.platform.startswith("linux"):  # runs die with their sweep (no orphans writing into the folder)
        _wait_for(lambda: not _live_runs(out), 5, "the killed sweep's runs to exit")
        assert finished() == evals

    status = subprocess.run(
        [sys.executable, "-m", "getup_bench", "sweep", "status", str(out)], capture_output=True, text=True
    )
    assert status.returncode == 0 and "no sweep process holds" in status.stdout

    p2 = _cli(*args, env=env | {"FAKE_SLEEP": "0"})
    log, _ = p2.communicate(timeout=120)
    assert p2.returncode == 0, log
    m = json.loads((out / "sweep.json").read_text())
    assert m["counts"]["done"] == 10
    by = {(r["task"], r["seed"]): r for r in m["runs"]}
    for k in evals:
        assert by[k]["attempts"] == 1, f"{k} ran again"
        path = out / k[0] / "zero-default" / f"seed-{k[1]}" / "eval.json"
        assert path.stat().st_mtime_ns == evals[k], f"{k} was rewritten"
    assert all(r["attempts"] in (1, 2) for r in m["runs"])
    assert sum(r["attempts"] == 2 for r in m["runs"]) <= 2  # at most the in-flight runs repeat
    for task in CLI_TASKS:
        assert [s["seed"] for s in load_result(out / task / "zero-default" / "result.json")["seeds"]] == [
            0,
            1,
            2,
            3,
            4,
        ]
    assert "10 done, 0 failed" in (out / "report.md").read_text()


def test_runner_subprocess_failure_tail_and_timeout(tmp_path, fake_run):
    run = small().runs[0]
    r = CliRunner(command=(sys.executable, str(fake_run)))
    with pytest.raises(RunFailed, match=r"exit code 3[\s\S]*boom: this run always fails"):
        r(run, tmp_path, {"FAKE_FAIL": run.key.task})
    with pytest.raises(RunFailed, match="timed out after 0.5 s"):
        CliRunner(command=(sys.executable, str(fake_run)), timeout_s=0.5)(run, tmp_path, {"FAKE_SLEEP": "30"})
    assert r(run, tmp_path) == run.key.eval_path(tmp_path)
    assert "fake run" in (tmp_path / "logs" / run.key.task / "zero-default" / "seed-0.log").read_text()


def test_ray_engine(tmp_path, fake_run):
    ray = pytest.importorskip("ray", reason="ray is not installed (pip install 'getup-bench[ray]')")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        bad = RunKey(TASKS[0], "zero", "default", 1)
        cmd = (sys.executable, str(fake_run))
        failing = CliRunner(command=cmd, env=(("FAKE_FAIL", bad.task),))
        out = run_sweep(small(seeds=(1,)), tmp_path, engine="ray", runner=failing, retries=1, progress=False,
                        log=lambda s: None)  # fmt: skip
        assert out.failed == [bad] and out.counts["done"] == 1
        r = Manifest.load(tmp_path).records[bad]
        assert (r.state, r.attempts) == ("failed", 2) and "boom: this run always fails" in r.error
        # resume on Ray: the failed run and the new seeds run, the finished one does not
        out = run_sweep(small(), tmp_path, engine="ray", runner=CliRunner(command=cmd), progress=False)
        assert out.counts["done"] == 4 and out.ran == 3 and Manifest.load(tmp_path).meta["workers"] == 2
        assert {
            k.seed: r.attempts for k, r in Manifest.load(tmp_path).records.items() if k.task == TASKS[1]
        } == {0: 1, 1: 1}
        assert len(load_result(tmp_path / TASKS[0] / "zero-default" / "result.json")["seeds"]) == 2
    finally:
        ray.shutdown()


def test_real_cli_sweep(tmp_path):
    """The whole path: `getup-bench sweep` -> `getup-bench run` (zero agent, 2 evaluation episodes)."""
    out = tmp_path / "real"
    f = tmp_path / "two.toml"
    # and one run with a changed preset: its folder is the changed preset's label
    f.write_text(
        f'[[grid]]\ntasks = {CLI_TASKS!r}\n[[runs]]\ntask = "GetUp-Bez1-v0"\nseed = 0\nset = {{ steps = 1 }}\n'
    )
    args = [str(f), "--agent", "zero", "--seeds", "0-1", "--workers", "2", "--out", str(out),
            "--run-args=--eval-episodes 2 --no-progress", "--no-progress"]  # fmt: skip
    p = _cli(*args)
    log, _ = p.communicate(timeout=180)
    assert p.returncode == 0, log
    assert "5/5 done (5 ran now, 0 already done), 0 failed" in log
    changed = load_result(out / "GetUp-Bez1-v0" / "zero-default+993b3adb" / "result.json")
    assert [s["seed"] for s in changed["seeds"]] == [0]
    for task in CLI_TASKS:
        res = load_result(out / task / "zero-default" / "result.json")
        assert [s["seed"] for s in res["seeds"]] == [0, 1]
        assert (
            res["extra"]["merged_by"] == "getup-bench sweep" and res["extra"]["eval_episodes_per_robot"] == 2
        )
        robot = res["task"]["eval_robots"][0]
        assert res["summary"][robot]["n_seeds"] == 2 and res["seeds"][0]["per_robot"][robot]["episodes"] == 2
        ev = json.loads((out / task / "zero-default" / "seed-0" / "eval.json").read_text())
        assert res["banks"][robot] == ev["per_robot"][robot]["bank_hash"]
    report = (out / "report.md").read_text()
    assert "| GetUp-Bez1-v0 | zero-default | 2 | bez1 |" in report and "paper" in report
    again = _cli(*args)
    log, _ = again.communicate(timeout=120)
    assert again.returncode == 0 and "(0 ran now, 5 already done)" in log, log
    status = subprocess.run(
        [sys.executable, "-m", "getup_bench", "sweep", "status", str(out)], capture_output=True, text=True
    )
    assert "5/5 done, 0 running, 0 failed, 0 pending" in status.stdout


def test_the_study_file_scales_the_recipe_by_training_robots():
    """studies/cross-morphology-v2.toml: every run is cpu-rise with k x (300k transitions, lift off at
    200k, selection every 20k, a 200k replay buffer), k the task's training robots (docs/sweeps.md
    states this budget)."""
    from getup_bench.agents import get_agent
    from getup_bench.tasks import get_spec

    cfg = load_config(Path(__file__).parents[1] / "studies" / "cross-morphology-v2.toml")
    base = get_agent("crossq").preset("cpu-rise")
    assert len(cfg.runs) == 55  # k = 1 of the scaling curve is the OP3Rot specialist's runs; k = 2, 3 have 3 seeds
    for run in cfg.runs:
        k = len(get_spec(run.key.task).train_robots)
        changed = dict(pair.split("=") for pair in run.sets)
        steps = run.steps or base.steps
        lift_end = int(changed.get("lift_end", base.lift_end))
        select_every = int(changed.get("select_every", base.select_every))
        buffer_size = int(changed.get("buffer_size", base.buffer_size))
        assert (run.key.agent, run.base_preset or run.key.preset) == ("crossq", "cpu-rise")
        assert (steps, lift_end, select_every, buffer_size) == (
            k * base.steps, k * base.lift_end, k * base.select_every, k * base.buffer_size
        ), run.key.label


def test_running_runs_report_their_logged_steps(tmp_path, capsys):
    """A running run's progress is the last progress line of its log's last attempt: status shows
    it and the ETA counts only the steps left."""
    from getup_bench.agents.base import ProgressBar
    from getup_bench.cli.sweep import cmd_status

    done, running, pending = (Run(RunKey(f"GetUp-{r}-v2", "crossq", "cpu", 1), steps=1000) for r in ("Bez1", "Bez2", "Bez3"))
    m = Manifest.open(tmp_path, SweepConfig("progress", [done, running, pending]))
    m.records[done.key].state, m.records[done.key].duration_s = "done", 100.0
    rec = m.records[running.key]
    rec.state, rec.log = "running", "logs/bez2.log"
    log = tmp_path / rec.log
    log.parent.mkdir()
    bar = ProgressBar(1000, "crossq seed 1", enabled=False)
    bar.log_every_s = 0.0  # as into a log file, not a terminal: one line per update
    log.write_text("\n=== 2026-12-24 10:00:00 getup-bench run ...\ncrossq seed 1: 900/1000 steps (90%), 9 steps/s\n")
    assert m.steps_done(rec) == 900
    with log.open("a") as f:  # a second attempt, resumed, before its first line
        f.write("\n=== 2026-12-24 11:00:00 getup-bench run ...\n")
    assert m.steps_done(rec) is None and m.eta_s(workers=1) == pytest.approx(0.1 * 2000)
    capsys.readouterr()
    bar.update(300)  # what ProgressBar logs is what the sweep reads back
    with log.open("a") as f:
        f.write(capsys.readouterr().err)
    assert m.steps_done(rec) == 300 and m.eta_s(workers=1) == pytest.approx(0.1 * (700 + 1000))
    assert m.steps_done(m.records[pending.key]) is None
    m.save()
    cmd_status(tmp_path)
    assert "running  GetUp-Bez2-v2/crossq-cpu/seed-1  attempt 0, at 300 steps of 1,000 (30%)\n" in capsys.readouterr().out
    # the last selection check, as the run notes it (one of an earlier attempt counts: the checkpoint keeps it)
    assert m.last_check(rec) is None
    from getup_bench.agents.base import CheckLine

    bar.note(str(CheckLine(200, 14, 20, 16, 100)))
    with log.open("a") as f:
        f.write(capsys.readouterr().err + "\n=== 2026-12-24 12:00:00 getup-bench run ...\n")
    assert m.last_check(rec) == CheckLine(200, 14, 20, 16, 100)
    cmd_status(tmp_path)
    assert "attempt 0; last check 14/20 at 200 (best 16 at 100)" in capsys.readouterr().out


def test_eta_follows_the_training_steps_left(tmp_path):
    """Runs of k x the budget take k x as long: the ETA counts steps, not runs."""
    short = Run(RunKey("GetUp-Bez1-v2", "crossq", "cpu", 1), steps=300_000)
    long = Run(RunKey("GetUp-LOO-Bez1-v2", "crossq", "cpu", 1), steps=1_800_000)
    default = Run(RunKey("GetUp-Bez2-v2", "crossq", "cpu", 1))  # the preset's 300k
    m = Manifest.open(tmp_path, SweepConfig("eta", [short, long, default]))
    assert m.eta_s(workers=2) is None
    m.records[short.key].state, m.records[short.key].duration_s = "done", 3000.0
    assert m.eta_s(workers=2) == pytest.approx((18_000 + 3000) / 2)
    odd = Run(RunKey("GetUp-Bez3-v2", "nobody", "x", 1))  # unknown budget: seconds per run instead
    m = Manifest.open(tmp_path / "b", SweepConfig("eta", [short, long, odd]))
    m.records[short.key].state, m.records[short.key].duration_s = "done", 3000.0
    assert m.eta_s(workers=1) == pytest.approx(2 * 3000)


def test_eta_takes_each_groups_own_pace_and_copied_runs_wall_time(tmp_path):
    """A group with a finished run is timed at its own pace, the others at every finished run's;
    a run copied in without the sweep's timing counts with its eval.json's wall time."""
    one = Run(RunKey("GetUp-Bez1-v2", "crossq", "cpu", 1), steps=300_000)
    loo1, loo2 = (Run(RunKey("GetUp-LOO-Bez1-v2", "crossq", "cpu", s), steps=1_800_000) for s in (1, 2))
    other = Run(RunKey("GetUp-LOO-Bez2-v2", "crossq", "cpu", 1), steps=1_800_000)
    m = Manifest.open(tmp_path, SweepConfig("pace", [one, loo1, loo2, other]))
    m.records[one.key].state, m.records[one.key].duration_s = "done", 3000.0  # 0.01 s a step
    m.records[loo1.key].state = "done"  # copied in: no duration, 0.005 s a step in its eval.json
    seed = loo1.key.seed_dir(tmp_path)
    seed.mkdir(parents=True)
    (seed / "eval.json").write_text(json.dumps({"seed": 1, "wall_time_s": 9000.0, "per_robot": {
        "Bez1": {"successes": 1, "episodes": 2}}}))
    assert m.run_time(m.records[loo1.key]) == 9000.0
    pooled = (3000.0 + 9000.0) / 2_100_000
    assert m.eta_s(workers=1) == pytest.approx(9000.0 + pooled * 1_800_000)

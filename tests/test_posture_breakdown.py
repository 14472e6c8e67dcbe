"""tools/posture_breakdown.py: counts by start posture and ending, and one-line errors for bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from getup_bench.agents.baselines import ZeroPolicy
from getup_bench.tasks.banks import POSTURES


@pytest.fixture(scope="module")
def tool(load_script):
    return load_script("tools/posture_breakdown.py")


def test_counts_every_evaluation_state_once(tool, tmp_path, capsys):
    policy = ZeroPolicy().export_onnx(tmp_path / "zero.onnx")
    out = tmp_path / "counts.json"
    assert tool.main(["--task", "GetUp-Sigmaban-v2", "--out", str(out), f"zero={policy}"]) == 0
    row = json.loads(out.read_text())["rows"]["zero"]["sigmaban"]
    breakdown = row["breakdown"]
    assert set(breakdown) == set(POSTURES)
    assert sum(sum(b.values()) for b in breakdown.values()) == row["episodes"] == 100
    assert sum(b["stood"] for b in breakdown.values()) == row["successes"] == 0
    assert "| zero | sigmaban |" in capsys.readouterr().out


def test_a_bad_policy_fails_before_any_evaluation(tool, tmp_path, capsys):
    good = ZeroPolicy().export_onnx(tmp_path / "zero.onnx")
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a model")
    out = tmp_path / "counts.json"
    argv = ["--task", "GetUp-Sigmaban-v2", "--out", str(out), f"a={good}", f"b={bad}"]
    assert tool.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("posture_breakdown: ") and "bad.onnx: not an ONNX model" in err and "\n" not in err
    assert not out.exists()
    assert tool.main(["--task", "GetUp-Nobody-v2", "a=zoo:4a4dcc81:s0"]) == 2
    assert "unknown task id 'GetUp-Nobody-v2'" in capsys.readouterr().err


def test_crouch_starts_tell_a_policy_that_rises_from_one_that_does_not(tool, tmp_path, capsys):
    zero = ZeroPolicy().export_onnx(tmp_path / "zero.onnx")
    riser = Path(__file__).resolve().parents[1] / "docs/data/runs/GetUp-Sigmaban-v2/crossq-cpu+62d9762b/seed-1/policy.onnx"
    out = tmp_path / "counts.json"
    argv = ["--task", "GetUp-Sigmaban-v2", "--crouches", "6", "--out", str(out), f"zero={zero}", f"riser={riser}"]
    assert tool.main(argv) == 0
    data = json.loads(out.read_text())
    assert data["starts"] == "crouch_bank(seed=0, size=6)"
    assert data["rows"]["riser"]["sigmaban"]["successes"] == data["rows"]["riser"]["sigmaban"]["episodes"] == 6
    assert data["rows"]["zero"]["sigmaban"]["successes"] < 6
    with pytest.raises(SystemExit):
        tool.main(["--task", "GetUp-Sigmaban-v2", "--crouches", "-3", f"zero={zero}"])
    assert "--crouches -3: give a number of posed states >= 1" in capsys.readouterr().err


# a seed that stands from supine starts rises from seats and from leaning-back squats; a prone-only
# seed (about 45 % held-out: the prone way up only) from neither, even with its feet under it
@pytest.mark.parametrize(
    "flag, run, riser, prone_only",
    [("--sits", "crossq-cpu+62d9762b", 1, 4), ("--squats", "crossq-cpu+4d8138c2", 1, 2)],
)
def test_posed_starts_tell_the_seeds_that_stand_from_the_back_from_the_prone_only_ones(tool, tmp_path, flag, run, riser, prone_only):
    runs = Path(__file__).resolve().parents[1] / "docs/data/runs/GetUp-Sigmaban-v2" / run
    out = tmp_path / "counts.json"
    argv = ["--task", "GetUp-Sigmaban-v2", flag, "4", "--out", str(out)]
    assert tool.main([*argv, f"riser={runs / f'seed-{riser}/policy.onnx'}", f"prone_only={runs / f'seed-{prone_only}/policy.onnx'}"]) == 0
    data = json.loads(out.read_text())
    assert data["starts"] == {"--sits": "sit", "--squats": "squat"}[flag] + "_bank(seed=0, size=4)"
    assert data["rows"]["riser"]["sigmaban"]["successes"] == 4
    assert data["rows"]["prone_only"]["sigmaban"]["successes"] == 0
    with pytest.raises(SystemExit):
        tool.main([*argv, "--crouches", "4", "a=b.onnx"])


def test_the_lift_stands_a_seated_prone_only_seed_up(tool, tmp_path, capsys):
    runs = Path(__file__).resolve().parents[1] / "docs/data/runs/GetUp-Sigmaban-v2/crossq-cpu+4d8138c2"
    policy = f"prone_only={runs / 'seed-2/policy.onnx'}"  # 44 %: stays seated from every seat
    for lift, stood in ((0.0, 0), (0.9, 4)):
        out = tmp_path / f"lift{lift}.json"
        assert tool.main(["--task", "GetUp-Sigmaban-v2", "--sits", "4", "--lift", str(lift), "--out", str(out), policy]) == 0
        data = json.loads(out.read_text())
        assert data["lift_share"] == lift and data["rows"]["prone_only"]["sigmaban"]["successes"] == stood
    with pytest.raises(SystemExit):
        tool.main(["--task", "GetUp-Sigmaban-v2", "--lift", "1.5", policy])
    assert "--lift 1.5: give a share of the robot's weight in [0, 1]" in capsys.readouterr().err

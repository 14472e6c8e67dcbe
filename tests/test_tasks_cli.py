"""``getup-bench tasks`` and ``getup-bench banks`` (build, import) and the ``bank_file`` env kwarg."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest

from getup_bench.cli import main
from getup_bench.robots import builtin
from getup_bench.tasks import TASKS
from getup_bench.tasks.banks import Bank, BankError, load_or_build
from getup_bench.tasks.envs import GetUpEnv, GetUpVectorEnv, make_core
from getup_bench.tasks.semantics import V0

TINY = 16  # same tiny training banks as test_task_registry (shared session cache)


def run(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


# --- tasks -------------------------------------------------------------------------------------


def test_tasks_list(capsys):
    rc, out, _ = run(capsys, "tasks", "list")
    assert rc == 0
    rows = [line.split() for line in out.splitlines() if line.startswith("GetUp-")]
    assert [r[0] for r in rows] == list(TASKS)
    loo = next(r for r in rows if r[0] == "GetUp-LOO-Wolfgang-v0")
    assert loo[1:] == ["loo", "Bez1,OP3Rot,Bez2,Bez3,Sigmaban,Nugus", "all", "7", "Wolfgang"]


def test_tasks_list_family_and_json(capsys):
    rc, out, _ = run(capsys, "tasks", "list", "--family", "scale", "--task-version", "v1")
    assert rc == 0 and sum(line.startswith("GetUp-Scale-") for line in out.splitlines()) == 14
    assert "GetUp-All-v1" not in out and "-v0 " not in out
    rc, out, _ = run(capsys, "tasks", "list", "--family", "loo", "--json")
    specs = json.loads(out)
    assert [s["id"] for s in specs] == [i for i, s in TASKS.items() if s.family == "loo"]
    assert {s["semantics"] for s in specs} == {"v0", "v1", "v2"}
    assert all(s["hash"] == TASKS[s["id"]].hash for s in specs)
    with pytest.raises(SystemExit):
        main(["tasks", "list", "--family", "nope"])


def test_tasks_show(capsys):
    spec = TASKS["GetUp-Scale-Sigmaban-k3-v0"]
    rc, out, _ = run(capsys, "tasks", "show", spec.id)
    assert rc == 0
    assert spec.hash in out and spec.description in out
    assert "OP3Rot,Bez3,Wolfgang" in out  # train robots
    assert f"terminate_gyro       {V0.terminate_gyro}" in out and "taps                 (1, 11, 25)" in out
    assert "servo_gain ±0.1" in out and "DR (eval)      none" in out
    assert "1024 states per robot, seed 0" in out and "100 states per robot, seed 1000000" in out
    rc, out, _ = run(capsys, "tasks", "show", spec.id, "--assets", "uhg")
    assert spec.with_assets("uhg").hash in out and spec.hash not in out


def test_tasks_show_json_and_unknown(capsys):
    rc, out, _ = run(capsys, "tasks", "show", "GetUp-Procedural-v0", "--json")
    data = json.loads(out)
    assert data["hash"] == TASKS["GetUp-Procedural-v0"].hash
    assert data["procedural"] == {"num_morphologies": 64, "seed": 0}
    assert data["semantics_constants"]["max_steps"] == 100
    rc, _, err = run(capsys, "tasks", "show", "GetUp-LOO-Wolfgan-v0")
    assert rc == 2 and "Did you mean: GetUp-LOO-Wolfgang-v0" in err


# --- banks build -------------------------------------------------------------------------------


def _summary_rows(out: str) -> list[list[str]]:
    return [
        line.split() for line in out.splitlines() if line.split() and line.split()[-1] in ("built", "cached", "shipped")
    ]


def test_banks_build_robot(capsys):
    args = ("banks", "build", "--robot", "bez1", "--split", "train", "--train-size", "12")
    rc, out, err = run(capsys, *args)
    assert rc == 0
    (row,) = _summary_rows(out)
    assert row[:3] == ["bez1", "train", "12"] and row[-1] == "built"
    assert "bank bez1/train" in err  # tqdm progress bar
    robot = builtin("bez1")
    bank = load_or_build(robot, "train", 0, 12)
    assert row[-2] == bank.hash
    shares = [float(x.rstrip("%")) for x in row[3:6]]
    assert abs(sum(shares) - 100) <= 2  # prone + supine + side
    rc, out, _ = run(capsys, *args, "--json")
    (s,) = json.loads(out)
    assert s["status"] == "cached" and s["bank_hash"] == bank.hash and s["states"] == 12
    assert len(s["head_height_p5_p50_p95"]) == 3


def test_banks_build_task_both_splits(capsys):
    # eval: Bez1's 100-state evaluation bank (shared with test_task_registry::test_api_eval_split)
    rc, out, _ = run(capsys, "banks", "build", "GetUp-Bez1-v0", "--train-size", str(TINY))
    assert rc == 0
    rows = _summary_rows(out)
    assert [r[:3] for r in rows] == [["bez1", "train", str(TINY)], ["bez1", "eval", "100"]]
    assert rows[1][-1] == "shipped"
    spec = TASKS["GetUp-Bez1-v0"]
    assert rows[1][-2] == load_or_build(builtin("bez1"), "eval", spec.banks.eval_seed, 100).hash


def test_banks_build_task_robots(capsys):
    rc, out, _ = run(
        capsys, "banks", "build", "GetUp-Scale-Wolfgang-k2-v0", "--split", "train", "--train-size", "16"
    )
    assert rc == 0
    assert [r[0] for r in _summary_rows(out)] == ["bez2", "sigmaban"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (("banks", "build"), "TASK id or --robot"),
        (("banks", "build", "GetUp-Bez1-v0", "--robot", "bez1"), "TASK id or --robot"),
        (("banks", "build", "--robot", "wolfgan"), "did you mean wolfgang"),
        (("banks", "build", "GetUp-Bez9-v0"), "unknown task id"),
        (("banks", "build", "--robot", "bez1", "--train-size", "0"), "--train-size"),
    ],
)
def test_banks_build_errors(capsys, argv, message):
    rc, _, err = run(capsys, *argv)
    assert rc == 2 and message in err


# --- banks import and bank_file ----------------------------------------------------------------


@pytest.fixture(scope="module")
def bez1_states():
    """Five settled bez1 states (qpos, ctrl) from a tiny training bank."""
    bank = load_or_build(builtin("bez1"), "train", 0, TINY)
    return bank.qpos[:5].copy(), bank.ctrl[:5].copy()


def test_banks_import_npz_and_use(tmp_path, capsys, bez1_states):
    qpos, ctrl = bez1_states
    src = tmp_path / "my_states.npz"
    np.savez(src, qpos=qpos, ctrl=ctrl)
    rc, out, _ = run(capsys, "banks", "import", str(src), "--robot", "bez1")
    assert rc == 0 and "imported 5 state(s) for bez1" in out
    path = out.split(" -> ", 1)[1].splitlines()[0]
    assert path.endswith("my_states.npz") and "bank_file=" in out
    bank = Bank.from_file(path)
    assert bank.robot == "bez1" and bank.split == "imported" and bank.hash in out
    np.testing.assert_array_equal(bank.qpos, qpos)

    # every episode of the env starts from one of the imported states
    env = GetUpEnv("GetUp-LOO-Wolfgang-v0", split="eval", bank_file=path)
    try:
        assert list(env.core.robot_names) == ["bez1"] and env.core.banks[0].hash == bank.hash
        firsts = {env.reset(seed=s)[0][:5].tobytes() for s in range(12)}
        assert len(firsts) <= 5
    finally:
        env.close()
    venv = GetUpVectorEnv("GetUp-Bez1-v0", num_envs=2, bank_file=path, train_bank_size=TINY)
    try:
        obs, infos = venv.reset(seed=0)
        assert obs.shape == (2, 27) and list(infos["robot"]) == ["bez1", "bez1"]
    finally:
        venv.close()


def test_banks_import_json(tmp_path, capsys, bez1_states):
    qpos, ctrl = bez1_states
    src = tmp_path / "two.json"
    src.write_text(
        json.dumps(
            [{"qpos": q.tolist(), "ctrl": c.tolist()} for q, c in zip(qpos[:2], ctrl[:2], strict=True)]
        )
    )
    rc, out, _ = run(capsys, "banks", "import", str(src), "--robot", "bez1", "--name", "pair")
    assert rc == 0 and "imported 2 state(s)" in out
    path = out.split(" -> ", 1)[1].splitlines()[0]
    assert path.endswith("-pair.npz")
    np.testing.assert_array_equal(Bank.from_file(path).ctrl, ctrl[:2])


def test_bank_file_for_another_robot_or_model(tmp_path, capsys, bez1_states):
    qpos, ctrl = bez1_states
    src = tmp_path / "s.npz"
    np.savez(src, qpos=qpos, ctrl=ctrl)
    rc, out, _ = run(capsys, "banks", "import", str(src), "--robot", "bez1")
    path = out.split(" -> ", 1)[1].splitlines()[0]
    with pytest.raises(BankError, match="not one of"):
        make_core("GetUp-Wolfgang-v0", 1, bank_file=path)
    bank = Bank.from_file(path)
    bank.model_hash = "0" * 16
    stale = tmp_path / "stale.npz"
    stale.write_bytes(bank.to_bytes())
    with pytest.raises(BankError, match="another model of bez1"):
        make_core("GetUp-Bez1-v0", 1, bank_file=stale)


def _bad_files(tmp_path, qpos, ctrl):
    nan = qpos.copy()
    nan[1, 8] = np.nan
    quat = qpos.copy()
    quat[0, 3:7] = 0.5 * quat[0, 3:7]
    cases = {
        "short.npz": dict(qpos=qpos[:, :-1], ctrl=ctrl),
        "ctrl.npz": dict(qpos=qpos, ctrl=ctrl[:, :3]),
        "count.npz": dict(qpos=qpos, ctrl=ctrl[:2]),
        "nan.npz": dict(qpos=nan, ctrl=ctrl),
        "quat.npz": dict(qpos=quat, ctrl=ctrl),
        "noctrl.npz": dict(qpos=qpos),
    }
    for name, arrays in cases.items():
        np.savez(tmp_path / name, **arrays)
    np.savez(tmp_path / "pickled.npz", qpos=np.array([{"evil": 1}], dtype=object), ctrl=ctrl)
    (tmp_path / "pickle.pkl").write_bytes(pickle.dumps({"qpos": qpos, "ctrl": ctrl}))
    (tmp_path / "nokey.json").write_text(json.dumps([{"qpos": qpos[0].tolist()}]))
    (tmp_path / "ragged.json").write_text(
        json.dumps([{"qpos": [0.0, 1.0], "ctrl": [0.0]}, {"qpos": [0.0], "ctrl": [1]}])
    )
    (tmp_path / "broken.json").write_text("{not json")


@pytest.mark.parametrize(
    ("file", "robot", "message"),
    [
        ("short.npz", "bez1", "qpos must have shape (M, 25)"),
        ("ctrl.npz", "bez1", "ctrl must have shape (M, 18)"),
        ("count.npz", "bez1", "5 states but ctrl has 2"),
        ("nan.npz", "bez1", "NaN or infinite values in state(s) [1]"),
        ("quat.npz", "bez1", "not unit length in state(s) [0]"),
        ("noctrl.npz", "bez1", "missing array(s) ['ctrl']"),
        ("pickled.npz", "bez1", "not a readable .npz"),
        ("pickle.pkl", "bez1", "unsupported file type '.pkl'"),
        ("nokey.json", "bez1", "needs 'qpos' and 'ctrl'"),
        ("ragged.json", "bez1", "equal-length lists"),
        ("broken.json", "bez1", "not valid JSON"),
        ("short.npz", "bez7", "unknown robot 'bez7'"),
        ("absent.npz", "bez1", "no such file"),
        ("short.npz", "wolfgang", "for wolfgang (nq=27)"),
    ],
)
def test_banks_import_errors(tmp_path, capsys, bez1_states, file, robot, message):
    _bad_files(tmp_path, *bez1_states)
    rc, out, err = run(capsys, "banks", "import", str(tmp_path / file), "--robot", robot)
    assert rc == 2 and message in err, err
    assert "imported" not in out


def test_banks_import_bad_name(tmp_path, capsys, bez1_states):
    np.savez(tmp_path / "ok.npz", qpos=bez1_states[0], ctrl=bez1_states[1])
    rc, _, err = run(capsys, "banks", "import", str(tmp_path / "ok.npz"), "--robot", "bez1", "--name", "../x")
    assert rc == 2 and "bank name '../x'" in err


def test_version_and_readme_family_names(capsys):
    import getup_bench

    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0 and capsys.readouterr().out.strip() == f"getup-bench {getup_bench.__version__}"
    for alias, family in (("shared", "all"), ("Scaling", "scale"), ("leave-one-out", "loo")):
        rc, out, _ = run(capsys, "tasks", "list", "--family", alias, "--json")
        assert rc == 0 and {s["family"] for s in json.loads(out)} == {family}

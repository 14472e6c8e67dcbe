"""Differential tests of task v1 against the released UHG environment (upstream 2d64e11).

The released environment runs in its own interpreter (``tests/uhg_driver.py``) and records, per
control step, the physics state before the step, the task state the step reads and what it
returned. v1 is then set to each recorded pre-step state (re-synchronized every step) and stepped
with the same action; observation, reward, termination, truncation and the stand flag must agree.

* On the same engine (the released code under MuJoCo 4.0.1 with noslip 0, as v1 runs), v1 must
  reproduce every step to float32 precision: any difference is task semantics.
* Against the released environment as released (MuJoCo 3.2.2, noslip 1) the entries read from the
  pre-step state must still agree exactly; the physics-dependent ones (q, q̇, gyro) differ by the
  engine alone, bounded here by the measured differences (docs/task-v1.md).

The released code, its start-state caches and policy are needed; without them every test skips.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from getup_bench.backends.mujoco_cpu import MujocoCPUBackend
from getup_bench.tasks import semantics as sem
from getup_bench.tasks.banks import Bank
from getup_bench.tasks.core import GetUpCore
from getup_bench.tasks.spec import NO_RANDOMIZATION

SHARED = Path(__file__).resolve().parents[1].parent / "shared"

UPSTREAM = SHARED / "reference" / "upstream"
POLICY = UPSTREAM / "crossq_live.onnx"
DRIVER = Path(__file__).with_name("uhg_driver.py")
ROBOTS = ("bez1", "op3_rot", "bez2", "bez3", "sigmaban", "wolfgang", "nugus")
# The released code under the engine v1 runs on (its own pins otherwise).
SAME_ENGINE_PINS = ["numpy==1.26.4", "mujoco==4.0.1", "gymnasium==1.0.0", "meshcat==0.3.2", "onnxruntime==1.20.1"]
FROM_STATE = slice(10, 27)  # ctrl, trunk angles, gyro, head height, previous action
PRE_STEP = np.r_[10:18, 21:27]  # read from the pre-step state or the task state: engine-independent


def _set_up(setup: Path) -> dict[str, str]:
    done = subprocess.run(["bash", str(setup)], capture_output=True, text=True, timeout=1200)
    if done.returncode != 0:
        pytest.fail(f"setup of the released environment failed:\n{done.stderr[-2000:]}")
    return dict(line.split("=", 1) for line in done.stdout.split() if "=" in line)


def _imports(python: str, modules: str) -> bool:
    return subprocess.run([python, "-c", f"import {modules}"], capture_output=True, timeout=300).returncode == 0


@pytest.fixture(scope="session")
def released() -> dict[str, str]:
    """Paths of a runnable copy of the released environment: run dir and two interpreters."""
    setup = UPSTREAM / "setup.sh"
    if not setup.exists() or not POLICY.exists():
        pytest.skip(f"released UHG environment not found at {UPSTREAM} (../shared/reference/upstream)")
    env = _set_up(setup)
    if not _imports(env["UHG_PY"], "numpy, mujoco, gymnasium, onnxruntime"):
        # a copy whose install was cut off: setup.sh only checks that its interpreter exists
        shutil.rmtree(Path(env["UHG_PY"]).parents[1])
        env = _set_up(setup)
    same = Path(env["UHG_PY"]).parents[2] / "venv-mujoco4"
    py4 = same / "bin" / "python"
    if py4.exists() and not _imports(str(py4), "numpy, mujoco, gymnasium, onnxruntime"):
        shutil.rmtree(same)
    if not py4.exists():
        subprocess.run([sys.executable, "-m", "venv", str(same)], check=True)
        subprocess.run([str(same / "bin" / "pip"), "install", "-q", *SAME_ENGINE_PINS], check=True, timeout=1200)
    return {"run": env["UHG_RUN"], "py": env["UHG_PY"], "py_mujoco4": str(py4)}


_RECORDS: dict[tuple, dict] = {}


def record(released, tmp_path_factory, robot: str, *, engine: str, count: int, random_actions=False) -> dict:
    """Episodes of the released environment (cached per session)."""
    key = (robot, engine, count, random_actions)
    if key not in _RECORDS:
        out = tmp_path_factory.mktemp("uhg") / f"{robot}.npz"
        py = released["py_mujoco4"] if engine == "same" else released["py"]
        cmd = [py, str(DRIVER), released["run"], robot, str(out), "--policy", str(POLICY), "--count", str(count)]
        if engine == "same":
            cmd += ["--noslip", "0"]
        if random_actions:
            cmd += ["--random-actions", "--steps", "40"]
        subprocess.run(cmd, check=True, capture_output=True, timeout=1200, cwd=out.parent)
        _RECORDS[key] = dict(np.load(out))
    return _RECORDS[key]


def official(released, robot: str):
    from getup_bench.robots import load

    # The run dir's models: bez2's missing torso mesh is the same stand-in box there.
    model_dir = Path(released["run"]) / "unified_humanoid_get_up_env" / "mujoco_simulator" / "model"
    return load(f"uhg:{robot}", assets_dir=model_dir)


def v1_core(robot, qpos, ctrl, n: int) -> GetUpCore:
    bank = Bank(robot.name, robot.model_hash, "imported", 0, "released-cache", qpos, ctrl)
    return GetUpCore(MujocoCPUBackend([robot], n, num_threads=1), [bank], NO_RANDOMIZATION, semantics=sem.V1)


def replay_steps(robot, rec: dict):
    """v1 stepped once from every recorded pre-step state; returns (core, StepResult)."""
    n = len(rec["step"])
    core = v1_core(robot, rec["reset_qpos"], rec["reset_ctrl"], n)
    ids = np.arange(n)
    core.backend.set_state(ids, 0, rec["qpos"], rec["ctrl"], qvel=rec["qvel"], warmstart=rec["warmstart"])
    core.ctrl = rec["pitch_ctrl"].copy()
    core.prev_action = rec["prev_action"].copy()
    core.time_ratio = rec["reset_time_ratio"][rec["episode"]].copy()
    core.steps = rec["step"].astype(np.int64) - 1
    return core, core.step(rec["action"])


def reset_obs(robot, rec: dict) -> np.ndarray:
    n = len(rec["reset_index"])
    core = v1_core(robot, rec["reset_qpos"], rec["reset_ctrl"], n)
    return core.reset(np.arange(n), robots=np.zeros(n, np.int64), bank_index=np.arange(n))


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("actions", ["policy", "random"])
def test_v1_equals_released_code_on_the_same_engine(released, tmp_path_factory, robot, actions):
    rec = record(released, tmp_path_factory, robot, engine="same", count=4, random_actions=actions == "random")
    r = official(released, robot)
    assert np.abs(reset_obs(r, rec) - rec["reset_obs"]).max() < 1e-5, "first observation after reset"
    core, res = replay_steps(r, rec)
    err = np.abs(res.obs - rec["obs"])
    worst = np.unravel_index(err.argmax(), err.shape)
    assert err.max() < 1e-6, f"obs entry {worst[1]} at recorded step {worst[0]}: {err.max():.2e}"  # float32
    assert np.abs(res.reward - rec["reward"]).max() < 1e-9
    assert (res.terminated == rec["done"]).all()
    assert (res.truncated == (rec["truncated"] & ~rec["done"])).all()
    assert (core.stand == rec["stand"]).all()


@pytest.mark.parametrize("robot", ROBOTS)
def test_v1_against_the_released_environment(released, tmp_path_factory, robot):
    rec = record(released, tmp_path_factory, robot, engine="released", count=4)
    r = official(released, robot)
    first = reset_obs(r, rec)
    assert np.abs(first - rec["reset_obs"])[:, PRE_STEP].max() < 1e-5
    core, res = replay_steps(r, rec)
    err = np.abs(res.obs - rec["obs"])
    assert err[:, PRE_STEP].max() < 1e-5, "entries read before the step's physics must agree exactly"
    # MuJoCo 3.2.2 with noslip 1 vs 4.0.1 without, over one 50 ms step. Bounds: 1.5x the largest
    # 95th percentile of any 4 consecutive episodes in 100 per robot (q 0.0093 rad, q̇ 0.21,
    # gyro 0.22 rad/s; docs/task-v1.md).
    q95 = np.quantile(err, 0.95, axis=0)
    assert q95[0:5].max() < 0.015 and q95[5:10].max() < 0.32 and q95[18:21].max() < 0.33, q95.round(4)
    assert np.median(np.abs(res.reward - rec["reward"])) < 1e-3
    assert (res.terminated == rec["done"]).mean() > 0.99
    assert (res.truncated == (rec["truncated"] & ~rec["done"])).mean() > 0.99
    assert (core.stand == rec["stand"]).mean() > 0.99


def released_success(rec: dict) -> np.ndarray:
    last = np.r_[np.flatnonzero(np.diff(rec["episode"])), len(rec["episode"]) - 1]
    return rec["stand"][last]


@pytest.mark.slow
@pytest.mark.parametrize("robot", ROBOTS)
def test_released_policy_success_matches_released_environment(released, tmp_path_factory, robot):
    """Whole episodes from the same 100 start states: success within 5 points (the v1 goal)."""
    from getup_bench.agents.baselines import OnnxPolicy
    from getup_bench.eval.evaluate import run_episodes

    rec = record(released, tmp_path_factory, robot, engine="released", count=100)
    r = official(released, robot)
    n = len(rec["reset_index"])
    core = v1_core(r, rec["reset_qpos"], rec["reset_ctrl"], n)
    policy = OnnxPolicy(POLICY.read_bytes(), action_scale=2 * np.pi)
    ours = run_episodes(core, policy, np.arange(n))["success"]
    theirs = released_success(rec)
    assert abs(ours.mean() - theirs.mean()) <= 0.05, (ours.mean(), theirs.mean())

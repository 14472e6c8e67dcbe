"""Task registry, Gymnasium registration, the family modules and the API test kit over every id."""

from __future__ import annotations

import dataclasses
import os
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import getup_bench
from getup_bench.tasks import (
    ROBOTS,
    TASKS,
    UnknownTaskError,
    all_v0,
    all_v1,
    all_v2,
    get_spec,
    loo_v0,
    loo_v1,
    loo_v2,
    procedural_v0,
    procedural_v1,
    procedural_v2,
    scale_v0,
    scale_v1,
    scale_v2,
    specialist_v0,
    specialist_v1,
    specialist_v2,
    task_ids,
)
from getup_bench.tasks.envs import GetUpEnv, GetUpVectorEnv
from getup_bench.test import APITestError, api_test, vector_api_test

TINY = 16  # training-bank size for the API runs (bank generation dominates the cost)
PAPER_RESULTS_MD = Path(__file__).resolve().parents[1].parent / "shared" / "reference" / "paper-results.md"
FAMILY_MODULES = {
    "specialist": specialist_v0,
    "loo": loo_v0,
    "all": all_v0,
    "scale": scale_v0,
    "procedural": procedural_v0,
}
VERSION_MODULES = {
    "v1": (specialist_v1, loo_v1, all_v1, scale_v1, procedural_v1),
    "v2": (specialist_v2, loo_v2, all_v2, scale_v2, procedural_v2),
}
# One task per family of the newer versions runs the API kit in the default selection (all: slow).
NEWER_SAMPLE = [
    f"{stem}-{v}"
    for v in ("v1", "v2")
    for stem in ("GetUp-Sigmaban", "GetUp-LOO-Wolfgang", "GetUp-All", "GetUp-Scale-Wolfgang-k3", "GetUp-Procedural")
]
API_IDS = [i for i in TASKS if i.endswith("-v0")] + NEWER_SAMPLE
API_IDS += [pytest.param(i, marks=pytest.mark.slow) for i in TASKS if i not in API_IDS]
# Pinned: a change here means a task's meaning changed; bump the task version instead.
# Re-pinned when the training banks became fall-train-v1 (BankSpec.train_generator).
GOLDEN_HASHES = {
    "GetUp-Wolfgang-v0": "1f72981674b4a025",
    "GetUp-LOO-Wolfgang-v0": "4a2fa64823ccd69e",
    "GetUp-All-v0": "760fe403948cc844",
    "GetUp-Scale-Sigmaban-k3-v0": "54048b0e0679ae10",
    "GetUp-Procedural-v0": "03a0bba9fc7c9a85",
    "GetUp-Wolfgang-v1": "d63d7d6feb1e0276",
    "GetUp-Sigmaban-v2": "9b7f293a410fa3ad",
    # v1/v2 tasks with bez2 run its revision 2 (re-pinned when it came)
    "GetUp-Bez2-v1": "06f650148702fe7f",
    "GetUp-All-v1": "389f0eaa909cf6f6",
    "GetUp-Procedural-v2": "979b67b06e527e9f",
}
# The same tasks on the official models (revisions of the built-ins do not apply there).
GOLDEN_UHG_HASHES = {"GetUp-Bez2-v1": "dd26dd979dbdccc0", "GetUp-All-v1": "b122a32f4064790b"}


def _python(code: str) -> str:
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


# --- registry and specs ------------------------------------------------------------------------


def test_thirty_ids_in_five_families_per_version():
    assert len(TASKS) == 90
    for v in ("v0", "v1", "v2"):
        counts = {f: sum(i.endswith(f"-{v}") for i in task_ids(f)) for f in FAMILY_MODULES}
        assert counts == {"specialist": 7, "loo": 7, "all": 1, "scale": 14, "procedural": 1}, v


def test_newer_versions_change_only_the_semantics():
    for task_id, spec in TASKS.items():
        if task_id.endswith("-v0"):
            continue
        v = spec.semantics
        old = TASKS[task_id.removesuffix(f"-{v}") + "-v0"]
        assert dataclasses.replace(spec, id=old.id, semantics="v0", builtin_revisions=()) == old
        assert spec.hash != old.hash


def test_newer_versions_run_bez2_revision_2_on_the_builtin_models():
    for task_id, spec in TASKS.items():
        has_bez2 = "bez2" in {*spec.train_robots, *spec.eval_robots}
        want = (("bez2", 2),) if has_bez2 and spec.semantics != "v0" else ()
        assert spec.builtin_revisions == want, task_id
        assert spec.revision("bez2") == (2 if want else None)
        uhg = spec.with_assets("uhg")  # revisions are for the built-in models only
        assert uhg.revision("bez2") is None
        assert uhg.hash == dataclasses.replace(uhg, builtin_revisions=()).hash
        assert uhg.with_assets("builtin") == spec
    assert {i: get_spec(i, assets="uhg").hash for i in GOLDEN_UHG_HASHES} == GOLDEN_UHG_HASHES


def test_task_robots_follow_the_revisions():
    from getup_bench.robots import builtin
    from getup_bench.tasks.envs import task_robots

    assert task_robots(get_spec("GetUp-Bez2-v1"), "eval") == [builtin("bez2", 2)]
    assert task_robots(get_spec("GetUp-Bez2-v2"), "train") == [builtin("bez2", 2)]
    assert task_robots(get_spec("GetUp-Bez2-v0"), "eval") == [builtin("bez2")]
    spec = get_spec("GetUp-LOO-Wolfgang-v1")
    want = [builtin(n, 2 if n == "bez2" else None) for n in spec.train_robots]
    assert task_robots(spec, "train") == want and builtin("bez2", 2) in want
    assert task_robots(get_spec("GetUp-Wolfgang-v1"), "eval") == [builtin("wolfgang")]


def test_spec_hashes_unique_and_pinned():
    hashes = {s.hash for s in TASKS.values()}
    assert len(hashes) == len(TASKS)
    assert {i: TASKS[i].hash for i in GOLDEN_HASHES} == GOLDEN_HASHES
    # the description is free text, not semantics
    s = TASKS["GetUp-Wolfgang-v0"]
    assert dataclasses.replace(s, description="other words").hash == s.hash


def test_hash_covers_assets_and_semantics():
    s = TASKS["GetUp-LOO-Wolfgang-v0"]
    uhg = s.with_assets("uhg")
    assert uhg.hash != s.hash and uhg.assets == "uhg"
    assert get_spec(s.id, assets="uhg") == uhg
    assert dataclasses.replace(s, banks=dataclasses.replace(s.banks, eval_size=200)).hash != s.hash
    assert dataclasses.replace(s, semantics="v1").hash != s.hash


def test_loo_training_sets():
    for r in ROBOTS:
        s = loo_v0.spec(r)
        assert s.train_robots == tuple(x for x in ROBOTS if x != r)
        assert s.eval_robots == ROBOTS and s.zero_shot_robots == (r,)


def _paper_scaling_table(letter: str) -> dict[str, set[str]]:
    """{"k1": {...}, ..., "Diverse3": {...}} from table E or F of paper-results.md."""
    if not PAPER_RESULTS_MD.exists():
        pytest.skip(f"{PAPER_RESULTS_MD} not found")
    text = PAPER_RESULTS_MD.read_text()
    section = text.split(f"### {letter}.", 1)[1].split("\n### ", 1)[0]
    sets = {}
    for row in re.findall(r"^\| (\d) \| ([^|]+) \| ([^|]+) \|", section, flags=re.M):
        col, k, robots = row
        key = "Diverse3" if "diverse" in k else f"k{int(k)}"
        sets[key] = {x.strip() for x in robots.split(",")}
    assert len(sets) == 7, section
    return sets


@pytest.mark.parametrize(("target", "letter"), [("wolfgang", "E"), ("sigmaban", "F")])
def test_scale_training_sets_match_paper(target, letter):
    for key, robots in _paper_scaling_table(letter).items():
        s = scale_v0.spec(target, key.lower())
        assert set(s.train_robots) == robots, key
        assert target in s.zero_shot_robots and target in s.eval_robots
        assert list(s.train_robots) == [r for r in ROBOTS if r in robots]  # canonical order


@pytest.mark.parametrize("version", ["v0", "v1", "v2"])
@pytest.mark.parametrize("target", ["wolfgang", "sigmaban"])
def test_the_k1_scaling_task_trains_as_its_specialist(target, version):
    """The study lets the specialist's seeds stand in for k = 1 (getup_bench.leaderboard.render
    .scale_points): only the robots evaluated may differ."""
    from getup_bench.leaderboard.naming import scale_specialist, scale_task, specialist_task

    robot = scale_specialist(target, "k1")
    scale, own = get_spec(scale_task(target, "k1", version)), get_spec(specialist_task(robot, version))
    evaluated = {"id", "family", "eval_robots", "zero_shot_robots", "builtin_revisions", "description"}
    for f in dataclasses.fields(scale):
        if f.name not in evaluated:
            assert getattr(scale, f.name) == getattr(own, f.name), f.name
    assert scale.train_robots == own.train_robots == (robot,) and scale.revision(robot) == own.revision(robot)
    assert scale_specialist(target, "k2") is None


def test_unknown_ids_suggest_close_matches():
    with pytest.raises(UnknownTaskError, match="GetUp-LOO-Wolfgang-v0"):
        get_spec("GetUp-LOO-Wolfgan-v0")
    with pytest.raises(gym.error.NameNotFound, match="GetUp-LOO-Wolfgang"):
        gym.make("getup_bench:GetUp-LOO-Wolfgan-v0")
    with pytest.raises(gym.error.NameNotFound, match="GetUp-Scale-Wolfgang-k6"):
        gym.make_vec("GetUp-Scale-Wolfgang-k7-v0", num_envs=2)
    with pytest.raises(gym.error.VersionNotFound, match="`v0`, `v1`, `v2`"):
        gym.make("GetUp-Wolfgang-v3")


# --- Gymnasium registration --------------------------------------------------------------------


def test_v0_is_deprecated_with_a_warning_naming_v1():
    """A user sees our warning for v0 and nothing for v1 (Gymnasium would call v1 out of date)."""
    code = (
        "import warnings, gymnasium as gym\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    for v in ('v0', 'v1', 'v2'):\n"
        f"        gym.make(f'getup_bench:GetUp-LOO-Wolfgang-{{v}}', train_bank_size={TINY}).close()\n"
        "print([(w_.category.__name__, str(w_.message)[:60]) for w_ in w])"
    )
    env = {**os.environ, "PYTHONWARNINGS": "default"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == str(
        [("FutureWarning", "GetUp-LOO-Wolfgang-v0 uses the deprecated task semantics v0,")]
    ), out.stdout


def test_every_id_registered_with_gymnasium():
    for task_id in TASKS:
        es = gym.spec(task_id)
        assert es.entry_point == "getup_bench.tasks.envs:GetUpEnv"
        assert es.vector_entry_point == "getup_bench.tasks.envs:GetUpVectorEnv"
        assert es.kwargs == {"task_id": task_id}
        assert es.max_episode_steps == (100 if task_id.endswith("-v0") else 101)
    assert isinstance(getup_bench.__version__, str) and getup_bench.__version__


def test_import_is_light():
    heavy = ("mujoco", "torch", "getup_bench.tasks.envs", "getup_bench.robots", "getup_bench.tasks.banks")
    code = f"import sys, getup_bench; print([m for m in {heavy!r} if m in sys.modules])"
    assert _python(code) == "[]"


def test_make_in_fresh_interpreter_without_import():
    code = (
        "import sys, gymnasium as gym\n"
        "assert 'getup_bench' not in sys.modules\n"
        f"env = gym.make('getup_bench:GetUp-LOO-Wolfgang-v0', train_bank_size={TINY})\n"
        "obs, info = env.reset(seed=0)\n"
        "print(type(env.unwrapped).__name__, env.unwrapped.task_id, env.spec.max_episode_steps, obs.shape)"
    )
    assert _python(code) == "GetUpEnv GetUp-LOO-Wolfgang-v0 100 (27,)"


def test_make_vec_default_is_our_batched_env():
    venv = gym.make_vec("getup_bench:GetUp-Bez2-v0", num_envs=3, train_bank_size=TINY)
    try:
        assert type(venv) is GetUpVectorEnv and venv.num_envs == 3
        assert venv.spec.kwargs["vectorization_mode"] == "vector_entry_point"
    finally:
        venv.close()
    with pytest.raises(ValueError, match="100 steps"):
        gym.make_vec("GetUp-Bez2-v0", num_envs=2, max_episode_steps=50, train_bank_size=TINY)


# --- family modules ----------------------------------------------------------------------------


def test_family_modules_cover_the_registry():
    ids = [i for m in FAMILY_MODULES.values() for i in m.TASK_IDS]
    assert sorted(ids) == sorted(i for i in TASKS if i.endswith("-v0"))
    for family, m in FAMILY_MODULES.items():
        assert all(TASKS[i].family == family for i in m.TASK_IDS)
        assert m.__name__.endswith("_v0") and callable(m.env) and callable(m.vec_env)
    for v, modules in VERSION_MODULES.items():
        ids = [i for m in modules for i in m.TASK_IDS]
        assert sorted(ids) == sorted(i for i in TASKS if i.endswith(f"-{v}"))
        assert all(m.__name__.endswith(f"_{v}") for m in modules)


def test_family_selectors():
    assert specialist_v0.spec("wolfgang").id == "GetUp-Wolfgang-v0"
    assert specialist_v0.spec(robot="OP3Rot").id == "GetUp-OP3Rot-v0"
    assert loo_v0.spec("Nugus").id == "GetUp-LOO-Nugus-v0"
    assert all_v0.spec().id == "GetUp-All-v0"
    assert procedural_v0.spec().id == "GetUp-Procedural-v0"
    assert scale_v0.spec("wolfgang", 3).id == "GetUp-Scale-Wolfgang-k3-v0"
    assert loo_v1.spec("Nugus").id == "GetUp-LOO-Nugus-v1" and scale_v2.spec("sigmaban", 2).semantics == "v2"
    assert scale_v0.spec(target="sigmaban", k="diverse3").id == "GetUp-Scale-Sigmaban-Diverse3-v0"
    assert {
        scale_v0.spec(t, k).id for t in ("wolfgang", "sigmaban") for k in [*range(1, 7), "diverse3"]
    } == set(scale_v0.TASK_IDS)
    assert loo_v0.spec("bez1", assets="uhg").assets == "uhg"
    with pytest.raises(ValueError, match="wolfgang"):
        loo_v0.spec("wolfgan")
    with pytest.raises(ValueError, match="scaling target"):
        scale_v0.spec("bez1", 2)
    for bad in (0, 7, "k9", True, "many"):
        with pytest.raises(ValueError, match="1..6"):
            scale_v0.spec("wolfgang", bad)


def test_family_env_and_vec_env():
    env = loo_v0.env(robot="wolfgang", train_bank_size=TINY)
    venv = scale_v0.vec_env("sigmaban", 1, num_envs=2, train_bank_size=TINY)
    try:
        assert isinstance(env.unwrapped, GetUpEnv) and env.unwrapped.task_id == "GetUp-LOO-Wolfgang-v0"
        assert env.spec.id == "GetUp-LOO-Wolfgang-v0" and env.spec.max_episode_steps == 100
        assert isinstance(venv, GetUpVectorEnv) and venv.num_envs == 2
        assert venv.task_id == "GetUp-Scale-Sigmaban-k1-v0"
        assert list(venv.core.robot_names) == ["bez3"]
    finally:
        env.close()
        venv.close()


# --- the API test kit over every id ------------------------------------------------------------


def _kwargs(task_id: str) -> dict:
    """Tiny training banks; the procedural task on two of its sampled morphologies (see slow test)."""
    kw: dict = {"train_bank_size": TINY}
    spec = TASKS[task_id]
    if spec.procedural is not None:
        from getup_bench.tasks.envs import task_robots

        kw["robots"] = task_robots(spec, "train")[:2]
    return kw


@pytest.mark.parametrize("task_id", API_IDS)
def test_api_single(task_id):
    env = gym.make(task_id, **_kwargs(task_id))
    try:
        api_test(env, num_steps=110, seed=3)
        robots = {env.reset()[1]["robot"] for _ in range(12)}
        assert robots <= set(env.unwrapped.core.robot_names)
    finally:
        env.close()


@pytest.mark.parametrize("task_id", API_IDS)
def test_api_vector(task_id):
    venv = gym.make_vec(task_id, num_envs=3, **_kwargs(task_id))
    try:
        vector_api_test(venv, num_steps=110, seed=5)
    finally:
        venv.close()


def test_api_eval_split():
    env = gym.make("GetUp-Bez1-v0", split="eval")
    try:
        core = env.unwrapped.core
        assert not core.randomize and len(core.banks[0]) == TASKS["GetUp-Bez1-v0"].banks.eval_size
        api_test(env, num_steps=110, checkers=False)
    finally:
        env.close()


def test_api_user_registered_task():
    base = TASKS["GetUp-Bez2-v0"]
    spec = dataclasses.replace(base, id="GetUp-Bez2-NoDR-v0", train_randomization=base.eval_randomization)
    gym_id = getup_bench.register(spec, "my_lab/GetUp-Bez2-NoDR-v0")
    assert gym.spec(gym_id).kwargs == {"task_id": spec}
    with pytest.raises(ValueError, match="already registered"):
        getup_bench.register(spec, gym_id)
    getup_bench.register(spec, gym_id, force=True)
    env = gym.make(gym_id, train_bank_size=TINY)
    try:
        assert env.unwrapped.spec_task == spec and not env.unwrapped.core.randomize
        api_test(env, num_steps=110)
    finally:
        env.close()
        del gym.registry[gym_id]


@pytest.mark.slow
def test_api_procedural_full():
    for split in ("train", "eval"):
        env = gym.make("GetUp-Procedural-v0", split=split)
        venv = gym.make_vec("GetUp-Procedural-v0", num_envs=4, split=split)
        try:
            assert len(env.unwrapped.core.robots) == (64 if split == "train" else 7)
            api_test(env)
            vector_api_test(venv)
        finally:
            env.close()
            venv.close()


# --- the kit catches broken envs ---------------------------------------------------------------


class _Break(gym.Wrapper):
    """Breaks one part of the contract."""

    def __init__(self, env, how: str):
        super().__init__(env)
        self.how = how
        self.rng = np.random.default_rng()

    def step(self, action):
        if self.how == "nan_ok":
            action = np.nan_to_num(np.asarray(action))
        obs, rew, term, trunc, info = self.env.step(action)
        if self.how == "float64":
            obs = obs.astype(np.float64)
        elif self.how == "no_robot":
            info.pop("robot")
        elif self.how == "no_success" and (term or trunc):
            info.pop("is_success")
        elif self.how == "noisy":
            obs = obs + np.float32(self.rng.normal() * 1e-6)
        return obs, rew, term, trunc, info

    def reset(self, *, seed=None, options=None):
        if self.how == "ignore_seed" and seed is not None:
            seed = 1234
        return self.env.reset(seed=seed, options=options)


@pytest.fixture(scope="module")
def bez2_env():
    env = GetUpEnv("GetUp-Bez2-v0", train_bank_size=TINY)
    yield env
    env.close()


@pytest.mark.parametrize(
    ("how", "match"),
    [
        ("float64", "dtype float64"),
        ("no_robot", "robot"),
        ("no_success", "is_success"),
        ("nan_ok", "NaN action must raise"),
        ("noisy", "same seed"),
        ("limit50", "truncated at step 50"),
        ("ignore_seed", "ignores the seed"),
    ],
)
def test_api_test_catches(bez2_env, how, match):
    env = gym.wrappers.TimeLimit(bez2_env, 50) if how == "limit50" else _Break(bez2_env, how)
    with pytest.raises(APITestError, match=match):
        api_test(env, num_steps=110, checkers=False)


class _BreakFinalObs(gym.vector.VectorWrapper):
    """Drops final_obs, or reports the new episode's first observation as it."""

    def __init__(self, env, how: str):
        super().__init__(env)
        self.how = how

    def step(self, actions):
        obs, rew, term, trunc, infos = self.env.step(actions)
        if self.how == "missing":
            infos.pop("final_obs", None)
        elif "final_obs" in infos:
            infos["final_obs"] = np.asarray(obs).copy()
        return obs, rew, term, trunc, infos


@pytest.mark.parametrize(
    ("how", "match"),
    [("missing", "final_obs"), ("fresh", "final_obs must be the ended episode's last observation")],
)
def test_vector_api_test_catches_a_wrong_final_obs(how, match):
    venv = GetUpVectorEnv("GetUp-Bez2-v0", num_envs=2, train_bank_size=TINY)
    try:
        with pytest.raises(APITestError, match=match):
            vector_api_test(_BreakFinalObs(venv, how), num_steps=110)
    finally:
        venv.close()


def test_each_env_owns_its_spaces():
    a, b = GetUpEnv("GetUp-Bez2-v0", train_bank_size=TINY), GetUpEnv("GetUp-Bez2-v0", train_bank_size=TINY)
    venv = GetUpVectorEnv("GetUp-Bez2-v0", num_envs=2, train_bank_size=TINY)
    try:
        assert a.action_space is not b.action_space and a.action_space is not venv.single_action_space
        assert a.action_space == b.action_space == venv.single_action_space
        b.action_space.seed(0)
        expected = b.action_space.sample()
        b.action_space.seed(0)
        a.action_space.seed(1)
        a.action_space.sample()
        assert np.array_equal(b.action_space.sample(), expected)  # a's sampling leaves b's stream alone
    finally:
        for env in (a, b, venv):
            env.close()


def test_vector_env_contract_errors_and_robot_option():
    venv = GetUpVectorEnv("GetUp-LOO-Wolfgang-v0", num_envs=3, train_bank_size=TINY)
    try:
        with pytest.raises(gym.error.ResetNeeded):
            venv.step(np.zeros((3, 5)))
        _, info = venv.reset(seed=0, options={"robot": "bez1"})
        assert list(info["robot"]) == ["bez1"] * 3
        with pytest.raises(ValueError, match="not one of this env's robots"):
            venv.reset(options={"robot": "wolfgang"})  # the held-out robot is not a training robot
        with pytest.raises(ValueError, match=r"unknown reset options \['reset_mask'\]"):
            venv.reset(options={"reset_mask": np.ones(3, bool)})
    finally:
        venv.close()
    with pytest.raises(ValueError, match="does not render"):
        gym.make_vec("GetUp-Bez2-v0", num_envs=2, render_mode="rgb_array")
    with pytest.raises(ValueError, match="render_mode='ansi' is not supported"):
        GetUpEnv("GetUp-Bez2-v0", render_mode="ansi")


# --- Gymnasium conventions ------------------------------------------------------------------------


def test_unknown_make_keywords_name_the_allowed_ones():
    with pytest.raises(ValueError, match=r"unknown keyword argument\(s\) \['spilt'\].*allowed: split, backend"):
        gym.make("getup_bench:GetUp-Bez1-v1", spilt="eval")
    with pytest.raises(ValueError, match=r"\['num_env'\].*num_envs"):
        gym.make_vec("getup_bench:GetUp-Bez1-v1", num_envs=2, num_env=4)


def test_rgb_array_frames_have_the_requested_size():
    env = gym.make("getup_bench:GetUp-Bez1-v1", render_mode="rgb_array", width=320, height=200)
    try:
        env.reset(seed=0)
        frame = env.render()
        assert frame.shape == (200, 320, 3) and frame.dtype == np.uint8 and frame.std() > 1
    finally:
        env.close()
    with pytest.raises(ValueError, match=r"width and height must be ints in \[16, 8192\]"):
        gym.make("getup_bench:GetUp-Bez1-v1", render_mode="rgb_array", width=0)


def test_human_rendering_without_a_display_fails_clearly(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if not sys.platform.startswith("linux"):
        pytest.skip("the display check is Linux-only")
    with pytest.raises(gym.error.DependencyNotInstalled, match="needs a display.*render_mode='rgb_array'"):
        gym.make("getup_bench:GetUp-Bez1-v1", render_mode="human")

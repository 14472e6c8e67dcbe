"""Agents and ``getup-bench run``/``eval``: tiny CPU budgets through the whole pipeline.

train -> evaluate -> result JSON (schema) -> compare -> resume, ONNX round trips, baselines and errors.
Budgets: a few hundred steps, 2-4 envs, 3 evaluation episodes, 32-state training banks.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from pathlib import Path

import numpy as np
import pytest

from getup_bench.agents import AgentError, get_agent
from getup_bench.agents.baselines import OnnxPolicy, RandomPolicy, ZeroPolicy
from getup_bench.agents.run import RunConfig, RunError, parse_seeds, run
from getup_bench.cli import main
from getup_bench.results import current_git_commit, load_result
from getup_bench.tasks import get_spec
from getup_bench.tasks import semantics as sem

TASK = "GetUp-Sigmaban-v0"
SPEC = get_spec(TASK)
QUICK = ["--eval-episodes", "3", "--train-bank-size", "32", "--no-progress"]
SPEC_MAX_STEPS = sem.V0.max_steps
rng = np.random.default_rng(0)
OBS = rng.normal(size=(7, 27)).astype(np.float32)


@pytest.fixture
def tiny_presets(monkeypatch):
    """A ``tiny`` preset per agent: updates start after a few dozen transitions, small nets."""
    from getup_bench.agents import fastsac, rslrl, sb3

    common = dict(
        steps=160, num_envs=2, net_arch=(32, 32), batch_size=32, learning_starts=40, buffer_size=2000
    )
    monkeypatch.setitem(
        sb3.CrossQAgent.presets,
        "tiny",
        sb3.CrossQPreset(
            **common, train_freq=1, gradient_steps=1, renorm_warmup_steps=20, checkpoint_every=80
        ),
    )
    monkeypatch.setitem(sb3.SACAgent.presets, "tiny", sb3.SACPreset(**common, checkpoint_every=80))
    monkeypatch.setitem(sb3.TQCAgent.presets, "tiny", sb3.TQCPreset(**common, checkpoint_every=80))
    monkeypatch.setitem(
        rslrl.PPOAgent.presets,
        "tiny",
        rslrl.PPOPreset(steps=192, num_envs=4, num_steps_per_env=16, hidden_dims=(32, 32), save_interval=1),
    )
    tiny_fast = dict(steps=192, num_envs=4, backend="mujoco", device="cpu", actor_hidden=(32, 32),
                     critic_hidden=(32, 32), batch_size=32, buffer_steps=64, learning_starts=4,
                     updates_per_step=2, checkpoint_every=96, time_limit_s=None, renorm_warmup_steps=10)  # fmt: skip
    monkeypatch.setitem(fastsac.FastSACAgent.presets, "tiny", fastsac.FastSACPreset(**tiny_fast))
    monkeypatch.setitem(fastsac.FastSACAgent.presets, "tiny-crossq", fastsac.FastSACPreset(**tiny_fast, critic="crossq"))


def _ort(path: Path, obs: np.ndarray) -> np.ndarray:
    import onnxruntime as ort

    return ort.InferenceSession(str(path)).run(["action"], {"obs": obs})[0]


# --- argument handling ---------------------------------------------------------------------------
def test_parse_seeds():
    assert parse_seeds("0-3") == (0, 1, 2, 3)
    assert parse_seeds("5,0,3") == (0, 3, 5)
    assert parse_seeds("0-2,7,2") == (0, 1, 2, 7)
    for bad in ["", "a", "3-1", "0..9", "1,,2", "-1"]:
        with pytest.raises(RunError):
            parse_seeds(bad)


def test_unknown_agent_and_preset_suggest_close_names():
    with pytest.raises(AgentError, match="Did you mean: crossq"):
        get_agent("crosq")
    with pytest.raises(AgentError, match="Did you mean: paper"):
        get_agent("crossq").preset("papr")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--agent", "crosq", "--task", TASK], "unknown agent 'crosq'"),
        (["--agent", "crossq", "--preset", "nope", "--task", TASK], "unknown preset 'nope'"),
        (["--agent", "zero", "--task", "GetUp-Sigmaban-v9"], "unknown task id"),
        (["--agent", "zero", "--task", TASK, "--seeds", "0-x"], "bad --seeds"),
        (["--agent", "onnx", "--task", TASK], "getup-bench eval"),
        (["--agent", "crossq", "--task", TASK, "--backend", "warp"], "runs on backend"),
        (["--agent", "ppo", "--task", TASK, "--set", "gama=0.9"], "Did you mean: gamma"),
        (["--agent", "ppo", "--task", TASK, "--set", "gamma=high"], "expected float"),
        (["--agent", "ppo", "--task", TASK, "--set", "gamma"], "KEY=VALUE"),
        (["--agent", "zero", "--task", TASK, "--set", "gamma=0.9"], "zero has no hyperparameter 'gamma'"),
    ],
)
def test_run_cli_errors(argv, message, tmp_path, capsys):
    assert main(["run", *argv, "--out", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err


# --- adapters ------------------------------------------------------------------------------------
def test_sb3_vecenv_reports_terminal_observation_and_success():
    from stable_baselines3.common.vec_env import VecMonitor

    from getup_bench.agents.sb3 import SB3VecEnv
    from getup_bench.tasks.envs import GetUpVectorEnv

    venv = VecMonitor(SB3VecEnv(GetUpVectorEnv(TASK, num_envs=2, seed=0, train_bank_size=32)))
    venv.seed(3)
    obs = venv.reset()
    assert obs.shape == (2, 27) and obs.dtype == np.float32
    ended = []
    for _ in range(SPEC_MAX_STEPS + 1):
        obs, rew, dones, infos = venv.step(np.zeros((2, 5), np.float32))
        assert rew.shape == (2,) and dones.dtype == bool
        for i in np.flatnonzero(dones):
            info = infos[i]
            assert info["terminal_observation"].shape == (27,)
            assert isinstance(info["is_success"], bool) and "episode" in info
            ended.append(info)
    assert ended, "an episode lasts at most 100 steps"
    assert all(i["TimeLimit.truncated"] == (i["episode"]["l"] == SPEC_MAX_STEPS) for i in ended)
    venv.close()


def test_rslrl_env_resets_done_envs_and_reports_timeouts():
    import torch

    from getup_bench.agents.rslrl import RslRlVecEnv
    from getup_bench.tasks.envs import make_core

    _, core = make_core(TASK, 3, seed=0, train_bank_size=32)
    env = RslRlVecEnv(core, TASK)
    obs = env.get_observations()
    assert obs["policy"].shape == (3, 27) and obs["policy"].dtype == torch.float32
    timeouts = 0
    for _ in range(SPEC_MAX_STEPS):
        obs, rew, dones, extras = env.step(torch.zeros(3, 5))
        timeouts += int(extras["time_outs"].sum())
        assert torch.all(env.episode_length_buf[dones.bool()] == 0)
    # zero actions rarely fall over further: most envs time out after exactly 100 steps
    assert timeouts >= 1 and env.finished
    env.close()


def test_ppo_reward_scale_and_value_clipping_reach_rsl_rl():
    """``reward_scale`` scales what PPO learns from; ``use_clipped_value_loss`` reaches rsl-rl's PPO."""
    import dataclasses

    import torch

    from getup_bench.agents.rslrl import PPOAgent, RslRlVecEnv, _Runner
    from getup_bench.tasks.envs import make_core

    p = dataclasses.replace(
        PPOAgent.presets["fast"],
        gamma=0.998,
        reward_scale=0.05,
        use_clipped_value_loss=False,
        hidden_dims=(8,),
    )
    _, core = make_core(TASK, 2, seed=0, train_bank_size=32)
    _, twin = make_core(TASK, 2, seed=0, train_bank_size=32)
    env, ref = RslRlVecEnv(core, TASK, reward_scale=p.reward_scale), RslRlVecEnv(twin, TASK)
    for _ in range(3):
        a = torch.full((2, 5), 0.3)
        torch.testing.assert_close(env.step(a)[1], ref.step(a)[1] * p.reward_scale)
    alg = _Runner(env, p.runner_cfg(), log_dir=None, device="cpu").alg
    assert (alg.gamma, alg.use_clipped_value_loss) == (0.998, False)
    assert PPOAgent.presets["gpu"].use_clipped_value_loss and PPOAgent.presets["gpu"].reward_scale == 1.0
    env.close()
    ref.close()


def test_ppo_rnd_curiosity_bonus_is_rsl_rls_and_trains():
    """``rnd_weight`` > 0 turns on rsl-rl's RND: weight per simulated second, predictor trained."""
    import contextlib
    import dataclasses
    import io

    from getup_bench.agents.rslrl import PPOAgent, RslRlVecEnv, _Runner
    from getup_bench.tasks.envs import make_core

    assert PPOAgent.presets["fast"].runner_cfg()["algorithm"]["rnd_cfg"] is None
    p = dataclasses.replace(
        PPOAgent.presets["fast"], num_envs=2, num_steps_per_env=8, hidden_dims=(8,), rnd_weight=2.0
    )
    _, core = make_core(TASK, 2, seed=0, train_bank_size=32)
    env = RslRlVecEnv(core, TASK)
    runner = _Runner(env, p.runner_cfg(), log_dir=None, device="cpu")
    rnd = runner.alg.rnd
    assert rnd is not None and rnd.initial_weight == pytest.approx(2.0 * 0.05)
    before = [w.detach().clone() for w in rnd.predictor.parameters()]
    with contextlib.redirect_stdout(io.StringIO()):
        runner.learn(2)
    assert any(not w.equal(b) for w, b in zip(rnd.predictor.parameters(), before, strict=True))
    assert runner.alg.intrinsic_rewards.shape == (2,)
    env.close()


def test_crossq_paper_preset_builds_the_uhg_spec_model():
    """uhg-spec §12: 512-512-256 actor and critics, every 4 vec-steps 512 updates, Adam b1 0.5."""
    import dataclasses

    from sb3_contrib import CrossQ

    from getup_bench.agents.sb3 import CrossQAgent, SB3VecEnv
    from getup_bench.tasks.envs import GetUpVectorEnv

    p = CrossQAgent.presets["paper"]
    assert (p.steps, p.num_envs, p.buffer_size) == (600_000, 16, 1_000_000)
    env = SB3VecEnv(GetUpVectorEnv(TASK, num_envs=p.num_envs, train_bank_size=32))
    m = CrossQ("MlpPolicy", env, device="cpu", **dataclasses.replace(p, buffer_size=64).kwargs())
    widths = lambda seq: [x.out_features for x in seq if hasattr(x, "out_features")]  # noqa: E731
    assert widths(m.actor.latent_pi) == [512, 512, 256] and widths(m.critic.qf0) == [512, 512, 256, 1]
    assert (m.train_freq.frequency, m.train_freq.unit.value, m.gradient_steps) == (4, "step", 512)
    assert (m.learning_starts, m.batch_size, m.policy_delay, m.gamma) == (100_000, 256, 3, 0.99)
    assert m.actor.optimizer.defaults["betas"] == (0.5, 0.999) and m.learning_rate == 1e-3
    env.close()


# --- ONNX round trips ----------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["crossq", "sac", "tqc", "ppo"])
def test_policy_save_load_and_onnx_round_trip(name, tiny_presets, tmp_path):
    agent = get_agent(name)
    policy = agent.train(SPEC, 96, 0, tmp_path / "train", preset="tiny", progress=False, train_bank_size=32)
    act = policy(OBS)
    assert act.shape == (7, 5) and np.all(np.abs(act) <= 2 * math.pi + 1e-6)
    assert np.array_equal(policy(OBS), act), "policies are deterministic"
    saved = policy.save(tmp_path / f"policy{agent.policy_class.suffix}")
    assert np.array_equal(agent.policy_class.load(saved)(OBS), act)
    onnx_file = policy.export_onnx(tmp_path / "policy.onnx")
    np.testing.assert_allclose(_ort(onnx_file, OBS), act, atol=1e-5, rtol=0)
    np.testing.assert_allclose(_ort(onnx_file, OBS[:1]), act[:1], atol=1e-5, rtol=0)  # dynamic batch
    np.testing.assert_allclose(OnnxPolicy.load(onnx_file)(OBS), act, atol=1e-5, rtol=0)


def test_sb3_resumes_from_checkpoint(tiny_presets, tmp_path, monkeypatch):
    from sb3_contrib import CrossQ

    agent = get_agent("crossq")
    kw = dict(preset="tiny", progress=False, train_bank_size=32)
    agent.train(SPEC, 120, 0, tmp_path, **kw)
    assert (tmp_path / "checkpoint.zip").exists() and (tmp_path / "checkpoint_buffer.pkl").exists()
    loaded = []
    real_load = CrossQ.load
    monkeypatch.setattr(CrossQ, "load", lambda *a, **k: loaded.append(a) or real_load(*a, **k))
    policy = agent.train(SPEC, 200, 0, tmp_path, **kw)
    assert loaded and policy.env_steps == 200
    assert policy.model.replay_buffer.size() >= 80  # the checkpointed transitions came back


def test_crossq_trains_with_pink_noise(tiny_presets, tmp_path, monkeypatch):
    from getup_bench.agents import sb3
    from getup_bench.agents.colored_noise import ColoredNoiseProcess, ColoredSquashedGaussian

    tiny = sb3.CrossQAgent.presets["tiny"]
    monkeypatch.setitem(
        sb3.CrossQAgent.presets, "tiny-pink", dataclasses.replace(tiny, exploration_noise_beta=1.0)
    )
    drawn = []
    real = ColoredNoiseProcess.sample
    monkeypatch.setattr(ColoredNoiseProcess, "sample", lambda self: drawn.append(1) or real(self))
    policy = get_agent("crossq").train(
        SPEC, 120, 0, tmp_path, preset="tiny-pink", progress=False, train_bank_size=32
    )
    assert isinstance(policy.model.actor.action_dist, ColoredSquashedGaussian)
    assert not policy.model.actor.action_dist.rollout  # off outside rollouts
    # one draw per vec-step after learning_starts (40 transitions = 20 vec-steps of 2 envs)
    assert len(drawn) == (120 - 40) // 2


@pytest.mark.parametrize("name", ["crossq", "fastsac", "ppo"])
def test_training_lift_decays_on_schedule(name, tiny_presets, tmp_path, monkeypatch):
    from getup_bench.agents import fastsac, rslrl, sb3
    from getup_bench.tasks.core import GetUpCore

    presets = {"crossq": sb3.CrossQAgent.presets, "fastsac": fastsac.FastSACAgent.presets,
               "ppo": rslrl.PPOAgent.presets}[name]  # fmt: skip
    tiny = presets["tiny"]
    monkeypatch.setitem(presets, "tiny-lift", dataclasses.replace(tiny, lift_share=0.4, lift_end=100))
    seen = []
    real = GetUpCore.step
    monkeypatch.setattr(GetUpCore, "step", lambda self, a: seen.append(self.lift_share) or real(self, a))
    get_agent(name).train(SPEC, 120, 0, tmp_path, preset="tiny-lift", progress=False, train_bank_size=32)
    # before vec-step k the share is 0.4 * (1 - k * num_envs / 100), 0 from transition 100 on
    assert len(seen) >= 120 // tiny.num_envs  # PPO steps whole iterations
    expected = [0.4 * max(0.0, 1 - k * tiny.num_envs / 100) for k in range(len(seen))]
    np.testing.assert_allclose(seen, expected, atol=1e-12)


def test_success_driven_lift_steps_down_only_on_enough_standing_episodes():
    from getup_bench.agents.base import LiftSchedule

    lift = LiftSchedule(0.5, 1000, on_success=0.5)
    window = LiftSchedule.SUCCESS_WINDOW
    state = lift.new_state()
    assert lift.at(0, state) == 0.5
    lift.record(state, [False] * (window // 2 + 1) + [True] * (window // 2 - 1))
    assert lift.at(10, state) == 0.5  # 19 of 40 stood: held
    lift.record(state, [False])  # the window slides: still 19 of the last 40
    assert lift.at(10, state) == 0.5
    lift.record(state, [True])  # 20 of the last 40
    assert lift.at(10, state) == pytest.approx(0.45) and state["outcomes"] == []
    lift.record(state, [True] * (window - 1))
    assert lift.at(10, state) == pytest.approx(0.45)  # the new level needs a full window of its own
    lift.record(state, [True] * window * 20)  # one step per window
    assert state["level"] == 0 and lift.at(10, state) == 0.0
    assert lift.at(1000, lift.new_state()) == 0.0  # off at lift_end in any case
    with pytest.raises(AgentError, match="lift_success=1.5"):
        LiftSchedule(0.5, 1000, on_success=1.5)


def test_success_driven_lift_state_goes_with_the_checkpoint(tiny_presets, tmp_path, monkeypatch):
    from sb3_contrib import CrossQ

    from getup_bench.agents import sb3
    from getup_bench.agents.base import save_atomically
    from getup_bench.tasks.core import GetUpCore

    presets = sb3.CrossQAgent.presets
    lifted = dataclasses.replace(presets["tiny"], lift_share=0.4, lift_end=10_000, lift_success=0.5)
    monkeypatch.setitem(presets, "tiny-lift", lifted)
    seen = []
    real = GetUpCore.step
    monkeypatch.setattr(GetUpCore, "step", lambda self, a: seen.append(self.lift_share) or real(self, a))
    agent = get_agent("crossq")
    agent.train(SPEC, 120, 0, tmp_path, preset="tiny-lift", progress=False, train_bank_size=32)
    assert seen and set(seen) == {0.4}  # no episode has ended yet: held at the full share
    ckpt = tmp_path / sb3.CHECKPOINT
    model = CrossQ.load(ckpt, device="cpu")
    assert model.getup_lift_state["level"] == 10
    model.getup_lift_state = {"level": 5, "outcomes": []}  # as if five windows had stood
    save_atomically(ckpt, model.save)
    seen.clear()
    agent.train(SPEC, 160, 0, tmp_path, preset="tiny-lift", progress=False, train_bank_size=32)
    assert seen and np.allclose(seen, 0.2)  # the resumed run goes on at its level

    # every step ends both episodes standing: one window (40 episodes) in 20 vec-steps lowers it
    real_wait = sb3.SB3VecEnv.step_wait

    def all_stand(self):
        obs, rew, dones, infos = real_wait(self)
        return obs, rew, np.ones_like(dones), [{**info, "is_success": True} for info in infos]

    monkeypatch.setattr(sb3.SB3VecEnv, "step_wait", all_stand)
    seen.clear()
    agent.train(SPEC, 220, 0, tmp_path, preset="tiny-lift", progress=False, train_bank_size=32)
    np.testing.assert_allclose(seen, [0.2] * 20 + [0.16] * 10)
    assert CrossQ.load(ckpt, device="cpu").getup_lift_state["level"] == 4


def test_a_lift_by_posture_lowers_each_posture_on_its_own_episodes():
    from getup_bench.agents.base import LiftSchedule

    lift = LiftSchedule(0.6, 1000, on_success=0.5, by_posture=True)
    window = LiftSchedule.POSTURE_WINDOW
    state = lift.new_state()
    assert [lift.at(0, state, p) for p in ("prone", "supine", "side_or_other")] == [0.6] * 3
    # prone starts stand, supine ones do not: only prone's lift goes down
    lift.record(state, [True, False] * window, ["prone", "supine"] * window)
    assert lift.at(10, state, "prone") == pytest.approx(0.54) and lift.at(10, state, "supine") == 0.6
    assert state["postures"]["prone"]["outcomes"] == [] and len(state["postures"]["supine"]["outcomes"]) == window
    lift.record(state, [True] * window, ["supine"] * window)
    assert lift.at(10, state, "supine") == pytest.approx(0.54) and lift.at(10, state, "side_or_other") == 0.6
    assert lift.at(1000, state, "side_or_other") == 0.0  # off at lift_end in any case
    with pytest.raises(AgentError, match="start posture"):
        lift.record(state, [True, True], ["prone"])
    with pytest.raises(AgentError, match="lift_by_posture=True"):
        LiftSchedule(0.6, 1000, by_posture=True)


def test_a_lift_by_posture_gives_each_slot_its_posture_share_in_training(tiny_presets, tmp_path, monkeypatch):
    from sb3_contrib import CrossQ

    from getup_bench.agents import sb3
    from getup_bench.tasks.banks import POSTURES
    from getup_bench.tasks.core import GetUpCore

    presets = sb3.CrossQAgent.presets
    lifted = dataclasses.replace(
        presets["tiny"], lift_share=0.4, lift_end=10_000, lift_success=0.5, lift_by_posture=True
    )
    monkeypatch.setitem(presets, "tiny-lift", lifted)
    seen = []
    real = GetUpCore.step

    def record(self, a):
        seen.append((np.copy(self.lift_share), np.asarray(POSTURES)[self.start_posture]))
        return real(self, a)

    monkeypatch.setattr(GetUpCore, "step", record)
    # every step ends both episodes standing from a prone start: 20 prone episodes in 10 vec-steps
    real_wait = sb3.SB3VecEnv.step_wait

    def prone_stand(self):
        obs, rew, dones, infos = real_wait(self)
        ended = {"is_success": True, "start_posture": "prone"}
        return obs, rew, np.ones_like(dones), [{**info, **ended} for info in infos]

    monkeypatch.setattr(sb3.SB3VecEnv, "step_wait", prone_stand)
    get_agent("crossq").train(SPEC, 60, 0, tmp_path, preset="tiny-lift", progress=False, train_bank_size=32)
    for k, (shares, posture) in enumerate(seen):
        prone_share = 0.4 - 0.04 * (k // 10)  # lowered after each 10 vec-steps
        want = np.where(posture == "prone", prone_share, 0.4)
        np.testing.assert_allclose(shares, want, err_msg=f"vec-step {k}")
    state = CrossQ.load(tmp_path / sb3.CHECKPOINT, device="cpu").getup_lift_state
    assert state["postures"]["prone"]["level"] == 7 and state["postures"]["supine"]["level"] == 10


def test_episodes_from_posed_starts_are_marked_and_can_be_left_out_of_the_lift(tiny_presets, tmp_path, monkeypatch):
    from sb3_contrib import CrossQ

    from getup_bench.agents import sb3
    from getup_bench.agents.base import training_starts
    from getup_bench.tasks import banks
    from getup_bench.tasks.envs import GetUpVectorEnv

    monkeypatch.setattr(banks, "POSED_BANK_SIZE", 4)
    starts = training_starts(SPEC, 32, posed={banks.CROUCH_GENERATOR: 0.2})
    env = GetUpVectorEnv(TASK, num_envs=4, seed=0, **starts)
    assert starts["banks"][0].sources.tolist() == [0] * 32 + [1] * 8 and len(starts["banks"][0]) == 40
    env.core.reset(np.arange(4), robots=[0] * 4, bank_index=[0, 31, 32, 39])
    assert env.core.start_source.tolist() == [0, 0, 1, 1]
    env.core.reset(np.arange(4), robots=[0] * 4, qpos=list(starts["banks"][0].qpos[36:40]), ctrl=list(starts["banks"][0].ctrl[36:40]))
    assert not env.core.start_source.any()  # explicit states are not the bank's appended ones
    env.close()
    with pytest.raises(AgentError, match="lift_own_starts=True shapes a success-driven lift"):
        sb3.CrossQPreset(lift_share=0.6, lift_end=1000, lift_own_starts=True)

    # every step ends both episodes standing, all from posed starts: 60 episodes in 30 vec-steps
    real_wait = sb3.SB3VecEnv.step_wait

    def posed_stand(self):
        obs, rew, dones, infos = real_wait(self)
        assert all(info["start_source"] == "own" for info, done in zip(infos, dones, strict=True) if done)
        ended = {"is_success": True, "start_posture": "prone", "start_source": "crouch"}
        return obs, rew, np.ones_like(dones), [{**info, **ended} for info in infos]

    monkeypatch.setattr(sb3.SB3VecEnv, "step_wait", posed_stand)
    presets = sb3.CrossQAgent.presets
    for own, level in ((False, 9), (True, 10)):  # a window of 40 stood: one level down, unless left out
        lifted = dataclasses.replace(presets["tiny"], lift_share=0.4, lift_end=10_000, lift_success=0.5, lift_own_starts=own)
        monkeypatch.setitem(presets, "tiny-lift", lifted)
        get_agent("crossq").train(SPEC, 60, 0, tmp_path / str(own), preset="tiny-lift", progress=False, train_bank_size=32)
        assert CrossQ.load(tmp_path / str(own) / sb3.CHECKPOINT, device="cpu").getup_lift_state["level"] == level


def test_a_lift_by_source_lowers_each_start_source_on_its_own_episodes():
    from getup_bench.agents.base import LiftSchedule

    lift = LiftSchedule(0.6, 1000, on_success=0.5, by_source=True)
    window = LiftSchedule.POSTURE_WINDOW
    state = lift.new_state()
    assert lift.groups == ("own", "crouch", "sit", "squat")
    # crouches stand, seats do not: only the crouches' lift goes down
    lift.record(state, [True, False] * window, sources=["crouch", "sit"] * window)
    assert lift.at(10, state, "crouch") == pytest.approx(0.54) and lift.at(10, state, "sit") == 0.6
    assert lift.at(10, state, "own") == 0.6 and len(state["sources"]["sit"]["outcomes"]) == window
    with pytest.raises(AgentError, match="start source"):
        lift.record(state, [True], sources=["prone"])
    for other, match in (("by_posture", "split one way"), ("own_starts", "drop lift_own_starts")):
        with pytest.raises(AgentError, match=match):
            LiftSchedule(0.6, 1000, on_success=0.5, by_source=True, **{other: True})


def test_a_lift_by_source_gives_each_slot_its_source_share_in_training(tiny_presets, tmp_path, monkeypatch):
    from sb3_contrib import CrossQ

    from getup_bench.agents import sb3
    from getup_bench.tasks import banks
    from getup_bench.tasks.core import GetUpCore

    monkeypatch.setattr(banks, "POSED_BANK_SIZE", 4)
    presets = sb3.CrossQAgent.presets
    lifted = dataclasses.replace(
        presets["tiny"], lift_share=0.4, lift_end=10_000, lift_success=0.5, lift_by_source=True, crouch_start_share=0.5
    )
    monkeypatch.setitem(presets, "tiny-lift", lifted)
    seen = []
    real = GetUpCore.step

    def record(self, a):
        seen.append((np.copy(self.lift_share), np.asarray(banks.START_SOURCES)[self.start_source]))
        return real(self, a)

    monkeypatch.setattr(GetUpCore, "step", record)
    # every step ends both episodes (and starts new ones), those from crouches standing
    real_wait = sb3.SB3VecEnv.step_wait

    def crouches_stand(self):
        _, rew, dones, infos = real_wait(self)
        source = np.asarray(banks.START_SOURCES)[self.env.core.start_source]
        ended = [{"is_success": s == "crouch", "start_posture": "prone", "start_source": str(s)} for s in source]
        obs = self.env.core.reset(np.arange(self.num_envs)).astype(np.float32)
        return obs, rew, np.ones_like(dones), [{**info, **e} for info, e in zip(infos, ended, strict=True)]

    monkeypatch.setattr(sb3.SB3VecEnv, "step_wait", crouches_stand)
    get_agent("crossq").train(SPEC, 120, 0, tmp_path, preset="tiny-lift", progress=False, train_bank_size=32)
    state = CrossQ.load(tmp_path / sb3.CHECKPOINT, device="cpu").getup_lift_state
    levels = {g: state["sources"][g]["level"] for g in banks.START_SOURCES}
    assert levels["own"] == levels["sit"] == 10 and levels["crouch"] < 10
    kinds = set()
    for k, (shares, source) in enumerate(seen):
        kinds |= set(source)
        assert np.all(shares[source != "crouch"] == 0.4), f"vec-step {k}"
    assert kinds == {"own", "crouch"} and any(np.any(s < 0.4) for s, _ in seen)


def test_a_lift_by_robot_lowers_each_training_robot_on_its_own_episodes():
    from getup_bench.agents.base import LiftSchedule

    lift = LiftSchedule(0.6, 1000, on_success=0.5, by_robot=True, own_starts=True, robots=("bez2", "sigmaban"))
    window = LiftSchedule.SUCCESS_WINDOW  # each robot's window is the one-robot lift's
    state = lift.new_state()
    assert lift.groups == ("bez2", "sigmaban")
    # Sigmaban's episodes stand, Bez2's do not: a pooled window (half stood) would lower the one lift
    lift.record(state, [True, False] * window, robots=["sigmaban", "bez2"] * window)
    assert lift.at(10, state, "sigmaban") == pytest.approx(0.54) and lift.at(10, state, "bez2") == 0.6
    assert state["robots"]["bez2"]["outcomes"] == [False] * window and state["robots"]["sigmaban"]["outcomes"] == []
    with pytest.raises(AgentError, match="training robot"):
        lift.record(state, [True], robots=["wolfgang"])
    with pytest.raises(AgentError, match="needs the task's training robots"):
        LiftSchedule(0.6, 1000, on_success=0.5, by_robot=True).new_state()
    with pytest.raises(AgentError, match="split one way"):
        LiftSchedule(0.6, 1000, on_success=0.5, by_robot=True, by_posture=True, robots=("bez2",))
    # on one robot it is the unsplit lift
    one, plain = LiftSchedule(0.6, 1000, on_success=0.5, by_robot=True, robots=("bez2",)), LiftSchedule(0.6, 1000, on_success=0.5)
    s1, s2 = one.new_state(), plain.new_state()
    outcomes = [k % 3 != 0 for k in range(500)]
    one.record(s1, outcomes, robots=["bez2"] * len(outcomes))
    plain.record(s2, outcomes)
    assert one.at(10, s1, "bez2") == plain.at(10, s2) < 0.6


def test_a_lift_by_robot_gives_each_slot_its_robot_share_in_training(tiny_presets, tmp_path, monkeypatch):
    from sb3_contrib import CrossQ

    from getup_bench.agents import sb3
    from getup_bench.tasks.core import GetUpCore, _to_np

    spec = get_spec("GetUp-Scale-Wolfgang-k2-v2")  # trains on Bez2 and Sigmaban
    presets = sb3.CrossQAgent.presets
    lifted = dataclasses.replace(presets["tiny"], lift_share=0.4, lift_end=10_000, lift_success=0.5, lift_by_robot=True)
    monkeypatch.setitem(presets, "tiny-lift", lifted)
    seen = []
    real = GetUpCore.step

    def record(self, a):
        seen.append((np.copy(self.lift_share), self.robot_names[_to_np(self.backend.env_robot)]))
        return real(self, a)

    monkeypatch.setattr(GetUpCore, "step", record)
    real_wait = sb3.SB3VecEnv.step_wait

    def sigmaban_stands(self):  # every step ends every episode; Sigmaban's stand
        _, rew, dones, infos = real_wait(self)
        robots = self.env.core.robot_names[_to_np(self.env.core.backend.env_robot)]
        ended = [{"is_success": r == "sigmaban", "robot": str(r), "start_posture": "prone", "start_source": "own"} for r in robots]
        obs = self.env.core.reset(np.arange(self.num_envs)).astype(np.float32)
        return obs, rew, np.ones_like(dones), [{**info, **e} for info, e in zip(infos, ended, strict=True)]

    monkeypatch.setattr(sb3.SB3VecEnv, "step_wait", sigmaban_stands)
    get_agent("crossq").train(spec, 200, 0, tmp_path, preset="tiny-lift", progress=False, train_bank_size=32)
    state = CrossQ.load(tmp_path / sb3.CHECKPOINT, device="cpu").getup_lift_state
    assert state["robots"]["bez2"]["level"] == 10 and state["robots"]["sigmaban"]["level"] < 10
    robots = set()
    for k, (shares, names) in enumerate(seen):
        robots |= set(names)
        assert np.all(shares[names == "bez2"] == 0.4), f"vec-step {k}"
    assert robots == {"bez2", "sigmaban"} and any(np.any(s < 0.4) for s, _ in seen)


def test_a_lift_without_its_end_is_refused_before_training(tiny_presets, tmp_path):
    crossq = get_agent("crossq")
    crossq.set_overrides(["lift_share=0.3"], preset="tiny")
    with pytest.raises(AgentError, match="lift_end > 0"):
        crossq.preset("tiny")
    fast = get_agent("fastsac")
    fast.set_overrides(["lift_share=0.3"], preset="tiny")
    with pytest.raises(AgentError, match="lift_end > 0"):
        fast.train(SPEC, 120, 0, tmp_path / "f", preset="tiny", progress=False)
    assert not (tmp_path / "f").exists()


def test_crouch_starts_join_the_training_banks_and_their_share_is_checked(tiny_presets, tmp_path, monkeypatch):
    import dataclasses

    from getup_bench.agents import rslrl, sb3
    from getup_bench.agents.base import posed_shares, training_starts
    from getup_bench.tasks import banks

    crossq = get_agent("crossq")
    crossq.set_overrides(["crouch_start_share=1.0"], preset="tiny")
    with pytest.raises(AgentError, match=r"crouch_start_share=1.0: .* in \[0, 1\)"):
        crossq.preset("tiny")
    crossq.set_overrides(["crouch_start_share=0.5", "sit_start_share=0.5"], preset="tiny")
    with pytest.raises(AgentError, match="crouch_start_share=0.5, sit_start_share=0.5: .* less than 1"):
        crossq.preset("tiny")
    monkeypatch.setattr(banks, "POSED_BANK_SIZE", 4)
    preset = dataclasses.replace(sb3.CrossQAgent.presets["tiny"], crouch_start_share=0.2)
    (bank,) = training_starts(SPEC, 32, preset.standing_start_share, posed_shares(preset))["banks"]
    assert bank.generator.endswith("+crouch0.2") and len(bank) == 40  # 32 drops + 8 crouches
    (bank,) = training_starts(SPEC, 32, posed={banks.CROUCH_GENERATOR: 0.2, banks.SIT_GENERATOR: 0.2})["banks"]
    assert bank.generator.endswith("+crouch0.2+sit0.2") and len(bank) == 32 + 2 * 11  # 0.2 / 0.6 * 32 each
    assert training_starts(SPEC, 32) == {"train_bank_size": 32}
    for name in ("ppo", "fastsac"):
        agent = get_agent(name)
        agent.set_overrides(["crouch_start_share=-0.1"], preset="tiny")
        with pytest.raises(AgentError, match=r"crouch_start_share=-0.1: .* in \[0, 1\)"):
            agent.train(SPEC, 96, 0, tmp_path / name, preset="tiny", progress=False)
        assert not (tmp_path / name).exists()
    monkeypatch.setitem(
        rslrl.PPOAgent.presets, "tiny-crouch", dataclasses.replace(rslrl.PPOAgent.presets["tiny"], crouch_start_share=0.2)
    )
    get_agent("ppo").train(SPEC, 96, 0, tmp_path / "ppo", preset="tiny-crouch", progress=False, train_bank_size=32)


def _with_selection(monkeypatch, every=60, episodes=3):
    from getup_bench.agents import sb3

    presets = sb3.CrossQAgent.presets
    monkeypatch.setitem(presets, "tiny-select", dataclasses.replace(presets["tiny"], select_every=every, select_episodes=episodes))


def _scripted_checks(monkeypatch, stood_at: dict[int, int]):
    """Replace the training-start check by scores chosen per step; records the steps checked."""
    from getup_bench.eval.evaluate import TrainingStartCheck

    checked = []

    def score(self, policy):
        checked.append(policy.env_steps)
        return {"stood": stood_at[policy.env_steps], "episodes": 3, "mean_return": 1.0}

    monkeypatch.setattr(TrainingStartCheck, "__call__", score)
    return checked


def test_selection_does_not_change_what_is_trained(tiny_presets, tmp_path, monkeypatch):
    """The checks run the deterministic policy on their own cores: the run trains bit for bit the
    model a run without them trains (so a selection only chooses among the same training's models)."""
    import torch
    from sb3_contrib import CrossQ

    _with_selection(monkeypatch)
    kw = dict(progress=False, train_bank_size=32)
    plain = get_agent("crossq").train(SPEC, 200, 0, tmp_path / "plain", preset="tiny", **kw)
    chosen = get_agent("crossq").train(SPEC, 200, 0, tmp_path / "select", preset="tiny-select", **kw)
    final = CrossQ.load(tmp_path / "select" / "checkpoint.zip", device="cpu").policy.state_dict()
    assert all(torch.equal(v, final[k]) for k, v in plain.model.policy.state_dict().items())
    sel = chosen.selection
    assert [c["steps"] for c in sel["checks"]] == [60, 120, 180, 200]  # every 60 and at the end
    assert all(c["episodes"] == 3 for c in sel["checks"]) and chosen.env_steps == 200
    best = max(sel["checks"][::-1], key=lambda c: (c["stood"], c["mean_return"]))  # ties: the later
    assert sel["selected_steps"] == best["steps"] == chosen.model.num_timesteps
    assert sorted(f.name for f in (tmp_path / "select").glob("selected-*")) == [
        f"selected-{best['steps']}.zip", f"selected-{best['steps']}.zip.sha256"
    ]
    # every check's policy is kept as ONNX, and the selected one is the exported policy
    checks = tmp_path / "select" / "checks"
    assert sorted(int(f.name.removeprefix("policy-").removesuffix(".onnx")) for f in checks.iterdir()) == [
        60, 120, 180, 200
    ]
    at_best = OnnxPolicy.load(checks / f"policy-{best['steps']}.onnx")
    np.testing.assert_allclose(at_best(OBS), chosen(OBS), atol=1e-5, rtol=0)


def test_selection_keeps_the_model_that_stood_most_and_goes_on_after_a_resume(tiny_presets, tmp_path, monkeypatch):
    _with_selection(monkeypatch)
    checked = _scripted_checks(monkeypatch, {60: 1, 120: 3, 180: 3, 200: 2, 240: 0})
    agent, kw = get_agent("crossq"), dict(preset="tiny-select", progress=False, train_bank_size=32)
    policy = agent.train(SPEC, 120, 0, tmp_path, **kw)
    assert checked == [60, 120] and policy.selection["selected_steps"] == 120
    (tmp_path / "selected-999.zip").write_bytes(b"from an attempt the checkpoint does not know")
    policy = agent.train(SPEC, 240, 0, tmp_path, **kw)
    assert checked == [60, 120, 180, 240]  # the history came back with the checkpoint
    assert policy.selection["selected_steps"] == 180 and policy.model.num_timesteps == 180  # a tie: the later
    assert policy.env_steps == 240
    assert [c["stood"] for c in policy.selection["checks"]] == [1, 3, 3, 0]
    assert sorted(f.name for f in tmp_path.glob("selected-*.zip")) == ["selected-180.zip"]


def test_each_selection_check_is_a_line_of_the_log(tiny_presets, tmp_path, monkeypatch, capsys):
    _with_selection(monkeypatch)
    _scripted_checks(monkeypatch, {60: 2, 120: 1})
    get_agent("crossq").train(SPEC, 120, 0, tmp_path, preset="tiny-select", progress=True, train_bank_size=32)
    lines = [x for x in capsys.readouterr().err.splitlines() if "selection check" in x]
    assert lines == [
        "crossq seed 0: selection check at 60 steps: 2/3 training starts stood (best 2 at 60)",
        "crossq seed 0: selection check at 120 steps: 1/3 training starts stood (best 2 at 60)",
    ]


def test_a_resumed_selection_checks_the_steps_an_uninterrupted_one_checks(tiny_presets, tmp_path, monkeypatch):
    """Resumed from a checkpoint between two checks (here the end of a shorter run), the checks go on
    at the multiples of ``select_every``, not ``select_every`` after the resume."""
    _with_selection(monkeypatch)
    checked = _scripted_checks(monkeypatch, dict.fromkeys([60, 100, 120, 180, 240], 1))
    agent, kw = get_agent("crossq"), dict(preset="tiny-select", progress=False, train_bank_size=32)
    agent.train(SPEC, 100, 0, tmp_path, **kw)
    policy = agent.train(SPEC, 240, 0, tmp_path, **kw)
    assert checked == [60, 100, 120, 180, 240]
    assert [c["steps"] for c in policy.selection["checks"]] == checked


def test_run_records_the_selection_in_train_json(tiny_presets, tmp_path, monkeypatch):
    _with_selection(monkeypatch, every=80, episodes=2)
    argv = ["run", "--agent", "crossq", "--preset", "tiny-select", "--task", TASK, "--out", str(tmp_path)]
    assert main([*argv, *QUICK, "--steps", "160"]) == 0
    train = json.loads((tmp_path / TASK / "crossq-tiny-select" / "seed-0" / "train.json").read_text())
    assert train["env_steps"] == 160 and train["selection"]["every"] == 80
    assert [c["steps"] for c in train["selection"]["checks"]] == [80, 160]
    assert train["selection"]["selected_steps"] in (80, 160)


def test_the_training_start_check_runs_training_states_under_evaluation_conditions():
    from getup_bench.agents.baselines import ZeroPolicy
    from getup_bench.eval.evaluate import TrainingStartCheck
    from getup_bench.tasks.envs import task_banks, task_robots

    spec = get_spec("GetUp-LOO-Wolfgang-v2")
    check = TrainingStartCheck(spec, 2, train_bank_size=32)
    try:
        score = check(ZeroPolicy())
        robots = task_robots(spec, "train")
        assert score["episodes"] == 2 * len(robots) and score["stood"] >= 0
        train_banks = task_banks(spec, robots, "train", train_size=32)
        for (core, index), bank in zip(check._cores, train_banks, strict=True):
            assert core.banks[0].hash == bank.hash and index.tolist() == [0, 31]
            assert core.dr == spec.eval_randomization  # no domain randomization
            assert np.all(core.lift_share == 0)
    finally:
        check.close()
    with pytest.raises(ValueError, match="at least 1 episode"):
        TrainingStartCheck(spec, 0)


def test_selection_settings_are_checked_and_the_cpu_preset_is_fast_with_the_lift_and_selection(tiny_presets):
    crossq = get_agent("crossq")
    crossq.set_overrides(["select_every=-1"], preset="tiny")
    with pytest.raises(AgentError, match="select_every=-1.*select_every >= 0"):
        crossq.preset("tiny")
    fast, cpu = get_agent("crossq").hyperparameters("fast"), get_agent("crossq").hyperparameters("cpu")
    differs = {k: cpu[k] for k in fast if fast[k] != cpu[k]}
    assert differs == {
        "steps": 300_000, "lift_share": 0.6, "lift_end": 200_000, "lift_success": 0.5, "select_every": 20_000
    }  # fmt: skip


def test_the_cpu_rise_preset_is_cpu_with_the_posed_starts_and_the_own_starts_lift():
    crossq = get_agent("crossq")
    rise = crossq.hyperparameters("cpu-rise")
    crossq.set_overrides(
        ["crouch_start_share=0.2", "sit_start_share=0.2", "squat_start_share=0.2", "lift_own_starts=True"],
        preset="cpu",
    )
    try:
        assert crossq.hyperparameters("cpu") == rise  # the two spellings train the same seed
        assert crossq.preset_label("cpu") == "cpu+5091063a"  # the label its measured runs carry
    finally:
        crossq.set_overrides([], preset="cpu")
    assert {k for k, v in crossq.hyperparameters("cpu").items() if rise[k] != v} == {
        "crouch_start_share", "sit_start_share", "squat_start_share", "lift_own_starts"
    }  # fmt: skip


def test_resume_unpickles_only_what_the_run_wrote(tiny_presets, tmp_path):
    """Checkpoints are pickles: a changed or unrecorded one is refused before it is loaded."""
    agent = get_agent("crossq")
    kw = dict(preset="tiny", progress=False, train_bank_size=32)
    agent.train(SPEC, 120, 0, tmp_path, **kw)
    buffer = tmp_path / "checkpoint_buffer.pkl"
    assert (tmp_path / "checkpoint.zip.sha256").exists() and (tmp_path / "checkpoint_buffer.pkl.sha256").exists()
    buffer.write_bytes(buffer.read_bytes() + b"crafted")
    with pytest.raises(AgentError, match="differ from those this run wrote; not loaded"):
        agent.train(SPEC, 200, 0, tmp_path, **kw)
    (tmp_path / "checkpoint.zip.sha256").unlink()
    with pytest.raises(AgentError, match=r"no checksum record \(checkpoint.zip.sha256\)"):
        agent.train(SPEC, 200, 0, tmp_path, **kw)


# --- baselines -----------------------------------------------------------------------------------
def test_zero_and_random_baselines(tmp_path):
    assert not ZeroPolicy()(OBS).any()
    onnx_file = ZeroPolicy().export_onnx(tmp_path / "zero.onnx")
    assert not OnnxPolicy.load(onnx_file)(OBS).any()
    a, b = RandomPolicy(4)(OBS), RandomPolicy(4)(OBS)
    assert np.array_equal(a, b) and not np.array_equal(a, RandomPolicy(5)(OBS))
    assert np.abs(a).max() <= 2 * math.pi and np.abs(a).max() > 3
    path = RandomPolicy(4).save(tmp_path / "random.json")
    assert np.array_equal(RandomPolicy.load(path)(OBS), a)
    with pytest.raises(AgentError):
        ZeroPolicy.load(path)


def _onnx_model(n_in: int, n_out: int, path: Path, value: float = 0.5) -> Path:
    """A constant policy ``action = value`` (+ 0 x obs) with the given input/output widths."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    w = numpy_helper.from_array(np.zeros((n_in, n_out), np.float32), "w")
    b = numpy_helper.from_array(np.full(n_out, value, np.float32), "b")
    graph = helper.make_graph(
        [helper.make_node("Gemm", ["x", "w", "b"], ["y"])],
        "const",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, ["n", n_in])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, ["n", n_out])],
        [w, b],
    )
    path.write_bytes(
        helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]).SerializeToString()
    )
    onnx.checker.check_model(str(path))
    return path


def test_onnx_baseline_validates_shapes_and_scales(tmp_path):
    ok = _onnx_model(27, 5, tmp_path / "ok.onnx")
    np.testing.assert_allclose(
        OnnxPolicy.load(ok, action_scale=2 * math.pi)(OBS), np.full((7, 5), math.pi), 1e-6
    )
    standard = OnnxPolicy.load(ok, action_scale=4.0).export_onnx(tmp_path / "std.onnx")
    np.testing.assert_allclose(
        _ort(standard, OBS), np.full((7, 5), 2.0)
    )  # renamed obs/action, scale baked in
    with pytest.raises(AgentError, match="input"):
        OnnxPolicy.load(_onnx_model(26, 5, tmp_path / "in.onnx"))
    with pytest.raises(AgentError, match=r"output of shape \[N, 5\]"):
        OnnxPolicy.load(_onnx_model(27, 4, tmp_path / "out.onnx"))
    (tmp_path / "junk.onnx").write_bytes(b"\x80\x04not a model")
    with pytest.raises(AgentError, match="not an ONNX model"):
        OnnxPolicy.load(tmp_path / "junk.onnx")
    with pytest.raises(AgentError, match="action-scale"):
        OnnxPolicy.load(ok, action_scale=0)


# --- the whole pipeline --------------------------------------------------------------------------
def test_run_eval_compare_and_resume(tiny_presets, tmp_path, capsys):
    out = tmp_path / "runs"
    argv = ["run", "--agent", "crossq", "--preset", "tiny", "--task", TASK, "--out", str(out), *QUICK]
    assert main([*argv, "--seeds", "0-1"]) == 0
    root = out / TASK / "crossq-tiny"
    res = load_result(root / "result.json")  # validates against the schema
    assert [s["seed"] for s in res["seeds"]] == [0, 1]
    assert res["agent"]["hyperparameters"]["net_arch"] == [32, 32]
    assert res["summary"]["sigmaban"]["n_seeds"] == 2 and not res["summary"]["sigmaban"]["zero_shot"]
    assert all(s["per_robot"]["sigmaban"]["episodes"] == 3 for s in res["seeds"])
    assert res["seeds"][0]["env_steps"] >= 160 and res["versions"]["sb3_contrib"]
    for k in (0, 1):
        assert {"eval.json", "train.json", "policy.zip", "policy.onnx", "tb"} <= {
            p.name for p in (root / f"seed-{k}").iterdir()
        }

    # the exported policy evaluates to the same episodes through `getup-bench eval`
    eval_out = tmp_path / "onnx-result.json"
    onnx_argv = ["eval", "--policy", str(root / "seed-0/policy.onnx"), "--task", TASK, "--out", str(eval_out)]
    assert main([*onnx_argv, "--eval-episodes", "3"]) == 0
    via_onnx = load_result(eval_out)
    assert (
        via_onnx["seeds"][0]["per_robot"]["sigmaban"]["successes"]
        == res["seeds"][0]["per_robot"]["sigmaban"]["successes"]
    )

    # compare against the zero baseline
    assert main(["run", "--agent", "zero", "--task", TASK, "--out", str(out), "--seeds", "0-1", *QUICK]) == 0
    zero = out / TASK / "zero-default" / "result.json"
    assert load_result(zero)["seeds"][0]["env_steps"] == 0
    capsys.readouterr()
    assert main(["compare", str(root / "result.json"), str(zero)]) == 0
    assert "sigmaban" in capsys.readouterr().out

    # killed during seed 1: its files are gone; a restart keeps seed 0 and redoes only seed 1
    kept = {p: p.stat().st_mtime_ns for p in (root / "seed-0").iterdir() if p.is_file()}
    for p in sorted((root / "seed-1").rglob("*"), reverse=True):
        p.rmdir() if p.is_dir() else p.unlink()
    assert main([*argv, "--seeds", "0-1"]) == 0
    assert {p: p.stat().st_mtime_ns for p in kept} == kept
    assert (root / "seed-1" / "eval.json").exists()
    assert [s["seed"] for s in load_result(root / "result.json")["seeds"]] == [0, 1]

    # a trained but not yet evaluated seed is evaluated without retraining
    (root / "seed-1" / "eval.json").unlink()
    (root / "seed-1" / "train.json").unlink()  # killed right after saving the policy
    policy_mtime = (root / "seed-1" / "policy.zip").stat().st_mtime_ns
    assert main([*argv, "--seeds", "1"]) == 0
    assert (root / "seed-1" / "policy.zip").stat().st_mtime_ns == policy_mtime
    seed1 = next(s for s in load_result(root / "result.json")["seeds"] if s["seed"] == 1)
    assert seed1["env_steps"] >= 160 and seed1["wall_time_s"] is None  # training time was lost

    # other settings in the same folder are refused
    capsys.readouterr()
    assert main([*argv, "--seeds", "0", "--steps", "999"]) == 2
    assert "other settings" in capsys.readouterr().err
    # a preset field added since the run was recorded counts as its default; a changed one does not
    run_file = root / "run.json"
    original = run_file.read_text()
    recorded = json.loads(original)
    del recorded["hyperparameters"]["lift_share"]
    run_file.write_text(json.dumps(recorded))
    assert main([*argv, "--seeds", "0"]) == 0
    recorded["hyperparameters"]["gamma"] = 0.5
    run_file.write_text(json.dumps(recorded))
    assert main([*argv, "--seeds", "0"]) == 2
    assert "hyperparameters" in capsys.readouterr().err
    run_file.write_text(original)

    # the result names the bank the seeds were evaluated on; seeds on different banks are refused
    ev0_file = root / "seed-0" / "eval.json"
    ev0 = json.loads(ev0_file.read_text())
    evaluated = ev0["per_robot"]["sigmaban"]["bank_hash"]
    assert load_result(root / "result.json")["banks"] == {"sigmaban": evaluated}
    ev0["per_robot"]["sigmaban"]["bank_hash"] = "0" * 16
    ev0_file.write_text(json.dumps(ev0))
    result_before = (root / "result.json").read_bytes()
    assert main([*argv, "--seeds", "0-1"]) == 2
    err = capsys.readouterr().err
    assert "evaluated on different banks" in err and f"bank {'0' * 16}: seeds 0" in err and "eval.json" in err
    assert (root / "result.json").read_bytes() == result_before
    assert main([*argv, "--seeds", "0-2"]) == 2  # refused before seed 2 trains
    assert "seeds 1, <new seeds>" in capsys.readouterr().err and not (root / "seed-2").exists()


def test_ppo_run_and_resume_from_rslrl_checkpoint(tiny_presets, tmp_path):
    cfg = RunConfig(
        agent="ppo",
        task=TASK,
        preset="tiny",
        seeds=(0,),
        out=tmp_path,
        progress=False,
        eval_episodes=3,
        train_bank_size=32,
    )
    res = run(cfg, log=lambda _: None)
    seed_dir = tmp_path / TASK / "ppo-tiny" / "seed-0"
    assert res["seeds"][0]["env_steps"] == 192 and (seed_dir / "policy.onnx").exists()
    assert res["agent"]["hyperparameters"]["runner_cfg"]["algorithm"]["class_name"] == "PPO"
    assert sorted(p.name for p in seed_dir.glob("model_*.pt")) == ["model_0.pt", "model_1.pt", "model_2.pt"]
    # resume mid-training: keep only the first checkpoint, ask for more iterations
    for name in ("model_1.pt", "model_2.pt"):
        (seed_dir / name).unlink()
    policy = get_agent("ppo").train(SPEC, 256, 0, seed_dir, preset="tiny", progress=False, train_bank_size=32)
    assert policy.env_steps == 256
    assert sorted(p.name for p in seed_dir.glob("model_*.pt")) == [
        "model_0.pt",
        "model_1.pt",
        "model_2.pt",
        "model_3.pt",
    ]


def test_ppo_time_limit_stops_after_an_iteration(tiny_presets, tmp_path):
    cfg = RunConfig(
        agent="ppo",
        task=TASK,
        preset="tiny",
        steps=10_000,
        out=tmp_path,
        progress=False,
        eval_episodes=2,
        train_bank_size=32,
        overrides=("time_limit_s=0", "gamma=0.995"),  # --set: stop after the first iteration
    )
    res = run(cfg, log=lambda _: None)
    label = res["agent"]["preset"]
    assert label.startswith("tiny+") and len(label) == len("tiny+") + 8
    assert res["agent"]["hyperparameters"]["gamma"] == 0.995
    assert res["extra"]["overrides"] == {"time_limit_s": 0, "gamma": 0.995}
    seed_dir = tmp_path / TASK / f"ppo-{label}" / "seed-0"
    assert res["seeds"][0]["env_steps"] == 4 * 16  # one iteration of 4 envs x 16 steps
    assert [p.name for p in seed_dir.glob("model_*.pt")] == ["model_0.pt"]
    assert get_agent("ppo").preset("tiny").gamma == 0.99  # other agents keep the preset


def test_ppo_zero_steps_trains_no_iteration(tiny_presets, tmp_path):
    policy = get_agent("ppo").train(SPEC, 0, 0, tmp_path, preset="tiny", progress=False, train_bank_size=32)
    assert policy.env_steps == 0
    assert not list(tmp_path.glob("model_*.pt"))  # rsl-rl saved nothing: no iteration ran
    assert policy(OBS).shape == (len(OBS), 5)


def test_run_extend_trains_finished_seeds_further(tiny_presets, tmp_path, capsys):
    import json

    base = ["run", "--agent", "crossq", "--preset", "tiny", "--task", TASK, "--out", str(tmp_path), *QUICK]
    assert main([*base, "--steps", "160"]) == 0
    sd = tmp_path / TASK / "crossq-tiny" / "seed-0"
    first = (sd / "policy.onnx").read_bytes()
    assert main([*base, "--steps", "240"]) == 2 and "add --extend" in capsys.readouterr().err
    assert main([*base, "--steps", "240", "--extend"]) == 0
    assert json.loads((sd / "eval.json").read_text())["env_steps"] == 240
    kept = sd / "at-160-steps"
    assert json.loads((kept / "eval.json").read_text())["env_steps"] == 160
    assert (kept / "policy.onnx").read_bytes() == first  # the earlier policy is kept, not lost
    walls = [json.loads((d / "train.json").read_text())["train_wall_time_s"] for d in (kept, sd)]
    assert 0 < walls[0] < walls[1]  # an extension's wall time includes the training it extends
    assert load_result(tmp_path / TASK / "crossq-tiny" / "result.json")["seeds"][0]["env_steps"] == 240
    capsys.readouterr()
    assert main([*base, "--steps", "240", "--extend"]) == 0  # nothing left to extend: skips
    assert "finished earlier" in capsys.readouterr().err
    assert main([*base, "--steps", "200", "--extend"]) == 2
    assert "needs at least the --steps" in capsys.readouterr().err
    assert main([*base, "--steps", "320", "--extend", "--num-envs", "3"]) == 2
    assert "only raises --steps" in capsys.readouterr().err


def test_ppo_actor_output_scale_starts_at_the_hold_action(tiny_presets, tmp_path):
    agent = get_agent("ppo")
    agent.set_overrides(["actor_output_scale=0", "learning_rate=0", "schedule=fixed", "time_limit_s=0"])
    policy = agent.train(SPEC, 10_000, 0, tmp_path, preset="tiny", progress=False, train_bank_size=32)
    assert np.array_equal(policy(OBS), np.zeros((len(OBS), 5), np.float32))  # untrained: exactly hold
    plain = get_agent("ppo")
    plain.set_overrides(["learning_rate=0", "schedule=fixed", "time_limit_s=0"])
    other = plain.train(
        SPEC, 10_000, 0, tmp_path / "plain", preset="tiny", progress=False, train_bank_size=32
    )
    assert np.abs(other(OBS)).max() > 1e-3


def test_set_overrides_are_typed_like_the_preset():
    agent = get_agent("ppo")
    agent.set_overrides(["hidden_dims=64,32", "entropy_coef=1", "obs_normalization=False", "schedule=fixed"])
    p = agent.preset("gpu")
    assert p.hidden_dims == (64, 32) and p.entropy_coef == 1.0 and isinstance(p.entropy_coef, float)
    assert p.obs_normalization is False and p.schedule == "fixed" and p.num_envs == 4096
    assert (
        agent.preset_label("gpu") != agent.preset_label("fast")
        and get_agent("ppo").preset_label(None) == "fast"
    )
    with pytest.raises(AgentError, match="expected int"):
        agent.set_overrides(["num_envs=1.5"])
    # checked against the field's annotation, in the chosen preset, before any training
    assert agent.set_overrides(["time_limit_s=30"]) == {"time_limit_s": 30.0}
    for pair, match in [
        ("time_limit_s=abc", r"expected float \| None \(now None\)"),
        ("hidden_dims=64,abc", r"expected tuple\[int, \.\.\.\]"),
        ("num_envs=0", "must be at least 1"),
    ]:
        with pytest.raises(AgentError, match=match):
            agent.set_overrides([pair])
    crossq = get_agent("crossq")
    assert crossq.set_overrides(["ent_coef=0.1"]) == {"ent_coef": 0.1}  # str | float: a number is a float
    assert crossq.set_overrides(["ent_coef=auto_0.1"]) == {"ent_coef": "auto_0.1"}
    with pytest.raises(AgentError, match=r"learning_starts=abc: expected int \(now 2000\)"):
        crossq.set_overrides(["learning_starts=abc"], "fast")


@pytest.mark.parametrize("agent", ["sac", "tqc", "ppo", "random"])
def test_each_agent_runs_the_whole_pipeline(agent, tiny_presets, tmp_path, capsys):
    """train -> eval -> result valid against the schema -> compare, for every agent (crossq above)."""
    out = tmp_path / "runs"
    preset = [] if agent == "random" else ["--preset", "tiny"]
    argv = ["run", "--agent", agent, *preset, "--task", TASK, "--out", str(out), "--seeds", "0-1", *QUICK]
    assert main(argv) == 0
    (path,) = (out / TASK).glob(f"{agent}-*/result.json")
    res = load_result(path)  # validates against the schema
    assert [s["seed"] for s in res["seeds"]] == [0, 1] and res["agent"]["name"] == agent
    assert res["summary"]["sigmaban"]["n_seeds"] == 2
    assert main(["run", "--agent", "zero", "--task", TASK, "--out", str(out), "--seeds", "0-1", *QUICK]) == 0
    capsys.readouterr()
    assert main(["compare", str(path), str(out / TASK / "zero-default" / "result.json")]) == 0
    assert "sigmaban" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("earlier", "seeds", "dies_at", "kept"),
    [
        ("0-1", "2-3", 3, [0, 1, 2]),  # seeds of earlier commands, outside --seeds
        ("2", "0-2", 1, [0, 2]),  # a finished seed of --seeds not reached yet when the process dies
    ],
)
def test_result_holds_every_finished_seed_while_a_run_goes(
    tmp_path, monkeypatch, earlier, seeds, dies_at, kept
):
    import getup_bench.agents.run as run_mod

    base = ["run", "--agent", "zero", "--task", TASK, "--out", str(tmp_path), *QUICK]
    assert main([*base, "--seeds", earlier]) == 0
    real = run_mod.evaluate_seed

    def killed(policy, spec, seed, *args):
        if seed == dies_at:
            raise KeyboardInterrupt  # the process dies after the earlier seeds' result was written
        return real(policy, spec, seed, *args)

    monkeypatch.setattr(run_mod, "evaluate_seed", killed)
    with pytest.raises(KeyboardInterrupt):
        main([*base, "--seeds", seeds])
    res = load_result(tmp_path / TASK / "zero-default" / "result.json")
    assert [s["seed"] for s in res["seeds"]] == kept


def test_processes_sharing_a_folder_write_the_result_in_turn(tmp_path, monkeypatch):
    """Process B finishes seed 1 between process A's last read of the folder and its write: the
    final result.json must still hold both seeds (A must not overwrite B's newer result)."""
    import threading

    import getup_bench.agents.run as run_mod

    quick = {"eval_episodes": 3, "train_bank_size": 32, "progress": False, "out": tmp_path}
    real_write, real_json = run_mod.write_result, run_mod.atomic_write_json
    b_evaluated, b_done, writes = threading.Event(), threading.Event(), []

    def process_b():
        run(RunConfig(agent="zero", task=TASK, seeds=(1,), **quick), log=lambda *a: None)
        b_done.set()

    def eval_json(path, obj):
        out = real_json(path, obj)
        if path.parent.name == "seed-1":
            b_evaluated.set()
        return out

    def write(path, result):
        if threading.current_thread() is threading.main_thread():
            writes.append(path)
            if len(writes) == 2:  # A's last write: B runs now, after A has read the folder
                b = threading.Thread(target=process_b)
                b.start()
                assert b_evaluated.wait(60)
                b_done.wait(3)  # unlocked, B writes seeds 0 and 1 here; locked, it waits for A
        return real_write(path, result)

    monkeypatch.setattr(run_mod, "write_result", write)
    monkeypatch.setattr(run_mod, "atomic_write_json", eval_json)
    run(RunConfig(agent="zero", task=TASK, seeds=(0,), **quick), log=lambda *a: None)
    assert b_done.wait(60)
    res = load_result(tmp_path / TASK / "zero-default" / "result.json")
    assert [s["seed"] for s in res["seeds"]] == [0, 1]


def test_a_seed_finished_meanwhile_with_another_budget_is_refused(tmp_path, monkeypatch, capsys):
    import shutil

    import getup_bench.agents.run as run_mod

    other = tmp_path / "other"
    zero = ["run", "--agent", "zero", "--task", TASK, *QUICK]
    assert main([*zero, "--out", str(other), "--seeds", "1", "--steps", "2000"]) == 0
    root = tmp_path / "runs" / TASK / "zero-default"
    real = run_mod.evaluate_seed

    def other_process_finishes_seed_1(policy, spec, seed, *args):
        ev = real(policy, spec, seed, *args)
        if seed == 0:  # meanwhile, another process trained seed 1 for 2000 steps
            (root / "seed-1").mkdir(parents=True)
            shutil.copy(other / TASK / "zero-default" / "seed-1" / "eval.json", root / "seed-1" / "eval.json")
        return ev

    monkeypatch.setattr(run_mod, "evaluate_seed", other_process_finishes_seed_1)
    argv = [*zero, "--out", str(tmp_path / "runs"), "--seeds", "0-1"]
    assert main([*argv, "--steps", "1000"]) == 2
    assert "trained for 2000 steps by another process meanwhile, not 1000" in capsys.readouterr().err
    assert [s["seed"] for s in load_result(root / "result.json")["seeds"]] == [0]  # never mixed


def test_a_seed_another_process_trains_is_refused(tmp_path, capsys):
    fcntl = pytest.importorskip("fcntl")
    sd = tmp_path / TASK / "zero-default" / "seed-0"
    sd.mkdir(parents=True)
    base = ["run", "--agent", "zero", "--task", TASK, "--out", str(tmp_path), "--seeds", "0", *QUICK]
    with open(sd / ".lock", "a") as held:  # what a process training seed 0 holds
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        assert main(base) == 2
        assert "seed 0 in" in capsys.readouterr().err and not (sd / "eval.json").exists()
    assert main(base) == 0 and (sd / "eval.json").exists()  # released: it runs


def test_eval_video_failure_keeps_the_evaluation(tmp_path, monkeypatch, capsys):
    import getup_bench.agents.video as video
    from getup_bench.robots.render import RenderError

    def no_gl(*args, **kwargs):
        raise RenderError("no OpenGL backend worked (tried MUJOCO_GL=egl, osmesa)")

    monkeypatch.setattr(video, "record_video", no_gl)
    out = tmp_path / "r.json"
    policy = next((Path(__file__).parents[1] / "leaderboards" / "policies").glob("*.onnx"))
    argv = ["eval", "--policy", str(policy), "--task", TASK, "--video", str(tmp_path / "v.mp4")]
    assert main([*argv, "--out", str(out), "--eval-episodes", "2"]) == 2
    assert "--video/--picture: no OpenGL" in capsys.readouterr().err and load_result(out)["seeds"]
    with pytest.raises(SystemExit):  # refused by argparse, not an IndexError
        main([*argv, "--eval-episodes", "0"])


def test_video_of_eval_episodes(tmp_path):  # headless (EGL/OSMesa), in the default run
    pytest.importorskip("imageio_ffmpeg")
    from getup_bench.agents.video import record_video
    from getup_bench.robots.render import RenderError

    try:
        path = record_video(ZeroPolicy(), TASK, tmp_path / "v.mp4", episodes=1)
    except RenderError as exc:
        pytest.skip(f"no headless GL: {exc}")
    import imageio.v2 as imageio

    reader = imageio.get_reader(path)
    assert reader.count_frames() >= 20 and reader.get_data(0).shape[2] == 3


@pytest.mark.parametrize("preset", ["tiny", "tiny-crossq"])
def test_fastsac_trains_resumes_and_exports(tiny_presets, tmp_path, preset):
    from getup_bench.agents.fastsac import CHECKPOINT, FastSACPolicy

    agent = get_agent("fastsac")
    policy = agent.train(SPEC, 96, 0, tmp_path, preset=preset, progress=False, train_bank_size=32)
    assert policy.env_steps == 96 and (tmp_path / CHECKPOINT).exists()
    again = agent.train(SPEC, 192, 0, tmp_path, preset=preset, progress=False, train_bank_size=32)
    assert again.env_steps == 192  # resumed from the checkpoint, then 96 more
    act = again(OBS)
    assert act.shape == (7, 5) and np.isfinite(act).all() and np.abs(act).max() <= 2 * np.pi + 1e-5
    saved = FastSACPolicy.load(again.save(tmp_path / "policy.pt"))
    assert np.allclose(saved(OBS), act, atol=1e-6)
    assert np.allclose(_ort(again.export_onnx(tmp_path / "p.onnx"), OBS), act, atol=1e-4)
    assert np.allclose(OnnxPolicy.load(tmp_path / "p.onnx")(OBS), act, atol=1e-4)  # as `eval --policy` loads it
    (tmp_path / CHECKPOINT).write_bytes(b"crafted")  # a checkpoint this run did not write is refused
    with pytest.raises(AgentError, match="not loaded, as it could run code"):
        agent.train(SPEC, 288, 0, tmp_path, preset=preset, progress=False, train_bank_size=32)


def test_picture_of_a_get_up(tmp_path, capsys):  # headless (EGL/OSMesa), in the default run
    from PIL import Image

    from getup_bench.agents.video import STRIP_TIMES_S, record_strip
    from getup_bench.robots.render import RenderError

    # the policy never stands up: the strip falls back to the first states, one row each
    try:
        path = record_strip(ZeroPolicy(), "GetUp-Sigmaban-v2", tmp_path / "g.png", rows=2, size=64)
    except RenderError as exc:
        pytest.skip(f"no headless GL: {exc}")
    img = np.asarray(Image.open(path))
    assert img.shape == (2 * 64, len(STRIP_TIMES_S) * 64, 3) and img.std() > 5
    with pytest.raises(RenderError, match=r"g.gif: unknown image type; end the file name in .png"):
        record_strip(ZeroPolicy(), "GetUp-Sigmaban-v2", tmp_path / "g.gif")
    onnx_file = ZeroPolicy().export_onnx(tmp_path / "zero.onnx")
    argv = ["eval", "--policy", str(onnx_file), "--task", "GetUp-Sigmaban-v2", "--picture", str(tmp_path / "g.gif"),
            "--out", str(tmp_path / "r.json")]  # fmt: skip
    assert main(argv) == 2  # refused before the evaluation runs
    assert "--picture:" in capsys.readouterr().err and not (tmp_path / "r.json").exists()


@pytest.mark.parametrize("agent", ["ppo", "fastsac"])
def test_agent_on_warp_cpu(tiny_presets, tmp_path, agent):
    pytest.importorskip("mujoco_warp")
    pytest.importorskip("getup_bench.backends.warp")
    policy = get_agent(agent).train(
        SPEC, 64, 0, tmp_path, backend="warp", device="cpu", preset="tiny", progress=False, train_bank_size=32
    )
    assert policy(OBS).shape == (7, 5)


def test_run_extend_records_budgets_and_never_mixes_them(tiny_presets, tmp_path, capsys):
    base = ["run", "--agent", "crossq", "--preset", "tiny", "--task", TASK, "--out", str(tmp_path), *QUICK]
    root = tmp_path / TASK / "crossq-tiny"
    assert main([*base, "--steps", "160", "--seeds", "0-1"]) == 0
    assert json.loads((root / "seed-0" / "eval.json").read_text())["steps_budget"] == 160
    # extend seed 0 only: run.json now says 240, seed 1 is still at 160
    assert main([*base, "--steps", "240", "--seeds", "0", "--extend"]) == 0
    capsys.readouterr()
    assert main([*base, "--steps", "240", "--seeds", "0-1"]) == 2  # no silent mix of 240 and 160
    assert "seeds 1 in" in (err := capsys.readouterr().err) and "seed 1: 160" in err and "--extend" in err
    res = load_result(root / "result.json")  # written by the extend: seed 1 left out, and said so
    assert [s["seed"] for s in res["seeds"]] == [0]
    # a budget-limited seed (env steps below --steps) counts as done at its budget: no retraining
    assert (
        main(["run", "--agent", "zero", "--task", TASK, "--out", str(tmp_path), *QUICK, "--steps", "5"]) == 0
    )
    capsys.readouterr()
    assert (
        main(
            [
                "run",
                "--agent",
                "zero",
                "--task",
                TASK,
                "--out",
                str(tmp_path),
                *QUICK,
                "--steps",
                "5",
                "--extend",
            ]
        )
        == 0
    )
    assert "finished earlier" in capsys.readouterr().err


def test_run_result_holds_every_finished_seed_and_recovers_from_kills(tiny_presets, tmp_path, capsys):
    argv = ["run", "--agent", "crossq", "--preset", "tiny", "--task", TASK, "--out", str(tmp_path), *QUICK]
    root = tmp_path / TASK / "crossq-tiny"
    assert main([*argv, "--seeds", "0"]) == 0
    # killed right after saving seed 1's policy: no ONNX export, no records yet
    assert main([*argv, "--seeds", "1"]) == 0
    for name in ("policy.onnx", "eval.json", "train.json"):
        (root / "seed-1" / name).unlink()
    (root / "seed-1" / ".checkpoint.zip.abc123.tmp").write_bytes(b"half")
    capsys.readouterr()
    assert main([*argv, "--seeds", "1"]) == 0
    assert (root / "seed-1" / "policy.onnx").exists()
    assert "seeds 0: finished earlier (not in --seeds), included" in capsys.readouterr().err
    res = load_result(root / "result.json")
    assert [s["seed"] for s in res["seeds"]] == [0, 1]
    assert res["seeds"][1]["policy_path"] == "seed-1/policy.onnx"
    # a seed whose training was killed records no (partial) wall time when it resumes
    assert main([*argv, "--seeds", "2"]) == 0
    for name in ("policy.onnx", "policy.zip", "eval.json", "train.json"):
        (root / "seed-2" / name).unlink()
    (root / "seed-2" / "training.json").write_text('{"git_commits": ["' + "a" * 40 + '"]}')  # a killed attempt's marker
    assert main([*argv, "--seeds", "2"]) == 0
    record = json.loads((root / "seed-2" / "train.json").read_text())
    assert record["train_wall_time_s"] is None
    # every commit that trained a part of the seed: the killed attempt's, then this one's
    here = current_git_commit() or "unknown"
    assert record["git_commits"] == ["a" * 40, here]
    assert json.loads((root / "seed-0" / "train.json").read_text())["git_commits"] == [here]
    assert not (root / "seed-2" / "training.json").exists()
    # one with the start recorded counts each killed attempt's time up to its last checkpoint
    assert main([*argv, "--seeds", "3"]) == 0
    sd = root / "seed-3"
    for name in ("policy.onnx", "policy.zip", "eval.json", "train.json"):
        (sd / name).unlink()
    started = time.time() - 100.0
    (sd / "training.json").write_text(json.dumps({"started": started, "trained_s": 5.0, "git_commits": []}))
    (sd / "checkpoint.stamp").write_bytes(b"")
    for saved in sd.glob("checkpoint*"):  # as if the killed attempt saved its last checkpoint 7 s in
        os.utime(saved, (started + 7.0, started + 7.0))
    t0 = time.time()
    assert main([*argv, "--seeds", "3"]) == 0
    wall = json.loads((sd / "train.json").read_text())["train_wall_time_s"]
    assert 12.0 <= wall <= 12.0 + (time.time() - t0)
    # a damaged eval.json is named, with the fix
    (root / "seed-0" / "eval.json").write_text('{"seed": 0')
    assert main([*argv, "--seeds", "0"]) == 2
    assert "seed-0/eval.json is unreadable" in (err := capsys.readouterr().err) and "delete it" in err


def test_run_refuses_bad_devices_and_outputs_before_writing_anything(tiny_presets, tmp_path, capsys):
    argv = ["run", "--agent", "crossq", "--preset", "tiny", "--task", TASK, *QUICK]
    assert main([*argv, "--out", str(tmp_path), "--device", "cdua"]) == 2
    assert "use cpu, cuda or cuda:N" in capsys.readouterr().err and not any(tmp_path.iterdir())
    (tmp_path / "afile").write_text("")
    assert main([*argv, "--out", str(tmp_path / "afile")]) == 2
    assert "cannot create the run folder" in capsys.readouterr().err
    # an attempt that failed before any seed trained does not lock its folder
    root = tmp_path / "o" / TASK / "crossq-tiny"
    root.mkdir(parents=True)
    (root / "run.json").write_text(json.dumps({"agent": "crossq", "steps": 1, "device": "cuda"}))
    assert main([*argv, "--out", str(tmp_path / "o")]) == 0
    assert json.loads((root / "run.json").read_text())["device"] == "cpu"
    # but not while a seed is training there (another process) or was killed mid-training
    busy = tmp_path / "busy" / TASK / "crossq-tiny"
    (busy / "seed-0").mkdir(parents=True)
    (busy / "run.json").write_text(json.dumps({"agent": "crossq", "steps": 1}))
    (busy / "seed-0" / "training.json").write_text("{}")
    assert main([*argv, "--out", str(tmp_path / "busy")]) == 2
    assert "holds a run with other settings" in capsys.readouterr().err
    assert main([*argv, "--out", str(tmp_path / "o"), "--seeds", "0-1000000000"]) == 2
    assert "at most 1000 seeds" in capsys.readouterr().err


def test_two_pass_batch_renorm_matches_sb3_contrib_and_is_what_crossq_trains_with(tiny_presets, tmp_path):
    import copy

    import torch
    from sb3_contrib.common.torch_layers import BatchRenorm1d

    from getup_bench.agents.batch_renorm import (
        TwoPassBatchRenorm1d,
        batch_variance,
        use_two_pass_batch_renorm,
    )

    torch.manual_seed(0)
    x = torch.randn(512, 64) * 3 + 1
    torch.testing.assert_close(batch_variance(x), x.var(dim=0))
    shipped = torch.nn.Sequential(BatchRenorm1d(64, momentum=0.01, warmup_steps=2), torch.nn.Linear(64, 4))
    two_pass = copy.deepcopy(shipped)
    assert use_two_pass_batch_renorm(two_pass) == 1 and type(two_pass[0]) is TwoPassBatchRenorm1d
    for step in range(5):  # warm-up, then the renormalized statistics
        xs = [(torch.randn(256, 64) * 2 - 1).requires_grad_() for _ in range(2)]
        xs[1] = xs[0].detach().clone().requires_grad_()
        outs = [net(v) for net, v in zip((shipped, two_pass), xs, strict=True)]
        for out in outs:
            out.square().sum().backward()
        torch.testing.assert_close(outs[1], outs[0], rtol=1e-5, atol=1e-5, msg=f"step {step}")
        torch.testing.assert_close(xs[1].grad, xs[0].grad, rtol=1e-5, atol=1e-5)
        torch.testing.assert_close(two_pass[0].ra_var, shipped[0].ra_var)
    shipped.eval(), two_pass.eval()
    torch.testing.assert_close(two_pass(x), shipped(x))

    policy = get_agent("crossq").train(SPEC, 120, 0, tmp_path, preset="tiny", progress=False, train_bank_size=32)
    layers = [m for m in policy.model.policy.modules() if isinstance(m, BatchRenorm1d)]
    assert layers and all(type(m) is TwoPassBatchRenorm1d for m in layers)
    loaded = get_agent("crossq").policy_class.load(tmp_path / "checkpoint.zip")
    assert all(type(m) is TwoPassBatchRenorm1d for m in loaded.model.policy.modules() if isinstance(m, BatchRenorm1d))


def test_progress_in_a_log_file_is_plain_lines(capsys):
    """Off a terminal (a sweep's or nohup's log) progress is one readable line per interval, not a
    tqdm bar redrawn with carriage returns."""
    from getup_bench.agents.base import ProgressBar

    bar = ProgressBar(1000, "crossq seed 1", initial=200, log_every_s=0.0)
    bar.update(300, np.array([True, False]))
    bar.update(500)
    bar.close()
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert "\r" not in err and len(lines) == 2, err
    assert lines[0].startswith("crossq seed 1: 500/1000 steps (50%), ") and lines[0].endswith("2 episodes, success 50%")
    assert lines[1].startswith("crossq seed 1: 1000/1000 steps (100%), ")
    ProgressBar(1000, "off", enabled=False, log_every_s=0.0).update(10)
    assert capsys.readouterr().err == ""

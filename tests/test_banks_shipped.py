"""The banks' trust chain: shipped banks with pinned hashes, and cached banks that check themselves."""

from __future__ import annotations

import shutil
import warnings

import gymnasium as gym
import numpy as np
import pytest

import getup_bench  # noqa: F401 - registers the tasks
from getup_bench import robots as robot_lib
from getup_bench.tasks import banks as B
from getup_bench.tasks.registry import get_spec, task_ids
from getup_bench.tasks.spec import BankSpec


def _no_building(monkeypatch):
    def refuse(robot, *args, **kwargs):
        raise AssertionError(f"built a bank for {robot.name}: it should have shipped")

    monkeypatch.setattr(B, "generate_bank", refuse)


def test_every_builtin_task_opens_from_the_shipped_banks(monkeypatch):
    _no_building(monkeypatch)
    ids = [t for t in task_ids() if get_spec(t).procedural is None]
    assert len(ids) >= 70
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)  # v0 ids warn that they are deprecated
        for task in ids:
            for split in ("train", "eval"):
                env = gym.make(task, split=split)
                env.reset(seed=0)
                env.close()


def test_pins_cover_every_builtin_robot_and_the_current_generator():
    pins = B.pinned_banks()
    assert pins["generator_fingerprint"] == B.generator_fingerprint(), (
        "the bank generator changed: rerun tools/ship_banks.py (and tools/ship_banks.py --check)"
    )
    b = BankSpec()
    for name, rev in [(n, r) for n in robot_lib.BUILTIN_ROBOTS for r in robot_lib.revisions(n)]:
        robot = robot_lib.builtin(name, rev)
        for split, seed, size, gen in (
            ("train", b.train_seed, b.train_size, b.train_generator),
            ("eval", b.eval_seed, b.eval_size, b.eval_generator),
        ):
            pinned = B.pinned_hash(robot, split, seed, size, gen)
            assert pinned is not None, f"{name}/{split} bank is not shipped: rerun tools/ship_banks.py"
            assert B.load_or_build(robot, split, seed, size, gen).hash == pinned


def test_every_builtin_model_ships_its_posed_training_starts(monkeypatch):
    pins = B.pinned_banks()
    assert pins.get("posed_fingerprints") == {gen: B.posed_fingerprint(gen) for gen in B.POSED}, (
        "a posed-start generator changed: rerun tools/ship_banks.py (and tools/ship_banks.py --check)"
    )
    monkeypatch.setattr(B, "posed_bank", lambda kind, robot, *a, **k: pytest.fail(f"built {kind.what} starts"))
    for name, rev in [(n, r) for n in robot_lib.BUILTIN_ROBOTS for r in robot_lib.revisions(n)]:
        robot = robot_lib.builtin(name, rev)
        for gen in B.POSED:
            pinned = B.pinned_hash(robot, "train", 0, B.POSED_BANK_SIZE, gen)
            assert pinned is not None, f"{name}@{rev} {gen} starts are not shipped: rerun tools/ship_banks.py"
            bank = B.training_posed(robot, gen)
            assert bank.hash == pinned and len(bank) == B.POSED_BANK_SIZE and bank.generator == gen


@pytest.mark.slow
def test_a_shipped_posed_bank_regenerates_to_its_pinned_hash():
    robot = robot_lib.builtin("sigmaban")
    bank = B.squat_bank(robot, B.POSED_BANK_SIZE, 0)
    assert bank.hash == B.pinned_hash(robot, "train", 0, B.POSED_BANK_SIZE, B.SQUAT_GENERATOR)


@pytest.mark.parametrize("name, revision", [("sigmaban", None), ("bez2", 2)])
def test_a_shipped_evaluation_bank_regenerates_to_its_pinned_hash(name, revision):
    robot, b = robot_lib.builtin(name, revision), BankSpec()
    bank = B.generate_bank(robot, b.eval_size, b.eval_seed, "eval", b.eval_generator)
    assert bank.hash == B.pinned_hash(robot, "eval", b.eval_seed, b.eval_size, b.eval_generator)


def test_bez2_revisions_have_their_own_banks():
    b = BankSpec()
    keys = {
        B.bank_key(robot_lib.builtin("bez2", r), "eval", b.eval_seed, b.eval_size, b.eval_generator)
        for r in (1, 2)
    }
    assert len(keys) == 2 and all(k in B.pinned_banks()["banks"] for k in keys)
    assert B.bank_hash(get_spec("GetUp-Bez2-v1"), "bez2") != B.bank_hash(get_spec("GetUp-Bez2-v0"), "bez2")
    assert B.bank_hash(get_spec("GetUp-All-v2"), "bez2") == B.bank_hash(get_spec("GetUp-Bez2-v1"), "bez2")


def _rewrite(path, **arrays):
    with np.load(path, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    data.update(arrays)
    np.savez_compressed(path, **data)


def test_a_tampered_shipped_bank_is_an_error(tmp_path, monkeypatch):
    shipped = tmp_path / "banks_data"
    shutil.copytree(B.SHIPPED_DIR, shipped)
    monkeypatch.setattr(B, "SHIPPED_DIR", shipped)
    robot, b = robot_lib.builtin("sigmaban"), BankSpec()
    file = shipped / "sigmaban-eval.npz"
    good = B.load_or_build(robot, "eval", b.eval_seed, b.eval_size, b.eval_generator)
    standing = np.tile(robot.nominal_qpos, (len(good), 1))  # every state replaced by the standing pose
    _rewrite(file, qpos=standing)
    with pytest.raises(B.BankError, match="does not match its recorded hash .*reinstall getup-bench"):
        B.load_or_build(robot, "eval", b.eval_seed, b.eval_size, b.eval_generator)
    file.unlink()
    with pytest.raises(B.BankError, match="shipped bank is missing"):
        B.load_or_build(robot, "eval", b.eval_seed, b.eval_size, b.eval_generator)


def test_a_cached_bank_checks_its_recorded_hash(tmp_path, monkeypatch):
    monkeypatch.setenv("GETUP_BENCH_CACHE", str(tmp_path))
    robot = robot_lib.build_robot(robot_lib.sample_morphology(np.random.default_rng(3)))  # not shipped
    bank = B.load_or_build(robot, "eval", 5, 6, progress=False)
    path = B.bank_path(robot, "eval", 5, 6)
    assert path.exists() and B.Bank.from_file(path).recorded_hash == bank.hash
    assert B.load_or_build(robot, "eval", 5, 6).hash == bank.hash  # read back, checked

    _rewrite(path, qpos=bank.qpos + 0.01)
    with pytest.raises(B.BankError, match="changed after it was made; delete it and rebuild with"):
        B.load_or_build(robot, "eval", 5, 6)

    meta = np.array([robot.name, robot.model_hash, "eval", "5", "fall-v1"])  # an older file: no record
    _rewrite(path, qpos=bank.qpos, meta=meta)
    with pytest.raises(B.BankError, match="records no content hash"):
        B.load_or_build(robot, "eval", 5, 6)

    path.write_bytes(b"not a bank")
    with pytest.raises(B.BankError, match="not a valid bank file"):
        B.load_or_build(robot, "eval", 5, 6)


def test_standing_share_reweights_only_the_training_starts():
    robot, b = robot_lib.builtin("sigmaban"), BankSpec()
    bank = B.load_or_build(robot, "train", b.train_seed, b.train_size, b.train_generator)
    share = B.standing_starts(robot, bank).mean()
    assert 0.02 < share < 0.25  # the generator's near-standing branch plus lucky drops
    more = B.with_standing_share(robot, bank, 0.3)
    assert abs(B.standing_starts(robot, more).mean() - 0.3) < 0.01
    assert more.generator == "fall-train-v1+standing0.3" and more.hash != bank.hash
    fallen = ~B.standing_starts(robot, bank)
    assert np.array_equal(more.qpos[: fallen.sum()], bank.qpos[fallen])  # every fallen start kept once
    with pytest.raises(B.BankError, match=r"standing share must be in \[0, 1\)"):
        B.with_standing_share(robot, bank, 1.0)


def test_crouch_starts_are_settled_upright_crouches_mixed_in_at_their_share():
    robot, b = robot_lib.builtin("sigmaban"), BankSpec()
    crouches = B.crouch_bank(robot, 12, seed=0, threads=2)
    assert len(crouches) == 12 and crouches.generator == B.CROUCH_GENERATOR
    assert crouches.hash == B.crouch_bank(robot, 12, seed=0, threads=1).hash  # deterministic
    assert crouches.hash != B.crouch_bank(robot, 12, seed=1, threads=2).hash
    pitch, height = B.start_poses(robot, crouches)
    assert (np.abs(pitch) < np.deg2rad(B.CROUCH_MAX_TILT_DEG)).all()
    assert (height >= B.CROUCH_MIN_HEIGHT * robot.nominal_head_height).all()
    assert (height < 1.0 * robot.nominal_head_height).all()  # crouched, not standing tall
    bank = B.load_or_build(robot, "train", b.train_seed, b.train_size, b.train_generator)
    mixed = B.with_start_shares(robot, bank, [(0.2, crouches)])
    assert mixed.generator == f"{bank.generator}+crouch0.2"
    assert abs((len(mixed) - len(bank)) / len(mixed) - 0.2) < 0.01
    assert np.array_equal(mixed.qpos[: len(bank)], bank.qpos)  # every fallen start kept once
    assert np.array_equal(mixed.qpos[len(bank) : len(bank) + 12], crouches.qpos)
    assert B.with_start_shares(robot, bank, [(0.0, crouches)]) is bank
    with pytest.raises(B.BankError, match=r"deep-crouch share must be in \[0, 1\)"):
        B.with_start_shares(robot, bank, [(1.0, crouches)])
    with pytest.raises(B.BankError, match="a deep-crouch bank needs size >= 1, got 0"):
        B.crouch_bank(robot, 0, seed=0)


def test_sitting_starts_are_settled_seats_and_share_the_training_starts_with_crouches():
    robot, b = robot_lib.builtin("wolfgang"), BankSpec()
    sits = B.sit_bank(robot, 10, seed=0, threads=2)
    assert len(sits) == 10 and sits.generator == B.SIT_GENERATOR
    assert sits.hash == B.sit_bank(robot, 10, seed=0, threads=1).hash  # deterministic
    pitch, height = B.start_poses(robot, sits)
    lo, hi = np.deg2rad(B.SIT_PITCH_DEG)
    assert ((lo < pitch) & (pitch < hi)).all()  # upright to leaning back, none face down
    rel = height / robot.nominal_head_height
    assert ((B.SIT_HEIGHT[0] <= rel) & (rel < B.SIT_HEIGHT[1])).all()  # seated, well below standing
    crouches = B.crouch_bank(robot, 10, seed=0, threads=2)
    assert B.start_poses(robot, crouches)[1].mean() > height.mean()  # a crouch is higher than a seat
    bank = B.load_or_build(robot, "train", b.train_seed, b.train_size, b.train_generator)
    mixed = B.with_start_shares(robot, bank, [(0.2, crouches), (0.1, sits)])
    assert mixed.generator == f"{bank.generator}+crouch0.2+sit0.1"
    extra = len(mixed) - len(bank)
    assert abs(extra / len(mixed) - 0.3) < 0.01
    assert np.array_equal(mixed.qpos[: len(bank)], bank.qpos)
    n_crouch = int(round(0.2 / 0.7 * len(bank)))
    assert np.array_equal(mixed.qpos[len(bank) : len(bank) + 10], crouches.qpos)
    assert np.array_equal(mixed.qpos[len(bank) + n_crouch : len(bank) + n_crouch + 10], sits.qpos)
    with pytest.raises(B.BankError, match="the posed start shares add up to 1; together they must stay below 1"):
        B.with_start_shares(robot, bank, [(0.5, crouches), (0.5, sits)])


def test_leaning_back_squats_have_the_hips_off_the_floor_behind_upright_and_above_a_seat():
    robot = robot_lib.builtin("sigmaban")
    squats = B.squat_bank(robot, 8, seed=0, threads=2)
    assert len(squats) == 8 and squats.generator == B.SQUAT_GENERATOR
    assert squats.hash == B.squat_bank(robot, 8, seed=0, threads=1).hash  # deterministic
    pitch, height = B.start_poses(robot, squats)
    assert (np.deg2rad(B.SQUAT_PITCH_DEG[0]) < pitch).all() and (pitch < 0).all()  # all leaning back
    rel = height / robot.nominal_head_height
    assert ((B.SQUAT_HEIGHT[0] <= rel) & (rel < B.SQUAT_HEIGHT[1])).all()
    sits = B.sit_bank(robot, 8, seed=0, threads=2)
    assert np.median(squats.qpos[:, 2]) > np.median(sits.qpos[:, 2]) + 0.03  # the trunk well above a seat's
    assert B.posed_fingerprint(B.SQUAT_GENERATOR) not in {B.posed_fingerprint(g) for g in (B.CROUCH_GENERATOR, B.SIT_GENERATOR)}
    bank = B.load_or_build(robot, "train", 0, 32, B.TRAIN_GENERATOR)
    mixed = B.with_start_shares(robot, bank, [(0.2, B.crouch_bank(robot, 4, seed=0, threads=2)), (0.2, squats)])
    assert mixed.generator.endswith("+crouch0.2+squat0.2")
    assert set(np.asarray(B.START_SOURCES)[mixed.sources]) == {"own", "crouch", "squat"}


def test_training_crouches_are_built_once_into_the_cache_and_checked_when_loaded(monkeypatch, tmp_path):
    monkeypatch.setenv("GETUP_BENCH_CACHE", str(tmp_path))  # the file is tampered with below
    robot = robot_lib.builtin("sigmaban")
    monkeypatch.setattr(B, "POSED_BANK_SIZE", 6)
    path = B.bank_path(robot, "train", 0, 6, B.CROUCH_GENERATOR)
    assert f"-crouch-v1-g{B.posed_fingerprint(B.CROUCH_GENERATOR)}-" in path.name and not path.exists()
    assert B.posed_fingerprint(B.CROUCH_GENERATOR) != B.posed_fingerprint(B.SIT_GENERATOR)
    built = B.training_posed(robot, B.CROUCH_GENERATOR)
    assert path.is_file() and built.hash == B.crouch_bank(robot, 6, seed=0, threads=1).hash
    monkeypatch.setattr(B, "posed_bank", lambda *a, **k: pytest.fail("rebuilt a cached crouch bank"))
    assert B.training_posed(robot, B.CROUCH_GENERATOR).hash == built.hash
    data = dict(np.load(path))
    data["qpos"] = data["qpos"] + 1e-3
    with path.open("wb") as f:
        np.savez(f, **data)
    with pytest.raises(B.BankError, match=rf"{path.name}.*delete it: training with deep-crouch starts builds it again"):
        B.training_posed(robot, B.CROUCH_GENERATOR)


def _settle_first_only(monkeypatch, stable_first: bool) -> None:
    """Settle only each batch's first candidate, copied to all; only it stable if ``stable_first``."""
    settle = B._settle

    def settled(robot, state, ctrl, threads):
        final, block, _ = settle(robot, state[:1], ctrl[:1], threads)
        n = len(state)
        return np.repeat(final, n, axis=0), np.repeat(block, n, axis=0), (np.arange(n) == 0) & stable_first

    monkeypatch.setattr(B, "_settle", settled)


def test_a_robot_whose_crouches_all_fall_gets_a_clear_error(monkeypatch):
    robot = robot_lib.builtin("bez1")
    _settle_first_only(monkeypatch, stable_first=False)
    tried = B.POSED_MAX_BATCHES * 64
    with pytest.raises(B.BankError, match=rf"bez1: only 0 of {tried} deep-crouch candidates .* crouch_start_share=0"):
        B.crouch_bank(robot, 4, seed=0, threads=1)


def test_a_posed_bank_keeps_drawing_while_few_candidates_settle(monkeypatch):
    """bez2 keeps about one sitting candidate in ten: its bank takes more than ten batches."""
    robot = robot_lib.builtin("bez1")
    _settle_first_only(monkeypatch, stable_first=True)
    assert len(B.crouch_bank(robot, 8, seed=0, threads=1)) == 8  # about one batch in four keeps one
    monkeypatch.setattr(B, "POSED_MAX_BATCHES", 10)
    with pytest.raises(B.BankError, match="only [0-7] of 640 deep-crouch candidates"):
        B.crouch_bank(robot, 8, seed=0, threads=1)

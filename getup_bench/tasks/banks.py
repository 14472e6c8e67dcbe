"""Fallen-state banks: generated with the upstream procedure, cached, and hashed.

Generator ``fall-v1`` (evaluation banks; uhg-spec §7, ``randomize_fall``): the five pitch targets
are drawn U[-pi, pi] and clipped to the ctrl range (left and right alike; other actuators hold the
reset targets); the robot, at its nominal joint pose, is placed with the trunk site at 0.4 m and
trunk pitch U[-90, 90] deg, zero velocity, and simulated for 2 s. Settled states whose head is
already within the success band, that would terminate at once (trunk pitch beyond 135 deg), or
that went unstable are rejected, so every evaluation episode needs a real get-up.

Generator ``fall-train-v1`` (training banks) is upstream's training distribution: the same drops,
plus upstream's ``reset_final_p = 0.1`` branch (a tenth of the candidates get the nominal pitch
targets with a crouch offset o ~ U[-0.1, 0.1] rad, hip -o, knee +2o, ankle -o, and start upright
at the nominal pose just above the floor), and states already in the success band are kept.
Only unstable and immediately-terminating states are rejected.

The bank stores qpos and the full ctrl vector. Every candidate is rolled out independently, so a
bank is bit-identical when rebuilt from the same model, generator, seed and size.

Trust chain. The built-in robots' banks, fallen and posed, ship with the package (``banks_data/``)
and their content hashes are pinned in ``banks_data/pinned.json``: they are loaded, never built,
and a shipped file that does not match its pinned hash is an error. Other banks (official models, procedural robots,
MJCF files) are built once into the user cache with their content hash recorded in the file; the
cache key holds the generator's fingerprint, so the same code, model, seed and size rebuild the
same hash anywhere. A cached file whose content no longer matches its record is an error naming
the file and the fix, never used.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import io
import json
import os
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from getup_bench._io import atomic_write_bytes, cache_dir
from getup_bench.robots.robot import Robot
from getup_bench.tasks import semantics as sem

GENERATORS = ("fall-v1", "fall-train-v1")
EVAL_GENERATOR, TRAIN_GENERATOR = GENERATORS
DROP_HEIGHT = 0.4
STANDING_P = 0.1  # upstream reset_final_p: share of near-standing candidates (fall-train-v1)
CROUCH_RAD = 0.1  # upstream crouch offset bound of the near-standing branch
STANDING_CLEARANCE = 0.01  # m above the floor for the near-standing branch's upright start
SETTLE_STEPS = 1000  # 2 s
_CHUNK_STEPS = 100
_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS
SHIPPED_DIR = Path(__file__).with_name("banks_data")
PINNED_FILE = SHIPPED_DIR / "pinned.json"


class BankError(ValueError):
    """A bank file or request is invalid; the message names the problem and the fix."""


@dataclass(eq=False)
class Bank:
    robot: str
    model_hash: str
    split: str  # "train" | "eval" | "imported"
    seed: int
    generator: str
    qpos: np.ndarray = field(repr=False)
    ctrl: np.ndarray = field(repr=False)
    #: the content hash the file recorded when it was written (None: not read from a file, or an
    #: older file without one)
    recorded_hash: str | None = field(default=None, repr=False)
    #: per state, where it comes from: an index into :data:`START_SOURCES` (0: the task's own
    #: bank; the others: posed training starts appended by :func:`with_start_shares`). None: all own.
    sources: np.ndarray | None = field(default=None, repr=False)

    def __len__(self) -> int:
        return int(self.qpos.shape[0])

    @property
    def hash(self) -> str:
        h = hashlib.sha256(self.model_hash.encode())
        h.update(np.ascontiguousarray(self.qpos, dtype=np.float64).tobytes())
        h.update(np.ascontiguousarray(self.ctrl, dtype=np.float64).tobytes())
        return h.hexdigest()[:16]

    def to_bytes(self) -> bytes:
        buf = io.BytesIO()
        np.savez_compressed(
            buf,
            qpos=self.qpos,
            ctrl=self.ctrl,
            meta=np.array([self.robot, self.model_hash, self.split, str(self.seed), self.generator, self.hash]),
        )
        return buf.getvalue()

    @classmethod
    def from_file(cls, path) -> Bank:
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = [str(x) for x in z["meta"]]
                robot, model_hash, split, seed, generator = meta[:5]
                recorded = meta[5] if len(meta) > 5 else None
                return cls(robot, model_hash, split, int(seed), generator, z["qpos"], z["ctrl"], recorded)
        except (OSError, KeyError, ValueError) as exc:
            raise BankError(f"{path}: not a valid bank file ({exc}); delete it to rebuild") from exc

    def check(self, path, expected: str | None, fix: str) -> Bank:
        """``self`` if its content hash is ``expected`` (default: the hash its file recorded), else a
        :class:`BankError` naming ``path`` and ``fix``."""
        expected = expected or self.recorded_hash
        if expected is None:
            raise BankError(f"{path}: bank file records no content hash (written by an older getup-bench); {fix}")
        if self.hash != expected:
            raise BankError(
                f"{path}: bank content (hash {self.hash}) does not match its recorded hash {expected}, "
                f"so it was changed after it was made; {fix}"
            )
        return self


def _rng(robot: Robot, seed: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, zlib.crc32(robot.name.encode())]))


def _trunk_offset(robot: Robot) -> np.ndarray:
    """Trunk-site position in the root frame at the nominal joint pose."""
    m = robot.model
    d = mujoco.MjData(m)
    d.qpos[:] = robot.nominal_qpos
    d.qpos[:3] = 0.0
    d.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
    mujoco.mj_kinematics(m, d)
    return d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "trunk")].copy()


def _candidates(
    robot: Robot, rng: np.random.Generator, n: int, standing_p: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Initial (full physics state, ctrl) of ``n`` drop candidates.

    With probability ``standing_p`` a candidate is upstream's near-standing start instead: nominal
    pitch targets plus a crouch offset, upright at the nominal pose just above the floor.
    """
    m = robot.model
    lo, hi = robot.pitch_ctrlrange[:, 0], robot.pitch_ctrlrange[:, 1]
    targets = np.clip(rng.uniform(-np.pi, np.pi, size=(n, 5)), lo, hi)
    pitch = rng.uniform(-np.pi / 2, np.pi / 2, size=n)
    hold = robot.hold_ctrl()
    upright = np.zeros(n, dtype=bool)
    if standing_p > 0:
        upright = rng.uniform(size=n) < standing_p
        o = rng.uniform(-CROUCH_RAD, CROUCH_RAD, size=n)
        crouch = np.stack([0 * o, 0 * o, -o, 2 * o, -o], axis=1)  # [elbow, shoulder, hip, knee, ankle]
        targets[upright] = np.clip(hold[robot.pitch_actuators[0]] + crouch, lo, hi)[upright]
    ctrl = np.tile(hold, (n, 1))
    ctrl[:, robot.pitch_actuators[0]] = targets
    ctrl[:, robot.pitch_actuators[1]] = targets
    qpos = np.tile(robot.nominal_qpos, (n, 1))
    half = pitch / 2  # rotation about world y
    qpos[:, 3:7] = np.stack([np.cos(half), np.zeros(n), np.sin(half), np.zeros(n)], axis=1)
    o = _trunk_offset(robot)
    c, s = np.cos(pitch), np.sin(pitch)
    rotated = np.stack([c * o[0] + s * o[2], np.full(n, o[1]), -s * o[0] + c * o[2]], axis=1)
    qpos[:, :3] = np.array([0.0, 0.0, DROP_HEIGHT]) - rotated
    if upright.any():
        standing = robot.nominal_qpos.copy()
        standing[2] += STANDING_CLEARANCE - _lowest_point(robot)
        qpos[upright] = standing
    data = mujoco.MjData(m)
    mujoco.mj_resetData(m, data)
    base = np.empty(mujoco.mj_stateSize(m, _FULL))
    mujoco.mj_getState(m, data, base, _FULL)
    state = np.tile(base, (n, 1))
    state[:, 1 : 1 + m.nq] = qpos
    return state, ctrl


def _lowest_point(robot: Robot) -> float:
    """Height above the floor of the lowest collision geom point at the nominal pose (AABB)."""
    m = robot.model
    d = mujoco.MjData(m)
    d.qpos[:] = robot.nominal_qpos
    mujoco.mj_kinematics(m, d)
    robot_geoms = [
        g for g in range(m.ngeom) if g != robot.floor_geom and m.geom_contype[g] | m.geom_conaffinity[g]
    ]
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    low = np.inf
    for g in robot_geoms:  # offline, once per candidate batch
        corners = signs * m.geom_aabb[g, 3:]
        world = d.geom_xpos[g] + (d.geom_xmat[g].reshape(3, 3) @ (corners + m.geom_aabb[g, :3]).T).T
        low = min(low, float(world[:, 2].min()))
    return low


def _settle(robot: Robot, state: np.ndarray, ctrl: np.ndarray, threads: int):
    """Simulate candidates for 2 s; returns final states, final sensor blocks, stable mask."""
    m = robot.model
    datas = [mujoco.MjData(m) for _ in range(threads)]
    control = np.repeat(ctrl[:, None, :], _CHUNK_STEPS, axis=1)
    sensors = None
    with mj_rollout.Rollout(nthread=threads if threads > 1 else 0) as pool:
        for _ in range(SETTLE_STEPS // _CHUNK_STEPS):
            states, sensors = pool.rollout(m, datas, state, control)
            state = states[:, -1]
    block = sensors[:, -1, robot.block_start :]
    expected = SETTLE_STEPS * m.opt.timestep
    stable = np.isfinite(state).all(axis=1) & (np.abs(state[:, 0] - expected) < 1e-6)
    return state, block, stable


def generate_bank(
    robot: Robot,
    size: int,
    seed: int,
    split: str = "train",
    generator: str = EVAL_GENERATOR,
    threads: int | None = None,
    progress: bool = False,
) -> Bank:
    """Generate ``size`` fallen states of ``robot`` (deterministic in robot, seed and size)."""
    if generator not in GENERATORS:
        raise BankError(f"unknown bank generator {generator!r}; known: {', '.join(GENERATORS)}")
    threads = threads or int(os.environ.get("GETUP_BENCH_THREADS", 0)) or os.cpu_count() or 1
    rng = _rng(robot, seed)
    training = generator == TRAIN_GENERATOR
    kept_q, kept_c, have = [], [], 0
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=size, desc=f"bank {robot.name}/{split}", unit="state")
    batch = max(64, min(512, size))
    while have < size:
        state, ctrl = _candidates(robot, rng, batch, STANDING_P if training else 0.0)
        final, block, stable = _settle(robot, state, ctrl, threads)
        r = sem.Readings.parse(block)
        standing = sem.in_stand_band(sem.head_height(r.head_z, r.feet_z), robot.nominal_head_height)
        inverted = np.abs(sem.trunk_pitch(r.trunk_quat)) > sem.V0.terminate_pitch  # would end at once
        wanted = stable & ~inverted if training else stable & ~standing & ~inverted
        keep = np.flatnonzero(wanted)[: size - have]
        kept_q.append(final[keep, 1 : 1 + robot.nq])
        kept_c.append(ctrl[keep])
        have += keep.size
        if bar is not None:
            bar.update(keep.size)
    if bar is not None:
        bar.close()
    return Bank(
        robot.name, robot.model_hash, split, seed, generator, np.concatenate(kept_q), np.concatenate(kept_c)
    )


@functools.cache
def generator_fingerprint() -> str:
    """Hash of the generator code, its constants and the MuJoCo version: part of the cache key,
    so a cached bank is never reused after either changed (a rebuilt bank that comes out the
    same keeps its content hash)."""
    code = (_rng, _trunk_offset, _candidates, _lowest_point, _settle, generate_bank)
    code += (sem.head_height, sem.in_stand_band, sem.trunk_pitch)  # the filters that keep a state
    parts = [inspect.getsource(f) for f in code]
    parts += [
        repr((DROP_HEIGHT, SETTLE_STEPS, STANDING_P, CROUCH_RAD, STANDING_CLEARANCE)),
        repr((sem.V0.terminate_pitch, sem.V0.success_band, sem.V0.below_feet_sentinel)),
        mujoco.__version__,
    ]
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:8]


def _robot_key(robot: Robot) -> str:
    """The robot's compiled model plus what the Python side derives from it for the generator
    (target ranges, nominal pose and height), so a change in either builds a new bank."""
    derived = np.concatenate([robot.pitch_ctrlrange.ravel(), robot.nominal_qpos, [robot.nominal_head_height]])
    return f"{robot.model_hash}-r{hashlib.sha256(derived.tobytes()).hexdigest()[:6]}"


def bank_fingerprint(generator: str) -> str:
    """The fingerprint of the code that builds ``generator``'s banks, posed or fallen."""
    return posed_fingerprint(generator) if generator in POSED else generator_fingerprint()


def build_bank(robot: Robot, split: str, seed: int, size: int, generator: str, progress: bool = True) -> Bank:
    """A freshly built bank of ``generator``: posed training starts or fallen states."""
    if generator in POSED:
        return posed_bank(POSED[generator], robot, size, seed)
    return generate_bank(robot, size, seed, split, generator, progress=progress)


def bank_path(robot: Robot, split: str, seed: int, size: int, generator: str = EVAL_GENERATOR):
    name = f"{robot.name}-{_robot_key(robot)}-{generator}-g{bank_fingerprint(generator)}-{split}-s{seed}-n{size}.npz"
    return cache_dir("banks") / name


def bank_key(robot: Robot, split: str, seed: int, size: int, generator: str = EVAL_GENERATOR) -> str:
    """What names a bank independently of the generator's code: robot, model, generator, split,
    seed and size (the key of the pinned table)."""
    return f"{robot.name}-{_robot_key(robot)}-{generator}-{split}-s{seed}-n{size}"


@functools.cache
def pinned_banks() -> dict:
    """The shipped banks' table: ``{"generator_fingerprint": ..., "banks": {key: {file, hash, ...}}}``."""
    if not PINNED_FILE.is_file():
        return {"generator_fingerprint": None, "banks": {}}
    return json.loads(PINNED_FILE.read_text())


def pinned_hash(robot: Robot, split: str, seed: int, size: int, generator: str = EVAL_GENERATOR) -> str | None:
    """The content hash pinned in the package for this bank (None: not a shipped bank)."""
    entry = pinned_banks()["banks"].get(bank_key(robot, split, seed, size, generator))
    return None if entry is None else str(entry["hash"])


def rebuild_hint(robot: Robot, split: str, generator: str = EVAL_GENERATOR) -> str:
    if generator in POSED:
        return f"delete it: training with {POSED[generator].what} starts builds it again"
    return f"delete it and rebuild with `getup-bench banks build --robot {robot.name} --split {split}`"


def load_or_build(
    robot: Robot, split: str, seed: int, size: int, generator: str = EVAL_GENERATOR, progress: bool = True
) -> Bank:
    """The bank: shipped with the package (checked against its pinned hash), else cached (checked
    against the hash recorded when built), else built with a progress bar and cached atomically."""
    entry = pinned_banks()["banks"].get(bank_key(robot, split, seed, size, generator))
    if entry is not None:
        path = SHIPPED_DIR / entry["file"]
        fix = "reinstall getup-bench (`pip install --force-reinstall --no-deps getup-bench`)"
        if not path.is_file():
            raise BankError(f"{path}: shipped bank is missing; {fix}")
        return Bank.from_file(path).check(path, str(entry["hash"]), fix)
    path = bank_path(robot, split, seed, size, generator)
    if path.exists():
        hint = rebuild_hint(robot, split, generator)
        bank = Bank.from_file(path).check(path, None, hint)
        if bank.model_hash != robot.model_hash or len(bank) != size:
            raise BankError(f"{path}: bank is for another model or size than its name says; {hint}")
        return bank
    bank = build_bank(robot, split, seed, size, generator, progress)
    atomic_write_bytes(path, bank.to_bytes())
    return bank


def start_poses(robot: Robot, bank: Bank) -> tuple[np.ndarray, np.ndarray]:
    """Trunk pitch and head height (task formula, -10 below the feet) of every state of ``bank``."""
    m, d = robot.model, mujoco.MjData(robot.model)
    trunk, head, lf, rf = (
        mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, n) for n in ("trunk", "head", "left_foot", "right_foot")
    )
    pitch, head_z, feet_z = (np.empty(len(bank)) for _ in range(3))
    for i, q in enumerate(bank.qpos):  # offline, once per summary or training run
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        pitch[i] = sem.trunk_rpy(d.site_xmat[trunk].reshape(1, 3, 3))[0, 1]
        head_z[i], feet_z[i] = d.site_xpos[head, 2], 0.5 * (d.site_xpos[lf, 2] + d.site_xpos[rf, 2])
    return pitch, sem.head_height(head_z, feet_z)


def standing_starts(robot: Robot, bank: Bank) -> np.ndarray:
    """Mask of the bank's states whose head already is in the success band (the near-standing
    starts of the training generator, and lucky drops)."""
    return sem.in_stand_band(start_poses(robot, bank)[1], robot.nominal_head_height)


def with_standing_share(robot: Robot, bank: Bank, share: float) -> Bank:
    """The bank with its near-standing starts repeated (or thinned) to ``share`` of the states: a
    training-side start distribution, recorded by the agent that asks for it."""
    if not 0.0 <= share < 1.0:
        raise BankError(f"standing share must be in [0, 1), got {share}")
    mask = standing_starts(robot, bank)
    stand, fallen = np.flatnonzero(mask), np.flatnonzero(~mask)
    if stand.size == 0 or fallen.size == 0:
        return bank
    want = int(round(share / (1.0 - share) * fallen.size))
    order = np.concatenate([fallen, np.resize(stand, want)])
    return Bank(bank.robot, bank.model_hash, bank.split, bank.seed, f"{bank.generator}+standing{share:g}",
                bank.qpos[order], bank.ctrl[order])  # fmt: skip


#: Deep-crouch starts (``crouch_bank``): crouch depth c ~ U[DEEP_CROUCH_RAD] (hip -c - l, knee +2c,
#: ankle -c) with an extra hip flexion l ~ U[CROUCH_LEAN_RAD] leaning the trunk forward, arm pitch
#: targets at the hold pose ± CROUCH_ARM_RAD; upright just above the floor, then settled 2 s
#: holding those targets. Kept are the states that settle with the head above CROUCH_MIN_HEIGHT of
#: its standing height and the trunk within CROUCH_MAX_TILT_DEG of upright: squats, crouches and
#: low kneels (most of the rest fall over backwards).
DEEP_CROUCH_RAD = (0.3, 1.6)
CROUCH_MIN_HEIGHT = 0.35
CROUCH_MAX_TILT_DEG = 60.0
CROUCH_LEAN_RAD = (-0.3, 1.2)
CROUCH_ARM_RAD = 0.5
CROUCH_GENERATOR = "crouch-v1"

#: Sitting starts (``sit_bank``): hip flexion ~ U[SIT_HIP_RAD] (clipped to the joint's range), knee
#: bend ~ U[SIT_KNEE_RAD], ankle ± SIT_ANKLE_RAD, elbow ~ U[SIT_ELBOW_RAD], shoulder ±
#: SIT_SHOULDER_RAD (arms that may prop behind), the trunk tilted back by ~ U[SIT_BACK_RAD];
#: placed just above the floor and settled 2 s holding those targets. Kept are the states that
#: settle with the trunk pitch in SIT_PITCH_DEG (upright to leaning back) and the head in
#: SIT_HEIGHT of its standing height: seated, legs out or knees up (most of the rest lie back).
SIT_HIP_RAD = (0.9, 1.8)
SIT_KNEE_RAD = (0.0, 2.4)
SIT_ANKLE_RAD = 0.5
SIT_ELBOW_RAD = (-1.5, 0.0)
SIT_SHOULDER_RAD = 2.0
SIT_BACK_RAD = (-0.9, 0.5)
SIT_PITCH_DEG = (-60.0, 20.0)
SIT_HEIGHT = (0.3, 0.8)
SIT_GENERATOR = "sit-v1"
#: Leaning-back squats (``squat_bank``): hip flexion ~ U[SQUAT_HIP_RAD], knee bend ~
#: U[SQUAT_KNEE_RAD] (feet under the hips), ankle ~ U[SQUAT_ANKLE_RAD], arms back (shoulder ~
#: U[SQUAT_SHOULDER_RAD], elbow ~ U[SQUAT_ELBOW_RAD]), the trunk tilted back by ~ U[SQUAT_BACK_RAD];
#: settled 2 s like the others. Kept are the states with the trunk pitch in SQUAT_PITCH_DEG and the
#: head in SQUAT_HEIGHT of its standing height: the hips off the floor over the feet, the trunk
#: behind them, the state a rise from sitting passes through.
SQUAT_HIP_RAD = (1.1, 1.6)
SQUAT_KNEE_RAD = (1.6, 2.4)
SQUAT_ANKLE_RAD = (-0.5, 0.3)
SQUAT_ELBOW_RAD = (-1.2, 0.0)
SQUAT_SHOULDER_RAD = (0.6, 1.6)
SQUAT_BACK_RAD = (-0.5, 0.0)
SQUAT_PITCH_DEG = (-60.0, 10.0)
SQUAT_HEIGHT = (0.45, 0.9)
SQUAT_GENERATOR = "squat-v1"
POSED_BANK_SIZE = 512  # per robot and kind, for training starts
# batches of candidates tried before a posed bank gives up: bez2 keeps about 1 sitting candidate in 10
POSED_MAX_BATCHES = 40


def _lowest_points(robot: Robot, qpos: np.ndarray) -> np.ndarray:
    """Height of the lowest collision-geom AABB corner of each pose in ``qpos`` (n, nq)."""
    m, d = robot.model, mujoco.MjData(robot.model)
    geoms = [g for g in range(m.ngeom) if g != robot.floor_geom and m.geom_contype[g] | m.geom_conaffinity[g]]
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    low = np.empty(len(qpos))
    for i, q in enumerate(qpos):  # offline, once per crouch bank
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        low[i] = min(
            float((d.geom_xpos[g, 2] + d.geom_xmat[g].reshape(3, 3)[2] @ (signs * m.geom_aabb[g, 3:] + m.geom_aabb[g, :3]).T).min())
            for g in geoms
        )  # fmt: skip
    return low


def _crouch_pose(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    c = rng.uniform(*DEEP_CROUCH_RAD, size=n)
    lean = rng.uniform(*CROUCH_LEAN_RAD, size=n)
    arms = rng.uniform(-CROUCH_ARM_RAD, CROUCH_ARM_RAD, size=(n, 2))
    offset = np.stack([arms[:, 0], arms[:, 1], -c - lean, 2 * c, -c], axis=1)  # [elbow, shoulder, hip, knee, ankle]
    return offset, np.zeros(n)


def _sit_pose(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    hip = rng.uniform(*SIT_HIP_RAD, size=n)
    knee = rng.uniform(*SIT_KNEE_RAD, size=n)
    ankle = rng.uniform(-SIT_ANKLE_RAD, SIT_ANKLE_RAD, size=n)
    elbow = rng.uniform(*SIT_ELBOW_RAD, size=n)
    shoulder = rng.uniform(-SIT_SHOULDER_RAD, SIT_SHOULDER_RAD, size=n)
    back = rng.uniform(*SIT_BACK_RAD, size=n)
    return np.stack([elbow, shoulder, -hip, knee, ankle], axis=1), back


def _squat_pose(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    hip = rng.uniform(*SQUAT_HIP_RAD, size=n)
    knee = rng.uniform(*SQUAT_KNEE_RAD, size=n)
    ankle = rng.uniform(*SQUAT_ANKLE_RAD, size=n)
    elbow = rng.uniform(*SQUAT_ELBOW_RAD, size=n)
    shoulder = rng.uniform(*SQUAT_SHOULDER_RAD, size=n)
    back = rng.uniform(*SQUAT_BACK_RAD, size=n)
    return np.stack([elbow, shoulder, -hip, knee, ankle], axis=1), back


@dataclass(frozen=True)
class PosedStarts:
    """A generator of training starts: poses drawn by ``pose`` (pitch-joint offsets from the hold
    pose and a backward trunk tilt), placed just above the floor, settled 2 s holding those
    targets, and kept when the settled trunk pitch and head height (of the standing height) fall
    within ``pitch_deg`` and ``height``."""

    generator: str
    what: str  # for messages
    option: str  # the preset field that asks for these starts
    stream: int  # of the random generator, distinct per kind
    pose: Callable[[np.random.Generator, int], tuple[np.ndarray, np.ndarray]]
    pitch_deg: tuple[float, float]
    height: tuple[float, float]
    constants: tuple  # the constants ``pose`` draws from, for the cache fingerprint

    @property
    def source(self) -> str:
        """The kind's name among :data:`START_SOURCES` (its generator without the version)."""
        return self.generator.split("-")[0]


def posed_bank(kind: PosedStarts, robot: Robot, size: int, seed: int, threads: int | None = None) -> Bank:
    """``size`` settled starts of ``kind`` for ``robot``, deterministic in robot, seed and size."""
    if size < 1:
        raise BankError(f"a {kind.what} bank needs size >= 1, got {size}")
    threads = threads or int(os.environ.get("GETUP_BENCH_THREADS", 0)) or os.cpu_count() or 1
    rng = np.random.default_rng(np.random.SeedSequence([seed, zlib.crc32(robot.name.encode()), kind.stream]))
    m = robot.model
    lo, hi = robot.pitch_ctrlrange[:, 0], robot.pitch_ctrlrange[:, 1]
    hold = robot.hold_ctrl()
    joint_q = m.jnt_qposadr[m.actuator_trnid[robot.pitch_actuators, 0]]  # (2, 5)
    reset_state = np.empty(mujoco.mj_stateSize(m, _FULL))
    mujoco.mj_getState(m, mujoco.MjData(m), reset_state, _FULL)  # a fresh MjData is the reset state
    n = max(64, min(512, 2 * size))  # candidates per batch
    kept_q, kept_c, have, tried = [], [], 0, 0
    while have < size:
        if tried >= POSED_MAX_BATCHES * n:
            raise BankError(
                f"{robot.name}: only {have} of {tried} {kind.what} candidates settled with the trunk "
                f"pitch in {kind.pitch_deg} degrees and the head in {kind.height} of its standing "
                f"height; train it without them (--set {kind.option}=0)"
            )
        tried += n
        offset, back = kind.pose(rng, n)
        targets = np.clip(hold[robot.pitch_actuators[0]] + offset, lo, hi)
        ctrl = np.tile(hold, (n, 1))
        qpos = np.tile(robot.nominal_qpos, (n, 1))
        for side in range(2):
            ctrl[:, robot.pitch_actuators[side]] = targets
            qpos[:, joint_q[side]] = targets
        for i in np.flatnonzero(back):  # tilt the trunk backwards about the world y axis
            tilt = np.empty(4)
            mujoco.mju_axisAngle2Quat(tilt, np.array([0.0, 1.0, 0.0]), -back[i])
            mujoco.mju_mulQuat(qpos[i, 3:7], tilt, qpos[i, 3:7].copy())
        qpos[:, 2] += STANDING_CLEARANCE - _lowest_points(robot, qpos)
        state = np.tile(reset_state, (n, 1))
        state[:, 1 : 1 + m.nq] = qpos
        final, block, stable = _settle(robot, state, ctrl, threads)
        r = sem.Readings.parse(block)
        pitch = np.rad2deg(sem.trunk_pitch(r.trunk_quat))
        height = sem.head_height(r.head_z, r.feet_z) / robot.nominal_head_height
        within = (kind.pitch_deg[0] < pitch) & (pitch < kind.pitch_deg[1])
        within &= (kind.height[0] <= height) & (height < kind.height[1])
        keep = np.flatnonzero(stable & within)[: size - have]
        kept_q.append(final[keep, 1 : 1 + robot.nq])
        kept_c.append(ctrl[keep])
        have += keep.size
    return Bank(robot.name, robot.model_hash, "train", seed, kind.generator, np.concatenate(kept_q), np.concatenate(kept_c))


CROUCH = PosedStarts(CROUCH_GENERATOR, "deep-crouch", "crouch_start_share", 1, _crouch_pose,
                     (-CROUCH_MAX_TILT_DEG, CROUCH_MAX_TILT_DEG), (CROUCH_MIN_HEIGHT, np.inf),
                     (DEEP_CROUCH_RAD, CROUCH_LEAN_RAD, CROUCH_ARM_RAD))  # fmt: skip
SIT = PosedStarts(SIT_GENERATOR, "sitting", "sit_start_share", 2, _sit_pose, SIT_PITCH_DEG, SIT_HEIGHT,
                  (SIT_HIP_RAD, SIT_KNEE_RAD, SIT_ANKLE_RAD, SIT_ELBOW_RAD, SIT_SHOULDER_RAD, SIT_BACK_RAD))  # fmt: skip
SQUAT = PosedStarts(SQUAT_GENERATOR, "leaning-back squat", "squat_start_share", 3, _squat_pose, SQUAT_PITCH_DEG, SQUAT_HEIGHT,
                    (SQUAT_HIP_RAD, SQUAT_KNEE_RAD, SQUAT_ANKLE_RAD, SQUAT_ELBOW_RAD, SQUAT_SHOULDER_RAD, SQUAT_BACK_RAD))  # fmt: skip
POSED = {kind.generator: kind for kind in (CROUCH, SIT, SQUAT)}
#: where a training start comes from: the task's own bank, or one of the posed kinds
START_SOURCES = ("own", *(kind.source for kind in POSED.values()))


def crouch_bank(robot: Robot, size: int, seed: int, threads: int | None = None) -> Bank:
    """``size`` settled deep crouches of ``robot`` (see :data:`DEEP_CROUCH_RAD`): a training-side
    start distribution from which rising is a short motion, so a learner meets the last part of a
    get-up from the start of training."""
    return posed_bank(CROUCH, robot, size, seed, threads)


def sit_bank(robot: Robot, size: int, seed: int, threads: int | None = None) -> Bank:
    """``size`` settled sitting poses of ``robot`` (see :data:`SIT_HIP_RAD`): the middle of a get-up
    from the back (sat up, feet not yet under the body)."""
    return posed_bank(SIT, robot, size, seed, threads)


def squat_bank(robot: Robot, size: int, seed: int, threads: int | None = None) -> Bank:
    """``size`` settled leaning-back squats of ``robot`` (see :data:`SQUAT_HIP_RAD`): a rise from
    sitting past its hardest part (feet under the body, hips up), the trunk still behind the feet."""
    return posed_bank(SQUAT, robot, size, seed, threads)


@functools.cache
def posed_fingerprint(generator: str) -> str:
    """Hash of a posed-start generator's code, its constants and the MuJoCo version: the cache key
    of its banks, as :func:`generator_fingerprint` is of the fallen banks."""
    kind = POSED[generator]
    code = (_lowest_points, _settle, posed_bank, kind.pose, sem.head_height, sem.trunk_pitch)
    parts = [inspect.getsource(f) for f in code]
    parts += [
        repr((kind.generator, kind.stream, kind.pitch_deg, kind.height)),
        repr(kind.constants),
        repr((STANDING_CLEARANCE, SETTLE_STEPS, _CHUNK_STEPS)),
        mujoco.__version__,
    ]
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:8]


def training_posed(robot: Robot, generator: str = CROUCH_GENERATOR) -> Bank:
    """The robot's posed training starts of ``generator`` (:data:`POSED_BANK_SIZE` states, seed 0,
    the same for every training seed): shipped for the built-in robots, else built once into the
    user cache."""
    return load_or_build(robot, "train", 0, POSED_BANK_SIZE, generator, progress=False)


def with_start_shares(robot: Robot, bank: Bank, shares: list[tuple[float, Bank]]) -> Bank:
    """``bank`` with the states of each posed bank in ``shares`` repeated into it to make its
    ``share`` of all states: a training-side start distribution, recorded by the agent that asks
    for it. The posed banks are appended in the order given."""
    for share, starts in shares:
        if not 0.0 <= share < 1.0:
            raise BankError(f"{POSED[starts.generator].what} share must be in [0, 1), got {share}")
    total = sum(share for share, starts in shares if len(starts))
    if total >= 1.0:
        raise BankError(f"the posed start shares add up to {total:g}; together they must stay below 1")
    own = np.zeros(len(bank), np.int64) if bank.sources is None else bank.sources
    qpos, ctrl, sources, name = [bank.qpos], [bank.ctrl], [own], bank.generator
    for share, starts in shares:
        if share == 0.0 or len(starts) == 0:
            continue
        order = np.resize(np.arange(len(starts)), int(round(share / (1.0 - total) * len(bank))))
        qpos.append(starts.qpos[order])
        ctrl.append(starts.ctrl[order])
        sources.append(np.full(order.size, START_SOURCES.index(POSED[starts.generator].source)))
        name += f"+{POSED[starts.generator].source}{share:g}"
    if len(qpos) == 1:
        return bank
    return Bank(bank.robot, bank.model_hash, bank.split, bank.seed, name, np.concatenate(qpos), np.concatenate(ctrl), sources=np.concatenate(sources))  # fmt: skip


POSTURES = ("prone", "supine", "side_or_other")
POSTURE_PITCH = np.deg2rad(30.0)  # trunk pitch beyond which a state is prone (+) or supine (-)


def posture_index(pitch):
    """The index into :data:`POSTURES` of each trunk pitch (numpy or torch, int64)."""
    xp = sem.array_namespace(pitch)
    prone, supine = pitch > POSTURE_PITCH, pitch < -POSTURE_PITCH
    one = xp.ones_like(pitch, dtype=xp.int64)
    return xp.where(prone, 0 * one, xp.where(supine, one, 2 * one))


def postures(pitch: np.ndarray) -> np.ndarray:
    """The :data:`POSTURES` name of each trunk pitch."""
    return np.asarray(POSTURES)[posture_index(np.asarray(pitch))]


def bank_summary(robot: Robot, bank: Bank) -> dict:
    """Shares of prone/supine/side states and the head-height distribution of a bank."""
    pitch, heights = start_poses(robot, bank)
    above = heights[heights > -10]
    kind = postures(pitch)
    return {
        "robot": robot.name,
        "states": len(bank),
        "bank_hash": bank.hash,
        **{name: float(np.mean(kind == name)) for name in POSTURES},
        "head_below_feet": float(np.mean(heights == -10)),
        "head_height_p5_p50_p95": [float(x) for x in np.percentile(above, [5, 50, 95])]
        if above.size
        else None,
        "nominal_head_height": robot.nominal_head_height,
    }


def bank_hash(spec, robot: str, split: str = "eval") -> str:
    """Hash of the installed ``split`` bank of ``robot`` for task ``spec`` (built if absent)."""
    from getup_bench.tasks.envs import task_banks, task_robots

    robots = [r for r in task_robots(spec, split) if r.base_name == robot]
    if not robots:
        raise BankError(f"{robot!r} is not a {split} robot of {spec.id}")
    return task_banks(spec, robots, split)[0].hash
